"""The search for cyclic walking: variants × sweeps × seeds, each trained, evaluated, ranked.

    python -m training.search                       # training/configs/default.toml [search]
    python -m training.search --set search.total_timesteps=50000 --set search.parallel=1
    python -m training.search --backend ray         # the same runs as Ray Tune trials, ASHA

Each run is one `training.train` run (its own batched envs, ``run.torch_threads`` torch
threads, ``run.env_threads`` Rust threads) followed by `training.evaluate` of its policy; runs
go ``search.parallel`` at a time in worker processes (``--backend ray``: Ray Tune trials,
training/ray_backend.py, docs/distributed.md). The zero-action and random baselines
are evaluated once per env config by the same evaluator. Everything lands in
``<runs_dir>/<search.name>/``:

    results.csv, results.md   the ranked table (distance, speed, CoT, period, stability,
                              walking foot by foot: MODEL.md §9, ...)
                              with the baselines, the throughput and the wall time
    search.json               everything, machine-readable
    runs/<run>/               every run directory (see training.train)
    best/                     a copy of the best run, with the pictures of training.show
    pretrained/<mode>/        the best PPO run of each actuation (impulse, decorator): model,
                              normalization and configs, replayed by `training.evaluate <dir>`

Ranking: a detected cyclic gait without falls first, then stable before unstable or unknown,
then net progress per episode d − E/(M g) (the env's reward without the fall term: forward
progress per unit energy); runs without an evaluation (failed, stopped early) last.
Variants marked ``sanity`` (the passive compass gait) are ranked but never chosen as the
best run.
"""

from __future__ import annotations

import argparse
import concurrent.futures as cf
import csv
import itertools
import json
import math
import multiprocessing
import shutil
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from training.config import Config, ConfigError, load, validate_env
from training.evaluate import (
    EVAL_COLUMNS,
    baseline_policies,
    column_keys,
    evaluate_policy,
    markdown_table,
)

#: Variants whose env is a sanity check, never the best run.
SANITY_ENVS = ("CompassGait-v0",)


@dataclass
class RunSpec:
    """One run of the search: a name and the config it trains with."""

    name: str
    variant: str
    sweep: dict[str, Any]
    seed: int
    config: dict[str, Any]  # Config.to_dict() of the run
    sanity: bool = False


@dataclass
class RunResult:
    spec: RunSpec
    run_dir: str
    row: dict[str, Any] = field(default_factory=dict)
    throughput: dict[str, Any] = field(default_factory=dict)
    wall_s: float = 0.0
    error: str = ""


def expand(cfg: Config) -> list[RunSpec]:
    """The runs of the search, in order: variant, then sweep point, then seed."""
    specs: list[RunSpec] = []
    variants = cfg.search.variant or []
    if not variants:
        raise ConfigError("config [search] has no [[search.variant]]")
    for v in variants:
        keys = list(v.sweep)
        points = list(itertools.product(*(v.sweep[k] for k in keys))) if keys else [()]
        for point in points:
            sweep = dict(zip(keys, point))
            for seed in v.seeds or cfg.search.seeds:
                tag = "".join(f"-{k}={val}" for k, val in sweep.items())
                name = f"{v.name}{tag}-s{seed}"
                run_cfg = cfg.replace(
                    run={"name": name, "seed": seed, "progress_bar": False,
                         "total_timesteps": v.total_timesteps or cfg.search.total_timesteps},
                    env={"id": v.env_id or cfg.env.id,
                         "options": {**cfg.env.options, **v.options, **sweep},
                         "max_episode_steps": v.max_episode_steps or cfg.env.max_episode_steps,
                         **v.env},
                    reward={**cfg.to_dict()["reward"], **v.reward},
                    ppo={**cfg.to_dict()["ppo"], **v.ppo},
                    evaluate={**cfg.to_dict()["evaluate"], **v.evaluate},
                )
                validate_env(run_cfg)
                specs.append(RunSpec(name, v.name, sweep, seed, run_cfg.to_dict(),
                                     sanity=(v.env_id or cfg.env.id) in SANITY_ENVS))
    return specs


