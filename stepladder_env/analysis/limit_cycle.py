"""Limit cycles of the passive compass gait: fixed points of the Poincaré step-to-step map,
their multipliers, and the continuation of the gait family in the slope γ (MODEL.md §6).

Section (MODEL.md §6): the instant right after a touchdown, with coordinates
x = (θ_stance, θ_swing, θ̇_stance, θ̇_swing) in our convention (clockwise from the upward
vertical), the stance foot at the origin. A step starts in mode "A" (stance A, swing B) and
ends when B strikes; the legs are then relabelled (B is the new stance leg), so the map
P: x_k ↦ x_{k+1} is the same function every step.

Batching. ``Simulator.advance`` takes one duration for all N walkers, so the exact post-impact
state of each walker is found in two passes: pass 1 finds each walker's touchdown time t_i;
pass 2 re-runs to just past max_i t_i and integrates each walker's (smooth, single-support,
passive) flow backwards over its few microseconds past the impact with RK4 in
:func:`swing_flow` (an independent 2-DOF form of MODEL.md §2). The backward correction is
≲1e-4 s long on Newton/Jacobian batches, so its error is far below the published digits.

Newton's method on P(x) − x = 0 evaluates the centre and all 2·4 central-difference
perturbations as one batch of 9 walkers per iteration.

The stepladder's open-loop hip-impulse gait (MODEL.md §7) is a second case: with a wide
stance the ladder comes to rest in double support within every cycle, so the stroboscopic map
at the cycle start is one-dimensional in the half-opening α (:func:`impulse_cycle_map`), and
:func:`find_impulse_gait` finds its period-one fixed point and multiplier F'(α*).

CLI: ``python -m stepladder_env.analysis.limit_cycle --help``.
"""

from __future__ import annotations

import argparse
import math
from dataclasses import dataclass

import numpy as np

from stepladder_env._core import Params, Simulator
from stepladder_env.analysis.outputs import writable_output

#: A walking open-loop hip-impulse schedule of the 4-DOF stepladder found by param_study's
#: optimizer (two impulses per 0.3 s cycle; N s, rad clockwise from up, s).
IMPULSE_SCHEDULE = {
    "impulse": 4.3156,
    "direction": math.radians(129.495),
    "impulse2": 1.4923,
    "direction2": math.radians(84.883),
    "tau2": 0.5,
    "period": 0.3,
}

#: Goswami et al.'s fixed point (g = 9.8) in our convention, a good Newton guess near γ = 3°.
GOSWAMI_GUESS = np.array([-0.2187, 0.3234, 1.0918, 0.3772])


def garcia_to_section(theta: float, theta_dot: float, slope: float) -> np.ndarray:
    """Garcia et al.'s post-heelstrike (θ, θ̇) of the simplest walker as our section state.

    Their θ is the stance-leg angle from the slope normal, counter-clockwise; in ours
    θ_stance = γ − θ, θ̇_stance = −θ̇; both feet on the slope gives θ_swing = 2γ − θ_stance,
    and their swing rate θ̇(1 − cos 2θ) relative to the stance leg gives θ̇_swing = −θ̇ cos 2θ.
    """
    th_st = slope - theta
    return np.array([th_st, 2 * slope - th_st, -theta_dot, -theta_dot * math.cos(2 * theta)])


def section_to_garcia(x: np.ndarray, slope: float) -> tuple[float, float]:
    """Inverse of :func:`garcia_to_section` for the stance leg: (θ, θ̇) in Garcia's convention."""
    return float(slope - x[0]), float(-x[2])


def swing_flow(p: Params, x: np.ndarray) -> np.ndarray:
    """ẋ of the passive single-support flow, x = (θ_s, θ_w, θ̇_s, θ̇_w) of shape (N, 4).

    The reduced form of MODEL.md §2 with the stance foot fixed and no decorator:
    D = [[m a² + (m_h + m) l² + I, −m l b cos(θ_s − θ_w)], [·, m b² + I]],
    h = (−m l b sin(θ_s − θ_w) θ̇_w², m l b sin(θ_s − θ_w) θ̇_s²),
    G = (−g (m a + (m_h + m) l) sin θ_s, g m b sin θ_w); D ẍ = −h − G.
    """
    m, mh, a, b, i_leg, g = p.m_leg, p.m_hip, p.a, p.b, p.i_leg, p.g
    ll = a + b
    ts, tw, ws, ww = x.T
    s, c = np.sin(ts - tw), np.cos(ts - tw)
    d11 = m * a * a + (mh + m) * ll * ll + i_leg
    d12 = -m * ll * b * c
    d22 = m * b * b + i_leg
    r1 = m * ll * b * s * ww**2 + g * (m * a + (mh + m) * ll) * np.sin(ts)
    r2 = -m * ll * b * s * ws**2 - g * m * b * np.sin(tw)
    det = d11 * d22 - d12 * d12
    acc_s = (d22 * r1 - d12 * r2) / det
    acc_w = (d11 * r2 - d12 * r1) / det
    return np.column_stack([ws, ww, acc_s, acc_w])


