"""Marker tracks from a video: the measurement CSV of :mod:`stepladder_env.analysis.identify`.

Markers are coloured disks on the walker's points of MODEL.md §1 (foot A, hip, foot B, the
decorator's COM), one colour each (:data:`MARKER_COLORS`; any hue far from the scene works,
``--marker-color`` sets others). The steps, each a function:

1. :func:`read_video`: the frames and their times from the container's time base (PyAV: the
   presentation time of every decoded frame, so a dropped frame is a gap in time, not a shift).
2. :func:`detect_markers`: per frame and marker, the blobs of the marker's hue (OpenCV HSV
   threshold and connected components) with intensity-weighted sub-pixel centroids.
3. :func:`track_markers`: frame to frame, each marker takes the blob nearest to where its last
   two positions predict it (constant velocity), inside a gate; no blob there is a gap (NaN),
   so a hidden marker or a stray blob of the same hue does not corrupt the track.
4. A :class:`PlaneCamera` (pixels → metres in the walking plane, a homography) from a
   checkerboard in the plane (:func:`camera_from_board`, which also removes perspective), from
   two pixels of the ground line a known distance apart (:func:`camera_from_ground`), or from
   the leg length and the first frame's feet on the ground (:func:`camera_from_leg`).
5. :func:`tracks_to_measurements`: world positions with foot A of the first tracked frame at
   the origin, times from that frame: the CSV that :func:`identify.write_measurements` writes.

Pixel coordinates here are continuous: pixel (i, j) covers [j, j + 1] × [i, i + 1], its centre
is (j + 0.5, i + 0.5), as :class:`stepladder_env.rendering.Canvas` draws.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from stepladder_env.analysis.identify import MARKER_COLUMNS, Measurements

MARKERS = ("foot_a", "hip", "foot_b", "torso")
RGB = tuple[int, int, int]
#: Marker colours: hues far from the renderer's legs (blue 218°, orange 33°), decorator
#: (purple 283°), ground (brown, unsaturated) and start post (red 0°).
MARKER_COLORS: dict[str, RGB] = {
    "foot_a": (160, 255, 0),  # chartreuse, 82°
    "hip": (255, 0, 200),  # magenta, 313°
    "foot_b": (0, 220, 255),  # cyan, 188°
    "torso": (0, 255, 120),  # spring green, 148°
}
#: Detection thresholds: hue within ± HUE_TOLERANCE [deg] of the marker's, saturation and
#: value above these [0, 255]; a blob needs MIN_AREA pixels.
HUE_TOLERANCE = 16.0
MIN_SATURATION = 110
MIN_VALUE = 110
MIN_AREA = 6
#: A blob below this fraction of the marker's median area so far is partly covered: a gap.
PARTIAL = 0.8
#: Fewest frames a fit can use (the start state alone has four unknowns, rates by differences).
MIN_FRAMES = 8


@dataclass
class Video:
    """Frames (T, H, W, 3) uint8 RGB and their presentation times t (T,) [s]."""

    frames: np.ndarray
    t: np.ndarray
    path: str = ""


def read_video(path: str) -> Video:
    """Every frame of the first video stream of `path` with its time (pts × time base).

    Raises FileNotFoundError for a missing file and ValueError for a file that is not a video
    or has no decodable frame.
    """
    import av

    try:
        container = av.open(path)
    except FileNotFoundError:
        raise
    except (av.error.FFmpegError, OSError) as e:
        raise ValueError(f"{path}: not a video ({e})") from None
    with container:
        if not container.streams.video:
            raise ValueError(f"{path}: not a video (no video stream)")
        stream = container.streams.video[0]
        frames, times = [], []
        try:
            for k, frame in enumerate(container.decode(stream)):
                frames.append(frame.to_ndarray(format="rgb24"))
                # No pts (raw streams): the nominal rate.
                times.append(float(frame.time) if frame.pts is not None else k / float(stream.average_rate))
        except av.error.FFmpegError as e:
            raise ValueError(f"{path}: not a video (decoding failed: {e})") from None
    if not frames:
        raise ValueError(f"{path}: not a video (no frame could be decoded)")
    t = np.array(times)
    order = np.argsort(t, kind="stable")
    return Video(np.stack(frames)[order], t[order] - t[order[0]], path)


def _hue_deg(rgb: RGB) -> float:
    r, g, b = (c / 255 for c in rgb)
    mx, mn = max(r, g, b), min(r, g, b)
    if mx == mn:
        raise ValueError(f"marker colour {rgb} has no hue (grey); choose a saturated colour")
    d = mx - mn
    h = (g - b) / d % 6 if mx == r else (b - r) / d + 2 if mx == g else (r - g) / d + 4
    return 60.0 * h


def detect_markers(frame: np.ndarray, colors: dict[str, RGB]) -> dict[str, np.ndarray]:
    """Blobs of each marker colour in one RGB frame: name → (K, 3) rows (x, y, area) [px],
    largest first; (x, y) is the blob's centroid weighted by saturation × value."""
    import cv2

    hsv = cv2.cvtColor(frame, cv2.COLOR_RGB2HSV_FULL).astype(np.float32)
    hue = hsv[..., 0] * (360.0 / 256.0)
    weight = hsv[..., 1] * hsv[..., 2] / (255.0 * 255.0)
    bright = (hsv[..., 1] >= MIN_SATURATION) & (hsv[..., 2] >= MIN_VALUE)
    ys, xs = np.mgrid[0 : frame.shape[0], 0 : frame.shape[1]].astype(np.float32) + 0.5
    out = {}
    for name, rgb in colors.items():
        dh = np.abs((hue - _hue_deg(rgb) + 180.0) % 360.0 - 180.0)
        mask = (bright & (dh <= HUE_TOLERANCE)).astype(np.uint8)
        n, labels, stats, _ = cv2.connectedComponentsWithStats(mask, connectivity=8)
        rows = []
        for k in range(1, n):
            area = stats[k, cv2.CC_STAT_AREA]
            if area < MIN_AREA:
                continue
            x0, y0 = stats[k, cv2.CC_STAT_LEFT], stats[k, cv2.CC_STAT_TOP]
            box = np.s_[y0 : y0 + stats[k, cv2.CC_STAT_HEIGHT], x0 : x0 + stats[k, cv2.CC_STAT_WIDTH]]
            w = weight[box] * (labels[box] == k)
            sw = float(w.sum())
            rows.append((float((w * xs[box]).sum()) / sw, float((w * ys[box]).sum()) / sw, area))
        rows.sort(key=lambda r: -r[2])
        out[name] = np.array(rows, dtype=float).reshape(-1, 3)
    return out


