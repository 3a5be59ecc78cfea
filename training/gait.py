"""The cyclic-gait detector: Poincaré section, period-k detection, return-map stability.

A gait is *cyclic* when the hybrid state ζ = (x, x_d) sampled at a Poincaré section repeats:
x_{j+k} = x_j for some period k ≤ 4. Two sections:

- ``touchdown``: right after each touchdown of a chosen foot ("A", "B" or "any"). With
  ``relabel`` the coordinates are (θ_stance, θ_swing, θ̇_stance, θ̇_swing): the compass gait's
  step-to-step map (MODEL.md §6), under which the Goswami gait has period 1.
- ``decision``: at every decision instant of the controller (the stroboscopic map of the
  fixed-rate closed loop). A gait that slides instead of stepping (the hip-impulse stepladder,
  MODEL.md §7) has no touchdowns; this section still sees it.
- ``cycle``: at the decision instants where a cycle controller (the decorator stepper,
  `training.policies.DecoratorStepper`, and policies on it) begins a cycle, as its
  ``cycle_start`` flag records. A controller restarted there starts its cycle afresh, so
  the return map is the cycle map, one crossing per cycle of the ladder.

The exact post-touchdown state is not on the control grid; it is obtained by replaying the
episode's actions open-loop on a fresh simulator and ending an ``advance`` on each event
time (as ``rust/poincare.rs`` does), so the sample is the state ≲1e-9 s after the impact.

Coordinates are translation-free (a foot on the ground at the origin) and use only the free
coordinates of the contact state, so that every section state can be restarted with
``Simulator.set_state`` (per foot "off" / "stick" / "slide±") and perturbed:

- both feet sticking: the equal-leg arch is rigid (q̇_f = 0, θ2 = 2γ − θ1): θ1 (and the
  decorator's θ3, θ̇3);
- single support, stance foot sticking: (θ1, θ2, θ̇1, θ̇2) (+ θ3, θ̇3);
- both feet on the ground, one or both sliding: the arch keeps θ2 = 2γ − θ1 and θ̇2 = −θ̇1,
  and ṡ_B − ṡ_A = 2 l cos(θ1 − γ) θ̇1 (ṡ_k: foot k's speed along the slope). With one foot
  sticking the arch has one degree of freedom, (θ1, [θ3,] θ̇1[, θ̇3]); with both sliding
  (θ1, [θ3,] ṡ_A, θ̇1[, θ̇3]);
- one foot on the ground, sliding: (θ1, θ2, [θ3,] v_k, θ̇1, θ̇2[, θ̇3]), v_k = ṡ_k of that foot.

The mode key names the contact state ("DS", "A", "B", "SS" when relabelled, or
"feet:<codes>" with a sliding foot), so a perturbed copy that ends in another contact state
is reported, not compared.

Stability: the return map P (k section crossings with the policy fixed) is differentiated by
central finite differences, each perturbed copy restarted with ``set_state``; the gait is
stable when every eigenvalue of ∂P/∂x has modulus < 1. The clock of a fixed-rate controller
is held at its nominal phase (the time from the section to the next decision), which is the
exact linearization when the gait's period is a multiple of the control period and an
approximation otherwise (written in the report's note). A cycle controller switches its phases
at control instants and its cycle holds many touchdowns, so its cycle map is piecewise smooth:
a perturbed copy that switches a phase in another control period than the nominal, or whose
events differ (another bounce, an event in another period), crossed onto another piece, and
the differences are taken again with a step ten times smaller (down to 1e-8), as the note says.

Walking (MODEL.md §9, `stepladder_env.analysis.walking`): every report also measures each
foot's net, air and ground advance over a window of the episode (`walking_of`): the last
period when the state repeats (a touchdown section with relabelled feet and an odd period
takes two periods, so that both feet swing), otherwise the episode after its first
``SETTLING_SHARE``. Its cycles are the section's crossings in the window: decisions for the
decision section, touchdowns for a touchdown section, so "per cycle" is per decision or per
step whether or not the gait repeats.
"""

from __future__ import annotations

import argparse
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from stepladder_env.analysis.walking import WalkingMeasure, measure_walking
from training.closed_loop import (
    OFF,
    SLIDE_POS,
    STICK,
    ClosedLoop,
    Geometry,
    Trajectory,
    feet_of_mode,
    geometry_of,
    section_mode,
    settable_mode,
    state_from_stance,
    unit_derivative,
)

#: Event times: a sampled touchdown must be within this of the recorded time [s].
EVENT_MATCH = 1e-6
#: Extra nudges (1e-9 s each) allowed to cross an event that lands just past an advance.
MAX_NUDGES = 50


