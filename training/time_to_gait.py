"""Time to a gait: the wall time of training after which the evaluator first sees the gait the
run ends with.

Training keeps a checkpoint every ``run.checkpoint_freq`` env steps and, beside them,
``checkpoints/clock.json``: the env steps and the wall time since ``learn()`` began at each
one. Each checkpoint's policy is rolled out like the final one (one episode of the
evaluator's, seed and length as in [evaluate], no stability) and its gait compared with the
final evaluation's: the same verdict (cyclic or not), the same period, the same §9 label, and
a stride (or, without a period, a speed) within ``MATCH`` of the final one. The first
checkpoint that matches gives the time; when none does, the time is the whole training's.
"""

from __future__ import annotations

import dataclasses
import json
import math
import re
from pathlib import Path
from typing import Any

#: Relative tolerance on stride and speed for "the same gait" [–].
MATCH = 0.1
CLOCK_FILE = "clock.json"


def same_gait(row: dict[str, Any], final: dict[str, Any]) -> bool:
    """Whether an evaluation row shows the final row's gait (see the module docstring)."""
    if bool(row.get("gait")) != bool(final.get("gait")) or row.get("walking") != final.get("walking"):
        return False
    if final.get("gait"):
        if row.get("period") != final.get("period"):
            return False
        key = "stride"
    else:
        key = "speed"
    a, b = row.get(key), final.get(key)
    if a is None or b is None or not (math.isfinite(a) and math.isfinite(b)):
        return a == b
    return abs(a - b) <= MATCH * max(abs(b), 1e-6)


def checkpoints(run_dir: Path) -> list[tuple[int, float, Path, Path]]:
    """(env steps, wall s, model, VecNormalize stats) of the run's checkpoints, in order."""
    folder = run_dir / "checkpoints"
    clock_path = folder / CLOCK_FILE
    if not clock_path.exists():
        return []
    clock = {int(k): v for k, v in json.loads(clock_path.read_text()).items()}
    out = []
    for model in folder.glob("ppo_*_steps.zip"):
        m = re.fullmatch(r"ppo_(\d+)_steps\.zip", model.name)
        if m is None:
            continue
        steps = int(m.group(1))
        stats = folder / f"ppo_vecnormalize_{steps}_steps.pkl"
        if steps in clock:
            out.append((steps, clock[steps], model, stats))
    return sorted(out)


def time_to_gait(run_dir: str | Path, cfg, final_row: dict[str, Any], train_wall_s: float
                 ) -> dict[str, Any]:
    """``{"gait_at_s", "gait_at_steps", "checkpoints"}``: when the final gait was first seen."""
    from training.evaluate import evaluate_policy, load_task_config
    from training.policies import load_policy

    run_dir = Path(run_dir)
    task = load_task_config(run_dir)
    ecfg = dataclasses.replace(cfg.evaluate, episodes=1)
    tried = 0
    for steps, wall, model, stats in checkpoints(run_dir):
        policy = load_policy(run_dir, cfg, task, model_file=str(model.relative_to(run_dir)),
                             stats_file=str(stats.relative_to(run_dir)))
        ev, _ = evaluate_policy(task, policy, ecfg, stability=False)
        tried += 1
        if same_gait(ev.row(), final_row):
            return {"gait_at_s": wall, "gait_at_steps": steps, "checkpoints": tried}
    return {"gait_at_s": train_wall_s, "gait_at_steps": cfg.run.total_timesteps,
            "checkpoints": tried}
