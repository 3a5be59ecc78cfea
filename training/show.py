"""Pictures of a run: animation, angles and rates, phase portraits, Poincaré points, energy
and cost of transport, learning curves.

    python -m training.show runs/default            # → runs/default/show/*.png, walker.gif/.mp4
    python -m training.show runs/default --seconds 6 --no-video

The episode shown is the evaluator's first (deterministic) episode of the run's policy,
replayed densely in closed loop (frames every control_dt/m ≈ 1/fps s, in real time). Frames
are drawn by the package's renderer (``stepladder_env.rendering.WalkerRenderer``, the one
behind ``render_mode="rgb_array"``), or by matplotlib when it is missing.
"""

from __future__ import annotations

import argparse
import csv
import json
from pathlib import Path
from typing import Any

import numpy as np

from training.closed_loop import ClosedLoop, Trajectory, geometry_of, unit
from training.gait import GaitReport, Section, analyze_gait, default_section, sample_section


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def dense_replay(config: dict[str, Any], traj: Trajectory, policy, frame_dt: float,
                 seconds: float | None = None) -> dict[str, np.ndarray]:
    """Replays the episode in closed loop with `policy`, sampling every control_dt/m
    (m = round(control_dt/frame_dt)): t, q, qd, feet, input energy. Closed loop because
    the open-loop replay of an unstable-without-feedback gait drifts off the orbit."""
    loop = ClosedLoop(config, 1)
    mode = {(1, 1): "DS", (1, 0): "A", (0, 1): "B"}[tuple(int(c != 0) for c in traj.feet[0])]
    loop.set_state(mode, traj.q[0][None], traj.qd[0][None], float(traj.t[0]))
    dt = config["control_dt"]
    sub = max(1, round(dt / frame_dt))
    t_end = traj.t[-1] if seconds is None else min(traj.t[-1], traj.t[0] + seconds)
    out: dict[str, list] = {"t": [], "q": [], "qd": [], "feet": [], "energy": []}

    def record():
        out["t"].append(float(loop.t[0]))
        out["q"].append(loop.q[0].copy())
        out["qd"].append(loop.qd[0].copy())
        out["feet"].append(loop.feet[0].copy())
        out["energy"].append(float(loop.energy_counter()[0]))

    record()
    for k in range(len(traj.actions)):
        if traj.t[k] >= t_end:
            break
        loop.apply(np.asarray(policy(loop.observe(), k), float).reshape(1, -1))
        for _ in range(sub):
            loop.sim.advance(dt / sub)
            record()
        if loop.failed[0]:
            break
    return {k: np.array(v) for k, v in out.items()}


# --- the animation -------------------------------------------------------------------------


def _frame_matplotlib(fig, ax, geo, q, feet, t, s0, has_dec, l_torso):
    ax.clear()
    qq = q[None]
    pa, hip, pb = q[0:2], geo.hip(qq)[0], geo.foot_b(qq)[0]
    centre = hip[0]
    span = 2.2 * geo.l
    xs = np.array([centre - span, centre + span])
    ax.plot(xs, -np.tan(geo.slope) * xs, color="0.3", lw=2)  # the ground y = −x tan γ
    colours = {0: "tab:blue", 1: "tab:green", 2: "tab:red", 3: "tab:red"}
    ax.plot([pa[0], hip[0]], [pa[1], hip[1]], color="tab:blue", lw=4, label="leg A")
    ax.plot([pb[0], hip[0]], [pb[1], hip[1]], color="tab:orange", lw=4, label="leg B")
    if has_dec:
        top = hip + l_torso * unit(q[4])
        ax.plot([hip[0], top[0]], [hip[1], top[1]], color="tab:purple", lw=3)
        ax.plot(*top, "o", color="tab:purple", ms=10)
    ax.plot(*hip, "ko", ms=8)
    for p, c in ((pa, feet[0]), (pb, feet[1])):
        ax.plot(*p, "s", color=colours[int(c)], ms=8)
    ax.axvline(s0 * np.cos(geo.slope), color="0.7", ls=":", lw=1)
    ax.set_xlim(centre - span, centre + span)
    ax.set_ylim(-np.tan(geo.slope) * centre - 0.3 * geo.l, -np.tan(geo.slope) * centre
                + 1.6 * geo.l)
    ax.set_aspect("equal")
    ax.set_title(f"t = {t:5.2f} s   hip s = {geo.along(hip[None])[0] - s0:+.3f} m   "
                 "(feet: green stick, red slide, blue off)", fontsize=9)
    ax.set_xticks([])
    ax.set_yticks([])
    fig.canvas.draw()
    return np.asarray(fig.canvas.buffer_rgba())[..., :3].copy()


