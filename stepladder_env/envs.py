"""The Gymnasium environments: thin classes over the Rust task batch with one environment.

The physics, the task (actuation, observation, reward terms, termination) and the RNG live in
the Rust core (``stepladder_env._core.TaskBatch``); this module only adapts one batch row to
the Gymnasium API, decodes the step's info into named entries, and draws frames. The vector
environment (``stepladder_env.vector``) and the stable-baselines3 VecEnv
(``stepladder_env.sb3``) sit on the same batch, with the same config and the same seeds.
"""

from __future__ import annotations

import copy
from collections.abc import Mapping
from typing import Any, ClassVar

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from numpy.typing import NDArray

from stepladder_env import _core
from stepladder_env.rendering import HumanViewer, WalkerRenderer

#: Contact state of a foot by its code in ``feet`` arrays (MODEL.md §4).
CONTACT_NAMES: tuple[str, ...] = tuple(_core.CONTACT_NAMES[c] for c in sorted(_core.CONTACT_NAMES))

#: Observation entries in order: name, meaning, unit, and the bounds of the ones that have
#: them (angles, rates and velocities are unbounded: the episode ends on a failure instead).
OBSERVATION: tuple[tuple[str, str, str, float, float], ...] = (
    ("theta1", "leg A angle θ1, clockwise from the upward vertical", "rad", -np.inf, np.inf),
    ("theta2", "leg B angle θ2", "rad", -np.inf, np.inf),
    ("theta3", "decorator angle θ3 (0 without a decorator)", "rad", -np.inf, np.inf),
    ("theta1_dot", "θ̇1", "rad/s", -np.inf, np.inf),
    ("theta2_dot", "θ̇2", "rad/s", -np.inf, np.inf),
    ("theta3_dot", "θ̇3", "rad/s", -np.inf, np.inf),
    ("hip_v_t", "hip velocity along the slope (forward > 0)", "m/s", -np.inf, np.inf),
    ("hip_v_n", "hip velocity normal to the slope (up > 0)", "m/s", -np.inf, np.inf),
    ("h_foot_a", "height of foot A above the ground", "m", -np.inf, np.inf),
    ("h_foot_b", "height of foot B above the ground", "m", -np.inf, np.inf),
    ("contact_a", "1 if foot A is on the ground (sticking or sliding), else 0", "–", 0.0, 1.0),
    ("contact_b", "1 if foot B is on the ground, else 0", "–", 0.0, 1.0),
    ("slide_a", "sliding direction of foot A: ±1 sliding forward/backward, 0 otherwise", "–", -1.0, 1.0),
    ("slide_b", "sliding direction of foot B", "–", -1.0, 1.0),
)
#: Appended with decorator_action="residual": the feed-forward gait's phase ω_1 t.
PHASE_OBSERVATION: tuple[tuple[str, str, str, float, float], ...] = (
    ("phase_sin", "sin(ω_1 t) of the feed-forward gait (decorator_action='residual')", "–", -1.0, 1.0),
    ("phase_cos", "cos(ω_1 t) of the feed-forward gait", "–", -1.0, 1.0),
)


def observation_space(obs_dim: int = len(OBSERVATION)) -> spaces.Box:
    """The Box of one observation (float32, bounds from :data:`OBSERVATION`, then
    :data:`PHASE_OBSERVATION` for the residual decorator task's 16 entries)."""
    rows = (OBSERVATION + PHASE_OBSERVATION)[:obs_dim]
    if len(rows) != obs_dim:
        raise ValueError(f"`obs_dim` must be {len(OBSERVATION)} or {len(rows)}, got {obs_dim}")
    low = np.array([row[3] for row in rows], dtype=np.float32)
    high = np.array([row[4] for row in rows], dtype=np.float32)
    return spaces.Box(low, high, dtype=np.float32)


def action_space(act_dim: int) -> spaces.Box:
    """The Box of one action: [−1, 1]^act_dim (values outside are clipped by the task)."""
    return spaces.Box(-1.0, 1.0, shape=(act_dim,), dtype=np.float32)


