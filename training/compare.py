"""The decorator's gaits side by side: where each foot is, over time, on the same ground.

    python -m training.compare docs/results/decorator --out docs/results/decorator_gaits.png

Four panels, each from the evaluator's first noisy start (``evaluate.seed``) at the control
rate on the closed loop (`training.closed_loop`), the feet's positions along the ground s_A(t),
s_B(t) (a step is a rise of one curve; a slide, a slope while the foot is on the ground):

1. the rest-gated stepper (`stepper.PERIODIC`) with the decorator on the hip pin
   (`StepladderDecorator-v0`'s physics, MODEL.md §2);
2. the same controller on leg B (`-v1`, MODEL.md §8): the open-loop periodic gait's controller;
3. the contact-switched stepper (`stepper.DEFAULT`) on leg B;
4. the trained policy of a run on `StepladderStepper-v0` (the run directory given).

Each title has the §9 label and the episode's outcome, measured by the evaluator's own
functions on the same rollout.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

import numpy as np

from stepladder_env.analysis.stepper import PERIODIC
from training.closed_loop import Trajectory, geometry_of, rollout
from training.config import load
from training.gait import analyze_gait
from training.policies import DecoratorStepper, load_policy


def feet_track(config: dict[str, Any], traj: Trajectory) -> tuple[np.ndarray, np.ndarray]:
    """(t, (K+1, 2) s_A, s_B) of a trajectory at its decision instants [s, m]."""
    geo = geometry_of(config)
    q = np.asarray(traj.q)
    return np.asarray(traj.t), np.stack([geo.along(q[:, 0:2]), geo.along(geo.foot_b(q))], axis=1)


def gaits(run_dir: Path) -> list[tuple[str, dict[str, Any], Any]]:
    """(title, task config, policy) of the four panels."""
    cfg = load(run_dir / "config.toml")
    task = json.loads((run_dir / "task_config.json").read_text())
    if task.get("decision") != "cycle":
        raise ValueError(f"{run_dir}: not a run on StepladderStepper-v0 (decision 'cycle')")
    control = {**task, "decision": "clock"}  # the same loop, the controllers at the control rate
    hip = {**control, "decorator_mount": "hip"}
    dt, th = control["control_dt"], control["theta3_max"]
    return [
        ("periodic stepper, hip pin", hip, DecoratorStepper(dt, th, PERIODIC, name="periodic")),
        ("periodic stepper, leg B (open loop)", control, DecoratorStepper(dt, th, PERIODIC, name="periodic")),
        ("contact-switched stepper, leg B", control, DecoratorStepper(dt, th)),
        ("PPO per cycle, leg B", task, load_policy(run_dir, cfg, task)),
    ]


def plot(run_dir: Path, out: Path, seconds: float = 60.0) -> list[dict[str, Any]]:
    """Draws the panels into `out`; returns each panel's numbers."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    cfg = load(run_dir / "config.toml")
    panels = gaits(run_dir)
    fig, axes = plt.subplots(1, len(panels), figsize=(4 * len(panels), 3.4), sharex=True, sharey=True)
    summary = []
    for ax, (title, config, policy) in zip(axes, panels):
        traj = rollout(config, policy, 1, round(seconds / config["control_dt"]), cfg.evaluate.seed)[0]
        rep = analyze_gait(config, traj, policy, None, cfg.evaluate.period_max, cfg.evaluate.tol,
                           cfg.evaluate.min_speed, stability=False)
        t, s = feet_track(config, traj)
        ax.plot(t, s[:, 0], color="tab:blue", label="foot A")
        ax.plot(t, s[:, 1], color="tab:orange", label="foot B")
        label = rep.walking.label if rep.walking else "–"
        end = "no fall" if not traj.failed else f"{traj.status} at {traj.duration:.1f} s"
        ax.set_title(f"{title}\n{label}, {traj.distance:.2f} m, {end}", fontsize=9)
        ax.set_xlabel("t [s]")
        summary.append({"panel": title, "walking": label, "distance": traj.distance,
                        "status": traj.status, "duration": traj.duration})
    axes[0].set_ylabel("foot position along the ground [m]")
    axes[0].legend(loc="upper left", fontsize=8)
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=100)
    plt.close(fig)
    return summary


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(prog="python -m training.compare", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("run_dir", help="a run on StepladderStepper-v0 (e.g. docs/results/decorator)")
    parser.add_argument("--out", default="decorator_gaits.png")
    parser.add_argument("--seconds", type=float, default=60.0)
    args = parser.parse_args(argv)
    try:
        rows = plot(Path(args.run_dir), Path(args.out), args.seconds)
    except (ValueError, FileNotFoundError) as err:
        parser.error(str(err))
    for r in rows:
        print(f"{r['panel']}: {r['walking']}, {r['distance']:.2f} m, {r['status']} after "
              f"{r['duration']:.1f} s")
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