@dataclass(frozen=True)
class Section:
    """Where the hybrid state is sampled."""

    kind: str = "touchdown"  # "touchdown" | "decision" | "cycle"
    foot: str = "any"  # touchdown of "A", "B" or "any"
    relabel: bool = True  # touchdown coordinates as (stance, swing)

    def __post_init__(self):
        if self.kind not in ("touchdown", "decision", "cycle"):
            raise ValueError("section kind must be 'touchdown', 'decision' or 'cycle', got "
                             f"{self.kind!r}")
        if self.foot not in ("A", "B", "any"):
            raise ValueError(f"section foot must be 'A', 'B' or 'any', got {self.foot!r}")

    def describe(self) -> str:
        if self.kind == "decision":
            return "decision instants"
        if self.kind == "cycle":
            return "cycle starts"
        return f"touchdown of {self.foot}" + (" (stance/swing)" if self.relabel else "")

    def is_hit(self, event: dict[str, Any]) -> bool:
        """Whether `event` is a crossing of this (touchdown) section."""
        return event["type"] == "touchdown" and (self.foot == "any" or event["foot"] == self.foot)

    def hits(self, events: list[dict[str, Any]]) -> list[float]:
        """Times of the section's events among `events`."""
        return [e["t"] for e in events if self.is_hit(e)]


@dataclass
class SectionState:
    """A sampled hybrid state and what restarting the closed loop from it needs."""

    t: float
    feet: np.ndarray  # contact codes (2,)
    q: np.ndarray  # (5,)
    qd: np.ndarray  # (5,)
    hip_s: float  # hip position along the slope [m]
    next_decision: int  # index of the next decision of the controller
    phase: float  # time from the sample to that decision [s] (0 at decision instants)
    held: np.ndarray | None  # action in force until then (None at decision instants)
    #: A cycle controller's phase switches and the events on the way here, by control period
    #: (which smooth piece of a piecewise-smooth return map); None elsewhere.
    schedule: tuple[tuple[Any, ...], ...] | None = None


# --- coordinates ---------------------------------------------------------------------------


def section_coordinates(geo: Geometry, feet, q, qd, relabel: bool) -> tuple[str, np.ndarray]:
    """(mode key, translation-free free coordinates) of a state; see the module docstring."""
    q, qd = np.asarray(q, float), np.asarray(qd, float)
    dec_q, dec_v = ([q[4]], [qd[4]]) if geo.has_decorator else ([], [])
    mode = section_mode(feet)
    if mode is None:
        feet = np.asarray(feet)
        key = "feet:" + "".join(str(int(c)) for c in feet)
        speed = foot_speeds(geo, q, qd)
        if feet[0] != OFF and feet[1] != OFF:
            v = [speed[0]] if feet[0] >= SLIDE_POS and feet[1] >= SLIDE_POS else []
            return key, np.array([q[2], *dec_q, *v, qd[2], *dec_v])
        k = 0 if feet[0] != OFF else 1
        return key, np.array([q[2], q[3], *dec_q, speed[k], qd[2], qd[3], *dec_v])
    if mode == "DS":
        return "DS", np.array([q[2], *dec_q, *dec_v])
    if relabel:
        st, sw = (2, 3) if mode == "A" else (3, 2)
        return "SS", np.array([q[st], q[sw], qd[st], qd[sw], *dec_q, *dec_v])
    return mode, np.array([q[2], q[3], qd[2], qd[3], *dec_q, *dec_v])


def foot_speeds(geo: Geometry, q: np.ndarray, qd: np.ndarray) -> tuple[float, float]:
    """(ṡ_A, ṡ_B): the feet's velocities along the slope [m/s]."""
    v_a = qd[0:2]
    v_b = geo.hip_velocity(q[None], qd[None])[0] - geo.l * unit_derivative(q[3]) * qd[3]
    t = geo.tangent
    return float(v_a @ t), float(v_b @ t)


def feet_of_key(key: str) -> np.ndarray:
    """The contact codes of a sliding state's mode key "feet:<codes>"."""
    return np.array([int(c) for c in key.removeprefix("feet:")], dtype=np.uint8)


