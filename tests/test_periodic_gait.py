"""The periodic decorator gait (docs/results/decorator_gait.json, made by
``python -m stepladder_env.analysis.periodic_gait``): an open-loop periodic drive under which
the ladder walks (MODEL.md §9) cycle after cycle, its orbit by Newton, its multipliers."""

import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from stepladder_env.analysis import periodic_gait as pg
from stepladder_env.analysis.stepper import PERIODIC, Setup, Stepper

RESULTS = Path(__file__).resolve().parents[1] / "docs" / "results"
#: Flat ground (the built-in PERIODIC controller), 0.03 rad uphill (its own controller) and
#: 0.03 rad downhill (the targets of the PPO policy docs/results/stepper_downhill at its orbit).
RECORDS = ("decorator_gait.json", "decorator_gait_uphill.json", "decorator_gait_downhill.json")
#: The stepper record each sloped gait was made from, by slope.
STEPPERS = {-0.03: "decorator_stepper_uphill.json", 0.03: "decorator_stepper_downhill.json"}


@pytest.fixture(scope="module", params=RECORDS)
def rec(request):
    return json.loads((RESULTS / request.param).read_text())


@pytest.fixture(scope="module")
def loop(rec):
    m = rec["motion"]
    setup = Setup(**rec["setup"])
    assert m["kind"] == "target_schedule" and m["control_dt"] == setup.control_dt
    return pg.OpenLoop(setup, rec["period"], schedule=m["targets"])


def test_the_record_names_everything_a_replay_needs(rec):
    assert rec["decorator_mount"] == "leg_b" and rec["contact"] == "coulomb"
    assert rec["params"] == Setup(**rec["setup"]).walker().to_dict()
    assert len(rec["motion"]["targets"]) * rec["motion"]["control_dt"] == pytest.approx(rec["period"])
    assert rec["start"]["mode"] == "DS" and rec["start"]["t0"] == 0.0
    if rec["params"]["slope"] == 0.0:
        assert Stepper.from_dict(rec["closed_loop"]["controller"]) == PERIODIC
    else:
        stepper = json.loads((RESULTS / STEPPERS[rec["params"]["slope"]]).read_text())
        assert rec["setup"] == stepper["setup"]
        assert Stepper.from_dict(rec["closed_loop"]["controller"]) == Stepper.from_dict(stepper["controller"])


def test_twenty_open_loop_cycles_walk_with_the_recorded_advances(rec, loop):
    """The replay from the recorded start: each cycle advances both feet as recorded (the orbit
    is unstable, |λ| 1.35 flat, 1.22 uphill, 2.21 downhill, so the start's 1e-16 grows to
    ≲ 1e-9 over 20
    cycles, far below the tolerance), every step in the air (MODEL.md §9)."""
    x = np.array(rec["open_loop"]["x"])
    q, qd = np.array(rec["start"]["q"]), np.array(rec["start"]["qd"])
    np.testing.assert_array_equal(pg.rest_state(loop.setup, x[None]), (q[None], qd[None]))
    r = pg.replay(loop, x, 20)
    assert r["status"] == "ok"
    adv = np.array(r["advance_per_cycle"])
    # Open loop the orbit is unstable: the start's ~1e-13 (Newton's residual) grows by |λ1| per
    # cycle, to ~4e-5 m in the downhill gait's 20th cycle (|λ1| 2.21, 2.21^20 = 7e6).
    lam = abs(rec["open_loop"]["multipliers"][0][0])
    tol = 1e-7 + 1e-11 * lam ** np.arange(1, 21)
    err = np.abs(adv - np.array(rec["expected_advance_per_cycle"])).max(axis=1)
    assert np.all(err <= tol), (err, tol)
    assert np.all(adv > 0.05)  # 116 mm per cycle flat, 58 mm uphill, 242 downhill, each foot
    w = r["walking"]
    assert w["label"] == "walks" and min(w["air_share"]) >= 0.9


def test_the_start_is_the_fixed_point_of_the_stroboscopic_map(rec, loop):
    x = np.array(rec["open_loop"]["x"])
    px, status = pg.strobe_map(loop, x[None])
    assert status == ["ok"]
    assert np.max(np.abs(px[0] - x)) < 1e-10


def test_the_leading_multiplier_is_the_growth_of_a_perturbation(rec, loop):
    """|λ1| > 1 (1.35 flat, 1.22 uphill, 2.21 downhill): a 1e-8 change of the opening grows by λ1³ in three
    periods (to 2 %); the other two multipliers are ~0 (the rest kills the decorator's rate)."""
    lam = np.array(rec["open_loop"]["multipliers"])
    assert abs(lam[0, 0]) > 1 and np.all(np.hypot(lam[1:, 0], lam[1:, 1]) < 1e-6)
    x = np.array(rec["open_loop"]["x"])
    sims = loop.start(np.stack([x, x + [1e-8, 0, 0]]))
    loop.advance(sims, 3)
    growth = (sims.q[1, 2] - sims.q[0, 2]) / 1e-8
    assert growth == pytest.approx(lam[0, 0] ** 3, rel=0.02)


def test_the_cycle_feedback_makes_the_closed_loop_stable(rec):
    """The stabilized controller (gain on the lift-B target placing the opening's multiplier
    at 0): a 1e-6 rad change of the opening dies within three cycles; without the feedback it
    grows by |λ1| per cycle. (The sampled controller switches phases at control instants, so
    the cycle map is only piecewise smooth: at 1e-5 rad the cycle already ends one control
    period earlier, 2.50 instead of 2.52 s, and the state jumps by 2e-3 rad.)"""
    setup = Setup(**rec["setup"])
    stabilized = Stepper.from_dict(rec["stabilized"]["controller"])
    x = np.array(rec["stabilized"]["x"])
    assert rec["stabilized"]["max_multiplier"] < 0.01
    for stepper, grows in ((stabilized, False), (replace(stabilized, gain=0.0), True)):
        pts = np.stack([x, x + [1e-6, 0, 0]])
        for _ in range(3):
            pts, period, _, status = pg.cycle_map(setup, stepper, pts)
            assert status == ["ok", "ok"] and period[0] == period[1]
        d = abs(pts[1, 0] - pts[0, 0])
        lam = rec["closed_loop"]["max_multiplier"]
        assert (d > 0.9e-6 * lam**3) if grows else (d < 1e-9)


def test_eight_harmonics_of_the_orbit_do_not_lift_the_feet(rec):
    """The orbit's θ3(t) as 8 Fourier harmonics (fit error 6e-3 rad): the ladder stands."""
    f = rec["fourier"]
    assert f["harmonics"] == 8 and f["max_error"] < 1e-2
    loop = pg.OpenLoop(Setup(**rec["setup"]), rec["period"], fourier=f)
    r = pg.replay(loop, np.array(rec["open_loop"]["x"]), 20)
    assert r["walking"]["label"] == "stands"


def test_a_stepper_without_rest_gating_has_no_cycle_map():
    with pytest.raises(ValueError, match="rest-gated"):
        pg.cycle_map(Setup(), replace(PERIODIC, rest=False), np.zeros((1, 3)))
