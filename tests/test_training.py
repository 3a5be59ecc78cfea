"""Training, evaluation and the gait detector (training/).

The gait detector is checked on known inputs: a synthetic period-2 sequence, and the passive
Goswami compass gait (period 1, stable, Poincaré multipliers of MODEL.md §6). The smoke test
trains a few thousand PPO steps on 2 envs, saves, loads, evaluates and draws the pictures.
"""

from __future__ import annotations

import json
import time

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")
pytest.importorskip("torch")

from stepladder_env import _core
from training import config as config_mod
from training.closed_loop import ClosedLoop, rollout
from training.gait import (
    Section,
    analyze_gait,
    detect_period,
    passive_fixed_point,
)
from training.policies import PeriodicSchedule, ZeroPolicy

COMPASS = {"gait": "compass", "init": "goswami", "preset": "goswami", "actuation": "impulse"}


@pytest.fixture(autouse=True)
def _one_thread():
    import torch

    torch.set_num_threads(1)


def resolved(options):
    return _core.TaskBatch(options, 1, 0, 1).config


# --- the detector on known inputs ----------------------------------------------------------


def test_detect_period_two_on_a_synthetic_sequence():
    a, b = np.array([0.3, -0.2, 1.0, 0.5]), np.array([0.25, -0.1, 1.2, 0.4])
    rng = np.random.default_rng(0)
    # A decaying transient, then the alternation a, b, a, b, ... with 1e-7 noise.
    xs = [(a if j % 2 == 0 else b) + 0.5 * 0.6**j * rng.normal(size=4) + 1e-7 * rng.normal(size=4)
          for j in range(40)]
    det = detect_period(["SS"] * len(xs), xs, k_max=4, tol=1e-4)
    assert det.period == 2
    assert det.residuals[1] > 0.05  # not period 1
    assert det.residuals[2] < 1e-5
    assert det.residuals[4] < 1e-5  # a multiple of the period matches too


def test_detect_period_prefers_a_multiple_that_repeats_much_better():
    a, b = np.array([0.3, 0.1]), np.array([0.2, 0.4])
    # Period 4 whose two halves differ by 5e-4: passes tol = 1e-3 at k = 2, exact at k = 4.
    cycle = [a, b, a + 5e-4, b]
    xs = [cycle[j % 4] for j in range(24)]
    det = detect_period(["DS"] * 24, xs, k_max=4, tol=1e-3)
    assert det.residuals[2] == pytest.approx(5e-4)
    assert det.period == 4


def test_detect_period_modes_must_match_and_aperiodic_is_none():
    xs = [np.array([1.0])] * 12
    keys = ["DS", "SS"] * 6
    det = detect_period(keys, xs, k_max=1)
    assert det.period is None and det.residuals[1] == float("inf")
    rng = np.random.default_rng(1)
    det = detect_period(["SS"] * 30, list(rng.normal(size=(30, 3))), k_max=4, tol=1e-3)
    assert det.period is None


def test_passive_goswami_fixed_point_matches_model_md():
    cfg = resolved(COMPASS)
    fp = passive_fixed_point(cfg)
    assert fp is not None
    # MODEL.md §6 in our convention: θ1 = −θ_s, θ2 = −θ_ns, rates negated (published at g = 9.8;
    # the preset's g = 9.81 moves them in the 4th digit).
    np.testing.assert_allclose(fp.x, [-0.2187, 0.3234, 1.0918, 0.3772], atol=2e-3)
    assert fp.step_time == pytest.approx(0.7343, abs=2e-4)
    moduli = sorted((abs(m) for m in fp.multipliers), reverse=True)
    assert moduli[0] == pytest.approx(0.58, abs=0.01)  # a complex pair
    assert moduli[1] == pytest.approx(0.58, abs=0.01)
    assert abs(fp.multipliers[0].imag) > 0.1
    assert moduli[2] == pytest.approx(0.13, abs=0.01)


def test_detector_on_the_passive_goswami_gait_period_one_stable():
    cfg = resolved({**COMPASS, "reset_noise": 0.01})
    fp = passive_fixed_point(cfg)
    traj = rollout(cfg, ZeroPolicy(2), 1, 400, seed=3, compass_start=fp.x)[0]
    assert not traj.failed
    rep = analyze_gait(cfg, traj, ZeroPolicy(2), Section("touchdown", "any", relabel=True))
    assert rep.found and rep.period == 1
    assert rep.residuals[1] < 1e-6
    assert rep.stride_time == pytest.approx(0.7343, abs=1e-3)
    # Step length of the Goswami gait: 2 l sin(15.53°) with l = 1 m.
    assert rep.stride_length == pytest.approx(2 * np.sin(np.deg2rad(15.53)), abs=2e-3)
    assert rep.stable is True
    moduli = sorted((abs(m) for m in rep.multipliers), reverse=True)
    assert moduli[0] == pytest.approx(0.58, abs=0.01)
    assert moduli[2] == pytest.approx(0.13, abs=0.01)