def animate(config: dict[str, Any], dense: dict[str, np.ndarray], out_dir: Path,
            video: bool = True) -> list[Path]:
    """GIF (and MP4) in real time: one frame per sample of `dense`."""
    plt = _plt()
    import imageio.v2 as imageio

    geo = geometry_of(config)
    s0 = float(geo.along(geo.hip(dense["q"][:1]))[0])
    try:
        from stepladder_env.rendering import WalkerRenderer
    except ImportError:  # the package's renderer is optional here: matplotlib draws it too
        WalkerRenderer = None
    if WalkerRenderer is not None:
        renderer = WalkerRenderer(config["params"], draw_decorator=geo.has_decorator)
        hip_s = geo.along(geo.hip(dense["q"]))
        feet_s = np.stack([geo.along(dense["q"][:, 0:2]), geo.along(geo.foot_b(dense["q"]))], 1)
        # Footprints: where a foot came down (off in one frame, on the ground in the next).
        prints: list[tuple[float, int]] = []
        frames = []
        for i, (q, f, t, s) in enumerate(zip(dense["q"], dense["feet"], dense["t"], hip_s)):
            if i > 0:
                prints += [(float(feet_s[i, k]), k) for k in range(2)
                           if dense["feet"][i - 1][k] == 0 and f[k] != 0]
            frames.append(renderer.frame(q, f, start_s=s0, distance=float(s - s0), t=float(t),
                                         footprints=prints))
    else:
        fig, ax = plt.subplots(figsize=(6, 3.6), dpi=80)
        frames = [_frame_matplotlib(fig, ax, geo, q, f, t, s0, geo.has_decorator,
                                    config["params"]["l_torso"])
                  for q, f, t in zip(dense["q"], dense["feet"], dense["t"])]
        plt.close(fig)
    frame_dt = float(np.median(np.diff(dense["t"]))) if len(dense["t"]) > 1 else 0.04
    fps = 1.0 / frame_dt
    paths = [out_dir / "walker.gif"]
    imageio.mimwrite(paths[0], frames, duration=1000 * frame_dt, loop=0)
    if video:
        try:
            imageio.mimwrite(out_dir / "walker.mp4", frames, fps=fps, macro_block_size=8)
            paths.append(out_dir / "walker.mp4")
        except Exception as err:  # no ffmpeg: the GIF is enough
            print(f"show: no MP4 ({type(err).__name__}: {err})")
    return paths


# --- plots ---------------------------------------------------------------------------------


def plot_angles(dense, out: Path, has_dec: bool, events=()) -> Path:
    """Angles and rates over the continuous replay; touchdowns of A (blue) and B (orange)
    and lift-offs (dotted) marked from the episode's events."""
    plt = _plt()
    fig, axes = plt.subplots(2, 1, figsize=(8, 5), sharex=True)
    names = ["θ1 (leg A)", "θ2 (leg B)", "θ3 (decorator)"][: 3 if has_dec else 2]
    t_end = dense["t"][-1] if len(dense["t"]) else 0.0
    for e in events:
        if e["t"] > t_end or e.get("foot") not in ("A", "B"):
            continue
        colour = "tab:blue" if e["foot"] == "A" else "tab:orange"
        style = {"touchdown": "-", "liftoff": ":"}.get(e["type"])
        if style:
            for ax in axes:
                ax.axvline(e["t"], color=colour, linestyle=style, linewidth=0.5, alpha=0.35)
    for i, n in enumerate(names):
        axes[0].plot(dense["t"], dense["q"][:, 2 + i], label=n)
        axes[1].plot(dense["t"], dense["qd"][:, 2 + i], label=n)
    axes[0].set_ylabel("angle [rad]")
    axes[1].set_ylabel("rate [rad/s]")
    axes[1].set_xlabel("t [s]")
    axes[0].legend(loc="upper right", fontsize=8)
    fig.tight_layout()
    fig.savefig(out, dpi=100)
    plt.close(fig)
    return out


def plot_phase(dense, samples, report, out: Path, has_dec: bool, last_seconds: float) -> Path:
    """θ_i vs θ̇_i: the whole episode faint, the last `last_seconds` (the limit cycle) bold,
    the Poincaré section points on top."""
    plt = _plt()
    n = 3 if has_dec else 2
    fig, axes = plt.subplots(1, n, figsize=(4.2 * n, 4))
    tail = dense["t"] >= dense["t"][-1] - last_seconds
    for i in range(n):
        ax = axes[i]
        ax.plot(dense["q"][:, 2 + i], dense["qd"][:, 2 + i], color="0.75", lw=0.6,
                label="episode")
        ax.plot(dense["q"][tail, 2 + i], dense["qd"][tail, 2 + i], color="tab:red", lw=1.5,
                label="last cycles")
        if samples:
            ax.plot([s.q[2 + i] for s in samples], [s.qd[2 + i] for s in samples], "k.",
                    ms=5, label="Poincaré section")
        ax.set_xlabel(f"θ{i + 1} [rad]")
        ax.set_ylabel(f"θ̇{i + 1} [rad/s]")
    axes[0].legend(fontsize=8)
    fig.suptitle(report.summary(), fontsize=8)
    fig.tight_layout()
    fig.savefig(out, dpi=100)
    plt.close(fig)
    return out


