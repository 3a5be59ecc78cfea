"""Type stubs of the Rust extension ``stepladder_env._core`` (checked by ``mypy.stubtest``).

Arrays cross the boundary as flat, C-contiguous numpy arrays, one call per batch. Bad input
(shape, dtype, NaN, unknown names, out-of-range values) raises ValueError or TypeError naming
the argument.
"""

from collections.abc import Sequence
from typing import Any, final

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = [
    "CONTACT_NAMES",
    "FAILURE_NAMES",
    "OBS_NAMES",
    "PARAM_FIELDS",
    "PRESETS",
    "SNAPSHOT_WORDS",
    "SUPPORT_NAMES",
    "Params",
    "Simulator",
    "TaskBatch",
]

#: Field names of :class:`Params` (MODEL.md §1), in declaration order.
PARAM_FIELDS: tuple[str, ...]
#: Names of the physical presets.
PRESETS: tuple[str, ...]
#: Failure code (``info["failure"]``, non-zero) → name (MODEL.md §4).
FAILURE_NAMES: dict[int, str]
#: Support code (``info["support"]``) → "flight", "A", "B" or "DS".
SUPPORT_NAMES: dict[int, str]
#: Contact-state code (``feet`` arrays) → "off", "stick", "slide+" or "slide-".
CONTACT_NAMES: dict[int, str]
#: Names of the observation entries of :class:`TaskBatch`.
OBS_NAMES: tuple[str, ...]
#: Width of one env's row in :meth:`TaskBatch.get_state` snapshots (uint64 words).
SNAPSHOT_WORDS: int

@final
class Params:
    """Physical parameters of the walker (MODEL.md §1), validated.

    ``Params(**fields)`` starts from the 'stepladder' preset and overrides the given fields.
    """

    def __new__(cls, **fields: float) -> Params: ...
    @staticmethod
    def preset(name: str) -> Params:
        """A preset: 'goswami', 'garcia' or 'stepladder'."""
    @staticmethod
    def from_dict(d: dict[str, float]) -> Params:
        """Params from a dict of all or some fields (missing ones from 'stepladder')."""
    def replace(self, **fields: float) -> Params:
        """A copy with the given fields replaced."""
    def to_dict(self) -> dict[str, float]: ...
    @property
    def l(self) -> float:
        """Leg length l = a + b [m]."""
    @property
    def total_mass(self) -> float:
        """Total mass M [kg]."""
    @property
    def a(self) -> float:
        """Foot → leg COM [m]."""
    @property
    def b(self) -> float:
        """Leg COM → hip [m]."""
    @property
    def m_leg(self) -> float:
        """Mass of one leg [kg]."""
    @property
    def i_leg(self) -> float:
        """Inertia of one leg about its COM [kg m²]."""
    @property
    def m_hip(self) -> float:
        """Point mass at the hip [kg]."""
    @property
    def m_torso(self) -> float:
        """Decorator mass [kg] (0: no decorator)."""
    @property
    def l_torso(self) -> float:
        """Hip → decorator COM [m]."""
    @property
    def i_torso(self) -> float:
        """Decorator inertia about its COM [kg m²]."""
    @property
    def g(self) -> float:
        """Gravity [m/s²]."""
    @property
    def slope(self) -> float:
        """Ground slope γ [rad] (≥ 0: downhill in +x)."""
    @property
    def mu(self) -> float:
        """Coulomb friction coefficient [–]."""
    def __eq__(self, value: object, /) -> bool: ...
    def __reduce__(self) -> tuple[Any, tuple[dict[str, float]]]: ...

