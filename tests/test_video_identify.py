"""Identification from a video (issue 17): clips the project renders itself, with markers,
degraded as a camera would, tracked and fitted; the bad inputs a camera user can give."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from stepladder_env.analysis import identify as idf
from stepladder_env.analysis import marker_video as mv
from stepladder_env.analysis import video as vid
from stepladder_env.analysis import video_fit as vf

CASES = {c.name: c for c in vf.demo_cases()}


@pytest.fixture(scope="module", params=sorted(CASES))
def demo(request, tmp_path_factory) -> vf.DemoResult:
    return vf.run_case(CASES[request.param], str(tmp_path_factory.mktemp(request.param)))


def test_the_fit_recovers_the_true_values_within_its_intervals(demo):
    fit = demo.result.fit
    assert fit.status == ["ok"]
    for k, true in demo.case.truth.items():
        x, c = fit.x[fit.names.index(k)], fit.ci95[fit.names.index(k)]
        assert abs(x - true) <= c, f"{demo.case.name}: {k} = {x:.5g} ± {c:.2g}, true {true}\n{fit.report()}"
    # The start state and the decorator motion were unknowns, not given.
    assert {"theta1_0"} <= set(fit.names)
    if "torso" in demo.case.markers:
        assert set(idf.DECORATOR_KEYS) <= set(fit.names)
    assert demo.result.guess["m_torso" if "torso" in demo.case.markers else "m_hip"] != demo.case.truth.get(
        "m_torso", demo.case.truth.get("m_hip")
    )


def test_markers_are_tracked_to_sub_pixel_accuracy(demo):
    assert demo.track_rms < 0.7, demo.track_rms


def test_a_hidden_marker_is_a_gap_and_its_track_resumes(demo):
    name, t0, t1 = demo.case.deg.hidden
    tracks = demo.result.tracks
    gap = np.isnan(tracks.of(name)[:, 0])
    hidden = (tracks.t >= t0 - 1e-9) & (tracks.t <= t1 + 1e-9)
    assert hidden.any() and np.array_equal(gap, hidden)
    assert not gap[tracks.t > t1].any()
    # The others are seen except where a marker passes in front of another (the compass's
    # foot B over foot A at mid-swing: a partly covered blob is a gap, not a pulled centroid).
    for m in tracks.names:
        if m != name:
            assert np.isnan(tracks.of(m)[:, 0]).mean() < 0.15, m


def test_dropped_frames_are_gaps_in_the_container_times(demo):
    dt = np.diff(demo.result.tracks.t)
    period = 1 / 50
    assert np.allclose(dt[dt < 1.5 * period], period, atol=1e-6)
    gaps = np.round(dt[dt > 1.5 * period] / period).astype(int)
    # drop=(7, 15, 16) or (5, 12, 13): one single and one double drop.
    assert sorted(gaps.tolist()) == [2, 3]


def test_the_written_csv_is_the_fitted_measurement(demo):
    csv = demo.clip.path[: -len(".mp4")] + ".csv"
    back = idf.load_measurements(csv)
    meas = demo.result.meas
    assert np.allclose(back.t, meas.t, atol=1e-6)
    for c in meas.names:
        assert np.allclose(back.columns[c], meas.columns[c], rtol=1e-6, atol=1e-9, equal_nan=True)


def test_the_leg_length_camera_without_perspective(tmp_path):
    """No checkerboard: the scale from the leg length, the ground from the first frame's feet,
    through a rolled, blurred, noisy, compressed camera (no keystone: see demo_cases)."""
    case = CASES["ladder"]
    case = replace(case, deg=replace(case.deg, perspective=0.0), board=None)
    r = vf.run_case(case, str(tmp_path))
    assert r.result.camera.how == "leg length"
    fit = r.result.fit
    for k, true in case.truth.items():
        x, c = fit.x[fit.names.index(k)], fit.ci95[fit.names.index(k)]
        assert abs(x - true) <= c, f"{k} = {x:.5g} ± {c:.2g}, true {true}\n{fit.report()}"


def test_the_ground_line_camera_maps_its_points():
    cam = vid.camera_from_ground(np.array([10.0, 100.0]), np.array([110.0, 110.0]), 2.0, 0.05)
    w = cam.to_world(np.array([[10.0, 100.0], [110.0, 110.0]]))
    d = w[1] - w[0]
    assert np.hypot(*d) == pytest.approx(2.0)
    assert np.arctan2(d[1], d[0]) == pytest.approx(-0.05)
    assert np.allclose(cam.to_pixels(w), [[10.0, 100.0], [110.0, 110.0]])


def _write_plain_video(path, frames: int, color=(236, 241, 250)) -> None:
    import av

    with av.open(str(path), "w", format="mp4") as c:
        s = c.add_stream("libx264", rate=25)
        s.width, s.height, s.pix_fmt = 64, 48, "yuv420p"
        for _ in range(frames):
            img = np.zeros((48, 64, 3), np.uint8) + np.array(color, np.uint8)
            for p in s.encode(av.VideoFrame.from_ndarray(img, format="rgb24")):
                c.mux(p)
        for p in s.encode():
            c.mux(p)


def test_no_markers_found_is_named(tmp_path):
    path = tmp_path / "empty.mp4"
    _write_plain_video(path, 12)
    with pytest.raises(ValueError, match="no markers found"):
        vid.track_markers(vid.read_video(str(path)), vid.MARKER_COLORS)


def test_too_few_frames_is_named(tmp_path):
    path = tmp_path / "short.mp4"
    _write_plain_video(path, 4)
    with pytest.raises(ValueError, match=r"too few frames \(4\)"):
        vid.track_markers(vid.read_video(str(path)), vid.MARKER_COLORS)


def test_a_file_that_is_not_a_video_is_named(tmp_path):
    path = tmp_path / "notes.mp4"
    path.write_text("t,hip_x\n0,1\n")
    with pytest.raises(ValueError, match="not a video"):
        vid.read_video(str(path))


@pytest.mark.parametrize(
    ("make", "needle"),
    [("text", "not a video"), ("missing", "no such file"), ("empty", "no markers found")],
)
def test_the_cli_exits_2_with_one_line(tmp_path, capsys, make, needle):
    path = tmp_path / "clip.mp4"
    if make == "text":
        path.write_text("hello")
    elif make == "empty":
        _write_plain_video(path, 12)
    with pytest.raises(SystemExit) as e:
        idf.main(["--video", str(path), "--preset", "stepladder", "--mode", "DS", "--fit", "m_torso"])
    assert e.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert needle in err[-1] and err[-1].startswith("usage") is False


def test_the_start_state_of_ds_is_the_rigid_arch():
    exp = idf.Experiment(idf.Params.preset("stepladder"), "DS")
    with pytest.raises(ValueError, match="leaves only"):
        idf.start_state(exp, np.array([[0.1]]), ["theta1_dot_0"], np.array([1.2]), np.array([0.0]))
    q, qd = idf.start_state(exp, np.array([[0.3]]), ["theta1_0"], np.array([1.2]), np.array([0.02]))
    assert q[0, 3] == pytest.approx(2 * 0.02 - 0.3) and not qd.any()


def test_marker_video_draws_the_true_pixels(tmp_path):
    """Without degradation the detector finds each marker where it was drawn."""
    case = CASES["compass"]
    clip = mv.render_clip(
        str(tmp_path / "c.mp4"),
        case.exp,
        list(case.truth),
        np.array(list(case.truth.values())),
        duration=0.2,
        markers=case.markers,
        deg=mv.Degradation(),
    )
    tracks = vid.track_markers(vid.read_video(clip.path), {m: vid.MARKER_COLORS[m] for m in case.markers})
    assert np.nanmax(np.hypot(*(tracks.px - clip.px).T)) < 0.5
