"""The periodic decorator gait: the rest-to-rest cycle of a stepper, its fixed point and
Floquet multipliers, and the open-loop periodic drive it defines (issue: the decorator walks).

**The closed loop.** A stepper whose settle phases wait for the frame to come to rest
(`Stepper.rest`, :mod:`stepladder_env.analysis.stepper`) starts every cycle from a rest
state: both feet sticking, so the equal-leg arch is rigid and motionless (θ2 = 2γ − θ1,
q̇_f = 0 exactly), the decorator at (θ3, θ̇3). The cycle map P: x = (θ1, θ3, θ̇3) ↦ x' (one
pass through the six phases, from phase 0 at a control instant to the next wrap) is an
autonomous map; its fixed point x* is a period-one gait and the eigenvalues of ∂P/∂x at x*
are its Floquet multipliers. Newton's method on P(x) − x (central differences, the centre
and the 2·3 perturbed copies one Simulator call) lands on x*. The rest kills every velocity
perturbation, so two multipliers are ~0 and the opening's, a = ∂θ1'/∂θ1, decides stability;
`stabilize` places it with a cycle-to-cycle feedback on the lift-B target (gain (λ − a)/b).

**The open loop.** Along the periodic orbit the drive's reference is a fixed sequence of
targets, one per control period, repeating every cycle time T: an open-loop periodic command
(`OpenLoop` with ``schedule``), and θ3(t), its tracked response, is T-periodic. Driven by it
from a rest state at t = 0 the stroboscopic map (the state at t = kT) is again a map of rest
states; Newton on it gives the open-loop periodic gait and its multipliers. The same θ3(t) as
a Fourier series of up to 8 harmonics of 2π/T (`fourier_fit`, ``OpenLoop(fourier=...)``) is
reported beside it: the series smooths the drive's steps, whose acceleration lifts the feet.

    python -m stepladder_env.analysis.periodic_gait --out docs/results/decorator_gait.json
"""

from __future__ import annotations

import argparse
import json
import math
from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np

from stepladder_env import Simulator
from stepladder_env.analysis.decorator_gait import feet_along
from stepladder_env.analysis.stepper import PERIODIC, Setup, Stepper, run
from stepladder_env.analysis.walking import measure_walking

#: Central-difference step of the cycle and stroboscopic maps.
FD_STEP = 1e-6


