"""Policies the evaluator runs: a trained PPO policy and the baselines.

A policy maps a batch of raw observations (N, 14) float32 and the decision index k (for
open-loop schedules) to actions (N, act_dim) in [−1, 1]. All are deterministic given their
seed, so an evaluation is reproducible.
"""

from __future__ import annotations

import pickle
from pathlib import Path
from typing import Protocol

import numpy as np


class Policy(Protocol):
    name: str
    act_dim: int

    def __call__(self, obs: np.ndarray, step: int) -> np.ndarray: ...


class ZeroPolicy:
    """The zero action: no impulse, decorator held at θ3* = 0 (the passive walker)."""

    def __init__(self, act_dim: int):
        self.name, self.act_dim = "zero", act_dim

    def __call__(self, obs: np.ndarray, step: int) -> np.ndarray:
        return np.zeros((obs.shape[0], self.act_dim))


class RandomPolicy:
    """Uniform random actions in [−1, 1]^act_dim from a seeded generator."""

    def __init__(self, act_dim: int, seed: int = 0):
        self.name, self.act_dim = "random", act_dim
        self.rng = np.random.default_rng(seed)

    def __call__(self, obs: np.ndarray, step: int) -> np.ndarray:
        return self.rng.uniform(-1.0, 1.0, (obs.shape[0], self.act_dim))


class PeriodicSchedule:
    """An open-loop periodic action schedule: action k = schedule[k mod len(schedule)]."""

    def __init__(self, schedule, name: str = "open_loop"):
        self.schedule = np.atleast_2d(np.asarray(schedule, dtype=np.float64))
        self.name, self.act_dim = name, self.schedule.shape[1]

    def __call__(self, obs: np.ndarray, step: int) -> np.ndarray:
        row = self.schedule[step % len(self.schedule)]
        return np.broadcast_to(row, (obs.shape[0], self.act_dim)).copy()


class DecoratorStepper:
    """The contact-switched decorator controller of :mod:`stepladder_env.analysis.stepper`
    (six phases: lift, swing, settle B, then A) on the decorator env's target action: the
    feet's contact flags (observation 10, 11) advance each walker's phase; the phase's
    target angle [rad] is sent as θ3* / theta3_max. Stateful per row; a decision index 0
    starts every row at phase 0. Each cycle's six targets are fixed at its start
    (`cycle_targets`: the stepper's, with its cycle feedback); `cycle_start` flags the rows
    whose last decision began a cycle (the gait detector's "cycle" section)."""

    PHASES = 6

    def __init__(self, control_dt: float, theta3_max: float, stepper=None, name: str = "stepper"):
        from stepladder_env.analysis.stepper import DEFAULT

        self.name, self.act_dim = name, 1
        self.stepper = stepper or DEFAULT
        self.dt, self.scale = float(control_dt), float(theta3_max)
        if max(abs(t) for t in self.stepper.targets) > self.scale:
            raise ValueError(f"the stepper's targets exceed theta3_max = {self.scale} rad")
        self.phase = np.zeros(0, int)
        self.t_in = np.zeros(0)
        self.targets = np.zeros((0, 6))  # each row's targets of its current cycle [rad]
        self.cycle_start = np.zeros(0, bool)

    def cycle_targets(self, obs: np.ndarray) -> np.ndarray:
        """(m, 6) targets [rad] of cycles starting at observations `obs` (m, 14)."""
        from stepladder_env.stepper_env import base_targets

        return base_targets(self.stepper, obs[:, 0])

    def reset(self, obs: np.ndarray, mask: np.ndarray | None = None) -> None:
        """Starts rows (all, or those of `mask`) at phase 0 with a cycle from `obs`."""
        n = len(obs)
        if mask is None or self.phase.shape != (n,):
            self.phase, self.t_in = np.zeros(n, int), np.zeros(n)
            self.targets = self.cycle_targets(obs)
            self.cycle_start = np.ones(n, bool)
        else:
            self.phase[mask], self.t_in[mask] = 0, 0.0
            self.targets[mask] = self.cycle_targets(obs[mask])
            self.cycle_start = np.asarray(mask, bool).copy()

    def observe(self, obs: np.ndarray) -> None:
        """Advances the phases on the observation after a decision (one control period on)."""
        from stepladder_env.analysis.stepper import next_phases

        self.t_in += self.dt
        n, s = len(self.phase), self.stepper
        # Both feet sticking (contact, no slide): the frame at rest (Stepper.rest).
        rest = None if not s.rest else ((obs[:, 10] > 0.5) & (obs[:, 11] > 0.5)
                                        & (obs[:, 12] == 0) & (obs[:, 13] == 0))
        nxt = next_phases(self.phase, self.t_in, obs[:, 10] < 0.5, obs[:, 11] < 0.5,
                          np.tile(s.settle, (n, 1)), np.full(n, s.lift_timeout), rest)
        self.t_in[nxt != self.phase] = 0.0
        wrapped = (self.phase == 5) & (nxt == 0)
        if wrapped.any():
            self.targets[wrapped] = self.cycle_targets(obs[wrapped])
        self.phase, self.cycle_start = nxt, wrapped

    def action(self) -> np.ndarray:
        """(N, 1) actions of the current phases: θ3* / theta3_max."""
        return (self.targets[np.arange(len(self.phase)), self.phase] / self.scale)[:, None]

    def features(self) -> np.ndarray:
        """(N, 7): the phase one-hot and the time in it [s] (what a residual policy sees)."""
        return np.concatenate([np.eye(self.PHASES)[self.phase], self.t_in[:, None]], axis=1)

    def __call__(self, obs: np.ndarray, step: int) -> np.ndarray:
        if step == 0 or self.phase.shape != (obs.shape[0],):
            self.reset(obs)
        else:
            self.observe(obs)
        return self.action()


