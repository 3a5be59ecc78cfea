"""A decorator controller that walks the ladder: six phases, switched by the feet's contacts.

With the decorator standing on the front section (``decorator_mount="leg_b"``, MODEL.md §8)
a finite-state machine on the contact state steps both feet in the air (MODEL.md §9). Each
control step it commands a decorator target angle, tracked by the critically damped drive of
`StepladderDecorator-v1` (θ̈3 = ω²(θ3* − θ3) − 2ωθ̇3); the phase advances on contact events:

====  ==========  ==================================  ======================
 k    phase       target                              leaves when
====  ==========  ==================================  ======================
 0    lift B      ``targets[0]``                      B is off the ground
 1    swing B     ``targets[1]``                      B is on the ground
 2    settle B    ``targets[2]``                      ``settle[0]`` s passed
 3    lift A      ``targets[3]``                      A is off the ground
 4    swing A     ``targets[4]``                      A is on the ground
 5    settle A    ``targets[5]``                      ``settle[1]`` s passed
====  ==========  ==================================  ======================

(a lift phase that does not lift its foot within ``lift_timeout`` s passes to the other
foot's lift). One *cycle* is one pass 0 → 5. The built-in controller (CMA-ES from random
starts, then refined) walks by MODEL.md §9 — both feet advance, each ≥ 90 % of it in the air —
but its cycles are not all alike (their time varies by tens of per cent, and a foot may still
be moving when a cycle starts), so it is not a period-one gait and no return-map Floquet
multipliers are claimed for it: `report` gives the spread instead.

    python -m stepladder_env.analysis.stepper --search --out docs/results/decorator_stepper.json
    python -m stepladder_env.analysis.stepper --gait docs/results/decorator_stepper.json --out g.json

The simulation is the task's: the same drive, control period and contact model, so the
controller runs unchanged on ``gymnasium.make("StepladderDecorator-v1", theta3_max=...)``
through :class:`training.policies.DecoratorStepper`. ``StepladderStepper-v0`` runs the same
phases in the Rust core, one cycle per env step, the agent correcting the cycle's targets
(TaskBatch ``decision="cycle"``, rust/task.rs `StepperConfig`; a test checks the two agree).
"""

from __future__ import annotations

import argparse
import json
import math
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from stepladder_env import Params, Simulator
from stepladder_env.analysis.decorator_gait import feet_along
from stepladder_env.analysis.walking import measure_walking

PHASES = ("lift B", "swing B", "settle B", "lift A", "swing A", "settle A")


@dataclass(frozen=True)
class Stepper:
    """The controller's parameters (angles [rad], times [s])."""

    targets: tuple[float, float, float, float, float, float]
    settle: tuple[float, float]
    lift_timeout: float = 1.5
    #: A settle phase also waits until both feet stick (the frame at rest): every cycle then
    #: starts from a rest state, (θ1, θ3, θ̇3), and the cycle map is a map of those.
    rest: bool = False
    #: Cycle-to-cycle feedback (a rest-gated stepper's cycle map is, in effect, the map of the
    #: opening θ1 at rest): each cycle's lift-B target is targets[0] + gain·(θ1 − reference),
    #: with θ1 at the cycle's start [rad/rad, rad]. gain 0: none.
    gain: float = 0.0
    reference: float = 0.0
    max_correction: float = 1.0  # |gain·(θ1 − reference)| is clipped to this [rad]

    def to_dict(self) -> dict[str, Any]:
        return {"targets": list(self.targets), "settle": list(self.settle), "lift_timeout": self.lift_timeout,
                "rest": self.rest, "gain": self.gain, "reference": self.reference,
                "max_correction": self.max_correction}

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> Stepper:
        return cls(tuple(d["targets"]), tuple(d["settle"]), d["lift_timeout"],  # type: ignore[arg-type]
                   d.get("rest", False), d.get("gain", 0.0), d.get("reference", 0.0),
                   d.get("max_correction", 1.0))

    def lift_target(self, theta1: np.ndarray) -> np.ndarray:
        """The lift-B target of cycles starting at openings θ1 (N,) [rad]."""
        du = self.gain * (np.asarray(theta1, float) - self.reference)
        return self.targets[0] + np.clip(du, -self.max_correction, self.max_correction)


