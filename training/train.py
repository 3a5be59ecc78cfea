"""PPO (stable-baselines3) over the batched simulator: one run, one directory.

    python -m training.train                                  # training/configs/default.toml
    python -m training.train --config my.toml --set run.seed=3 --set run.name=s3

The run directory ``<run.runs_dir>/<run.name>/`` receives

    config.toml          the resolved config (loads back with ``training.config.load``)
    task_config.json     the env's resolved TaskBatch config (what the evaluator rebuilds)
    progress.csv, events.out.tfevents.*   SB3's logger: CSV and TensorBoard
    monitor.csv          one line per finished episode (VecMonitor): reward, length,
                         distance, cost of transport, failure code
    checkpoints/         ppo_<steps>_steps.zip with its vecnormalize statistics
    model.zip, vecnormalize.pkl           the final policy and its normalization
    throughput.json      env steps/s of PPO and the share of wall time spent in the env step
"""

from __future__ import annotations

import argparse
import json
import shutil
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np


@dataclass
class Throughput:
    env_steps: int
    wall_s: float  # learn() wall time
    env_step_s: float  # time inside the VecEnv's step (the Rust batch and its info dicts)
    env_steps_per_s: float
    env_share: float  # env_step_s / wall_s

    def summary(self) -> str:
        return (f"{self.env_steps} env steps in {self.wall_s:.1f} s: "
                f"{self.env_steps_per_s:.0f} steps/s, {100 * self.env_share:.0f}% in the env step")


def _timed_vec_env(venv):
    """A VecEnvWrapper that accumulates the wall time of reset and step_wait."""
    from stable_baselines3.common.vec_env import VecEnvWrapper

    class EnvTimer(VecEnvWrapper):
        def __init__(self, venv):
            super().__init__(venv)
            self.elapsed = 0.0

        def reset(self):
            t = time.perf_counter()
            obs = self.venv.reset()
            self.elapsed += time.perf_counter() - t
            return obs

        def step_async(self, actions):
            t = time.perf_counter()
            self.venv.step_async(actions)
            self.elapsed += time.perf_counter() - t

        def step_wait(self):
            t = time.perf_counter()
            out = self.venv.step_wait()
            self.elapsed += time.perf_counter() - t
            return out

    return EnvTimer(venv)


def make_training_env(cfg, run_dir: Path | None = None, monitor_name: str = "monitor.csv"):
    """raw VecEnv → EnvTimer → VecMonitor → VecNormalize, as PPO sees it."""
    from stable_baselines3.common.vec_env import VecMonitor, VecNormalize

    from training.envs import make_vec_env

    raw = make_vec_env(cfg.env.id, cfg.run.num_envs, cfg.run.seed, cfg.run.env_threads,
                       cfg.env.max_episode_steps, cfg.task_options())
    timer = _timed_vec_env(raw)
    inner = timer
    if cfg.env.residual == "stepper":
        from training.residual import StepperResidualVecEnv

        inner = StepperResidualVecEnv(timer, raw.config["control_dt"], raw.config["theta3_max"],
                                      cfg.env.residual_max)
    monitor = VecMonitor(inner, filename=str(run_dir / monitor_name) if run_dir else None,
                         info_keywords=("distance", "cost_of_transport", "failure"))
    n = cfg.normalize
    venv = VecNormalize(monitor, norm_obs=n.obs, norm_reward=n.reward, clip_obs=n.clip_obs,
                        clip_reward=n.clip_reward, gamma=cfg.ppo.gamma)
    return venv, timer


def _metrics_callback(timer):
    """Logs the walking metrics of finished episodes and the env's share of wall time."""
    from stable_baselines3.common.callbacks import BaseCallback

    class WalkingMetrics(BaseCallback):
        def _on_training_start(self) -> None:
            self.t0 = time.perf_counter()

        def _on_step(self) -> bool:
            return True

        def _on_rollout_end(self) -> None:
            buf = list(self.model.ep_info_buffer)
            if buf:
                dist = [e["distance"] for e in buf]
                self.logger.record("walk/ep_distance_mean", float(np.mean(dist)))
                self.logger.record("walk/ep_distance_max", float(np.max(dist)))
                self.logger.record("walk/ep_fail_rate",
                                   float(np.mean([bool(e["failure"]) for e in buf])))
                cot = [e["cost_of_transport"] for e in buf if np.isfinite(e["cost_of_transport"])]
                if cot:
                    self.logger.record("walk/ep_cot_median", float(np.median(cot)))
            wall = time.perf_counter() - self.t0
            if wall > 0:
                self.logger.record("time/env_share", timer.elapsed / wall)

    return WalkingMetrics()