class CycleResidual(DecoratorStepper):
    """A policy trained on `StepladderStepper-v0` (one decision per cycle) run at the control
    rate: at each cycle's start the trained policy sees the observation and corrects the
    cycle's six targets exactly as the env does (`stepper_env.cycle_targets`)."""

    def __init__(self, trained, control_dt: float, theta3_max: float, stepper, residual_max: float):
        super().__init__(control_dt, theta3_max, stepper, name=trained.name)
        self.trained, self.residual_max = trained, float(residual_max)

    def cycle_targets(self, obs: np.ndarray) -> np.ndarray:
        from stepladder_env.stepper_env import cycle_targets

        a = np.asarray(self.trained(obs.astype(np.float32), 0), float).reshape(len(obs), 6)
        return cycle_targets(self.stepper, obs[:, 0], a, self.residual_max, self.scale)


def cycle_residual(trained, task_config: dict) -> CycleResidual:
    """A per-cycle policy of a ``decision = "cycle"`` task at the evaluator's control rate."""
    from stepladder_env.stepper_env import stepper_of

    return CycleResidual(trained, task_config["control_dt"], task_config["theta3_max"],
                         stepper_of(task_config["stepper"]), task_config["residual_max"])


class StepperResidual:
    """A trained residual on the stepper: θ3* = stepper target + residual_max · a, the
    policy seeing the observation with the stepper's phase features appended."""

    def __init__(self, trained, control_dt: float, theta3_max: float, residual_max: float):
        self.trained, self.base = trained, DecoratorStepper(control_dt, theta3_max)
        self.name, self.act_dim = trained.name, 1
        self.gain = residual_max / theta3_max

    def __call__(self, obs: np.ndarray, step: int) -> np.ndarray:
        base = self.base(obs, step)
        a = self.trained(np.concatenate([obs, self.base.features()], axis=1), step)
        return np.clip(base + self.gain * a, -1.0, 1.0)


class OpeningFeedback:
    """A hand-tuned hip-impulse feedback for the wide-stance stepladder (not learned).

    The impulse direction, clockwise from the upward vertical, leans forward by
    φ = φ0 + K (α* − α) with the half-opening α = (θ1 − θ2)/2 measured each decision; its
    magnitude is fixed. φ0 ≈ 97° moves both feet about equally; a closed ladder (α < α*)
    gets a more downward push, which slides the front foot out, an open one a more upward
    push, which brings the rear foot in. At α* = 0.8 rad, 2 N s, every 0.1 s: a stable
    period-1 stop-and-go gait (training/README.md). It shows that the cyclic gait PPO is
    asked for exists.
    """

    def __init__(self, impulse_max: float, alpha_star: float = 0.8, phi0_deg: float = 97.0,
                 gain_deg_per_rad: float = 1000.0, impulse: float = 2.0):
        self.name, self.act_dim = "feedback", 2
        self.alpha_star, self.phi0, self.gain = alpha_star, phi0_deg, gain_deg_per_rad
        self.scale = min(impulse / impulse_max, 1.0)

    def __call__(self, obs: np.ndarray, step: int) -> np.ndarray:
        alpha = 0.5 * (obs[:, 0].astype(np.float64) - obs[:, 1])
        phi = np.deg2rad(self.phi0 + self.gain * (self.alpha_star - alpha))
        return self.scale * np.stack([np.sin(phi), np.cos(phi)], axis=1)


class TrainedPolicy:
    """A saved PPO model with its frozen VecNormalize observation statistics."""

    def __init__(self, model, obs_normalizer=None, name: str = "ppo"):
        self.model, self.norm, self.name = model, obs_normalizer, name
        self.act_dim = int(np.prod(model.action_space.shape))

    @classmethod
    def load(cls, run_dir: str | Path, model_file: str = "model.zip",
             stats_file: str = "vecnormalize.pkl", name: str = "ppo") -> TrainedPolicy:
        from stable_baselines3 import PPO

        run_dir = Path(run_dir)
        model = PPO.load(run_dir / model_file, device="cpu")
        norm = None
        if (run_dir / stats_file).exists():
            with open(run_dir / stats_file, "rb") as f:
                norm = pickle.load(f)  # a VecNormalize without its venv: stats only
            norm.training = False
        return cls(model, norm, name)

    def __call__(self, obs: np.ndarray, step: int) -> np.ndarray:
        x = obs if self.norm is None else self.norm.normalize_obs(obs)
        action, _ = self.model.predict(x, deterministic=True)
        return np.clip(np.asarray(action, dtype=np.float64), -1.0, 1.0)


def load_policy(run_dir: str | Path, cfg, task_config: dict, model_file: str = "model.zip",
                stats_file: str = "vecnormalize.pkl"):
    """A run's trained policy as the evaluator runs it (with its stepper when the run trained
    a residual on it, ``env.residual = "stepper"``)."""
    trained = TrainedPolicy.load(run_dir, model_file=model_file, stats_file=stats_file)
    if task_config.get("decision") == "cycle":
        return cycle_residual(trained, task_config)
    if cfg.env.residual == "stepper":
        return StepperResidual(trained, task_config["control_dt"], task_config["theta3_max"],
                               cfg.env.residual_max)
    return trained