def test_open_loop_impulse_schedule_is_not_a_stable_gait():
    """MODEL.md §7: an open-loop periodic impulse schedule does not keep walking."""
    cfg = resolved({"stance_half_angle": 0.8, "control_dt": 0.1, "reset_noise": 0.0})
    f = np.deg2rad([45.0, 135.0])
    policy = PeriodicSchedule(np.stack([np.sin(f), np.cos(f)], axis=1))
    traj = rollout(cfg, policy, 1, 200, seed=0)[0]
    assert traj.distance > 0.1  # it walks a while ...
    rep = analyze_gait(cfg, traj, policy)
    assert not rep.found  # ... but falls before it repeats


# --- the closed loop mirrors the env -------------------------------------------------------


@pytest.mark.parametrize("options", [
    {"stance_half_angle": 0.8, "control_dt": 0.1, "reset_noise": 0.0},
    {"actuation": "decorator", "reset_noise": 0.0},
    {"actuation": "decorator", "decorator_mount": "leg_b", "reset_noise": 0.0},
    {"preset": "goswami", "gait": "compass", "init": "goswami", "impulse_max": 1.0,
     "decision": "touchdown", "reset_noise": 0.0},
])
def test_closed_loop_matches_task_batch(options):
    batch = _core.TaskBatch(options, 3, 0, 1)
    obs_env = batch.reset()
    loop = ClosedLoop(batch.config, 3)
    goswami = options.get("init") == "goswami"
    # The compass start is rebuilt from the batch's first state (equal to rounding: ~1e-18 in
    # a foot height), so that case compares to a looser tolerance. The others agree to rounding:
    # the mirror's geometry takes numpy's sin/cos, the core its own (rust/model/trig.rs, within
    # 1 ulp of the C library's), so heights and progress may differ by ~1e-16.
    start = np.concatenate([batch.q[0, 2:4], batch.qd[0, 2:4]]) if goswami else None
    loop.reset(0, start)

    def same(a, b):
        if goswami:
            np.testing.assert_allclose(a, b, rtol=1e-9, atol=1e-9)
        else:
            np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-14)

    same(obs_env, loop.observe())
    rng = np.random.default_rng(1)
    for _ in range(20):
        a = rng.uniform(-0.6, 0.6, (3, batch.act_dim)) * (0.05 if goswami else 1.0)
        obs_env, _, term, info = batch.step(a)
        res = loop.step(a)
        same(obs_env, loop.observe())
        same(info["progress"], res.progress)
        same(info["energy_step"], res.energy_step)
        np.testing.assert_array_equal(term, res.terminated)
        if goswami:
            np.testing.assert_allclose(info["t"], loop.sim.t, rtol=1e-9)


# --- config --------------------------------------------------------------------------------


def test_default_config_loads_validates_and_round_trips(tmp_path):
    cfg = config_mod.load()
    config_mod.validate_env(cfg)
    cfg.save(tmp_path / "c.toml")
    assert config_mod.load(tmp_path / "c.toml") == cfg