def merge_config(defaults: Mapping[str, Any], options: Mapping[str, Any]) -> dict[str, Any]:
    """The task config of an env id: its defaults updated by the user's options.

    ``params`` overrides are merged (an env id's parameter overrides stay unless the user
    overrides the same field); every other key is replaced. A named `stepper` ("periodic",
    "default") becomes its dict. Keys and values are validated by the Rust core, which names
    the offending key.
    """
    config = copy.deepcopy(dict(defaults))
    for key, value in options.items():
        if key == "params" and isinstance(value, Mapping) and isinstance(config.get(key), Mapping):
            config[key] = {**config[key], **value}
        else:
            config[key] = copy.deepcopy(value)
    if isinstance(config.get("stepper"), str):  # a named controller of analysis.stepper
        from stepladder_env.stepper_env import stepper_of

        config["stepper"] = stepper_of(config["stepper"]).to_dict()
    return config


def seeds_for(seed: int, num_envs: int) -> NDArray[np.uint64]:
    """Per-env seeds of a batch seeded with `seed`: env i gets seed + i."""
    return (np.uint64(seed) + np.arange(num_envs, dtype=np.uint64)).astype(np.uint64)


def writable_state(state: dict[str, Any]) -> dict[str, Any]:
    """An unpickled ``__dict__`` with read-only arrays copied: Ray (pickle protocol 5) hands
    numpy arrays back as read-only views of its object store, and the batched envs update
    their step counters in place."""
    return {k: v.copy() if isinstance(v, np.ndarray) and not v.flags.writeable else v
            for k, v in state.items()}


def batch_state(batch: _core.TaskBatch) -> dict[str, Any]:
    """The physical state of every env of `batch` now: q, qd (N, 5), feet (N, 2) contact
    codes, mode (N support names), t (N,) — the state entries of a step's info."""
    return {"q": batch.q, "qd": batch.qd, "feet": batch.feet, "mode": batch.mode, "t": batch.t}


def decode_info(info: Mapping[str, Any], i: int) -> dict[str, Any]:
    """Row `i` of a batch info as plain Python values, with names for the coded entries.

    Every entry of the Rust info is kept (so a new reward term shows up here by itself):
    scalars become Python floats/ints, per-env arrays are copied; ``failure`` becomes the
    failure name ("" if none), ``support`` becomes ``mode`` ("A", "B", "DS" or "flight"),
    ``feet`` becomes the contact-state names.
    """
    out: dict[str, Any] = {}
    for key, column in info.items():
        if key == "failure":
            code = int(column[i])
            out["failure"] = _core.FAILURE_NAMES[code] if code else ""
        elif key == "support":
            out["mode"] = _core.SUPPORT_NAMES[int(column[i])]
        elif key == "mode":
            out["mode"] = column[i]
        elif key == "feet":
            out["feet"] = tuple(CONTACT_NAMES[int(c)] for c in column[i])
        elif column.ndim == 1:
            out[key] = column[i].item()
        else:
            out[key] = np.array(column[i], copy=True)
    return out


