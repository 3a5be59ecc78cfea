"""Deterministic rollouts of a saved policy and of the baselines, with the gait detector.

    python -m training.evaluate runs/default                 # the run's policy + baselines
    python -m training.evaluate runs/default --episodes 8 --steps 1000
    python -m training.evaluate --config training/configs/default.toml --baselines-only

Every policy runs on the same closed-loop simulator (`training.closed_loop`) from the same
starting states (drawn like the env's resets from ``evaluate.seed``): distance, speed, cost of
transport, falls, foot placements, touchdowns, the cyclic-gait detector of `training.gait`
(period, residual, stride, stability) and walking measured foot by foot (MODEL.md §9,
`stepladder_env.analysis.walking`). Writes ``evaluation.json`` and ``evaluation.md`` into the
run directory.

Walking columns (``walking``, ``5-phase``, ``advance A/B``, ``air A/B``): each foot's net
advance per cycle and the share of it made in the air, with the §9 label (walks, skates,
mixed, stands, short). They describe the same episode as the gait columns (the first with a
cyclic gait, else the first), over `training.gait.walking_of`'s window: the last period when
the state repeats, else the episode after its first quarter (settling). A cycle is one
crossing of the detector's section: a decision for the decision section (the stepladder), a
touchdown for the touchdown section (the compass gait), so the per-cycle numbers compare
across periodic and aperiodic gaits. Every episode's own measure is in ``evaluation.json``.
"""

from __future__ import annotations

import argparse
import functools
import json
import math
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from stepladder_env.analysis.walking import WalkingMeasure
from training.closed_loop import Trajectory, geometry_of, rollout
from training.gait import GaitReport, Section, analyze_gait, passive_fixed_point
from training.policies import DecoratorStepper, OpeningFeedback, RandomPolicy, ZeroPolicy, load_policy


@dataclass
class EpisodeStats:
    distance: float  # hip progress along the slope [m]
    duration: float  # [s]
    speed: float  # [m/s]
    energy: float  # input energy [J]
    cost_of_transport: float  # E/(M g d) [–]
    failure: str  # "ok" or the failure name
    decisions: int
    placements: int  # a foot coming to rest on the ground (touchdown or end of a slide)
    touchdowns: int
    weight: float  # M g [N]
    walking: dict[str, Any] = field(default_factory=dict)  # WalkingMeasure.to_dict() + window


def foot_placements(traj: Trajectory) -> int:
    """Events that bring a foot to sticking from off or sliding (one per foot placed)."""
    n = 0
    for step in traj.events:
        for e in step:
            for before, after in zip(e["feet_before"], e["feet_after"]):
                n += before != "stick" and after == "stick"
    return n


def episode_stats(traj: Trajectory, gait: GaitReport | None = None) -> EpisodeStats:
    """The episode's numbers; with its gait report, also its walking measure."""
    walking = {}
    if gait is not None and gait.walking is not None:
        walking = {**gait.walking.to_dict(), "window": gait.walking_window}
    return EpisodeStats(
        distance=traj.distance, duration=traj.duration, speed=traj.speed, energy=traj.energy,
        cost_of_transport=traj.cost_of_transport(), failure=traj.status,
        decisions=traj.steps, placements=foot_placements(traj),
        touchdowns=len(traj.touchdowns()), weight=_weight(traj.config), walking=walking)


def _weight(task_config: dict[str, Any]) -> float:
    geo = geometry_of(task_config)
    return geo.total_mass * geo.g