def coordinates_to_state(geo: Geometry, key: str, x: np.ndarray, stance: str | None
                         ) -> tuple[str, np.ndarray, np.ndarray]:
    """Inverse of `section_coordinates`: (``set_state`` mode, q, q̇)."""
    x = np.asarray(x, float)
    dec = 1 if geo.has_decorator else 0
    if key == "DS":
        th1 = x[0]
        th3, th3d = (x[1], x[2]) if dec else (0.0, 0.0)
        q = np.array([0.0, 0.0, th1, 2 * geo.slope - th1, th3])
        return "DS", q, np.array([0.0, 0.0, 0.0, 0.0, th3d])
    if key.startswith("feet:"):
        feet = feet_of_key(key)
        if feet[0] != OFF and feet[1] != OFF:  # the arch on the ground, sliding
            th1, rest = x[0], list(x[1:])
            th3 = rest.pop(0) if dec else 0.0
            both_slide = feet[0] >= SLIDE_POS and feet[1] >= SLIDE_POS
            v_a = rest.pop(0) if both_slide else 0.0
            th1d = rest.pop(0)
            th3d = rest.pop(0) if dec else 0.0
            if feet[1] == STICK:  # ṡ_B − ṡ_A = 2 l cos(θ1 − γ) θ̇1 with ṡ_B = 0
                v_a = -2 * geo.l * np.cos(th1 - geo.slope) * th1d
            q = np.array([0.0, 0.0, th1, 2 * geo.slope - th1, th3])
            qd = np.array([*(v_a * geo.tangent), th1d, -th1d, th3d])
            return settable_mode(feet), q, qd
        th1, th2, rest = x[0], x[1], list(x[2:])
        th3 = rest.pop(0) if dec else 0.0
        v, th1d, th2d = rest.pop(0), rest.pop(0), rest.pop(0)
        th3d = rest.pop(0) if dec else 0.0
        k = "A" if feet[0] != OFF else "B"
        q, qd = state_from_stance(geo, k, (th1, th2), (th1d, th2d), th3, th3d)
        qd[0:2] += v * geo.tangent  # the stance foot slides at ṡ = v; foot A's velocity moves with it
        return settable_mode(feet), q, qd
    th3, th3d = (x[4], x[5]) if dec else (0.0, 0.0)
    if key == "SS" and stance == "B":
        angles, rates = (x[1], x[0]), (x[3], x[2])
    else:
        angles, rates = (x[0], x[1]), (x[2], x[3])
    mode = stance if key == "SS" else key
    q, qd = state_from_stance(geo, mode, angles, rates, th3, th3d)
    return mode, q, qd


# --- replay and return map -----------------------------------------------------------------


def _restart(loop: ClosedLoop, s: SectionState, mode: str | None = None, q=None, qd=None):
    """Puts the single-env `loop` at section state `s` (or at (mode, q, q̇) with s's clock)."""
    if mode is None:
        mode = settable_mode(s.feet)
        q, qd = s.q, s.qd
    loop.set_state(mode, np.asarray(q)[None], np.asarray(qd)[None], s.t)
    if s.held is not None and loop.cfg["actuation"] == "decorator":
        loop.apply(np.asarray(s.held)[None])  # the decorator command in force


def _advance_onto(loop: ClosedLoop, t_hit: float) -> bool:
    """Advances to the event at `t_hit` and just past it; True if the event was crossed."""
    dt = t_hit - float(loop.t[0])
    if dt > 0:
        loop.sim.advance(dt)
        if any(abs(e["t"] - t_hit) < EVENT_MATCH and e["type"] == "touchdown"
               for e in loop.sim.events()[0]):
            return True
    for _ in range(MAX_NUDGES):
        loop.sim.advance(1e-9)
        if any(e["type"] == "touchdown" for e in loop.sim.events()[0]):
            return True
    return False


def _sample(loop: ClosedLoop, next_decision: int, t_decision: float, held) -> SectionState:
    t = float(loop.t[0])
    return SectionState(t=t, feet=loop.feet[0].copy(), q=loop.q[0].copy(), qd=loop.qd[0].copy(),
                        hip_s=float(loop.hip_s()[0]), next_decision=next_decision,
                        phase=max(t_decision - t, 0.0),
                        held=None if held is None else np.asarray(held, float).copy())


def replay_sections(loop: ClosedLoop, start: SectionState, actions: np.ndarray,
                    hit_times: list[list[float]], policy=None) -> tuple[list[SectionState], bool]:
    """Replays from `start`, stopping exactly on each section event.

    Segment 0 is the rest of the control step in force at `start` (``start.phase`` long,
    empty at a decision instant); segment j ≥ 1 is decision ``start.next_decision + j − 1``
    with ``actions[j − 1]`` — or, given `policy`, with the policy's action on the replayed
    state: the closed loop, which stays on the recorded orbit where the open loop would
    amplify the tiny changes that stopping on an event makes (MODEL.md §7: the open-loop
    impulse gait is unstable). ``hit_times[j]`` are the event times to stop on in segment j.
    Returns the samples and whether every event was found again.
    """
    _restart(loop, start)
    dt = loop.cfg["control_dt"]
    samples, exact = [], True
    t_seg_end = start.t + start.phase
    held = start.held
    for j in range(len(actions) + 1):
        if j > 0:
            t_seg_end = float(loop.t[0]) + dt
            held = actions[j - 1] if policy is None else \
                np.asarray(policy(loop.observe(), start.next_decision + j - 1), float)[0]
            loop.apply(np.asarray(held)[None])
        for t_hit in hit_times[j] if j < len(hit_times) else []:
            exact &= _advance_onto(loop, t_hit)
            samples.append(_sample(loop, start.next_decision + j, t_seg_end, held))
        rest = t_seg_end - float(loop.t[0])
        if rest > 0:
            loop.sim.advance(rest)
        if loop.failed[0]:
            break
    return samples, exact


