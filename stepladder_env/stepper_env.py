"""`StepladderStepper-v0`: the leg-B decorator task one step of the ladder at a time.

The decision is the cycle, not the control period: each `step` runs one cycle of the
rest-gated stepper (`stepladder_env.analysis.stepper`, six phases switched by the feet's
contacts) on `StepladderDecorator-v1`'s control loop, with the cycle's six targets corrected
by the action. A rest-gated cycle ends with both feet sticking, so the observation at a
decision is a rest state and the env step is the ladder's cycle map (a Poincaré map, as
`CompassGait-v0` with ``decision="touchdown"`` is the compass gait's step-to-step map).
"""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np
from gymnasium import spaces
from numpy.typing import NDArray

from stepladder_env.envs import StepladderDecoratorLegBEnv, decode_info

#: `info["failure"]` of a cycle that did not end within `max_cycle_time` (the controller
#: stuck in its phases: a lift that never lifts, a settle that never comes to rest).
STUCK = "stuck"
#: The stepper task's options that are not TaskBatch keys, with their defaults.
STEPPER_OPTIONS: dict[str, Any] = {"stepper": "periodic", "residual_max": 0.1, "max_cycle_time": 10.0}


def stepper_of(spec: str | dict[str, Any]):
    """The base controller: "periodic" (`stepper.PERIODIC`), "default" (`stepper.DEFAULT`,
    the contact-switched one) or a `Stepper.to_dict()`."""
    from stepladder_env.analysis import stepper as st

    if isinstance(spec, dict):
        return st.Stepper.from_dict(spec)
    named = {"periodic": st.PERIODIC, "default": st.DEFAULT}
    if spec not in named:
        raise ValueError(f"`stepper` must be 'periodic', 'default' or a Stepper dict, got {spec!r}")
    return named[spec]


def split_options(options: dict[str, Any]) -> tuple[dict[str, Any], dict[str, Any]]:
    """(the stepper task's own options over STEPPER_OPTIONS, the TaskBatch options)."""
    own = {**STEPPER_OPTIONS, **{k: v for k, v in options.items() if k in STEPPER_OPTIONS}}
    return own, {k: v for k, v in options.items() if k not in STEPPER_OPTIONS}


def cycle_targets(stepper, theta1: NDArray[Any], action: NDArray[Any], residual_max: float,
                  theta3_max: float) -> NDArray[np.float64]:
    """(N, 6) targets [rad] of cycles starting at openings θ1 (N,) under actions (N, 6):
    the stepper's (its lift-B target with its cycle feedback) + residual_max · clip(a),
    clipped to ±theta3_max."""
    theta1 = np.atleast_1d(np.asarray(theta1, np.float64))
    base = np.tile(np.array(stepper.targets, float), (len(theta1), 1))
    base[:, 0] = stepper.lift_target(theta1)
    a = np.clip(np.asarray(action, np.float64).reshape(len(theta1), 6), -1.0, 1.0)
    return np.clip(base + residual_max * a, -theta3_max, theta3_max)


