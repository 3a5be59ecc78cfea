"""Marker videos drawn by the project's renderer and degraded as a camera would: the test
clips and the demo of the identification from a video (:mod:`stepladder_env.analysis.video`).

A clip is a simulated experiment (:class:`~stepladder_env.analysis.identify.Experiment` with
the true parameters) drawn frame by frame by :class:`stepladder_env.rendering.WalkerRenderer`
from a fixed camera, with a coloured disk (:data:`video.MARKER_COLORS`) on each tracked point,
then degraded (:class:`Degradation`): the camera's roll and keystone perspective, defocus blur,
sensor noise, dropped frames (a gap in the presentation times), a marker covered for a while,
and lossy H.264 compression. The true marker pixels are kept, so tracking can be scored.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from fractions import Fraction

import numpy as np

from stepladder_env.analysis.identify import Experiment, trajectory
from stepladder_env.analysis.video import MARKER_COLORS
from stepladder_env.rendering import WalkerRenderer

#: What a covered marker looks like: a neutral grey cap over it.
COVER = (128, 128, 128)
#: Width of a marker's white backing ring [px].
RING = 2.0


@dataclass(frozen=True)
class Degradation:
    """How the camera spoils the rendered frames."""

    #: Standard deviation of Gaussian pixel noise [grey levels of 255].
    noise: float = 0.0
    #: Gaussian blur σ [px].
    blur: float = 0.0
    #: Camera roll [deg] (counter-clockwise in the image).
    rotation: float = 0.0
    #: Keystone: the top corners move inwards by this many pixels [px].
    perspective: float = 0.0
    #: H.264 constant rate factor (0 lossless, 23 x264's default, 51 worst).
    crf: int = 0
    #: Frame indices the camera drops.
    drop: tuple[int, ...] = ()
    #: (marker, from, to [s]): that marker is covered in this time window.
    hidden: tuple[str, float, float] | None = None


#: A cheap camera: every degradation of issue 17 at once.
CAMERA = Degradation(noise=4.0, blur=0.8, rotation=2.0, perspective=3.0, crf=26)


def camera_warp(width: int, height: int, deg: Degradation) -> np.ndarray:
    """The 3×3 homography (continuous pixel coordinates) of the camera's roll and keystone."""
    import cv2

    src = np.array([[0, 0], [width, 0], [width, height], [0, height]], dtype=np.float32)
    k = deg.perspective
    dst = src + np.array([[k, 0], [-k, 0], [0, 0], [0, 0]], dtype=np.float32)
    keystone = cv2.getPerspectiveTransform(src, dst)
    c, s = math.cos(math.radians(deg.rotation)), math.sin(math.radians(deg.rotation))
    cx, cy = width / 2, height / 2
    # Counter-clockwise in the image (y down): rotate by −angle in y-down coordinates.
    roll = np.array([[c, s, cx - c * cx - s * cy], [-s, c, cy + s * cx - c * cy], [0, 0, 1]])
    return roll @ keystone


def _apply_camera(
    image: np.ndarray, warp: np.ndarray, deg: Degradation, rng: np.random.Generator
) -> np.ndarray:
    import cv2

    h, w = image.shape[:2]
    # warpPerspective works on pixel indices (centre of pixel j at j), ours on centres j + 0.5.
    to_index = np.array([[1, 0, -0.5], [0, 1, -0.5], [0, 0, 1.0]])
    from_index = np.array([[1, 0, 0.5], [0, 1, 0.5], [0, 0, 1.0]])
    out = cv2.warpPerspective(
        image, to_index @ warp @ from_index, (w, h), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE
    )
    if deg.blur > 0:
        out = cv2.GaussianBlur(out, (0, 0), deg.blur)
    if deg.noise > 0:
        out = np.clip(out + rng.normal(0.0, deg.noise, out.shape), 0, 255).astype(np.uint8)
    return out


def _project(warp: np.ndarray, px: np.ndarray) -> np.ndarray:
    hom = np.concatenate([px, np.ones(px.shape[:-1] + (1,))], axis=-1) @ warp.T
    return hom[..., :2] / hom[..., 2:]


@dataclass
class Clip:
    """A rendered clip: the frame times kept t (T,) [s], the true states q (T, 5), the true
    marker pixels px (T, M, 2) of `markers` (after the camera, NaN where covered)."""

    path: str
    t: np.ndarray
    q: np.ndarray
    markers: list[str]
    px: np.ndarray
    renderer: WalkerRenderer
    camera_s: float
    warp: np.ndarray
    deg: Degradation


