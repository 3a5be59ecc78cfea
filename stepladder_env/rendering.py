"""Pictures of the walker: an RGB frame drawn with numpy alone, and a pygame window.

``render_mode="rgb_array"`` needs nothing beyond numpy: each primitive (thick segment, disk)
is rasterized over its bounding box only, with one pixel of anti-aliasing from the exact
distance to the shape, so a frame costs about a millisecond and video can be recorded at the
control rate. ``render_mode="human"`` shows the same frames in a pygame window (pygame is
imported only then).

The camera sits on the ground under the hip: the ground line always crosses the frame at the
same pixels (its mask is computed once), and the scenery (tick marks every 0.25 m along the
slope, a red post at the start) scrolls under the walker.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

#: Frame size [px].
WIDTH, HEIGHT = 600, 400
#: Where the ground point under the hip sits in the frame (fractions of width, height).
ANCHOR = (0.5, 0.82)
#: Spacing of the tick marks along the slope [m] (every fourth one is long: 1 m).
TICK_SPACING = 0.25

RGB = tuple[int, int, int]
SKY: RGB = (236, 241, 250)
GROUND: RGB = (150, 128, 104)
GROUND_EDGE: RGB = (92, 74, 58)
LEG_A: RGB = (40, 96, 200)
LEG_B: RGB = (232, 140, 28)
HIP: RGB = (40, 40, 48)
DECORATOR: RGB = (138, 62, 168)
START_POST: RGB = (210, 40, 40)
TEXT: RGB = (30, 30, 36)
#: Foot colour by contact code (0 off, 1 stick, 2 slide+, 3 slide−).
FOOT_COLORS: tuple[RGB, ...] = ((170, 170, 170), (36, 160, 70), (224, 60, 40), (224, 60, 40))

# A 3×5 pixel font for the status line ("d 1.23 m  t 4.50 s").
_GLYPHS = {
    "0": ("111", "101", "101", "101", "111"),
    "1": ("010", "110", "010", "010", "111"),
    "2": ("111", "001", "111", "100", "111"),
    "3": ("111", "001", "111", "001", "111"),
    "4": ("101", "101", "111", "001", "001"),
    "5": ("111", "100", "111", "001", "111"),
    "6": ("111", "100", "111", "101", "111"),
    "7": ("111", "001", "010", "010", "010"),
    "8": ("111", "101", "111", "101", "111"),
    "9": ("111", "101", "111", "001", "111"),
    ".": ("000", "000", "000", "000", "010"),
    "-": ("000", "000", "111", "000", "000"),
    " ": ("000", "000", "000", "000", "000"),
    "d": ("001", "001", "111", "101", "111"),
    "t": ("010", "111", "010", "010", "011"),
    "m": ("000", "000", "111", "111", "101"),
    "s": ("000", "011", "110", "011", "110"),
}
_GLYPH_BITMAPS = {c: np.array([[ch == "1" for ch in row] for row in g]) for c, g in _GLYPHS.items()}


class Canvas:
    """An RGB uint8 image with anti-aliased disks and thick segments, in pixel coordinates.

    Blending converts only each primitive's bounding box to float, so a frame costs a copy
    of the background plus a few small regions.
    """

    def __init__(self, width: int, height: int) -> None:
        self.width, self.height = width, height
        self.image = np.zeros((height, width, 3), dtype=np.uint8)

    def _blend(self, rows: slice, cols: slice, coverage: NDArray[np.float32], color: RGB) -> None:
        region = self.image[rows, cols].astype(np.float32)
        a = coverage[..., None]
        region += a * (np.asarray(color, dtype=np.float32) - region)
        self.image[rows, cols] = (region + 0.5).astype(np.uint8)

    def _box(self, x0: float, x1: float, y0: float, y1: float) -> tuple[slice, slice] | None:
        c0, c1 = max(int(np.floor(x0)), 0), min(int(np.ceil(x1)) + 1, self.width)
        r0, r1 = max(int(np.floor(y0)), 0), min(int(np.ceil(y1)) + 1, self.height)
        if c0 >= c1 or r0 >= r1:
            return None
        return slice(r0, r1), slice(c0, c1)

    def segment(
        self, p0: NDArray[np.float64], p1: NDArray[np.float64], half_width: float, color: RGB
    ) -> None:
        """A segment p0–p1 [px] with round caps, `half_width` px on each side."""
        pad = half_width + 1.0
        box = self._box(
            min(p0[0], p1[0]) - pad,
            max(p0[0], p1[0]) + pad,
            min(p0[1], p1[1]) - pad,
            max(p0[1], p1[1]) + pad,
        )
        if box is None:
            return
        rows, cols = box
        ys = np.arange(rows.start, rows.stop, dtype=np.float32)[:, None] + 0.5
        xs = np.arange(cols.start, cols.stop, dtype=np.float32)[None, :] + 0.5
        d = p1 - p0
        length2 = float(d @ d)
        if length2 == 0.0:
            dist = np.hypot(xs - p0[0], ys - p0[1])
        else:
            s = np.clip(((xs - p0[0]) * d[0] + (ys - p0[1]) * d[1]) / length2, 0.0, 1.0)
            dist = np.hypot(xs - (p0[0] + s * d[0]), ys - (p0[1] + s * d[1]))
        coverage = np.clip(half_width + 0.5 - dist, 0.0, 1.0).astype(np.float32)
        self._blend(rows, cols, coverage, color)

    def disk(self, center: NDArray[np.float64], radius: float, color: RGB) -> None:
        self.segment(center, center, radius, color)

    def text(self, x: int, y: int, string: str, color: RGB, scale: int = 2) -> None:
        """`string` in the 3×5 font, top-left corner at (x, y) [px]."""
        for k, ch in enumerate(string):
            glyph = _GLYPH_BITMAPS.get(ch)
            if glyph is None:
                continue
            big = np.kron(glyph, np.ones((scale, scale), dtype=bool))
            c0 = x + k * 4 * scale
            r1, c1 = min(y + big.shape[0], self.height), min(c0 + big.shape[1], self.width)
            if c0 >= c1 or y >= r1:
                continue
            self.image[y:r1, c0:c1][big[: r1 - y, : c1 - c0]] = color


class WalkerRenderer:
    """Draws the walker of MODEL.md §1 from its extended coordinates q = (xA, yA, θ1, θ2, θ3).

    Args:
        params: the walker's parameters (a `Params` or its dict): leg length a + b, decorator
            arm l_torso, slope.
        draw_decorator: draw the decorator (the 5-DOF model).
        width, height: frame size [px].
    """

    def __init__(
        self,
        params: Any,
        *,
        draw_decorator: bool,
        width: int = WIDTH,
        height: int = HEIGHT,
    ) -> None:
        p = params if isinstance(params, dict) else params.to_dict()
        self.leg_length = float(p["a"] + p["b"])
        self.l_torso = float(p["l_torso"]) if draw_decorator else 0.0
        self.draw_decorator = draw_decorator and self.l_torso > 0.0
        gamma = float(p["slope"])
        self.tangent = np.array([np.cos(gamma), -np.sin(gamma)])
        self.normal = np.array([np.sin(gamma), np.cos(gamma)])
        self.width, self.height = width, height
        self.anchor_px = np.array([ANCHOR[0] * width, ANCHOR[1] * height])
        # Pixels per metre: the standing walker with its decorator fits above the ground.
        reach = self.leg_length + self.l_torso + 0.15 * self.leg_length
        self.scale = (ANCHOR[1] - 0.08) * height / reach
        self.canvas = Canvas(width, height)
        # Pixel centres relative to the camera, in metres; their height above the ground and
        # their distance along it do not depend on where the camera is (it sits on the ground).
        ys, xs = np.mgrid[0:height, 0:width].astype(np.float64) + 0.5
        dx = (xs - self.anchor_px[0]) / self.scale
        dy = -(ys - self.anchor_px[1]) / self.scale
        h = self.normal[0] * dx + self.normal[1] * dy
        self._background = np.empty((height, width, 3), dtype=np.uint8)
        self._background[:] = SKY
        self._background[h < 0.0] = GROUND
        self._background[(h < 0.0) & (h > -2.5 / self.scale)] = GROUND_EDGE
        band = (h < 0.0) & (h > -0.06 * self.leg_length)
        self._band_index = np.nonzero(band)
        self._band_s = (self.tangent[0] * dx + self.tangent[1] * dy)[band]
        self._band_depth = -h[band]

    def to_pixels(self, p: NDArray[np.float64], camera: NDArray[np.float64]) -> NDArray[np.float64]:
        """World point p [m] to pixel coordinates (x right, y down) with the camera at `camera`."""
        d = p - camera
        return self.anchor_px + self.scale * np.array([d[0], -d[1]])

    def points(self, q: NDArray[np.float64]) -> dict[str, NDArray[np.float64]]:
        """Foot A, hip, foot B and decorator COM [m] (MODEL.md §1)."""
        l = self.leg_length
        foot_a = np.array([q[0], q[1]])
        hip = foot_a + l * np.array([np.sin(q[2]), np.cos(q[2])])
        foot_b = hip - l * np.array([np.sin(q[3]), np.cos(q[3])])
        torso = hip + self.l_torso * np.array([np.sin(q[4]), np.cos(q[4])])
        return {"foot_a": foot_a, "hip": hip, "foot_b": foot_b, "torso": torso}

    def frame(
        self,
        q: NDArray[np.float64],
        feet: NDArray[np.integer] | tuple[int, int],
        *,
        start_s: float = 0.0,
        distance: float | None = None,
        t: float | None = None,
        footprints: Sequence[tuple[float, int]] = (),
        camera_s: float | None = None,
    ) -> NDArray[np.uint8]:
        """The frame (height, width, 3) uint8 of the walker at q with contact codes `feet`.

        `start_s`: where the episode started along the slope [m] (the red post);
        `distance`, `t`: written in the status line when given; `footprints`: (s along the
        slope [m], foot 0 = A / 1 = B) where feet touched down, drawn as marks on the ground in
        the leg's colour; `camera_s`: a fixed camera (on a tripod, as for the identification
        videos) over the ground point at this distance along the slope [m] instead of the
        ground point under the hip.
        """
        pts = self.points(np.asarray(q, dtype=np.float64))
        s_hip = float(self.tangent @ pts["hip"])
        if camera_s is not None:
            s_hip = float(camera_s)
        camera = s_hip * self.tangent
        c = self.canvas
        np.copyto(c.image, self._background)
        # Tick marks along the slope: short every TICK_SPACING, long every metre.
        s = s_hip + self._band_s
        phase = np.abs(s / TICK_SPACING - np.round(s / TICK_SPACING)) * TICK_SPACING
        major = np.abs(s - np.round(s)) < 0.5 * 2.0 / self.scale
        tick = (phase < 1.2 / self.scale) & (major | (self._band_depth < 0.025 * self.leg_length))
        rows, cols = self._band_index
        c.image[rows[tick], cols[tick]] = GROUND_EDGE
        # The start post.
        base = self.to_pixels(start_s * self.tangent, camera)
        top = self.to_pixels(start_s * self.tangent + 0.18 * self.leg_length * self.normal, camera)
        c.segment(base, top, 1.5, START_POST)
        c.disk(top, 3.0, START_POST)
        half = 0.5 * self.width / self.scale
        for s_print, foot in footprints:
            if abs(s_print - s_hip) <= half:
                at = s_print * self.tangent
                c.segment(self.to_pixels(at, camera),
                          self.to_pixels(at - 0.03 * self.leg_length * self.normal, camera), 2.0,
                          LEG_A if foot == 0 else LEG_B)

        px = {k: self.to_pixels(v, camera) for k, v in pts.items()}
        leg_hw = max(2.0, 0.025 * self.leg_length * self.scale)
        if self.draw_decorator:
            c.segment(px["hip"], px["torso"], 0.6 * leg_hw, DECORATOR)
            c.disk(px["torso"], 2.2 * leg_hw, DECORATOR)
        c.segment(px["foot_a"], px["hip"], leg_hw, LEG_A)
        c.segment(px["foot_b"], px["hip"], leg_hw, LEG_B)
        c.disk(px["hip"], 1.6 * leg_hw, HIP)
        for key, code in (("foot_a", int(feet[0])), ("foot_b", int(feet[1]))):
            color = FOOT_COLORS[code] if 0 <= code < len(FOOT_COLORS) else FOOT_COLORS[0]
            c.disk(px[key], 1.5 * leg_hw, color)

        status = []
        if distance is not None:
            status.append(f"d {distance:.2f} m")
        if t is not None:
            status.append(f"t {t:.2f} s")
        if status:
            c.text(8, 8, "  ".join(status), TEXT)
        return c.image.copy()


class HumanViewer:
    """A pygame window showing frames at `fps` (render_mode="human")."""

    def __init__(self, width: int, height: int, fps: float, title: str) -> None:
        try:
            import pygame
        except ImportError as e:  # pragma: no cover - depends on the install
            raise ImportError('render_mode="human" needs pygame: pip install "stepladder_env[human]"') from e
        self._pygame = pygame
        pygame.init()
        pygame.display.init()
        self.window = pygame.display.set_mode((width, height))
        pygame.display.set_caption(title)
        self.clock = pygame.time.Clock()
        self.fps = fps

    def show(self, frame: NDArray[np.uint8]) -> None:
        pygame = self._pygame
        pygame.event.pump()
        surface = pygame.surfarray.make_surface(np.ascontiguousarray(frame.swapaxes(0, 1)))
        self.window.blit(surface, (0, 0))
        pygame.display.flip()
        self.clock.tick(self.fps)

    def close(self) -> None:
        self._pygame.display.quit()
        self._pygame.quit()


def walker_picture() -> NDArray[np.uint8]:
    """The README's picture: the stepladder rocked by its decorator (left) and the passive
    compass gait mid-stride (right), each drawn by its environment's rgb_array renderer."""
    import gymnasium as gym

    import stepladder_env  # noqa: F401  (registers the ids)

    panels = []
    for env_id, action, steps in (
        ("StepladderDecorator-v0", np.array([0.8], np.float32), 3),
        ("CompassGait-v0", np.zeros(2, np.float32), 14),
    ):
        env = gym.make(env_id, render_mode="rgb_array", reset_noise=0.0)
        env.reset(seed=0)
        for _ in range(steps):
            env.step(action)
        panels.append(env.render())
        env.close()
    gap = np.full((HEIGHT, 6, 3), 255, dtype=np.uint8)
    return np.concatenate([panels[0], gap, panels[1]], axis=1)


if __name__ == "__main__":
    import argparse

    parser = argparse.ArgumentParser(description="Write the README's picture of the walker.")
    parser.add_argument("path", nargs="?", default="docs/walker.png", help="output PNG")
    args = parser.parse_args()
    import imageio.v3 as iio

    iio.imwrite(args.path, walker_picture())
    print(f"wrote {args.path}")