def _checkpoint_clock(save_freq: int, folder: Path):
    """Records the env steps and the wall time since learn() began at each checkpoint (the
    CheckpointCallback's calls), in ``folder/clock.json`` (training.time_to_gait reads it)."""
    from stable_baselines3.common.callbacks import BaseCallback

    from training.time_to_gait import CLOCK_FILE

    class CheckpointClock(BaseCallback):
        def _on_training_start(self) -> None:
            self.t0, self.clock = time.perf_counter(), {}

        def _on_step(self) -> bool:
            if self.n_calls % save_freq == 0:
                self.clock[str(self.num_timesteps)] = time.perf_counter() - self.t0
                folder.mkdir(parents=True, exist_ok=True)
                (folder / CLOCK_FILE).write_text(json.dumps(self.clock, indent=1))
            return True

    return CheckpointClock()


def build_ppo(cfg, venv):
    import torch
    from stable_baselines3 import PPO

    p = cfg.ppo
    policy_kwargs = {
        "net_arch": {"pi": list(p.net_arch), "vf": list(p.net_arch)},
        "activation_fn": {"tanh": torch.nn.Tanh, "relu": torch.nn.ReLU}[p.activation],
        "log_std_init": p.log_std_init,
    }
    return PPO(
        "MlpPolicy", venv, learning_rate=p.learning_rate, n_steps=p.n_steps,
        batch_size=p.batch_size, n_epochs=p.n_epochs, gamma=p.gamma, gae_lambda=p.gae_lambda,
        clip_range=p.clip_range, ent_coef=p.ent_coef, vf_coef=p.vf_coef,
        max_grad_norm=p.max_grad_norm, target_kl=p.target_kl or None,
        policy_kwargs=policy_kwargs, seed=cfg.run.seed, device=cfg.run.device, verbose=0,
    )