def return_map(config: dict[str, Any], policy, start: SectionState, section: Section,
               count: int, max_steps: int = 400, loop: ClosedLoop | None = None,
               start_state: tuple[str, np.ndarray, np.ndarray] | None = None
               ) -> SectionState | None:
    """The closed loop from `start` (or from `start_state` with start's clock) to its
    `count`-th section crossing; None when it fails first or never gets there."""
    loop = loop or ClosedLoop(config, 1)
    mode, q, qd = start_state if start_state is not None else (None, None, None)
    # Pass 1: run the policy, record its actions and the crossing times.
    _restart(loop, start, mode, q, qd)
    actions: list[np.ndarray] = []
    if section.kind == "decision":
        if start.phase > 0:
            raise ValueError("a decision section starts at a decision instant")
        for j in range(count):
            a = np.asarray(policy(loop.observe(), start.next_decision + j), float)
            loop.step(a, record_events=False)
            if loop.failed[0]:
                return None
        return _sample(loop, start.next_decision + count, float(loop.t[0]), None)
    if section.kind == "cycle":
        return _next_cycle_start(loop, policy, start, count, max_steps)
    hits: list[list[float]] = []
    found = 0
    if start.phase > 0:
        loop.advance(start.phase)
        hits.append(section.hits(loop.sim.events()[0]))
    else:
        hits.append([])
    found += len(hits[0])
    j = 0
    while found < count and j < max_steps and not loop.failed[0]:
        a = np.asarray(policy(loop.observe(), start.next_decision + j), float).reshape(1, -1)
        res = loop.step(a)
        actions.append(a[0])
        hits.append(section.hits(res.events[0]))
        found += len(hits[-1])
        j += 1
    if found < count or (loop.failed[0] and found < count):
        return None
    # Keep only the crossings up to the count-th; pass 2 lands exactly on it.
    kept, n = [], 0
    for h in hits:
        take = h[: max(count - n, 0)]
        kept.append(take)
        n += len(take)
    last_seg = max(i for i, h in enumerate(kept) if h)
    start_for_replay = start
    if start_state is not None:
        start_for_replay = SectionState(start.t, start.feet, q, qd, 0.0, start.next_decision,
                                        start.phase, start.held)
        # _restart with the perturbed state: feet from its mode.
        start_for_replay.feet = feet_of_mode(mode)
    samples, _ = replay_sections(loop, start_for_replay, np.array(actions[:last_seg]),
                                 [[h[-1]] if i == last_seg else [] for i, h in enumerate(kept)])
    return samples[-1] if samples else None


#: Decisions allowed per cycle of a cycle controller before its return map gives up.
MAX_CYCLE_DECISIONS = 1000


def _next_cycle_start(loop: ClosedLoop, policy, start: SectionState, count: int,
                      max_steps: int) -> SectionState | None:
    """The `count`-th cycle start after `start` (a cycle start: the policy is called with
    decision index 0, which begins its cycle afresh), the loop already restarted there."""
    found, schedule, last = 0, [], None
    for j in range(max(max_steps, count * MAX_CYCLE_DECISIONS)):
        a = np.asarray(policy(loop.observe(), j), float).reshape(1, -1)
        phase = int(policy.phase[0]) if hasattr(policy, "phase") else None
        if phase != last:
            schedule.append((j, phase))
            last = phase
        if j > 0 and policy.cycle_start[0]:
            found += 1
            if found == count:
                out = _sample(loop, start.next_decision + j, float(loop.t[0]), None)
                out.schedule = tuple(schedule)
                return out
        res = loop.step(a)
        schedule.extend((j, e["type"], e.get("foot")) for e in res.events[0])
        if loop.failed[0]:
            return None
    return None


#: The reason `return_map_jacobian` gives when a perturbed copy crosses a control-period
#: switch of the return map (then a smaller step is tried).
SWITCH = "control-period switch"
#: Steps the Jacobian is retried with, down from the configured one, at a switch.
MIN_EPS = 1e-8


@dataclass
class Stability:
    multipliers: list[complex]
    jacobian: np.ndarray
    fixed_point_residual: float  # ‖P(x*) − x*‖∞ at the nominal state
    stable: bool


