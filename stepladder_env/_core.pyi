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
    impulses, advance through every event."""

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
    ) -> Simulator: ...
    @property
    def num_envs(self) -> int: ...
    def set_state(self, mode: str | Sequence[str], q: ArrayLike, qd: ArrayLike, t: float = 0.0) -> None:
        """Sets the hybrid state: support mode per env ("A", "B", "DS"), extended q and q̇ (N, 5)."""
    def set_decorator_fourier(self, offset: ArrayLike, amp: ArrayLike, omega: ArrayLike, phase: ArrayLike) -> None:
        """θ3(t) = offset + Σ_k amp_k sin(omega_k t + phase_k): (N,), (N, K) × 3."""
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
        """Events of the last call to advance/apply_hip_impulse, per env."""
    def energy(self) -> dict[str, NDArray[np.float64]]:
        """Kinetic and potential energy and the ledger, each (N,) [J]."""
    def contact_forces(self) -> NDArray[np.float64]:
        """Contact forces (λ_t, λ_n) per foot at the current state, (N, 2, 2) [N]."""

@final
class TaskBatch:
    """The RL task for N envs: one Rust call per batch step, GIL released."""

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
    def obs_dim(self) -> int: ...
    @property
    def act_dim(self) -> int: ...
    @property
    def obs_names(self) -> list[str]: ...
    @property
    def step_seconds(self) -> float:
        """Wall seconds spent in the Rust batch step (the GIL released), summed over all `step`
        calls: what a Python caller's time per step is compared against to get its overhead
        in the same calls (`benchmarks/`)."""
    def reset(self, seeds: ArrayLike | None = None, mask: ArrayLike | None = None) -> NDArray[np.float32]:
        """Resets the masked envs (all if None), reseeding those given seeds (N,) uint64;
        returns every env's observation (N, obs_dim)."""
    def step(
        self, actions: ArrayLike
    ) -> tuple[NDArray[np.float32], NDArray[np.float64], NDArray[np.bool_], dict[str, NDArray[Any]]]:
        """One control step of every env. Actions (N, act_dim) are clipped to [−1, 1].
        Returns (obs, reward, terminated, info)."""
    def events(self) -> list[list[dict[str, Any]]]:
        """Events of the last step, per env."""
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
