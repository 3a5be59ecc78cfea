"""`StepladderStepper-v0`: one decision per cycle of the stepper, and the evaluator's cycle
section (training.gait, kind "cycle") on the same control loop."""

import json
import warnings
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import stepladder_env
from stepladder_env.analysis import stepper as st
from stepladder_env.stepper_env import STUCK, cycle_targets
from training import config as config_mod
from training.closed_loop import ClosedLoop, rollout
from training.envs import make_vec_env, resolved_task_config
from training.gait import Section, SectionState, analyze_gait, return_map_jacobian
from training.policies import CycleResidual, DecoratorStepper, load_policy

ID = stepladder_env.STEPPER_ID
RESULTS = Path(__file__).resolve().parents[1] / "docs" / "results"
GAIT = RESULTS / "decorator_gait.json"
PRETRAINED = RESULTS / "decorator"  # the main job's pretrained decorator policy


class Linear:
    """A fixed deterministic 'trained' policy: a = tanh(W obs + c), (N, 14) → (N, 6)."""

    name = "linear"

    def __init__(self, seed=0):
        rng = np.random.default_rng(seed)
        self.w, self.c = 0.3 * rng.standard_normal((6, 14)), 0.1 * rng.standard_normal(6)

    def __call__(self, obs, step):
        return np.tanh(np.asarray(obs, float) @ self.w.T + self.c)


def test_the_env_passes_the_gymnasium_checker():
    env = gym.make(ID)
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=".*infinity.*")  # unbounded angles, as every env
        check_env(env.unwrapped)
    assert env.action_space.shape == (6,)
    assert env.spec.max_episode_steps == 20


def test_a_zero_action_is_the_periodic_stepper_cycle_by_cycle():
    """The env's cycle starts are Stepper.run's, from the same standing state (no noise)."""
    env = gym.make(ID, reset_noise=0.0)
    obs, info = env.reset(seed=0)
    starts = [obs[0]]
    times = [info["t"]]
    for _ in range(5):
        obs, _, term, trunc, info = env.step(np.zeros(6, np.float32))
        assert not term and not trunc
        starts.append(obs[0])
        times.append(info["t"])
        assert abs(info["t"] / 0.02 - round(info["t"] / 0.02)) < 1e-6  # whole control periods
    run = st.run(st.Setup(), [st.PERIODIC], 6 * 3.0)
    assert len(run.cycle_t[0]) >= 6
    np.testing.assert_allclose(times, run.cycle_t[0][:6], atol=1e-9)
    np.testing.assert_allclose(starts, [q[2] for q in run.cycle_q[0][:6]], atol=1e-6)  # float32 obs


def test_the_cycle_reward_is_the_sum_of_the_control_steps():
    env = gym.make(ID, reset_noise=0.0)
    env.reset(seed=0)
    _, reward, _, _, info = env.step(np.zeros(6, np.float32))
    terms = sum(info[k] for k in ("reward_progress", "reward_energy", "reward_fall", "reward_alive"))
    assert reward == pytest.approx(terms, abs=1e-12)
    assert info["reward_progress"] == pytest.approx(info["progress"], abs=1e-12)  # w_progress 1
    assert info["progress"] > 0.05  # the gait's first cycle advances the hip


def test_a_stuck_cycle_ends_the_episode_with_the_fall_penalty():
    env = gym.make(ID, reset_noise=0.0, max_cycle_time=1.0)  # a cycle takes 2.5 s
    env.reset(seed=0)
    _, _, term, trunc, info = env.step(np.zeros(6, np.float32))
    assert term and not trunc
    assert info["failure"] == STUCK
    assert info["t"] == pytest.approx(1.0, abs=1e-9)  # 50 control periods
    assert info["reward_fall"] == -1.0
    assert STUCK in stepladder_env.FAILURE_NAMES.values()