@dataclass(frozen=True)
class Setup:
    """The walker and the loop it runs in (the defaults are `StepladderDecorator-v1`'s)."""

    preset: str = "stepladder"
    params: dict[str, float] = field(default_factory=dict)  # overrides of the preset
    mount: str = "leg_b"
    stance: float = 0.35  # standing half-opening α at the start [rad]
    control_dt: float = 0.02  # [s]
    drive_omega: float = 15.0  # [rad/s]

    def walker(self) -> Params:
        return Params.preset(self.preset).replace(**self.params)


def next_phases(phase: np.ndarray, t_in: np.ndarray, off_a: np.ndarray, off_b: np.ndarray,
                settle: np.ndarray, lift_timeout: np.ndarray, at_rest: np.ndarray | None = None
                ) -> np.ndarray:
    """The phases after a control period (the table of the module doc), given the time spent
    in the current ones and which feet are off the ground; `settle`: (N, 2) [s]. `at_rest`:
    where given, a settle phase also waits for it (both feet sticking; `Stepper.rest`)."""
    done = np.ones(len(phase), bool) if at_rest is None else np.asarray(at_rest, bool)
    nxt = phase.copy()
    nxt[(phase == 0) & off_b] = 1
    nxt[(phase == 1) & ~off_b] = 2
    nxt[(phase == 2) & (t_in >= settle[:, 0] - 1e-9) & done] = 3
    nxt[(phase == 3) & off_a] = 4
    nxt[(phase == 4) & ~off_a] = 5
    nxt[(phase == 5) & (t_in >= settle[:, 1] - 1e-9) & done] = 0
    nxt[(phase == 0) & (t_in > lift_timeout)] = 3
    nxt[(phase == 3) & (t_in > lift_timeout)] = 0
    return nxt


@dataclass
class Run:
    """One closed-loop run of each of N walkers."""

    status: list[str]
    t_end: np.ndarray  # (N,) [s]
    events: list[list[dict[str, Any]]]
    # per walker, per cycle start (phase 5 → 0): time, feet (s_A, s_B), q, qd
    cycle_t: list[list[float]]
    cycle_feet: list[list[np.ndarray]]
    cycle_q: list[list[np.ndarray]]
    cycle_qd: list[list[np.ndarray]]
    cycle_energy: list[list[float]]  # the drive's energy so far, ∫|Q3 (θ̇3 − θ̇k)| dt + |impacts'| [J]
    # (steps, N): the drive's target during each control period and θ3 at its end
    commands: np.ndarray | None = None
    theta3: np.ndarray | None = None


