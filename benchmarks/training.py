"""Section 4: short SB3 PPO runs, their env-steps/s and the share of wall time in the env.

The default training config (``training/configs/default.toml``: its env, options, PPO
hyperparameters, VecNormalize and torch threads), built by ``training.train``'s own
``make_training_env`` and ``build_ppo``, so the env time is what the main job's runs report:
the raw VecEnv's ``reset``/``step_async``/``step_wait`` (the Rust batch and the per-env info
dicts); everything else (policy forward passes, VecMonitor, VecNormalize, buffer, gradient
updates) is the learner's. A second row gives the env 2 threads (a lone run on this 2-core
machine); a third runs the default config on ``CompassGait-v0`` (a lighter env: one 0.05 s
swing per step) for comparison.
"""

from __future__ import annotations

import dataclasses
import time
from typing import Any


def measure(iterations: int, env_id: str | None = None,
            env_threads: int | None = None) -> dict[str, Any]:
    """`iterations` PPO rollouts + updates of the default config; with `env_id`, on that env
    at its own defaults (the config's env options belong to its env); with `env_threads`,
    the Rust batch on that many threads (the learner and the env alternate, so a lone run
    can give the env both cores; the search runs two at once and keeps one each)."""
    import torch

    from training.config import DEFAULT_CONFIG, load
    from training.train import build_ppo, make_training_env

    cfg = load(DEFAULT_CONFIG)
    if env_id is not None:
        cfg.env = dataclasses.replace(cfg.env, id=env_id, options={})
    if env_threads is not None:
        cfg.run = dataclasses.replace(cfg.run, env_threads=env_threads)
    torch.set_num_threads(cfg.run.torch_threads)
    venv, timer = make_training_env(cfg)
    model = build_ppo(cfg, venv)
    total = iterations * cfg.ppo.n_steps * cfg.run.num_envs
    t0 = time.perf_counter()
    model.learn(total_timesteps=total)
    wall = time.perf_counter() - t0
    venv.close()
    return {
        "section": "training", "env_id": cfg.env.id,
        "options": " ".join(f"{k}={v}" for k, v in cfg.env.options.items()),
        "num_envs": cfg.run.num_envs, "n_steps": cfg.ppo.n_steps, "iterations": iterations,
        "env_steps": total, "wall_s": wall, "env_steps_per_s": total / wall,
        "env_time_s": timer.elapsed, "env_share": timer.elapsed / wall,
        "torch_threads": torch.get_num_threads(), "env_threads": cfg.run.env_threads,
    }