def run_trial(spec: RunSpec, run_dir: str, callbacks: list | None = None) -> RunResult:
    """Trains and evaluates one run (in a worker process): the unit a distributed backend
    schedules. `callbacks`: more SB3 callbacks of the training (the Ray backend's reporter)."""
    import torch

    from training.config import from_dict
    from training.evaluate import evaluate_run
    from training.time_to_gait import time_to_gait
    from training.train import train

    t0 = time.perf_counter()
    cfg = from_dict(spec.config)
    torch.set_num_threads(cfg.run.torch_threads)
    try:
        out, tp = train(cfg, run_dir, quiet=True, callbacks=callbacks)
        ev = evaluate_run(out, cfg.evaluate, baselines=False)["ppo"]
        row = {**ev.row(), **time_to_gait(out, cfg, ev.row(), tp.wall_s)}
        wall = time.perf_counter() - t0
        (out / "trial.json").write_text(json.dumps({"wall_s": wall, "gait_at_s": row["gait_at_s"],
                                                    "gait_at_steps": row["gait_at_steps"]}))
        return RunResult(spec, str(out), row, tp.__dict__, wall)
    except Exception as err:  # a failed run is reported in the table, never ends the search
        return RunResult(spec, run_dir, {}, {}, time.perf_counter() - t0,
                         error=f"{type(err).__name__}: {err}")


def net_progress(row: dict[str, Any], weight_mg: float | None = None) -> float:
    """d − E/(M g) per episode [m] (from distance and CoT: d·(1 − CoT))."""
    d, cot = row.get("distance", 0.0), row.get("cot", math.inf)
    if d is None or not math.isfinite(d) or d <= 1e-6:
        return d or 0.0
    return d * (1.0 - cot) if math.isfinite(cot) else -math.inf


def rank_key(row: dict[str, Any]):
    """Walking by MODEL.md §9 first, then a cyclic gait without falls, then its stability,
    then the net progress; runs without an evaluation (failed, stopped early by ASHA) last."""
    steps = row.get("walking") == "walks"
    cyclic = bool(row.get("gait")) and row.get("falls", 1) == 0
    stable = row.get("stable") is True
    return ("distance" not in row, not (steps and cyclic), not cyclic, not steps, not stable,
            -net_progress(row))


#: Columns of the search table: the run's identity, then the evaluation's.
SEARCH_COLUMNS = [
    ("rank", "#", "{}"),
    ("run", "run", "{}"),
    ("policy", "policy", "{}"),
    *[c for c in EVAL_COLUMNS if c[0] != "policy"],
    ("net_progress", "d − E/Mg [m]", "{:.3f}"),
    ("steps_per_s", "PPO steps/s", "{:.0f}"),
    ("env_share", "env share", "{:.0%}"),
    ("gait_at_s", "gait at [s]", "{:.0f}"),
    ("wall_s", "wall [s]", "{:.0f}"),
]


def evaluate_baselines(specs: list[RunSpec]) -> list[dict[str, Any]]:
    """Zero-action and random baselines once per distinct env config of the search."""
    from training.config import from_dict

    rows, seen = [], set()
    for spec in specs:
        cfg = from_dict(spec.config)
        # The baselines' walking does not depend on the reward weights.
        env_key = json.dumps([cfg.env.id, cfg.env.options], sort_keys=True)
        if env_key in seen:
            continue
        seen.add(env_key)
        task_cfg = validate_env(cfg)
        label = spec.variant + "".join(f"-{k}={v}" for k, v in spec.sweep.items())
        for b in baseline_policies(cfg.evaluate.baselines, task_cfg, cfg.evaluate.seed):
            ev, _ = evaluate_policy(task_cfg, b, cfg.evaluate)
            row = ev.row()
            row.update(run=f"{label} [{b.name}]", env=cfg.env.id, sanity=True, baseline=True)
            rows.append(row)
    return rows


