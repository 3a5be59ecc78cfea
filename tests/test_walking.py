"""Walking measured foot by foot (MODEL.md §9): `stepladder_env.analysis.walking`.

Synthetic event lists check the definitions (air advance, clipping at the window's
boundaries, labels, the five-phase cycle); real motions check what the measure says of them:
the passive compass gait walks in the paper's cycle, while the hip-impulse stepladder's gaits
(the hand-tuned opening feedback and a constant impulse) hop the rear foot A and slide the
front foot B, so they skate.
"""

from __future__ import annotations

import json
import math

import gymnasium as gym
import numpy as np
import pytest

import stepladder_env  # noqa: F401  (registers the envs)
from stepladder_env import _core
from stepladder_env.analysis.walking import (
    MIN_CYCLES,
    classify,
    event_tokens,
    is_five_phase,
    measure_walking,
    phase_tokens,
)
from training import config as config_mod
from training.closed_loop import rollout
from training.evaluate import (
    EVAL_COLUMNS,
    baseline_policies,
    compass_start,
    evaluate_policy,
    markdown_table,
)
from training.gait import Section, analyze_gait, walking_of
from training.policies import PeriodicSchedule, ZeroPolicy

ON, OFF, SLIDE = "stick", "off", "slide+"


def event(t, before, after, feet_s, kind="touchdown", foot=None):
    return {"type": kind, "t": t, "foot": foot, "feet_before": before, "feet_after": after,
            "feet_s": feet_s}


def stepping_cycle(s0, step=0.1, t0=0.0, impulse=False):
    """A at s0 and B at s0 + 0.5 on the ground; A steps `step` ahead, then B does."""
    a, b = s0, s0 + 0.5
    evs = [event(t0, (ON, ON), (OFF, ON), (a, b), "hip_impulse" if impulse else "liftoff", "A"),
           event(t0 + 0.1, (OFF, ON), (ON, ON), (a + step, b), foot="A"),
           event(t0 + 0.2, (ON, ON), (ON, OFF), (a + step, b), "liftoff", "B"),
           event(t0 + 0.3, (ON, OFF), (ON, ON), (a + step, b + step), foot="B")]
    return evs


# --- the definitions on synthetic events ---------------------------------------------------


def test_feet_that_lift_and_land_10_cm_ahead_walk():
    evs = stepping_cycle(0.0)
    m = measure_walking(evs, (0.0, 0.5), (0.1, 0.6), cycles=1, periodic=True)
    assert m.net == pytest.approx((0.1, 0.1))
    assert m.air == pytest.approx((0.1, 0.1))
    assert m.ground == pytest.approx((0.0, 0.0), abs=1e-15)
    assert m.swings == (1, 1)
    assert m.label == "walks"
    assert m.phases == ("liftoff A", "touchdown A", "liftoff B", "touchdown B")
    assert m.five_phase
    # Ten cycles of it, not called periodic: still walks, per cycle the same.
    evs10 = [e for j in range(10) for e in stepping_cycle(0.1 * j, t0=j)]
    m10 = measure_walking(evs10, (0.0, 0.5), (1.0, 1.5), cycles=10)
    assert m10.label == "walks" and m10.net_per_cycle == pytest.approx((0.1, 0.1))
    assert not m10.five_phase  # only claimed for whole periods
    json.dumps(m10.to_dict())


def test_a_foot_that_slides_skates():
    # A slides 10 cm forward on the ground, B steps 10 cm.
    evs = [event(0.0, (ON, ON), (SLIDE, ON), (0.0, 0.5), "slip_start", "A"),
           event(0.1, (SLIDE, ON), (ON, ON), (0.1, 0.5), "slip_stop", "A"),
           event(0.2, (ON, ON), (ON, OFF), (0.1, 0.5), "liftoff", "B"),
           event(0.3, (ON, OFF), (ON, ON), (0.1, 0.6), foot="B")]
    m = measure_walking(evs, (0.0, 0.5), (0.1, 0.6), cycles=1, periodic=True)
    assert m.air == pytest.approx((0.0, 0.1))
    assert m.ground == pytest.approx((0.1, 0.0))
    assert m.label == "skates"
    assert m.air_share == pytest.approx((0.0, 1.0))
    assert m.phases == ("slide A", "stick A", "liftoff B", "touchdown B")
    assert not m.five_phase  # a slide is not one of the five phases


