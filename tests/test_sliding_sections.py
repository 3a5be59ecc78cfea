"""Sections with sliding feet (issue: a true Jacobian for every gait): every section state can
be restarted with ``Simulator.set_state`` (per-foot contact states) and perturbed, so the
detector's stability is a return-map Jacobian, never the episode's own contraction."""

import json
from pathlib import Path

import numpy as np
import pytest

from stepladder_env import Simulator
from stepladder_env._core import TaskBatch
from training import config as config_mod
from training.closed_loop import ClosedLoop, feet_of_mode, geometry_of, rollout, settable_mode
from training.gait import (
    Section,
    SectionState,
    analyze_gait,
    coordinates_to_state,
    foot_speeds,
    return_map,
    return_map_jacobian,
    section_coordinates,
)
from training.policies import load_policy

PRETRAINED = Path(__file__).resolve().parents[1] / "docs" / "results" / "impulse"


def _task(options):
    return ClosedLoop(TaskBatch(options | {"reset_noise": 0.0}, 1, 0, 1).config, 1)


@pytest.mark.parametrize("feet", [(2, 1), (1, 3), (2, 2), (3, 3), (2, 0), (0, 3), (3, 0)])
@pytest.mark.parametrize("decorator", [False, True])
def test_sliding_state_round_trips_through_set_state(feet, decorator):
    """coordinates → (mode, q, q̇) → Simulator → coordinates is the identity, and the foot on
    the ground really slides at the speed the coordinates say (normal velocity 0)."""
    opts = {"actuation": "decorator", "decorator_mount": "leg_b"} if decorator else {}
    loop = _task({"stance_half_angle": 0.5, **opts})
    geo = geometry_of(loop.cfg)
    feet = np.array(feet, dtype=np.uint8)
    key = "feet:" + "".join(map(str, feet))
    both = feet[0] and feet[1]
    dec_q, dec_v = ([0.3], [-0.4]) if decorator else ([], [])
    if both:
        # Speeds that match the codes: ṡ_B − ṡ_A = 2 l cos θ1 θ̇1 on flat ground.
        th1 = 0.45
        speed = {1: 0.0, 2: 0.05, 3: -0.05}
        v_a, v_b = speed[int(feet[0])], 2 * speed[int(feet[1])]
        th1d = (v_b - v_a) / (2 * geo.l * np.cos(th1))
        v_free = [v_a] if feet[0] >= 2 and feet[1] >= 2 else []
        x = np.array([th1, *dec_q, *v_free, th1d, *dec_v])
    else:
        v = 0.07 if max(feet) == 2 else -0.07
        x = np.array([0.45, -0.3, *dec_q, v, 0.8, -1.1, *dec_v])
    mode, q, qd = coordinates_to_state(geo, key, x, None)
    assert mode == settable_mode(feet) and np.array_equal(feet_of_mode(mode), feet)
    loop.set_state(mode, q[None], qd[None], 0.0)
    assert np.array_equal(loop.feet[0], feet)
    key2, x2 = section_coordinates(geo, loop.feet[0], loop.q[0], loop.qd[0], relabel=False)
    assert key2 == key
    np.testing.assert_allclose(x2, x, rtol=0, atol=1e-12)
    s = foot_speeds(geo, loop.q[0], loop.qd[0])
    for k in range(2):
        if feet[k] >= 2:
            assert np.sign(s[k]) == (1.0 if feet[k] == 2 else -1.0)
    # The feet on the ground stay on it: normal velocity 0 (hip and foot B from the state).
    vb = loop.qd[0, 0:2] + geo.l * (np.array([np.cos(q[2]), -np.sin(q[2])]) * qd[2]
                                    - np.array([np.cos(q[3]), -np.sin(q[3])]) * qd[3])
    for k, v in enumerate((loop.qd[0, 0:2], vb)):
        if feet[k]:
            assert abs(v @ geo.normal) < 1e-12


