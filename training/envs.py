"""The environments training uses: the package's SB3 VecEnv and the resolved task config.

Training steps ``stepladder_env.sb3.StepladderVecEnv`` (one Rust call per batch step); the
evaluator rebuilds the same task on ``_core.Simulator`` from the resolved TaskBatch config
(`training.closed_loop`), which `resolved_task_config` returns for an env id and options.
"""

from __future__ import annotations

from typing import Any

from stepladder_env.sb3 import StepladderVecEnv


def make_vec_env(env_id: str, num_envs: int, seed: int, num_threads: int | None,
                 max_episode_steps: int, options: dict[str, Any]) -> StepladderVecEnv:
    """The SB3 VecEnv of `env_id` with `options` over its task defaults, in the lean info mode
    unless `options` says otherwise: training reads the infos of ended envs only (SB3's
    rollouts, VecMonitor, the residual wrapper), and the lean dicts of those are the full
    mode's, so a run is the same bit for bit."""
    options = {"info_mode": "lean", **options}
    return StepladderVecEnv(env_id, num_envs, seed, max_episode_steps=max_episode_steps,
                            num_threads=num_threads, **options)


def resolved_task_config(env_id: str, options: dict[str, Any]) -> dict[str, Any]:
    """The env's resolved TaskBatch config (ValueError/TypeError name a bad option)."""
    return make_vec_env(env_id, 1, 0, 1, 1, options).config