def return_map_jacobian(config: dict[str, Any], policy, start: SectionState, section: Section,
                        count: int, eps: float = 1e-5) -> tuple[Stability | None, str]:
    """Eigenvalues of ∂P/∂x at `start` (central differences, policy fixed)."""
    geo = geometry_of(config)
    key, x0 = section_coordinates(geo, start.feet, start.q, start.qd, section.relabel)
    stance = section_mode(start.feet)
    loop = ClosedLoop(config, 1)
    nominal = return_map(config, policy, start, section, count, loop=loop)
    if nominal is None:
        return None, "the nominal return map failed"
    k1, p0 = section_coordinates(geo, nominal.feet, nominal.q, nominal.qd, section.relabel)
    if k1 != key:
        return None, f"the return map changes the mode ({key} → {k1})"
    d = len(x0)
    jac = np.zeros((d, d))
    for i in range(d):
        cols = []
        for sign in (1.0, -1.0):
            x = x0.copy()
            x[i] += sign * eps
            state = coordinates_to_state(geo, key, x, stance)
            if not geo.has_decorator:  # an inert θ3 (m_torso = 0) the policy may still observe
                state[1][4], state[2][4] = start.q[4], start.qd[4]
            end = return_map(config, policy, start, section, count, loop=loop, start_state=state)
            if end is None:
                return None, f"a perturbed copy failed (coordinate {i}, eps {eps:g})"
            if section.kind == "cycle" and end.schedule != nominal.schedule:
                # A sampled controller's map is piecewise smooth: this copy switched a phase, or
                # had an event, in another control period (or another event): another smooth
                # piece, with no derivative across.
                return None, (f"{SWITCH}: a perturbed copy switches phases or has events in "
                              f"other control periods (coordinate {i}, eps {eps:g})")
            k2, p = section_coordinates(geo, end.feet, end.q, end.qd, section.relabel)
            if k2 != key:
                return None, f"a perturbed copy changed the mode ({key} → {k2})"
            cols.append(p)
        jac[:, i] = (cols[0] - cols[1]) / (2 * eps)
    mult = np.linalg.eigvals(jac)
    order = np.argsort(-np.abs(mult))
    mult = [complex(m) for m in mult[order]]
    return Stability(mult, jac, float(np.max(np.abs(p0 - x0))),
                     bool(np.max(np.abs(mult)) < 1.0)), ""


# --- period detection ----------------------------------------------------------------------


@dataclass
class PeriodDetection:
    period: int | None
    residuals: dict[int, float]  # k → max ‖x_{j+k} − x_j‖∞ over the tail (inf: modes differ)
    compared: dict[int, int]  # k → number of comparisons behind the residual


def detect_period(keys: list[str], coords: list[np.ndarray], k_max: int = 4,
                  tol: float = 1e-3) -> PeriodDetection:
    """Smallest k ≤ k_max with x_{j+k} = x_j (within `tol`, ∞-norm) over the tail.

    The tail is the last max(k, 3) comparisons x_{j+k} vs x_j, j ending at n − 1 − k, so a
    period-k claim rests on at least three repetitions. Samples in different modes never
    match. A k that passes `tol` is passed over for a multiple of it that repeats ten times
    more exactly (a period-4 orbit whose halves differ by 1e-3 is period 4, not 2).
    """
    n = len(coords)
    residuals: dict[int, float] = {}
    compared: dict[int, int] = {}
    for k in range(1, k_max + 1):
        m = max(k, 3)
        if n < k + m:
            continue
        r = 0.0
        for j in range(n - k - m, n - k):
            a, b = coords[j], coords[j + k]
            if keys[j] != keys[j + k] or a.shape != b.shape:
                r = float("inf")
                break
            r = max(r, float(np.max(np.abs(b - a))))
        residuals[k], compared[k] = r, m
    period = next((k for k in sorted(residuals) if residuals[k] <= tol
                   and not _multiple_fits_better(k, residuals)), None)
    return PeriodDetection(period, residuals, compared)


#: A multiple m·k of a candidate period k is preferred when it repeats this much better.
MULTIPLE_FACTOR = 10.0
#: Residuals below this are equal (rounding of the integration and of the policy's f32 input).
RESIDUAL_FLOOR = 1e-8


def _multiple_fits_better(k: int, residuals: dict[int, float]) -> bool:
    """True when some multiple of k repeats ≥ MULTIPLE_FACTOR times more exactly: the orbit
    is really of that longer period (two near-identical halves pass a loose `tol` at k)."""
    r = max(residuals[k], RESIDUAL_FLOOR)
    return any(max(residuals[m], RESIDUAL_FLOOR) * MULTIPLE_FACTOR < r
               for m in residuals if m > k and m % k == 0)


# --- the report ----------------------------------------------------------------------------


@dataclass
class GaitReport:
    found: bool
    section: str
    n_samples: int
    period: int | None = None
    residuals: dict[int, float] = field(default_factory=dict)
    stride_length: float = float("nan")  # hip progress per period [m]
    stride_time: float = float("nan")  # [s]
    step_length: float = float("nan")  # hip progress per section crossing [m]
    speed: float = float("nan")  # [m/s]
    multipliers: list[complex] | None = None
    max_multiplier: float | None = None
    stable: bool | None = None
    fixed_point_residual: float | None = None
    walking: WalkingMeasure | None = None  # MODEL.md §9 over `walking_window`
    walking_window: str = ""  # which part of the episode, e.g. "last period (2 decisions)"
    note: str = ""

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["residuals"] = {str(k): v for k, v in self.residuals.items()}
        w = self.walking
        d["walking"] = w if w is None or isinstance(w, dict) else w.to_dict()
        if self.multipliers is not None:
            d["multipliers"] = [[m.real, m.imag] for m in self.multipliers]
        return d

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> GaitReport:
        """The report `to_dict` wrote (its §9 measure kept as the dict it was written as)."""
        d = dict(d)
        d["residuals"] = {int(k): v for k, v in d.get("residuals", {}).items()}
        if d.get("multipliers") is not None:
            d["multipliers"] = [complex(re, im) for re, im in d["multipliers"]]
        return cls(**d)

    def summary(self) -> str:
        if not self.found:
            return f"no cyclic gait ({self.note or 'no period ≤ 4'})"
        st = ("stable" if self.stable else "unstable") if self.stable is not None else \
            "stability n/a"
        mm = f", max |λ| = {self.max_multiplier:.3f}" if self.max_multiplier is not None else ""
        return (f"period {self.period} at {self.section}: stride {self.stride_length:.4f} m in "
                f"{self.stride_time:.4f} s ({self.speed:.3f} m/s), residual "
                f"{self.residuals[self.period]:.2e}, {st}{mm}")


