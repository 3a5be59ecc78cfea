"""Tests of the paper's studies (`stepladder_env.analysis`) on small instances.

Limit cycles against the published numbers of MODEL.md §6, the parameter study against the
measured facts of MODEL.md §7 (hip impulses advance a wide ladder by skating, a small decorator
grid does not walk), each study point over its own window whatever its batch, the study's
failure endings reproduced in isolation, identification by recovering known parameters from
noisy synthetic data within the reported intervals, clear errors for malformed measurement
files, and command lines that run from any folder.
"""

import math
import os

import numpy as np
import pytest

pytest.importorskip("scipy")
pytest.importorskip("matplotlib")

from stepladder_env import _reference as ref
from stepladder_env._core import Params, Simulator
from stepladder_env.analysis import identify as idf
from stepladder_env.analysis import limit_cycle as lc
from stepladder_env.analysis import param_study as ps

# --- limit cycles ----------------------------------------------------------------------------


def test_goswami_fixed_point_period_and_multipliers():
    fp = lc.find_fixed_point(Params.preset("goswami").replace(g=9.8), lc.GOSWAMI_GUESS)
    np.testing.assert_allclose(fp.x, [-0.2187, 0.3234, 1.0918, 0.3772], atol=1e-4)
    assert fp.step_time == pytest.approx(0.7347, abs=1e-4)
    # Half inter-leg angle at the impact: the section's (θ_swing − θ_stance)/2.
    assert math.degrees((fp.x[1] - fp.x[0]) / 2) == pytest.approx(15.53, abs=0.01)
    mods = np.sort(np.abs(fp.multipliers))[::-1]
    assert mods[0] == pytest.approx(0.58, abs=0.005)
    assert 0.13 in {round(float(v), 2) for v in mods}
    assert fp.stable
    fp81 = lc.find_fixed_point(Params.preset("goswami"), fp.x)
    assert fp81.step_time == pytest.approx(0.7343, abs=1e-4)


@pytest.mark.parametrize(
    ("guess", "step_time", "mults"),
    [
        ((0.200311, -0.199832), 3.8825, (complex(-0.190, 0.558), complex(-0.190, -0.558))),
        ((0.193937, -0.203867), None, (4.00, 0.46)),
    ],
)
def test_garcia_simplest_walker(guess, step_time, mults):
    p = Params.preset("garcia")
    fp = lc.find_fixed_point(p, lc.garcia_to_section(*guess, p.slope))
    th, thd = lc.section_to_garcia(fp.x, p.slope)
    assert th == pytest.approx(guess[0], abs=2e-6)
    assert thd == pytest.approx(guess[1], abs=2e-6)
    if step_time is not None:
        assert fp.step_time == pytest.approx(step_time, abs=1e-4)
    big = sorted(fp.multipliers, key=abs, reverse=True)[:2]
    for want in mults:
        assert min(abs(b - want) for b in big) < 0.01


def test_slope_continuation_and_plot(tmp_path):
    gam = np.array([2.5, 3.0, 3.5])
    fam = lc.continue_in_slope(Params.preset("goswami"), gam, lc.GOSWAMI_GUESS)
    assert all(f is not None and f.stable for f in fam)
    times = [f.step_time for f in fam]
    assert times == sorted(times)  # steeper slope, longer step on this branch
    png = tmp_path / "lc.png"
    lc.plot_bifurcation(gam, fam, str(png))
    assert png.stat().st_size > 0


def test_step_map_rejects_a_decorator():
    with pytest.raises(ValueError, match="m_torso"):
        lc.step_map(Params.preset("stepladder"), lc.GOSWAMI_GUESS)


# --- parameter study -------------------------------------------------------------------------

WALKING_SCHEDULE = {
    "half_angle": math.radians(40),
    "impulse": 4.0,
    "impulse2": 2.0,
    "direction": math.radians(135),
    "direction2": math.radians(99),
}


