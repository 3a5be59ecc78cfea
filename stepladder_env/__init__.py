"""stepladder_env: the stepladder walker of Polach & Papáček as a batched hybrid-dynamics
simulator (Rust) with Gymnasium and stable-baselines3 front ends.

Importing the package registers the environments:

- ``StepladderImpulse-v0``: the 4-DOF stepladder, a hip impulse each control step;
- ``StepladderDecorator-v0``: the 5-DOF stepladder, the decorator motion each step;
- ``StepladderDecorator-v1``: the same with the decorator's drive reacting on leg B (MODEL.md §8);
- ``StepladderDecorator-v2``: `-v1` integrated by DOP853 (the same physics, about 1.5× faster);
- ``StepladderStepper-v0``: `-v1` deciding once per cycle of a six-phase stepping controller;
- ``CompassGait-v0``: the passive compass gait on a slope, with hip impulses.

``gymnasium.make(id, **options)`` gives one environment, ``gymnasium.make_vec(id, num_envs=N)``
a native vector environment (one Rust call per step for all N),
``stepladder_env.sb3.StepladderVecEnv`` an SB3 ``VecEnv``. The simulator itself is
:class:`Simulator` (with :class:`Params`), for driving walkers without a task.
"""

from importlib import metadata as _metadata

import gymnasium as _gym

from stepladder_env._core import (
    FAILURE_NAMES,
    OBS_NAMES,
    PARAM_FIELDS,
    PRESETS,
    SUPPORT_NAMES,
    Params,
    Simulator,
    TaskBatch,
)

try:
    __version__ = _metadata.version("stepladder_env")
except _metadata.PackageNotFoundError:  # pragma: no cover - running from a bare source tree
    __version__ = "0+unknown"

__all__ = [
    "ENV_IDS",
    "FAILURE_NAMES",
    "OBS_NAMES",
    "PARAM_FIELDS",
    "PRESETS",
    "STEPPER_ID",
    "SUPPORT_NAMES",
    "Params",
    "Simulator",
    "TaskBatch",
]

#: Registered ids, their classes (in stepladder_env.envs unless given as module:attr, and
#: stepladder_env.vector) and step limits.
_REGISTRY = {
    "StepladderImpulse-v0": ("StepladderImpulseEnv", "StepladderImpulseVectorEnv", 400),
    "StepladderDecorator-v0": ("StepladderDecoratorEnv", "StepladderDecoratorVectorEnv", 400),
    "StepladderDecorator-v1": ("StepladderDecoratorLegBEnv", "StepladderDecoratorLegBVectorEnv", 400),
    "StepladderDecorator-v2": (
        "StepladderDecoratorLegBDop853Env",
        "StepladderDecoratorLegBDop853VectorEnv",
        400,
    ),
    "StepladderStepper-v0": (
        "stepladder_env.stepper_env:StepladderStepperEnv",
        "StepladderStepperVectorEnv",
        20,
    ),
    "CompassGait-v0": ("CompassGaitEnv", "CompassGaitVectorEnv", 400),
}
ENV_IDS = tuple(_REGISTRY)
STEPPER_ID = "StepladderStepper-v0"

for _id, (_single, _vector, _steps) in _REGISTRY.items():
    if _id not in _gym.registry:
        _gym.register(
            id=_id,
            entry_point=_single if ":" in _single else f"stepladder_env.envs:{_single}",
            vector_entry_point=f"stepladder_env.vector:{_vector}",
            max_episode_steps=_steps,
        )