class StepladderEnv(gym.Env[NDArray[Any], NDArray[Any]]):
    """Base of the stepladder environments: one row of a Rust :class:`~stepladder_env._core.TaskBatch`.

    Subclasses set :attr:`task_defaults`, the task config of their id; keyword options given
    to the constructor (or to ``gymnasium.make``) override it. See the subclasses for the
    documentation of each environment.
    """

    metadata = {"render_modes": ["human", "rgb_array"], "render_fps": 20}  # noqa: RUF012 (gymnasium API)
    #: Task config of this environment id (keys of ``_core.TaskBatch.default_config()``).
    task_defaults: ClassVar[dict[str, Any]] = {}

    def __init__(
        self,
        *,
        render_mode: str | None = None,
        num_threads: int | None = None,
        **options: Any,
    ) -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(
                f"`render_mode` must be None or one of {self.metadata['render_modes']}, got {render_mode!r}"
            )
        self._batch = _core.TaskBatch(merge_config(self.task_defaults, options), 1, 0, num_threads)
        #: The resolved task config (every key, with the physical parameters under "params").
        self.config: dict[str, Any] = self._batch.config
        self.params = _core.Params.from_dict(self.config["params"])
        self.observation_space = observation_space(self._batch.obs_dim)
        self.action_space = action_space(self._batch.act_dim)
        self.metadata = {**type(self).metadata, "render_fps": 1.0 / self.config["control_dt"]}
        self.render_mode = render_mode
        self._renderer: WalkerRenderer | None = None
        self._viewer: HumanViewer | None = None
        self._seeded = False
        self._state: dict[str, Any] = {}
        self._start_s = 0.0

    # -- Gymnasium API ------------------------------------------------------------------------

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[NDArray[np.float32], dict[str, Any]]:
        """Starts an episode. A `seed` reseeds the walker's RNG (the same seed as env 0 of a
        vector env); without one the RNG stream goes on (the first reset draws a seed from
        entropy). `options` is accepted and unused."""
        super().reset(seed=seed)
        if seed is not None:
            seeds: NDArray[np.uint64] | None = seeds_for(seed, 1)
        elif not self._seeded:
            seeds = self.np_random.integers(0, 2**63, size=1, dtype=np.uint64)
        else:
            seeds = None
        self._seeded = True
        obs = self._batch.reset(seeds)[0]
        info = self._reset_info()
        self._keep_state(info)
        self._start_s = self._along(info["q"])
        if self.render_mode == "human":
            self.render()
        return obs, info

    def step(
        self, action: NDArray[np.floating[Any]]
    ) -> tuple[NDArray[np.float32], float, bool, bool, dict[str, Any]]:
        """One control step. `action` has shape (act_dim,); entries outside [−1, 1] are
        clipped. Returns (obs, reward, terminated, truncated=False, info); truncation is
        the TimeLimit wrapper's (registered ``max_episode_steps``)."""
        batch_action = np.asarray(action)
        if batch_action.shape != self.action_space.shape:
            raise ValueError(f"`action` must have shape {self.action_space.shape}, got {batch_action.shape}")
        obs, reward, terminated, batch_info = self._batch.step(batch_action[None, :])
        info = decode_info(batch_info, 0)
        info["events"] = self._batch.events()[0]
        self._keep_state(info)
        if self.render_mode == "human":
            self.render()
        return obs[0], float(reward[0]), bool(terminated[0]), False, info

    def render(self) -> NDArray[np.uint8] | None:
        """The current frame (rgb_array: (400, 600, 3) uint8), or shows it (human)."""
        if self.render_mode is None:
            gym.logger.warn(
                "You are calling render() without a render_mode; pass "
                'render_mode="rgb_array" or "human" to gymnasium.make.'
            )
            return None
        frame = self._frame()
        if self.render_mode == "rgb_array":
            return frame
        if self._viewer is None:
            assert self._renderer is not None
            self._viewer = HumanViewer(
                self._renderer.width,
                self._renderer.height,
                self.metadata["render_fps"],
                type(self).__name__,
            )
        self._viewer.show(frame)
        return None

    def close(self) -> None:
        if self._viewer is not None:
            self._viewer.close()
            self._viewer = None

    # -- Beyond Gymnasium ---------------------------------------------------------------------

    @property
    def obs_names(self) -> list[str]:
        """Names of the observation entries (see the Observation Space table)."""
        return list(self._batch.obs_names)

    def state(self) -> dict[str, Any]:
        """The full physical state now: q, qd (5,), feet, mode, t (see :meth:`step`'s info)."""
        return {k: (v.copy() if isinstance(v, np.ndarray) else v) for k, v in self._state.items()}

    # -- internals ----------------------------------------------------------------------------

    def _keep_state(self, info: dict[str, Any]) -> None:
        """A private copy of the state entries of `info` (the caller owns `info`)."""
        self._state = {key: info[key] for key in ("feet", "mode", "t")}
        self._state["q"] = info["q"].copy()
        self._state["qd"] = info["qd"].copy()
        self._state["distance"] = info.get("distance", 0.0)

    def _reset_info(self) -> dict[str, Any]:
        return decode_info(batch_state(self._batch), 0)

    def _along(self, q: NDArray[np.float64]) -> float:
        """Hip position along the slope s(hip) [m] for extended coordinates q."""
        gamma, l = self.params.slope, self.params.l
        hip = np.array([q[0] + l * np.sin(q[2]), q[1] + l * np.cos(q[2])])
        return float(np.cos(gamma) * hip[0] - np.sin(gamma) * hip[1])

    def _frame(self) -> NDArray[np.uint8]:
        if self._renderer is None:
            self._renderer = WalkerRenderer(
                self.params, draw_decorator=self.config["actuation"] == "decorator"
            )
        s = self._state
        return self._renderer.frame(
            s["q"],
            (CONTACT_NAMES.index(s["feet"][0]), CONTACT_NAMES.index(s["feet"][1])),
            start_s=self._start_s,
            distance=s.get("distance", 0.0),
            t=s["t"],
        )


