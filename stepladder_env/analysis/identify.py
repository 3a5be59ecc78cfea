"""The inverse problem: model and decorator parameters from measured trajectories.

Measurement CSV (one header row, comma-separated, one row per sample)::

    t,theta1,theta2,theta3,foot_a_x,foot_a_y,hip_x,hip_y,foot_b_x,foot_b_y,torso_x,torso_y

``t`` [s] is required, finite and strictly increasing (time since the experiment's initial
state). Every other column is optional, at least one must be present: the angles θ1, θ2, θ3
[rad] of MODEL.md §1 (clockwise from the upward vertical; legs foot → hip, decorator
hip → COM), or 2-D marker positions [m] in the world frame of MODEL.md (x forward, y up, foot A
at the origin at t = 0 unless the experiment says otherwise): feet, hip, decorator COM
(``torso``), e.g. tracked from a video. An empty cell or ``nan`` is a missing sample. Unknown
columns, a missing ``t``, non-numeric cells, non-increasing times, or a file with no samples
raise a ``ValueError`` naming the problem.

Model: an :class:`Experiment` says how the walker starts (support mode, q0, q̇0) and which
decorator motion drives it; the user picks the parameters to estimate from the Params fields
(``m_hip``, ``m_leg``, ``a``, ``i_leg``, ``m_torso``, ``l_torso``, ``mu``, …) and the decorator
keys (``offset``, ``amp``, ``omega``, ``phase``). The weighted residual (simulated − measured,
divided by ``sigma_angle`` or ``sigma_marker``) is minimised by
``scipy.optimize.least_squares``; every Jacobian is one batch: the centre and the 2·p
central-difference perturbations are one :class:`~stepladder_env._core.Simulator` call.

Confidence intervals: cov = s² (JᵀJ)⁻¹ with s² = RSS/(m − p) (the residual variance, so a
wrong ``sigma`` does not distort them); ``ci95`` = ±1.96 √diag(cov). The singular values of the
scaled Jacobian are reported: a tiny one means a parameter *combination* is not identifiable
from these data, and its singular vector names it. Example: in any passive flow (no decorator
drive, no friction limit reached) the equations of motion D q̈ + h + G = 0 are homogeneous in
the masses and inertias, so only their ratios matter — fit ``m_hip`` with ``m_leg`` fixed, not
both. Likewise μ is invisible unless a foot actually slides in the data.

CLI: ``python -m stepladder_env.analysis.identify --help`` (``--demo`` makes synthetic data;
``--video clip.mp4`` tracks coloured markers in a video and fits the start state and the
decorator motion too, :mod:`stepladder_env.analysis.video_fit`; ``--video-demo OUTDIR``
renders, degrades and fits the test clips and writes docs/identification.md's figures).
"""

from __future__ import annotations

import argparse
import csv
import math
from dataclasses import dataclass, field

import numpy as np

from stepladder_env._core import PARAM_FIELDS, Params, Simulator
from stepladder_env.analysis.outputs import writable_output

ANGLE_COLUMNS = ("theta1", "theta2", "theta3")
MARKER_COLUMNS = (
    "foot_a_x",
    "foot_a_y",
    "hip_x",
    "hip_y",
    "foot_b_x",
    "foot_b_y",
    "torso_x",
    "torso_y",
)
OBSERVATION_COLUMNS = ANGLE_COLUMNS + MARKER_COLUMNS
DECORATOR_KEYS = ("offset", "amp", "omega", "phase")
#: Start-state unknowns (the state at t = 0, the first tracked frame of a video): leg angles
#: [rad] and their rates [rad/s]. The stance foot stays where ``Experiment.q0`` puts it and
#: sticks; in DS the frame is a rigid arch at rest (MODEL.md §2), so only theta1_0 is free and
#: θ2 = 2γ − θ1 keeps both feet on the slope.
STATE_KEYS = ("theta1_0", "theta2_0", "theta1_dot_0", "theta2_dot_0")
#: The camera's placement a video leaves unknown: measured markers = R(roll) · world + origin
#: ([m], [m], [rad] counter-clockwise), so the error of the pixel → world calibration's shift
#: and turn is estimated with everything else and enters the intervals.
FRAME_KEYS = ("origin_x", "origin_y", "roll")
#: The start-state unknowns a support mode leaves free.
MODE_STATE_KEYS = {"A": STATE_KEYS, "B": STATE_KEYS, "DS": ("theta1_0",)}