def _rk4_back(p: Params, x: np.ndarray, dt: np.ndarray, substeps: int = 8) -> np.ndarray:
    """Integrates the swing flow backwards by dt (N,) from x (N, 4) with fixed-step RK4."""
    h = (-dt / substeps)[:, None]
    for _ in range(substeps):
        k1 = swing_flow(p, x)
        k2 = swing_flow(p, x + 0.5 * h * k1)
        k3 = swing_flow(p, x + 0.5 * h * k2)
        k4 = swing_flow(p, x + h * k3)
        x = x + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
    return x


def _start(p: Params, x: np.ndarray, num_threads: int | None) -> Simulator:
    n = len(x)
    sim = Simulator(p, num_envs=n, gait="compass", rtol=1e-11, atol=1e-12, num_threads=num_threads)
    q = np.zeros((n, 5))
    qd = np.zeros((n, 5))
    q[:, 2:4] = x[:, :2]
    qd[:, 2:4] = x[:, 2:]
    sim.set_state(["A"] * n, q, qd)
    return sim


def step_map(
    p: Params, x: np.ndarray, t_max: float | None = None, num_threads: int | None = 1
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """One passive compass step from each section state x (N, 4), all in one batch.

    Returns (x_next (N, 4), step_time (N,), ok (N,) bool); a walker that fails, or whose swing
    foot does not strike before t_max (default 8·√(l/g)), has ok = False and NaN outputs.
    """
    if p.m_torso != 0.0:
        raise ValueError("limit_cycle: the compass-gait section needs m_torso = 0 (no decorator)")
    x = np.atleast_2d(np.asarray(x, dtype=float))
    n = len(x)
    t_max = 8.0 * math.sqrt(p.l / p.g) if t_max is None else t_max
    # Pass 1: each walker's first touchdown time.
    sim = _start(p, x, num_threads)
    t_td = np.full(n, np.nan)
    ok = np.ones(n, dtype=bool)
    slice_len = 0.25 * math.sqrt(p.l / p.g)
    elapsed = 0.0
    while elapsed < t_max and np.any(np.isnan(t_td) & ok):
        sim.advance(slice_len)
        elapsed += slice_len
        for i, evs in enumerate(sim.events()):
            if not ok[i] or not np.isnan(t_td[i]):
                continue
            for e in evs:
                if e["type"] == "touchdown":
                    if e["foot"] == "B" and e["feet_after"] == ("off", "stick"):
                        t_td[i] = e["t"]
                    else:
                        ok[i] = False
                    break
            else:
                if sim.status[i] != "ok":
                    ok[i] = False
    ok &= ~np.isnan(t_td)
    out = np.full((n, 4), np.nan)
    if not ok.any():
        return out, np.where(ok, t_td, np.nan), ok
    # Pass 2: to just before the earliest touchdown, then just past the latest.
    sim = _start(p, x, num_threads)
    t_lo = float(np.min(t_td[ok])) * (1 - 1e-6) - 1e-9
    t_hi = float(np.max(t_td[ok])) + 1e-9
    sim.advance(t_lo)
    early = [any(e["type"] == "touchdown" for e in evs) for evs in sim.events()]
    sim.advance(t_hi - t_lo)
    evs2 = sim.events()
    for i in range(n):
        tds = [e for e in evs2[i] if e["type"] == "touchdown"]
        if early[i] or len(tds) != 1 or sim.status[i] != "ok" or sim.mode[i] != "B":
            ok[i] = False
    q, qd = sim.q, sim.qd
    after = np.column_stack([q[:, 3], q[:, 2], qd[:, 3], qd[:, 2]])  # relabel: B is stance
    dt = np.where(ok, t_hi - np.nan_to_num(t_td), 0.0)
    back = _rk4_back(p, after, dt)
    out[ok] = back[ok]
    return out, np.where(ok, t_td, np.nan), ok


@dataclass
class FixedPoint:
    """A period-one gait: section state, step time, multipliers (eigenvalues of ∂P/∂x)."""

    x: np.ndarray
    step_time: float
    multipliers: np.ndarray
    jacobian: np.ndarray
    residual: float
    iterations: int

    @property
    def stable(self) -> bool:
        return bool(np.max(np.abs(self.multipliers)) < 1.0)


def _map_and_jacobian(p: Params, x: np.ndarray, eps: float, num_threads: int | None):
    """P(x) and its central-difference Jacobian from one batch of 1 + 2·4 walkers."""
    pts = np.vstack([x, x + eps * np.eye(4), x - eps * np.eye(4)])
    xn, tt, ok = step_map(p, pts, num_threads=num_threads)
    if not ok.all():
        return None
    jac = (xn[1:5] - xn[5:9]).T / (2 * eps)
    return xn[0], tt[0], jac


def find_fixed_point(
    p: Params,
    x0: np.ndarray,
    tol: float = 1e-10,
    max_iter: int = 25,
    eps: float = 1e-6,
    num_threads: int | None = 1,
) -> FixedPoint:
    """Newton's method on P(x) − x = 0 from the guess x0; raises RuntimeError if it fails."""
    x = np.asarray(x0, dtype=float).copy()
    for it in range(max_iter):
        res = _map_and_jacobian(p, x, eps, num_threads)
        if res is None:
            raise RuntimeError(f"step map failed near x = {x} (iteration {it})")
        px, t_step, jac = res
        r = px - x
        if np.linalg.norm(r) < tol:
            return FixedPoint(
                x, float(t_step), np.linalg.eigvals(jac), jac, float(np.linalg.norm(r)), it
            )
        dx = np.linalg.solve(jac - np.eye(4), -r)
        # Damped step: a far guess must not jump out of the basin of the map's domain.
        scale = min(1.0, 0.2 / max(np.max(np.abs(dx)), 1e-300))
        x = x + scale * dx
    raise RuntimeError(
        f"Newton did not converge in {max_iter} iterations (|r| = {np.linalg.norm(r):.3e})"
    )


def continue_in_slope(
    p: Params, slopes_deg: np.ndarray, x0: np.ndarray, num_threads: int | None = 1
) -> list[FixedPoint | None]:
    """Natural-parameter continuation of a gait family in γ with a secant predictor."""
    out: list[FixedPoint | None] = []
    prev: list[np.ndarray] = []
    guess = np.asarray(x0, dtype=float)
    for g_deg in slopes_deg:
        pk = p.replace(slope=math.radians(g_deg))
        if len(prev) >= 2:
            guess = 2 * prev[-1] - prev[-2]
        elif prev:
            guess = prev[-1]
        try:
            fp = find_fixed_point(pk, guess, num_threads=num_threads)
        except RuntimeError:
            out.append(None)
            continue
        out.append(fp)
        prev.append(fp.x)
    return out


def flip_crossing(slopes_deg, family) -> float | None:
    """The slope [deg] where a real multiplier passes through −1 (period doubling), by linear
    interpolation between neighbouring members of the family; None if none does."""
    prev = None
    for g_deg, f in zip(slopes_deg, family):
        if f is None:
            prev = None
            continue
        real = f.multipliers[np.abs(f.multipliers.imag) < 1e-9].real
        low = float(real.min()) if real.size else 0.0
        if prev is not None and prev[1] > -1.0 >= low:
            g0, v0 = prev
            return g0 + (-1.0 - v0) * (g_deg - g0) / (low - v0)
        prev = (g_deg, low)
    return None


def plot_bifurcation(slopes_deg, family, path: str) -> None:
    """Step period, fixed-point angles and multiplier moduli vs γ, one PNG."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ok = [i for i, f in enumerate(family) if f is not None]
    gam = np.asarray(slopes_deg)[ok]
    fps = [family[i] for i in ok]
    fig, ax = plt.subplots(1, 3, figsize=(13, 3.8))
    ax[0].plot(gam, [f.step_time for f in fps], "o-")
    ax[0].set(xlabel="slope γ [deg]", ylabel="step period T [s]", title="period")
    ax[1].plot(gam, [f.x[0] for f in fps], "o-", label="θ_stance")
    ax[1].plot(gam, [f.x[1] for f in fps], "s-", label="θ_swing")
    ax[1].set(xlabel="slope γ [deg]", ylabel="angle after touchdown [rad]", title="fixed point")
    ax[1].legend()
    mods = np.array([np.sort(np.abs(f.multipliers))[::-1] for f in fps])
    for k in range(2):
        ax[2].plot(gam, mods[:, k], "o-", label=f"|λ{k + 1}|")
    ax[2].axhline(1.0, color="k", lw=0.8, ls="--")
    flip = flip_crossing(slopes_deg, family)
    if flip is not None:
        for a in ax:
            a.axvline(flip, color="C3", lw=0.8, ls=":")
        ax[2].annotate(
            f"λ = −1 at γ ≈ {flip:.2f}°\n(period doubling)",
            (flip, 1.0),
            xytext=(5, 25),
            textcoords="offset points",
            color="C3",
            fontsize=8,
        )
    ax[2].set(xlabel="slope γ [deg]", ylabel="multiplier modulus", title="stability")
    ax[2].legend()
    fig.suptitle("Passive compass gait (Goswami preset): period-one family vs slope")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


@dataclass
class ImpulseGait:
    """A period-one open-loop impulse gait of the 4-DOF stepladder (MODEL.md §7)."""

    half_angle: float
    multiplier: float
    advance_per_cycle: float
    residual: float
    iterations: int

    @property
    def stable(self) -> bool:
        return abs(self.multiplier) < 1.0


def impulse_cycle_map(
    p: Params,
    schedule: dict[str, float],
    half_angle: np.ndarray,
    num_threads: int | None = 1,
    rest_tol: float = 1e-6,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """One cycle of a periodic hip-impulse schedule from rest in double support, batched.

    Section: the cycle start, the ladder at rest with both feet on the ground, symmetric
    about the slope normal with half-opening α (θ1 = γ + α, θ2 = γ − α) — measured, the
    ladder does come to rest in DS within each cycle of the walking schedules, so the
    stroboscopic map is one-dimensional, α ↦ F(α). `schedule`: impulse, direction, impulse2,
    direction2, tau2, period (as in param_study; directions clockwise from up [rad]).
    Returns (F(α), advance of foot A along the slope, ok) per entry of `half_angle`; ok is
    False on a failure or if the ladder is not at rest in DS at the cycle end (or is not
    symmetric about the slope normal, which the map then cannot represent).
    """
    alpha = np.atleast_1d(np.asarray(half_angle, dtype=float))
    n = len(alpha)
    sim = Simulator(p, num_envs=n, num_threads=num_threads)
    q = np.zeros((n, 5))
    q[:, 2], q[:, 3] = p.slope + alpha, p.slope - alpha
    sim.set_state(["DS"] * n, q, np.zeros((n, 5)))
    imp, dirn = schedule["impulse"], schedule["direction"]
    imp2, dirn2 = schedule.get("impulse2", 0.0), schedule.get("direction2", 0.0)
    tau2, period = schedule.get("tau2", 0.5), schedule["period"]
    sim.apply_hip_impulse(np.tile([imp * math.sin(dirn), imp * math.cos(dirn)], (n, 1)))
    if imp2 != 0.0:
        sim.advance(tau2 * period)
        sim.apply_hip_impulse(np.tile([imp2 * math.sin(dirn2), imp2 * math.cos(dirn2)], (n, 1)))
        sim.advance((1 - tau2) * period)
    else:
        sim.advance(period)
    qe, qde = sim.q, sim.qd
    at_rest = np.max(np.abs(qde), axis=1) < rest_tol
    ds = np.array([m == "DS" for m in sim.mode])
    status_ok = np.array([st == "ok" for st in sim.status])
    alpha_next = 0.5 * (qe[:, 2] - qe[:, 3])
    symmetric = np.abs(0.5 * (qe[:, 2] + qe[:, 3]) - p.slope) < 1e-9
    ok = at_rest & ds & status_ok & symmetric
    advance = math.cos(p.slope) * qe[:, 0] - math.sin(p.slope) * qe[:, 1]
    return np.where(ok, alpha_next, np.nan), np.where(ok, advance, np.nan), ok


def find_impulse_gait(
    p: Params,
    schedule: dict[str, float],
    alpha0: float,
    tol: float = 1e-12,
    max_iter: int = 30,
    eps: float = 1e-7,
    num_threads: int | None = 1,
) -> ImpulseGait:
    """Newton on F(α) − α = 0 (F and its central difference from one batch of 3 walkers)."""
    alpha = float(alpha0)
    for it in range(max_iter):
        fa, adv, ok = impulse_cycle_map(
            p, schedule, np.array([alpha, alpha + eps, alpha - eps]), num_threads
        )
        if not ok.all():
            raise RuntimeError(f"impulse cycle map undefined near α = {alpha} (iteration {it})")
        r = fa[0] - alpha
        slope_f = (fa[1] - fa[2]) / (2 * eps)
        if abs(r) < tol:
            return ImpulseGait(alpha, float(slope_f), float(adv[0]), abs(float(r)), it)
        step = -r / (slope_f - 1.0)
        alpha += float(np.clip(step, -0.05, 0.05))
    raise RuntimeError(f"Newton did not converge in {max_iter} iterations (|r| = {abs(r):.3e})")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(
        prog="python -m stepladder_env.analysis.limit_cycle",
        description="Passive compass-gait limit cycles: Newton fixed point of the step map, "
        "Poincaré multipliers, continuation in the slope and a bifurcation diagram.",
    )
    ap.add_argument("--preset", default="goswami", choices=["goswami", "garcia"])
    ap.add_argument("--g", type=float, default=None, help="override gravity [m/s²]")
    ap.add_argument("--slope-min", type=float, default=1.0, help="γ start [deg]")
    ap.add_argument("--slope-max", type=float, default=5.0, help="γ end [deg]")
    ap.add_argument("--slope-step", type=float, default=0.25, help="γ step [deg]")
    ap.add_argument(
        "--png",
        default="limit_cycle.png",
        help="bifurcation diagram (default: in the working directory; folders are created; "
        "the README's picture is docs/analysis/limit_cycle.png)",
    )
    ap.add_argument("--csv", default=None, help="write the family as CSV")
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument(
        "--impulse-gait",
        action="store_true",
        help="instead: the period-one open-loop hip-impulse gait of the stepladder (4-DOF)",
    )
    args = ap.parse_args(argv)
    if not (args.impulse_gait or args.preset == "garcia"):  # the runs that write files
        writable_output(ap, "--png", args.png)
        writable_output(ap, "--csv", args.csv)
    if args.impulse_gait:
        p = Params.preset("stepladder").replace(m_torso=0.0, l_torso=0.0, i_torso=0.0)
        gait = find_impulse_gait(p, IMPULSE_SCHEDULE, math.radians(40.0), num_threads=args.threads)
        shown = {
            k: round(math.degrees(v), 3) if k.startswith("direction") else v
            for k, v in IMPULSE_SCHEDULE.items()
        }
        print(
            f"impulse gait {shown} (directions in deg): half-opening α* = "
            f"{math.degrees(gait.half_angle):.4f}°, foot advance {gait.advance_per_cycle * 100:.3f}"
            f" cm/cycle, multiplier F'(α*) = {gait.multiplier:.4f} "
            f"({'stable' if gait.stable else 'UNSTABLE'})"
        )
        return 0
    p = Params.preset(args.preset)
    if args.g is not None:
        p = p.replace(g=args.g)
    if args.preset == "garcia":
        fp = find_fixed_point(
            p, garcia_to_section(0.200311, -0.199832, p.slope), num_threads=args.threads
        )
        th, thd = section_to_garcia(fp.x, p.slope)
        print(
            f"garcia long step: θ={th:.6f} θ̇={thd:.6f} T={fp.step_time:.4f} λ={np.round(fp.multipliers, 3)}"
        )
        return 0
    # Start the family at 3° from Goswami's point, continue down and up.
    gam = np.arange(args.slope_min, args.slope_max + 1e-9, args.slope_step)
    up = gam[gam >= 3.0]
    down = gam[gam < 3.0][::-1]
    fam_up = continue_in_slope(p, up, GOSWAMI_GUESS, args.threads)
    start = next((f.x for f in fam_up if f is not None), GOSWAMI_GUESS)
    fam_down = continue_in_slope(p, down, start, args.threads)
    family = fam_down[::-1] + fam_up
    gam = np.concatenate([down[::-1], up])
    rows = []
    for g_deg, f in zip(gam, family):
        if f is None:
            print(f"γ={g_deg:5.2f}°  no fixed point found")
            continue
        mods = np.sort(np.abs(f.multipliers))[::-1]
        rows.append((g_deg, *f.x, f.step_time, *mods))
        print(
            f"γ={g_deg:5.2f}°  x*={np.round(f.x, 4)}  T={f.step_time:.4f} s  "
            f"|λ|={np.round(mods[:2], 3)}  {'stable' if f.stable else 'UNSTABLE'}"
        )
    flip = flip_crossing(gam, family)
    if flip is not None:
        print(
            f"a multiplier crosses −1 at γ ≈ {flip:.3f}°: the period-one gait loses "
            "stability by period doubling"
        )
    if args.csv:
        np.savetxt(
            args.csv,
            np.array(rows),
            delimiter=",",
            comments="",
            header="slope_deg,theta_stance,theta_swing,dtheta_stance,dtheta_swing,"
            "step_time,mod1,mod2,mod3,mod4",
        )
    if args.png:
        plot_bifurcation(gam, family, args.png)
        print(f"wrote {args.png}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
