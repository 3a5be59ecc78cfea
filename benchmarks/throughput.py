"""Section 1 (env throughput) and 3 (scaling, memory): env-steps/s of every path and peer.

Paths, for the three registered tasks at their registered defaults:

- ``rust``: the Rust batch alone, ``TaskBatch::step`` in the criterion bench
  ``benches/batch.rs`` (group ``throughput``), run by :func:`run_criterion`;
- ``core``: ``stepladder_env._core.TaskBatch.step`` from Python (the binding, no wrapper);
- ``make_vec``: ``gymnasium.make_vec(id)``, the package's native vector env;
- ``sb3``: ``stepladder_env.sb3.StepladderVecEnv``;
- ``sync_vector``: gymnasium's ``SyncVectorEnv`` over N single envs (the peer a user gets
  from ``make_vec(..., vectorization_mode="sync")``).

Peers: gymnasium ``Acrobot-v1`` (pure Python, SyncVectorEnv), EnvPool ``Acrobot-v1`` (if it
imports) and the scipy reference walker (``stepladder_env._reference``, one env).

For one (task, N, threads) all Python paths are built first and then timed in turns, A B C
A B C ..., so a burst of load from the other users of the machine hits all of them alike.
"""

from __future__ import annotations

import json
import os
import subprocess
import time
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np

from benchmarks._timing import median, time_steps

ROOT = Path(__file__).resolve().parent.parent

#: Registered id, the criterion label of the same task, action amplitude (0: zero action).
TASKS = {
    "compass_impulse": ("CompassGait-v0", 0.0),
    "stepladder_impulse": ("StepladderImpulse-v0", 0.1),
    "stepladder_decorator": ("StepladderDecorator-v0", 0.1),
}


def task_config(env_id: str) -> dict[str, Any]:
    """The TaskBatch config the registered id uses (its class's task defaults)."""
    from stepladder_env import envs

    cls = {
        "CompassGait-v0": envs.CompassGaitEnv,
        "StepladderImpulse-v0": envs.StepladderImpulseEnv,
        "StepladderDecorator-v0": envs.StepladderDecoratorEnv,
    }[env_id]
    return dict(cls.task_defaults)


def _action_pool(n: int, act_dim: int, amplitude: float, k: int = 8) -> list[np.ndarray]:
    """k pre-drawn action batches U(−amplitude, amplitude), cycled so drawing costs nothing."""
    rng = np.random.default_rng(0)
    return [
        rng.uniform(-amplitude, amplitude, (n, act_dim)).astype(np.float32) for _ in range(k)
    ]


class _Cycle:
    def __init__(self, items: list[Any]) -> None:
        self.items, self.i = items, 0

    def __call__(self) -> Any:
        self.i = (self.i + 1) % len(self.items)
        return self.items[self.i]


def _batch_of(env: Any) -> Any:
    """The `_core.TaskBatch` under a make_vec or SB3 env."""
    return getattr(env, "unwrapped", env)._batch


def _core_stepper(env_id: str, n: int, threads: int, amplitude: float, stats: dict[str, int]):
    from stepladder_env import _core

    batch = _core.TaskBatch(task_config(env_id), n, 0, threads)
    batch.reset()
    actions = _Cycle(_action_pool(n, batch.act_dim, amplitude))

    def step() -> None:
        _, _, terminated, _ = batch.step(actions())
        stats["env_steps"] += n
        k = int(terminated.sum())
        if k:
            stats["resets"] += k
            batch.reset(mask=terminated)

    return step, batch


def _sim_advance_stepper(n: int, threads: int):
    """The physics of the compass task without the task layer: Simulator.advance(0.05 s) of
    n passive walkers from the Goswami fixed point (they keep walking). Interleaved with the
    binding's TaskBatch.step, the difference is the cost of observation, reward and the info
    arrays, measured side by side (criterion's Rust-alone numbers come from another process
    at another moment of the machine's load)."""
    from stepladder_env import _core

    sim = _core.Simulator(_core.Params.preset("goswami"), n, gait="compass",
                          num_threads=threads)
    q0 = np.array([0.0, 0.0, -0.2187, 0.3234, 0.0])
    qd0 = np.array([0.0, 0.0, 1.0918, 0.3772, 0.0])
    sim.set_state("A", np.tile(q0, (n, 1)), np.tile(qd0, (n, 1)))
    return (lambda: sim.advance(0.05)), sim


def _make_vec_stepper(env_id: str, n: int, threads: int, amplitude: float):
    import gymnasium as gym

    env = gym.make_vec(env_id, num_envs=n, vectorization_mode="vector_entry_point",
                       num_threads=threads)
    env.reset(seed=0)
    actions = _Cycle(_action_pool(n, env.single_action_space.shape[0], amplitude))
    return (lambda: env.step(actions())), env