@final
class Simulator:
    """N walkers driven directly: set a hybrid state, prescribe the decorator, apply hip
    impulses, advance through every event.

    ``decorator_mount``: where the decorator's drive reacts (MODEL.md §8). "hip" (the paper's
    model, MODEL.md §2–3): on nothing inside the system; "leg_a" / "leg_b": a torque between
    the decorator and that leg, whose generalized force Q3 (e_θ3 − e_θk) turns the leg; its
    power is Q3 (θ̇3 − θ̇k) (the ledger's ``drive_work``). With m_torso = 0 every mount is the
    4-DOF model.

    ``zeno_speed`` [m/s] (None: the core's default, 1e-3): a foot that would leave an impact
    slower than this normal speed is kept down instead (Zeno rest, MODEL.md §4; the event's
    ``zeno`` flag); 0 turns the rule off, leaving the plastic map's complementarity alone.
    """

    def __new__(
        cls,
        params: Params | Sequence[Params],
        num_envs: int = 1,
        gait: str = "stepladder",
        contact: str = "coulomb",
        friction: str = "flag",
        integrator: str = "dopri5",
        rtol: float = 1e-8,
        atol: float = 1e-9,
        h_max: float = 0.02,
        rk4_h: float = 0.005,
        num_threads: int | None = None,
        fall_height: float = 0.4,
        max_events: int = 64,
        decorator_mount: str = "hip",
        zeno_speed: float | None = None,
    ) -> Simulator: ...
    @property
    def num_envs(self) -> int: ...
    def set_state(self, mode: str | Sequence[str], q: ArrayLike, qd: ArrayLike, t: float = 0.0) -> None:
        """Sets the hybrid state: support mode per env ("A", "B", "DS" — the feet on the ground
        stick — or per foot "<A>,<B>" with each of "off", "stick", "slide+", "slide-", e.g.
        "slide+,stick": a sliding foot with the sign of its tangential velocity), extended q and
        q̇ (N, 5) at time t. At least one foot must be on the ground; q̇ is projected onto the
        contacts, after which a sliding foot must move its declared way (else ValueError, and
        no env is changed)."""
    def set_decorator_fourier(
        self, offset: ArrayLike, amp: ArrayLike, omega: ArrayLike, phase: ArrayLike, ramp: float = 0.0
    ) -> None:
        """θ3(t) = offset + ρ(t) Σ_k amp_k sin(omega_k t + phase_k): (N,), (N, K) × 3, K ≤ 8;
        ρ ramps the oscillation in over [0, ramp] s of simulation time (quintic smoothstep;
        ρ = 1 from then on, and always with ramp = 0)."""
    def set_decorator_target(self, target: ArrayLike, omega: float = 15.0) -> None:
        """Critically damped tracking of `target` (N,) [rad] with bandwidth `omega` [rad/s]."""
    def set_decorator_accel(self, accel: ArrayLike) -> None:
        """θ̈3 commanded directly (N,) [rad/s²]."""
    def apply_hip_impulse(self, impulse: ArrayLike) -> None:
        """A world-frame hip impulse P (N, 2) [N s] at the current time."""
    def advance(self, duration: float, until: str | None = None) -> None:
        """Advances every env by `duration` seconds through all events; with
        ``until="touchdown"`` each env stops right after its first touchdown."""
    @property
    def t(self) -> NDArray[np.float64]:
        """Time per env (N,) [s]."""
    @property
    def q(self) -> NDArray[np.float64]:
        """Extended coordinates (xA, yA, θ1, θ2, θ3) per env (N, 5)."""
    @property
    def qd(self) -> NDArray[np.float64]:
        """Their rates (N, 5)."""
    @property
    def mode(self) -> list[str]:
        """Support mode per env: "A", "B", "DS" or "flight"."""
    @property
    def feet(self) -> NDArray[np.uint8]:
        """Contact state codes (N, 2): 0 off, 1 stick, 2 slide+, 3 slide−."""
    @property
    def status(self) -> list[str]:
        """"ok" or the failure name (MODEL.md §4), per env."""
    def events(self) -> list[list[dict[str, Any]]]:
        """Events of the last call to advance/apply_hip_impulse, per env. Each event is a dict:

        - ``type``: "touchdown", "hip_impulse", "liftoff", "slip_start", "slip_stop",
          "friction_violation", "friction_restored" or a failure name (MODEL.md §4);
        - ``t`` [s]; ``foot``: "A", "B" or None;
        - ``feet_before``, ``feet_after``: the contact states (A, B) ("off", "stick",
          "slide+", "slide-");
        - ``impulse``: ((Λ_t, Λ_n) of A, of B) in the slope frame [N s] for impulsive events,
          the contact forces λ [N] for continuous ones;
        - ``ke_minus``, ``ke_plus`` [J]; ``work_hip``: P·(v_hip⁻ + v_hip⁺)/2 [J];
        - ``drive_impulse``: Λ3 = D_3f Δq̇_f [N m s]; ``drive_work``: Λ3 (θ̇3 − (θ̇k⁻ + θ̇k⁺)/2)
          [J] (θ̇k = 0 with the hip mount, MODEL.md §8);
        - ``loss``: energy the event dissipates [J]; ``zeno``: a foot was kept down (Zeno rest);
        - ``feet_s``: (s_A, s_B), the feet's positions along the slope s = t·p at the event [m]
          (positions do not jump): where a foot lifts off or touches down (MODEL.md §9).
        """
    def energy(self) -> dict[str, NDArray[np.float64]]:
        """Kinetic and potential energy and the ledger, each (N,) [J]."""
    def contact_forces(self) -> NDArray[np.float64]:
        """Contact forces (λ_t, λ_n) per foot at the current state, (N, 2, 2) [N]."""

