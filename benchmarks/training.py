"""Section 4: short SB3 PPO runs, their env-steps/s and the share of wall time in the env.

The default training config (``training/configs/default.toml``: its env, options, PPO
hyperparameters, VecNormalize and torch threads), built by ``training.train``'s own
``make_training_env`` and ``build_ppo``, so the env time is what the main job's runs report:
the raw VecEnv's ``reset``/``step_async``/``step_wait`` (the Rust batch and the per-env info
dicts); everything else (policy forward passes, VecMonitor, VecNormalize, buffer, gradient
updates) is the learner's. Of the env time, the Rust batch step's own (``step_seconds``: the
physics and the same-step resets, GIL released), and the rest, the binding's and the
VecEnv's Python overhead, as a fraction of it. A second row gives the env 2 threads (a lone
run on this 2-core machine); a third runs the default config on ``CompassGait-v0`` (a
lighter env: one 0.05 s swing per step) for comparison. Further rows: the default config
with the SB3 VecEnv's full info mode (``info_mode="full"``: an info dict for every env each
step; training uses the lean mode, dicts for the envs that ended only), on 1 and 2 env
threads; and PPO's own ceiling, the same learner on a VecEnv that costs nothing (zero
observations, an episode end every ``max_episode_steps``), its env-steps/s the most any env
could give this PPO on this machine.
"""

from __future__ import annotations

import dataclasses
import time
from typing import Any


def measure(iterations: int, env_id: str | None = None,
            env_threads: int | None = None, info_mode: str | None = None) -> dict[str, Any]:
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
    if info_mode is not None:  # a keyword of the SB3 VecEnv, passed with the env's options
        cfg.env = dataclasses.replace(cfg.env, options={**cfg.env.options, "info_mode": info_mode})
    torch.set_num_threads(cfg.run.torch_threads)
    venv, timer = make_training_env(cfg)
    batch = timer.venv._batch
    model = build_ppo(cfg, venv)
    total = iterations * cfg.ppo.n_steps * cfg.run.num_envs
    rust0 = batch.step_seconds
    t0 = time.perf_counter()
    model.learn(total_timesteps=total)
    wall = time.perf_counter() - t0
    rust = batch.step_seconds - rust0
    venv.close()
    return {
        "section": "training", "env_id": cfg.env.id,
        "options": " ".join(f"{k}={v}" for k, v in cfg.env.options.items()),
        "num_envs": cfg.run.num_envs, "n_steps": cfg.ppo.n_steps, "iterations": iterations,
        "env_steps": total, "wall_s": wall, "env_steps_per_s": total / wall,
        "env_time_s": timer.elapsed, "env_share": timer.elapsed / wall,
        "rust_share": rust / wall, "overhead": (timer.elapsed - rust) / rust,
        "torch_threads": torch.get_num_threads(), "env_threads": cfg.run.env_threads,
    }


def measure_ceiling(iterations: int) -> dict[str, Any]:
    """PPO of the default config on a VecEnv that costs nothing (same spaces, num_envs and
    wrappers: VecMonitor, VecNormalize): PPO's own throughput, the ceiling of any env."""
    import gymnasium as gym
    import numpy as np
    import torch
    from stable_baselines3.common.vec_env import VecEnv, VecMonitor, VecNormalize

    from training.config import DEFAULT_CONFIG, load
    from training.train import build_ppo

    cfg = load(DEFAULT_CONFIG)
    n, limit = cfg.run.num_envs, cfg.env.max_episode_steps
    obs_space = gym.spaces.Box(-np.inf, np.inf, (14,), np.float32)
    act_space = gym.spaces.Box(-1.0, 1.0, (2,), np.float32)

    class FreeVecEnv(VecEnv):
        def __init__(self) -> None:
            super().__init__(n, obs_space, act_space)
            self.elapsed = 0
            self.env_time = 0.0

        def reset(self):
            return np.zeros((n, 14), np.float32)

        def step_async(self, actions) -> None:
            pass

        def step_wait(self):
            t = time.perf_counter()
            self.elapsed += 1
            done = self.elapsed % limit == 0
            dones = np.full(n, done)
            obs = np.zeros((n, 14), np.float32)
            infos = [{"distance": 0.0, "cost_of_transport": 0.0, "failure": "",
                      "terminal_observation": obs[i], "TimeLimit.truncated": True} if done else {}
                     for i in range(n)]
            self.env_time += time.perf_counter() - t
            return obs, np.zeros(n, np.float32), dones, infos

        def close(self) -> None:
            pass

        def get_attr(self, attr_name, indices=None):
            return [None] * n

        def set_attr(self, attr_name, value, indices=None) -> None:
            pass

        def env_method(self, method_name, *args, indices=None, **kwargs):
            return [None] * n

        def env_is_wrapped(self, wrapper_class, indices=None):
            return [False] * n

        def seed(self, seed=None):
            return [None] * n

    torch.set_num_threads(cfg.run.torch_threads)
    raw = FreeVecEnv()
    norm = cfg.normalize
    venv = VecNormalize(VecMonitor(raw, info_keywords=("distance", "cost_of_transport", "failure")),
                        norm_obs=norm.obs, norm_reward=norm.reward, clip_obs=norm.clip_obs,
                        clip_reward=norm.clip_reward, gamma=cfg.ppo.gamma)
    model = build_ppo(cfg, venv)
    total = iterations * cfg.ppo.n_steps * n
    t0 = time.perf_counter()
    model.learn(total_timesteps=total)
    wall = time.perf_counter() - t0
    return {
        "section": "training", "env_id": "(free VecEnv: PPO's ceiling)", "options": "",
        "num_envs": n, "n_steps": cfg.ppo.n_steps, "iterations": iterations,
        "env_steps": total, "wall_s": wall, "env_steps_per_s": total / wall,
        "env_time_s": raw.env_time, "env_share": raw.env_time / wall,
        "torch_threads": torch.get_num_threads(), "env_threads": 0,
    }