@dataclass
class Evaluation:
    """A policy's evaluation: per-episode statistics and the gait report."""

    policy: str
    episodes: list[EpisodeStats]
    gait: GaitReport
    gait_episodes: int  # episodes in which a cyclic gait was detected
    gait_episode: int = 0  # the episode `gait` reports on (the first with a cyclic gait)

    def row(self) -> dict[str, Any]:
        """The flat numbers of the results table."""
        eps = self.episodes
        dist = np.array([e.distance for e in eps])
        energy = np.array([e.energy for e in eps])
        g = self.gait
        return {
            "policy": self.policy,
            "distance": float(dist.mean()),
            "speed": float(np.mean([e.speed for e in eps])),
            "cot": _pooled_cot(eps),
            "energy": float(energy.mean()),
            "falls": int(sum(e.failure != "ok" for e in eps)),
            "episodes": len(eps),
            "placements": float(np.mean([e.placements for e in eps])),
            "touchdowns": float(np.mean([e.touchdowns for e in eps])),
            "gait": bool(g.found),
            "gait_episodes": self.gait_episodes,
            "section": g.section,
            "period": g.period if g.found else None,
            "residual": g.residuals.get(g.period) if g.period else None,
            "stride": g.stride_length if g.found else None,
            "stride_time": g.stride_time if g.found else None,
            "stable": g.stable,
            "max_multiplier": g.max_multiplier,
            **walking_row(g.walking, g.walking_window),
            "note": g.note,
        }

    def summary(self) -> str:
        r = self.row()
        walking = self.gait.walking.summary() if self.gait.walking else "walking n/a"
        return (f"{self.policy:>10}: distance {r['distance']:.3f} m, speed {r['speed']:.3f} m/s,"
                f" CoT {r['cot']:.3g}, falls {r['falls']}/{r['episodes']}, placements "
                f"{r['placements']:.0f}; {self.gait.summary()}; {walking} "
                f"[{self.gait.walking_window}]")


def walking_row(m: WalkingMeasure | None, window: str = "") -> dict[str, Any]:
    """The walking columns of a row: per foot (a, b) advance per cycle [mm], its air and
    ground parts [mm], the air share [%], the label and the five-phase flag."""
    keys = ("walking", "five_phase", "walking_cycles", "walking_window", "advance_a_mm",
            "advance_b_mm", "air_advance_a_mm", "air_advance_b_mm", "ground_advance_a_mm",
            "ground_advance_b_mm", "air_a_pct", "air_b_pct")
    if m is None:
        return dict.fromkeys(keys)
    out: dict[str, Any] = {"walking": m.label, "five_phase": m.five_phase,
                           "walking_cycles": m.cycles, "walking_window": window}
    for name, values in (("advance", m.net_per_cycle), ("air_advance", m.air_per_cycle),
                         ("ground_advance", m.ground_per_cycle)):
        out[f"{name}_a_mm"], out[f"{name}_b_mm"] = (1e3 * v for v in values)
    out["air_a_pct"], out["air_b_pct"] = (100.0 * v for v in m.air_share)
    return out


def _pooled_cot(eps: list[EpisodeStats]) -> float:
    """Σ E / (M g Σ d) over the episodes (inf if they did not advance)."""
    d = sum(e.distance for e in eps)
    if d <= 1e-9:
        return math.inf
    return sum(e.energy for e in eps) / (eps[0].weight * d)


@functools.lru_cache(maxsize=16)
def _compass_start_cached(config_json: str) -> tuple[float, ...] | None:
    fp = passive_fixed_point(json.loads(config_json))
    return None if fp is None else tuple(fp.x[:4])


def compass_start(task_config: dict[str, Any]) -> np.ndarray | None:
    """The passive gait's section state when the env starts on it (init 'goswami')."""
    if task_config["init"] != "goswami":
        return None
    x = _compass_start_cached(json.dumps(task_config, sort_keys=True))
    if x is None:
        raise RuntimeError("init 'goswami': the passive compass gait of these parameters "
                           "was not found (Newton failed)")
    return np.array(x)


def section_of(ecfg, task_config: dict[str, Any]) -> Section | None:
    """The configured Poincaré section (None: chosen per trajectory)."""
    if ecfg.section == "auto":
        return None
    compass = task_config["gait"] == "compass"
    return Section(ecfg.section, ecfg.section_foot, relabel=compass)