def rest_state(setup: Setup, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(q, q̇) rows of rest states x = (θ1, θ3, θ̇3), (N, 3): foot A at the origin."""
    x = np.atleast_2d(x)
    slope = setup.walker().slope
    q = np.zeros((len(x), 5))
    qd = np.zeros((len(x), 5))
    q[:, 2], q[:, 3], q[:, 4] = x[:, 0], 2 * slope - x[:, 0], x[:, 1]
    qd[:, 4] = x[:, 2]
    return q, qd


def cycle_map(setup: Setup, stepper: Stepper, x: np.ndarray, max_seconds: float = 8.0
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[str]]:
    """One cycle from each rest state x (N, 3): (x' (N, 3), cycle time (N,), feet advance
    (N, 2), status). A walker that fails or does not finish a cycle gets NaN."""
    if not stepper.rest:
        raise ValueError("the cycle map needs a rest-gated stepper (Stepper.rest = True)")
    q, qd = rest_state(setup, x)
    r = run(setup, [stepper] * len(q), max_seconds, start={"q": q, "qd": qd})
    n = len(q)
    nxt, period, adv = np.full((n, 3), np.nan), np.full(n, np.nan), np.full((n, 2), np.nan)
    for i in range(n):
        if len(r.cycle_t[i]) < 2:
            continue
        qi, qdi = r.cycle_q[i][1], r.cycle_qd[i][1]
        nxt[i] = (qi[2], qi[4], qdi[4])
        period[i] = r.cycle_t[i][1] - r.cycle_t[i][0]
        adv[i] = r.cycle_feet[i][1] - r.cycle_feet[i][0]
    return nxt, period, adv, r.status


def _jacobian(f, x: np.ndarray, h: float = FD_STEP) -> tuple[np.ndarray, np.ndarray]:
    """f(x) and its central-difference Jacobian, f evaluated on all 2d + 1 points at once."""
    d = len(x)
    pts = np.vstack([x, *[x + h * e for e in np.eye(d)], *[x - h * e for e in np.eye(d)]])
    y = f(pts)
    return y[0], (y[1:1 + d] - y[1 + d:]).T / (2 * h)


def fixed_point(setup: Setup, stepper: Stepper, x0: np.ndarray, tol: float = 1e-10,
                max_iter: int = 20) -> dict[str, Any]:
    """Newton on P(x) − x from x0: the rest state of the period-one gait, its cycle time and
    advance, and the Floquet multipliers (eigenvalues of ∂P/∂x)."""
    x = np.asarray(x0, float)
    history = []
    for _ in range(max_iter):
        px, jac = _jacobian(lambda pts: cycle_map(setup, stepper, pts)[0], x)
        res = px - x
        history.append(float(np.max(np.abs(res))))
        if not np.all(np.isfinite(jac)):
            raise ValueError("a perturbed cycle failed: no fixed point near this start")
        if history[-1] < tol:
            break
        x = x - np.linalg.solve(jac - np.eye(len(x)), res)
    px, period, adv, status = cycle_map(setup, stepper, x)
    _, jac = _jacobian(lambda pts: cycle_map(setup, stepper, pts)[0], x)
    mult = np.linalg.eigvals(jac)
    mult = mult[np.argsort(-np.abs(mult))]
    return {"x": x.tolist(), "residual": float(np.max(np.abs(px[0] - x))), "newton": history,
            "period": float(period[0]), "advance": adv[0].tolist(), "status": status[0],
            "multipliers": [[float(m.real), float(m.imag)] for m in mult],
            "max_multiplier": float(np.max(np.abs(mult))), "jacobian": jac.tolist()}


def stabilize(setup: Setup, stepper: Stepper, closed: dict[str, Any], multiplier: float = 0.0,
              h: float = 1e-5) -> dict[str, Any]:
    """The cycle feedback that places the opening's multiplier at `multiplier`: with
    a = ∂θ1'/∂θ1 (from `fixed_point`'s Jacobian, `closed`) and b = ∂θ1'/∂u of the lift-B
    target u at its fixed point, the gain is (multiplier − a) / b; returns the controller and
    its own fixed point (`fixed_point`)."""
    from dataclasses import replace

    x = np.asarray(closed["x"], float)
    q, qd = rest_state(setup, np.tile(x, (2, 1)))
    pair = [replace(stepper, targets=(stepper.targets[0] + d, *stepper.targets[1:])) for d in (h, -h)]
    r = run(setup, pair, 8.0, start={"q": q, "qd": qd})
    b = (r.cycle_q[0][1][2] - r.cycle_q[1][1][2]) / (2 * h)
    a = closed["jacobian"][0][0]
    controlled = replace(stepper, gain=float((multiplier - a) / b), reference=float(x[0]))
    fp = fixed_point(setup, controlled, x)
    return {**fp, "controller": controlled.to_dict(), "a": float(a), "b": float(b)}


def orbit_motion(setup: Setup, stepper: Stepper, x: np.ndarray, period: float
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """One cycle from rest state x: (times [s] from the cycle start, θ3 at every control
    instant and the cycle's end, the drive's target during each control period)."""
    q, qd = rest_state(setup, x)
    steps = round(period / setup.control_dt)
    r = run(setup, [stepper], steps * setup.control_dt, start={"q": q, "qd": qd})
    assert r.commands is not None and r.theta3 is not None
    t = setup.control_dt * np.arange(steps + 1)
    return t, np.r_[q[0, 4], r.theta3[:, 0]], r.commands[:, 0]


def fourier_fit(t: np.ndarray, y: np.ndarray, period: float, harmonics: int = 8
                ) -> dict[str, Any]:
    """Least-squares y(t) ≈ offset + Σ_k A_k sin(k ω t + φ_k), ω = 2π/T, as
    ``set_decorator_fourier`` takes it, with the fit's largest error [rad]."""
    w = 2 * math.pi / period
    cols = [np.ones_like(t)]
    for k in range(1, harmonics + 1):
        cols += [np.sin(k * w * t), np.cos(k * w * t)]
    A = np.stack(cols, 1)
    c, *_ = np.linalg.lstsq(A, y, rcond=None)
    amp = [float(math.hypot(c[2 * k - 1], c[2 * k])) for k in range(1, harmonics + 1)]
    phase = [float(math.atan2(c[2 * k], c[2 * k - 1])) for k in range(1, harmonics + 1)]
    return {"offset": float(c[0]), "amp": amp, "omega": [k * w for k in range(1, harmonics + 1)],
            "phase": phase, "max_error": float(np.max(np.abs(A @ c - y)))}