def test_impulse_schedule_walks_and_grid_outputs(tmp_path):
    cfg = ps.StudyConfig(actuation="impulse", settle_cycles=10, eval_cycles=10)
    axes = {"direction": np.radians([60.0, 135.0]), "direction2": np.radians([99.0, 180.0])}
    pts = ps.grid(axes)
    pts.update({k: np.full(4, v) for k, v in WALKING_SCHEDULE.items() if k not in axes})
    res = ps.evaluate(cfg, pts)
    k = 2  # direction 135°, direction2 99°
    assert res["advances"][k], ps.summary(res)
    assert res["speed"][k] > 0.02
    assert 0 < res["cost_of_transport"][k] < 5
    assert res["foot_a_per_cycle"][k] > 0.005 and res["foot_b_per_cycle"][k] > 0.005
    # MODEL.md §7/§9: such gaits skate; B never leaves the ground, it only slides.
    assert res["label"][k] == "skates" and not res["walks"][k]
    assert res["foot_b_air_per_cycle"][k] == 0.0
    assert not res["advances"][0] and res["label"][0] == "failed"  # 60°: flies off
    ps.write_csv(res, str(tmp_path / "grid.csv"))
    head = (tmp_path / "grid.csv").read_text().splitlines()[0].split(",")
    assert {"status", "label", "walks", "advances", "speed", "cost_of_transport",
            "gait_period"} <= set(head)
    ps.plot_heatmaps(res, axes, str(tmp_path / "grid.png"))
    assert (tmp_path / "grid.png").stat().st_size > 0


def test_small_decorator_grid_does_not_walk():
    cfg = ps.StudyConfig(actuation="decorator", settle_cycles=2, eval_cycles=3)
    pts = ps.grid(
        {"amp": np.radians([20.0, 60.0]), "omega": np.array([4.0, 12.0]), "mu": np.array([0.7])}
    )
    res = ps.evaluate(cfg, pts)
    assert not res["walks"].any() and not res["advances"].any()
    assert set(res["label"]) <= {"short", "failed"}  # 3 cycles: too few for MODEL.md §9
    assert set(res["status"]) <= {
        "ok",
        "flight",
        "legs_crossed",
        "fall",
        "painleve",
        "numerical",
        "slip",
        "event_cap",
    }


def test_optimizer_improves_or_keeps_a_walking_start():
    cfg = ps.StudyConfig(actuation="impulse", settle_cycles=6, eval_cycles=6)
    bounds = {
        "direction": (math.radians(120), math.radians(150)),
        "direction2": (math.radians(90), math.radians(110)),
    }
    fixed = {k: v for k, v in WALKING_SCHEDULE.items() if k not in bounds}
    x0 = {"direction": WALKING_SCHEDULE["direction"], "direction2": WALKING_SCHEDULE["direction2"]}
    opt = ps.optimize(cfg, bounds, fixed=fixed, generations=2, popsize=8, x0=x0)
    assert opt.cost_of_transport < 5 and opt.history == sorted(opt.history, reverse=True)


def test_study_rejects_unknown_columns():
    with pytest.raises(ValueError, match="unknown study columns"):
        ps.evaluate(ps.StudyConfig(), {"amplitude": np.ones(2)})
    with pytest.raises(ValueError, match="mount must be one of"):
        ps.evaluate(ps.StudyConfig(), {"amp": np.ones(1), "mount": np.array(["torso"])})


def test_a_points_result_does_not_depend_on_its_batch(tmp_path):
    """Each point over its own window: alone or beside slower frequencies and another mount,
    every column is bit-identical (a common window ended each at the slowest omega's end)."""
    cfg = ps.StudyConfig(settle_cycles=2, eval_cycles=10)
    pts = ps.with_mounts(
        {"amp": np.radians([10.0, 60.0, 10.0]), "omega": np.array([12.0, 2.0, 3.0]),
         "offset": np.radians([0.0, 0.0, 20.0])},
        ["hip", "leg_b"],
    )
    batch = ps.evaluate(cfg, pts)
    assert {"ok", "legs_crossed"} <= set(batch["status"])  # some finish, some fail early
    assert set(batch["label"]) <= {"stands", "failed"}
    for i in range(len(batch["status"])):
        alone = ps.evaluate(cfg, {k: v[i : i + 1] for k, v in pts.items()})
        for k, v in alone.items():
            np.testing.assert_array_equal(v, batch[k][i : i + 1], err_msg=f"point {i}: {k}")
    # The mount axis: one column of heat maps per mount.
    axes = {"amp": np.radians([10.0, 60.0, 10.0]), "omega": np.array([2.0])}
    grid_pts = ps.with_mounts(ps.grid(axes), ["hip", "leg_b"])
    res = ps.evaluate(cfg, grid_pts)
    assert "mount hip:" in ps.summary(res) and "mount leg_b:" in ps.summary(res)
    ps.plot_heatmaps(res, axes, str(tmp_path / "mounts.png"))
    assert (tmp_path / "mounts.png").stat().st_size > 0