@dataclass
class Measurements:
    """Sample times (T,) and observed columns, each (T,) with NaN for a missing sample."""

    t: np.ndarray
    columns: dict[str, np.ndarray]

    @property
    def names(self) -> list[str]:
        return list(self.columns)


def load_measurements(path: str) -> Measurements:
    """Reads and validates a measurement CSV (format in the module docstring)."""
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    rows = [r for r in rows if any(c.strip() for c in r)]
    if not rows:
        raise ValueError(f"{path}: empty file, expected a header row with 't'")
    header = [h.strip() for h in rows[0]]
    if "t" not in header:
        raise ValueError(f"{path}: no 't' column in header {header}")
    unknown = [h for h in header if h != "t" and h not in OBSERVATION_COLUMNS]
    if unknown:
        raise ValueError(
            f"{path}: unknown column(s) {unknown}; allowed: t, " + ", ".join(OBSERVATION_COLUMNS)
        )
    if len(set(header)) != len(header):
        raise ValueError(f"{path}: duplicate column names in {header}")
    obs = [h for h in header if h != "t"]
    if not obs:
        raise ValueError(
            f"{path}: no observation column; give at least one of " + ", ".join(OBSERVATION_COLUMNS)
        )
    data = np.full((len(rows) - 1, len(header)), np.nan)
    for i, r in enumerate(rows[1:], start=2):
        if len(r) != len(header):
            raise ValueError(f"{path}: line {i} has {len(r)} fields, header has {len(header)}")
        for j, cell in enumerate(r):
            cell = cell.strip()
            if cell == "" or cell.lower() == "nan":
                continue
            try:
                data[i - 2, j] = float(cell)
            except ValueError:
                raise ValueError(f"{path}: line {i}, column '{header[j]}': not a number: {cell!r}") from None
            if not math.isfinite(data[i - 2, j]):
                raise ValueError(
                    f"{path}: line {i}, column '{header[j]}': {cell!r} is not "
                    "finite (use empty or nan for a missing sample)"
                )
    if len(data) == 0:
        raise ValueError(f"{path}: no data rows")
    t = data[:, header.index("t")]
    if np.any(np.isnan(t)):
        raise ValueError(f"{path}: column 't' has missing values (line {int(np.argmax(np.isnan(t))) + 2})")
    if np.any(t < 0) or np.any(np.diff(t) <= 0):
        raise ValueError(f"{path}: column 't' must be >= 0 and strictly increasing")
    cols = {h: data[:, header.index(h)] for h in obs}
    if all(np.all(np.isnan(v)) for v in cols.values()):
        raise ValueError(f"{path}: every observation is missing")
    return Measurements(t, cols)


def write_measurements(path: str, m: Measurements) -> None:
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["t", *m.names])
        for k in range(len(m.t)):
            w.writerow(
                [f"{m.t[k]:.6f}"]
                + ["" if np.isnan(m.columns[c][k]) else f"{m.columns[c][k]:.7g}" for c in m.names]
            )


@dataclass
class Experiment:
    """How the recorded walker started and what drove it (the known part of the model)."""

    params: Params
    mode: str = "A"
    q0: np.ndarray = field(default_factory=lambda: np.zeros(5))
    qd0: np.ndarray = field(default_factory=lambda: np.zeros(5))
    gait: str = "stepladder"
    contact: str = "coulomb"
    #: θ3(t) = offset + amp sin(omega t + phase) (the Fourier terms); amp = 0: the decorator is
    #: held at q0[4].
    decorator: dict[str, float] = field(default_factory=dict)
    num_threads: int | None = 1


def _observe(ll: np.ndarray, l_torso: np.ndarray, q: np.ndarray, names: list[str]) -> np.ndarray:
    """Observation columns (N, len(names)) from extended q (N, 5), leg lengths and decorator
    COM distances (N,) (MODEL.md §1 kinematics)."""
    ax, ay, t1, t2, t3 = q.T
    hx, hy = ax + ll * np.sin(t1), ay + ll * np.cos(t1)
    vals = {
        "theta1": t1,
        "theta2": t2,
        "theta3": t3,
        "foot_a_x": ax,
        "foot_a_y": ay,
        "hip_x": hx,
        "hip_y": hy,
        "foot_b_x": hx - ll * np.sin(t2),
        "foot_b_y": hy - ll * np.cos(t2),
        "torso_x": hx + l_torso * np.sin(t3),
        "torso_y": hy + l_torso * np.cos(t3),
    }
    return np.column_stack([vals[c] for c in names])


