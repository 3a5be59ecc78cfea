"""The search for an open-loop decorator gait (issue: the decorator walks the ladder).

A periodic decorator motion θ3(t) = offset + ρ(t) Σ_k A_k sin(k ω t + φ_k) (harmonics of one
frequency ω, period T = 2π/ω, ramped in over its first period from a standing start at
half-opening α) is scored by what the ladder does over periods ``window`` .. ``periods``:
each foot's net and air advance (MODEL.md §9, :mod:`stepladder_env.analysis.walking`), and
whether it survives. CMA-ES (the ``cma`` package) searches (offset, A_1..K, φ_1..K, α[, μ]);
every generation is one batched :class:`~stepladder_env.Simulator` call over the population.

    python -m stepladder_env.analysis.decorator_gait --omega 3 4 5 --harmonics 3 --mount leg_b
    python -m stepladder_env.analysis.decorator_gait --random 2000 --omega 4.488 --harmonics 2

Objective (maximized), per cycle of the window: Σ_k max(a_k, 0) − λ Σ_k |g_k| − 3 |d_A − d_B|,
plus 0.02 × the fraction of the run survived (a run that falls is scored up to its fall, so
that a motion which steps for a while ranks above standing still), minus κ × the spread (std)
of each foot's advance per period (κ > 0 favours a motion that repeats every period).
Writes a JSON report: the
best motion with its §9 measure, the outcome counts (ok, fall, flight, legs_crossed, …) and
the candidates evaluated per second.
"""

from __future__ import annotations

import argparse
import json
import math
import time
from collections import Counter
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from stepladder_env import Params, Simulator
from stepladder_env.analysis.walking import measure_walking


@dataclass(frozen=True)
class SearchSpace:
    """The motions searched and the walker they drive."""

    omega: float  # fundamental frequency ω [rad/s]; harmonics k ω, k = 1..harmonics
    harmonics: int = 3
    mount: str = "leg_b"  # decorator_mount (MODEL.md §8)
    preset: str = "stepladder"
    params: dict[str, float] = field(default_factory=dict)  # overrides of the preset
    offset: tuple[float, float] = (-0.6, 1.0)  # [rad]
    amplitude: tuple[float, float] = (0.0, 1.0)  # per harmonic [rad]
    alpha: tuple[float, float] = (0.15, 0.6)  # standing half-opening [rad]
    mu: tuple[float, float] | None = None  # searched friction coefficient, or the preset's
    periods: int = 20
    window: int = 2  # the first periods (ramp, transient) are not scored
    ground_weight: float = 2.0  # λ
    periodic_weight: float = 0.0  # κ: weight of the spread of the per-period advance

    @property
    def period(self) -> float:
        return 2.0 * math.pi / self.omega

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        k = self.harmonics
        lo = [self.offset[0]] + [self.amplitude[0]] * k + [-math.pi] * k + [self.alpha[0]]
        hi = [self.offset[1]] + [self.amplitude[1]] * k + [math.pi] * k + [self.alpha[1]]
        if self.mu is not None:
            lo.append(self.mu[0])
            hi.append(self.mu[1])
        return np.array(lo), np.array(hi)

    def params_of(self, x: np.ndarray) -> Params:
        p = Params.preset(self.preset).replace(**self.params)
        return p.replace(mu=float(x[2 + 2 * self.harmonics])) if self.mu is not None else p

    def motion(self, x: np.ndarray) -> dict[str, Any]:
        """The motion of candidate x as ``Simulator.set_decorator_fourier`` takes it."""
        k = self.harmonics
        return {"offset": float(x[0]), "amp": [float(v) for v in x[1:1 + k]],
                "omega": [self.omega * (i + 1) for i in range(k)],
                "phase": [float(v) for v in x[1 + k:1 + 2 * k]], "ramp": self.period}


def feet_along(q: np.ndarray, l: float, slope: float) -> np.ndarray:
    """(N, 2) positions of feet A and B along the slope, s = t·p [m]."""
    t = np.array([math.cos(slope), -math.sin(slope)])
    foot_a = q[:, 0:2]
    foot_b = foot_a + l * np.stack([np.sin(q[:, 2]) - np.sin(q[:, 3]), np.cos(q[:, 2]) - np.cos(q[:, 3])], 1)
    return np.stack([foot_a @ t, foot_b @ t], 1)