# The study's failure endings, reproduced in isolation (each point of the 8100-point decorator
# grid, MODEL.md §7, run alone gives the grid's result, bit for bit). Both causes were in the
# Rust core (fixed in rust/model/walker.rs); these are their regression tests.
_GRID = dict(ps.parse_axis(s) for s in ps.DECORATOR_GRID)


def _grid_point(amp: int, omega: int, offset: int, slope: int) -> dict[str, np.ndarray]:
    idx = {"amp": amp, "omega": omega, "offset": offset, "slope": slope}
    return {k: _GRID[k][idx[k] : idx[k] + 1] for k in idx}


def test_touchdown_onto_the_other_foot_ends_legs_crossed():
    """With stance A and the ladder closing, foot B reaches foot A's spot: θ1 = θ2, so the
    touchdown guard h_B and the legs_crossed guard s_B − s_A vanish at the same instant. When
    the touchdown wins the tie, the core's impact map into double support with coincident feet
    sets θ1 = θ2 = 0 (the hip jumps by l(1 − cos θ1)), after which the flow ends `numerical`
    (all 3 `numerical` endings of the grid before the windows were fixed, the 1 after), or A
    lifts and the legs stay crossed unnoticed until `flight`/`fall`. MODEL.md §4: that is
    `legs_crossed`."""
    # Grid point amp 90°, omega 3.24 rad/s, offset 0, flat (hip mount): `numerical` at 2.70 s
    # right after touchdown B with feet_s (0.29584808438264015, 0.29584808438264015).
    res = ps.evaluate(ps.StudyConfig(), _grid_point(29, 2, 1, 0))
    assert res["status"][0] == "legs_crossed", (res["status"][0], res["t_end"][0])
    # The same from one state: stance A, legs 5e-6 rad from closed, closing at 0.017 rad/s.
    sim = Simulator(Params.preset("stepladder"), 1, num_threads=1)
    sim.set_decorator_fourier(np.array([math.radians(30.0)]), np.array([[0.2918912714542241]]),
                              np.array([[9.448275862068966]]), np.array([[0.0]]))
    q = np.array([[0.16431708740388087, 0.0, -0.42935436418442724, -0.4293591789795544,
                   0.7529725238069366]])
    qd = np.array([[0.0, 0.0, -1.0776515833716145, -1.060945285254587, -1.7056217991006302]])
    sim.set_state("A", q, qd, t=2.8968580907505244)
    sim.advance(0.01, until="touchdown")
    jump = np.abs(sim.q[0, 2:4] - q[0, 2:4]).max()
    assert sim.status[0] == "legs_crossed" or jump < 1e-3, (sim.status[0], sim.q[0], jump)


def test_resting_foot_that_must_slide_is_no_painleve_case():
    """Stance B, A in the air: B sticks at the edge of its friction cone, drifting backwards at
    2.4e-9 m/s (integration residual). The core accepts it as at rest for sticking
    (|v_t| ≤ REST_SPEED = 1e-8 m/s) but for sliding decides the direction by the velocity
    above 1e-9 m/s, so slide+ (the direction its acceleration wants) is refused; the foot keeps
    sticking outside the cone (the slip_start event leaves it 'stick') until λ_n = 0, where no
    state is left: `painleve`. The reference finds slide+ consistent (λ_n = 4.7 N, a_t > 0)."""
    # Grid point amp 66.6°, omega 3.86 rad/s, offset −30°, slope 6° (hip mount): `painleve`
    # at 2.3506 s, 11 ms after the refused slip_start of B.
    res = ps.evaluate(ps.StudyConfig(), _grid_point(21, 3, 0, 2))
    assert res["status"][0] != "painleve", res["t_end"][0]
    # The same from the state at that ending (B sliding+ from rest, v_t = −2.4e-9 m/s).
    p = Params.preset("stepladder").replace(slope=math.radians(6.0))
    q = [0.7476560072959948, -0.060658514358833945, 0.5219677986555442, 0.4836473427423506,
         -0.1288174211364979]
    qd = [0.4166222318068036, -0.12933286751795042, 1.7235013272316315, 2.079718444492013,
          -4.218925339292245]
    t0, amp, omega = 2.350551854322769, 1.1615467090858813, 3.8620689655172415
    assert ref.consistent_contacts(p.to_dict(), q, qd, -amp * omega**2 * math.sin(omega * t0),
                                   ("B",)) == [("off", "slide+")]
    sim = Simulator(p, 1, num_threads=1)
    sim.set_decorator_fourier(np.array([-math.radians(30.0)]), np.array([[amp]]),
                              np.array([[omega]]), np.array([[0.0]]))
    sim.set_state(["off,slide+"], np.array([q]), np.array([qd]), t=t0)
    sim.advance(0.001)
    assert sim.status[0] != "painleve"