def run_search(cfg: Config, out_dir: Path | None = None, log=print) -> dict[str, Any]:
    """Runs the whole search; returns the summary (also written to search.json)."""
    t_start = time.perf_counter()
    out_dir = out_dir or Path(cfg.run.runs_dir) / cfg.search.name
    out_dir.mkdir(parents=True, exist_ok=True)
    cfg.save(out_dir / "config.toml")
    specs = expand(cfg)
    total_steps = sum(s.config["run"]["total_timesteps"] for s in specs)
    log(f"search: {len(specs)} runs, {total_steps} PPO env steps in total, "
        f"{cfg.search.parallel} at a time, budget {cfg.search.budget_minutes:g} min")
    budget_s = 60.0 * cfg.search.budget_minutes
    results: list[RunResult] = []
    skipped: list[str] = []
    pending = list(specs)
    rate = None  # PPO env steps per second per worker, measured on finished runs
    ctx = multiprocessing.get_context("spawn")
    with cf.ProcessPoolExecutor(max_workers=cfg.search.parallel, mp_context=ctx) as pool:
        running: dict[cf.Future, RunSpec] = {}

        def submit_ready():
            while pending and len(running) < cfg.search.parallel:
                spec = pending.pop(0)
                elapsed = time.perf_counter() - t_start
                need = spec.config["run"]["total_timesteps"] / rate if rate else 0.0
                if elapsed + need > budget_s:
                    skipped.append(spec.name)
                    log(f"search: skip {spec.name}: {elapsed:.0f} s + ~{need:.0f} s would "
                        f"exceed the budget")
                    continue
                run_dir = str(out_dir / "runs" / spec.name)
                running[pool.submit(run_trial, spec, run_dir)] = spec

        submit_ready()
        while running:
            done, _ = cf.wait(running, return_when=cf.FIRST_COMPLETED)
            for fut in done:
                spec = running.pop(fut)
                res = fut.result()
                results.append(res)
                if res.throughput:
                    r = res.throughput["env_steps"] / max(res.wall_s, 1e-9)
                    rate = r if rate is None else min(rate, r)
                if res.error:
                    log(f"search: {spec.name} FAILED: {res.error}")
                else:
                    log(f"search: {spec.name} ({res.wall_s:.0f} s, "
                        f"{res.throughput['env_steps_per_s']:.0f} steps/s): "
                        f"distance {res.row['distance']:.3f} m, CoT {res.row['cot']:.3g}, "
                        f"falls {res.row['falls']}, gait {'yes' if res.row['gait'] else 'no'}"
                        + (f" (period {res.row['period']}, "
                           f"{'stable' if res.row['stable'] else 'unstable/n.a.'})"
                           if res.row['gait'] else ""))
            submit_ready()
    return finish(cfg, out_dir, specs, results, skipped, t_start, log)


def reevaluate(cfg: Config, out_dir: Path | None = None, log=print) -> dict[str, Any]:
    """Evaluates the runs a previous search left in ``out_dir/runs`` again (no training) and
    rebuilds the tables: for a changed evaluator or [evaluate] config."""
    from training.config import from_dict
    from training.evaluate import evaluate_run
    from training.time_to_gait import time_to_gait

    t_start = time.perf_counter()
    out_dir = out_dir or Path(cfg.run.runs_dir) / cfg.search.name
    specs = expand(cfg)
    results, skipped = [], []
    for spec in specs:
        run_dir = out_dir / "runs" / spec.name
        if not (run_dir / "model.zip").exists():
            skipped.append(spec.name)
            continue
        run_cfg = from_dict(spec.config)
        ev = evaluate_run(run_dir, run_cfg.evaluate, baselines=False)["ppo"]
        tp = json.loads((run_dir / "throughput.json").read_text())
        trial = json.loads((run_dir / "trial.json").read_text()) \
            if (run_dir / "trial.json").exists() else {}
        wall = trial.get("wall_s", tp["wall_s"])
        row = {**ev.row(), **time_to_gait(run_dir, run_cfg, ev.row(), tp["wall_s"])}
        results.append(RunResult(spec, str(run_dir), row, tp, wall))
        log(f"search: re-evaluated {spec.name}: gait {'yes' if ev.gait.found else 'no'}")
    previous = out_dir / "search.json"
    wall = json.loads(previous.read_text())["wall_s"] if previous.exists() else None
    return finish(cfg, out_dir, specs, results, skipped, t_start, log, search_wall_s=wall)