def plot_poincare(samples, keys_coords, report, out: Path) -> Path:
    """Section coordinates against crossing index, and the first one's return map."""
    plt = _plt()
    fig, axes = plt.subplots(1, 2, figsize=(10, 4))
    coords = [c for _, c in keys_coords]
    d = min(len(c) for c in coords) if coords else 0
    for i in range(d):
        axes[0].plot([c[i] for c in coords], ".-", ms=3, lw=0.7, label=f"x[{i}]")
    axes[0].set_xlabel("section crossing j")
    axes[0].set_ylabel("section coordinate")
    axes[0].legend(fontsize=7)
    if len(coords) > 1:
        x = np.array([c[0] for c in coords])
        axes[1].plot(x[:-1], x[1:], "o-", ms=3, lw=0.5)
        lo, hi = x.min(), x.max()
        pad = 0.05 * (hi - lo + 1e-9)
        axes[1].plot([lo - pad, hi + pad], [lo - pad, hi + pad], "k--", lw=0.7)
        axes[1].set_xlabel("x_j[0]")
        axes[1].set_ylabel("x_{j+1}[0]")
        axes[1].set_title("return map of the first coordinate", fontsize=9)
    fig.suptitle(f"section: {report.section}; {report.summary()}", fontsize=8)
    fig.tight_layout()
    fig.savefig(out, dpi=100)
    plt.close(fig)
    return out


def plot_energy(config, traj: Trajectory, out: Path) -> Path:
    plt = _plt()
    geo = geometry_of(config)
    mg = geo.total_mass * geo.g
    t = traj.t[1:]
    d = np.cumsum(traj.progress)
    e = np.cumsum(traj.energy_step)
    with np.errstate(divide="ignore", invalid="ignore"):
        cot = np.where(d > 1e-6, e / (mg * d), np.nan)
    fig, axes = plt.subplots(3, 1, figsize=(8, 6), sharex=True)
    axes[0].plot(t, d)
    axes[0].set_ylabel("distance [m]")
    axes[1].plot(t, e)
    axes[1].set_ylabel("input energy [J]")
    axes[2].plot(t, cot)
    axes[2].set_ylabel("cost of transport")
    axes[2].set_xlabel("t [s]")
    fig.tight_layout()
    fig.savefig(out, dpi=100)
    plt.close(fig)
    return out


def _read_csv(path: Path, skip_comment: bool = False) -> dict[str, np.ndarray]:
    with open(path) as f:
        if skip_comment:
            f.readline()
        rows = list(csv.DictReader(f))
    if not rows:
        return {}

    def number(v):
        try:
            return float(v)
        except (TypeError, ValueError):  # empty or a name (the failure column)
            return np.nan

    def col(k):
        return np.array([number(r.get(k)) for r in rows])

    return {k: col(k) for k in rows[0]}


def plot_learning(run_dir: Path, out: Path) -> Path | None:
    plt = _plt()
    prog = run_dir / "progress.csv"
    if not prog.exists():
        return None
    p = _read_csv(prog)
    if not p:
        return None
    x = p["time/total_timesteps"]
    panels = [("rollout/ep_rew_mean", "episode return"),
              ("walk/ep_distance_mean", "episode distance [m]"),
              ("rollout/ep_len_mean", "episode length"),
              ("walk/ep_fail_rate", "failure rate")]
    fig, axes = plt.subplots(2, 2, figsize=(9, 6), sharex=True)
    mon = run_dir / "monitor.csv"
    m = _read_csv(mon, skip_comment=True) if mon.exists() else {}
    for ax, (key, label) in zip(axes.flat, panels):
        if key in p:
            ax.plot(x, p[key], color="tab:blue")
        ax.set_ylabel(label)
    if m:
        steps = np.cumsum(m["l"])
        axes[0, 0].plot(steps, m["r"], ".", color="0.8", ms=1, zorder=0)
    for ax in axes[1]:
        ax.set_xlabel("env steps")
    fig.tight_layout()
    fig.savefig(out, dpi=100)
    plt.close(fig)
    return out