@dataclass
class Outcome:
    """What one candidate did."""

    status: str
    survived_periods: int
    score: float
    walking: dict[str, Any] | None  # the §9 measure of the scored window (None: too short)


def run(space: SearchSpace, X: np.ndarray) -> list[Outcome]:
    """Simulates every candidate (one batched Simulator) and scores it."""
    n, k = len(X), space.harmonics
    T, periods = space.period, space.periods
    params = [space.params_of(x) for x in X]
    sim = Simulator(params, num_envs=n, decorator_mount=space.mount, max_events=100_000)
    slope = params[0].slope
    q = np.zeros((n, 5))
    q[:, 2] = X[:, 1 + 2 * k] + slope
    q[:, 3] = -X[:, 1 + 2 * k] + slope
    q[:, 4] = X[:, 0]
    sim.set_state(["DS"] * n, q=q, qd=np.zeros((n, 5)))
    omegas = np.tile(space.omega * np.arange(1, k + 1), (n, 1))
    sim.set_decorator_fourier(X[:, 0], X[:, 1:1 + k], omegas, X[:, 1 + k:1 + 2 * k], ramp=T)
    feet = [feet_along(sim.q, params[0].l, slope)]
    events: list[list[dict[str, Any]]] = [[] for _ in range(n)]
    for _ in range(periods):
        sim.advance(T)
        feet.append(feet_along(sim.q, params[0].l, slope))
        for i, evs in enumerate(sim.events()):
            events[i].extend(evs)
    s = np.array(feet)  # (periods + 1, N, 2)
    status, t_end = list(sim.status), np.asarray(sim.t)
    out = []
    for i in range(n):
        survived = periods if status[i] == "ok" else int(t_end[i] // T)
        w0 = space.window
        if survived - w0 < 1:
            out.append(Outcome(status[i], survived, 0.02 * t_end[i] / (periods * T) - 0.01, None))
            continue
        t0, t1 = w0 * T, survived * T
        window = [e for e in events[i] if t0 <= e["t"] < t1]
        m = measure_walking(window, s[w0, i], s[survived, i], survived - w0)
        d, a = np.array(m.net), np.array(m.air)
        g = d - a
        per_period = s[w0 + 1:survived + 1, i] - s[w0:survived, i]
        score = ((np.clip(a, 0, None).sum() - space.ground_weight * np.abs(g).sum() - 3 * abs(d[0] - d[1]))
                 / (periods - w0) + 0.02 * survived / periods
                 - space.periodic_weight * float(per_period.std(0).sum()))
        out.append(Outcome(status[i], survived, float(score), m.to_dict()))
    return out


def search(space: SearchSpace, restarts: int = 4, popsize: int = 40, max_generations: int = 120,
           seed: int = 0, x0: np.ndarray | None = None, sigma0: float = 0.3) -> dict[str, Any]:
    """CMA-ES with restarts in the unit cube of `space`'s bounds; one Simulator call per
    generation. `x0`: start every restart there (a local refinement, with a small `sigma0`)
    instead of at random. Returns the best candidate, its outcome and the search's statistics."""
    import cma  # the kept CMA-ES implementation (PyPI `cma`)

    lo, hi = space.bounds()
    rng = np.random.default_rng(seed)
    best: tuple[float, np.ndarray | None, Outcome | None] = (-math.inf, None, None)
    counts: Counter[str] = Counter()
    evals, t_start = 0, time.perf_counter()
    for restart in range(restarts):
        start = rng.uniform(0.1, 0.9, len(lo)) if x0 is None else np.clip((x0 - lo) / (hi - lo), 0, 1)
        es = cma.CMAEvolutionStrategy(start, sigma0, {
            "bounds": [0, 1], "popsize": popsize, "seed": seed * 1000 + restart + 1, "verbose": -9,
            "maxiter": max_generations, "tolfun": 1e-8, "tolflatfitness": 40})
        while not es.stop():
            U = np.array(es.ask())
            X = lo + U * (hi - lo)
            outcomes = run(space, X)
            evals += len(X)
            counts.update(o.status for o in outcomes)
            scores = [o.score for o in outcomes]
            es.tell(list(U), [-s for s in scores])
            i = int(np.argmax(scores))
            if scores[i] > best[0]:
                best = (scores[i], X[i], outcomes[i])
    wall = time.perf_counter() - t_start
    _, x, outcome = best
    assert x is not None and outcome is not None
    return {"space": asdict(space), "best": {"x": x.tolist(), "motion": space.motion(x),
                                             "params": space.params_of(x).to_dict(), **asdict(outcome)},
            "outcomes": dict(counts), "evaluations": evals, "seconds": wall,
            "evaluations_per_second": evals / wall}


def random_sample(space: SearchSpace, n: int, seed: int = 0) -> dict[str, Any]:
    """Uniform random candidates: the outcome counts and the labels of the survivors."""
    lo, hi = space.bounds()
    X = lo + np.random.default_rng(seed).uniform(size=(n, len(lo))) * (hi - lo)
    outcomes = run(space, X)
    labels = Counter(o.walking["label"] if o.walking and o.status == "ok" else o.status for o in outcomes)
    ranked = sorted((o for o in outcomes if o.status == "ok" and o.walking), key=lambda o: -o.score)
    return {"space": asdict(space), "n": n, "outcomes": dict(Counter(o.status for o in outcomes)),
            "labels": dict(labels), "best": [asdict(o) for o in ranked[:5]]}


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--omega", type=float, nargs="+", default=[3.0, 4.0, 5.0], help="[rad/s]")
    parser.add_argument("--harmonics", type=int, default=3)
    parser.add_argument("--mount", default="leg_b", choices=["hip", "leg_a", "leg_b"])
    parser.add_argument("--mu", type=float, nargs=2, metavar=("LO", "HI"), help="search μ in [LO, HI]")
    parser.add_argument("--set", action="append", default=[], metavar="FIELD=VALUE",
                        help="a Params override, e.g. --set slope=0.05")
    parser.add_argument("--restarts", type=int, default=4)
    parser.add_argument("--periodic", type=float, default=0.0, metavar="KAPPA",
                        help="weight of the per-period advance's spread (favours periodic motion)")
    parser.add_argument("--window", type=int, default=2, help="periods not scored (ramp, transient)")
    parser.add_argument("--alpha", type=float, nargs=2, default=(0.15, 0.6), metavar=("LO", "HI"),
                        help="standing half-opening range [rad]")
    parser.add_argument("--random", type=int, default=0, metavar="N",
                        help="sample N random candidates instead of searching")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--x0", type=json.loads, metavar="JSON",
                        help="refine from this candidate (offset, A_1..K, φ_1..K, α[, μ]) with --sigma")
    parser.add_argument("--sigma", type=float, default=0.3, help="CMA-ES step size in the unit cube")
    parser.add_argument("--out", default="decorator_gait_search.json", help="JSON report")
    args = parser.parse_args(argv)
    out = Path(args.out)
    if not out.parent.is_dir():
        parser.error(f"--out: folder {out.parent} does not exist")
    overrides = {}
    for item in args.set:
        key, _, value = item.partition("=")
        overrides[key] = float(value)
    reports = []
    for omega in args.omega:
        space = SearchSpace(omega=omega, harmonics=args.harmonics, mount=args.mount, params=overrides,
                            mu=tuple(args.mu) if args.mu else None, periodic_weight=args.periodic,
                            window=args.window, alpha=tuple(args.alpha))
        x0 = None if args.x0 is None else np.asarray(args.x0, float)
        report = (random_sample(space, args.random, args.seed) if args.random
                  else search(space, restarts=args.restarts, seed=args.seed, x0=x0, sigma0=args.sigma))
        reports.append(report)
        best = report["best"][0] if args.random else report["best"]
        walking = best and best.get("walking")
        print(f"ω = {omega:g} rad/s, {args.harmonics} harmonics, mount {args.mount}: "
              f"outcomes {report['outcomes']}; "
              f"best: {walking['label'] if walking else '-'} "
              f"{'' if not walking else 'net/cycle ' + str([round(v, 4) for v in walking['net_per_cycle']])} "
              f"{'' if not walking else 'air share ' + str([round(v, 2) for v in walking['air_share']])}",
              flush=True)
    try:
        out.write_text(json.dumps(reports, indent=1, default=float))
    except OSError as e:
        parser.error(f"--out: cannot write {out}: {e}")
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