def finish(cfg: Config, out_dir: Path, specs: list[RunSpec], results: list[RunResult],
           skipped: list[str], t_start: float, log=print,
           search_wall_s: float | None = None) -> dict[str, Any]:
    """Baselines, ranking, the best run and its pictures, the tables. `search_wall_s`: the
    wall time of the search being re-evaluated (the tables report it, not the re-run's)."""
    log("search: evaluating the baselines")
    rows = []
    for res in results:
        if res.error:
            rows.append({"run": res.spec.name, "env": res.spec.config["env"]["id"],
                         "note": res.error, "gait": False, "falls": None})
            continue
        row = dict(res.row)
        row.update(run=res.spec.name, env=res.spec.config["env"]["id"], sanity=res.spec.sanity,
                   steps_per_s=res.throughput["env_steps_per_s"],
                   env_share=res.throughput["env_share"], wall_s=res.wall_s,
                   run_dir=res.run_dir)
        rows.append(row)
    rows += evaluate_baselines(specs)
    for r in rows:
        r["net_progress"] = net_progress(r) if "distance" in r else None
    rows.sort(key=rank_key)
    for i, r in enumerate(rows, 1):
        r["rank"] = i
    best = next((r for r in rows if not r.get("sanity") and not r.get("baseline")
                 and r.get("run_dir")), None)
    found = [r for r in rows if r.get("gait") and not r.get("baseline")
             and r.get("falls") == 0]
    wall = time.perf_counter() - t_start
    summary = {
        "runs": len(specs), "finished": len(results), "skipped": skipped,
        "wall_s": wall,
        "total_ppo_steps": sum(s.config["run"]["total_timesteps"] for s in specs),
        "best": best and best["run"], "cyclic_gaits": [r["run"] for r in found],
        "rows": rows,
    }
    # The best PPO run of each actuation (by the ranking) kept as a pretrained policy that
    # `python -m training.evaluate <dir>` replays: model, normalization, resolved configs.
    pretrained = {}
    for r in rows:
        if r.get("sanity") or r.get("baseline") or not r.get("run_dir"):
            continue
        mode = "impulse" if "Impulse" in r["env"] else "decorator"  # or the per-cycle stepper
        if mode in pretrained:
            continue
        dest = out_dir / "pretrained" / mode
        if dest.exists():
            shutil.rmtree(dest)
        dest.mkdir(parents=True)
        for name in ("model.zip", "vecnormalize.pkl", "config.toml", "task_config.json"):
            if (Path(r["run_dir"]) / name).exists():
                shutil.copy2(Path(r["run_dir"]) / name, dest / name)
        pretrained[mode] = {"run": r["run"], "dir": str(dest)}
    summary["pretrained"] = pretrained
    if best is not None:
        best_dir = out_dir / "best"
        if best_dir.exists():
            shutil.rmtree(best_dir)
        shutil.copytree(best["run_dir"], best_dir)
        summary["best_dir"] = str(best_dir)
        if cfg.search.show_best:
            from training.show import show_run

            log(f"search: pictures of the best run {best['run']}")
            summary["pictures"] = [str(p) for p in show_run(best_dir, seconds=6.0)]
    summary["wall_s"] = time.perf_counter() - t_start
    if search_wall_s is not None:
        summary["reevaluated_s"] = summary["wall_s"]
        summary["wall_s"] = search_wall_s
    write_tables(out_dir, summary)
    return summary