class OpenLoop:
    """A prescribed periodic decorator drive from rest states at t = 0: either the orbit's
    target schedule (``schedule``: the drive's reference, one value per control period,
    repeated every period; the drive is the task's critically damped tracking) or a Fourier
    motion (``fourier``: ``set_decorator_fourier``'s terms)."""

    def __init__(self, setup: Setup, period: float, schedule=None, fourier=None):
        if (schedule is None) == (fourier is None):
            raise ValueError("give a target schedule or a Fourier motion")
        self.setup, self.period = setup, float(period)
        self.schedule = None if schedule is None else np.asarray(schedule, float)
        self.fourier = fourier
        if self.schedule is not None and len(self.schedule) * setup.control_dt - period > 1e-9:
            raise ValueError("the schedule is longer than the period")

    def start(self, x: np.ndarray) -> Simulator:
        """Walkers at rest states x (N, 3) = (θ1, θ3, θ̇3) at t = 0."""
        setup = self.setup
        x = np.atleast_2d(x)
        n = len(x)
        sim = Simulator(setup.walker(), num_envs=n, decorator_mount=setup.mount, max_events=100_000)
        q, qd = rest_state(setup, x)
        sim.set_state(["DS"] * n, q=q, qd=qd)
        if self.fourier is not None:
            f = self.fourier
            sim.set_decorator_fourier(np.full(n, f["offset"]), np.tile(f["amp"], (n, 1)),
                                      np.tile(f["omega"], (n, 1)), np.tile(f["phase"], (n, 1)))
        return sim

    def advance(self, sim: Simulator, periods: int = 1, events: list | None = None) -> None:
        """Drives `sim` on for whole periods (from a period boundary)."""
        if self.schedule is None:
            for _ in range(periods):
                sim.advance(self.period)
                if events is not None:
                    for i, e in enumerate(sim.events()):
                        events[i].extend(e)
            return
        dt, n = self.setup.control_dt, sim.num_envs
        for _ in range(periods):
            for target in self.schedule:
                sim.set_decorator_target(np.full(n, target), omega=self.setup.drive_omega)
                sim.advance(dt)
                if events is not None:
                    for i, e in enumerate(sim.events()):
                        events[i].extend(e)


def strobe_map(loop: OpenLoop, x: np.ndarray) -> tuple[np.ndarray, list[str]]:
    """The stroboscopic map of rest states x (N, 3): the state one period later, NaN where the
    walker failed or is not at rest then (both feet sticking)."""
    sim = loop.start(x)
    loop.advance(sim)
    feet = sim.feet
    ok = np.array([s == "ok" for s in sim.status]) & (feet[:, 0] == 1) & (feet[:, 1] == 1)
    out = np.stack([sim.q[:, 2], sim.q[:, 4], sim.qd[:, 4]], 1)
    out[~ok] = np.nan
    return out, list(sim.status)


def open_loop_gait(loop: OpenLoop, x0: np.ndarray, tol: float = 1e-11, max_iter: int = 20
                   ) -> dict[str, Any]:
    """Newton on the stroboscopic map from x0 = (θ1, θ3, θ̇3): the open-loop periodic gait's
    rest state and its Floquet multipliers (eigenvalues of the map's Jacobian)."""
    x, history = np.asarray(x0, float), []
    jac = np.full((3, 3), np.nan)
    for _ in range(max_iter):
        px, jac = _jacobian(lambda pts: strobe_map(loop, pts)[0], x)
        if not np.all(np.isfinite(jac)):
            raise ValueError("the open loop is not at rest after a period near this start")
        res = px - x
        history.append(float(np.max(np.abs(res))))
        if history[-1] < tol:
            break
        x = x - np.linalg.solve(jac - np.eye(3), res)
    mult = np.linalg.eigvals(jac)
    mult = mult[np.argsort(-np.abs(mult))]
    return {"x": x.tolist(), "residual": history[-1], "newton": history,
            "multipliers": [[float(m.real), float(m.imag)] for m in mult],
            "max_multiplier": float(np.max(np.abs(mult))), "jacobian": jac.tolist()}


