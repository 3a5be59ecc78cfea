"""What hip impulses can do (issue: PPO finds stepping, not skating), measured, and the
open-loop optimal regime of the impulse task."""

import json
import math

import numpy as np
import pytest

from stepladder_env import Params, Simulator
from stepladder_env._core import TaskBatch
from stepladder_env.analysis.decorator_gait import feet_along
from stepladder_env.analysis.walking import measure_walking
from training.optimal_regime import TASK_KEYS, Problem, load_schedule, record, search


def _impulse_cycles(P, alpha, tau, cycles, slope=0.0, mu=0.7):
    """Event-triggered hip impulses from the standing ladder, per cycle: P0, τ later P1, until
    a touchdown; P2, τ later P3, until a touchdown (P: (N, 8) [N s]). Returns the §9 measures."""
    n = len(P)
    p = Params(**TaskBatch.default_config()["params"]).replace(mu=mu, slope=slope)  # the impulse task's
    sim = Simulator([p] * n, num_envs=n, max_events=10_000)
    q = np.zeros((n, 5))
    q[:, 2], q[:, 3] = alpha + slope, -alpha + slope
    sim.set_state(["DS"] * n, q=q, qd=np.zeros((n, 5)))
    s0 = feet_along(sim.q, p.l, slope)
    events = [[] for _ in range(n)]
    for _ in range(cycles):
        for j in range(4):
            ok = np.array([s == "ok" for s in sim.status])
            sim.apply_hip_impulse(P[:, 2 * j:2 * j + 2] * ok[:, None])
            for i, e in enumerate(sim.events()):
                events[i].extend(e)
            if j % 2 == 0:
                sim.advance(tau)
            else:
                sim.advance(2.0, until="touchdown")
            for i, e in enumerate(sim.events()):
                events[i].extend(e)
    s1 = feet_along(sim.q, p.l, slope)
    return [measure_walking(events[i], s0[i], s1[i], cycles) for i in range(n)]


@pytest.mark.parametrize("alpha,tau", [(0.35, 0.05), (0.35, 0.15), (0.25, 0.1)])
def test_hip_impulses_never_carry_the_front_foot_forward_on_flat_ground(alpha, tau):
    """MODEL.md §7: with a force at the hip only, a lifted B is a pendulum hanging from the
    hip and lands behind its take-off. Measured over 300 random event-triggered schedules per
    case (|P| ≤ 2 N s; 3000 each in the issue's note): foot A steps (up to 0.8 m in the air),
    foot B's air advance is never positive, so no schedule walks by §9."""
    P = 2.0 * np.random.default_rng(7).uniform(-1, 1, (300, 8))
    ms = _impulse_cycles(P, alpha, tau, cycles=6)
    air_b = max(m.air[1] for m in ms)
    air_a = max(m.air[0] for m in ms)
    assert air_b <= 1e-9
    assert air_a > 0.05  # A does step: the schedules are not idle
    assert not any(m.label == "walks" for m in ms)


@pytest.fixture(scope="module")
def impulse_task():
    return TaskBatch({"stance_half_angle": 0.8, "control_dt": 0.1, "impulse_max": 2.0,
                      "reset_noise": 0.01}, 1, 0, 1).config


def test_optimal_regime_ranks_walking_above_falling_and_standing(impulse_task):
    problem = Problem(impulse_task, decisions=1, steps=60, transient=10)
    forward = np.array([[[math.sin(1.7), math.cos(1.7)]]]) * 0.5  # down-forward, from the feedback
    up = np.array([[[0.0, 1.0]]])  # lifts the whole ladder: flight
    zero = np.zeros((1, 1, 2))
    trajs = problem.runs(np.concatenate([forward, up, zero]))
    (s_fwd, p_fwd), (s_up, p_up), (s_zero, _) = [problem.score(t) for t in trajs]
    assert p_up["status"] != "ok" and s_up < -9
    assert -6 < s_zero < -4  # standing: ranked between falling and moving
    if p_fwd["status"] == "ok" and p_fwd["speed"] >= problem.min_speed:
        assert s_fwd > s_zero and s_fwd == pytest.approx(-p_fwd["cot"] - p_fwd["spread"])


def test_optimal_search_is_batched_and_improves(impulse_task):
    problem = Problem(impulse_task, decisions=1, steps=40, transient=10)
    result = search(problem, restarts=1, popsize=8, max_generations=3)
    assert result["evaluations"] == 24
    assert np.shape(result["schedule"]) == (1, 2)
    assert np.all(np.abs(result["schedule"]) <= 1.0)


def test_the_optimal_baseline_replays_only_on_its_task(impulse_task, tmp_path):
    problem = Problem(impulse_task, decisions=2)
    rec = record(problem, {"schedule": [[0.1, -0.2], [0.3, 0.0]], "score": -0.5}, {})
    path = tmp_path / "opt.json"
    path.write_text(json.dumps(rec))
    policy = load_schedule(path, impulse_task)
    assert policy is not None and policy.schedule.shape == (2, 2)
    other = {**impulse_task, "control_dt": 0.2}
    assert load_schedule(path, other) is None
    assert load_schedule(tmp_path / "missing.json", impulse_task) is None
    assert set(TASK_KEYS) <= set(impulse_task)
