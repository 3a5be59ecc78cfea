"""Section 5: the stepladder tasks' cost per env-step as a multiple of the compass task's.

Issue 18's operating point: ``gymnasium.make_vec`` (the native vector env, NEXT_STEP
autoreset), 1024 envs, 2 threads, the envs' defaults (control_dt 0.05 s), uniform random
actions over the whole action box, with the resets they cause. All tasks live in one process
and are stepped in turns, A B C D A B C D ..., each turn a fixed number of steps; each round
gives one ratio per task (its ns per env-step over the compass task's in the same round), and
the table reports the median and range of those ratios over the rounds. Absolute numbers move
with the machine's load; ratios taken so do not (much).

Also per task: the binding's share (time outside the Rust step over the time in it, from
``TaskBatch.step_seconds`` in the same calls) and the failures (resets) per env-step.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

#: Task label: registered id and env options. The first is the reference every ratio is
#: taken against. The last is the leg-B decorator task integrated by DOP853 (-v2).
TASKS: dict[str, tuple[str, dict[str, Any]]] = {
    "compass": ("CompassGait-v0", {}),
    "impulse": ("StepladderImpulse-v0", {}),
    "decorator_hip": ("StepladderDecorator-v0", {}),
    "decorator_leg_b": ("StepladderDecorator-v1", {}),
    "decorator_leg_b_dop853": ("StepladderDecorator-v2", {}),
}

#: The issue's targets: the task's cost per env-step at most this multiple of the compass's.
TARGETS = {"impulse": 1.5, "decorator_leg_b": 2.0, "decorator_leg_b_dop853": 2.0}

#: The decorator drive's bandwidths of the bandwidth table [rad/s] (the tasks' default: 15).
OMEGAS = (2.0, 3.75, 7.5, 15.0, 30.0)


def measure(num_envs: int = 1024, threads: int = 2, rounds: int = 15, steps: int = 20,
            seed: int = 0) -> list[dict[str, Any]]:
    """One row per task: ns per env-step (median over rounds), its ratio to the compass task
    (median, min, max of the per-round ratios), the binding's overhead and the reset rate."""
    import warnings

    import gymnasium as gym

    import stepladder_env  # noqa: F401 (registers the ids)

    envs = {}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # make_vec's deprecation note on the -v0 decorator id
        for label, (env_id, options) in TASKS.items():
            env = gym.make_vec(env_id, num_envs=num_envs, vectorization_mode="vector_entry_point",
                               num_threads=threads, **options)
            env.reset(seed=seed)
            envs[label] = env
    rng = np.random.default_rng(seed)
    per_round: dict[str, list[float]] = {label: [] for label in TASKS}
    rust_s = {label: 0.0 for label in TASKS}
    call_s = {label: 0.0 for label in TASKS}
    ended = {label: 0 for label in TASKS}
    for r in range(rounds + 1):  # round 0 warms up (page faults, thread wake-up)
        for label, env in envs.items():
            actions = [rng.uniform(-1, 1, env.action_space.shape).astype(np.float32)
                       for _ in range(steps)]
            batch = env.unwrapped._batch
            flags = []  # counted after the timed loop: the benchmark's own work, not the env's
            rust0 = batch.step_seconds
            t0 = time.perf_counter()
            for a in actions:
                _, _, terminated, truncated, _ = env.step(a)
                flags.append((terminated, truncated))
            dt = time.perf_counter() - t0
            if r:
                per_round[label].append(dt / (steps * num_envs))
                call_s[label] += dt
                rust_s[label] += batch.step_seconds - rust0
                ended[label] += sum(int(te.sum() + tr.sum()) for te, tr in flags)
    for env in envs.values():
        env.close()
    ref = np.array(per_round["compass"])
    rows = []
    for label, (env_id, options) in TASKS.items():
        cost = np.array(per_round[label])
        ratios = cost / ref
        rows.append({
            "section": "ratios", "task": label, "env_id": env_id,
            "options": " ".join(f"{k}={v}" for k, v in options.items()), "path": "make_vec",
            "num_envs": num_envs, "threads": threads, "rounds": rounds, "steps_per_round": steps,
            "ns_per_env_step": float(np.median(cost) * 1e9),
            "ratio_median": float(np.median(ratios)), "ratio_min": float(ratios.min()),
            "ratio_max": float(ratios.max()),
            "target_ratio": TARGETS.get(label),
            "overhead_in_call": (call_s[label] - rust_s[label]) / rust_s[label],
            "reset_rate": ended[label] / (rounds * steps * num_envs),
        })
    return rows


