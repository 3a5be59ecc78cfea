"""`StepladderStepper-v0`: the leg-B decorator task one step of the ladder at a time.

The decision is the cycle, not the control period: each `step` runs one cycle of the
rest-gated stepper (`stepladder_env.analysis.stepper`, six phases switched by the feet's
contacts) on `StepladderDecorator-v1`'s control loop, with the cycle's six targets corrected
by the action. A rest-gated cycle ends with both feet sticking, so the observation at a
decision is a rest state and the env step is the ladder's cycle map (a Poincaré map, as
`CompassGait-v0` with ``decision="touchdown"`` is the compass gait's step-to-step map). The
cycle runs in the Rust core (TaskBatch ``decision="cycle"``, rust/task.rs `run_cycle`); this
module names the stepper presets and writes the targets' formula once for the evaluator.
"""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np
from numpy.typing import NDArray

from stepladder_env.envs import _COMMON_DOC, StepladderDecoratorLegBEnv

#: `info["failure"]` of a cycle that did not end within `max_cycle_time` (the controller
#: stuck in its phases: a lift that never lifts, a settle that never comes to rest).
STUCK = "stuck"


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


def base_targets(stepper, theta1: NDArray[Any]) -> NDArray[np.float64]:
    """(N, 6) the stepper's own targets [rad] of cycles starting at openings θ1 (N,): its
    lift-B target with its cycle feedback (gain 0: none), the others as they are."""
    theta1 = np.atleast_1d(np.asarray(theta1, np.float64))
    base = np.tile(np.array(stepper.targets, float), (len(theta1), 1))
    base[:, 0] = stepper.lift_target(theta1)
    return base


def cycle_targets(stepper, theta1: NDArray[Any], action: NDArray[Any], residual_max: float,
                  theta3_max: float) -> NDArray[np.float64]:
    """(N, 6) targets [rad] of cycles starting at openings θ1 (N,) under actions (N, 6):
    `base_targets` + residual_max · clip(a), clipped to ±theta3_max (rust/task.rs
    `run_cycle` computes the same)."""
    base = base_targets(stepper, theta1)
    a = np.clip(np.asarray(action, np.float64).reshape(base.shape), -1.0, 1.0)
    return np.clip(base + residual_max * a, -theta3_max, theta3_max)


class StepladderStepperEnv(StepladderDecoratorLegBEnv):
    __doc__ = (
        """The decorator on leg B, deciding once per cycle of a six-phase stepper.

    ## Description

    The walker, physics, drive, reward terms and failures are `StepladderDecorator-v1`'s
    (defaults here: control_dt 0.02 s, theta3_max 1.5 rad, stance 0.35 rad). A controller
    runs the drive's target through six phases (lift B, swing B, settle B, lift A, swing A,
    settle A; `stepladder_env.analysis.stepper`), each left on a contact event or, for the
    settle phases, after a time and once both feet stick; it acts every control_dt. One env
    step is one such cycle (``decision="cycle"``): the action sets the cycle's targets. With a
    zero action and ``stepper="periodic"`` the ladder walks its open-loop periodic gait
    (`docs/results/decorator_gait.json`: 116 mm per cycle per foot, both feet in the air,
    MODEL.md §9), whose cycle map is unstable (Floquet multiplier 1.35): the agent's job is
    the feedback that keeps it walking, and walking cheaper or faster.

    ## Action Space

    `Box(-1, 1, (6,), float32)`: corrections of the six phase targets,
    θ3*_k = target_k + residual_max · a_k [rad] (clipped to ±theta3_max), held for the cycle.
    The base targets are the controller's (its lift-B target with its own cycle feedback,
    if any, from θ1 as observed at the cycle's start).

    ## Observation Space

    `StepladderDecorator-v1`'s 14 entries at the cycle's start (both feet sticking, except
    after a lift timeout with ``stepper="default"``).

    ## Per-cycle rewards and info

    A step's reward terms, `progress` and `energy_step` are the cycle's; `events` are all of
    the cycle's events, and `t` its end (a cycle lasts a whole number of control periods).

    ## Starting State, Arguments

    As `StepladderDecorator-v1`, plus `stepper` ("periodic": `stepper.PERIODIC`, the
    rest-gated controller of the periodic gait; "default": `stepper.DEFAULT`, the
    contact-switched one; or a `Stepper.to_dict()`), `residual_max` (0.1 rad) and
    `max_cycle_time` (10 s): a cycle that does not end by then ends the episode in failure
    `stuck`, with the fall penalty w_fall, since a walker whose controller is stuck has
    stopped walking.
"""
        + _COMMON_DOC.replace(
            "- v0: initial release.", "- v0: initial release (on `StepladderDecorator-v1`'s physics)."
        )
        + """
    Registered as `StepladderStepper-v0` with `max_episode_steps=20` (20 cycles, about 50 s).
    """
    )

    task_defaults: ClassVar[dict[str, Any]] = {
        **StepladderDecoratorLegBEnv.task_defaults,
        "decision": "cycle",
        "control_dt": 0.02,
        "theta3_max": 1.5,
        "stance_half_angle": 0.35,
        "stepper": "periodic",
    }

    def __init__(self, *, render_mode: str | None = None, num_threads: int | None = None,
                 **options: Any) -> None:
        super().__init__(render_mode=render_mode, num_threads=num_threads, **options)
        #: The stepper the actions correct (resolved from the config).
        self.stepper = stepper_of(self.config["stepper"])
        # A frame per cycle (about 2.6 s of walking): a video plays the cycles at 2 per second.
        self.metadata = {**self.metadata, "render_fps": 2.0}