def test_bad_options_are_clear_errors():
    with pytest.raises(ValueError, match="stepper"):
        gym.make(ID, stepper="walk")
    with pytest.raises(ValueError, match="residual_max"):
        gym.make(ID, residual_max=0.0)
    with pytest.raises(ValueError, match="decision"):
        gym.make(ID, decorator_action="accel")
    with pytest.raises(ValueError, match="theta3_max"):
        gym.make(ID, theta3_max=0.3)  # the periodic stepper's targets reach 0.58 rad
    with pytest.raises(ValueError, match="unknown key"):
        gym.make(ID, stepper={"targets": [0.0] * 6, "speed": 1.0})
    with pytest.raises(ValueError, match="6 entries"):
        gym.make(ID, stepper={"targets": [0.0] * 5})
    with pytest.raises(ValueError, match="shape"):
        env = gym.make(ID)
        env.reset(seed=0)
        env.step(np.zeros(1, np.float32))


def test_the_evaluator_replays_the_env_cycle_by_cycle():
    """CycleResidual on the evaluator's ClosedLoop (control rate) from the env's start state
    reaches the env's cycle starts under the same (nonlinear) policy."""
    policy = Linear()
    env = gym.make(ID)
    obs, _ = env.reset(seed=3)
    env_starts = [obs]
    for _ in range(4):
        obs, _, term, _, _ = env.step(policy(obs[None], 0)[0].astype(np.float32))
        env_starts.append(obs)
        if term:
            break
    u = env.unwrapped
    loop = ClosedLoop(u.config, 1)
    first = env_starts[0]
    q0 = np.array([[0.0, 0.0, first[0], first[1], first[2]]])
    loop.set_state("DS", q0, np.zeros((1, 5)))
    ctrl = CycleResidual(policy, u.config["control_dt"], u.config["theta3_max"], u.stepper,
                         u.config["residual_max"])
    loop_starts = []
    for k in range(len(env_starts) * 200):
        o = loop.observe()
        a = ctrl(o, k)
        if ctrl.cycle_start[0]:
            loop_starts.append(o[0])
            if len(loop_starts) == len(env_starts):
                break
        loop.step(a)
    np.testing.assert_allclose(np.array(loop_starts), np.array(env_starts), atol=1e-6)
    assert len(env_starts) >= 3


def test_cycle_targets_clip_to_the_drive_range():
    t = cycle_targets(st.PERIODIC, np.array([0.3, 0.3]), np.array([[1.0] * 6, [-9.0] * 6]), 5.0, 1.5)
    assert t.shape == (2, 6)
    assert np.all(np.abs(t) <= 1.5)
    np.testing.assert_allclose(t[1], np.clip(np.array(st.PERIODIC.targets) - 5.0, -1.5, 1.5))


def test_the_vec_env_seeds_each_row_and_reports_the_task_config():
    venv = make_vec_env(ID, 2, 7, 1, 20, {})
    obs = venv.reset()
    assert obs.shape == (2, 14)
    assert obs[0, 0] != obs[1, 0]  # rows seeded 7 and 8
    again = make_vec_env(ID, 2, 7, 1, 20, {}).reset()
    np.testing.assert_array_equal(obs, again)
    assert venv.config == resolved_task_config(ID, {})
    assert venv.config["decorator_mount"] == "leg_b"