def evaluate_policy(task_config: dict[str, Any], policy, ecfg,
                    stability: bool = True) -> tuple[Evaluation, list[Trajectory]]:
    """`ecfg.episodes` deterministic rollouts of `policy`, their statistics and gait."""
    trajs = rollout(task_config, policy, ecfg.episodes, ecfg.steps, ecfg.seed,
                    compass_start(task_config))
    section = section_of(ecfg, task_config)
    reports = [analyze_gait(task_config, tr, policy, section, ecfg.period_max, ecfg.tol,
                            ecfg.min_speed, ecfg.jacobian_eps, stability=False)
               for tr in trajs]
    found = [i for i, r in enumerate(reports) if r.found]
    best = found[0] if found else 0
    gait = reports[best]
    if found and stability:
        gait = analyze_gait(task_config, trajs[best], policy, section, ecfg.period_max,
                            ecfg.tol, ecfg.min_speed, ecfg.jacobian_eps, stability=True)
    ev = Evaluation(policy.name, [episode_stats(t, r) for t, r in zip(trajs, reports)], gait,
                    len(found), best)
    return ev, trajs


#: The open-loop optimum of the hip-impulse task (`training.optimal_regime`).
OPTIMAL_RECORD = Path(__file__).resolve().parents[1] / "docs" / "results" / "impulse_optimal.json"


def baseline_policies(names: list[str], task_config: dict[str, Any], seed: int):
    """The named baselines that apply to the task ("feedback": hip-impulse stepladder only,
    with its stance as the target opening; "optimal": the open-loop optimizer's cheapest
    schedule, when docs/results/impulse_optimal.json was searched on this task; "stepper": the
    contact-switched decorator controller, "periodic": the rest-gated one of the open-loop
    periodic gait, both for the decorator on leg B, target action)."""
    act_dim = 2 if task_config["actuation"] == "impulse" else 1
    out = []
    for n in names:
        if n == "zero":
            out.append(ZeroPolicy(act_dim))
        elif n == "random":
            out.append(RandomPolicy(act_dim, seed))
        elif n == "feedback" and act_dim == 2 and task_config["gait"] == "stepladder":
            out.append(OpeningFeedback(task_config["impulse_max"],
                                       alpha_star=task_config["stance_half_angle"]))
        elif n == "optimal" and act_dim == 2 and task_config["gait"] == "stepladder":
            from training.optimal_regime import load_schedule
            schedule = load_schedule(OPTIMAL_RECORD, task_config)
            if schedule is not None:
                out.append(schedule)
        elif (n in ("stepper", "periodic") and act_dim == 1
              and task_config.get("decorator_mount") == "leg_b"
              and task_config["decorator_action"] == "target"):
            from stepladder_env.analysis.stepper import PERIODIC

            out.append(DecoratorStepper(task_config["control_dt"], task_config["theta3_max"],
                                        PERIODIC if n == "periodic" else None, name=n))
    return out


def load_task_config(run_dir: Path) -> dict[str, Any]:
    return json.loads((Path(run_dir) / "task_config.json").read_text())


def evaluate_run(run_dir: str | Path, ecfg=None, baselines: bool = True,
                 model_file: str = "model.zip") -> dict[str, Evaluation]:
    """Evaluates the run's policy (and the configured baselines); writes the results."""
    from training.config import load

    run_dir = Path(run_dir)
    cfg = load(run_dir / "config.toml")
    ecfg = ecfg or cfg.evaluate
    task_cfg = load_task_config(run_dir)
    policy = load_policy(run_dir, cfg, task_cfg, model_file=model_file)
    results = {"ppo": evaluate_policy(task_cfg, policy, ecfg)[0]}
    if baselines:
        for b in baseline_policies(ecfg.baselines, task_cfg, ecfg.seed):
            results[b.name] = evaluate_policy(task_cfg, b, ecfg)[0]
    write_results(run_dir, results)
    return results


def write_results(out_dir: Path, results: dict[str, Evaluation]) -> None:
    rows = [ev.row() for ev in results.values()]
    data = {name: {"row": ev.row(), "gait": ev.gait.to_dict(), "gait_episode": ev.gait_episode,
                   "episodes": [asdict(e) for e in ev.episodes]} for name, ev in results.items()}
    (out_dir / "evaluation.json").write_text(json.dumps(data, indent=2, default=_json_default))
    (out_dir / "evaluation.md").write_text(markdown_table(rows, EVAL_COLUMNS) + "\n")