def bandwidth(num_envs: int = 256, steps: int = 40, seed: int = 0) -> list[dict[str, Any]]:
    """Flow evaluations per env-step of the leg-B decorator task (-v1: DOPRI5, -v2: DOP853)
    for drive bandwidths ω of `OMEGAS`, and of the compass task, under the ratio table's
    random actions: the integrator's work, which the decorator's drive sets, machine-free."""
    import warnings

    import gymnasium as gym

    import stepladder_env  # noqa: F401 (registers the ids)

    def evaluations(env_id: str, **options: Any) -> tuple[float, float]:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            env = gym.make_vec(env_id, num_envs=num_envs, vectorization_mode="vector_entry_point",
                               num_threads=1, **options)
        env.reset(seed=seed)
        rng = np.random.default_rng(seed)
        batch = env.unwrapped._batch
        e0, ended = batch.flow_evaluations, 0
        for _ in range(steps):
            _, _, terminated, truncated, _ = env.step(
                rng.uniform(-1, 1, env.action_space.shape).astype(np.float32))
            ended += int(terminated.sum() + truncated.sum())
        per_step = (batch.flow_evaluations - e0) / (steps * num_envs)
        env.close()
        return per_step, ended / (steps * num_envs)

    compass, compass_resets = evaluations("CompassGait-v0")
    rows = [{"section": "bandwidth", "env_id": "CompassGait-v0", "drive_omega": None,
             "num_envs": num_envs, "evaluations_per_step": compass, "ratio": 1.0,
             "reset_rate": compass_resets}]
    for omega in OMEGAS:
        for env_id in ("StepladderDecorator-v1", "StepladderDecorator-v2"):
            e, resets = evaluations(env_id, drive_omega=omega)
            rows.append({"section": "bandwidth", "env_id": env_id, "drive_omega": omega,
                         "num_envs": num_envs, "evaluations_per_step": e, "ratio": e / compass,
                         "reset_rate": resets})
    return rows


def bandwidth_table(rows: list[dict[str, Any]], fmt) -> str:
    by = {(r["drive_omega"], r["env_id"]): r for r in rows}
    compass = by[(None, "CompassGait-v0")]
    body = []
    for omega in sorted({r["drive_omega"] for r in rows if r["drive_omega"] is not None}):
        v1, v2 = by[(omega, "StepladderDecorator-v1")], by[(omega, "StepladderDecorator-v2")]
        body.append([f"{omega:g}" + (" (default)" if omega == 15.0 else "")]
                    + [f'{r["evaluations_per_step"]:.1f} ({r["ratio"]:.2f}×)' for r in (v1, v2)]
                    + [fmt(v1["reset_rate"])])
    header = ["drive ω [rad/s]", "-v1 (DOPRI5): flow evaluations per env-step (× compass)",
              "-v2 (DOP853)", "resets per env-step (-v1)"]
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(b) + " |" for b in body]
    return (f"The decorator drive's bandwidth sets the decorator tasks' cost: flow evaluations "
            f"per env-step of the leg-B task under the same random targets for drive "
            f"bandwidths ω (θ̈3 = ω²(θ3* − θ3) − 2ωθ̇3), against CompassGait-v0's "
            f"{compass['evaluations_per_step']:.1f} (make_vec, {compass['num_envs']} envs, rtol 1e-8)"
            "\n\n" + "\n".join(lines))


def table(rows: list[dict[str, Any]], fmt) -> str:
    body = []
    for r in rows:
        target = r.get("target_ratio")
        met = "–" if target is None else ("yes" if r["ratio_max"] <= target else
                                          "median only" if r["ratio_median"] <= target else "no")
        name = r["env_id"] + (f' ({r["options"]})' if r.get("options") else "")
        body.append([name, fmt(r["ns_per_env_step"]),
                     f'{r["ratio_median"]:.2f} ({r["ratio_min"]:.2f}–{r["ratio_max"]:.2f})',
                     "–" if target is None else f"≤ {target:g}", met,
                     fmt(r["overhead_in_call"]), fmt(r["reset_rate"])])
    r0 = rows[0]
    header = ["task", "ns per env-step (median)", "× CompassGait-v0: median (range)", "target",
              "met", "Python overhead / Rust step", "resets per env-step"]
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(b) + " |" for b in body]
    return (f"Stepladder tasks vs the compass task (`make_vec`, {r0['num_envs']} envs, "
            f"{r0['threads']} threads, control_dt 0.05 s, uniform random actions over the whole "
            f"box, autoreset; the tasks stepped in turns, {r0['rounds']} rounds of "
            f"{r0['steps_per_round']} steps, one ratio per round)\n\n" + "\n".join(lines))


if __name__ == "__main__":
    import argparse

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=15)
    ap.add_argument("--steps", type=int, default=20)
    ap.add_argument("--threads", type=int, default=2)
    args = ap.parse_args()
    print(table(measure(rounds=args.rounds, steps=args.steps, threads=args.threads),
                lambda x: f"{x:.3g}"))
