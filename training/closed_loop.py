"""The env's control loop replayed on ``_core.Simulator``: exact state access and set_state.

`_core.TaskBatch` is the fast path PPO trains on; it hides the hybrid state behind the
observation. The evaluator and the gait detector need more: the f64 state at any instant,
the events, and restarting from a perturbed state (the return-map Jacobian). `ClosedLoop`
rebuilds one control step of the task (MODEL.md §5) from the simulator's primitives,
exactly as ``rust/task.rs`` does it:

    impulse:    P = impulse_max · clip(a) applied through Δ_imp, then advance(control_dt)
    decorator:  θ3* = theta3_max · clip(a) tracked (or θ̈3 = accel_max · clip(a)), advance

with the same observation, the same progress Δs of the hip along the slope and the same
energy counter (|work| of the drive and of the impulses), so a policy sees identical inputs.
`tests/test_training.py` checks this against TaskBatch step by step.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from stepladder_env import _core

#: Contact codes of ``Simulator.feet`` (rust/model/contact.rs).
OFF, STICK, SLIDE_POS, SLIDE_NEG = 0, 1, 2, 3
#: ``set_state`` modes by (foot A on the ground, foot B on the ground).
SUPPORT_MODE = {(True, False): "A", (False, True): "B", (True, True): "DS"}


def unit(theta):
    """u(θ) = (sin θ, cos θ): unit vector clockwise from the upward vertical (MODEL.md §1)."""
    return np.stack([np.sin(theta), np.cos(theta)], axis=-1)


def unit_derivative(theta):
    """u'(θ) = (cos θ, −sin θ)."""
    return np.stack([np.cos(theta), -np.sin(theta)], axis=-1)