def write_tables(out_dir: Path, summary: dict[str, Any]) -> None:
    rows = summary["rows"]
    cols = column_keys(SEARCH_COLUMNS) + [
        "env", "section", "stride_time", "energy", "touchdowns", "gait_episodes", "episodes",
        "walking_cycles", "walking_window", "air_advance_a_mm", "air_advance_b_mm",
        "ground_advance_a_mm", "ground_advance_b_mm", "note"]
    with open(out_dir / "results.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=cols, extrasaction="ignore")
        w.writeheader()
        for r in rows:
            w.writerow({c: r.get(c) for c in cols})
    lines = [
        "# Search for cyclic walking", "",
        f"{summary['finished']} of {summary['runs']} runs in {summary['wall_s'] / 60:.1f} min "
        f"({summary['total_ppo_steps']} PPO env steps planned)"
        + (f"; re-evaluated in {summary['reevaluated_s'] / 60:.1f} min."
           if "reevaluated_s" in summary else "."), "",
        markdown_table(rows, SEARCH_COLUMNS), "",
    ]
    if summary["cyclic_gaits"]:
        lines.append("Cyclic gaits found (no falls): " + ", ".join(summary["cyclic_gaits"]) + ".")
    else:
        lines.append("**No cyclic gait was found by PPO in any run.**")
    if summary.get("best"):
        lines.append(f"Best run (sanity cases excluded): `{summary['best']}` → `best/`.")
    if summary["skipped"]:
        lines.append("Skipped for the time budget: " + ", ".join(summary["skipped"]) + ".")
    notes = [f"- `{r['run']}`: {r['note']}" for r in rows if r.get("note")]
    if notes:
        lines += ["", "Notes of the detector:", *notes]
    (out_dir / "results.md").write_text("\n".join(lines) + "\n")
    (out_dir / "search.json").write_text(json.dumps(summary, indent=2, default=_default))


def _default(o):
    try:
        return o.item()
    except AttributeError:
        return str(o)


def main(argv: list[str] | None = None) -> dict[str, Any]:
    parser = argparse.ArgumentParser(prog="python -m training.search", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    from training.train import add_config_arguments

    add_config_arguments(parser)
    parser.add_argument("--out", help="output directory (default: runs_dir/search.name)")
    parser.add_argument("--dry-run", action="store_true", help="list the runs and exit")
    parser.add_argument("--backend", choices=("local", "ray"), default="local",
                        help="local: worker processes on this machine (default); ray: Ray "
                             "Tune trials with ASHA, [search.ray] (docs/distributed.md)")
    parser.add_argument("--ray-address", metavar="ADDRESS",
                        help="with --backend ray: a running Ray cluster ('auto' or "
                             "host:6379) instead of a local instance (search.ray.address)")
    parser.add_argument("--reevaluate", action="store_true",
                        help="evaluate the runs of a previous search again (no training) "
                             "and rebuild its tables")
    args = parser.parse_args(argv)
    overrides = list(args.set)
    if args.ray_address:
        overrides.append(f"search.ray.address={json.dumps(args.ray_address)}")
    cfg = load(args.config, overrides)
    if args.dry_run:
        for s in expand(cfg):
            print(s.name, s.config["run"]["total_timesteps"], s.config["env"]["options"])
        return {}
    if args.reevaluate:
        search = reevaluate
    elif args.backend == "ray":
        from training.ray_backend import run_search_ray as search
    else:
        search = run_search
    summary = search(cfg, Path(args.out) if args.out else None)
    out = Path(args.out) if args.out else Path(cfg.run.runs_dir) / cfg.search.name
    print((out / "results.md").read_text())
    print(f"search: done in {summary['wall_s'] / 60:.1f} min; results in {out}")
    return summary


if __name__ == "__main__":
    main()