def test_config_errors_name_the_key(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("[ppo]\nlearnig_rate = 1e-3\n")
    with pytest.raises(config_mod.ConfigError, match=r"ppo\.learnig_rate"):
        config_mod.load(bad)
    bad.write_text("[run]\nnum_envs = 'four'\n")
    with pytest.raises(config_mod.ConfigError, match=r"run\.num_envs"):
        config_mod.load(bad)
    bad.write_text("[env.options]\ncontrol_dt = -1.0\n")
    with pytest.raises(config_mod.ConfigError, match="control_dt"):
        config_mod.validate_env(config_mod.load(bad))


def test_search_expands_variants_sweeps_and_seeds():
    from training.search import expand

    specs = expand(config_mod.load())
    names = [s.name for s in specs]
    assert len(names) == len(set(names))
    spec = next(s for s in specs if s.name == "impulse-control_dt=0.2-s0")  # a sweep
    assert spec.config["env"]["options"]["control_dt"] == 0.2
    assert spec.config["run"]["seed"] == 0
    seeds = {s.name: s.config["run"]["seed"] for s in specs if s.variant == "stepper"}
    assert seeds == {"stepper-s0": 0, "stepper-s1": 1, "stepper-s2": 2}  # the variant's seeds
    assert next(s for s in specs if s.variant == "compass").sanity


def test_same_gait_compares_verdict_period_label_and_stride():
    from training.time_to_gait import same_gait
    final = {"gait": True, "period": 1, "walking": "skates", "stride": 0.30, "speed": 3.0}
    assert same_gait(dict(final, stride=0.28), final)
    assert not same_gait(dict(final, stride=0.26), final)  # 13 % shorter
    assert not same_gait(dict(final, period=2), final)
    assert not same_gait(dict(final, walking="walks"), final)
    assert not same_gait(dict(final, gait=False), final)
    standing = {"gait": False, "period": None, "walking": "stands", "stride": None, "speed": 0.0}
    assert same_gait(dict(standing), standing)


# --- the smoke test ------------------------------------------------------------------------


def test_smoke_train_save_load_evaluate_show(tmp_path):
    from training.evaluate import evaluate_run
    from training.show import show_run
    from training.train import train

    t0 = time.perf_counter()
    cfg = config_mod.load(overrides=[
        'env.id="StepladderImpulse-v0"', "run.num_envs=2", "run.total_timesteps=3000",
        "run.checkpoint_freq=2000", "run.progress_bar=false", "ppo.n_steps=256",
        "ppo.batch_size=128", "ppo.n_epochs=2", "evaluate.episodes=2", "evaluate.steps=60",
    ])
    run_dir, tp = train(cfg, tmp_path / "run", quiet=True)
    for f in ("model.zip", "vecnormalize.pkl", "config.toml", "task_config.json",
              "progress.csv", "monitor.csv", "throughput.json"):
        assert (run_dir / f).exists(), f
    assert list((run_dir / "checkpoints").glob("ppo_*_steps.zip"))
    assert list(run_dir.glob("events.out.tfevents.*"))
    assert tp.env_steps >= 3000 and 0 < tp.env_share < 1
    assert config_mod.load(run_dir / "config.toml") == cfg

    results = evaluate_run(run_dir)
    from training.evaluate import OPTIMAL_RECORD
    assert set(results) == {"ppo", "zero", "random", "feedback"} | (
        {"optimal"} if OPTIMAL_RECORD.exists() else set())
    # Time to the gait: each checkpoint's wall time is recorded and its policy compared.
    from training.time_to_gait import checkpoints, time_to_gait
    cps = checkpoints(run_dir)
    assert [c[0] for c in cps] == [2000] and 0 < cps[0][1] < tp.wall_s
    ttg = time_to_gait(run_dir, cfg, results["ppo"].row(), tp.wall_s)
    assert ttg["checkpoints"] >= 1
    assert (ttg["gait_at_steps"], ttg["gait_at_s"]) in {(2000, cps[0][1]), (3000, tp.wall_s)}
    data = json.loads((run_dir / "evaluation.json").read_text())
    assert len(data["ppo"]["episodes"]) == 2
    assert (run_dir / "evaluation.md").read_text().startswith("| policy")

    paths = show_run(run_dir, seconds=1.0, video=False)
    for name in ("angles.png", "phase.png", "poincare.png", "energy.png", "walker.gif",
                 "learning.png"):
        assert (run_dir / "show" / name).exists(), name
    assert all(p.exists() for p in paths)
    # One evaluation feeds everything: the pictures' gait report (their titles: its summary) is
    # the evaluation record's, the one behind the table row.
    shown = json.loads((run_dir / "show" / "gait.json").read_text())
    assert shown == json.loads(json.dumps(data["ppo"]["gait"], default=str))
    from training.gait import GaitReport
    title = GaitReport.from_dict(data["ppo"]["gait"]).summary()
    row = data["ppo"]["row"]
    if row.get("period"):
        assert f"period {row['period']}" in title
    assert time.perf_counter() - t0 < 90


def test_a_saved_run_resumes(tmp_path):
    """Train, save, resume: the step counter goes on, the normalization statistics are the
    saved ones updated, the continuation is logged apart, and the resumed model loads."""
    import pickle

    from stable_baselines3 import PPO

    from training.train import resume, train

    cfg = config_mod.load(overrides=[
        'env.id="CompassGait-v0"', "run.num_envs=2", "run.total_timesteps=1024",
        "run.checkpoint_freq=0", "run.progress_bar=false", "ppo.n_steps=256",
        "ppo.batch_size=128", "ppo.n_epochs=1",
    ])
    run_dir, _ = train(cfg, tmp_path / "run", quiet=True)

    def obs_count():
        with open(run_dir / "vecnormalize.pkl", "rb") as f:
            return pickle.load(f).obs_rms.count

    count_before = obs_count()
    first = PPO.load(run_dir / "model.zip", device="cpu").num_timesteps
    run_dir, tp = resume(run_dir, 1024, quiet=True)
    assert tp.env_steps == 1024
    assert PPO.load(run_dir / "model.zip", device="cpu").num_timesteps == first + 1024
    assert (run_dir / "resume-1" / "progress.csv").exists()
    assert (run_dir / "resume-1" / "monitor.csv").exists()
    assert obs_count() > count_before  # the saved statistics, updated by the continuation
    with pytest.raises(ValueError, match="not a finished run"):
        resume(tmp_path, 10)
