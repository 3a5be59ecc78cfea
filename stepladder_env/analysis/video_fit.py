"""Parameters from a video: what the camera leaves unknown is fitted with the parameters.

A video gives marker tracks (:mod:`stepladder_env.analysis.video`), not the experiment's start
state nor the decorator's motion. Both become unknowns of the least squares of
:func:`identify.identify` beside the chosen parameters:

- the start state in the first tracked frame (:data:`identify.MODE_STATE_KEYS` of its support
  mode): θ1, θ2 from the markers by geometry (θ = atan2(Δx, Δy) of foot → hip, MODEL.md §1),
  their rates by a straight-line fit over the first frames (finite differences that average the
  pixel noise), as the initial guesses;
- the decorator motion θ3(t) = offset + amp sin(omega t + phase) (its Fourier terms), guessed
  from the tracked θ3 (hip → decorator marker) by a frequency scan with linear least squares
  for offset and the sine and cosine amplitudes at each frequency.

The report keeps the identifiability analysis (singular values, the weakest combination) and
the 95 % intervals of :class:`identify.Fit`, widened for residuals correlated in time
(``identify(serial=True)``): a marker's sub-pixel centroid bias (≈ 0.1 px, from blur and the
codec's chroma subsampling) lasts over many frames, so the residuals are not white and the plain
s²(JᵀJ)⁻¹ would claim intervals tighter than the errors measured on rendered clips.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from stepladder_env.analysis import identify as idf
from stepladder_env.analysis import video as vid

#: Frames whose straight-line fit gives the start angles and rates.
START_FRAMES = 5


def angles_from_markers(meas: idf.Measurements) -> dict[str, np.ndarray]:
    """θ1, θ2, θ3 (T,) [rad] from the world marker columns present (NaN where missing)."""
    c = meas.columns

    def angle(frm: str, to: str) -> np.ndarray | None:
        if f"{frm}_x" not in c or f"{to}_x" not in c:
            return None
        return np.arctan2(c[f"{to}_x"] - c[f"{frm}_x"], c[f"{to}_y"] - c[f"{frm}_y"])

    pairs = {"theta1": ("foot_a", "hip"), "theta2": ("foot_b", "hip"), "theta3": ("hip", "torso")}
    out = {}
    for k, (frm, to) in pairs.items():
        a = angle(frm, to)
        if a is not None:
            out[k] = a
    return out


def start_guess(t: np.ndarray, series: np.ndarray, frames: int = START_FRAMES) -> tuple[float, float]:
    """Value at t = 0 and rate of a straight line through the first `frames` valid samples."""
    ok = np.nonzero(~np.isnan(series))[0][:frames]
    if len(ok) < 2:
        raise ValueError(f"too few tracked samples for the start state ({len(ok)}); need 2")
    rate, value = np.polyfit(t[ok], series[ok], 1)
    return float(value), float(rate)


def decorator_guess(t: np.ndarray, theta3: np.ndarray) -> dict[str, float]:
    """offset, amp, omega, phase of the single-harmonic θ3(t) closest to the samples."""
    ok = ~np.isnan(theta3)
    t, y = t[ok], theta3[ok]
    span = float(t[-1] - t[0])
    if len(t) < 5 or span <= 0:
        raise ValueError("too few decorator samples to guess its motion")
    # From a quarter period over the clip up to the Nyquist rate of its frames.
    omegas = np.linspace(0.5 * math.pi / span, math.pi / float(np.median(np.diff(t))), 600)
    best: tuple[float, dict[str, float]] | None = None
    for w in omegas:
        basis = np.column_stack([np.ones_like(t), np.sin(w * t), np.cos(w * t)])
        coef, *_ = np.linalg.lstsq(basis, y, rcond=None)
        rss = float(np.sum((basis @ coef - y) ** 2))
        if best is None or rss < best[0]:
            amp, phase = math.hypot(coef[1], coef[2]), math.atan2(coef[2], coef[1])
            best = (rss, {"offset": float(coef[0]), "amp": amp, "omega": float(w), "phase": phase})
    assert best is not None
    return best[1]


@dataclass
class VideoFit:
    tracks: vid.Tracks
    camera: vid.PlaneCamera
    meas: idf.Measurements
    exp: idf.Experiment
    guess: dict[str, float]
    fit: idf.Fit


def unknowns(meas: idf.Measurements, exp: idf.Experiment, fit_params: list[str]) -> dict[str, float]:
    """The fit's unknowns with their initial guesses: `fit_params` at the experiment's values,
    the start state of its mode and, with a decorator marker, the decorator's Fourier terms."""
    pd = exp.params.to_dict()
    guess = {k: (pd[k] if k in pd else float(exp.decorator.get(k, 0.0))) for k in fit_params}
    ang = angles_from_markers(meas)
    for key in idf.MODE_STATE_KEYS[exp.mode]:
        series = ang.get("theta1" if key.startswith("theta1") else "theta2")
        if series is None:
            raise ValueError(f"the start state {key} needs the markers of that leg (foot and hip)")
        value, rate = start_guess(meas.t, series)
        guess[key] = rate if "_dot_" in key else value
    if "theta3" in ang and exp.params.m_torso > 0:
        for k, v in decorator_guess(meas.t, ang["theta3"]).items():
            guess.setdefault(k, v)
    return guess