_COMMON_DOC = """
    ## Rewards

    Forward progress per unit energy (MODEL.md §5), as named terms with named weights:

        reward = reward_progress + reward_energy + reward_fall + reward_alive
        reward_progress = w_progress · Δs_hip           (hip progress along the slope [m])
        reward_energy   = −w_energy · E_step / (M g)    (E_step [J], M g [N]: metres of "energy")
        reward_fall     = −w_fall   if the step ended in a failure, else 0
        reward_alive    =  w_alive  if it did not, else 0

    The ratio of the cumulative terms, energy / (M g · distance), is the cost of transport.
    `info` carries every term and its inputs: `reward_progress`, `reward_energy`,
    `reward_fall`, `reward_alive`, `progress` (Δs_hip [m]), `energy_step` (E_step [J]),
    `distance` (hip progress since the reset [m]), `x_position` (hip x [m]), `energy`
    (cumulative input energy [J]), `cost_of_transport` (energy / (M g distance); inf while
    distance ≤ 0), `mode` (support: "A", "B", "DS" or "flight"), `feet` (contact state per
    foot: "off", "stick", "slide+", "slide-"), `events` (the step's events: touchdowns,
    lift-offs, slips, impulses, with times, impulses and energies, as dicts), `failure`
    ("" or the failure's name), `n_events`, and the full state: `q` = (xA, yA, θ1, θ2, θ3)
    [m, m, rad, rad, rad], `qd` (their rates), `t` [s].

    ## Episode End

    - Termination: a failure (MODEL.md §4), named in `info["failure"]`: `fall` (the hip
      below `fall_height`·l above the ground), `flight` (no foot on the ground),
      `legs_crossed` (stepladder gait: foot A passes foot B), `slip` (contact="stick" with
      friction="fail"), `painleve` (an inconsistent contact problem), `numerical`,
      `event_cap` (more than `max_events` events in one step), `stuck` (decision="cycle": a
      cycle longer than `max_cycle_time`).
    - Truncation: after `max_episode_steps` steps (registered, see below; pass
      `max_episode_steps=` to `gymnasium.make` to change it).

    ## Arguments

    Keyword options of `gymnasium.make(id, **options)`; unset ones keep this id's defaults
    (listed in `task_defaults`) or the task's (`stepladder_env.TaskBatch.default_config()`).
    Unknown keys and invalid values raise ValueError/TypeError naming the key.

    | option | default | unit | meaning |
    |---|---|---|---|
    | `preset` | see above | – | physical preset: "goswami", "garcia", "stepladder" |
    | `params` | {} | – | overrides of the physical parameters (MODEL.md §1), e.g. {"slope": 0.05} |
    | `gait` | see above | – | "stepladder" (A stays behind B) or "compass" (legs alternate) |
    | `contact` | "coulomb" | – | "coulomb" (feet stick or slide) or "stick" (always stick) |
    | `friction` | "flag" | – | with contact="stick": "flag" (count violations) or "fail" (end in `slip`) |
    | `decorator_mount` | see above | – | where the drive reacts (MODEL.md §8): "hip", "leg_b", "leg_a" |
    | `control_dt` | 0.05 | s | control period |
    | `impulse_max` | 3.0 | N s | hip impulse P = impulse_max · action (impulse actuation) |
    | `theta3_max` | 1.2 | rad | decorator target θ3* = theta3_max · action |
    | `drive_omega` | 15.0 | rad/s | bandwidth ω of the decorator drive θ̈3 = ω²(θ3* − θ3) − 2ωθ̇3 |
    | `decorator_action` | "target" | – | "target" (θ3*) or "accel" (θ̈3 = accel_max · action) |
    | `accel_max` | 100.0 | rad/s² | θ̈3 bound of decorator_action="accel" |
    | `init` | see above | – | "stand" or "goswami" (the passive compass fixed point) |
    | `stance_half_angle` | 0.35 | rad | half-opening of the standing start |
    | `reset_noise` | 0.01 | rad, rad/s | scale of the uniform noise on the starting state |
    | `w_progress` | 1.0 | 1/m | weight of the progress term |
    | `w_energy` | 1.0 | 1/m | weight of the energy term |
    | `w_fall` | 1.0 | – | penalty of a failure |
    | `w_alive` | 0.0 | – | bonus per step survived |
    | `fall_height` | 0.4 | – | `fall` when the hip is below this fraction of l |
    | `integrator` | "dopri5" | – | "dopri5", "dop853" (adaptive: `rtol`, `atol`, `h_max`), "rk4" (`rk4_h`) |
    | `rtol`, `atol` | 1e-8, 1e-9 | – | DOPRI5 / DOP853 tolerances |
    | `h_max` | 0.02 | s | DOPRI5 / DOP853 largest step |
    | `max_events` | 64 | – | events allowed per control step (then `event_cap`) |
    | `decision` | "clock" | – | "clock" (every control_dt), "touchdown" (after each), "cycle" |
    | `max_stride_time` | 2.0 | s | decision="touchdown": decide anyway after this long |
    | `stepper` | "periodic" | – | decision="cycle": the controller ("periodic", "default", a dict) |
    | `residual_max` | 0.1 | rad | decision="cycle": target correction per unit action |
    | `max_cycle_time` | 10.0 | s | decision="cycle": the longest cycle (then `stuck`) |
    | `render_mode` | None | – | None, "rgb_array" ((400, 600, 3) uint8 frames) or "human" (pygame) |
    | `num_threads` | None | – | Rust worker threads (results do not depend on it) |

    Rendering: legs A (blue) and B (orange), the hip, the decorator (purple, 5-DOF only),
    the sloped ground with a tick every 0.25 m along it (long ticks every metre), a red post
    where the episode started, feet coloured by contact (green stick, red slide, grey off),
    and a status line with the distance and the time. `render_fps` = 1 / control_dt, so
    `gymnasium.wrappers.RecordVideo` records in real time.

    ## Version History

    - v0: initial release.

    ## References

    - P. Polach, Š. Papáček, *On a stepladder cyclic walking: structure and parameters
      identification of an underactuated hybrid state model* (the model and the task).
    - J. Sobotka, hybrid state model of walking (2007): variable ground contact x_d.
    - J. W. Grizzle, G. Abba, F. Plestan, *Asymptotically stable walking for biped robots:
      analysis via systems with impulse effects*, IEEE TAC 46(1), 2001 (impact map).
    - A. Goswami, B. Thuilot, B. Espiau, *A study of the passive gait of a compass-like
      biped robot*, IJRR 17(12), 1998 (the passive compass gait and its fixed point).
    - MODEL.md, the project's model specification (equations, events, task).
"""