def _json_default(o):
    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, complex):
        return [o.real, o.imag]
    raise TypeError(type(o).__name__)


#: (column, header, format) of the evaluation table.
EVAL_COLUMNS = [
    ("policy", "policy", "{}"),
    ("distance", "distance [m]", "{:.3f}"),
    ("speed", "speed [m/s]", "{:.3f}"),
    ("cot", "CoT", "{:.3g}"),
    ("falls", "falls", "{}"),
    ("placements", "placements", "{:.0f}"),
    ("gait", "cyclic", "{}"),
    ("period", "period", "{}"),
    ("residual", "residual", "{:.1e}"),
    ("stride", "stride [m]", "{:.4f}"),
    ("stable", "stable", "{}"),
    ("max_multiplier", "max abs(λ)", "{:.3f}"),
    ("walking", "walking", "{}"),
    ("five_phase", "5-phase", "{}"),
    (("advance_a_mm", "advance_b_mm"), "advance A/B [mm/cycle]", "{:.2f}"),
    (("air_a_pct", "air_b_pct"), "air A/B [%]", "{:.0f}"),
]


def column_keys(columns) -> list[str]:
    """The row keys behind table columns (a column may show several, joined by '/')."""
    return [k for c, _, _ in columns for k in (c if isinstance(c, tuple) else (c,))]


def format_cell(value, fmt: str) -> str:
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return "–"
    if isinstance(value, bool):
        return "yes" if value else "no"
    try:
        return fmt.format(value)
    except (ValueError, TypeError):
        return str(value)


def markdown_table(rows: list[dict[str, Any]], columns) -> str:
    """Columns (key, header, format); a tuple key shows its values joined by '/'."""
    def cell(r, c, f):
        if isinstance(c, tuple):
            return "/".join(format_cell(r.get(k), f) for k in c)
        return format_cell(r.get(c), f)

    head = "| " + " | ".join(h for _, h, _ in columns) + " |"
    rule = "|" + "|".join("---" for _ in columns) + "|"
    body = ["| " + " | ".join(cell(r, c, f) for c, _, f in columns) + " |" for r in rows]
    return "\n".join([head, rule, *body])


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(prog="python -m training.evaluate", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("run_dir", nargs="?", help="a run directory of training.train")
    parser.add_argument("--config", help="config for --baselines-only (default: the run's)")
    parser.add_argument("--set", action="append", default=[], metavar="TABLE.KEY=VALUE")
    parser.add_argument("--baselines-only", action="store_true",
                        help="evaluate only the baselines of the config's env")
    parser.add_argument("--no-baselines", action="store_true")
    parser.add_argument("--model", default="model.zip", help="model file in the run dir")
    parser.add_argument("--episodes", type=int)
    parser.add_argument("--steps", type=int)
    parser.add_argument("--out", help="directory for the results (--baselines-only)")
    args = parser.parse_args(argv)
    from training.config import DEFAULT_CONFIG, load, validate_env

    overrides = list(args.set)
    if args.episodes:
        overrides.append(f"evaluate.episodes={args.episodes}")
    if args.steps:
        overrides.append(f"evaluate.steps={args.steps}")
    if args.baselines_only:
        cfg = load(args.config or DEFAULT_CONFIG, overrides)
        task_cfg = validate_env(cfg)
        results = {b.name: evaluate_policy(task_cfg, b, cfg.evaluate)[0]
                   for b in baseline_policies(cfg.evaluate.baselines, task_cfg, cfg.evaluate.seed)}
        if args.out:
            Path(args.out).mkdir(parents=True, exist_ok=True)
            write_results(Path(args.out), results)
    else:
        if not args.run_dir:
            parser.error("give a run directory or --baselines-only")
        cfg = load(Path(args.run_dir) / "config.toml", overrides)
        results = evaluate_run(args.run_dir, cfg.evaluate, baselines=not args.no_baselines,
                               model_file=args.model)
    for ev in results.values():
        print(ev.summary())
    print(markdown_table([ev.row() for ev in results.values()], EVAL_COLUMNS))


if __name__ == "__main__":
    main()