def replay(loop: OpenLoop, x: np.ndarray, cycles: int) -> dict[str, Any]:
    """`cycles` periods of the open loop from rest state x: per-cycle feet advance, the rest
    state at each section, the §9 measure, speed and cost of transport."""
    p = loop.setup.walker()
    sim = loop.start(np.asarray(x, float))
    s = [feet_along(sim.q, p.l, p.slope)[0]]
    states = [list(map(float, x))]
    events: list[list[dict[str, Any]]] = [[]]
    for _ in range(cycles):
        loop.advance(sim, 1, events)
        s.append(feet_along(sim.q, p.l, p.slope)[0])
        states.append([float(sim.q[0, 2]), float(sim.q[0, 4]), float(sim.qd[0, 4])])
    s_arr = np.array(s)
    m = measure_walking(events[0], s_arr[0], s_arr[-1], cycles)
    energy = float(sim.energy()["drive_work_abs"][0])
    d = float(np.mean(s_arr[-1] - s_arr[0]))
    return {"status": sim.status[0], "advance_per_cycle": np.diff(s_arr, axis=0).tolist(),
            "sections": states, "walking": m.to_dict(), "energy": energy,
            "speed": d / (cycles * loop.period),
            "cost_of_transport": energy / (p.total_mass * p.g * d) if d > 0 else math.inf}


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--stepper", default="periodic",
                        help="a rest-gated stepper record (JSON), or 'periodic': the built-in "
                             "stepladder_env.analysis.stepper.PERIODIC on StepladderDecorator-v1")
    parser.add_argument("--harmonics", type=int, default=8, help="of the Fourier comparison")
    parser.add_argument("--cycles", type=int, default=20, help="open-loop cycles replayed")
    parser.add_argument("--out", default="decorator_gait.json")
    args = parser.parse_args(argv)
    out = Path(args.out)
    if not out.parent.is_dir():
        parser.error(f"--out: folder {out.parent} does not exist")
    if args.stepper == "periodic":
        rec: dict[str, Any] = {}
        setup, stepper = Setup(), PERIODIC
    else:
        rec = json.loads(Path(args.stepper).read_text())
        setup, stepper = Setup(**rec["setup"]), Stepper.from_dict(rec["controller"])
    if not stepper.rest:
        parser.error(f"{args.stepper}: the controller is not rest-gated (its cycles do not "
                     "start at rest, so they have no cycle map)")
    start = rec.get("rest_state") or [stepper.reference or setup.stance, stepper.targets[5], 0.0]
    closed = fixed_point(setup, stepper, np.array(start))
    print(f"closed loop: x* = {np.round(closed['x'], 6).tolist()}, T = {closed['period']:.4f} s, "
          f"advance {np.round(closed['advance'], 4).tolist()} m, max |λ| "
          f"{closed['max_multiplier']:.4f}, Newton {[f'{r:.1e}' for r in closed['newton']]}")
    stabilized = stabilize(setup, stepper, closed)
    print(f"with the cycle feedback (gain {stabilized['controller']['gain']:.4f} on the lift-B "
          f"target): max |λ| {stabilized['max_multiplier']:.2e}")
    T = closed["period"]
    t, th3, commands = orbit_motion(setup, stepper, np.array(closed["x"]), T)
    loop = OpenLoop(setup, T, schedule=commands)
    opened = open_loop_gait(loop, np.array(closed["x"]))
    rp = replay(loop, np.array(opened["x"]), args.cycles)
    print(f"open loop (target schedule): x* = {np.round(opened['x'], 8).tolist()}, max |λ| "
          f"{opened['max_multiplier']:.4f}; {rp['walking']['label']} over {args.cycles} cycles "
          f"({rp['status']}), {rp['speed']:.4f} m/s, CoT {rp['cost_of_transport']:.3f}")
    one = replay(loop, np.array(opened["x"]), 1)["walking"]
    print(f"its period: {', '.join(one['phases'])} (five-phase: {one['five_phase']})")
    fourier = fourier_fit(t, th3, T, args.harmonics)
    fl = replay(OpenLoop(setup, T, fourier=fourier), np.array(opened["x"]), args.cycles)
    print(f"its θ3(t) as {args.harmonics} harmonics (largest error {fourier['max_error']:.1e} rad): "
          f"{fl['walking']['label']} ({fl['status']})")
    q, qd = rest_state(setup, np.array([opened["x"]]))
    res = {
        "params": setup.walker().to_dict(), "decorator_mount": setup.mount, "contact": "coulomb",
        "gait": "stepladder", "setup": asdict(setup),
        "motion": {"kind": "target_schedule", "control_dt": setup.control_dt,
                   "drive_omega": setup.drive_omega, "targets": commands.tolist()},
        "period": T,
        "start": {"feet": ["stick", "stick"], "mode": "DS", "q": q[0].tolist(),
                  "qd": qd[0].tolist(), "t0": 0.0},
        "expected_advance_per_cycle": rp["advance_per_cycle"][0],  # the orbit's (no drift yet)
        "phases": one["phases"], "five_phase": one["five_phase"],
        "open_loop": {**opened, "replay": rp},
        "closed_loop": {**closed, "controller": stepper.to_dict()},
        "stabilized": stabilized,
        "fourier": {**fourier, "harmonics": args.harmonics, "replay": fl},
        "theta3_orbit": {"t": t.tolist(), "theta3": th3.tolist()},
    }
    try:
        out.write_text(json.dumps(res, indent=1))
    except OSError as e:
        parser.error(f"--out: cannot write {out}: {e}")
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