def _sb3_stepper(env_id: str, n: int, threads: int, amplitude: float):
    from stepladder_env.sb3 import StepladderVecEnv

    env = StepladderVecEnv(env_id, num_envs=n, seed=0, num_threads=threads)
    env.reset()
    actions = _Cycle(_action_pool(n, env.action_space.shape[0], amplitude))
    return (lambda: env.step(actions())), env


def _sync_stepper(env_id: str, n: int, amplitude: float):
    import gymnasium as gym

    env = gym.make_vec(env_id, num_envs=n, vectorization_mode="sync")
    env.reset(seed=0)
    actions = _Cycle(_action_pool(n, env.single_action_space.shape[0], amplitude))
    return (lambda: env.step(actions())), env


def _acrobot_gym_stepper(n: int):
    import gymnasium as gym

    env = gym.make_vec("Acrobot-v1", num_envs=n, vectorization_mode="sync")
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    actions = _Cycle([rng.integers(0, 3, n) for _ in range(8)])
    return (lambda: env.step(actions())), env


def _acrobot_envpool_stepper(n: int, threads: int):
    import envpool

    env = envpool.make_gymnasium("Acrobot-v1", num_envs=n, batch_size=n, num_threads=threads,
                                 seed=0)
    env.reset()
    rng = np.random.default_rng(0)
    actions = _Cycle([rng.integers(0, 3, n).astype(np.int32) for _ in range(8)])
    return (lambda: env.step(actions())), env


def envpool_available() -> str | None:
    """None if EnvPool imports, else the reason (for the skip note)."""
    try:
        import envpool  # noqa: F401
    except Exception as e:  # any import failure means "skip", with its message
        return f"envpool not importable ({type(e).__name__}: {e}); `pip install envpool` to add it"
    return None


def measure_python_paths(num_envs: list[int], threads_list: list[int], budget_s: float,
                         repeats: int, sync_max_envs: int) -> tuple[list[dict], list[str]]:
    """Rows (task, path, N, threads, env_steps_per_s, ...) for every Python path and peer."""
    rows: list[dict] = []
    notes: list[str] = []
    broken: set[str] = set()
    envpool_note = envpool_available()
    if envpool_note:
        notes.append(envpool_note)
    for task, (env_id, amplitude) in TASKS.items():
        for n in num_envs:
            for threads in threads_list:
                stats = {"env_steps": 0, "resets": 0}
                core_step, core_batch = _core_stepper(env_id, n, threads, amplitude, stats)
                paths = {"core": core_step}
                builders = {
                    "make_vec": partial(_make_vec_stepper, env_id, n, threads, amplitude),
                    "sb3": partial(_sb3_stepper, env_id, n, threads, amplitude),
                }
                if threads == threads_list[0] and n <= sync_max_envs:
                    builders["sync_vector"] = partial(_sync_stepper, env_id, n, amplitude)
                if task == "compass_impulse":  # the peers, once per (N, threads)
                    builders["sim_advance"] = partial(_sim_advance_stepper, n, threads)
                    if threads == threads_list[0]:
                        builders["gym_acrobot"] = partial(_acrobot_gym_stepper, n)
                    if envpool_note is None:
                        builders["envpool_acrobot"] = partial(_acrobot_envpool_stepper, n,
                                                              threads)
                batches = {"core": core_batch}
                for name, build in builders.items():
                    if name in broken:
                        continue
                    # The Python package is developed alongside: a path that does not build
                    # or step is skipped with its error, the other paths still run.
                    try:
                        step, obj = build()
                        step()
                        paths[name] = step
                        if name in ("make_vec", "sb3"):
                            batches[name] = _batch_of(obj)
                    except Exception as e:
                        broken.add(name)
                        notes.append(f"{name} skipped ({env_id}, N={n}, threads={threads}): "
                                     f"{type(e).__name__}: {e}")
                times: dict[str, list[float]] = {p: [] for p in paths}
                # Python paths over a TaskBatch: the share of each call outside the Rust step,
                # from the batch's own clock in the very calls timed (immune to load drifts).
                in_rust = {p: [0.0, 0.0] for p in batches}
                for _ in range(repeats):
                    for p, step in paths.items():
                        r0 = batches[p].step_seconds if p in batches else 0.0
                        t0 = time.perf_counter()
                        times[p].append(time_steps(step, budget_s))
                        if p in batches:
                            in_rust[p][0] += time.perf_counter() - t0
                            in_rust[p][1] += batches[p].step_seconds - r0
                for p, ts in times.items():
                    per_batch = median(ts)
                    row = {
                        "section": "throughput", "task": task if "acrobot" not in p else
                        "acrobot", "path": p, "num_envs": n,
                        "threads": threads if p not in ("sync_vector", "gym_acrobot") else 1,
                        "s_per_batch_step": per_batch, "env_steps_per_s": n / per_batch,
                        "ns_per_env_step": per_batch / n * 1e9, "repeats": len(ts),
                        "rel_spread": (max(ts) - min(ts)) / per_batch,
                    }
                    if p == "core":
                        row["reset_rate"] = stats["resets"] / max(stats["env_steps"], 1)
                    if p in in_rust and in_rust[p][1] > 0:
                        wall, rust = in_rust[p]
                        row["overhead_in_call"] = (wall - rust) / rust
                    rows.append(row)
    return rows, notes