class StepladderImpulseEnv(StepladderEnv):
    __doc__ = (
        """The 4-DOF stepladder driven by hip impulses (MODEL.md §5, impulse actuation).

    ## Description

    A planar stepladder: two legs A (rear) and B (front) of equal length l joined by a free
    hinge at the hip, standing on flat ground (slope γ = 0 by default) with Coulomb
    friction μ = 0.7. Unlike the compass gait the legs keep their order: A is always
    behind B. Each control step the agent applies one impulse P at the hip, then the
    mechanism flows passively (rocking, lifting, sliding, impacts) to the end of the step.
    Known (MODEL.md §7): impulses acting on the rear foot with a wide stance make both feet
    slide forward in turn; the open-loop periodic schedule is unstable without feedback.

    Defaults: preset "stepladder" without its decorator (m_torso = 0: a = b = 0.6 m,
    m_leg = 3 kg, i_leg = m_leg l²/12, m_hip = 0.5 kg), gait "stepladder", init "stand".

    ## Action Space

    `Box(-1, 1, (2,), float32)`: the hip impulse P = impulse_max · (a0, a1) [N s] in the
    world frame (a0 forward, a1 up), applied at the start of the step. Entries outside
    [−1, 1] are clipped. Energy of the step: |ΔKE| of the impulse (braking costs too).

    ## Observation Space

    `Box(14,) float32`:

    | idx | name | observation | unit |
    |---|---|---|---|
    | 0 | theta1 | leg A angle θ1, clockwise from the upward vertical | rad |
    | 1 | theta2 | leg B angle θ2 | rad |
    | 2 | theta3 | decorator angle θ3 (0 here: no decorator) | rad |
    | 3 | theta1_dot | θ̇1 | rad/s |
    | 4 | theta2_dot | θ̇2 | rad/s |
    | 5 | theta3_dot | θ̇3 | rad/s |
    | 6 | hip_v_t | hip velocity along the slope (forward > 0) | m/s |
    | 7 | hip_v_n | hip velocity normal to the slope (up > 0) | m/s |
    | 8 | h_foot_a | height of foot A above the ground | m |
    | 9 | h_foot_b | height of foot B above the ground | m |
    | 10 | contact_a | 1 if foot A is on the ground (sticking or sliding), else 0 | – |
    | 11 | contact_b | 1 if foot B is on the ground, else 0 | – |
    | 12 | slide_a | sliding direction of foot A: ±1 forward/backward, 0 otherwise | – |
    | 13 | slide_b | sliding direction of foot B | – |

    Angles and rates are unbounded in the space (±inf); contact flags are in [0, 1] and
    slide directions in [−1, 1].

    ## Starting State

    Standing at rest on both (sticking) feet, foot A at the origin, half-opening
    α = stance_half_angle + reset_noise · U(−1, 1): θ1 = γ + α, θ2 = γ − α.
"""
        + _COMMON_DOC
        + """
    Registered as `StepladderImpulse-v0` with `max_episode_steps=400` (20 s).
    """
    )

    task_defaults: ClassVar[dict[str, Any]] = {"actuation": "impulse"}