@dataclass
class Tracks:
    """Pixel tracks: times t (T,) [s] and positions px (T, M, 2) of the markers `names`, NaN
    where a marker was not found (hidden, or no blob inside the gate)."""

    t: np.ndarray
    names: list[str]
    px: np.ndarray

    def of(self, name: str) -> np.ndarray:
        return self.px[:, self.names.index(name)]


def track_markers(video: Video, colors: dict[str, RGB], gate: float | None = None) -> Tracks:
    """Frame-to-frame tracks of the markers in `colors` (see the module docstring).

    `gate` [px]: how far from its predicted position a marker may be found (default: 6 % of
    the frame's diagonal). Raises ValueError when no marker is found in any frame, when one of
    the markers never is, or when fewer than MIN_FRAMES frames have all markers' first
    detections.
    """
    if len(video.t) < MIN_FRAMES:
        raise ValueError(f"{video.path}: too few frames ({len(video.t)}); need at least {MIN_FRAMES}")
    h, w = video.frames.shape[1:3]
    gate = 0.06 * math.hypot(h, w) if gate is None else gate
    names = list(colors)
    px = np.full((len(video.t), len(names), 2), np.nan)
    areas: list[list[float]] = [[] for _ in names]
    for k, frame in enumerate(video.frames):
        blobs = detect_markers(frame, colors)
        for m, name in enumerate(names):
            cand = blobs[name]
            if len(cand) == 0:
                continue
            seen = np.nonzero(~np.isnan(px[:k, m, 0]))[0]
            if len(seen) == 0:
                px[k, m] = cand[0, :2]  # the first sighting: the largest blob
                areas[m].append(cand[0, 2])
                continue
            last = px[seen[-1], m]
            pred = last
            if len(seen) >= 2:
                prev = px[seen[-2], m]
                dt_prev = video.t[seen[-1]] - video.t[seen[-2]]
                pred = last + (last - prev) * (video.t[k] - video.t[seen[-1]]) / dt_prev
            d = np.hypot(*(cand[:, :2] - pred).T)
            j = int(np.argmin(d))
            # The gate widens with the time since the last sighting (a marker back from hiding).
            # A blob much smaller than the marker usually is: partly covered (by another
            # marker passing in front), its centroid pulled off; a gap, not a wrong sample.
            if d[j] <= gate * max(1.0, (k - seen[-1]) / 2) and cand[j, 2] >= PARTIAL * np.median(areas[m]):
                px[k, m] = cand[j, :2]
                areas[m].append(cand[j, 2])
    found = ~np.isnan(px[..., 0])
    if not found.any():
        raise ValueError(
            f"{video.path}: no markers found in any of {len(video.t)} frames (looked for "
            + ", ".join(f"{n} {colors[n]}" for n in names)
            + ")"
        )
    never = [n for m, n in enumerate(names) if not found[:, m].any()]
    if never:
        raise ValueError(
            f"{video.path}: marker(s) {never} not found in any frame (colours {[colors[n] for n in never]})"
        )
    first = int(np.argmax(found.all(axis=1))) if found.all(axis=1).any() else None
    if first is None or len(video.t) - first < MIN_FRAMES:
        raise ValueError(
            f"{video.path}: too few tracked frames: all markers are seen together from frame "
            f"{first} of {len(video.t)}; need at least {MIN_FRAMES}"
        )
    return Tracks(video.t[first:] - video.t[first], names, px[first:])