def show_trajectory(config: dict[str, Any], traj: Trajectory, policy, out_dir: Path,
                    fps: int = 25, seconds: float = 10.0, video: bool = True,
                    section: Section | None = None, ecfg=None,
                    report: GaitReport | None = None) -> list[Path]:
    """All pictures of one episode into `out_dir`. `report`: the evaluation record's gait
    report of this episode (the pictures' titles then say what the results table says);
    without one the episode is analysed here."""
    out_dir.mkdir(parents=True, exist_ok=True)
    geo = geometry_of(config)
    kw = {} if ecfg is None else dict(k_max=ecfg.period_max, tol=ecfg.tol,
                                      min_speed=ecfg.min_speed, eps=ecfg.jacobian_eps)
    section = section or default_section(config, traj)
    if report is None:
        report = analyze_gait(config, traj, policy, section, **kw)
    samples, _ = sample_section(config, traj, section, policy)
    from training.gait import section_coordinates

    keyed = [section_coordinates(geo, s.feet, s.q, s.qd, section.relabel) for s in samples]
    paths = []
    dense_all = dense_replay(config, traj, policy, 1.0 / fps)
    paths.append(plot_angles(dense_all, out_dir / "angles.png", geo.has_decorator,
                             [e for step in traj.events for e in step]))
    cycle = 3 * report.stride_time if report.found else min(2.0, traj.duration / 4)
    paths.append(plot_phase(dense_all, samples, report, out_dir / "phase.png",
                            geo.has_decorator, cycle))
    paths.append(plot_poincare(samples, keyed, report, out_dir / "poincare.png"))
    paths.append(plot_energy(config, traj, out_dir / "energy.png"))
    dense = {k: v[dense_all["t"] <= dense_all["t"][0] + seconds] for k, v in dense_all.items()}
    paths += animate(config, dense, out_dir, video)
    (out_dir / "gait.json").write_text(json.dumps(report.to_dict(), indent=2, default=str))
    return paths


def show_run(run_dir: str | Path, fps: int = 25, seconds: float = 10.0,
             video: bool = True) -> list[Path]:
    """The pictures of a training run (its policy's first evaluation episode)."""
    from training.closed_loop import rollout
    from training.config import load
    from training.evaluate import compass_start, load_task_config, section_of
    from training.policies import load_policy

    run_dir = Path(run_dir)
    cfg = load(run_dir / "config.toml")
    task_cfg = load_task_config(run_dir)
    policy = load_policy(run_dir, cfg, task_cfg)
    ecfg = cfg.evaluate
    # The evaluation record of the run (training.evaluate): the episode its table row's gait
    # comes from and that gait report, so that pictures and table cannot disagree.
    record_path = run_dir / "evaluation.json"
    record = json.loads(record_path.read_text()).get("ppo") if record_path.exists() else None
    episode = int(record.get("gait_episode", 0)) if record else 0
    report = GaitReport.from_dict(record["gait"]) if record else None
    trajs = rollout(task_cfg, policy, episode + 1, ecfg.steps, ecfg.seed, compass_start(task_cfg))
    traj = trajs[episode]
    out_dir = run_dir / "show"
    paths = show_trajectory(task_cfg, traj, policy, out_dir, fps, seconds, video,
                            section_of(ecfg, task_cfg), ecfg, report=report)
    lc = plot_learning(run_dir, out_dir / "learning.png")
    return paths + ([lc] if lc else [])


def show_stepper(out_dir: str | Path, fps: int = 25, seconds: float = 10.0, video: bool = True,
                 episode_seconds: float = 40.0) -> list[Path]:
    """The pictures of the contact-switched decorator controller walking
    `StepladderDecorator-v1` (stepladder_env.analysis.stepper), from rest at 0.35 rad."""
    import gymnasium as gym

    from training.closed_loop import rollout
    from training.policies import DecoratorStepper

    env = gym.make("StepladderDecorator-v1", control_dt=0.02, theta3_max=1.5, stance_half_angle=0.35,
                   reset_noise=0.0)
    config = env.unwrapped.config
    policy = DecoratorStepper(config["control_dt"], config["theta3_max"])
    traj = rollout(config, policy, 1, round(episode_seconds / config["control_dt"]), 0)[0]
    return show_trajectory(config, traj, policy, Path(out_dir), fps, seconds, video)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(prog="python -m training.show", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("run_dir", help="a run directory, or with --stepper the output folder")
    parser.add_argument("--stepper", action="store_true",
                        help="draw the decorator controller of stepladder_env.analysis.stepper instead")
    parser.add_argument("--fps", type=int, default=25)
    parser.add_argument("--seconds", type=float, default=10.0, help="animation length [s]")
    parser.add_argument("--no-video", action="store_true", help="GIF only, no MP4")
    args = parser.parse_args(argv)
    if args.stepper:
        Path(args.run_dir).mkdir(parents=True, exist_ok=True)
        paths = show_stepper(args.run_dir, args.fps, args.seconds, not args.no_video)
    else:
        paths = show_run(args.run_dir, args.fps, args.seconds, not args.no_video)
    for p in paths:
        print(p)


if __name__ == "__main__":
    main()