def test_a_swing_across_the_window_boundaries_is_clipped_there():
    # A is in the air at the start (s_A = 0.02, lifted at −0.03 before the window: that part
    # is not the window's), lands at 0.05, lifts again at 0.05 and is at 0.08 at the end.
    evs = [event(0.1, (OFF, ON), (ON, ON), (0.05, 0.5), foot="A"),
           event(0.3, (ON, ON), (OFF, ON), (0.05, 0.5), "liftoff", "A")]
    m = measure_walking(evs, (0.02, 0.5), (0.08, 0.5), cycles=1, periodic=True)
    assert m.net[0] == pytest.approx(0.06)
    assert m.air[0] == pytest.approx((0.05 - 0.02) + (0.08 - 0.05))
    assert m.swings == (2, 0)
    # The start state comes from the first event's feet_before by default ...
    assert measure_walking(evs, (0.02, 0.5), (0.08, 0.5), cycles=1) == \
        measure_walking(evs, (0.02, 0.5), (0.08, 0.5), cycles=1, airborne_start=(True, False))
    # ... and a foot in the air for the whole window makes its net advance in the air.
    m = measure_walking([], (0.0, 0.5), (0.04, 0.5), cycles=1, airborne_start=(True, False),
                        periodic=True)
    assert m.air == pytest.approx((0.04, 0.0))
    with pytest.raises(ValueError, match="foot A is on the ground so far"):
        measure_walking(evs, (0.02, 0.5), (0.08, 0.5), cycles=1, airborne_start=(False, False))


def test_labels_stands_short_mixed():
    assert classify((0.0, 5e-4), (0.0, 0.0), cycles=1, periodic=True) == "stands"
    assert classify((0.1, 0.1), (0.1, 0.1), cycles=MIN_CYCLES - 1) == "short"
    assert classify((0.1, 0.1), (0.1, 0.1), cycles=MIN_CYCLES) == "walks"
    assert classify((0.1, 0.1), (0.1, 0.07), cycles=1, periodic=True) == "mixed"  # 70 % air
    assert classify((0.1, 0.1), (0.1, 0.04), cycles=1, periodic=True) == "skates"  # 60 % ground
    # A foot that stays put (4 µm, "all ground") does not make the other's hop a skate.
    assert classify((0.002, 4e-6), (0.002, 0.0), cycles=1, periodic=True) == "mixed"
    assert math.isnan(measure_walking([], (0, 0), (0, 0), cycles=0).net_per_cycle[0])


def test_phase_tokens_and_the_five_phase_cycle():
    # An impact lifts the other foot: the compass gait's touchdown of B is two tokens.
    td = event(0.0, (ON, OFF), (OFF, ON), (0.0, 0.5), foot="B")
    assert event_tokens(td) == ["touchdown B", "liftoff A"]
    # A hip impulse that lifts A and starts B sliding; a foot landing in a slide.
    imp = event(0.0, (ON, ON), (OFF, SLIDE), (0.0, 0.5), "hip_impulse")
    assert event_tokens(imp) == ["impulse", "slide B", "liftoff A"]
    land = event(0.0, (OFF, SLIDE), ("slide-", SLIDE), (0.0, 0.5), foot="A")
    assert event_tokens(land) == ["touchdown A", "slide A"]
    # The compass gait's stride, read from a touchdown of A: the cycle up to rotation.
    stride = ["touchdown A", "liftoff B", "touchdown B", "liftoff A"]
    assert is_five_phase(stride) and is_five_phase(stride * 3)
    assert is_five_phase(phase_tokens(stepping_cycle(0.0, impulse=True)))
    assert is_five_phase(["impulse", "liftoff B", "touchdown B", "liftoff A", "touchdown A"])
    assert not is_five_phase(["impulse", *stride, "impulse"])  # two impulses
    assert not is_five_phase(["liftoff A", "touchdown A", "liftoff A", "touchdown A"])
    assert not is_five_phase(["liftoff A", "liftoff B", "touchdown A", "touchdown B"])
    assert not is_five_phase([])


# --- real motions --------------------------------------------------------------------------


def test_passive_compass_gait_walks_in_the_five_phase_cycle():
    """gymnasium's CompassGait-v0 from the Goswami gait, zero action: 10 strides."""
    env = gym.make("CompassGait-v0", reset_noise=0.0)
    env.reset(seed=0)
    events = []
    while sum(e["type"] == "touchdown" for e in events) < 22:
        *_, term, trunc, info = env.step(np.zeros(env.action_space.shape))
        assert not (term or trunc)
        events += info["events"]
    env.close()
    # Window: right after touchdown 2 to right after touchdown 22 (20 steps, 10 strides).
    tds = [i for i, e in enumerate(events) if e["type"] == "touchdown"]
    first, last = events[tds[1]], events[tds[21]]
    m = measure_walking(events[tds[1] + 1: tds[21] + 1], first["feet_s"], last["feet_s"],
                        cycles=20, airborne_start=[s == "off" for s in first["feet_after"]],
                        periodic=True)
    step = 2 * np.sin(np.deg2rad(15.53))  # the Goswami step, l = 1 m (MODEL.md §6)
    assert m.label == "walks" and m.five_phase
    # Each foot swings every other step, two step lengths at a time: one per step.
    assert m.net_per_cycle == pytest.approx((step, step), abs=2e-3)
    assert m.air == pytest.approx(m.net, abs=1e-8)  # every metre in the air (to rounding)
    assert sum(m.swings) == 21  # 20 lift-offs, and the swing going on at the start