def run(setup: Setup, steppers: list[Stepper], seconds: float, start: dict[str, np.ndarray] | None = None
        ) -> Run:
    """Runs N controllers (one Simulator, lock-step control periods) for `seconds`.

    start: ``{"q": (N, 5), "qd": (N, 5)}`` of a standing state (both feet sticking) where a
    cycle begins; default: standing at rest at ``setup.stance``, decorator upright."""
    n = len(steppers)
    p = setup.walker()
    sim = Simulator(p, num_envs=n, decorator_mount=setup.mount, max_events=200)
    if start is None:
        q = np.zeros((n, 5))
        q[:, 2], q[:, 3] = setup.stance + p.slope, -setup.stance + p.slope
        qd = np.zeros((n, 5))
    else:
        q, qd = np.asarray(start["q"], float), np.asarray(start["qd"], float)
    sim.set_state(["DS"] * n, q=q, qd=qd)
    targets = np.array([s.targets for s in steppers])

    def lift_targets(theta1: np.ndarray) -> np.ndarray:
        return np.array([s.lift_target(th) for s, th in zip(steppers, theta1)])

    targets[:, 0] = lift_targets(q[:, 2])
    settle = np.array([s.settle for s in steppers])
    timeout = np.array([s.lift_timeout for s in steppers])
    gated = np.array([s.rest for s in steppers])
    phase = np.zeros(n, int)
    t_in = np.zeros(n)
    out = Run(status=["ok"] * n, t_end=np.full(n, seconds), events=[[] for _ in range(n)],
              cycle_t=[[0.0] for _ in range(n)], cycle_feet=[[f] for f in feet_along(q, p.l, p.slope)],
              cycle_q=[[q[i].copy()] for i in range(n)], cycle_qd=[[qd[i].copy()] for i in range(n)],
              cycle_energy=[[0.0] for _ in range(n)])
    rows = np.arange(n)
    commands, theta3 = [], []
    for _ in range(round(seconds / setup.control_dt)):
        commands.append(targets[rows, phase])
        sim.set_decorator_target(commands[-1], omega=setup.drive_omega)
        sim.advance(setup.control_dt)
        theta3.append(sim.q[:, 4])
        t_in += setup.control_dt
        feet = sim.feet
        rest = ~gated | ((feet[:, 0] == 1) & (feet[:, 1] == 1))
        nxt = next_phases(phase, t_in, feet[:, 0] == 0, feet[:, 1] == 0, settle, timeout, rest)
        t_in[nxt != phase] = 0.0
        wrapped = (phase == 5) & (nxt == 0)
        phase = nxt
        status = sim.status
        evs = sim.events()
        q, qd, t = sim.q, sim.qd, sim.t
        if wrapped.any():  # the cycle-to-cycle feedback on the lift-B target
            targets[wrapped, 0] = lift_targets(q[:, 2])[wrapped]
        s = feet_along(q, p.l, p.slope)
        energy = sim.energy()["drive_work_abs"] if wrapped.any() else None
        for i in range(n):
            if out.status[i] != "ok":
                continue
            out.events[i].extend(evs[i])
            if status[i] != "ok":
                out.status[i], out.t_end[i] = status[i], float(t[i])
            elif wrapped[i]:
                out.cycle_t[i].append(float(t[i]))
                out.cycle_feet[i].append(s[i])
                out.cycle_q[i].append(q[i].copy())
                out.cycle_qd[i].append(qd[i].copy())
                out.cycle_energy[i].append(float(energy[i]))
        if not any(st == "ok" for st in out.status):
            break
    out.commands, out.theta3 = np.array(commands), np.array(theta3)
    return out


@dataclass
class Gait:
    """The §9 measure and the speed of one walker's run over its cycles after `settle` cycles."""

    status: str
    cycles: int
    period: float  # mean cycle time [s]
    speed: float  # mean advance of the feet per second [m/s]
    walking: dict[str, Any] | None
    period_spread: float = math.nan  # std / mean of the cycle times [–]
    advance_spread: float = math.nan  # std of the feet's advance per cycle [m]
    t_end: float = math.nan  # when the run ended [s]


def measure(r: Run, i: int, settle_cycles: int = 3) -> Gait:
    """Walker i's gait over its cycles after the first `settle_cycles` (≥ 10 to be judged)."""
    ct = r.cycle_t[i]
    n = len(ct) - 1 - settle_cycles
    if n < 1:
        return Gait(r.status[i], max(len(ct) - 1, 0), math.nan, math.nan, None, t_end=float(r.t_end[i]))
    t0, t1 = ct[settle_cycles], ct[-1]
    window = [e for e in r.events[i] if t0 <= e["t"] <= t1]
    m = measure_walking(window, r.cycle_feet[i][settle_cycles], r.cycle_feet[i][-1], n)
    dt = np.diff(ct[settle_cycles:])
    adv = np.diff(np.array(r.cycle_feet[i][settle_cycles:]), axis=0)
    return Gait(r.status[i], n, (t1 - t0) / n, float(np.mean(m.net)) / (t1 - t0), m.to_dict(),
                float(dt.std() / dt.mean()), float(adv.std(0).sum()), float(r.t_end[i]))