def fit_video(
    path: str,
    exp: idf.Experiment,
    fit_params: list[str],
    *,
    markers: tuple[str, ...] = vid.MARKERS,
    colors: dict[str, vid.RGB] | None = None,
    board: tuple[np.ndarray, tuple[int, int], float] | None = None,
    ground: tuple[np.ndarray, np.ndarray, float] | None = None,
    csv_out: str | None = None,
    sigma_marker: float = 2e-3,
) -> VideoFit:
    """Tracks `markers` in the video at `path`, maps them to metres (a checkerboard image
    `board` = (image, (cols, rows), square [m]); else two ground pixels and their distance
    [m]; else the leg length of exp.params), writes the measurement CSV to `csv_out` and fits
    `fit_params` with the start state and the decorator motion (module docstring)."""
    video = vid.read_video(path)
    palette = colors or vid.MARKER_COLORS
    tracks = vid.track_markers(video, {m: palette[m] for m in markers})
    slope = exp.params.slope
    if board is not None:
        camera = vid.camera_from_board(*board)
    elif ground is not None:
        camera = vid.camera_from_ground(ground[0], ground[1], ground[2], slope)
    else:
        camera = vid.camera_from_leg(tracks, exp.params.l, slope)
    meas = vid.tracks_to_measurements(tracks, camera)
    if csv_out:
        idf.write_measurements(csv_out, meas)
    q0 = np.asarray(exp.q0, dtype=float).copy()
    q0[:2] = 0.0  # foot A at the origin (tracks_to_measurements)
    exp = replace(exp, q0=q0)
    guess = {**unknowns(meas, exp, fit_params), **{k: 0.0 for k in idf.FRAME_KEYS}}
    names = list(guess)
    fit = idf.identify(
        meas, exp, names, np.array([guess[k] for k in names]), sigma_marker=sigma_marker, serial=True
    )
    return VideoFit(tracks, camera, meas, exp, guess, fit)


@dataclass
class DemoCase:
    """A rendered test clip and what its user knows: the true experiment and values (truth),
    the markers, the camera's faults, the calibration, and the fit's starting model."""

    name: str
    exp: idf.Experiment
    truth: dict[str, float]
    markers: tuple[str, ...]
    deg: object
    duration: float
    #: (pattern, square [m], top-left corner [m]) of the calibration board, or None: leg length.
    board: tuple[tuple[int, int], float, tuple[float, float]] | None
    user: idf.Experiment
    fit_params: list[str]


def demo_cases() -> list[DemoCase]:
    """The 5-DOF ladder rocked by its decorator from rest in DS and a passive Goswami compass
    step, each through a cheap camera (:data:`marker_video.CAMERA`: roll, keystone, blur,
    noise, H.264) with a dropped-frame gap and foot B covered for a while; each camera
    calibrated by a checkerboard shot (the keystone bends lengths by ~1 %, which a leg-length
    scale cannot undo and which biases the ladder's amp and start angle beyond their
    intervals)."""
    from stepladder_env._core import Params
    from stepladder_env.analysis.marker_video import CAMERA

    ladder = idf.Experiment(
        Params.preset("stepladder"),
        "DS",
        np.array([0.0, 0.0, 0.35, -0.35, 0.0]),
        np.zeros(5),
        decorator={"offset": 0.0, "amp": 0.6, "omega": 8.0, "phase": 0.0},
    )
    compass, _ = idf.demo_experiment()
    return [
        DemoCase(
            "ladder",
            ladder,
            {"m_torso": 20.0, "offset": 0.0, "amp": 0.6, "omega": 8.0, "phase": 0.0, "theta1_0": 0.35},
            vid.MARKERS,
            replace(CAMERA, drop=(7, 15, 16), hidden=("foot_b", 0.30, 0.42)),
            0.8,
            ((9, 6), 0.12, (-0.25, 1.35)),
            idf.Experiment(Params.preset("stepladder").replace(m_torso=16.0), "DS"),
            ["m_torso"],
        ),
        DemoCase(
            "compass",
            compass,
            {
                "m_hip": 10.0,
                "a": 0.5,
                "theta1_0": -0.2187,
                "theta2_0": 0.3234,
                "theta1_dot_0": 1.0918,
                "theta2_dot_0": 0.3772,
            },
            ("foot_a", "hip", "foot_b"),
            replace(CAMERA, drop=(5, 12, 13), hidden=("foot_b", 0.45, 0.55)),
            0.7,
            ((9, 6), 0.1, (-0.6, 0.95)),
            idf.Experiment(Params.preset("goswami").replace(g=9.8, m_hip=7.0, a=0.4), "A", gait="compass"),
            ["m_hip", "a"],
        ),
    ]


