"""PPO on top of a controller: the residual VecEnv (``env.residual = "stepper"``).

The decorator env's action becomes θ3* = (stepper's target) + residual_max · a, a ∈ [−1, 1]:
the contact-switched controller of :mod:`stepladder_env.analysis.stepper` (which walks
`StepladderDecorator-v1`) is the feed-forward, the policy its correction (residual policy
learning). The policy observes the env's observation with the stepper's phase appended (one-
hot of six phases and the time in the phase [s]), so that a zero action is the stepper.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
from stable_baselines3.common.vec_env import VecEnvWrapper

from training.policies import DecoratorStepper


class StepperResidualVecEnv(VecEnvWrapper):
    """A decorator VecEnv (target action) driven by the stepper plus the policy's residual."""

    def __init__(self, venv, control_dt: float, theta3_max: float, residual_max: float):
        self.stepper = DecoratorStepper(control_dt, theta3_max)
        self.gain = residual_max / theta3_max
        base = venv.observation_space
        extra = DecoratorStepper.PHASES + 1
        low = np.concatenate([base.low, np.zeros(extra, np.float32)]).astype(np.float32)
        high = np.concatenate([base.high, np.full(extra, np.inf, np.float32)]).astype(np.float32)
        super().__init__(venv, observation_space=gym.spaces.Box(low, high, dtype=np.float32))

    def _augment(self, obs: np.ndarray) -> np.ndarray:
        return np.concatenate([obs, self.stepper.features()], axis=1).astype(np.float32)

    def reset(self) -> np.ndarray:
        obs = self.venv.reset()
        self.stepper.reset(obs)
        return self._augment(obs)

    def step_async(self, actions: np.ndarray) -> None:
        a = np.clip(self.stepper.action() + self.gain * np.asarray(actions, np.float64), -1.0, 1.0)
        self.venv.step_async(a.astype(np.float32))

    def step_wait(self):
        obs, rewards, dones, infos = self.venv.step_wait()
        self.stepper.observe(obs)
        if dones.any():
            # The episode's last observation (SB3 keeps it in the info) with the phase it
            # ended in; the auto-reset's first observation starts the stepper again.
            feats = self.stepper.features()
            for i in np.flatnonzero(dones):
                last = infos[i].get("terminal_observation")
                if last is not None:
                    infos[i]["terminal_observation"] = np.concatenate([last, feats[i]]).astype(np.float32)
            self.stepper.reset(obs, dones)
        return self._augment(obs), rewards, dones, infos