def test_set_state_rejects_a_slide_against_its_velocity_and_changes_nothing():
    """A foot declared "slide+" that moves backwards is not a consistent state (friction
    would push it on): a ValueError naming env and foot, and no env is changed."""
    from stepladder_env import Params
    sim = Simulator(Params.preset("stepladder"), num_envs=2)
    before = sim.q.copy()
    q = np.array([[0, 0, 0.4, -0.4, 0]] * 2, float)
    good = np.array([0.1, 0, 0.04, -0.04, 0])  # A forward, B forward faster (the arch opens)
    bad = np.array([-0.1, 0, 0.04, -0.04, 0])  # both feet backwards (B at −0.012 m/s)
    with pytest.raises(ValueError, match=r"env 1: foot [AB] is declared sliding forward"):
        sim.set_state(["slide+,slide+", "slide+,slide+"], q, np.stack([good, bad]))
    np.testing.assert_array_equal(sim.q, before)
    sim.set_state(["slide+,slide+", "slide-,slide-"], q, np.stack([good, bad]))
    assert sim.feet.tolist() == [[2, 2], [3, 3]]


@pytest.fixture(scope="module")
def skating_gait():
    """The pretrained hip-impulse policy (docs/results/impulse): a period-one gait at the
    decision instants with foot A sliding at every decision (the section the old detector could
    not restart)."""
    cfg = config_mod.load(PRETRAINED / "config.toml")

    tc = json.loads((PRETRAINED / "task_config.json").read_text())
    policy = load_policy(PRETRAINED, cfg, tc)
    # The evaluator's episode length: the orbit contracts slowly (|λ| 0.97 on the current
    # model), and 300 decisions left it 1.4e-5 from its fixed point.
    traj = rollout(tc, policy, 1, cfg.evaluate.steps, cfg.evaluate.seed)[0]
    return tc, policy, traj


def test_detector_differentiates_a_sliding_section(skating_gait):
    tc, policy, traj = skating_gait
    rep = analyze_gait(tc, traj, policy, Section("decision", "any", relabel=False))
    assert rep.found and rep.period == 1
    assert any(c >= 2 for c in traj.feet[-1]), "the section state has a sliding foot"
    assert rep.multipliers is not None and "contraction" not in rep.note
    assert rep.fixed_point_residual < 1e-5
    assert rep.stable == (rep.max_multiplier < 1)


def test_jacobian_predicts_a_finite_perturbation(skating_gait):
    """The Jacobian is the map's linearization: a restarted copy perturbed by δ (1e-4, linear
    here to ~1 %, while the map's noise of ~1e-8 per period matters below ~1e-6) is where
    J³ δ says after three periods, to 5 %."""
    tc, policy, traj = skating_gait
    geo = geometry_of(tc)
    k = len(traj.t) - 2
    start = SectionState(float(traj.t[k]), traj.feet[k], traj.q[k], traj.qd[k], 0.0, k, 0.0, None)
    section = Section("decision", "any", False)
    key, x0 = section_coordinates(geo, start.feet, start.q, start.qd, False)
    stab, why = return_map_jacobian(tc, policy, start, section, 1)
    assert stab is not None, why
    delta = 1e-4 * np.array([1.0, -0.5, 0.3])
    base = return_map(tc, policy, start, section, 3)
    state = coordinates_to_state(geo, key, x0 + delta, None)
    state[1][4] = start.q[4]  # the inert θ3 of the impulse task, which the policy observes
    pert = return_map(tc, policy, start, section, 3, start_state=state)
    _, xb = section_coordinates(geo, base.feet, base.q, base.qd, False)
    _, xp = section_coordinates(geo, pert.feet, pert.q, pert.qd, False)
    predicted = np.linalg.matrix_power(stab.jacobian, 3) @ delta
    assert np.linalg.norm(xp - xb - predicted) < 0.05 * np.linalg.norm(predicted)
