"""A native Gymnasium vector environment: N walkers stepped in one Rust call.

``gymnasium.make_vec(id, num_envs=N)`` builds one of the classes below (the ids' vector entry
points). The Rust batch does the stepping, in parallel and with the GIL released, and in the
same call the episode bookkeeping that Gymnasium specifies for vector environments
(``rust/episodes.rs``): the step counter and truncation (``max_episode_steps``), and autoreset
in the declared mode; this module keeps the counters and flags (pickled with the env).

Autoreset modes (``metadata["autoreset_mode"]``, chosen with ``autoreset_mode=``):

- ``NEXT_STEP`` (default): an env that terminated or truncated is reset by the *next* call to
  :meth:`step`, which ignores its action and returns its first observation, reward 0 and
  both flags False. The final observation is the one returned with the flag.
- ``SAME_STEP``: it is reset within the same call; the returned observation is the first of
  the new episode, the final one is in ``info["final_obs"]`` (an object array, None for envs
  that did not end, mask ``info["_final_obs"]``), and the step's info of the ending envs is in
  ``info["final_info"]`` (mask ``info["_final_info"]``).
- ``DISABLED``: nothing is reset; call ``reset(options={"reset_mask": mask})``.

Info: every entry of the Rust batch info as an (N, ...) array (``failure`` and ``support`` as
codes: ``stepladder_env.FAILURE_NAMES``, ``stepladder_env.SUPPORT_NAMES``; ``feet`` as
contact codes 0 off, 1 stick, 2 slide+, 3 slide−), each with the Gymnasium mask ``_key``
telling which envs the entry belongs to (False for envs autoreset in this call, whose entries
are those of the episode that ended). The events of the step are not in the info (building
N lists of dicts each step costs more than the step itself); :meth:`events` returns them.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, ClassVar

import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space
from numpy.typing import NDArray

from stepladder_env import _core
from stepladder_env.envs import (
    CompassGaitEnv,
    StepladderDecoratorEnv,
    StepladderDecoratorLegBDop853Env,
    StepladderDecoratorLegBEnv,
    StepladderEnv,
    StepladderImpulseEnv,
    action_space,
    batch_state,
    merge_config,
    observation_space,
    seeds_for,
    writable_state,
)
from stepladder_env.rendering import WalkerRenderer
from stepladder_env.stepper_env import StepladderStepperEnv


def _check_positive_int(name: str, value: Any, *, allow_none: bool = False) -> int | None:
    if value is None and allow_none:
        return None
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise TypeError(f"`{name}` must be an int, got {type(value).__name__}")
    if value < 1:
        raise ValueError(f"`{name}` must be >= 1, got {value}")
    return int(value)


class StepladderVectorEnv(VectorEnv[NDArray[np.float32], NDArray[np.float32], NDArray[Any]]):
    """N stepladder environments of one id in one Rust batch.

    Args:
        num_envs: number of environments N.
        max_episode_steps: truncation after this many steps (``make_vec`` passes the id's
            registered value); None: never truncate.
        autoreset_mode: an :class:`~gymnasium.vector.AutoresetMode` or its value
            ("NextStep", "SameStep", "Disabled").
        render_mode: None or "rgb_array" (:meth:`render` returns one frame per env).
        num_threads: Rust worker threads (results do not depend on it).
        **options: the task options of the single environment (see its docstring).

    Seeding: ``reset(seed=s)`` seeds env i with s + i (so env 0 matches the single
    environment reset with seed s); a list of N ints seeds each env; without a seed the
    envs' RNG streams go on (the first reset draws a seed from entropy). Autoresets draw
    from those streams, so rollouts are reproducible whatever the thread count.
    """

    #: The single environment whose task this vector env batches.
    single_env_class: ClassVar[type[StepladderEnv]] = StepladderEnv
    metadata = {  # noqa: RUF012 (gymnasium API)
        "render_modes": ["rgb_array"],
        "render_fps": 20,
        "autoreset_mode": AutoresetMode.NEXT_STEP,
    }

    def __init__(
        self,
        num_envs: int = 1,
        *,
        max_episode_steps: int | None = None,
        autoreset_mode: AutoresetMode | str = AutoresetMode.NEXT_STEP,
        render_mode: str | None = None,
        num_threads: int | None = None,
        **options: Any,
    ) -> None:
        num_envs = _check_positive_int("num_envs", num_envs)  # type: ignore[assignment]
        self.max_episode_steps = _check_positive_int("max_episode_steps", max_episode_steps, allow_none=True)
        try:
            self.autoreset_mode = AutoresetMode(autoreset_mode)
        except ValueError:
            raise ValueError(
                f"`autoreset_mode` must be one of {[m.value for m in AutoresetMode]}, got {autoreset_mode!r}"
            ) from None
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(
                f"`render_mode` must be None or one of {self.metadata['render_modes']}, got {render_mode!r}"
            )
        self._batch = _core.TaskBatch(
            merge_config(self.single_env_class.task_defaults, options), num_envs, 0, num_threads
        )
        self.num_envs = num_envs
        #: The resolved task config, as for the single environment.
        self.config: dict[str, Any] = self._batch.config
        self.params = _core.Params.from_dict(self.config["params"])
        self.single_observation_space = observation_space(self._batch.obs_dim)
        self.single_action_space = action_space(self._batch.act_dim)
        self.observation_space = batch_space(self.single_observation_space, num_envs)
        self.action_space = batch_space(self.single_action_space, num_envs)
        self.metadata = {
            **type(self).metadata,
            "render_fps": 1.0 / self.config["control_dt"],
            "autoreset_mode": self.autoreset_mode,
        }
        self.render_mode = render_mode
        self._elapsed = np.zeros(num_envs, dtype=np.int64)
        self._autoreset = np.zeros(num_envs, dtype=np.bool_)
        self._seeded = False
        #: What render() draws: q, feet, t, distance per env.
        self._render_state: dict[str, NDArray[Any]] = {}
        self._renderer: WalkerRenderer | None = None

    def reset(
        self,
        *,
        seed: int | Sequence[int] | None = None,
        options: dict[str, Any] | None = None,
    ) -> tuple[NDArray[np.float32], dict[str, Any]]:
        """Resets every env, or those of ``options["reset_mask"]`` (a bool (N,) array)."""
        int_seed = seed if isinstance(seed, (int, np.integer)) else None
        super().reset(seed=int_seed)
        n = self.num_envs
        if seed is None:
            seeds = None if self._seeded else seeds_for(int(self.np_random.integers(0, 2**62)), n)
        elif isinstance(seed, (int, np.integer)) and not isinstance(seed, bool):
            if seed < 0:
                raise ValueError(f"`seed` must be >= 0, got {seed}")
            seeds = seeds_for(int(seed), n)
        elif isinstance(seed, Sequence) and len(seed) == n:
            seeds = np.asarray(seed, dtype=np.uint64)
        else:
            raise TypeError(f"`seed` must be None, an int or a sequence of {n} ints, got {seed!r}")
        self._seeded = True

        mask = None if options is None else options.get("reset_mask")
        if mask is not None:
            mask = np.asarray(mask)
            if mask.dtype != np.bool_ or mask.shape != (n,):
                raise ValueError(
                    f"`options['reset_mask']` must be a bool array of shape ({n},), "
                    f"got {mask.dtype} {mask.shape}"
                )
        obs = self._batch.reset(seeds, mask)
        reset = np.ones(n, dtype=np.bool_) if mask is None else mask
        self._elapsed[reset] = 0
        self._autoreset[reset] = False
        state = batch_state(self._batch)
        distance = self._render_state.get("distance", np.zeros(n)).copy()
        distance[reset] = 0.0
        self._render_state = {"q": state["q"], "feet": state["feet"], "t": state["t"], "distance": distance}
        return obs, self._with_masks(state, reset)

    def step(
        self, actions: NDArray[np.floating[Any]]
    ) -> tuple[
        NDArray[np.float32], NDArray[np.float64], NDArray[np.bool_], NDArray[np.bool_], dict[str, Any]
    ]:
        """Steps all envs in one Rust call (actions (N, act_dim), clipped to [−1, 1]), the
        episode bookkeeping included: the step counters, truncation and the autoreset of the
        declared mode (the envs that ended last call are reset in that same call)."""
        obs, reward, terminated, truncated, out_info, reset_now, final_obs = self._batch.step_episodes(
            actions, self._elapsed, self._autoreset, self.max_episode_steps,
            self.autoreset_mode.value, True)
        if final_obs is not None:
            # SAME_STEP: the envs reset in this call; their info entries are those of the
            # episode that ended (masked out here, in ``final_info`` with their own masks).
            entries = {key: value.copy() for key, value in out_info.items() if key[0] != "_"}
            ended = np.full(self.num_envs, None, dtype=object)
            for i in np.flatnonzero(reset_now).tolist():
                ended[i] = final_obs[i]
            out_info["final_obs"] = ended
            out_info["_final_obs"] = reset_now.copy()
            out_info["final_info"] = self._with_masks(entries, reset_now)
            out_info["_final_info"] = reset_now.copy()
        if self.render_mode is not None:
            self._update_render_state(out_info, reset_now)
        return obs, reward, terminated, truncated, out_info

    def events(self) -> list[list[dict[str, Any]]]:
        """The events of the last step, per env (the single env's ``info["events"]``)."""
        return self._batch.events()

    def render(self) -> tuple[NDArray[np.uint8], ...] | None:
        """One (400, 600, 3) uint8 frame per env (render_mode="rgb_array")."""
        if self.render_mode is None:
            return None
        if self._renderer is None:
            self._renderer = WalkerRenderer(
                self.params, draw_decorator=self.config["actuation"] == "decorator"
            )
        s = self._render_state
        return tuple(
            self._renderer.frame(
                s["q"][i],
                s["feet"][i],
                distance=float(s["distance"][i]),
                t=float(s["t"][i]),
            )
            for i in range(self.num_envs)
        )

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(writable_state(state))

    def close_extras(self, **kwargs: Any) -> None:
        self._renderer = None

    # -- internals ----------------------------------------------------------------------------

    def _update_render_state(self, info: dict[str, NDArray[Any]], reset: NDArray[np.bool_]) -> None:
        """Keeps what render() draws: the step's state, and the fresh one of envs just reset."""
        state = {key: info[key].copy() for key in ("q", "feet", "t", "distance")}
        if reset.any():
            fresh = batch_state(self._batch)
            for key in ("q", "feet", "t"):
                state[key][reset] = fresh[key][reset]
            state["distance"][reset] = 0.0
        self._render_state = state

    @staticmethod
    def _with_masks(info: dict[str, Any], valid: NDArray[np.bool_]) -> dict[str, Any]:
        """Gymnasium's vector info: every entry with its `_key` mask. The binding's arrays are
        fresh each step and are handed out as they are (`final_info` gets copies); the masks
        are rows of one array (each its own memory, one allocation instead of one per key)."""
        masks = np.tile(valid, (len(info), 1))
        out: dict[str, Any] = {}
        for (key, value), mask in zip(info.items(), masks):
            out[key] = value
            out[f"_{key}"] = mask
        return out


class StepladderImpulseVectorEnv(StepladderVectorEnv):
    """`StepladderImpulse-v0` batched (see :class:`StepladderVectorEnv`)."""

    single_env_class = StepladderImpulseEnv


class StepladderDecoratorVectorEnv(StepladderVectorEnv):
    """`StepladderDecorator-v0` batched (see :class:`StepladderVectorEnv`)."""

    single_env_class = StepladderDecoratorEnv


class StepladderDecoratorLegBVectorEnv(StepladderVectorEnv):
    """`StepladderDecorator-v1` batched (see :class:`StepladderVectorEnv`)."""

    single_env_class = StepladderDecoratorLegBEnv


class StepladderDecoratorLegBDop853VectorEnv(StepladderVectorEnv):
    """`StepladderDecorator-v2` batched (see :class:`StepladderVectorEnv`)."""

    single_env_class = StepladderDecoratorLegBDop853Env


class CompassGaitVectorEnv(StepladderVectorEnv):
    """`CompassGait-v0` batched (see :class:`StepladderVectorEnv`)."""

    single_env_class = CompassGaitEnv


class StepladderStepperVectorEnv(StepladderVectorEnv):
    """`StepladderStepper-v0` batched (see :class:`StepladderVectorEnv`): each env runs its
    own cycle, of its own length, inside the one Rust call."""

    single_env_class = StepladderStepperEnv