@dataclass(frozen=True)
class Geometry:
    """What the loop needs of the parameters: leg length, total mass, slope frame."""

    l: float  # leg length [m]
    total_mass: float  # M [kg]
    g: float  # gravity [m/s²]
    slope: float  # γ [rad]
    has_decorator: bool

    @property
    def tangent(self) -> np.ndarray:
        """t = (cos γ, −sin γ): along the slope, forward."""
        return np.array([np.cos(self.slope), -np.sin(self.slope)])

    @property
    def normal(self) -> np.ndarray:
        """n = (sin γ, cos γ): the ground normal."""
        return np.array([np.sin(self.slope), np.cos(self.slope)])

    def hip(self, q: np.ndarray) -> np.ndarray:
        """Hip position p_A + l u(θ1), (N, 2)."""
        return q[:, 0:2] + self.l * unit(q[:, 2])

    def hip_velocity(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """J_hip q̇ = (ẋ_A, ẏ_A) + l u'(θ1) θ̇1, (N, 2)."""
        return qd[:, 0:2] + self.l * unit_derivative(q[:, 2]) * qd[:, 2:3]

    def foot_b(self, q: np.ndarray) -> np.ndarray:
        """Foot B at hip − l u(θ2), (N, 2)."""
        return self.hip(q) - self.l * unit(q[:, 3])

    def along(self, p: np.ndarray) -> np.ndarray:
        """Distance along the slope s(p) = t·p."""
        return p @ self.tangent

    def height(self, p: np.ndarray) -> np.ndarray:
        """Height above the ground h(p) = n·p."""
        return p @ self.normal


def geometry_of(task_config: dict[str, Any]) -> Geometry:
    p = task_config["params"]
    return Geometry(
        l=p["a"] + p["b"],
        total_mass=p["m_hip"] + 2 * p["m_leg"] + p["m_torso"],
        g=p["g"],
        slope=p["slope"],
        has_decorator=p["m_torso"] > 0,
    )


def observation(geo: Geometry, q: np.ndarray, qd: np.ndarray, feet: np.ndarray) -> np.ndarray:
    """The task observation (rust/task.rs `observe`, names in ``_core.OBS_NAMES``), float32.

    (θ1, θ2, θ3, θ̇1, θ̇2, θ̇3, t·v_hip, n·v_hip, h_A, h_B, on_A, on_B, slide_A, slide_B)
    """
    v_hip = geo.hip_velocity(q, qd)
    on = (feet != OFF).astype(np.float64)
    slide = np.where(feet == SLIDE_POS, 1.0, np.where(feet == SLIDE_NEG, -1.0, 0.0))
    cols = [
        q[:, 2],
        q[:, 3],
        q[:, 4],
        qd[:, 2],
        qd[:, 3],
        qd[:, 4],
        v_hip @ geo.tangent,
        v_hip @ geo.normal,
        geo.height(q[:, 0:2]),
        geo.height(geo.foot_b(q)),
        on[:, 0],
        on[:, 1],
        slide[:, 0],
        slide[:, 1],
    ]
    return np.stack(cols, axis=1).astype(np.float32)


@dataclass
class StepResult:
    """One control step of every env (the task's bookkeeping, MODEL.md §5)."""

    progress: np.ndarray  # Δs of the hip along the slope [m]
    energy_step: np.ndarray  # input energy of the step [J]
    terminated: np.ndarray  # failed this step or before
    events: list[list[dict[str, Any]]] = field(default_factory=list)


class ClosedLoop:
    """N walkers under the task's control loop, on a ``_core.Simulator``.

    `task_config` is a resolved TaskBatch config (``TaskBatch(...).config``).
    """

    def __init__(self, task_config: dict[str, Any], num_envs: int = 1, num_threads: int = 1):
        self.cfg = task_config
        self.geo = geometry_of(task_config)
        self.num_envs = int(num_envs)
        c = task_config
        method = {"integrator": c["integrator"]}
        if c["integrator"] == "dopri5":
            method.update(rtol=c["rtol"], atol=c["atol"], h_max=c["h_max"])
        else:
            method.update(rk4_h=c["rk4_h"])
        self.params = _core.Params.from_dict(dict(c["params"]))
        self.sim = _core.Simulator(
            self.params,
            num_envs=self.num_envs,
            gait=c["gait"],
            contact=c["contact"],
            friction=c["friction"],
            decorator_mount=c.get("decorator_mount", "hip"),
            num_threads=num_threads,
            fall_height=c["fall_height"],
            max_events=int(c["max_events"]),
            **method,
        )
        self.act_dim = 2 if c["actuation"] == "impulse" else 1
        self.mg = self.geo.total_mass * self.geo.g
        self._s_prev = np.zeros(self.num_envs)
        self._e_prev = np.zeros(self.num_envs)

    # --- state -----------------------------------------------------------------------------

    @property
    def q(self) -> np.ndarray:
        return np.asarray(self.sim.q)

    @property
    def qd(self) -> np.ndarray:
        return np.asarray(self.sim.qd)

    @property
    def feet(self) -> np.ndarray:
        return np.asarray(self.sim.feet)

    @property
    def t(self) -> np.ndarray:
        return np.asarray(self.sim.t)

    @property
    def failed(self) -> np.ndarray:
        return np.array([s != "ok" for s in self.sim.status])

    @property
    def status(self) -> list[str]:
        return list(self.sim.status)

    def hip_s(self) -> np.ndarray:
        return self.geo.along(self.geo.hip(self.q))

    def energy_counter(self) -> np.ndarray:
        """What the task counts as input energy: |work| of the drive and of the impulses [J]."""
        e = self.sim.energy()
        return np.asarray(e["drive_work_abs"]) + np.asarray(e["hip_work_abs"])

    def set_state(self, modes, q, qd, t: float = 0.0, decorator_target=None) -> None:
        """ζ = (mode, q, q̇) per env; the decorator drive holds `decorator_target` (default θ3)."""
        q = np.asarray(q, dtype=np.float64).reshape(self.num_envs, 5)
        qd = np.asarray(qd, dtype=np.float64).reshape(self.num_envs, 5)
        self.sim.set_state(modes, q, qd, t)
        target = q[:, 4] if decorator_target is None else np.asarray(decorator_target, float)
        self._hold_decorator(target)
        self._s_prev = self.hip_s()
        self._e_prev = self.energy_counter()

    def _hold_decorator(self, target: np.ndarray) -> None:
        """The reset's decorator drive: tracking `target` (or zero acceleration)."""
        if self.cfg["decorator_action"] == "target":
            self.sim.set_decorator_target(np.broadcast_to(target, (self.num_envs,)).copy(),
                                          self.cfg["drive_omega"])
        else:
            self.sim.set_decorator_accel(np.zeros(self.num_envs))

    def reset(self, seed: int, compass_start: np.ndarray | None = None) -> None:
        """A starting state drawn as the task draws it (rust/task.rs `reset`): uniform noise
        of amplitude reset_noise, env i from its own generator seeded (seed, i), so an
        episode does not depend on how many run beside it.

        `compass_start` is the passive gait's section state (θ_st, θ_sw, θ̇_st, θ̇_sw), needed
        for ``init = "goswami"`` (see `gait.passive_fixed_point`).
        """
        n, noise, gamma = self.num_envs, self.cfg["reset_noise"], self.geo.slope
        draws = np.array([np.random.default_rng([seed, i]).uniform(-1.0, 1.0, 3)
                          for i in range(n)])
        column = iter(draws.T)

        def sym() -> np.ndarray:
            return next(column)

        q = np.zeros((n, 5))
        qd = np.zeros((n, 5))
        if self.cfg["init"] == "goswami":
            if compass_start is None:
                raise ValueError("init 'goswami' needs `compass_start` (the passive fixed point)")
            x = np.asarray(compass_start, dtype=np.float64)
            th_st = x[0] + noise * sym()
            q[:, 2], q[:, 3] = th_st, 2 * gamma - th_st
            qd[:, 2], qd[:, 3] = x[2] + noise * sym(), x[3] + noise * sym()
            self.set_state("A", q, qd)
        else:
            alpha = self.cfg["stance_half_angle"] + noise * sym()
            q[:, 2], q[:, 3], q[:, 4] = gamma + alpha, gamma - alpha, noise * sym()
            self.set_state("DS", q, qd)

    def observe(self) -> np.ndarray:
        return observation(self.geo, self.q, self.qd, self.feet)

    # --- control ---------------------------------------------------------------------------

    def apply(self, actions: np.ndarray) -> None:
        """The action part of a task step: the hip impulse, or the decorator command."""
        a = np.nan_to_num(np.asarray(actions, dtype=np.float64).reshape(self.num_envs, -1))
        a = np.clip(a, -1.0, 1.0)
        if self.cfg["actuation"] == "impulse":
            self.sim.apply_hip_impulse(a[:, :2] * self.cfg["impulse_max"])
        elif self.cfg["decorator_action"] == "target":
            self.sim.set_decorator_target(a[:, 0] * self.cfg["theta3_max"],
                                          self.cfg["drive_omega"])
        elif self.cfg["decorator_action"] == "accel":
            self.sim.set_decorator_accel(a[:, 0] * self.cfg["accel_max"])
        else:
            raise ValueError(f"the closed loop has no decorator_action {self.cfg['decorator_action']!r} "
                             "(target, accel)")

    def step(self, actions: np.ndarray, duration: float | None = None,
             record_events: bool = True) -> StepResult:
        """Apply `actions`, flow for `duration` (default control_dt), score the step.

        The events of apply and advance are both reported (``Simulator.events`` keeps only
        those of its last call).
        """
        self.apply(actions)
        impulse = self.cfg["actuation"] == "impulse"
        before = self.sim.events() if record_events and impulse else None
        if duration is None and self.cfg.get("decision") == "touchdown":
            # Decide at each touchdown, as the task does: one step of the gait per step.
            self.sim.advance(self.cfg["max_stride_time"], until="touchdown")
        else:
            self.sim.advance(self.cfg["control_dt"] if duration is None else duration)
        events = []
        if record_events:
            after = self.sim.events()
            events = [list(a) for a in after]
            if before is not None:
                events = [list(b) + e for b, e in zip(before, events)]
        return self._score(events)

    def advance(self, duration: float, record_events: bool = True) -> StepResult:
        """Flow without a new action (the held decorator command stays)."""
        self.sim.advance(duration)
        events = self.sim.events() if record_events else []
        return self._score([list(e) for e in events])

    def _score(self, events) -> StepResult:
        s, e = self.hip_s(), self.energy_counter()
        out = StepResult(progress=s - self._s_prev, energy_step=e - self._e_prev,
                         terminated=self.failed, events=events)
        self._s_prev, self._e_prev = s, e
        return out


def section_mode(feet: np.ndarray) -> str | None:
    """The ``set_state`` mode of a contact state, None if a foot slides (not settable)."""
    feet = np.asarray(feet)
    if np.any(feet >= SLIDE_POS):
        return None
    return SUPPORT_MODE.get((bool(feet[0] == STICK), bool(feet[1] == STICK)))


#: ``set_state``'s name of each contact code (per foot).
CONTACT_NAME = {OFF: "off", STICK: "stick", SLIDE_POS: "slide+", SLIDE_NEG: "slide-"}


def settable_mode(feet: np.ndarray) -> str:
    """The ``set_state`` mode of any contact state: "A", "B", "DS" when no foot slides, else
    per foot, e.g. "slide+,stick"."""
    return section_mode(feet) or ",".join(CONTACT_NAME[int(c)] for c in np.asarray(feet))


def feet_of_mode(mode: str) -> np.ndarray:
    """The contact codes (A, B) of a ``set_state`` mode (inverse of `settable_mode`)."""
    if mode in ("A", "B", "DS"):
        return np.array({"A": (1, 0), "B": (0, 1), "DS": (1, 1)}[mode], dtype=np.uint8)
    code = {v: k for k, v in CONTACT_NAME.items()}
    return np.array([code[name] for name in mode.split(",")], dtype=np.uint8)


def state_from_stance(geo: Geometry, mode: str, angles: np.ndarray, rates: np.ndarray,
                      theta3: float = 0.0, theta3_d: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """Extended (q, q̇) with the stance foot at the origin: angles (θ1, θ2), rates (θ̇1, θ̇2).

    Stance A (or DS): p_A = 0. Stance B: p_B = 0, so p_A = l u(θ2) − l u(θ1) and
    ṗ_A = l u'(θ2) θ̇2 − l u'(θ1) θ̇1.
    """
    th1, th2 = angles
    th1d, th2d = rates
    q = np.array([0.0, 0.0, th1, th2, theta3])
    qd = np.array([0.0, 0.0, th1d, th2d, theta3_d])
    if mode == "B":
        l = geo.l
        q[0:2] = l * (unit(th2) - unit(th1))
        qd[0:2] = l * (unit_derivative(th2) * th2d - unit_derivative(th1) * th1d)
    return q, qd


@dataclass
class Trajectory:
    """One closed-loop episode sampled at the decision instants k = 0..K (K steps taken).

    Entry k of `t`, `q`, `qd`, `feet` is the state at the start of step k; `actions[k]`,
    `events[k]`, `progress[k]`, `energy_step[k]` belong to step k. A failed episode ends with
    the step that failed (`status` names the failure).
    """

    config: dict[str, Any]
    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    feet: np.ndarray
    actions: np.ndarray
    events: list[list[dict[str, Any]]]
    progress: np.ndarray
    energy_step: np.ndarray
    status: str = "ok"
    #: (K,) whether decision k began a cycle of the policy (policies with a ``cycle_start``
    #: flag, e.g. the stepper's), else None
    cycle_start: np.ndarray | None = None

    @property
    def steps(self) -> int:
        return len(self.actions)

    @property
    def failed(self) -> bool:
        return self.status != "ok"

    @property
    def duration(self) -> float:
        return float(self.t[-1] - self.t[0])

    @property
    def distance(self) -> float:
        """Hip progress along the slope [m]."""
        return float(np.sum(self.progress))

    @property
    def energy(self) -> float:
        """Input energy: |work| of drive and impulses [J]."""
        return float(np.sum(self.energy_step))

    @property
    def speed(self) -> float:
        return self.distance / self.duration if self.duration > 0 else 0.0

    def cost_of_transport(self) -> float:
        """E / (M g d) (inf when the walker did not advance)."""
        geo = geometry_of(self.config)
        d = self.distance
        return self.energy / (geo.total_mass * geo.g * d) if d > 1e-9 else float("inf")

    def touchdowns(self, foot: str = "any") -> list[dict[str, Any]]:
        return [e for step in self.events for e in step
                if e["type"] == "touchdown" and (foot == "any" or e["foot"] == foot)]


def rollout(task_config: dict[str, Any], policy, n_episodes: int, n_steps: int, seed: int,
            compass_start: np.ndarray | None = None, num_threads: int = 1) -> list[Trajectory]:
    """`n_episodes` episodes of at most `n_steps` decisions of `policy`, batched in one loop.

    Starting states are drawn like the task's (`ClosedLoop.reset`) from ``seed``.
    """
    loop = ClosedLoop(task_config, n_episodes, num_threads)
    loop.reset(seed, compass_start)
    n = n_episodes
    t, q, qd, feet = [loop.t], [loop.q], [loop.qd], [loop.feet]
    actions, events, progress, energy, starts = [], [], [], [], []
    alive = np.ones(n, dtype=bool)
    last = np.full(n, n_steps, dtype=np.int64)  # steps taken per env
    for k in range(n_steps):
        a = np.asarray(policy(loop.observe(), k), dtype=np.float64).reshape(n, -1)
        if hasattr(policy, "cycle_start"):
            starts.append(np.array(policy.cycle_start, bool))
        res = loop.step(a)
        actions.append(a)
        events.append(res.events)
        progress.append(res.progress)
        energy.append(res.energy_step)
        t.append(loop.t)
        q.append(loop.q)
        qd.append(loop.qd)
        feet.append(loop.feet)
        newly = alive & res.terminated
        last[newly] = k + 1
        alive &= ~res.terminated
        if not alive.any():
            break
    status = loop.status
    out = []
    for i in range(n):
        m = int(min(last[i], len(actions)))
        out.append(Trajectory(
            config=task_config,
            t=np.array([x[i] for x in t[: m + 1]]),
            q=np.array([x[i] for x in q[: m + 1]]),
            qd=np.array([x[i] for x in qd[: m + 1]]),
            feet=np.array([x[i] for x in feet[: m + 1]]),
            actions=np.array([x[i] for x in actions[:m]]).reshape(m, -1),
            events=[x[i] for x in events[:m]],
            progress=np.array([x[i] for x in progress[:m]]),
            energy_step=np.array([x[i] for x in energy[:m]]),
            status=status[i],
            cycle_start=np.array([x[i] for x in starts[:m]], bool) if starts else None,
        ))
    return out