class StepladderStepperEnv(StepladderDecoratorLegBEnv):
    """The decorator on leg B, deciding once per cycle of the stepper.

    ## Description

    The walker, physics, control period, drive, reward terms and failures are
    `StepladderDecorator-v1`'s (defaults here: control_dt 0.02 s, theta3_max 1.5 rad, stance
    0.35 rad). A controller runs the drive's target through six phases (lift B, swing B,
    settle B, lift A, swing A, settle A; `stepladder_env.analysis.stepper`), each left on a
    contact event or, for the settle phases, after a time and once both feet stick. One env
    step is one such cycle: the action sets the cycle's targets. With a zero action and
    ``stepper="periodic"`` the ladder walks its open-loop periodic gait
    (`docs/results/decorator_gait.json`: 116 mm per cycle per foot, both feet in the air,
    MODEL.md §9), whose cycle map is unstable (Floquet multiplier 1.35): the agent's job is
    the feedback that keeps it walking, and walking cheaper or faster.

    ## Action Space

    `Box(-1, 1, (6,), float32)`: corrections of the six phase targets,
    θ3*_k = target_k + residual_max · a_k [rad] (clipped to ±theta3_max), held for the cycle.
    The base targets are the controller's (its lift-B target with its own cycle feedback,
    if any).

    ## Observation Space

    `StepladderDecorator-v1`'s 14 entries at the cycle's start (both feet sticking, except
    after a lift timeout with ``stepper="default"``).

    ## Rewards

    The sum of `StepladderDecorator-v1`'s rewards over the cycle's control steps (forward
    progress per unit energy, MODEL.md §5). `info` has the cycle's sums of `progress` [m],
    `energy_step` [J] and the reward terms, its `cycle_time` [s], `control_steps` and
    `targets` [rad], the cumulative `distance`, `energy` and `cost_of_transport`, `failure`,
    and the state (`q`, `qd`, `feet`, `mode`, `t`).

    ## Episode End

    Termination: a failure during the cycle (`info["failure"]`), or a cycle that does not end
    within `max_cycle_time` s: failure "stuck" (`info["cycle_timeout"]`), which takes the
    fall penalty w_fall, since a walker whose controller is stuck has stopped walking.
    Truncation: after `max_episode_steps` cycles (registered: 20, about 50 s).

    ## Arguments

    `StepladderDecorator-v1`'s options, and `stepper` ("periodic", "default" or a
    `Stepper.to_dict()`), `residual_max` (0.1 rad), `max_cycle_time` (10 s).

    ## Version History

    - v0: initial release (on `StepladderDecorator-v1`'s physics).
    """

    task_defaults: ClassVar[dict[str, Any]] = {
        **StepladderDecoratorLegBEnv.task_defaults,
        "control_dt": 0.02,
        "theta3_max": 1.5,
        "stance_half_angle": 0.35,
    }

    def __init__(self, *, render_mode: str | None = None, num_threads: int | None = None,
                 **options: Any) -> None:
        own, task = split_options(options)
        super().__init__(render_mode=render_mode, num_threads=num_threads, **task)
        if self.config["decorator_action"] != "target":
            raise ValueError("StepladderStepper needs decorator_action='target', got "
                             f"{self.config['decorator_action']!r}")
        self.stepper = stepper_of(own["stepper"])
        self.residual_max = float(own["residual_max"])
        self.max_cycle_time = float(own["max_cycle_time"])
        if not self.residual_max > 0:
            raise ValueError(f"`residual_max` must be > 0 [rad], got {own['residual_max']!r}")
        if not self.max_cycle_time > 0:
            raise ValueError(f"`max_cycle_time` must be > 0 [s], got {own['max_cycle_time']!r}")
        self.theta3_max = float(self.config["theta3_max"])
        if max(abs(t) for t in self.stepper.targets) > self.theta3_max:
            raise ValueError(f"the stepper's targets exceed theta3_max = {self.theta3_max} rad")
        #: The stepper task's own options (resolved), beside the TaskBatch `config`.
        self.stepper_config = {"stepper": self.stepper.to_dict(), "residual_max": self.residual_max,
                               "max_cycle_time": self.max_cycle_time}
        self.action_space = spaces.Box(-1.0, 1.0, (6,), dtype=np.float32)
        self.metadata = {**self.metadata, "render_fps": 2.0}
        self._obs = np.zeros(self.observation_space.shape, np.float32)
        self._energy = 0.0  # the cumulative input energy at the cycle's start [J]
        self._weight = self.params.total_mass * self.params.g  # M g [N]

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None
              ) -> tuple[NDArray[np.float32], dict[str, Any]]:
        obs, info = super().reset(seed=seed, options=options)
        self._obs, self._energy = obs, 0.0
        return obs, info

    def _cycle_sums(self, info: dict[str, Any], steps: int, failed: bool) -> dict[str, float]:
        """The cycle's progress, energy and reward terms, from the cumulative distance and
        energy at its ends (the sums of its control steps, to rounding)."""
        c = self.config
        progress = float(info["distance"]) - float(self._state.get("distance", 0.0))
        energy = float(info["energy"]) - self._energy
        self._energy = float(info["energy"])
        return {"progress": progress, "energy_step": energy,
                "reward_progress": c["w_progress"] * progress,
                "reward_energy": -c["w_energy"] * energy / self._weight,
                "reward_fall": -c["w_fall"] if failed else 0.0,
                "reward_alive": c["w_alive"] * (steps - failed)}

    def step(self, action: NDArray[np.floating[Any]]
             ) -> tuple[NDArray[np.float32], float, bool, bool, dict[str, Any]]:
        """One cycle. `action` has shape (6,); entries outside [−1, 1] are clipped."""
        from stepladder_env.analysis.stepper import next_phase

        a = np.asarray(action)
        if a.shape != self.action_space.shape:
            raise ValueError(f"`action` must have shape {self.action_space.shape}, got {a.shape}")
        commands = cycle_targets(self.stepper, self._obs[0], a, self.residual_max,
                                 self.theta3_max)[0] / self.theta3_max
        s, dt = self.stepper, float(self.config["control_dt"])
        settle, lift_timeout, gated = s.settle, s.lift_timeout, s.rest
        limit = round(self.max_cycle_time / dt)
        phase, t_in, reward, steps = 0, 0.0, 0.0, 0
        terminated = timeout = False
        obs = self._obs
        batch_action = np.zeros((1, 1), np.float32)
        step = self._batch.step
        while True:
            batch_action[0, 0] = commands[phase]
            o, r, term, batch_info = step(batch_action)
            steps += 1
            reward += float(r[0])
            if term[0]:
                terminated = True
                break
            t_in += dt
            on_a, on_b, slide_a, slide_b = o[0, 10:14].tolist()
            rest = (not gated) or (on_a > 0.5 and on_b > 0.5 and slide_a == 0 and slide_b == 0)
            nxt = next_phase(phase, t_in, on_a < 0.5, on_b < 0.5, settle, lift_timeout, rest)
            if nxt != phase:
                t_in = 0.0
            wrapped = phase == 5 and nxt == 0
            phase = nxt
            if wrapped:
                break
            if steps >= limit:
                timeout = True
                break
        obs = o[0]
        info = decode_info(batch_info, 0)
        sums = self._cycle_sums(info, steps, terminated)
        if timeout:  # the controller is stuck: the task's failure, with its fall penalty
            fall = -float(self.config["w_fall"])
            reward += fall
            sums["reward_fall"] += fall
            info["failure"] = STUCK
        info.update(sums, cycle_time=steps * dt, control_steps=steps, cycle_timeout=timeout,
                    targets=commands * self.theta3_max)
        self._keep_state(info)
        self._obs = obs
        if self.render_mode == "human":
            self.render()
        return obs, reward, terminated or timeout, False, info