class StepladderDecoratorEnv(StepladderEnv):
    __doc__ = (
        """The 5-DOF stepladder driven by its decorator (MODEL.md §5, decorator actuation).

    ## Description

    The stepladder of `StepladderImpulse-v0` with an upper body, the *decorator* (a 20 kg
    mass on a 0.3 m arm above the hip), whose angle θ3 follows a drive the agent commands.
    The decorator acts on the legs only through the hip pin: by swinging it the agent
    rocks the frame, unloads a foot and makes it lift or slide. Known (MODEL.md §7): on flat
    ground no sinusoidal decorator motion walks the ladder forward; slopes, non-sinusoidal
    and feedback motions are the open question this environment is for.

    Defaults: preset "stepladder" (a = b = 0.6 m, m_leg = 3 kg, i_leg = m_leg l²/12,
    m_hip = 0.5 kg, m_torso = 20 kg, l_torso = 0.3 m, i_torso = 0.2 kg m²), gait
    "stepladder", init "stand", decorator_action "target".

    ## Action Space

    `Box(-1, 1, (1,), float32)`. decorator_action="target" (default): the target angle
    θ3* = theta3_max · a [rad] tracked through the step by the critically damped drive
    θ̈3 = ω²(θ3* − θ3) − 2ωθ̇3 (ω = drive_omega); decorator_action="accel": θ̈3 = accel_max · a
    [rad/s²]. Entries outside [−1, 1] are clipped. Energy of the step: ∫|Q3 θ̇3| dt plus
    |Λ3 θ̇3| at impacts (Q3: the drive torque).

    ## Observation Space

    `Box(14,) float32`:

    | idx | name | observation | unit |
    |---|---|---|---|
    | 0 | theta1 | leg A angle θ1, clockwise from the upward vertical | rad |
    | 1 | theta2 | leg B angle θ2 | rad |
    | 2 | theta3 | decorator angle θ3 (hip → decorator COM) | rad |
    | 3 | theta1_dot | θ̇1 | rad/s |
    | 4 | theta2_dot | θ̇2 | rad/s |
    | 5 | theta3_dot | θ̇3 | rad/s |
    | 6 | hip_v_t | hip velocity along the slope (forward > 0) | m/s |
    | 7 | hip_v_n | hip velocity normal to the slope (up > 0) | m/s |
    | 8 | h_foot_a | height of foot A above the ground | m |
    | 9 | h_foot_b | height of foot B above the ground | m |
    | 10 | contact_a | 1 if foot A is on the ground (sticking or sliding), else 0 | – |
    | 11 | contact_b | 1 if foot B is on the ground, else 0 | – |
    | 12 | slide_a | sliding direction of foot A: ±1 forward/backward, 0 otherwise | – |
    | 13 | slide_b | sliding direction of foot B | – |

    Angles and rates are unbounded in the space (±inf); contact flags are in [0, 1] and
    slide directions in [−1, 1].

    ## Starting State

    Standing at rest on both (sticking) feet, foot A at the origin, half-opening
    α = stance_half_angle + reset_noise · U(−1, 1): θ1 = γ + α, θ2 = γ − α; the decorator
    at θ3 = reset_noise · U(−1, 1), at rest, its drive holding that angle.
"""
        + _COMMON_DOC
        + """
    Registered as `StepladderDecorator-v0` with `max_episode_steps=400` (20 s).
    """
    )

    task_defaults: ClassVar[dict[str, Any]] = {"actuation": "decorator"}