def score(g: Gait, seconds: float) -> float:
    """What the search maximizes: air advance minus 3× ground advance and 3× the feet's
    difference, per second, minus the spread of the cycle (its time relative to the mean,
    and the feet's advance per cycle [m], both ×0.5: a gait repeats); a run that fails scores
    below every survivor."""
    if g.status != "ok" or g.walking is None:
        return -2.0 + g.t_end / seconds
    d, a = np.array(g.walking["net"]), np.array(g.walking["air"])
    span = g.period * g.cycles
    spread = 0.5 * (g.period_spread + g.advance_spread) if g.cycles > 1 else 1.0
    return float((np.clip(a, 0, None).sum() - 3 * np.abs(d - a).sum() - 3 * abs(d[0] - d[1])) / span - spread)


def search(setup: Setup, x0: Stepper, seconds: float = 24.0, sigma: float = 0.1, generations: int = 120,
           popsize: int = 24, seed: int = 0, rest: bool | None = None,
           stances: tuple[float, ...] | None = None, gain: tuple[float, float] | None = None
           ) -> tuple[Stepper, Gait, dict[str, Any]]:
    """CMA-ES (``cma``) from `x0` over the six targets (±1.5 rad) and two settle times
    (0–1 s); one Simulator per generation. `rest`: search rest-gated controllers. `stances`:
    score each candidate from every one of these standing openings, by its worst run (a
    controller that walks from all of them). `gain`: also search the cycle feedback's gain in
    this range (reference: `x0.reference`)."""
    import cma

    lo = np.array([-1.5] * 6 + [0.0, 0.0] + ([gain[0]] if gain else []))
    hi = np.array([1.5] * 6 + [1.0, 1.0] + ([gain[1]] if gain else []))
    starts = stances or (setup.stance,)
    p = setup.walker()

    def stepper(u: np.ndarray) -> Stepper:
        x = lo + u * (hi - lo)
        return Stepper(tuple(float(v) for v in x[:6]), (float(x[6]), float(x[7])),  # type: ignore[arg-type]
                       x0.lift_timeout, x0.rest if rest is None else rest,
                       float(x[8]) if gain else x0.gain, x0.reference, x0.max_correction)

    x_start = np.r_[x0.targets, x0.settle, [x0.gain] if gain else []]
    es = cma.CMAEvolutionStrategy(np.clip((x_start - lo) / (hi - lo), 0, 1), sigma, {
        "bounds": [0, 1], "popsize": popsize, "seed": seed + 1, "verbose": -9, "maxiter": generations,
        "tolflatfitness": 20})
    best: tuple[float, Stepper, Gait] | None = None
    evals, t0 = 0, time.perf_counter()
    m = len(starts)
    q = np.zeros((m, 5))
    q[:, 2], q[:, 3] = np.array(starts) + p.slope, -np.array(starts) + p.slope
    while not es.stop():
        U = np.array(es.ask())
        cands = [stepper(u) for u in U]
        n = len(cands)
        r = run(setup, [c for c in cands for _ in range(m)], seconds,
                start={"q": np.tile(q, (n, 1)), "qd": np.zeros((n * m, 5))})
        gaits = [measure(r, i) for i in range(n * m)]
        runs = [[score(gaits[i * m + j], seconds) for j in range(m)] for i in range(n)]
        scores = [min(sc) for sc in runs]
        evals += n
        es.tell(list(U), [-s for s in scores])
        i = int(np.argmax(scores))
        if best is None or scores[i] > best[0]:
            worst = int(np.argmin(runs[i]))
            best = (scores[i], cands[i], gaits[i * m + worst])
    assert best is not None
    wall = time.perf_counter() - t0
    return best[1], best[2], {"evaluations": evals, "seconds": wall, "evaluations_per_second": evals / wall}