@dataclass
class DemoResult:
    case: DemoCase
    clip: object
    board_image: np.ndarray | None
    result: VideoFit
    #: RMS and largest distance [px] of the tracked markers from the drawn ones.
    track_rms: float
    track_max: float


def run_case(case: DemoCase, folder: str) -> DemoResult:
    """Renders the case's clip (and board) into `folder`, tracks and fits it."""
    import os

    from stepladder_env.analysis import marker_video as mv

    names = list(case.truth)
    path = os.path.join(folder, f"{case.name}.mp4")
    clip = mv.render_clip(
        path,
        case.exp,
        names,
        np.array([case.truth[k] for k in names]),
        duration=case.duration,
        markers=case.markers,
        deg=case.deg,
    )
    board = None
    image = None
    if case.board is not None:
        pattern, square, corner = case.board
        image = mv.render_board(clip, pattern, square, corner)
        board = (image, pattern, square)
    res = fit_video(
        path,
        case.user,
        case.fit_params,
        markers=case.markers,
        board=board,
        csv_out=os.path.join(folder, f"{case.name}.csv"),
    )
    truth_px = clip.px[len(clip.px) - len(res.tracks.t) :]
    d = np.hypot(*(res.tracks.px - truth_px).T)
    return DemoResult(case, clip, image, res, float(np.sqrt(np.nanmean(d**2))), float(np.nanmax(d)))


def table(results: list[DemoResult]) -> str:
    """Markdown: true vs estimated values with their 95 % intervals, per clip."""
    lines = ["| clip | unknown | true | estimated | 95 % interval | inside |", "|---|---|---|---|---|---|"]
    for r in results:
        f = r.result.fit
        for k, x, c in zip(f.names, f.x, f.ci95):
            true = r.case.truth.get(k)
            inside = "" if true is None else ("yes" if abs(x - true) <= c else "**no**")
            shown = "–" if true is None else f"{true:.4g}"
            lines.append(f"| {r.case.name} | `{k}` | {shown} | {x:.4g} | ± {c:.2g} | {inside} |")
    return "\n".join(lines)


def draw_detections(frame: np.ndarray, px: np.ndarray, names: list[str]) -> np.ndarray:
    """The frame with a ring and the name at each tracked marker (NaN: not drawn)."""
    import cv2

    out = cv2.resize(frame, None, fx=2, fy=2, interpolation=cv2.INTER_NEAREST)
    for p, name in zip(px, names):
        if np.isnan(p).any():
            continue
        c = (round(2 * p[0] - 0.5), round(2 * p[1] - 0.5))
        cv2.circle(out, c, 16, (0, 0, 0), 2, cv2.LINE_AA)
        cv2.drawMarker(out, c, (0, 0, 0), cv2.MARKER_CROSS, 8, 1)
        cv2.putText(
            out, name, (c[0] + 18, c[1] + 5), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (0, 0, 0), 1, cv2.LINE_AA
        )
    return out


def video_demo(folder: str) -> list[DemoResult]:
    """Both demo clips rendered, tracked and fitted in `folder`: the clips, their CSVs, the
    compass board shot, a frame with the detected markers, a fitted-over-tracked plot per clip
    and the table of true vs estimated values (``video_identify.md``)."""
    import os

    import imageio.v3 as iio

    os.makedirs(folder, exist_ok=True)
    results = [run_case(c, folder) for c in demo_cases()]
    for r in results:
        video = vid.read_video(r.clip.path)
        k = int(np.argmin(np.abs(video.t - r.case.deg.hidden[1] - 0.04)))
        k = min(k, len(r.result.tracks.t) - 1)
        iio.imwrite(
            os.path.join(folder, f"video_frame_{r.case.name}.png"),
            draw_detections(video.frames[k], r.result.tracks.px[k], r.result.tracks.names),
        )
        if r.board_image is not None:
            iio.imwrite(os.path.join(folder, f"{r.case.name}_board.png"), r.board_image)
        idf.plot_fit(
            r.result.meas,
            r.result.exp,
            r.result.fit,
            os.path.join(folder, f"video_fit_{r.case.name}.png"),
            None,
        )
    with open(os.path.join(folder, "video_identify.md"), "w") as f:
        f.write(table(results) + "\n\n")
        for r in results:
            f.write(
                f"- {r.case.name}: {len(r.result.tracks.t)} tracked frames, markers within "
                f"{r.track_rms:.2f} px RMS ({r.track_max:.2f} px at most) of where they were drawn; "
                f"camera from the {r.result.camera.how}; {r.result.fit.report().splitlines()[-1]}.\n"
            )
    return results