def test_evaluator_compass_closed_loop_walks():
    """training's closed loop on the Goswami gait: the gait's period is one step (relabelled
    touchdowns), so the walking window is two of them (a stride: both feet swing), and each
    foot advances one step length per step (0.5354 m)."""
    tc = _core.TaskBatch({"gait": "compass", "init": "goswami", "preset": "goswami",
                          "actuation": "impulse", "reset_noise": 0.0}, 1).config
    traj = rollout(tc, ZeroPolicy(2), 1, 200, 0, compass_start(tc))[0]
    rep = analyze_gait(tc, traj, ZeroPolicy(2), Section("touchdown", "any", relabel=True),
                       stability=False)
    assert rep.found and rep.period == 1
    m = rep.walking
    assert m.cycles == 2 and m.label == "walks" and m.five_phase
    assert m.phases == ("touchdown B", "liftoff A", "touchdown A", "liftoff B") or \
        m.phases == ("touchdown A", "liftoff B", "touchdown B", "liftoff A")
    assert m.net_per_cycle == pytest.approx((0.53545, 0.53545), abs=1e-4)
    assert m.ground_per_cycle == pytest.approx((0.0, 0.0), abs=1e-9)


@pytest.fixture(scope="module")
def impulse_task():
    """The default config's hip-impulse stepladder (stance 0.8 rad, 0.1 s, 2 N s), resolved
    by gymnasium (`config_mod.validate_env` would import stable-baselines3 for it)."""
    cfg = config_mod.load()
    env = gym.make(cfg.env.id, **cfg.task_options())
    task = env.unwrapped.config
    env.close()
    return cfg, task


def test_opening_feedback_hops_a_and_slides_b_so_it_skates(impulse_task):
    """The evaluator's "feedback" baseline: a stable period-1 gait at the decisions, 6.53 mm
    per decision. Measured: A lifts at each impulse and lands 6.49 mm ahead, then slides
    0.05 mm; B never lifts and slides its 6.53 mm. By §9 that is skating (B's advance is all
    on the ground), not walking."""
    cfg, tc = impulse_task
    (fb,) = baseline_policies(["feedback"], tc, cfg.evaluate.seed)
    traj = rollout(tc, fb, 1, 200, cfg.evaluate.seed)[0]
    rep = analyze_gait(tc, traj, fb, stability=False)
    assert rep.found and rep.period == 1
    m = rep.walking
    assert m.label == "skates" and not m.five_phase
    assert m.net_per_cycle == pytest.approx((6.53e-3, 6.53e-3), abs=2e-5)
    assert m.air_per_cycle[0] == pytest.approx(6.49e-3, abs=2e-5)
    assert m.air_per_cycle[1] == 0.0 and m.swings == (1, 0)
    assert m.phases == ("impulse", "slide B", "liftoff A", "touchdown A", "slide A", "stick A",
                        "stick B")


def test_constant_forward_impulse_skates(impulse_task):
    """1 N s every 0.1 s, 6° below the horizontal, open loop, from the exact stance (the open
    loop is unstable, MODEL.md §7: with the default reset noise it falls, and after about
    220 decisions without it): A hops 1.59 mm per decision, B slides 1.78 mm."""
    _, tc = impulse_task
    tc = {**tc, "reset_noise": 0.0}
    phi = np.deg2rad(96.0)
    policy = PeriodicSchedule([[0.5 * np.sin(phi), 0.5 * np.cos(phi)]], name="constant")
    traj = rollout(tc, policy, 1, 120, 0)[0]
    assert not traj.failed
    # The state drifts slowly (the opening grows by 0.3 mrad per decision), so the detector
    # may or may not call it period 1 within 1e-3; measured over decisions 30–120 instead.
    m, window = walking_of(tc, traj, Section("decision", "any", relabel=False))
    assert m.cycles == 90 and window == "decisions 30–120 (90 decisions)"
    assert m.label == "skates"
    assert m.net_per_cycle[1] > 1e-3 and m.air[1] == 0.0 and m.swings[1] == 0
    assert m.air_share[0] > 0.95


def test_evaluation_row_and_table_carry_the_walking_columns(impulse_task):
    _, tc = impulse_task
    ecfg = config_mod.load(overrides=["evaluate.episodes=1", "evaluate.steps=40"]).evaluate
    (fb,) = baseline_policies(["feedback"], tc, ecfg.seed)
    ev, _ = evaluate_policy(tc, fb, ecfg, stability=False)
    row = ev.row()
    assert row["walking"] == "skates" and row["five_phase"] is False
    assert row["advance_a_mm"] == pytest.approx(6.53, abs=0.02)
    assert row["air_b_pct"] == 0.0 and row["air_a_pct"] > 99
    assert ev.episodes[0].walking["label"] == "skates"
    table = markdown_table([row], EVAL_COLUMNS)
    assert "| walking | 5-phase | advance A/B [mm/cycle] | air A/B [%] |" in table
    assert "| skates | no | 6.53/6.53 | 99/0 |" in table