# --- identification --------------------------------------------------------------------------


def test_identify_recovers_parameters_within_intervals(tmp_path):
    exp, truth = idf.demo_experiment()
    names = ["m_hip", "a"]
    t = np.linspace(0.0, 0.7, 36)
    meas = idf.synthesize(
        exp,
        names,
        np.array([truth[k] for k in names]),
        t,
        ["hip_x", "hip_y", "foot_b_x", "foot_b_y"],
        noise=2e-3,
        missing=0.1,
        seed=1,
    )
    path = tmp_path / "video.csv"
    idf.write_measurements(str(path), meas)
    meas = idf.load_measurements(str(path))  # through the documented file format
    assert np.isnan(meas.columns["hip_x"]).any()
    fit = idf.identify(meas, exp, names, np.array([7.0, 0.4]), sigma_marker=2e-3)
    for k, v, c in zip(fit.names, fit.x, fit.ci95):
        assert abs(v - truth[k]) < c, fit.report()
        assert c < 0.05 * truth[k]
    idf.plot_fit(meas, exp, fit, str(tmp_path / "fit.png"), truth)


def test_identify_reports_the_mass_scale_as_unidentifiable():
    exp, _ = idf.demo_experiment()
    t = np.linspace(0.0, 0.7, 29)
    meas = idf.synthesize(exp, ["m_hip"], np.array([10.0]), t, ["theta1", "theta2"], noise=1e-3)
    fit = idf.identify(meas, exp, ["m_hip", "m_leg"], np.array([8.0, 4.0]))
    assert "NOT IDENTIFIABLE" in fit.report()
    assert fit.x[0] / fit.x[1] == pytest.approx(2.0, rel=0.02)  # only the ratio is seen


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("", "empty file"),
        ("time,theta1\n0,0.1\n", "no 't' column"),
        ("t,theta9\n0,0.1\n", r"unknown column\(s\) \['theta9'\]"),
        ("t\n0\n0.1\n", "no observation column"),
        ("t,theta1\n0,0.1\n0.1,abc\n", "line 3, column 'theta1': not a number"),
        ("t,theta1\n0,0.1\n0.1\n", "line 3 has 1 fields"),
        ("t,theta1\n0.1,0.1\n0.1,0.2\n", "strictly increasing"),
        ("t,theta1\n0,\n0.1,nan\n", "every observation is missing"),
        ("t,theta1\n0,inf\n", "not finite"),
        ("t,theta1,theta1\n0,1,1\n", "duplicate"),
        ("t,theta1\n", "no data rows"),
    ],
)
def test_malformed_measurement_csv(tmp_path, text, match):
    path = tmp_path / "bad.csv"
    path.write_text(text)
    with pytest.raises(ValueError, match=match):
        idf.load_measurements(str(path))


def test_identify_rejects_unknown_parameter():
    exp, _ = idf.demo_experiment()
    meas = idf.Measurements(np.array([0.0, 0.1]), {"theta1": np.array([-0.2, -0.1])})
    with pytest.raises(ValueError, match="cannot estimate"):
        idf.identify(meas, exp, ["leg_mass"], np.array([1.0]))


# --- command lines ---------------------------------------------------------------------------


@pytest.mark.parametrize("module", [lc, ps, idf])
def test_cli_help(module, capsys):
    with pytest.raises(SystemExit) as e:
        module.main(["--help"])
    assert e.value.code == 0
    assert "usage" in capsys.readouterr().out