def measure_reference(budget_s: float, repeats: int) -> dict:
    """Per-step cost of the scipy reference: one passive 0.05 s swing from the Goswami point."""
    from stepladder_env import _reference as ref

    p = ref.PRESETS["goswami"]
    q0 = np.array([0.0, 0.0, -0.2187, 0.3234, 0.0])
    qd0 = np.array([0.0, 0.0, 1.0918, 0.3772, 0.0])

    def step() -> None:
        ref.simulate_swing(p, q0, qd0, "A", 0.05, rtol=1e-8, atol=1e-9)

    ts = [time_steps(step, budget_s) for _ in range(repeats)]
    t = median(ts)
    return {"section": "throughput", "task": "compass_impulse", "path": "scipy_reference",
            "num_envs": 1, "threads": 1, "s_per_batch_step": t, "env_steps_per_s": 1 / t,
            "ns_per_env_step": t * 1e9, "repeats": repeats,
            "rel_spread": (max(ts) - min(ts)) / t}


_MEMORY_PROBE = """
import gc, sys
import numpy as np
from benchmarks._timing import rss_bytes
from benchmarks.throughput import task_config
from stepladder_env import _core
n = int(sys.argv[1])
probe = _core.TaskBatch(task_config("CompassGait-v0"), 1, 0, 1)  # load and warm the module
probe.reset(); probe.step(np.zeros((1, 2))); del probe; gc.collect()
before = rss_bytes()
batch = _core.TaskBatch(task_config("CompassGait-v0"), n, 0, 1)
batch.reset()
out = batch.step(np.zeros((n, batch.act_dim)))
print(rss_bytes() - before)
"""


def measure_memory(n: int) -> dict:
    """RSS growth per env of a compass TaskBatch of n envs after reset and one step, in a fresh
    interpreter (in this one, memory freed by earlier benchmarks would be reused)."""
    import sys

    proc = subprocess.run([sys.executable, "-c", _MEMORY_PROBE, str(n)], cwd=ROOT,
                          capture_output=True, text=True, check=True)
    delta = int(proc.stdout.strip().splitlines()[-1])
    return {"section": "memory", "task": "compass_impulse", "path": "core", "num_envs": n,
            "threads": 1, "rss_delta_bytes": delta, "bytes_per_env": delta / n}


def run_criterion(quick: bool, num_envs: list[int]) -> tuple[list[dict], list[str]]:
    """Runs the criterion group `throughput` with short times; rows from estimates.json."""
    warm, meas = ("0.1", "0.2") if quick else ("0.5", "1.5")
    ns = "|".join(str(n) for n in num_envs)
    filt = f"^throughput/.*/n({ns})/threads"
    env = dict(os.environ)
    cargo_bin = Path.home() / ".cargo" / "bin"
    env["PATH"] = f"{cargo_bin}:{env.get('PATH', '')}"
    cmd = ["cargo", "bench", "--bench", "batch", "--", filt, "--warm-up-time", warm,
           "--measurement-time", meas, "--nresamples", "1000", "--noplot"]
    t0, wall0 = time.perf_counter(), time.time()
    proc = subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True, check=False)
    notes = [f"criterion: `{' '.join(cmd)}` took {time.perf_counter() - t0:.0f} s"]
    if proc.returncode != 0:
        notes.append(f"criterion failed (rc {proc.returncode}): {proc.stderr.strip()[-500:]}")
        return [], notes
    rows = []
    crit = ROOT / "target" / "criterion" / "throughput"
    for bench_json in crit.glob("*/new/benchmark.json"):
        full_id = json.loads(bench_json.read_text())["full_id"]
        _, task, n_s, th_s = full_id.split("/")
        n, threads = int(n_s[1:]), int(th_s[len("threads"):])
        if n not in num_envs or bench_json.stat().st_mtime < wall0:
            continue  # another size, or left over from an earlier run
        est = json.loads((bench_json.parent / "estimates.json").read_text())
        per_batch = est["median"]["point_estimate"] * 1e-9
        rows.append({"section": "throughput", "task": task, "path": "rust", "num_envs": n,
                     "threads": threads, "s_per_batch_step": per_batch,
                     "env_steps_per_s": n / per_batch, "ns_per_env_step": per_batch / n * 1e9,
                     "repeats": "criterion"})
    return rows, notes