def render_clip(
    path: str,
    exp: Experiment,
    names: list[str],
    values: np.ndarray,
    *,
    duration: float,
    fps: int = 50,
    markers: tuple[str, ...] = ("foot_a", "hip", "foot_b", "torso"),
    deg: Degradation = CAMERA,
    width: int = 320,
    height: int = 240,
    seed: int = 0,
) -> Clip:
    """Simulates `exp` with `names` = `values`, draws it with markers, degrades it and writes an
    MP4 (H.264, yuv420p) with one presentation time per kept frame."""
    import av

    t_all = np.arange(round(duration * fps) + 1) / fps
    q, feet, _, _, status = trajectory(exp, np.asarray(values, dtype=float)[None, :], names, t_all)
    if status[0] != "ok":
        raise ValueError(f"the clip's experiment fails ({status[0]}) within {duration} s")
    params = exp.params.replace(**{k: float(v) for k, v in zip(names, values) if k in exp.params.to_dict()})
    renderer = WalkerRenderer(params, draw_decorator="torso" in markers, width=width, height=height)
    hips = np.array([renderer.points(qk)["hip"] for qk in q[0]])
    camera_s = float(np.mean(hips @ renderer.tangent))
    camera = camera_s * renderer.tangent
    warp = camera_warp(width, height, deg)
    radius = 2.0 * max(2.0, 0.025 * renderer.leg_length * renderer.scale)
    rng = np.random.default_rng(seed)
    kept = [k for k in range(len(t_all)) if k not in set(deg.drop)]
    px = np.full((len(kept), len(markers), 2), np.nan)
    container = av.open(path, "w", format="mp4")
    stream = container.add_stream("libx264", rate=fps)
    stream.width, stream.height, stream.pix_fmt = width, height, "yuv420p"
    stream.codec_context.time_base = Fraction(1, fps)
    stream.options = {"crf": str(deg.crf), "preset": "veryfast"}
    for row, k in enumerate(kept):
        renderer.frame(q[0, k], feet[0, k], camera_s=camera_s)
        pts = renderer.points(q[0, k])
        for m, name in enumerate(markers):
            at = renderer.to_pixels(pts[name], camera)
            covered = (
                deg.hidden is not None
                and deg.hidden[0] == name
                and deg.hidden[1] <= t_all[k] <= deg.hidden[2]
            )
            # A white backing ring, as on printed markers: the colour bleeds (blur, 4:2:0
            # chroma) into the same neutral surround on every side, so the centroid stays put.
            renderer.canvas.disk(at, radius + RING, COVER if covered else (255, 255, 255))
            if not covered:
                renderer.canvas.disk(at, radius, MARKER_COLORS[name])
            if not covered:
                px[row, m] = _project(warp, at)
        frame = av.VideoFrame.from_ndarray(
            _apply_camera(renderer.canvas.image, warp, deg, rng), format="rgb24"
        )
        frame.pts, frame.time_base = k, Fraction(1, fps)
        for packet in stream.encode(frame):
            container.mux(packet)
    for packet in stream.encode():
        container.mux(packet)
    container.close()
    return Clip(path, t_all[kept], q[0, kept], list(markers), px, renderer, camera_s, warp, deg)


def render_board(
    clip: Clip, pattern: tuple[int, int], square: float, corner: tuple[float, float], seed: int = 1
) -> np.ndarray:
    """The calibration shot of a clip's camera: a level checkerboard with `pattern` = (cols,
    rows) inner corners of `square` [m] in the walking plane, its top-left outer corner at the
    world point `corner` [m], seen through the same camera (roll, keystone, blur, noise)."""
    r = clip.renderer
    r.frame(clip.q[0], (1, 1), camera_s=clip.camera_s)
    image = r.canvas.image.copy()
    camera = clip.camera_s * r.tangent
    # 4 × 4 samples per pixel: anti-aliased edges, so the corners carry sub-pixel information.
    ss = 4
    ys, xs = np.mgrid[0 : r.height * ss, 0 : r.width * ss].astype(float) / ss + 0.5 / ss
    wx = (xs - r.anchor_px[0]) / r.scale + camera[0] - corner[0]
    wy = corner[1] - (-(ys - r.anchor_px[1]) / r.scale + camera[1])
    cols, rows = pattern[0] + 1, pattern[1] + 1
    inside = (wx >= 0) & (wx < cols * square) & (wy >= 0) & (wy < rows * square)
    dark = inside & ((np.floor(wx / square) + np.floor(wy / square)) % 2 == 0)
    # A white margin of one square around the board, as printed boards have.
    margin = (wx >= -square) & (wx < (cols + 1) * square) & (wy >= -square) & (wy < (rows + 1) * square)

    def coverage(sel: np.ndarray) -> np.ndarray:
        return sel.reshape(r.height, ss, r.width, ss).mean(axis=(1, 3))[..., None]

    white, black = coverage(margin & ~dark), coverage(dark)
    image = (image * (1 - white - black) + 255 * white + 20 * black + 0.5).astype(np.uint8)
    return _apply_camera(image, clip.warp, clip.deg, np.random.default_rng(seed))