def default_section(config: dict[str, Any], traj: Trajectory, k_max: int = 4) -> Section:
    """Compass gait: touchdowns of either foot, relabelled (the step-to-step map of MODEL.md
    §6), when the episode has enough of them to show a period ≤ k_max. Otherwise, and for
    the stepladder, the decision instants: its hip-impulse gait slides as much as it steps
    (MODEL.md §7), and at the decision instants the fixed-rate closed loop is an autonomous
    map, so its return map is exact. A cycle controller's episode: its cycle starts.
    """
    if traj.cycle_start is not None:
        return Section("cycle", "any", relabel=False)
    if config["gait"] == "compass" and len(traj.touchdowns()) >= 2 * k_max + 4:
        return Section("touchdown", "any", relabel=True)
    return Section("decision", "any", relabel=False)


def sample_section(config: dict[str, Any], traj: Trajectory, section: Section, policy=None
                   ) -> tuple[list[SectionState], bool]:
    """The trajectory's section states (exact post-event states for touchdowns, replayed in
    closed loop with `policy`, or open-loop from the recorded actions without it)."""
    if section.kind in ("decision", "cycle"):
        geo = geometry_of(config)
        out = []
        for k in _section_decisions(traj, section):
            hip_s = float(geo.along(geo.hip(traj.q[k][None]))[0])
            out.append(SectionState(float(traj.t[k]), traj.feet[k], traj.q[k], traj.qd[k],
                                    hip_s, k, 0.0, None))
        return out, True
    start = SectionState(float(traj.t[0]), traj.feet[0], traj.q[0], traj.qd[0], 0.0, 0, 0.0,
                         None)
    hits = [[]] + [section.hits(ev) for ev in traj.events]
    return replay_sections(ClosedLoop(config, 1), start, traj.actions, hits, policy)


def _section_decisions(traj: Trajectory, section: Section) -> list[int]:
    """The decision indices of a decision or cycle section's crossings."""
    if section.kind == "decision":
        return list(range(len(traj.t)))
    if traj.cycle_start is None:
        raise ValueError("a cycle section needs a trajectory of a cycle controller (cycle_start)")
    return [int(k) for k in np.flatnonzero(traj.cycle_start)]


def analyze_gait(config: dict[str, Any], traj: Trajectory, policy, section: Section | None = None,
                 k_max: int = 4, tol: float = 1e-3, min_speed: float = 5e-3,
                 eps: float = 1e-5, stability: bool = True) -> GaitReport:
    """Detect a cyclic gait in `traj` (a rollout of `policy`) and its stability."""
    section = section or default_section(config, traj, k_max)
    samples, exact = sample_section(config, traj, section, policy)
    geo = geometry_of(config)
    keyed = [section_coordinates(geo, s.feet, s.q, s.qd, section.relabel) for s in samples]
    keys, coords = [k for k, _ in keyed], [c for _, c in keyed]
    det = detect_period(keys, coords, k_max, tol)
    rep = GaitReport(found=False, section=section.describe(), n_samples=len(samples),
                     period=det.period, residuals=det.residuals)
    notes = [] if exact else ["some events were not found again on replay"]
    if traj.failed:
        notes.append(f"episode ended in '{traj.status}' after {traj.steps} steps")
    if det.period is not None:
        p, m = det.period, det.compared[det.period]
        n = len(samples)
        js = range(n - p - m, n - p)
        rep.stride_length = float(np.mean([samples[j + p].hip_s - samples[j].hip_s for j in js]))
        rep.stride_time = float(np.mean([samples[j + p].t - samples[j].t for j in js]))
        rep.step_length = rep.stride_length / p
        rep.speed = rep.stride_length / rep.stride_time if rep.stride_time > 0 else float("nan")
        if not rep.speed >= min_speed:
            notes.append(f"periodic but {rep.speed:.2e} m/s < {min_speed:g} m/s "
                         "(standing, not walking)")
        elif not traj.failed:
            rep.found = True
    elif n_ok := len(samples):
        best = min(det.residuals.values()) if det.residuals else float("nan")
        notes.append(f"no period ≤ {k_max} within {tol:g} ({n_ok} samples, best residual "
                     f"{best:.2e})")
    periodic = det.period is not None and not traj.failed
    try:
        rep.walking, rep.walking_window = walking_of(
            config, traj, section, det.period if periodic else None, len(samples))
    except ValueError as err:  # events that contradict each other: report, do not crash
        notes.append(f"walking not measured: {err}")
    if rep.found and stability:
        nominal = samples[len(samples) - 1 - rep.period]
        stab, why = return_map_jacobian(config, policy, nominal, section, rep.period, eps)
        while stab is None and why.startswith(SWITCH) and eps / 10 >= MIN_EPS:
            notes.append(f"at step {eps:g} {why[len(SWITCH) + 2:]}: step {eps / 10:g}")
            eps /= 10
            stab, why = return_map_jacobian(config, policy, nominal, section, rep.period, eps)
        if stab is None:
            notes.append(f"stability not computed: {why}")
        else:
            rep.multipliers = stab.multipliers
            rep.max_multiplier = float(max(abs(m) for m in stab.multipliers))
            rep.stable = stab.stable
            rep.fixed_point_residual = stab.fixed_point_residual
            # The return map carries the integrator's and event location's noise (~1e-8 per
            # period): the same differences at 10 eps show how far the multipliers trust it.
            check, why_check = return_map_jacobian(config, policy, nominal, section, rep.period,
                                                   10 * eps)
            if check is None and why_check.startswith(SWITCH):
                notes.append(f"max |λ| {rep.max_multiplier:.3f} at step {eps:g}; at {10 * eps:g} "
                             f"the map is not smooth ({SWITCH})")
            if check is not None:
                other = max(abs(m) for m in check.multipliers)
                notes.append(f"max |λ| {rep.max_multiplier:.3f} at step {eps:g}, {other:.3f} at "
                             f"{10 * eps:g}")
                if (other < 1.0) != rep.stable:
                    notes.append("stability undecided: the two steps disagree")
            dt = config["control_dt"]
            if (section.kind == "touchdown" and np.any(np.abs(traj.actions) > 0)
                    and abs(rep.stride_time / dt - round(rep.stride_time / dt)) > 1e-6):
                notes.append("control clock held at its nominal phase (period not a multiple "
                             "of control_dt): the multipliers are approximate")
    rep.note = "; ".join(notes)
    return rep