class StepladderDecoratorLegBEnv(StepladderDecoratorEnv):
    __doc__ = (
        """The 5-DOF stepladder with its decorator standing on the front section (MODEL.md §8).

    ## Description

    `StepladderDecorator-v0` with one change of physics: the drive that holds the decorator's
    angle reacts on leg B (``decorator_mount="leg_b"``), as for a decorator standing on the
    steps of the front section, instead of on nothing inside the system (the paper's hip-pin
    idealisation, kept in `-v0`). Swinging the decorator forward with B lifted turns B's foot
    forward, which the hip mount cannot (MODEL.md §8). The drive's power is Q3 (θ̇3 − θ̇2), and
    the step energy ∫|Q3 (θ̇3 − θ̇2)| dt plus the impacts' |drive work|.

    Defaults as `StepladderDecorator-v0` (preset "stepladder", gait "stepladder", init "stand",
    decorator_action "target") and decorator_mount "leg_b". With
    ``decorator_action="residual"`` and ``feedforward={"offset", "amp", "omega", "phase",
    "ramp"}`` the action is a residual δ* = theta3_max · a around an open-loop gait θ_ff(t)
    (θ3 = θ_ff + δ, δ tracked by the drive) and the observation gains the gait's phase
    (sin ω_1 t, cos ω_1 t): 16 entries.

    Action and observation spaces, starting state: as `StepladderDecorator-v0`.
"""
        + _COMMON_DOC.replace(
            "- v0: initial release.",
            "- v0: the paper's hip-pin decorator.\n"
            "    - v1: the decorator's drive reacts on leg B (MODEL.md §8).",
        )
        + """
    Registered as `StepladderDecorator-v1` with `max_episode_steps=400` (20 s).
    """
    )

    task_defaults: ClassVar[dict[str, Any]] = {"actuation": "decorator", "decorator_mount": "leg_b"}