@pytest.mark.parametrize("which", ["open_loop", "stabilized"])
def test_the_cycle_section_jacobian_is_the_periodic_gaits(which):
    """At the recorded fixed point the evaluator's return map (cycle section, restarting the
    controller there) has the record's Floquet multipliers: 1.3475 open loop; stable with
    the cycle feedback. The sampled controller makes the map piecewise smooth, so the
    differences step 1e-6 (at 1e-5 a cycle ends a control period early)."""
    rec = json.loads(GAIT.read_text())
    x = rec["stabilized"]["x"]
    stepper = st.PERIODIC if which == "open_loop" else st.Stepper.from_dict(rec["stabilized"]["controller"])
    config = resolved_task_config(ID, {})
    start = SectionState(0.0, np.array([1, 1], np.uint8), np.array([0, 0, x[0], -x[0], x[1]]),
                         np.array([0, 0, 0, 0, x[2]]), 0.0, 0, 0.0, None)
    stab, why = return_map_jacobian(config, DecoratorStepper(0.02, 1.5, stepper), start,
                                    Section("cycle", relabel=False), 1, 1e-6)
    assert stab is not None, why
    assert stab.fixed_point_residual < 1e-7
    top = abs(stab.multipliers[0])
    if which == "open_loop":
        assert top == pytest.approx(rec["open_loop"]["max_multiplier"], rel=1e-6)
    else:
        assert top < 0.01 and stab.stable


@pytest.mark.parametrize("run", [PRETRAINED, RESULTS / "stepper_downhill"], ids=["flat", "downhill"])
def test_the_pretrained_decorator_policy_walks_a_stable_periodic_gait(run):
    """The main job's pretrained decorator policy (PPO on StepladderStepper-v0), and the one
    trained 0.03 rad downhill, replayed at the control rate from the evaluator's first noisy
    start: 100 s without a fall, walking by MODEL.md §9 on a periodic gait at the cycle starts
    (the record's period: 3 flat, 1 downhill) whose return map is stable (the numbers of its
    evaluation record)."""
    cfg = config_mod.load(run / "config.toml")
    tc = json.loads((run / "task_config.json").read_text())
    assert tc["decision"] == "cycle"
    policy = load_policy(run, cfg, tc)
    evaluation = json.loads((run / "evaluation.json").read_text())["ppo"]
    record = evaluation["gait"]
    # The evaluator's batch of episodes: torch's batched matmul rounds a batch of 4
    # observations differently from one, and the return map's multipliers can move by ~1e-2
    # with the orbit's 1e-7 changes (the previous pretrained model: 0.112 replayed alone
    # against its record's 0.105).
    trajs = rollout(tc, policy, cfg.evaluate.episodes, cfg.evaluate.steps, cfg.evaluate.seed)
    traj = trajs[evaluation["gait_episode"]]
    assert not any(t.failed for t in trajs)
    rep = analyze_gait(tc, traj, policy, None, cfg.evaluate.period_max, cfg.evaluate.tol,
                       cfg.evaluate.min_speed, cfg.evaluate.jacobian_eps)
    assert rep.section == "cycle starts" and rep.found and rep.period == record["period"]
    assert rep.stable and rep.max_multiplier == pytest.approx(record["max_multiplier"], abs=1e-9)
    assert rep.walking.label == "walks"
    assert min(rep.walking.air_share) >= 0.9


def test_the_side_by_side_picture_of_the_decorator_gaits(tmp_path):
    """training.compare draws the four gaits from one noisy start: the hip pin does not move,
    the leg-B gaits do, the PPO policy without a fall."""
    from training.compare import plot

    rows = plot(PRETRAINED, tmp_path / "gaits.png", seconds=20.0)
    assert (tmp_path / "gaits.png").stat().st_size > 10_000
    by = {r["panel"]: r for r in rows}
    assert abs(by["periodic stepper, hip pin"]["distance"]) < 0.01
    assert by["PPO per cycle, leg B"]["status"] == "ok"
    assert by["PPO per cycle, leg B"]["distance"] > 1.0


def test_the_comparison_needs_a_stepper_run():
    from training.compare import main

    with pytest.raises(SystemExit):
        main([str(RESULTS / "impulse"), "--out", "/dev/null"])


def test_the_cores_fallback_stepper_is_the_periodic_one():
    """rust/task.rs `StepperConfig::default()` repeats `stepper.PERIODIC` for a TaskBatch
    built without a `stepper`; the Python side always passes one. They must not drift."""
    assert st.Stepper.from_dict(stepladder_env.TaskBatch.default_config()["stepper"]) == st.PERIODIC