def start_state(
    exp: Experiment, theta: np.ndarray, names: list[str], ll: np.ndarray, slope: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """q0, q̇0 (N, 5) of N walkers: ``exp.q0``, ``exp.qd0`` with the STATE_KEYS among `names`
    taken from theta (N, len(names)); leg lengths and slopes (N,) of each walker."""
    n = len(theta)
    q = np.tile(np.asarray(exp.q0, dtype=float), (n, 1))
    qd = np.tile(np.asarray(exp.qd0, dtype=float), (n, 1))
    fitted = [k for k in STATE_KEYS if k in names]
    if not fitted:
        return q, qd
    free = MODE_STATE_KEYS.get(exp.mode)
    if free is None or any(k not in free for k in fitted):
        raise ValueError(
            f"start-state unknowns {fitted} in mode {exp.mode!r}: that mode leaves only "
            f"{list(free or ())} free"
        )
    for j, k in enumerate(STATE_KEYS):
        if k in names:
            (q if j < 2 else qd)[:, 2 + j % 2] = theta[:, names.index(k)]
    if exp.mode == "DS":
        q[:, 3] = 2 * slope - q[:, 2]
        qd[:, :4] = 0.0
    elif exp.mode == "B":
        # Foot B stays where exp.q0 puts it: foot A = foot B + l u(θ2) − l u(θ1).
        q0 = np.asarray(exp.q0, dtype=float)
        l0 = float(exp.params.l)
        foot_b = q0[:2] + l0 * np.array([np.sin(q0[2]) - np.sin(q0[3]), np.cos(q0[2]) - np.cos(q0[3])])
        t1, t2, w1, w2 = q[:, 2], q[:, 3], qd[:, 2], qd[:, 3]
        q[:, 0] = foot_b[0] + ll * (np.sin(t2) - np.sin(t1))
        q[:, 1] = foot_b[1] + ll * (np.cos(t2) - np.cos(t1))
        qd[:, 0] = ll * (np.cos(t2) * w2 - np.cos(t1) * w1)
        qd[:, 1] = ll * (-np.sin(t2) * w2 + np.sin(t1) * w1)
    else:
        qd[:, :2] = 0.0
    return q, qd


def simulate(
    exp: Experiment, theta: np.ndarray, names: list[str], t: np.ndarray, obs: list[str]
) -> tuple[np.ndarray, list[str]]:
    """Simulated observations (P, T, len(obs)) for P parameter vectors theta (P, len(names)),
    all in one batch, and each walker's final status."""
    q, _, ll, l_torso, status = trajectory(exp, theta, names, t)
    out = np.stack([_observe(ll, l_torso, q[:, j], obs) for j in range(len(t))], axis=1)
    theta = np.atleast_2d(theta)
    if any(k in names for k in FRAME_KEYS):
        frame = {k: theta[:, names.index(k)] if k in names else np.zeros(len(theta)) for k in FRAME_KEYS}
        c, s = np.cos(frame["roll"])[:, None], np.sin(frame["roll"])[:, None]
        for j, name in enumerate(obs):
            if name.endswith("_x") and name[:-1] + "y" in obs:
                jy = obs.index(name[:-1] + "y")
                x, y = out[:, :, j].copy(), out[:, :, jy].copy()
                out[:, :, j] = c * x - s * y + frame["origin_x"][:, None]
                out[:, :, jy] = s * x + c * y + frame["origin_y"][:, None]
            elif name in ANGLE_COLUMNS:
                out[:, :, j] -= frame["roll"][:, None]  # clockwise angles turn back
    return out, status


def trajectory(
    exp: Experiment, theta: np.ndarray, names: list[str], t: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, list[str]]:
    """Extended q (P, T, 5) and contact codes (P, T, 2) at the times t of P walkers (one batch),
    their leg lengths and decorator arms (P,), and each walker's final status."""
    theta = np.atleast_2d(theta)
    n = len(theta)
    phys = [k for k in names if k in PARAM_FIELDS]
    p_list = [exp.params.replace(**{k: float(th[names.index(k)]) for k in phys}) for th in theta]
    sim = Simulator(p_list, num_envs=n, gait=exp.gait, contact=exp.contact, num_threads=exp.num_threads)
    dec = {k: np.full(n, float(exp.decorator.get(k, 0.0 if k != "omega" else 1.0))) for k in DECORATOR_KEYS}
    for k in DECORATOR_KEYS:
        if k in names:
            dec[k] = theta[:, names.index(k)].astype(float)
    ll = np.array([p.l for p in p_list])
    q, qd = start_state(exp, theta, names, ll, np.array([p.slope for p in p_list]))
    driven = np.any(dec["amp"] != 0)
    if driven:
        q[:, 4] = dec["offset"] + dec["amp"] * np.sin(dec["phase"])
        qd[:, 4] = dec["amp"] * dec["omega"] * np.cos(dec["phase"])
    sim.set_state([exp.mode] * n, q, qd)
    if driven:
        sim.set_decorator_fourier(
            dec["offset"], dec["amp"][:, None], dec["omega"][:, None], dec["phase"][:, None]
        )
    l_torso = np.array([p.l_torso for p in p_list])
    q_t = np.empty((n, len(t), 5))
    feet = np.empty((n, len(t), 2), dtype=np.uint8)
    t_now = 0.0
    for j, tj in enumerate(t):
        if tj > t_now:
            sim.advance(float(tj - t_now))
            t_now = float(tj)
        q_t[:, j], feet[:, j] = sim.q, sim.feet
    return q_t, feet, ll, l_torso, list(sim.status)


@dataclass
class Fit:
    names: list[str]
    x: np.ndarray
    stderr: np.ndarray
    cov: np.ndarray
    singular_values: np.ndarray
    #: Right singular vector of the smallest singular value (in relative units).
    weakest_combination: dict[str, float]
    rms_residual: float
    nfev: int
    status: list[str]
    #: Variance factor (1 + ρ)/(1 − ρ) for a lag-1 correlation ρ > 0 of the residuals in time
    #: (1: white residuals or ``serial=False``), already in ``cov`` and ``stderr``.
    inflation: float = 1.0

    @property
    def ci95(self) -> np.ndarray:
        return 1.96 * self.stderr

    def report(self) -> str:
        lines = [f"{k:>10s} = {v:.6g} ± {c:.3g} (95%)" for k, v, c in zip(self.names, self.x, self.ci95)]
        sv = self.singular_values
        lines.append(
            f"rms weighted residual {self.rms_residual:.4g}; singular values of the "
            f"relative Jacobian {np.array2string(sv, precision=3)}"
        )
        if self.inflation != 1.0:
            lines.append(
                f"intervals widened ×{math.sqrt(self.inflation):.3g} for residuals correlated in time"
            )
        if len(sv) > 1 and sv[-1] < 1e-6 * sv[0]:
            combo = " ".join(f"{w:+.2f}·d{k}/{k}" for k, w in self.weakest_combination.items())
            lines.append(
                f"NOT IDENTIFIABLE: the data do not see the combination {combo}; fix one of these parameters"
            )
        return "\n".join(lines)


def identify(
    meas: Measurements,
    exp: Experiment,
    names: list[str],
    x0: np.ndarray,
    sigma_angle: float = 1e-3,
    sigma_marker: float = 1e-3,
    bounds: tuple[np.ndarray, np.ndarray] | None = None,
    rel_step: float = 1e-6,
    serial: bool = False,
) -> Fit:
    """Least-squares estimate of `names` from `meas`, starting at x0 (see module docstring).

    `serial`: widen the intervals for residuals correlated from sample to sample (a video's
    sub-pixel centroid biases last over many frames): the variance factor (1 + ρ)/(1 − ρ) of an
    AR(1) error with the residuals' pooled lag-1 correlation ρ, when ρ > 0."""
    from scipy.optimize import least_squares

    bad = [k for k in names if k not in PARAM_FIELDS + DECORATOR_KEYS + STATE_KEYS + FRAME_KEYS]
    if bad:
        raise ValueError(
            f"cannot estimate {bad}; choose from {list(PARAM_FIELDS)}, {list(DECORATOR_KEYS)}, "
            f"{list(STATE_KEYS)} and {list(FRAME_KEYS)}"
        )
    if not names:
        raise ValueError("no parameters to estimate")
    obs = meas.names
    y = np.column_stack([meas.columns[c] for c in obs])
    mask = ~np.isnan(y)
    w = np.array([1 / sigma_angle if c in ANGLE_COLUMNS else 1 / sigma_marker for c in obs])
    x0 = np.asarray(x0, dtype=float)
    # Angles, rates and phases near 0 get a unit-sized floor: a relative step of 1e-6 on a
    # guess of 0 would be below the integrator's tolerance.
    floor = np.array(
        [0.1 if k in STATE_KEYS + FRAME_KEYS or k in ("offset", "phase") else 1e-3 for k in names]
    )
    scale = np.maximum(np.abs(x0), floor)
    cache: dict[bytes, tuple[np.ndarray, np.ndarray]] = {}
    last_status: list[list[str]] = [[]]

    def residual_of(sim_obs: np.ndarray) -> np.ndarray:
        return ((sim_obs - np.nan_to_num(y)) * w)[mask]

    def batch(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        key = x.tobytes()
        if key not in cache:
            h = rel_step * scale
            pts = np.vstack([x, x + np.diag(h), x - np.diag(h)])
            sims, status = simulate(exp, pts, names, meas.t, obs)
            res = np.array([residual_of(s) for s in sims])
            jac = ((res[1 : 1 + len(x)] - res[1 + len(x) :]) / (2 * h[:, None])).T
            cache.clear()
            cache[key] = (res[0], jac)
            last_status[0] = status[:1]
        return cache[key]

    if bounds is None:
        # Physical fields (masses, lengths, inertias, μ, g) stay positive, so an ill-posed
        # direction cannot walk the solver into an invalid Params; slope and decorator free.
        lo = np.array(
            [1e-6 * s if k in PARAM_FIELDS and k != "slope" else -np.inf for k, s in zip(names, scale)]
        )
        bounds = (lo, np.full(len(names), np.inf))
    lsq = least_squares(
        lambda x: batch(x)[0],
        x0,
        jac=lambda x: batch(x)[1],
        x_scale=scale,
        bounds=bounds,
        method="trf",
        xtol=1e-12,
        ftol=1e-12,
        gtol=1e-12,
        max_nfev=50,
    )
    r, jac = batch(lsq.x)
    m, p = len(r), len(names)
    s2 = float(r @ r) / max(m - p, 1)
    js = jac * lsq.x.clip(min=1e-12)[None, :] if np.all(lsq.x > 0) else jac * scale
    _, sv, vt = np.linalg.svd(js, full_matrices=False)
    try:
        cov = s2 * np.linalg.inv(jac.T @ jac)
    except np.linalg.LinAlgError:
        cov = np.full((p, p), np.inf)
    inflation = 1.0
    if serial:
        full = np.full(y.shape, np.nan)
        full[mask] = r
        pairs = full[1:] * full[:-1]
        rho = float(np.nansum(pairs) / np.nansum(full[:-1] ** 2 * ~np.isnan(pairs)))
        if rho > 0:
            inflation = (1 + rho) / (1 - min(rho, 0.99))
            cov = cov * inflation
    stderr = np.sqrt(np.abs(np.diag(cov)))
    weakest = vt[-1] / np.max(np.abs(vt[-1]))
    return Fit(
        list(names),
        lsq.x,
        stderr,
        cov,
        sv,
        dict(zip(names, weakest)),
        math.sqrt(float(r @ r) / m),
        int(lsq.nfev),
        last_status[0],
        inflation,
    )


def plot_fit(
    meas: Measurements, exp: Experiment, fit: Fit, path: str, truth: dict[str, float] | None = None
) -> None:
    """Measured samples and the fitted model trajectory, one panel per observed column."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t_fine = np.linspace(meas.t[0], meas.t[-1], 300)
    sim, _ = simulate(exp, fit.x[None, :], fit.names, t_fine, meas.names)
    k = len(meas.names)
    cols = 2 if k == 4 else min(k, 3)
    rows = math.ceil(k / cols)
    fig, axs = plt.subplots(rows, cols, figsize=(4.6 * cols, 3.0 * rows), squeeze=False)
    for j, c in enumerate(meas.names):
        a = axs[j // cols][j % cols]
        a.plot(meas.t, meas.columns[c], ".", ms=4, color="0.4", label="measured")
        a.plot(t_fine, sim[0, :, j], "-", color="C3", label="fitted model")
        a.set(xlabel="t [s]", ylabel=c + (" [rad]" if c in ANGLE_COLUMNS else " [m]"))
    axs[0][0].legend(fontsize=8)
    for j in range(k, rows * cols):
        axs[j // cols][j % cols].axis("off")
    est = ", ".join(
        f"{n} = {v:.4g} ± {c:.2g}" + (f" (true {truth[n]:.4g})" if truth else "")
        for n, v, c in zip(fit.names, fit.x, fit.ci95)
    )
    import textwrap

    fig.suptitle(textwrap.fill(f"identification from markers: {est}", 170), fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def demo_experiment() -> tuple[Experiment, dict[str, float]]:
    """A passive compass step of the Goswami walker from its limit-cycle state (0.7 s, before
    the touchdown): the synthetic 'video' of the CLI's --demo and of the tests."""
    p = Params.preset("goswami").replace(g=9.8)
    q0 = np.array([0.0, 0.0, -0.2187, 0.3234, 0.0])
    qd0 = np.array([0.0, 0.0, 1.0918, 0.3772, 0.0])
    return Experiment(p, "A", q0, qd0, gait="compass"), {"m_hip": 10.0, "a": 0.5}


def synthesize(
    exp: Experiment,
    names: list[str],
    values: np.ndarray,
    t: np.ndarray,
    obs: list[str],
    noise: float,
    missing: float = 0.0,
    seed: int = 0,
) -> Measurements:
    """Simulated measurements with Gaussian noise and a fraction `missing` of dropped samples."""
    rng = np.random.default_rng(seed)
    sim, _ = simulate(exp, np.asarray(values, dtype=float)[None, :], names, t, obs)
    y = sim[0] + noise * rng.standard_normal(sim[0].shape)
    y[rng.random(y.shape) < missing] = np.nan
    return Measurements(t, {c: y[:, j] for j, c in enumerate(obs)})


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(
        prog="python -m stepladder_env.analysis.identify",
        description="Estimate model/decorator parameters from a measurement CSV (columns: t "
        "and any of " + ", ".join(OBSERVATION_COLUMNS) + "; empty = missing) by batched "
        "least squares, with 95%% confidence intervals and a fit plot.",
    )
    ap.add_argument("csv", nargs="?", help="measurement CSV (omit with --demo)")
    ap.add_argument(
        "--demo",
        action="store_true",
        help="synthesize marker data of a Goswami compass step and fit it",
    )
    ap.add_argument("--preset", default="goswami")
    ap.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="FIELD=VALUE",
        help="known parameter values of the model",
    )
    ap.add_argument("--gait", default="compass", choices=["compass", "stepladder"])
    ap.add_argument("--mode", default="A", choices=["A", "B", "DS"])
    ap.add_argument("--q0", default="0,0,-0.2187,0.3234,0", help="xA,yA,θ1,θ2,θ3 at t = 0")
    ap.add_argument("--qd0", default="0,0,1.0918,0.3772,0")
    ap.add_argument("--decorator", default="", help="offset,amp,omega,phase of θ3(t)")
    ap.add_argument("--fit", default="m_hip,a", help="comma-separated names to estimate")
    ap.add_argument("--x0", default=None, help="initial guesses (default: the model's values)")
    ap.add_argument("--sigma-angle", type=float, default=1e-3, help="[rad]")
    ap.add_argument("--sigma-marker", type=float, default=1e-3, help="[m]")
    ap.add_argument("--png", default=None, help="write the fit plot (folders are created)")
    ap.add_argument(
        "--video",
        default=None,
        help="fit a video of coloured markers instead of a CSV (stepladder_env.analysis.video): "
        "the start state in its first tracked frame and, with a decorator marker, the decorator "
        "motion are estimated too; --mode and --gait say how it starts",
    )
    ap.add_argument("--markers", default="foot_a,hip,foot_b,torso", help="markers to track")
    ap.add_argument("--board", default=None, help="calibration image of a level checkerboard")
    ap.add_argument("--board-size", default="9x6", help="its inner corners, COLSxROWS")
    ap.add_argument("--square", type=float, default=0.1, help="its square side [m]")
    ap.add_argument("--ground-px", default=None, help="x1,y1,x2,y2: two pixels on the ground line")
    ap.add_argument("--ground-length", type=float, default=None, help="their distance [m]")
    ap.add_argument("--csv-out", default=None, help="write the tracked measurement CSV here")
    ap.add_argument(
        "--video-demo",
        default=None,
        metavar="OUTDIR",
        help="render the test clips (ladder, compass), fit them and write the figures and table",
    )
    args = ap.parse_args(argv)
    writable_output(ap, "--png", args.png)
    writable_output(ap, "--csv-out", args.csv_out)
    names = [s.strip() for s in args.fit.split(",") if s.strip()]
    if args.video_demo:
        from stepladder_env.analysis import video_fit

        for r in video_fit.video_demo(args.video_demo):
            print(f"{r.case.name}:\n{r.result.fit.report()}")
        print(f"wrote {args.video_demo}/video_identify.md and its figures")
        return 0
    if args.video:
        return _main_video(ap, args, names)
    if args.demo:
        exp, truth = demo_experiment()
        t = np.linspace(0.0, 0.7, 71)
        obs = ["hip_x", "hip_y", "foot_b_x", "foot_b_y"]
        truth = {k: truth[k] for k in names} if set(names) <= set(truth) else truth
        names = list(truth)
        meas = synthesize(
            exp,
            names,
            np.array([truth[k] for k in names]),
            t,
            obs,
            noise=args.sigma_marker,
            missing=0.1,
        )
        x0 = np.array([truth[k] * 0.7 for k in names])
    else:
        if not args.csv:
            ap.error("give a measurement CSV or --demo")
        try:
            meas = load_measurements(args.csv)
        except (OSError, ValueError) as e:
            ap.error(f"{args.csv}: {e.strerror}" if isinstance(e, OSError) else str(e))
        p = Params.preset(args.preset)
        for s in args.set:
            k, v = s.split("=", 1)
            p = p.replace(**{k.strip(): float(v)})
        dec = {}
        if args.decorator:
            dec = dict(zip(DECORATOR_KEYS, (float(v) for v in args.decorator.split(","))))
        exp = Experiment(
            p,
            args.mode,
            np.array([float(v) for v in args.q0.split(",")]),
            np.array([float(v) for v in args.qd0.split(",")]),
            gait=args.gait,
            decorator=dec,
        )
        truth = None
        pd = p.to_dict()
        x0 = (
            np.array([float(v) for v in args.x0.split(",")])
            if args.x0
            else np.array([pd[k] if k in pd else dec.get(k, 0.0) for k in names])
        )
    fit = identify(meas, exp, names, x0, sigma_angle=args.sigma_angle, sigma_marker=args.sigma_marker)
    print(fit.report())
    if truth:
        print("true: " + ", ".join(f"{k} = {v}" for k, v in truth.items()))
    if args.png:
        plot_fit(meas, exp, fit, args.png, truth)
        print(f"wrote {args.png}")
    return 0


def _main_video(ap: argparse.ArgumentParser, args: argparse.Namespace, names: list[str]) -> int:
    from stepladder_env.analysis import video_fit

    try:
        p = Params.preset(args.preset)
        for s in args.set:
            k, v = s.split("=", 1)
            p = p.replace(**{k.strip(): float(v)})
        exp = Experiment(p, args.mode, gait=args.gait)
        board = ground = None
        if args.board:
            import cv2

            image = cv2.imread(args.board, cv2.IMREAD_COLOR)
            if image is None:
                raise ValueError(f"--board {args.board}: not an image")
            cols, rows = (int(v) for v in args.board_size.lower().split("x"))
            board = (cv2.cvtColor(image, cv2.COLOR_BGR2RGB), (cols, rows), args.square)
        elif args.ground_px:
            if args.ground_length is None:
                raise ValueError("--ground-px needs --ground-length (their distance in metres)")
            g = [float(v) for v in args.ground_px.split(",")]
            ground = (np.array(g[:2]), np.array(g[2:4]), args.ground_length)
        markers = tuple(m.strip() for m in args.markers.split(",") if m.strip())
        res = video_fit.fit_video(
            args.video,
            exp,
            names,
            markers=markers,
            board=board,
            ground=ground,
            csv_out=args.csv_out,
            sigma_marker=args.sigma_marker,
        )
    except FileNotFoundError as e:
        ap.error(f"{e.filename}: no such file")
    except (OSError, ValueError, KeyError) as e:
        ap.error(str(e))
    print(res.fit.report())
    if args.csv_out:
        print(f"wrote {args.csv_out}")
    if args.png:
        plot_fit(res.meas, res.exp, res.fit, args.png)
        print(f"wrote {args.png}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