class StepladderDecoratorLegBDop853Env(StepladderDecoratorLegBEnv):
    __doc__ = (
        """`StepladderDecorator-v1` integrated by DOP853: the same physics at about 1.5× the speed.

    ## Description

    The walker, drive, spaces, reward, failures and defaults of `StepladderDecorator-v1`, with
    ``integrator="dop853"`` (Hairer's 8(5,3) Runge–Kutta pair) in place of DOPRI5 at the same
    tolerances (rtol 1e-8, atol 1e-9, h_max 0.02 s). The decorator's drive (ω = 15 rad/s) is
    what sets the step on this task; the eighth-order pair takes about half of DOPRI5's flow
    evaluations for it (30 against 55 per env step under random targets). Its steps are
    longer, so every guard is also checked at each step's midpoint: in 2000 random-target
    episodes it sees the touchdowns of an rtol 1e-12 reference, and its episodes are as close
    to that reference as `-v1`'s (θ1 to 2e-7 rad, the energy cost to 4e-6).
"""
        + _COMMON_DOC.replace(
            "- v0: initial release.",
            "- v0: the paper's hip-pin decorator.\n"
            "    - v1: the decorator's drive reacts on leg B (MODEL.md §8).\n"
            "    - v2: v1 integrated by DOP853 (speed).",
        )
        + """
    Registered as `StepladderDecorator-v2` with `max_episode_steps=400` (20 s).
    """
    )

    task_defaults: ClassVar[dict[str, Any]] = {
        "actuation": "decorator",
        "decorator_mount": "leg_b",
        "integrator": "dop853",
    }


class CompassGaitEnv(StepladderEnv):
    __doc__ = (
        """The passive compass-gait walker on a slope, with hip impulses (the classic benchmark).

    ## Description

    Goswami's compass: two 1 m legs (a = b = 0.5 m, m_leg = 5 kg, point masses) and a 10 kg
    hip on a 3° downhill slope. The legs alternate (gait "compass"): the swing leg passes
    the stance leg and strikes the ground ahead of it (plastic impact), the legs swap roles.
    With a zero action the walker goes down the slope on its stable period-one passive gait
    (step period 0.7343 s at g = 9.81, Poincaré multipliers of modulus 0.58 and 0.13); the
    agent may add a hip impulse each control step, e.g. to walk faster, on shallower slopes,
    or to reject the reset noise.

    Defaults: preset "goswami", gait "compass", init "goswami".

    ## Action Space

    `Box(-1, 1, (2,), float32)`: the hip impulse P = impulse_max · (a0, a1) [N s] in the
    world frame, applied at the start of the step. Entries outside [−1, 1] are clipped.
    Energy of the step: |ΔKE| of the impulse. A zero action is the passive walker.

    ## Observation Space

    `Box(14,) float32`:

    | idx | name | observation | unit |
    |---|---|---|---|
    | 0 | theta1 | leg A angle θ1, clockwise from the upward vertical | rad |
    | 1 | theta2 | leg B angle θ2 | rad |
    | 2 | theta3 | unused here (no decorator): 0 | rad |
    | 3 | theta1_dot | θ̇1 | rad/s |
    | 4 | theta2_dot | θ̇2 | rad/s |
    | 5 | theta3_dot | unused: 0 | rad/s |
    | 6 | hip_v_t | hip velocity along the slope (forward > 0) | m/s |
    | 7 | hip_v_n | hip velocity normal to the slope (up > 0) | m/s |
    | 8 | h_foot_a | height of foot A above the ground | m |
    | 9 | h_foot_b | height of foot B above the ground | m |
    | 10 | contact_a | 1 if foot A is on the ground, else 0 | – |
    | 11 | contact_b | 1 if foot B is on the ground, else 0 | – |
    | 12 | slide_a | sliding direction of foot A: ±1 forward/backward, 0 otherwise | – |
    | 13 | slide_b | sliding direction of foot B | – |

    Angles and rates are unbounded in the space (±inf); contact flags are in [0, 1] and
    slide directions in [−1, 1].

    ## Starting State

    On the passive gait's fixed point right after a touchdown (found by Newton's method on
    the step-to-step map for the given parameters), standing on leg A at the origin:
    θ1 = θ_st + reset_noise · U(−1, 1), θ2 = 2γ − θ1 (both feet on the slope), rates
    θ̇1, θ̇2 of the fixed point plus reset_noise · U(−1, 1) each. For the Goswami preset
    θ_st = −0.2187 rad, θ̇ = (1.0924, 0.3774) rad/s. `init="goswami"` needs `gait="compass"`.
"""
        + _COMMON_DOC
        + """
    Registered as `CompassGait-v0` with `max_episode_steps=400` (20 s, about 27 steps).
    """
    )

    task_defaults: ClassVar[dict[str, Any]] = {
        "actuation": "impulse",
        "preset": "goswami",
        "gait": "compass",
        "init": "goswami",
    }