@dataclass
class PlaneCamera:
    """Pixels → metres in the walking plane: homogeneous world = H · (x, y, 1), the world frame
    of MODEL.md §1 (x forward, y up) up to a shift, which :func:`tracks_to_measurements` fixes."""

    H: np.ndarray
    how: str

    def to_world(self, px: np.ndarray) -> np.ndarray:
        p = np.asarray(px, dtype=float)
        hom = np.concatenate([p, np.ones(p.shape[:-1] + (1,))], axis=-1) @ self.H.T
        return hom[..., :2] / hom[..., 2:]

    def to_pixels(self, world: np.ndarray) -> np.ndarray:
        return PlaneCamera(np.linalg.inv(self.H), self.how).to_world(world)

    def shifted(self, origin_world: np.ndarray) -> PlaneCamera:
        shift = np.array([[1.0, 0.0, -origin_world[0]], [0.0, 1.0, -origin_world[1]], [0.0, 0.0, 1.0]])
        return PlaneCamera(shift @ self.H, self.how)


def _similarity(scale: float, angle: float) -> np.ndarray:
    """Pixels (y down) → metres (y up), scaled and turned counter-clockwise by `angle` [rad]."""
    c, s = math.cos(angle), math.sin(angle)
    flip = np.diag([1.0, -1.0, 1.0])
    rot = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    return np.diag([scale, scale, 1.0]) @ rot @ flip