# --- walking, foot by foot (MODEL.md §9) ---------------------------------------------------

#: Share of an episode left out as its settling part when no period is found [–].
SETTLING_SHARE = 0.25


def feet_along(geo: Geometry, q: np.ndarray) -> tuple[float, float]:
    """(s_A, s_B): the feet's positions along the slope [m] at configuration q (5,)."""
    q = np.asarray(q, float)[None]
    return float(geo.along(q[:, 0:2])[0]), float(geo.along(geo.foot_b(q))[0])


def walking_of(config: dict[str, Any], traj: Trajectory, section: Section,
               period: int | None = None, n_samples: int | None = None
               ) -> tuple[WalkingMeasure, str]:
    """The §9 measure of `traj` and a description of its window (module docstring).

    `period`: the detected period in section crossings (None: not periodic); `n_samples`:
    how many section samples the detector took (sample j ≥ 1 is the j-th recorded crossing;
    the period window is the last `period` of them, as the detector compared).
    """
    geo = geometry_of(config)
    if period is not None:
        crossings = period
        if section.kind == "touchdown" and section.relabel and section.foot == "any" \
                and period % 2:
            crossings = 2 * period  # relabelling swaps the feet: the stride is two periods
        window = _period_window(geo, traj, section, crossings, n_samples)
        if window is not None:
            return window
    k_end = traj.steps
    k0 = int(SETTLING_SHARE * k_end)
    events = [e for step in traj.events[k0:k_end] for e in step]
    if section.kind == "decision":
        cycles, unit = k_end - k0, "decision"
    elif section.kind == "cycle":
        cycles, unit = sum(k0 <= k < k_end for k in _section_decisions(traj, section)), "cycle"
    else:
        cycles, unit = sum(section.is_hit(e) for e in events), "touchdown"
    m = measure_walking(events, feet_along(geo, traj.q[k0]), feet_along(geo, traj.q[k_end]),
                        cycles, airborne_start=tuple(traj.feet[k0] == OFF))
    return m, f"decisions {k0}–{k_end} ({_count(cycles, unit)})"


def _count(n: int, noun: str) -> str:
    return f"{n} {noun}" + ("" if n == 1 else "s")