def report(setup: Setup, stepper: Stepper, seconds: float = 80.0, settle_cycles: int = 3,
           stances: tuple[float, ...] = (0.33, 0.35, 0.37)) -> dict[str, Any]:
    """The gait record: setup, controller, and what a run of `seconds` does after
    `settle_cycles` cycles: the §9 measure, speed, cost of transport, the cycle's time and
    advance (mean, spread), the phase sequence of the last cycle; and the same measure from
    other standing openings (`stances`), one Simulator for all."""
    starts = [setup.stance, *[a for a in stances if a != setup.stance]]
    p = setup.walker()
    q = np.zeros((len(starts), 5))
    q[:, 2], q[:, 3] = np.array(starts) + p.slope, -np.array(starts) + p.slope
    r = run(setup, [stepper] * len(starts), seconds, start={"q": q, "qd": np.zeros_like(q)})
    rows = []
    for i, alpha in enumerate(starts):
        g = measure(r, i, settle_cycles)
        row: dict[str, Any] = {"stance": alpha, "status": g.status, "cycles": g.cycles}
        if g.walking is not None:
            ct, feet = r.cycle_t[i][settle_cycles:], np.array(r.cycle_feet[i][settle_cycles:])
            energy = r.cycle_energy[i][-1] - r.cycle_energy[i][settle_cycles]
            d = float(np.mean(g.walking["net"]))
            adv = np.diff(feet, axis=0)
            last = [e for e in r.events[i] if ct[-2] <= e["t"] <= ct[-1]]
            row.update(label=g.walking["label"], net_per_cycle=g.walking["net_per_cycle"],
                       air_per_cycle=g.walking["air_per_cycle"], air_share=g.walking["air_share"],
                       speed=g.speed, cycle_time=g.period, cycle_time_spread=g.period_spread,
                       advance_spread_per_cycle=adv.std(0).tolist(), energy=energy,
                       cost_of_transport=energy / (p.total_mass * p.g * d) if d > 0 else math.inf,
                       last_cycle_phases=list(measure_walking(last, feet[-2], feet[-1], 1).phases))
        rows.append(row)
    return {"setup": asdict(setup), "params": p.to_dict(), "decorator_mount": setup.mount,
            "contact": "coulomb", "gait": "stepladder", "controller": stepper.to_dict(),
            "seconds": seconds, "settle_cycles": settle_cycles, "runs": rows}


DEFAULT = Stepper(targets=(0.39527, 0.3364, 0.23913, 0.13945, 0.03544, 0.17091), settle=(0.99788, 0.67353))
#: A rest-gated controller (CMA-ES from DEFAULT with ``rest=True``, seed 2): every cycle starts
#: at rest, its cycle map has a period-one fixed point (stepladder_env.analysis.periodic_gait).
PERIODIC = Stepper(targets=(0.09666, 0.48419, 0.58185, 0.14339, 0.14076, 0.19777), settle=(0.77486, 0.63683),
                   rest=True)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--gait", help="a gait record (JSON) to replay; default: the built-in controller")
    parser.add_argument("--search", action="store_true", help="refine the controller by CMA-ES first")
    parser.add_argument("--seconds", type=float, default=80.0)
    parser.add_argument("--out", default="decorator_stepper.json")
    args = parser.parse_args(argv)
    out = Path(args.out)
    if not out.parent.is_dir():
        parser.error(f"--out: folder {out.parent} does not exist")
    setup, stepper = Setup(), DEFAULT
    if args.gait:
        rec = json.loads(Path(args.gait).read_text())
        setup = Setup(**rec["setup"])
        stepper = Stepper.from_dict(rec["controller"])
    if args.search:
        stepper, _, stats = search(setup, stepper)
        print(f"search: {stats['evaluations']} runs, {stats['evaluations_per_second']:.1f} runs/s")
    rec = report(setup, stepper, args.seconds)
    for row in rec["runs"]:
        if "label" in row:
            print(f"stance {row['stance']:.2f} rad: {row['label']} over {row['cycles']} cycles, "
                  f"{1e3 * np.mean(row['net_per_cycle']):.0f} mm per cycle, air share "
                  f"{row['air_share'][0]:.0%}/{row['air_share'][1]:.0%}, {row['speed']:.3f} m/s, "
                  f"CoT {row['cost_of_transport']:.2f}, cycle {row['cycle_time']:.2f} s "
                  f"(spread {row['cycle_time_spread']:.0%})")
        else:
            print(f"stance {row['stance']:.2f} rad: {row['status']} after {row['cycles']} cycles")
    out.write_text(json.dumps(rec, indent=1, default=float))
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
