"""The environments training uses: the package's SB3 VecEnv and the resolved task config.

Training steps ``stepladder_env.sb3.StepladderVecEnv`` (one Rust call per batch step); the
evaluator rebuilds the same task on ``_core.Simulator`` from the resolved TaskBatch config
(`training.closed_loop`), which `resolved_task_config` returns for an env id and options.
`StepladderStepper-v0`, whose step is a whole cycle of a length that differs between envs,
has no batched form: its VecEnv runs one env per row (`StepperVecEnv`).
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
from stable_baselines3.common.vec_env import DummyVecEnv

from stepladder_env import STEPPER_ID
from stepladder_env.sb3 import StepladderVecEnv


class StepperVecEnv(DummyVecEnv):
    """`num_envs` `StepladderStepper-v0` envs stepped in turn, env i seeded seed + i; its
    `config` is their TaskBatch config (the control loop the evaluator replays)."""

    def __init__(self, num_envs: int, seed: int, max_episode_steps: int, options: dict[str, Any]):
        def make():
            return gym.make(STEPPER_ID, max_episode_steps=max_episode_steps, **options)

        super().__init__([make for _ in range(num_envs)])
        self.seed(seed)
        first = self.envs[0].unwrapped
        self.config: dict[str, Any] = first.config
        self.stepper_config: dict[str, Any] = first.stepper_config


def make_vec_env(env_id: str, num_envs: int, seed: int, num_threads: int | None,
                 max_episode_steps: int, options: dict[str, Any]):
    """The SB3 VecEnv of `env_id` with `options` over its task defaults."""
    if env_id == STEPPER_ID:
        return StepperVecEnv(num_envs, seed, max_episode_steps, options)
    return StepladderVecEnv(env_id, num_envs, seed, max_episode_steps=max_episode_steps,
                            num_threads=num_threads, **options)


def resolved_task_config(env_id: str, options: dict[str, Any]) -> dict[str, Any]:
    """The env's resolved TaskBatch config (ValueError/TypeError name a bad option)."""
    return make_vec_env(env_id, 1, 0, 1, 1, options).config