@final
class TaskBatch:
    """The RL task for N envs: one Rust call per batch step, GIL released.

    `config` keys (``default_config()`` lists them resolved; the env docstrings give units):
    preset, params, actuation ("impulse" | "decorator"), init, gait, contact, friction,
    decorator_mount ("hip" | "leg_a" | "leg_b", MODEL.md §8), control_dt, impulse_max,
    theta3_max, drive_omega, decorator_action ("target" | "accel" | "residual"), feedforward
    (the residual action's open-loop gait: {"offset": rad, "amp": [rad], "omega": [rad/s],
    "phase": [rad], "ramp": s}), accel_max, stance_half_angle, reset_noise, w_progress,
    w_energy, w_fall, w_alive, fall_height, integrator, rtol, atol, h_max, rk4_h, max_events,
    decision, max_stride_time. Unknown keys are errors.
    """

    def __new__(
        cls,
        config: dict[str, Any] | None = None,
        num_envs: int = 1,
        seed: int = 0,
        num_threads: int | None = None,
    ) -> TaskBatch: ...
    @staticmethod
    def default_config() -> dict[str, Any]:
        """The default config (every key, resolved)."""
    @property
    def config(self) -> dict[str, Any]:
        """The resolved config of this batch."""
    @property
    def num_envs(self) -> int: ...
    @property
    def obs_dim(self) -> int:
        """Observation entries: 14, or 16 with decorator_action="residual" (the feed-forward
        gait's phase sin ω_1 t, cos ω_1 t appended)."""
    @property
    def act_dim(self) -> int: ...
    @property
    def obs_names(self) -> list[str]: ...
    @property
    def step_seconds(self) -> float:
        """Wall seconds spent in the Rust batch step (the GIL released), summed over all `step`
        calls: what a Python caller's time per step is compared against to get its overhead
        in the same calls (`benchmarks/`)."""
    @property
    def flow_evaluations(self) -> int:
        """Flow evaluations of the integrator so far, summed over the envs (the cost measure of the
        benchmarks' drive-bandwidth table: what sets an env step's price, machine-independent)."""
    def reset(self, seeds: ArrayLike | None = None, mask: ArrayLike | None = None) -> NDArray[np.float32]:
        """Resets the masked envs (all if None), reseeding those given seeds (N,) uint64;
        returns every env's observation (N, obs_dim)."""
    def step(
        self, actions: ArrayLike
    ) -> tuple[NDArray[np.float32], NDArray[np.float64], NDArray[np.bool_], dict[str, NDArray[Any]]]:
        """One control step of every env. Actions (N, act_dim) are clipped to [−1, 1].
        Returns (obs, reward, terminated, info)."""
    def step_episodes(
        self,
        actions: ArrayLike,
        elapsed: NDArray[np.int64],
        pending: NDArray[np.bool_],
        max_episode_steps: int | None = None,
        autoreset: str = "NextStep",
        masks: bool = False,
    ) -> tuple[
        NDArray[np.float32], NDArray[np.float64], NDArray[np.bool_], NDArray[np.bool_],
        dict[str, NDArray[Any]], NDArray[np.bool_], NDArray[np.float32] | None,
    ]:
        """One control step with a vector env's episode bookkeeping (Gymnasium's): ``elapsed``
        (N,) int64 steps since each env's reset and ``pending`` (N,) bool (the env ended at the
        last step) are the caller's, updated in place; ``max_episode_steps`` truncates (None:
        never; both flags may be set, as ``TimeLimit`` does); ``autoreset`` "NextStep" (the
        pending envs are reset instead of stepped: reward 0, both flags False, counter 0),
        "SameStep" (the ended envs are reset after the step) or "Disabled"; ``masks`` adds
        each entry's vector-info mask ``_<key>`` (the envs not reset in the call). Returns
        (obs, reward, terminated, truncated, info, reset mask, observations before the
        same-step resets or None)."""
    def step_sb3(
        self,
        actions: ArrayLike,
        elapsed: NDArray[np.int64],
        max_episode_steps: int | None = None,
        info_mode: str = "full",
    ) -> tuple[NDArray[np.float32], NDArray[np.float32], NDArray[np.bool_], list[dict[str, Any]]]:
        """One control step as an SB3 VecEnv's ``step_wait`` returns it (same-step resets and
        the time limit included, ``elapsed`` as for :meth:`step_episodes`): obs, float32
        rewards, dones and one info dict per env (``stepladder_env.sb3.INFO_KEYS``,
        ``failure``, ``mode``; for ended envs ``terminal_observation`` and
        ``TimeLimit.truncated``); ``info_mode`` "lean": empty dicts for the envs that did not
        end."""
    def step_info(self) -> dict[str, NDArray[Any]]:
        """The info of the last step (of any step method), one fresh (N,) or (N, k) array per
        entry."""
    def events(self) -> list[list[dict[str, Any]]]:
        """Events of the last step, per env (the keys of :meth:`Simulator.events`, ``feet_s``
        included)."""
    def observe(self) -> NDArray[np.float32]:
        """The current observation of every env (a fresh array)."""
    def get_state(self) -> NDArray[np.uint64]:
        """Bit-exact snapshot of every env, (N, SNAPSHOT_WORDS) uint64."""
    def set_state(self, state: NDArray[np.uint64]) -> None:
        """Restores a `get_state` snapshot (all envs or none)."""
    def __getnewargs__(self) -> tuple[dict[str, Any], int, int, int | None]: ...
    def __getstate__(self) -> NDArray[np.uint64]: ...
    def __setstate__(self, state: NDArray[np.uint64]) -> None: ...
    @property
    def t(self) -> NDArray[np.float64]:
        """Time per env (N,) [s]."""
    @property
    def q(self) -> NDArray[np.float64]:
        """Extended coordinates (xA, yA, θ1, θ2, θ3) per env (N, 5)."""
    @property
    def qd(self) -> NDArray[np.float64]:
        """Their rates (N, 5)."""
    @property
    def feet(self) -> NDArray[np.uint8]:
        """Contact state codes (N, 2): 0 off, 1 stick, 2 slide+, 3 slide−."""
    @property
    def mode(self) -> list[str]:
        """Support mode per env: "A", "B", "DS" or "flight"."""
