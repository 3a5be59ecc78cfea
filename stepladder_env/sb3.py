"""A stable-baselines3 ``VecEnv`` over the Rust task batch (no per-env Python objects).

    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecMonitor, VecNormalize
    from stepladder_env.sb3 import StepladderVecEnv

    venv = VecNormalize(VecMonitor(StepladderVecEnv("StepladderImpulse-v0", num_envs=8, seed=0)))
    PPO("MlpPolicy", venv).learn(10_000)

SB3 semantics: same-step autoreset; an env that ended has ``infos[i]["terminal_observation"]``
(its final observation; the returned one is the first of the next episode) and
``infos[i]["TimeLimit.truncated"]`` (True when it ended by the step limit, not by a failure);
``seed(s)`` makes the next ``reset()`` seed env i with s + i; ``reset()`` returns the
observations only (its infos are in ``reset_infos``). Rewards are float32, as SB3 stores them.

Info modes (``info_mode=``): ``"full"`` (default) gives every env its info dict each step
(:data:`INFO_KEYS`, ``failure``, ``mode``). ``"lean"`` (opt-in) builds dicts only for the envs
that ended in the step (the same entries, with ``terminal_observation`` and
``TimeLimit.truncated``), and an empty dict for the others: what SB3 itself reads (its
``VecMonitor``, ``VecNormalize`` and the rollout collection touch ``infos[i]`` of ended envs
only); ``training`` uses it. In both modes the step's whole info is in
:attr:`StepladderVecEnv.step_info`, one (N,) array per entry, built from the last step's
outputs when asked for.

The step, its time limit, the same-step resets and the info dicts are one Rust call
(``_core.TaskBatch.step_sb3``): no numpy bookkeeping between the batch step and SB3.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from numpy.typing import NDArray
from stable_baselines3.common.vec_env.base_vec_env import (
    VecEnv,
    VecEnvIndices,
    VecEnvObs,
    VecEnvStepReturn,
)

from stepladder_env import _core
from stepladder_env.envs import (
    StepladderEnv,
    action_space,
    batch_state,
    decode_info,
    merge_config,
    observation_space,
    seeds_for,
    writable_state,
)
from stepladder_env.rendering import WalkerRenderer

#: Per-env info entries of each step (plain Python values). The full state (q, qd) and the
#: events are left out of the per-step infos: N dicts of arrays each step would cost more
#: than the step; :meth:`StepladderVecEnv.events` and :meth:`StepladderVecEnv.state` have them.
INFO_KEYS: tuple[str, ...] = (
    "reward_progress",
    "reward_energy",
    "reward_fall",
    "reward_alive",
    "progress",
    "energy_step",
    "distance",
    "x_position",
    "energy",
    "cost_of_transport",
    "t",
    "n_events",
)

#: The ``info_mode`` values (see the module docstring).
INFO_MODES: tuple[str, ...] = ("full", "lean")

#: info["failure"] per failure code: "" for none (code 0), else its name.
_FAILURE_LABELS: dict[int, str] = {0: "", **_core.FAILURE_NAMES}


def _env_class(env_id: str) -> tuple[type[StepladderEnv], int | None]:
    """The environment class and registered ``max_episode_steps`` of a registered id."""
    spec = gym.spec(env_id)
    entry = spec.entry_point
    cls = gym.envs.registration.load_env_creator(entry) if isinstance(entry, str) else entry
    if not (isinstance(cls, type) and issubclass(cls, StepladderEnv)):
        raise ValueError(f"`env_id` {env_id!r} is not a stepladder_env environment")
    return cls, spec.max_episode_steps


class _EnvView:
    """What ``get_attr``/``set_attr``/``env_method`` see as env i of the batch.

    The environments share one config and one Rust batch, so the physical options are
    read-only here (a new config needs a new VecEnv); other attributes set with
    ``set_attr`` are stored per env.
    """

    _vec: StepladderVecEnv
    index: int
    _read_only = frozenset({"config", "params", "spec", "observation_space", "action_space", "render_mode"})

    def __init__(self, vec: StepladderVecEnv, index: int) -> None:
        object.__setattr__(self, "_vec", vec)
        object.__setattr__(self, "index", index)

    @property
    def config(self) -> dict[str, Any]:
        return dict(self._vec.config)

    @property
    def params(self) -> Any:
        return self._vec.params

    @property
    def spec(self) -> gym.envs.registration.EnvSpec | None:
        return self._vec.spec

    @property
    def observation_space(self) -> gym.Space[Any]:
        return self._vec.observation_space

    @property
    def action_space(self) -> gym.Space[Any]:
        return self._vec.action_space

    @property
    def render_mode(self) -> str | None:
        return self._vec.render_mode

    @property
    def unwrapped(self) -> _EnvView:
        return self

    def render(self) -> NDArray[np.uint8] | None:
        return self._vec.frame(self.index)

    def events(self) -> list[dict[str, Any]]:
        return self._vec.events()[self.index]

    def state(self) -> dict[str, Any]:
        return decode_info(self._vec.state(), self.index)

    def get_wrapper_attr(self, name: str) -> Any:
        return getattr(self, name)

    def __setattr__(self, name: str, value: Any) -> None:
        if name in self._read_only or name == "index":
            raise AttributeError(
                f"`{name}` is shared by the batch and fixed at construction; "
                "create a new StepladderVecEnv to change it"
            )
        object.__setattr__(self, name, value)


class StepladderVecEnv(VecEnv):
    """N environments of a stepladder_env id as one SB3 ``VecEnv``, stepped in one Rust call.

    Args:
        env_id: a registered id ("StepladderImpulse-v0", "StepladderDecorator-v0",
            "CompassGait-v0"); its task defaults and ``max_episode_steps`` are used.
        num_envs: number of environments N.
        seed: seeds the first reset (env i gets seed + i); None: from entropy.
        max_episode_steps: overrides the id's registered step limit (None: keep it).
        render_mode: None or "rgb_array" (``render()`` tiles the N frames).
        num_threads: Rust worker threads (results do not depend on it).
        info_mode: "full" (every env's info dict each step) or "lean" (dicts for the envs
            that ended only; see the module docstring).
        **options: the task options of the single environment (see its docstring).
    """

    def __init__(
        self,
        env_id: str = "StepladderImpulse-v0",
        num_envs: int = 1,
        seed: int | None = None,
        *,
        max_episode_steps: int | None = None,
        render_mode: str | None = None,
        num_threads: int | None = None,
        info_mode: str = "full",
        **options: Any,
    ) -> None:
        if info_mode not in INFO_MODES:
            raise ValueError(f"`info_mode` must be one of {list(INFO_MODES)}, got {info_mode!r}")
        self.info_mode = info_mode
        self._stepped = False
        if isinstance(num_envs, bool) or not isinstance(num_envs, (int, np.integer)):
            raise TypeError(f"`num_envs` must be an int, got {type(num_envs).__name__}")
        if num_envs < 1:
            raise ValueError(f"`num_envs` must be >= 1, got {num_envs}")
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"`render_mode` must be None or 'rgb_array', got {render_mode!r}")
        env_class, registered_steps = _env_class(env_id)
        self.env_id = env_id
        self.spec = gym.spec(env_id)
        self.max_episode_steps = registered_steps if max_episode_steps is None else int(max_episode_steps)
        if self.max_episode_steps is not None and self.max_episode_steps < 1:
            raise ValueError(f"`max_episode_steps` must be >= 1, got {self.max_episode_steps}")
        self._batch = _core.TaskBatch(
            merge_config(env_class.task_defaults, options), int(num_envs), 0, num_threads
        )
        self.config: dict[str, Any] = self._batch.config
        self.params = _core.Params.from_dict(self.config["params"])
        self.render_mode = render_mode
        self._views = [_EnvView(self, i) for i in range(int(num_envs))]
        self._elapsed = np.zeros(int(num_envs), dtype=np.int64)
        self._actions: NDArray[Any] | None = None
        self._renderer: WalkerRenderer | None = None
        super().__init__(
            int(num_envs), observation_space(self._batch.obs_dim), action_space(self._batch.act_dim)
        )
        self.seed(seed)

    # -- VecEnv API ---------------------------------------------------------------------------

    def reset(self) -> VecEnvObs:
        seeds = None if self._seeds[0] is None else np.asarray(self._seeds, dtype=np.uint64)
        obs = self._batch.reset(seeds)
        self._elapsed[:] = 0
        self._reset_seeds()
        self._reset_options()
        self.reset_infos = [{} for _ in range(self.num_envs)]
        return obs

    def seed(self, seed: int | None = None) -> Sequence[int | None]:
        """Seeds for the next :meth:`reset`: env i gets seed + i (None: from entropy)."""
        if seed is None:
            seed = int(np.random.SeedSequence().generate_state(1, dtype=np.uint32)[0])
        elif isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
            raise ValueError(f"`seed` must be None or an int >= 0, got {seed!r}")
        self._seeds = [int(s) for s in seeds_for(int(seed), self.num_envs)]
        return list(self._seeds)

    def step_async(self, actions: NDArray[Any]) -> None:
        self._actions = actions

    def step_wait(self) -> VecEnvStepReturn:
        if self._actions is None:
            raise RuntimeError("step_wait() called without step_async()")
        actions = np.asarray(self._actions)
        self._actions = None
        if actions.ndim == 1 and self.num_envs == 1:
            actions = actions[None, :]
        # The step, its time limit, the same-step resets and the per-env info dicts in one
        # Rust call (the step counters updated in place).
        obs, reward, dones, infos = self._batch.step_sb3(
            actions, self._elapsed, self.max_episode_steps, self.info_mode)
        self._stepped = True
        return obs, reward, dones, infos

    @property
    def step_info(self) -> dict[str, NDArray[Any]]:
        """The last step's info, one fresh (N,) or (N, k) array per entry, as the Rust batch
        gives it (both info modes; empty before the first step)."""
        return self._batch.step_info() if self._stepped else {}

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(writable_state(state))

    def close(self) -> None:
        self._renderer = None

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        if attr_name == "render_mode" and not hasattr(self, "_views"):
            # VecEnv.__init__ asks before the views exist.
            return [self.render_mode] * self.num_envs
        return [getattr(self._views[i], attr_name) for i in self._get_indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        for i in self._get_indices(indices):
            setattr(self._views[i], attr_name, value)

    def env_method(
        self,
        method_name: str,
        *method_args: Any,
        indices: VecEnvIndices = None,
        **method_kwargs: Any,
    ) -> list[Any]:
        return [
            getattr(self._views[i], method_name)(*method_args, **method_kwargs)
            for i in self._get_indices(indices)
        ]

    def env_is_wrapped(
        self, wrapper_class: type[gym.Wrapper[Any, Any, Any, Any]], indices: VecEnvIndices = None
    ) -> list[bool]:
        # The environments are rows of one batch: no gymnasium wrapper sits on any of them.
        return [False for _ in self._get_indices(indices)]

    def get_images(self) -> Sequence[NDArray[np.uint8] | None]:
        return [self.frame(i) for i in range(self.num_envs)]

    # -- Beyond SB3 ---------------------------------------------------------------------------

    def events(self) -> list[list[dict[str, Any]]]:
        """The events of the last step, per env."""
        return self._batch.events()

    def state(self) -> dict[str, Any]:
        """The physical state of every env now: q, qd (N, 5), feet (N, 2), mode, t (N,)."""
        return batch_state(self._batch)

    def frame(self, index: int) -> NDArray[np.uint8] | None:
        """The rgb frame of env `index` (None unless render_mode="rgb_array")."""
        if self.render_mode != "rgb_array":
            return None
        if self._renderer is None:
            self._renderer = WalkerRenderer(
                self.params, draw_decorator=self.config["actuation"] == "decorator"
            )
        q, feet, t = self._batch.q, self._batch.feet, self._batch.t
        return self._renderer.frame(q[index], feet[index], t=float(t[index]))

    def _get_indices(self, indices: VecEnvIndices) -> Iterable[int]:
        if indices is None:
            return range(self.num_envs)
        if isinstance(indices, (int, np.integer)):
            return [int(indices)]
        return [int(i) for i in indices]