def _period_window(geo: Geometry, traj: Trajectory, section: Section, crossings: int,
                   n_samples: int | None) -> tuple[WalkingMeasure, str] | None:
    """The last `crossings` section crossings of `traj` as a periodic window (None: the
    episode is too short for them)."""
    if section.kind in ("decision", "cycle"):
        ks = _section_decisions(traj, section) if section.kind == "cycle" else None
        if ks is not None:
            last = len(ks) - 1 if n_samples is None else min(n_samples, len(ks)) - 1
            if last - crossings < 0:
                return None
            k0, k_end = ks[last - crossings], ks[last]
        else:
            k_end = traj.steps
            k0 = k_end - crossings
            if k0 < 0:
                return None
        events = [e for step in traj.events[k0:k_end] for e in step]
        m = measure_walking(events, feet_along(geo, traj.q[k0]), feet_along(geo, traj.q[k_end]),
                            crossings, airborne_start=tuple(traj.feet[k0] == OFF), periodic=True)
        return m, f"last period ({_count(crossings, section.kind)} {k0}–{k_end})"
    flat = [e for step in traj.events for e in step]
    hits = [i for i, e in enumerate(flat) if section.is_hit(e)]
    last = (len(hits) if n_samples is None else min(n_samples - 1, len(hits))) - 1
    first = last - crossings  # −1: the window starts at the episode's start
    if last < 0 or first < -1:
        return None
    if first == -1:
        i0, start = 0, feet_along(geo, traj.q[0])
        airborne = tuple(traj.feet[0] == OFF)
    else:
        e0 = flat[hits[first]]
        i0, start = hits[first] + 1, tuple(e0["feet_s"])
        airborne = tuple(s == "off" for s in e0["feet_after"])
    end_event = flat[hits[last]]
    m = measure_walking(flat[i0:hits[last] + 1], start, tuple(end_event["feet_s"]), crossings,
                        airborne_start=airborne, periodic=True)
    t0 = flat[hits[first]]["t"] if first >= 0 else float(traj.t[0])
    return m, f"last period ({_count(crossings, 'touchdown')}, t {t0:.3f}–{end_event['t']:.3f} s)"


# --- the passive compass gait --------------------------------------------------------------


@dataclass
class FixedPoint:
    x: np.ndarray  # (θ_st, θ_sw, θ̇_st, θ̇_sw) right after a touchdown, stance at the origin
    step_time: float  # [s]
    multipliers: list[complex]
    residual: float
    iterations: int


def passive_fixed_point(config: dict[str, Any], guess=(-0.2187, 0.3234, 1.0918, 0.3772),
                        tol: float = 1e-11, eps: float = 1e-6, max_iter: int = 30
                        ) -> FixedPoint | None:
    """The passive compass gait: Newton on P(x) − x = 0 of the step-to-step map (zero action).

    `config` is a resolved task config (its gait must be 'compass'). The guess is Goswami's
    published point in our convention (MODEL.md §6). Returns None if Newton fails.
    """
    from training.policies import ZeroPolicy

    if config["gait"] != "compass":
        raise ValueError("passive_fixed_point needs gait 'compass'")
    geo = geometry_of(config)
    policy = ZeroPolicy(2 if config["actuation"] == "impulse" else 1)
    section = Section("touchdown", "any", relabel=True)
    loop = ClosedLoop(config, 1)
    origin = SectionState(0.0, np.array([1, 0], np.uint8), np.zeros(5), np.zeros(5), 0.0, 0,
                          config["control_dt"], np.zeros(policy.act_dim))

    def step_map(x):
        state = coordinates_to_state(geo, "SS", x, "A")
        end = return_map(config, policy, origin, section, 1, loop=loop, start_state=state)
        if end is None:
            return None, None
        key, y = section_coordinates(geo, end.feet, end.q, end.qd, True)
        return (y if key == "SS" else None), end.t

    x = np.asarray(guess, float)
    if geo.has_decorator:
        x = np.concatenate([x, [0.0, 0.0]])
    for it in range(max_iter):
        fx, t_step = step_map(x)
        if fx is None:
            return None
        r = fx - x
        jac = np.zeros((len(x), len(x)))
        for i in range(len(x)):
            e = np.zeros(len(x))
            e[i] = eps
            fp, _ = step_map(x + e)
            fm, _ = step_map(x - e)
            if fp is None or fm is None:
                return None
            jac[:, i] = (fp - fm) / (2 * eps)
        if np.max(np.abs(r)) < tol:
            mult = np.linalg.eigvals(jac)
            mult = [complex(m) for m in mult[np.argsort(-np.abs(mult))]]
            return FixedPoint(x, float(t_step), mult, float(np.max(np.abs(r))), it)
        x = x + np.linalg.solve(jac - np.eye(len(x)), -r)
    return None


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(
        prog="python -m training.gait",
        description="The passive compass gait of a preset: fixed point, step time and "
                    "multipliers of the step-to-step map (the detector's own check).")
    parser.add_argument("--preset", default="goswami")
    args = parser.parse_args(argv)
    from stepladder_env import _core

    cfg = _core.TaskBatch({"preset": args.preset, "gait": "compass", "init": "stand"}, 1).config
    fp = passive_fixed_point(cfg)
    if fp is None:
        print("no passive fixed point found")
        return
    print("x* =", np.array2string(fp.x, precision=6))
    print(f"step time {fp.step_time:.5f} s, residual {fp.residual:.1e}, {fp.iterations} iterations")
    print("multipliers:", ", ".join(f"{m.real:+.4f}{m.imag:+.4f}i (|λ| {abs(m):.4f})"
                                    for m in fp.multipliers))


if __name__ == "__main__":
    main()
