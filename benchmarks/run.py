"""Runs every benchmark section and writes docs/benchmarks/{results.md, results.csv, *.png}.

    python -m benchmarks.run [--quick] [--skip-rust] [--out DIR]

Sections: 1 throughput (Rust batch alone via criterion, the Python paths, the peers),
2 work-precision of the integrator settings, 3 scaling and memory, 4 PPO training speed and
the env's share of it (with PPO's own ceiling), 5 the stepladder tasks' cost as a multiple of
the compass task's (side by side, random actions), 6 the optimizers' evaluations per second.
The tables are printed as markdown and saved with the machine description and date.
"""

from __future__ import annotations

import argparse
import csv
import math
import time
from pathlib import Path

from benchmarks import optimizers, ratios, throughput, training, work_precision
from benchmarks._timing import machine_description

ROOT = Path(__file__).resolve().parent.parent


def _fmt(x: float, digits: int = 3) -> str:
    if x is None or (isinstance(x, float) and math.isnan(x)):
        return "–"
    if isinstance(x, float) and math.isinf(x):
        return "∞"
    return f"{x:.{digits}g}" if abs(x) < 1e4 else f"{x:,.0f}"


def _table(header: list[str], rows: list[list[str]]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(lines)


PATH_ORDER = ["rust", "sim_advance", "core", "make_vec", "sb3", "sync_vector", "gym_acrobot",
              "envpool_acrobot", "scipy_reference"]


def throughput_tables(rows: list[dict], num_envs: list[int], threads: list[int]) -> str:
    out = []
    by = {(r["task"], r["path"], r["num_envs"], r["threads"]): r for r in rows
          if r["section"] == "throughput"}
    tasks = list(throughput.TASKS) + ["acrobot"]
    for task in tasks:
        header = ["path", "threads"] + [f"N={n}" for n in num_envs]
        body = []
        for path in PATH_ORDER:
            for th in threads:
                cells = [by.get((task, path, n, th)) for n in num_envs]
                if not any(cells):
                    continue
                body.append([path, str(th)] + [
                    _fmt(c["env_steps_per_s"]) if c else "–" for c in cells])
        if body:
            out.append(f"**{task}**: env-steps/s (median)\n\n" + _table(header, body))
    # Reset rate of the tasks (core path, 1 thread).
    body = []
    for task in throughput.TASKS:
        rates = [by.get((task, "core", n, threads[0]), {}).get("reset_rate") for n in num_envs]
        body.append([task] + [_fmt(r) if r is not None else "–" for r in rates])
    out.append("Failures (resets) per env-step, core path, 1 thread\n\n"
               + _table(["task"] + [f"N={n}" for n in num_envs], body))
    return "\n\n".join(out)


def overhead_table(rows: list[dict], n: int, threads: list[int]) -> str:
    """Python overhead at N = n: the time of each Python path's calls outside the Rust batch
    step, over the Rust step time, both from the same calls (the batch's `step_seconds`); and
    for comparison against separately timed references (other moments of the machine's load)."""
    by = {(r["task"], r["path"], r["num_envs"], r["threads"]): r for r in rows
          if r["section"] == "throughput"}
    body = []
    for task in throughput.TASKS:
        for th in threads:
            rust = by.get((task, "rust", n, th))
            core = by.get((task, "core", n, th))
            if not core:
                continue
            cells = [task, str(th)]
            for path in ("core", "make_vec", "sb3"):
                r = by.get((task, path, n, th))
                cells.append(_fmt(r["overhead_in_call"]) if r and "overhead_in_call" in r
                             else "–")
            r = by.get((task, "make_vec", n, th))
            cells.append(_fmt(r["s_per_batch_step"] / rust["s_per_batch_step"] - 1)
                         if (r and rust) else "–")
            sim = by.get((task, "sim_advance", n, th))
            cells.append(_fmt(core["s_per_batch_step"] / sim["s_per_batch_step"] - 1)
                         if sim else "–")
            body.append(cells)
    return (f"Python overhead at N = {n}: time outside the Rust batch step / time in it, in "
            "the same calls (target ≤ 0.10 for the vector env, make_vec); last two columns: "
            "against references timed separately (criterion in another process; "
            "Simulator.advance interleaved), which carry the machine's drift\n\n"
            + _table(["task", "threads", "core binding (in call)", "make_vec (in call)",
                      "sb3 VecEnv (in call)", "make_vec vs criterion rust",
                      "core vs Simulator.advance"], body))


def peer_table(rows: list[dict], num_envs: list[int], threads: list[int]) -> str:
    by = {(r["task"], r["path"], r["num_envs"], r["threads"]): r for r in rows
          if r["section"] == "throughput"}
    body = []
    for th in threads:
        for n in num_envs:
            ours = next((by[k] for k in [("compass_impulse", p, n, th) for p in
                                         ("make_vec", "sb3", "core")] if k in by), None)
            ep = by.get(("acrobot", "envpool_acrobot", n, th))
            gy = by.get(("acrobot", "gym_acrobot", n, 1))
            sync = by.get(("compass_impulse", "sync_vector", n, 1))
            if not ours:
                continue
            body.append([str(n), str(th), ours["path"],
                         _fmt(ep["ns_per_env_step"] / ours["ns_per_env_step"]) if ep else "–",
                         _fmt(gy["ns_per_env_step"] / ours["ns_per_env_step"]) if gy else "–",
                         _fmt(sync["ns_per_env_step"] / ours["ns_per_env_step"])
                         if sync else "–"])
    return ("Speed-up of CompassGait-v0 over the peers (peer ns per env-step / ours; > 1: "
            "ours faster; target ≥ 5 vs EnvPool). Ours: make_vec, else the SB3 VecEnv, else "
            "the bare binding, whichever ran\n\n"
            + _table(["N", "threads", "our path", "vs EnvPool Acrobot-v1", "vs gym Acrobot-v1 (sync)",
                      "vs SyncVectorEnv(CompassGait-v0)"], body))


def scaling_table(rows: list[dict], num_envs: list[int]) -> str:
    by = {(r["task"], r["path"], r["num_envs"], r["threads"]): r for r in rows
          if r["section"] == "throughput"}
    body = []
    for task in throughput.TASKS:
        for path in ("rust", "sim_advance", "core"):
            c1 = [by.get((task, path, n, 1)) for n in num_envs]
            c2 = [by.get((task, path, n, 2)) for n in num_envs]
            if not any(c1):
                continue
            body.append([task, path, "ns/env-step, 1 thread"]
                        + [_fmt(c["ns_per_env_step"]) if c else "–" for c in c1])
            body.append([task, path, "ns/env-step, 2 threads"]
                        + [_fmt(c["ns_per_env_step"]) if c else "–" for c in c2])
            body.append([task, path, "parallel efficiency t1/(2 t2)"] + [
                _fmt(a["s_per_batch_step"] / (2 * b["s_per_batch_step"])) if a and b else "–"
                for a, b in zip(c1, c2)])
    return ("Scaling: cost per env-step vs N and threads\n\n"
            + _table(["task", "path", "metric"] + [f"N={n}" for n in num_envs], body))


def memory_table(rows: list[dict]) -> str:
    body = [[str(r["num_envs"]), _fmt(r["rss_delta_bytes"] / 2**20), _fmt(r["bytes_per_env"])]
            for r in rows if r["section"] == "memory"]
    return ("Memory: RSS growth of a CompassGait TaskBatch after reset and one step\n\n"
            + _table(["N", "RSS delta [MiB]", "bytes per env"], body))


def wp_table(rows: list[dict]) -> str:
    body = []
    for r in rows:
        body.append([r["setting"] + (" **(default)**" if r["is_default"] else ""),
                     _fmt(r["state_err"]), _fmt(r["event_err_s"]), str(r["touchdowns"]),
                     _fmt(r["ns_per_control_step"]), _fmt(r["rel_spread"], 2),
                     "yes" if r["meets_target"] else "no"])
    return (f"Work–precision (compass gait from the Goswami fixed point; error vs dopri5 "
            f"rtol 1e-12; state = max |Δ(q, q̇)| at t = {work_precision.T_STATE:g} s; events = max "
            f"|Δt| of the touchdowns in [0, {work_precision.T_EVENTS:g}] s)\n\n"
            + _table(["setting", "state error", "event error [s]", "touchdowns",
                      "ns / control step", "IQR / median", "meets 1e-6 / 1e-7 s"], body))


def training_table(runs: list[dict]) -> str:
    body = [[r["env_id"], r["options"] or "–", str(r["num_envs"]), str(r["env_steps"]),
             _fmt(r["wall_s"]), _fmt(r["env_steps_per_s"]), _fmt(r["env_time_s"]),
             _fmt(r["env_share"]), _fmt(r["rust_share"]) if "rust_share" in r else "–",
             _fmt(r["overhead"]) if "overhead" in r else "–",
             f'{r["torch_threads"]} / {r["env_threads"]}']
            for r in runs]
    return ("Training: SB3 PPO with the default training config (`training/configs/"
            "default.toml`: PPO hyperparameters, VecNormalize, threads), built as "
            "`training.train` builds it; first row its env (the targets: env share ≤ 0.05, "
            "Python overhead ≤ 0.10 of the Rust step), second row the same with the env on 2 "
            "threads (a lone run: learner and env alternate), third row the config on "
            "CompassGait-v0; then the first two with the SB3 VecEnv's full info mode (training "
            "uses the lean one), and PPO's own ceiling (the same learner on a VecEnv that "
            "costs nothing). Rust step: the batch's `step_seconds` (physics and same-step "
            "resets); overhead: the rest of the env time, over it\n\n"
            + _table(["env", "options", "num_envs", "env-steps", "wall [s]", "env-steps/s",
                      "env time [s]", "env share of wall", "Rust step share of wall",
                      "Python overhead / Rust step", "torch / env threads"], body))


def plot(rows: list[dict], wp_rows: list[dict], out: Path, num_envs: list[int]) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    paths = []
    fig, ax = plt.subplots(figsize=(6.5, 4.5))
    for integ, marker in (("dopri5", "o"), ("rk4", "s")):
        for cap in (0.02, 0.05, None):
            pts = [r for r in wp_rows if r["integrator"] == integ
                   and (integ == "rk4" or (cap is not None and f"h_max={cap:g}" in r["setting"]))]
            if integ == "rk4" and cap is not None:
                continue
            if not pts:
                continue
            name = integ if integ == "rk4" else f"dopri5 h_max={cap:g}"
            ax.loglog([r["ns_per_control_step"] for r in pts], [r["state_err"] for r in pts],
                      marker=marker, label=f"{name}: state")
            ax.loglog([r["ns_per_control_step"] for r in pts], [r["event_err_s"] for r in pts],
                      marker=marker, linestyle="--", label=f"{name}: event time [s]")
    for r in wp_rows:
        if r["is_default"]:
            ax.scatter([r["ns_per_control_step"]] * 2, [r["state_err"], r["event_err_s"]], s=160,
                       facecolors="none", edgecolors="k", zorder=5, label="default")
    ax.axhline(work_precision.STATE_TOL, color="grey", lw=0.8)
    ax.axhline(work_precision.EVENT_TOL, color="grey", lw=0.8, ls="--")
    ax.set_xlabel("cost [ns per control step per walker, 256 walkers, 1 thread]")
    ax.set_ylabel("error vs dopri5 rtol 1e-12")
    ax.set_title("Work–precision, passive compass gait")
    ax.legend(fontsize=7)
    fig.tight_layout()
    p = out / "work_precision.png"
    fig.savefig(p, dpi=120)
    plt.close(fig)
    paths.append(p)

    fig, ax = plt.subplots(figsize=(6.5, 4.5))
    for (task, path, th), style in [
        (("compass_impulse", "rust", 1), "-o"), (("compass_impulse", "rust", 2), "-s"),
        (("compass_impulse", "make_vec", 1), "--o"), (("compass_impulse", "make_vec", 2), "--s"),
        (("compass_impulse", "sync_vector", 1), ":^"), (("acrobot", "gym_acrobot", 1), ":v"),
        (("acrobot", "envpool_acrobot", 1), "-.o"), (("acrobot", "envpool_acrobot", 2), "-.s"),
    ]:
        pts = sorted((r["num_envs"], r["env_steps_per_s"]) for r in rows
                     if r["section"] == "throughput" and r["task"] == task and r["path"] == path
                     and r["threads"] == th)
        if pts:
            ax.loglog(*zip(*pts), style, label=f"{task} {path} t{th}")
    ax.set_xlabel("num_envs")
    ax.set_ylabel("env-steps/s (median)")
    ax.set_title("Throughput")
    ax.legend(fontsize=7)
    fig.tight_layout()
    p = out / "throughput.png"
    fig.savefig(p, dpi=120)
    plt.close(fig)
    paths.append(p)
    return paths


def write_csv(rows: list[dict], path: Path) -> None:
    keys: list[str] = []
    for r in rows:
        keys += [k for k in r if k not in keys]
    with open(path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=keys)
        w.writeheader()
        w.writerows(rows)


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true",
                    help="smoke run, <= 1 min (plus any cargo build), N in {16, 1024}")
    ap.add_argument("--skip-rust", action="store_true", help="do not run the criterion bench")
    ap.add_argument("--out", type=Path, default=ROOT / "docs" / "benchmarks")
    args = ap.parse_args(argv)
    t_start = time.perf_counter()
    num_envs = [16, 1024] if args.quick else [1, 16, 256, 1024, 4096]
    threads = [1, 2]
    budget, repeats = (0.03, 3) if args.quick else (0.25, 7)
    args.out.mkdir(parents=True, exist_ok=True)
    machine = machine_description()
    sections: list[str] = []
    notes: list[str] = []
    header = "\n".join(f"- {k}: {v}" for k, v in machine.items())
    mode = "quick" if args.quick else "full"
    sections.append(f"# stepladder_env benchmarks ({mode} run)\n\n{header}\n\nMedians of "
                    f"{repeats} time-bounded repeats ({budget:g} s each) per cell; Python paths "
                    "interleaved per cell. The machine is shared: compare ratios in one run, "
                    "not absolute numbers across runs.")
    print(sections[0], flush=True)

    rows: list[dict] = []
    clock = [time.perf_counter()]

    def lap(name: str) -> None:
        now = time.perf_counter()
        notes.append(f"{name}: {now - clock[0]:.0f} s")
        clock[0] = now

    if not args.skip_rust:
        rust_rows, n = throughput.run_criterion(args.quick, num_envs)
        rows += rust_rows
        notes += n
    py_rows, n = throughput.measure_python_paths(num_envs, threads, budget, repeats,
                                                 sync_max_envs=256)
    rows += py_rows
    notes += n
    lap("Python throughput paths")
    notes.append("sync_vector (SyncVectorEnv over single CompassGait-v0 envs) runs for "
                 "N ≤ 256 and 1 thread (N single envs cost N Python calls per step); gym Acrobot-v1 is "
                 "single-threaded Python.")
    rows.append(throughput.measure_reference(budget * 2, repeats))
    for n_mem in ([16384] if args.quick else [1024, 16384, 65536]):
        rows.append(throughput.measure_memory(n_mem))
    lap("scipy reference and memory")
    control_dt = 0.05  # [s] the task default (TaskBatch.default_config()["control_dt"])
    wp_rows = work_precision.measure(control_dt, 3 if args.quick else 15)
    lap("work-precision")
    # PPO iterations of the default config (16 envs × 128 steps, 10 epochs each).
    iters = 2 if args.quick else 8
    train = [training.measure(iters), training.measure(iters, env_threads=2),
             training.measure(iters, "CompassGait-v0"),
             training.measure(iters, info_mode="full"),
             training.measure(iters, env_threads=2, info_mode="full"),
             training.measure_ceiling(iters)]
    lap("PPO training")
    ratio_rows = ratios.measure(rounds=3 if args.quick else 15, steps=10 if args.quick else 20)
    bandwidth_rows = ratios.bandwidth(num_envs=64 if args.quick else 256)
    lap("stepladder/compass ratios")
    opt_rows = [optimizers.measure(generations=1 if args.quick else 3)]
    lap("optimizers")

    ref = next(r for r in rows if r["path"] == "scipy_reference")
    core1 = next((r for r in rows if r["path"] == "core" and r["task"] == "compass_impulse"
                  and r["num_envs"] == 1 and r["threads"] == 1), None)
    sections.append("## 1. Throughput\n\n" + throughput_tables(rows, num_envs, threads))
    ref_line = (f"scipy reference (`_reference.simulate_swing`, one 0.05 s passive swing, "
                f"DOP853 rtol 1e-8): {_fmt(ref['ns_per_env_step'] / 1e3)} µs per env-step, "
                f"{_fmt(ref['env_steps_per_s'])} env-steps/s")
    if core1:
        ref_line += (f"; {_fmt(ref['ns_per_env_step'] / core1['ns_per_env_step'])}× the cost of "
                     "one CompassGait env stepped through `_core.TaskBatch` (N = 1)")
    sections.append(ref_line + ".")
    sections.append(overhead_table(rows, 1024, threads))
    sections.append(peer_table(rows, num_envs, threads))
    best = work_precision.recommend(wp_rows)
    rec = ("Cheapest setting meeting 1e-6 in state and 1e-7 s in event times: "
           + (f"**{best['setting']}** ({_fmt(best['ns_per_control_step'])} ns per control step; "
              f"state error {_fmt(best['state_err'])}, event error {_fmt(best['event_err_s'])} s)"
              if best else "none"))
    sections.append("## 2. Work–precision\n\n" + wp_table(wp_rows) + "\n\n" + rec
                    + f" (control_dt = {control_dt} s; costs are medians of round-robin "
                    "repeats; settings whose costs differ by less than the IQR are a tie).")
    sections.append("## 3. Scaling and memory\n\n" + scaling_table(rows, num_envs) + "\n\n"
                    + memory_table(rows))
    sections.append("## 4. Training\n\n" + training_table(train))
    sections.append("## 5. The stepladder tasks vs the compass task\n\n"
                    + ratios.table(ratio_rows, _fmt) + "\n\n"
                    + ratios.bandwidth_table(bandwidth_rows, _fmt))
    sections.append("## 6. Optimizers\n\n" + optimizers.table(opt_rows, _fmt))
    rows += wp_rows + train + ratio_rows + bandwidth_rows + opt_rows
    write_csv(rows, args.out / "results.csv")
    plots = plot(rows, wp_rows, args.out, num_envs)
    notes.append(f"total time {time.perf_counter() - t_start:.0f} s")
    sections.append("## Notes\n\n" + "\n".join(f"- {x}" for x in notes))
    text = "\n\n".join(sections) + "\n"
    (args.out / "results.md").write_text(text)
    print("\n\n".join(sections[1:]))
    print(f"\nwrote {args.out / 'results.md'}, {args.out / 'results.csv'}, "
          + ", ".join(str(p) for p in plots))


if __name__ == "__main__":
    main()
