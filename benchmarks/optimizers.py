"""Section 6: the optimizers on the batch, evaluations per second.

The studies' and gait searches' optimizers are the kept CMA-ES of the ``cma`` package, each
generation one batched Simulator call over the whole population
(``stepladder_env.analysis.decorator_gait.search``; ``analysis.stepper`` and
``training.optimal_regime`` the same way). Measured here: the decorator gait search on the
leg-B mount (three harmonics, 20 periods of simulated time per candidate), a few generations
of one restart, evaluations (candidates simulated and scored) per second of wall time, on
the calling thread's Simulator.
"""

from __future__ import annotations

from typing import Any


def measure(generations: int = 3, popsize: int = 40, omega: float = 4.5) -> dict[str, Any]:
    from stepladder_env.analysis import decorator_gait as dg

    space = dg.SearchSpace(omega=omega)
    result = dg.search(space, restarts=1, popsize=popsize, max_generations=generations, seed=0)
    return {
        "section": "optimizers", "optimizer": "cma.CMAEvolutionStrategy",
        "search": "analysis.decorator_gait.search (leg_b, 3 harmonics)",
        "popsize": popsize, "generations": generations,
        "simulated_s_per_evaluation": space.periods * space.period,
        "evaluations": result["evaluations"], "wall_s": result["seconds"],
        "evaluations_per_s": result["evaluations_per_second"],
    }


def table(rows: list[dict[str, Any]], fmt) -> str:
    body = [[r["search"], r["optimizer"], str(r["popsize"]), str(r["generations"]),
             fmt(r["simulated_s_per_evaluation"]), str(r["evaluations"]), fmt(r["wall_s"]),
             fmt(r["evaluations_per_s"])] for r in rows]
    header = ["search", "optimizer", "population (one batched call)", "generations",
              "simulated s per evaluation (at most: failures end early)", "evaluations", "wall [s]",
              "evaluations/s"]
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(b) + " |" for b in body]
    return "Optimizers on the batch (CMA-ES of the `cma` package)\n\n" + "\n".join(lines)
