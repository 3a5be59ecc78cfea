"""The optimal regime of the hip-impulse stepladder (the paper's last goal): the cheapest
periodic gait an open-loop optimizer finds, on the env's own terms.

A candidate is a periodic schedule of K decisions, a_j ∈ [−1, 1]² (P = impulse_max · a_j,
world frame, at the start of each control step of control_dt: the env's action bounds and
control grid), run from the task's exact standing start (reset noise 0) through
:func:`training.closed_loop.rollout`, the loop the evaluator uses. Its cost of transport over
the decisions after a transient, CoT = E / (M g d) with E the task's input energy (|work| of
the impulses) and d the hip's progress, is minimized by CMA-ES (the ``cma`` package); every
generation is one batched rollout. A schedule that falls, or moves slower than
``min_speed``, is ranked below every one that walks, by how long it lasted / how fast it went.
The spread of the progress per period is penalized (weight κ) so that the optimum repeats.

The best schedule is then analyzed like any policy (:func:`training.gait.analyze_gait`,
decision section): its period, its Floquet multipliers (the open loop's return-map
Jacobian) and its MODEL.md §9 label — with hip impulses alone a lifted leg B lands behind its
take-off on flat ground (MODEL.md §7), so the cheapest gait found is expected to skate.

    python -m training.optimal_regime --config training/configs/default.toml \\
        --out docs/results/impulse_optimal.json

The evaluator's ``optimal`` baseline replays the JSON's schedule when the task matches.
"""

from __future__ import annotations

import argparse
import json
import math
import time
from collections import Counter
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from training.closed_loop import geometry_of, rollout
from training.policies import PeriodicSchedule

#: The task keys an optimal schedule belongs to (the evaluator replays it only on these).
TASK_KEYS = ("actuation", "gait", "contact", "stance_half_angle", "control_dt", "impulse_max",
             "params")