def test_clis_write_their_outputs_from_any_folder(tmp_path, monkeypatch):
    """Outside the repository: the default picture goes to the working directory, a folder
    in a given path is created."""
    monkeypatch.chdir(tmp_path)
    assert lc.main(["--slope-min", "3", "--slope-max", "3"]) == 0
    assert (tmp_path / "limit_cycle.png").stat().st_size > 0
    args = ["--axis", "amp=10,20", "--axis", "omega=12", "--settle-cycles", "1",
            "--eval-cycles", "1", "--mount", "hip", "leg_b"]
    assert ps.main([*args, "--csv", "out/grid.csv", "--png", "out/pics/grid.png"]) == 0
    assert (tmp_path / "out" / "pics" / "grid.png").stat().st_size > 0
    assert "leg_b" in (tmp_path / "out" / "grid.csv").read_text()
    exp, truth = idf.demo_experiment()
    t = np.linspace(0.0, 0.7, 15)
    meas = idf.synthesize(exp, ["m_hip"], np.array([truth["m_hip"]]), t, ["theta1", "theta2"], 1e-3)
    idf.write_measurements("video.csv", meas)
    assert idf.main(["video.csv", "--fit", "m_hip", "--png", "fit/identify.png"]) == 0
    assert (tmp_path / "fit" / "identify.png").stat().st_size > 0


@pytest.mark.parametrize(
    ("module", "args"),
    [(lc, []), (ps, ["--axis", "amp=10,20", "--axis", "omega=12"]), (idf, ["--demo"])],
)
@pytest.mark.parametrize("bad", ["file/x.png", "folder"])
def test_cli_unwritable_output_is_a_usage_error(module, args, bad, tmp_path, capsys):
    """Checked before the study runs: exit status 2 and one line naming the path."""
    (tmp_path / "file").write_text("")
    (tmp_path / "folder").mkdir()
    path = str(tmp_path / bad)
    with pytest.raises(SystemExit) as e:
        module.main([*args, "--png", path])
    assert e.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1].startswith(f"python -m {module.__name__}: error: --png {path}: ")
    assert ("is not a folder" if bad.startswith("file") else "is a folder") in err[-1]
    assert not os.path.exists(tmp_path / "file" / "x.png")


def test_identify_cli_reports_a_missing_file(tmp_path, capsys):
    with pytest.raises(SystemExit) as e:
        idf.main([str(tmp_path / "none.csv")])
    assert e.value.code == 2
    assert "No such file" in capsys.readouterr().err


def test_identify_decorator_motion_and_torso_mass_from_angles():
    """The 5-DOF stepladder rocked from double support by its decorator (0.8 s, before the
    legs cross): decorator mass, amplitude and frequency from noisy θ1, θ2, θ3."""
    exp = idf.Experiment(
        Params.preset("stepladder"),
        "DS",
        np.array([0.0, 0.0, 0.35, -0.35, 0.0]),
        np.zeros(5),
        decorator={"offset": 0.0, "amp": 0.6, "omega": 8.0, "phase": 0.0},
    )
    names = ["m_torso", "amp", "omega"]
    truth = np.array([20.0, 0.6, 8.0])
    t = np.linspace(0.0, 0.8, 41)
    meas = idf.synthesize(exp, names, truth, t, ["theta1", "theta2", "theta3"], noise=1e-3)
    fit = idf.identify(meas, exp, names, np.array([17.0, 0.55, 7.8]))
    assert fit.status == ["ok"]
    assert np.all(np.abs(fit.x - truth) < fit.ci95), fit.report()


def test_goswami_family_loses_stability_by_period_doubling():
    gam = np.array([4.2, 4.3, 4.4, 4.5])
    fam = lc.continue_in_slope(Params.preset("goswami"), gam, lc.GOSWAMI_GUESS)
    flip = lc.flip_crossing(gam, fam)
    assert flip is not None and 4.3 < flip < 4.5
    assert fam[0].stable and not fam[-1].stable


def test_open_loop_impulse_gait_is_period_one_and_unstable():
    """MODEL.md §7: a periodic hip-impulse schedule of the wide 4-DOF ladder repeats exactly
    (the ladder is at rest in DS at each cycle start: a 1-D stroboscopic map), but unstably."""
    p = Params.preset("stepladder").replace(m_torso=0.0, l_torso=0.0, i_torso=0.0)
    gait = lc.find_impulse_gait(p, lc.IMPULSE_SCHEDULE, math.radians(40.0))
    assert math.degrees(gait.half_angle) == pytest.approx(39.86, abs=0.02)
    assert 0.005 < gait.advance_per_cycle < 0.05
    assert gait.multiplier > 1.0 and not gait.stable
    a1, _, ok = lc.impulse_cycle_map(p, lc.IMPULSE_SCHEDULE, np.array([gait.half_angle]))
    assert ok[0] and a1[0] == pytest.approx(gait.half_angle, abs=1e-10)