def camera_from_ground(p1: np.ndarray, p2: np.ndarray, length: float, slope: float) -> PlaneCamera:
    """Two pixels p1 (behind) and p2 (ahead) on the ground line, `length` [m] apart; the ground
    falls at `slope` [rad] in the world (MODEL.md §1)."""
    d = np.asarray(p2, dtype=float) - np.asarray(p1, dtype=float)
    dist = float(np.hypot(*d))
    if not (length > 0 and dist > 0):
        raise ValueError(
            f"ground points {p1}, {p2} and length {length} m: need two distinct points, length > 0"
        )
    seen = math.atan2(-d[1], d[0])  # the ground's direction in y-up pixels
    return PlaneCamera(_similarity(length / dist, -slope - seen), "ground line")


def camera_from_leg(tracks: Tracks, leg_length: float, slope: float) -> PlaneCamera:
    """The scale from the leg length (median foot A–hip distance [px] = `leg_length` [m]) and
    the ground's direction from foot A to foot B in the first tracked frame (both feet down)."""
    need = {"foot_a", "hip", "foot_b"} - set(tracks.names)
    if need:
        raise ValueError(
            f"the leg-length camera needs the markers {sorted(need)}; give --ground-px or --board"
        )
    leg_px = float(np.nanmedian(np.hypot(*(tracks.of("hip") - tracks.of("foot_a")).T)))
    p1, p2 = tracks.of("foot_a")[0], tracks.of("foot_b")[0]
    span_px = float(np.hypot(*(p2 - p1)))
    cam = camera_from_ground(p1, p2, span_px * leg_length / leg_px, slope)
    return PlaneCamera(cam.H, "leg length")


def find_board(image: np.ndarray, pattern: tuple[int, int]) -> np.ndarray:
    """Sub-pixel inner corners (cols·rows, 2) [px] of a checkerboard with `pattern` = (cols,
    rows) inner corners in an RGB image; ValueError when OpenCV does not find it."""
    import cv2

    grey = cv2.cvtColor(np.ascontiguousarray(image), cv2.COLOR_RGB2GRAY)
    ok, corners = cv2.findChessboardCorners(grey, pattern)
    if not ok:
        raise ValueError(f"no {pattern[0]}x{pattern[1]} checkerboard (inner corners) found in the image")
    crit = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 50, 1e-4)
    corners = cv2.cornerSubPix(grey, corners, (5, 5), (-1, -1), crit)
    return corners.reshape(-1, 2).astype(float) + 0.5


def camera_from_board(image: np.ndarray, pattern: tuple[int, int], square: float) -> PlaneCamera:
    """The homography from a checkerboard held level in the walking plane (rows horizontal):
    pixels → metres, perspective included. `square` [m]: the side of one square."""
    import cv2

    corners = find_board(image, pattern)
    cols, rows = pattern
    j, i = np.meshgrid(np.arange(cols), np.arange(rows))
    board = np.column_stack([j.ravel(), i.ravel()]).astype(float) * square
    # OpenCV orders corners row by row from either end; orient so that board x runs with
    # pixel x and board y with pixel y (a level board seen upright).
    if corners[-1, 0] < corners[0, 0]:
        corners = corners[::-1]
    H, _ = cv2.findHomography(corners, board)
    if H is None:
        raise ValueError("checkerboard corners give no homography")
    return PlaneCamera(np.diag([1.0, -1.0, 1.0]) @ H, "checkerboard")


def tracks_to_measurements(tracks: Tracks, camera: PlaneCamera, origin_frames: int = 3) -> Measurements:
    """World marker columns (MODEL.md §1 names) with foot A at the origin: its mean over the
    first `origin_frames` tracked frames (the stance foot in this project's clips)."""
    world = camera.to_world(tracks.px)
    if "foot_a" in tracks.names:
        origin = np.nanmean(world[:origin_frames, tracks.names.index("foot_a")], axis=0)
    else:
        origin = np.zeros(2)
    world = world - origin
    cols = {}
    for m, name in enumerate(tracks.names):
        cols[f"{name}_x"], cols[f"{name}_y"] = world[:, m, 0], world[:, m, 1]
    assert set(cols) <= set(MARKER_COLUMNS)
    return Measurements(tracks.t.copy(), cols)