@dataclass(frozen=True)
class Problem:
    """The task and the scoring window."""

    task: dict[str, Any]  # a resolved task config (TaskBatch(...).config), reset_noise is set to 0
    decisions: int = 2  # K, decisions per period
    steps: int = 200  # decisions per run
    transient: int = 40  # decisions before the scored window
    min_speed: float = 5e-3  # [m/s]
    spread_weight: float = 1.0  # κ

    def runs(self, U: np.ndarray):
        """Rollouts of the schedules U (N, K, 2)."""
        task = {**self.task, "reset_noise": 0.0}
        K = self.decisions

        def policy(obs, k):
            return U[:, k % K, :]

        return rollout(task, policy, len(U), self.steps, seed=0)

    def score(self, traj) -> tuple[float, dict[str, float]]:
        """(score to maximize, its parts) of one rollout."""
        geo = geometry_of(self.task)
        steps, w0, dt = len(traj.actions), self.transient, self.task["control_dt"]
        if traj.failed or steps < self.steps:
            return -10.0 + steps / self.steps, {"status": traj.status, "steps": steps}
        d = float(traj.progress[w0:].sum())
        e = float(traj.energy_step[w0:].sum())
        speed = d / ((steps - w0) * dt)
        parts = {"status": "ok", "steps": steps, "distance": d, "energy": e, "speed": speed}
        if speed < self.min_speed:
            return -5.0 + speed / self.min_speed, parts
        cot = e / (geo.total_mass * geo.g * d)
        per = traj.progress[w0:w0 + (steps - w0) // self.decisions * self.decisions]
        per = per.reshape(-1, self.decisions).sum(1)
        spread = float(per.std() / max(abs(per.mean()), 1e-12))
        parts.update(cot=cot, spread=spread)
        return -cot - self.spread_weight * spread, parts


def search(problem: Problem, restarts: int = 3, popsize: int = 24, max_generations: int = 60,
           seed: int = 0) -> dict[str, Any]:
    """CMA-ES over the schedule (2K numbers in [−1, 1]); one batched rollout per generation."""
    import cma

    K = problem.decisions
    rng = np.random.default_rng(seed)
    best: tuple[float, np.ndarray | None, dict[str, Any]] = (-math.inf, None, {})
    counts: Counter[str] = Counter()
    evals, t0 = 0, time.perf_counter()
    for r in range(restarts):
        es = cma.CMAEvolutionStrategy(rng.uniform(-0.5, 0.5, 2 * K), 0.3, {
            "bounds": [-1, 1], "popsize": popsize, "seed": seed * 1000 + r + 1, "verbose": -9,
            "maxiter": max_generations})
        while not es.stop():
            X = np.array(es.ask())
            trajs = problem.runs(X.reshape(-1, K, 2))
            scored = [problem.score(t) for t in trajs]
            evals += len(X)
            counts.update(p["status"] for _, p in scored)
            es.tell(list(X), [-s for s, _ in scored])
            i = int(np.argmax([s for s, _ in scored]))
            if scored[i][0] > best[0]:
                best = (scored[i][0], X[i].copy(), scored[i][1])
    wall = time.perf_counter() - t0
    assert best[1] is not None
    return {"schedule": best[1].reshape(K, 2).tolist(), "score": best[0], "parts": best[2],
            "outcomes": dict(counts), "evaluations": evals, "seconds": wall,
            "evaluations_per_second": evals / wall}


def analyze(problem: Problem, schedule, eps: float = 1e-5) -> dict[str, Any]:
    """Period, Floquet multipliers and §9 label of the schedule's gait (the detector's report).

    The open loop is autonomous only over whole schedules: the period is the detector's,
    rounded up to a multiple of K, and the return map is taken from a decision at the start
    of a schedule."""
    from training.gait import Section, SectionState, analyze_gait, return_map_jacobian

    K = problem.decisions
    policy = PeriodicSchedule(schedule, name="optimal")
    task = {**problem.task, "reset_noise": 0.0}
    traj = rollout(task, policy, 1, problem.steps, seed=0)[0]
    section = Section("decision", "any", relabel=False)
    rep = analyze_gait(task, traj, policy, section, k_max=max(4, K), stability=False)
    if rep.found:
        period = math.lcm(rep.period, K)
        k = (len(traj.t) - 1 - period) // K * K
        start = SectionState(float(traj.t[k]), traj.feet[k], traj.q[k], traj.qd[k], 0.0, k,
                             0.0, None)
        stab, why = return_map_jacobian(task, policy, start, section, period, eps)
        if stab is None:
            rep.note = "; ".join(filter(None, [rep.note, f"stability not computed: {why}"]))
        else:
            rep.multipliers, rep.stable = stab.multipliers, stab.stable
            rep.max_multiplier = float(max(abs(m) for m in stab.multipliers))
            rep.fixed_point_residual = stab.fixed_point_residual
            rep.note = "; ".join(filter(None, [rep.note, f"return map over {period} decisions "
                                                         f"({period // K} schedules of {K})"]))
    return rep.to_dict()


def record(problem: Problem, result: dict[str, Any], gait: dict[str, Any]) -> dict[str, Any]:
    """The JSON record: the task it belongs to, the schedule, its costs and its gait."""
    return {"task": {k: problem.task[k] for k in TASK_KEYS}, "decisions": problem.decisions,
            "steps": problem.steps, "transient": problem.transient,
            "min_speed": problem.min_speed, **result, "gait": gait}


def load_schedule(path: str | Path, task: dict[str, Any]) -> PeriodicSchedule | None:
    """The recorded optimal schedule as a policy, or None when it belongs to another task."""
    path = Path(path)
    if not path.is_file():
        return None
    rec = json.loads(path.read_text())
    if any(rec["task"].get(k) != task.get(k) for k in TASK_KEYS):
        return None
    return PeriodicSchedule(rec["schedule"], name="optimal")


def main(argv: list[str] | None = None) -> None:
    from training import config as config_mod

    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--config", default="training/configs/default.toml")
    parser.add_argument("--decisions", type=int, nargs="+", default=[1, 2, 3], metavar="K",
                        help="decisions per period (one search each; the cheapest is kept)")
    parser.add_argument("--restarts", type=int, default=3)
    parser.add_argument("--generations", type=int, default=60)
    parser.add_argument("--min-speed", type=float, default=5e-3, metavar="V",
                        help="least mean speed of a gait [m/s] (the cheapest gait is the slowest "
                             "one allowed: compare at a given speed)")
    parser.add_argument("--out", default="impulse_optimal.json")
    parser.add_argument("--analyze", metavar="RECORD",
                        help="only analyze the schedule of this record again (rewrites it)")
    args = parser.parse_args(argv)
    cfg = config_mod.load(args.config)
    task = config_mod.validate_env(cfg)
    if task["actuation"] != "impulse":
        parser.error(f"{args.config}: the optimal regime is searched for the impulse task")
    if args.analyze:
        rec = json.loads(Path(args.analyze).read_text())
        problem = Problem(task, decisions=rec["decisions"], steps=rec["steps"],
                          transient=rec["transient"], min_speed=rec["min_speed"])
        rec["gait"] = analyze(problem, rec["schedule"])
        Path(args.analyze).write_text(json.dumps(rec, indent=1, default=str))
        print(f"period {rec['gait']['period']}, max |λ| {rec['gait']['max_multiplier']}, "
              f"{rec['gait']['note']}")
        return
    best = None
    for K in args.decisions:
        problem = Problem(task, decisions=K, min_speed=args.min_speed)
        result = search(problem, restarts=args.restarts, max_generations=args.generations)
        print(f"K = {K}: score {result['score']:.4f} {result['parts']} "
              f"({result['evaluations']} schedules, {result['evaluations_per_second']:.0f}/s)",
              flush=True)
        if best is None or result["score"] > best[1]["score"]:
            best = (problem, result)
    assert best is not None
    problem, result = best
    rec = record(problem, result, analyze(problem, result["schedule"]))
    out = Path(args.out)
    try:
        out.write_text(json.dumps(rec, indent=1, default=str))
    except OSError as e:
        parser.error(f"--out: cannot write {out}: {e}")
    g = rec["gait"]
    print(f"best: K = {problem.decisions}, CoT {result['parts'].get('cot', math.nan):.3f}, "
          f"speed {result['parts'].get('speed', math.nan):.4f} m/s, period {g['period']}, "
          f"max |λ| {g['max_multiplier']}, §9 {g['walking']['label'] if g['walking'] else '-'}")
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
