"""What counts as walking (MODEL.md §9): each foot's advance split into air and ground.

A window of a motion is given by its events (the dicts of ``Simulator.events()`` or of the
task's ``info["events"]``, in time order) and the feet's positions along the slope,
s = t·p [m], at its start and end. For each foot k ∈ (A, B):

- net advance d_k = s_k(end) − s_k(start) [m];
- air advance a_k = Σ over the foot's swings of (touchdown position − lift-off position) [m].
  A swing that began before the window (the foot is in the air at the start) counts from
  s_k(start); one still going at the end counts up to s_k(end). So a_k is the part of d_k
  made in the air inside the window;
- ground advance g_k = d_k − a_k [m]: what the foot made while on the ground, i.e. sliding
  (a sticking foot does not move).

Each is also given per cycle (divided by the window's number of cycles: periods, steps or
decisions, whatever the caller counts; a per-cycle threshold needs the caller's cycle).

The label, thresholds as the constants below:

- ``"walks"``: both feet advance, d_k ≥ MIN_ADVANCE per cycle, and a_k ≥ AIR_SHARE · d_k
  for both;
- ``"skates"``: g_k > GROUND_SHARE · d_k for either foot that advances (d_k ≥ MIN_ADVANCE
  per cycle). §9 writes d_k > 0; the same 1 mm per cycle as for "advance" keeps a foot that
  stays put (d_k of a few µm, all of it "ground") from calling a motion skating;
- ``"stands"``: neither foot moves by MIN_ADVANCE per cycle, |d_k| < MIN_ADVANCE per cycle
  for both (not in §9, which would call this "mixed"; standing still is worth its own name
  in a results table, and a walker that slides backwards is not standing);
- ``"short"``: fewer than MIN_CYCLES cycles and the window is not whole periods of a
  periodic gait (§9 asks for ≥ 10 cycles, or one period): too little to judge;
- ``"mixed"``: anything else.

``"walks"`` and ``"skates"`` exclude each other: a_k ≥ 0.9 d_k leaves g_k ≤ 0.1 d_k.

The phase sequence lists the contact changes in order, read from each event's
``feet_before`` → ``feet_after`` whatever the event's ``type`` (an impact can lift the other
foot; a hip impulse can lift one foot and start the other sliding):

=================  ================================================
token              contact change of foot X
=================  ================================================
``"impulse"``      a ``hip_impulse`` event (before its contact changes)
``"touchdown X"``  off → on (stick or slide); landing sliding adds ``"slide X"``
``"slide X"``      stick → slide, or a slide reversing its direction
``"stick X"``      slide → stick
``"liftoff X"``    on → off
=================  ================================================

Within one event the order is impulse, touchdowns, slides and sticks, lift-offs: the impact
(or the impulse) causes the lift-off, so the compass gait reads "touchdown B", "liftoff A".

The paper's five-phase cycle (`is_five_phase`): one period whose tokens are, read cyclically,
[impulse,] liftoff X, touchdown X, liftoff Y, touchdown Y with {X, Y} = {A, B}, the impulse
present or absent (the decorator has none), nothing else: no slide, no stick, no second
impulse. A window of n periods must be that pattern n times.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import asdict, dataclass
from typing import Any

#: Least net advance per cycle of each foot that counts as moving [m].
MIN_ADVANCE = 1e-3
#: "walks": each foot's air advance is at least this share of its net advance [–].
AIR_SHARE = 0.9
#: "skates": some foot's ground advance is more than this share of its net advance [–].
GROUND_SHARE = 0.5
#: Fewest cycles of a window that is not whole periods (MODEL.md §9) [–].
MIN_CYCLES = 10

FEET = ("A", "B")
OFF = "off"
STICK = "stick"
#: Contact state names of ``feet_before`` / ``feet_after``.
CONTACT_STATES = (OFF, STICK, "slide+", "slide-")

WALKS, SKATES, MIXED, STANDS, SHORT = "walks", "skates", "mixed", "stands", "short"
LABELS = (WALKS, SKATES, MIXED, STANDS, SHORT)
IMPULSE = "impulse"


@dataclass(frozen=True)
class WalkingMeasure:
    """The §9 measure of one window; tuples are per foot (A, B), lengths in metres."""

    cycles: float  # cycles in the window (the caller's: periods, steps or decisions)
    net: tuple[float, float]  # d_k [m]
    air: tuple[float, float]  # a_k [m]
    swings: tuple[int, int]  # swings of each foot in the window (clipped ones included)
    label: str  # one of LABELS
    phases: tuple[str, ...]  # the window's contact changes (see the module docstring)
    five_phase: bool  # the window is whole periods of the paper's five-phase cycle
    periodic: bool  # the caller says the window is whole periods of a periodic gait

    @property
    def ground(self) -> tuple[float, float]:
        """g_k = d_k − a_k [m]."""
        return (self.net[0] - self.air[0], self.net[1] - self.air[1])

    def _per_cycle(self, x: tuple[float, float]) -> tuple[float, float]:
        if self.cycles <= 0:
            return (math.nan, math.nan)
        return (x[0] / self.cycles, x[1] / self.cycles)

    @property
    def net_per_cycle(self) -> tuple[float, float]:
        """d_k per cycle [m] (nan without cycles)."""
        return self._per_cycle(self.net)

    @property
    def air_per_cycle(self) -> tuple[float, float]:
        """a_k per cycle [m]."""
        return self._per_cycle(self.air)

    @property
    def ground_per_cycle(self) -> tuple[float, float]:
        """g_k per cycle [m]."""
        return self._per_cycle(self.ground)

    @property
    def air_share(self) -> tuple[float, float]:
        """a_k / d_k [–] (nan for a foot that did not advance)."""
        a, d = self.air, self.net
        return (a[0] / d[0] if d[0] > 0 else math.nan, a[1] / d[1] if d[1] > 0 else math.nan)

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["net"], d["air"], d["swings"] = list(self.net), list(self.air), list(self.swings)
        d["phases"] = list(self.phases)
        d.update(ground=list(self.ground), net_per_cycle=list(self.net_per_cycle),
                 air_per_cycle=list(self.air_per_cycle),
                 ground_per_cycle=list(self.ground_per_cycle), air_share=list(self.air_share))
        return d

    def summary(self) -> str:
        def mm(x):
            return "/".join(f"{1e3 * v:.2f}" for v in x)

        return (f"{self.label}: net {mm(self.net_per_cycle)}, air {mm(self.air_per_cycle)}, "
                f"ground {mm(self.ground_per_cycle)} mm/cycle (A/B) over {self.cycles:g} cycles"
                + ("; five-phase cycle" if self.five_phase else ""))


def _on(state: str) -> bool:
    if state not in CONTACT_STATES:
        raise ValueError(f"unknown contact state {state!r} (expected one of {CONTACT_STATES})")
    return state != OFF


def event_tokens(event: dict[str, Any]) -> list[str]:
    """The phase tokens of one event (module docstring), from its contact states."""
    out = [IMPULSE] if event["type"] == "hip_impulse" else []
    touch, slides, lifts = [], [], []
    for foot, before, after in zip(FEET, event["feet_before"], event["feet_after"]):
        on_before, on_after = _on(before), _on(after)
        if not on_before and on_after:
            touch.append(f"touchdown {foot}")
            if after != STICK:
                touch.append(f"slide {foot}")
        elif on_before and not on_after:
            lifts.append(f"liftoff {foot}")
        elif on_before and before != after:
            slides.append(f"stick {foot}" if after == STICK else f"slide {foot}")
    return out + touch + slides + lifts


def phase_tokens(events: Iterable[dict[str, Any]]) -> list[str]:
    """The phase sequence of a window: `event_tokens` of each event, in order."""
    return [tok for e in events for tok in event_tokens(e)]


def _five_phase_patterns() -> list[list[str]]:
    out = []
    for x, y in (FEET, FEET[::-1]):
        steps = [f"liftoff {x}", f"touchdown {x}", f"liftoff {y}", f"touchdown {y}"]
        out += [steps, [IMPULSE, *steps]]
    return out


def is_five_phase(tokens: Sequence[str]) -> bool:
    """True when `tokens`, read cyclically, are n ≥ 1 repetitions of the paper's cycle:
    [impulse,] liftoff X, touchdown X, liftoff Y, touchdown Y, {X, Y} = {A, B}."""
    n = len(tokens)
    for pattern in _five_phase_patterns():
        m = len(pattern)
        if n == 0 or n % m:
            continue
        target = pattern * (n // m)
        if any(list(tokens[r:]) + list(tokens[:r]) == target for r in range(m)):
            return True
    return False


def classify(net: Sequence[float], air: Sequence[float], cycles: float,
             periodic: bool = False) -> str:
    """The §9 label of per-foot net and air advance [m] over `cycles` cycles."""
    if cycles <= 0 or (not periodic and cycles < MIN_CYCLES):
        return SHORT
    per_cycle = [d / cycles for d in net]
    if all(abs(d) < MIN_ADVANCE for d in per_cycle):
        return STANDS
    if (all(d >= MIN_ADVANCE for d in per_cycle)
            and all(a >= AIR_SHARE * d for a, d in zip(air, net))):
        return WALKS
    if any(d / cycles >= MIN_ADVANCE and d - a > GROUND_SHARE * d for a, d in zip(air, net)):
        return SKATES
    return MIXED


def measure_walking(events: Iterable[dict[str, Any]], feet_s_start: Sequence[float],
                    feet_s_end: Sequence[float], cycles: float,
                    airborne_start: Sequence[bool] | None = None,
                    periodic: bool = False) -> WalkingMeasure:
    """The §9 measure of a window.

    events: the window's events in time order (each with ``feet_before``, ``feet_after``,
        ``feet_s``, ``type``, ``t``); only contact changes and hip impulses matter.
    feet_s_start, feet_s_end: (s_A, s_B) along the slope at the window's start and end [m].
    cycles: the window's number of cycles (per-cycle values and the MIN_ADVANCE threshold
        refer to it).
    airborne_start: whether each foot is in the air at the start; default: from the first
        event's ``feet_before`` (contacts change only at events), both on the ground for a
        window without events.
    periodic: the window is whole periods of a periodic gait (then fewer than MIN_CYCLES
        cycles still get a label, and `five_phase` is tested).

    Raises ValueError when an event's ``feet_before`` contradicts the contact states so far.
    """
    events = list(events)
    if airborne_start is None:
        airborne_start = ([not _on(s) for s in events[0]["feet_before"]] if events
                          else [False, False])
    start = [float(x) for x in feet_s_start]
    end = [float(x) for x in feet_s_end]
    # Lift-off position of each foot's swing in progress (None: the foot is on the ground).
    lifted: list[float | None] = [start[k] if airborne_start[k] else None for k in range(2)]
    air = [0.0, 0.0]
    swings = [int(bool(airborne_start[k])) for k in range(2)]
    for e in events:
        for k, (before, after) in enumerate(zip(e["feet_before"], e["feet_after"])):
            on_before, on_after = _on(before), _on(after)
            if on_before != (lifted[k] is None):
                raise ValueError(
                    f"event {e['type']!r} at t = {e['t']:.9g} s: foot {FEET[k]} is "
                    f"{'on the ground' if lifted[k] is None else 'in the air'} so far, "
                    f"but the event has it '{before}' before")
            s = float(e["feet_s"][k])
            if on_before and not on_after:
                lifted[k] = s
                swings[k] += 1
            elif not on_before and on_after:
                s_lift = lifted[k]
                assert s_lift is not None  # the consistency check above
                air[k] += s - s_lift
                lifted[k] = None
    for k in range(2):
        s_lift = lifted[k]
        if s_lift is not None:  # a swing going on at the end: clipped there
            air[k] += end[k] - s_lift
    net = (end[0] - start[0], end[1] - start[1])
    tokens = tuple(phase_tokens(events))
    return WalkingMeasure(
        cycles=cycles, net=net, air=(air[0], air[1]), swings=(swings[0], swings[1]),
        label=classify(net, air, cycles, periodic), phases=tokens,
        five_phase=periodic and is_five_phase(tokens), periodic=periodic)