def train(cfg, run_dir: str | Path | None = None, quiet: bool = False,
          callbacks: list | None = None) -> tuple[Path, Throughput]:
    """Trains PPO per `cfg` into `run_dir` (default ``runs_dir/name``); returns it and the
    measured throughput. `callbacks`: more SB3 callbacks (the Ray backend's reporter)."""
    import torch
    from stable_baselines3.common.callbacks import CallbackList, CheckpointCallback
    from stable_baselines3.common.logger import configure

    from training.config import validate_env

    task_cfg = validate_env(cfg)
    run_dir = Path(run_dir) if run_dir is not None else Path(cfg.run.runs_dir) / cfg.run.name
    run_dir.mkdir(parents=True, exist_ok=True)
    # A rerun under the same name starts clean: an earlier run's checkpoints, TensorBoard
    # files and pictures would otherwise mix into this one's (only those artifacts go).
    for stale in [*run_dir.glob("events.out.tfevents.*"), run_dir / "checkpoints", run_dir / "show"]:
        if stale.is_dir():
            shutil.rmtree(stale)
        elif stale.exists():
            stale.unlink()
    cfg.save(run_dir / "config.toml")
    (run_dir / "task_config.json").write_text(json.dumps(task_cfg, indent=2))

    torch.set_num_threads(cfg.run.torch_threads)  # PPO(seed=...) seeds random, numpy, torch

    venv, timer = make_training_env(cfg, run_dir)
    model = build_ppo(cfg, venv)
    formats = ["csv", "tensorboard"] if cfg.run.progress_bar or quiet else \
        ["stdout", "csv", "tensorboard"]
    model.set_logger(configure(str(run_dir), formats))
    callbacks = [_metrics_callback(timer), *(callbacks or [])]
    if cfg.run.checkpoint_freq > 0:
        save_freq = max(cfg.run.checkpoint_freq // cfg.run.num_envs, 1)
        callbacks.append(CheckpointCallback(
            save_freq=save_freq, save_path=str(run_dir / "checkpoints"), name_prefix="ppo",
            save_vecnormalize=True))
        callbacks.append(_checkpoint_clock(save_freq, run_dir / "checkpoints"))
    t0 = time.perf_counter()
    model.learn(cfg.run.total_timesteps, callback=CallbackList(callbacks),
                progress_bar=cfg.run.progress_bar and not quiet)
    wall = time.perf_counter() - t0
    model.save(run_dir / "model.zip")
    venv.save(str(run_dir / "vecnormalize.pkl"))
    steps = int(model.num_timesteps)
    tp = Throughput(env_steps=steps, wall_s=wall, env_step_s=timer.elapsed,
                    env_steps_per_s=steps / wall, env_share=timer.elapsed / wall)
    (run_dir / "throughput.json").write_text(json.dumps(asdict(tp), indent=2))
    model.logger.close()
    venv.close()
    return run_dir, tp


def resume(run_dir: str | Path, extra_timesteps: int, quiet: bool = False) -> tuple[Path, Throughput]:
    """Continues a saved run: its resolved config, its model and its VecNormalize statistics;
    PPO learns `extra_timesteps` more env steps (its step counter and schedules go on) and
    the model and statistics are saved over the old ones. The continuation's logs go to
    ``run_dir/resume-<k>/`` (the first part's logs stay as they are)."""
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.logger import configure
    from stable_baselines3.common.vec_env import VecNormalize

    from training.config import load

    run_dir = Path(run_dir)
    if not (run_dir / "model.zip").exists() or not (run_dir / "vecnormalize.pkl").exists():
        raise ValueError(f"{run_dir}: not a finished run (needs model.zip and vecnormalize.pkl)")
    if extra_timesteps <= 0:
        raise ValueError(f"`extra_timesteps` must be > 0, got {extra_timesteps}")
    cfg = load(run_dir / "config.toml")
    k = 1 + len(list(run_dir.glob("resume-*")))
    log_dir = run_dir / f"resume-{k}"
    log_dir.mkdir()
    torch.set_num_threads(cfg.run.torch_threads)
    fresh, timer = make_training_env(cfg, log_dir)
    venv = VecNormalize.load(str(run_dir / "vecnormalize.pkl"), fresh.venv)
    model = PPO.load(run_dir / "model.zip", env=venv, device=cfg.run.device)
    model.set_logger(configure(str(log_dir), ["csv", "tensorboard"]))
    t0 = time.perf_counter()
    before = int(model.num_timesteps)
    model.learn(extra_timesteps, callback=_metrics_callback(timer), reset_num_timesteps=False,
                progress_bar=cfg.run.progress_bar and not quiet)
    wall = time.perf_counter() - t0
    model.save(run_dir / "model.zip")
    venv.save(str(run_dir / "vecnormalize.pkl"))
    steps = int(model.num_timesteps) - before
    tp = Throughput(env_steps=steps, wall_s=wall, env_step_s=timer.elapsed,
                    env_steps_per_s=steps / wall, env_share=timer.elapsed / wall)
    (log_dir / "throughput.json").write_text(json.dumps(asdict(tp), indent=2))
    model.logger.close()
    venv.close()
    return run_dir, tp


def add_config_arguments(parser: argparse.ArgumentParser) -> None:
    from training.config import DEFAULT_CONFIG

    parser.add_argument("--config", default=str(DEFAULT_CONFIG),
                        help="TOML config (default: %(default)s)")
    parser.add_argument("--set", action="append", default=[], metavar="TABLE.KEY=VALUE",
                        help="override a config value, TOML syntax (repeatable), "
                             "e.g. --set run.total_timesteps=50000")


def main(argv: list[str] | None = None) -> dict[str, Any]:
    parser = argparse.ArgumentParser(prog="python -m training.train", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    add_config_arguments(parser)
    parser.add_argument("--run-dir", help="run directory (default: runs_dir/run.name)")
    parser.add_argument("--no-evaluate", action="store_true",
                        help="skip the evaluation after training")
    parser.add_argument("--resume", metavar="RUN_DIR",
                        help="continue a saved run (its own config) for --steps more env steps")
    parser.add_argument("--steps", type=int, default=100_000,
                        help="with --resume: extra env steps (default: %(default)s)")
    args = parser.parse_args(argv)
    from training.config import load

    if args.resume:
        run_dir, tp = resume(args.resume, args.steps)
    else:
        cfg = load(args.config, args.set)
        run_dir, tp = train(cfg, args.run_dir)
    print(f"train: {run_dir}: {tp.summary()}")
    out: dict[str, Any] = {"run_dir": str(run_dir), "throughput": asdict(tp)}
    if not args.no_evaluate:
        from training.evaluate import evaluate_run

        results = evaluate_run(run_dir)
        for ev in results.values():
            print(ev.summary())
        out["evaluation"] = {name: ev.row() for name, ev in results.items()}
    return out


if __name__ == "__main__":
    main()
