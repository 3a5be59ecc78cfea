"""The forward problem: which open-loop inputs walk the stepladder, how fast, at what cost.

Two open-loop actuations (MODEL.md §5):

- ``decorator``: θ3(t) = offset + amp·sin(omega·t + phase) + amp2·sin(2·omega·t + phase2)
  (the 5-DOF model, preset ``stepladder``), its drive reacting where ``mount`` says
  (MODEL.md §8: ``hip``, the paper's model and the default; ``leg_b``; ``leg_a``);
- ``impulse``: the 4-DOF model (decorator removed); each cycle of length ``period`` a hip
  impulse of magnitude ``impulse`` [N s] in direction ``direction`` (clockwise from the upward
  vertical, so 90° is straight forward) at the cycle start, optionally a second one
  (``impulse2``, ``direction2``) at ``tau2``·period.

Any of these motion parameters, the initial half-opening ``half_angle``, any physical
parameter of :class:`~stepladder_env._core.Params` (``m_torso``, ``l_torso``, ``slope``,
``mu``, …) and the decorator ``mount`` can be a grid axis; every point starts from rest in
double support.

Windows. Each point is simulated for its own ``settle_cycles + eval_cycles`` cycles (its own
2π/omega for the decorator) and measured over its own last ``eval_cycles``: its numbers do not
depend on the other points of a batch, bit for bit (a test). ``Simulator.advance`` takes one
duration for the whole batch, so the points are batched by cycle length (and mount): one
:class:`~stepladder_env._core.Simulator` per distinct omega, advanced in ``ceil(T/dt)`` equal
steps per cycle T, so a window's ends fall on call boundaries. (A single batch on a common time
grid ended every window at the batch's end, i.e. after the slowest omega's cycles, and cut
each walker's integration at the other walkers' grid times; its results depended on the
batch.) The default 8100-point grid is 30 batches of 270 per mount.

Per point (one CSV row):

- ``status``: ``ok`` or the failure name (MODEL.md §4), at the end of the point's window;
  ``t_end`` [s]: when the run ended (the window's end, or the failure);
- ``label``: the walking label of MODEL.md §9 over the window (``walks``, ``skates``,
  ``mixed``, ``stands``, ``short`` from :func:`~stepladder_env.analysis.walking.measure_walking`
  with the window's events and the feet's positions, one cycle per drive period or impulse
  period), ``failed`` for a point that did not finish its window; ``walks``: label ``walks``;
- ``advances``: no failure and both feet *and* the hip advance by more than
  ``walk_threshold`` per cycle (the study's earlier ``walks``: skating counts, a ladder that
  only leans or slides once does not; the optimizer ranks by it);
- ``foot_a_per_cycle``, ``foot_b_per_cycle``, ``hip_per_cycle``: net advance per cycle [m];
  ``foot_a_air_per_cycle``, ``foot_b_air_per_cycle``: the part made in the air (§9);
- ``distance`` of the hip along the slope and ``speed`` over the window;
  ``cost_of_transport`` = input energy (the ledger's |drive work| + |hip work|: ∫|Q3 (θ̇3 − θ̇k)|
  plus the impacts' |drive work| for the decorator, θ̇k = 0 with the hip mount, Σ|ΔKE| of the
  impulses) / (M g distance);
- ``gait_period``: for the decorator the median interval between touchdowns of foot B in the
  window (NaN if it never lifts); for impulse schedules m·period for the smallest m ≤ 4 with
  the shape state (θ1, θ2, q̇) at the last cycle end equal to that m cycles before (to
  ``PERIODIC_TOL``; NaN: not periodic yet), and ``cycle_residual`` = that difference for m = 1;
- ``closed_touchdowns``: touchdowns at which the two feet coincide (|s_A − s_B| <
  ``CLOSED_FEET``), i.e. the ladder closed, θ1 = θ2. There the touchdown and ``legs_crossed``
  guards vanish together; when the touchdown wins the tie, the core's map into double support
  with coincident feet is degenerate (it sets θ1 = θ2 = 0, moving the hip, and the next flow
  ends ``numerical``; or A lifts and the crossed legs go unnoticed until ``flight`` or
  ``fall``). Every ``numerical`` ending of the decorator grid is one; such a point's failure
  is ``legs_crossed`` in truth (a strict xfail in ``tests/test_analysis.py`` until the core
  is fixed).

The optimizer (:func:`optimize`) looks for the energy-optimal open-loop regime: CMA-ES (the
``cma`` package) over chosen motion parameters; each generation is one batch per cycle
length.

CLI: ``python -m stepladder_env.analysis.param_study --help``.
"""

from __future__ import annotations

import argparse
import csv
import math
import warnings
from collections import Counter
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from stepladder_env._core import PARAM_FIELDS, Params, Simulator
from stepladder_env.analysis.outputs import writable_output
from stepladder_env.analysis.walking import measure_walking

DECORATOR_KEYS = ("offset", "amp", "omega", "phase", "amp2", "phase2")
IMPULSE_KEYS = ("impulse", "direction", "impulse2", "direction2", "tau2", "period")
#: Where the decorator's drive reacts (MODEL.md §8); "hip" is the paper's model.
MOUNTS = ("hip", "leg_b", "leg_a")
#: Motion defaults [rad, rad/s, N s, rad, s]; `half_angle` is the initial half-opening [rad].
DEFAULTS = {
    "half_angle": 0.35,
    "offset": 0.0,
    "amp": 0.5,
    "omega": 6.0,
    "phase": 0.0,
    "amp2": 0.0,
    "phase2": 0.0,
    "impulse": 3.0,
    "direction": math.radians(80.0),
    "impulse2": 0.0,
    "direction2": math.radians(90.0),
    "tau2": 0.5,
    "period": 0.3,
}
#: |Δ(θ1, θ2, q̇)| below which two cycle ends count as the same state (period detection).
PERIODIC_TOL = 1e-4
#: Feet closer than this along the slope at a touchdown count as coincident [m].
CLOSED_FEET = 1e-9
#: The label of a point that did not finish its window (not one of walking.LABELS).
FAILED = "failed"
ANGLE_KEYS = {
    "offset",
    "amp",
    "phase",
    "amp2",
    "phase2",
    "direction",
    "direction2",
    "half_angle",
    "slope",
}
#: Colour of a heat-map cell without data (every point failed / none advances).
EMPTY_CELL = "0.35"
#: The CLI's default decorator grid: MODEL.md §7's 8100 single sinusoids.
DECORATOR_GRID = ("amp=5:90:30", "omega=2:20:30", "offset=-30,0,30", "slope=0,3,6")
IMPULSE_GRID = ("impulse=0.5:8:31", "direction=-90:90:61")


@dataclass
class StudyConfig:
    """What is simulated: actuation, base parameters, horizon and the walking criterion."""

    actuation: str = "decorator"
    preset: str = "stepladder"
    params: dict = field(default_factory=dict)
    contact: str = "coulomb"
    #: Where the decorator's drive reacts for points without a ``mount`` column (MODEL.md §8).
    mount: str = "hip"
    settle_cycles: int = 4
    #: MODEL.md §9 judges walking over ≥ 10 cycles after settling (fewer: label "short").
    eval_cycles: int = 10
    #: Longest `advance` call [s]: a cycle T is advanced in ceil(T/dt) equal steps (the
    #: core's event cap counts per call).
    dt: float = 0.05
    walk_threshold: float = 0.005
    num_threads: int | None = 1

    def base_params(self) -> Params:
        p = Params.preset(self.preset)
        if self.actuation == "impulse":
            p = p.replace(m_torso=0.0, l_torso=0.0, i_torso=0.0)
        return p.replace(**self.params) if self.params else p


def grid(axes: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """The Cartesian product of named axes as flat columns (first axis slowest)."""
    names = list(axes)
    mesh = np.meshgrid(*[np.asarray(axes[k], dtype=float) for k in names], indexing="ij")
    return {k: m.ravel() for k, m in zip(names, mesh)}


def with_mounts(points: dict[str, np.ndarray], mounts: list[str]) -> dict[str, np.ndarray]:
    """`points` once per mount, mount-major, with a ``mount`` column (the study's mount axis)."""
    n = len(next(iter(points.values())))
    out = {k: np.tile(np.asarray(v), len(mounts)) for k, v in points.items()}
    out["mount"] = np.repeat(np.array(mounts, dtype=object), n)
    return out


def _column(points: dict[str, np.ndarray], key: str, n: int) -> np.ndarray:
    return np.asarray(points[key], dtype=float) if key in points else np.full(n, DEFAULTS[key])


def _positions(p_list: list[Params], q: np.ndarray) -> np.ndarray:
    """Slope coordinate s = t·p of foot A, hip and foot B, (N, 3) [m]."""
    ll = np.array([p.l for p in p_list])
    gam = np.array([p.slope for p in p_list])
    ax, ay, t1, t2 = q[:, 0], q[:, 1], q[:, 2], q[:, 3]
    hx, hy = ax + ll * np.sin(t1), ay + ll * np.cos(t1)
    bx, by = hx - ll * np.sin(t2), hy - ll * np.cos(t2)

    def s(x, y):
        return np.cos(gam) * x - np.sin(gam) * y

    return np.column_stack([s(ax, ay), s(hx, hy), s(bx, by)])


@dataclass
class _Run:
    """One batch's raw record: window ends, events and the end state, per env."""

    status: list[str]
    t_end: np.ndarray  # (n,) [s]
    s0: np.ndarray  # (n, 3) foot A, hip, foot B at the window's start [m]
    s1: np.ndarray  # (n, 3) at the end (or the failure)
    e0: np.ndarray  # (n,) input energy so far at the start [J]
    e1: np.ndarray
    airborne0: np.ndarray  # (n, 2) each foot in the air at the start
    window_events: list[list[dict[str, Any]]]
    closed_touchdowns: np.ndarray  # (n,) over the whole run
    shapes: list[np.ndarray]  # impulse: (θ1, θ2, q̇) at each cycle end, (n, 7) each


def _simulate(cfg: StudyConfig, mount: str, cycle_len: float, split: float | None,
              p_list: list[Params], cols: dict[str, np.ndarray]) -> _Run:
    """Runs one batch of points sharing `mount`, `cycle_len` and, for impulses, the time
    `split` · cycle_len of the second impulse (None: no second impulse), from rest in DS."""
    n = len(p_list)
    sim = Simulator(p_list, num_envs=n, contact=cfg.contact, num_threads=cfg.num_threads,
                    decorator_mount=mount)
    gam = np.array([p.slope for p in p_list])
    alpha = _column(cols, "half_angle", n)
    q = np.zeros((n, 5))
    qd = np.zeros((n, 5))
    q[:, 2], q[:, 3] = gam + alpha, gam - alpha
    if cfg.actuation == "decorator":
        off, amp, om, ph, amp2, ph2 = (_column(cols, k, n) for k in DECORATOR_KEYS)
        q[:, 4] = off + amp * np.sin(ph) + amp2 * np.sin(ph2)
        qd[:, 4] = amp * om * np.cos(ph) + 2 * amp2 * om * np.cos(ph2)
        sim.set_state(["DS"] * n, q, qd)
        sim.set_decorator_fourier(
            off,
            np.column_stack([amp, amp2]),
            np.column_stack([om, 2 * om]),
            np.column_stack([ph, ph2]),
        )
    else:
        sim.set_state(["DS"] * n, q, qd)
    window: list[list[dict[str, Any]]] = [[] for _ in range(n)]
    closed = np.zeros(n, dtype=int)
    in_window = False

    def collect() -> None:
        for i, evs in enumerate(sim.events()):
            for e in evs:
                if e["type"] == "touchdown" and abs(e["feet_s"][0] - e["feet_s"][1]) < CLOSED_FEET:
                    closed[i] += 1
            if in_window:
                window[i].extend(evs)

    def energy() -> np.ndarray:
        e = sim.energy()
        return e["drive_work_abs"] + e["hip_work_abs"]

    s0 = e0 = airborne0 = None
    shapes: list[np.ndarray] = []
    if cfg.actuation == "decorator":
        steps = max(1, math.ceil(cycle_len / cfg.dt - 1e-9))
        h = cycle_len / steps
    else:
        imp, dirn, imp2, dirn2 = (_column(cols, k, n) for k in IMPULSE_KEYS[:4])
        pulse1 = np.column_stack([imp * np.sin(dirn), imp * np.cos(dirn)])
        pulse2 = np.column_stack([imp2 * np.sin(dirn2), imp2 * np.cos(dirn2)])
    for cycle in range(cfg.settle_cycles + cfg.eval_cycles):
        if cycle == cfg.settle_cycles:
            in_window = True
            s0, e0 = _positions(p_list, sim.q), energy()
            airborne0 = sim.feet == 0
        if cfg.actuation == "decorator":
            for _ in range(steps):
                sim.advance(h)
                collect()
            continue
        sim.apply_hip_impulse(pulse1)
        collect()
        if split is not None:
            sim.advance(split * cycle_len)
            collect()
            sim.apply_hip_impulse(pulse2)
            collect()
            sim.advance((1 - split) * cycle_len)
        else:
            sim.advance(cycle_len)
        collect()
        shapes.append(np.column_stack([sim.q[:, 2:4], sim.qd]))
    assert s0 is not None and e0 is not None and airborne0 is not None  # settle_cycles ≥ 1
    return _Run(
        status=list(sim.status), t_end=sim.t.copy(), s0=s0, s1=_positions(p_list, sim.q),
        e0=e0, e1=energy(), airborne0=airborne0, window_events=window,
        closed_touchdowns=closed, shapes=shapes)


def evaluate(cfg: StudyConfig, points: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """Simulates every point of `points` (columns of equal length N), each over its own window.

    Columns may be motion keys, ``half_angle``, Params fields or ``mount`` (strings of
    :data:`MOUNTS`); missing ones take :data:`DEFAULTS` / the base parameters / ``cfg.mount``.
    Returns the input columns plus the metrics of the module docstring.
    """
    if cfg.settle_cycles < 1 or cfg.eval_cycles < 1:
        raise ValueError("settle_cycles and eval_cycles must be ≥ 1")
    n = len(next(iter(points.values())))
    unknown = set(points) - set(DEFAULTS) - set(PARAM_FIELDS) - {"mount"}
    if unknown:
        raise ValueError(
            f"unknown study columns {sorted(unknown)}; motion keys are "
            f"{sorted(DEFAULTS)}, parameters are {list(PARAM_FIELDS)}, and 'mount'"
        )
    if cfg.actuation not in ("decorator", "impulse"):
        raise ValueError(f"actuation must be 'decorator' or 'impulse', got {cfg.actuation!r}")
    mounts = (np.asarray(points["mount"], dtype=object) if "mount" in points
              else np.full(n, cfg.mount, dtype=object))
    bad = sorted(set(mounts.tolist()) - set(MOUNTS))
    if bad:
        raise ValueError(f"mount must be one of {MOUNTS}, got {bad}")
    base = cfg.base_params()
    phys = [k for k in points if k in PARAM_FIELDS]
    p_list = [
        base.replace(**{k: float(points[k][i]) for k in phys}) if phys else base for i in range(n)
    ]
    if cfg.actuation == "decorator":
        om = _column(points, "omega", n)
        if np.any(om <= 0):
            raise ValueError("omega must be > 0")
        cycle_len = 2 * math.pi / om
        splits: list[float | None] = [None] * n
    else:
        cycle_len = _column(points, "period", n)
        if np.any(cycle_len <= 0):
            raise ValueError("period must be > 0")
        tau2, imp2 = _column(points, "tau2", n), _column(points, "impulse2", n)
        splits = [float(t) if b != 0 and 0 < t < 1 else None for t, b in zip(tau2, imp2)]
    status = np.empty(n, dtype=object)
    t_end = np.empty(n)
    s0, s1 = np.empty((n, 3)), np.empty((n, 3))
    e0, e1 = np.empty(n), np.empty(n)
    airborne0 = np.empty((n, 2), dtype=bool)
    closed = np.empty(n, dtype=int)
    events: list[list[dict[str, Any]]] = [[] for _ in range(n)]
    shapes: list[list[np.ndarray]] = [[] for _ in range(n)]
    motion = {k: np.asarray(v) for k, v in points.items() if k in DEFAULTS}
    # One batch per (mount, cycle length, impulse split): the sequence of `advance` calls of
    # each point then depends on its own values only.
    groups: dict[tuple[str, float, float | None], list[int]] = {}
    for i, key in enumerate(zip(mounts.tolist(), cycle_len.tolist(), splits)):
        groups.setdefault(key, []).append(i)
    for (mount, length, split), idx_list in groups.items():
        idx = np.array(idx_list)
        run = _simulate(cfg, mount, length, split, [p_list[i] for i in idx_list],
                        {k: v[idx] for k, v in motion.items()})
        status[idx] = run.status
        t_end[idx], s0[idx], s1[idx], e0[idx], e1[idx] = run.t_end, run.s0, run.s1, run.e0, run.e1
        airborne0[idx], closed[idx] = run.airborne0, run.closed_touchdowns
        for j, i in enumerate(idx_list):
            events[i] = run.window_events[j]
            shapes[i] = [s[j] for s in run.shapes]
    ok = status == "ok"
    cycles = cfg.eval_cycles
    adv = s1 - s0  # (N, 3): foot A, hip, foot B
    per_cycle = adv / cycles
    window_t = cycles * cycle_len
    advances = ok & np.all(per_cycle > cfg.walk_threshold, axis=1)
    distance = adv[:, 1]
    speed = distance / window_t
    energy = e1 - e0
    mass_g = np.array([p.total_mass * p.g for p in p_list])
    cot = np.where(distance > 0, energy / (mass_g * np.maximum(distance, 1e-300)), np.inf)
    label = np.full(n, FAILED, dtype=object)
    air = np.full((n, 2), np.nan)
    period = np.full(n, np.nan)
    for i in np.nonzero(ok)[0].tolist():
        m = measure_walking(events[i], s0[i, [0, 2]].tolist(), s1[i, [0, 2]].tolist(), cycles,
                            airborne_start=airborne0[i].tolist())
        label[i] = m.label
        air[i] = m.air
        tds = [e["t"] for e in events[i] if e["type"] == "touchdown" and e["foot"] == "B"]
        if len(tds) >= 2:
            period[i] = float(np.median(np.diff(tds)))
    out: dict[str, np.ndarray] = {k: np.asarray(v) for k, v in points.items()}
    out.update(
        status=status,
        t_end=t_end,
        label=label,
        walks=label == "walks",
        advances=advances,
        distance=distance,
        speed=speed,
        input_energy=energy,
        cost_of_transport=cot,
        gait_period=period,
        hip_per_cycle=per_cycle[:, 1],
        foot_a_per_cycle=per_cycle[:, 0],
        foot_b_per_cycle=per_cycle[:, 2],
        foot_a_air_per_cycle=air[:, 0] / cycles,
        foot_b_air_per_cycle=air[:, 1] / cycles,
        closed_touchdowns=closed,
    )
    if cfg.actuation == "impulse":
        # Response period in cycles: the smallest m with shape(k) ≈ shape(k − m) at the end.
        n_shapes = len(shapes[0])
        res_m = np.array(
            [
                [np.linalg.norm(sh[-1] - sh[-1 - m]) for sh in shapes]
                for m in range(1, min(4, n_shapes - 1) + 1)
            ]
        ).reshape(-1, n)
        out["cycle_residual"] = res_m[0] if len(res_m) else np.full(n, np.nan)
        periodic = res_m < PERIODIC_TOL
        m_first = np.where(periodic.any(axis=0), periodic.argmax(axis=0) + 1, 0)
        out["gait_period"] = np.where(ok & (m_first > 0), m_first * cycle_len, np.nan)
    return out


def write_csv(result: dict[str, np.ndarray], path: str) -> None:
    keys = list(result)
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(keys)
        for row in zip(*(result[k] for k in keys)):
            w.writerow([f"{v:.6g}" if isinstance(v, float | np.floating) else v for v in row])


def outcome(result: dict[str, np.ndarray]) -> np.ndarray:
    """Per point: its §9 label if it finished its window, else its failure name."""
    return np.where(result["status"] == "ok", result["label"], result["status"])


def _mount_column(result: dict[str, np.ndarray]) -> np.ndarray:
    n = len(result["status"])
    return np.asarray(result["mount"], dtype=object) if "mount" in result else np.full(n, "")


def summary(result: dict[str, np.ndarray]) -> str:
    mounts = _mount_column(result)
    lines = []
    for mount in dict.fromkeys(mounts.tolist()):
        sel = mounts == mount
        lines += _summary_lines({k: np.asarray(v)[sel] for k, v in result.items()},
                                f"mount {mount}: " if mount else "")
    return "\n".join(lines)


def _summary_lines(result: dict[str, np.ndarray], prefix: str) -> list[str]:
    n = len(result["status"])
    adv = result["advances"]
    lines = [
        f"{prefix}{n} points, {int(result['walks'].sum())} walk (MODEL.md §9), "
        f"{int(adv.sum())} advance; outcome: "
        + ", ".join(f"{k} {v}" for k, v in Counter(outcome(result).tolist()).most_common())
    ]
    closed = result["closed_touchdowns"] > 0
    if closed.any():
        ends = Counter(result["status"][closed].tolist())
        lines.append(
            f"{prefix}{int(closed.sum())} points had a touchdown with coincident feet (the "
            "core's degenerate closed-ladder touchdown), ending: "
            + ", ".join(f"{k} {v}" for k, v in ends.most_common()))
    if adv.any():
        i = int(np.nanargmax(np.where(adv, result["speed"], -np.inf)))
        j = int(np.nanargmin(np.where(adv, result["cost_of_transport"], np.inf)))
        for tag, k in (("fastest", i), ("cheapest", j)):
            motion = {
                c: round(float(result[c][k]), 4)
                for c in result
                if c in DEFAULTS or c in PARAM_FIELDS
            }
            lines.append(
                f"{prefix}{tag} advancing: {motion} ({result['label'][k]}) speed "
                f"{result['speed'][k]:.4f} m/s, CoT {result['cost_of_transport'][k]:.3f}, "
                f"period {result['gait_period'][k]:.3f} s"
                + (
                    f", cycle residual {result['cycle_residual'][k]:.2e}"
                    if "cycle_residual" in result
                    else ""
                )
            )
    return lines


def _cell_maps(result: dict[str, np.ndarray], shape: tuple[int, ...]) -> dict[str, np.ndarray]:
    """Per cell of the first two axes, over the remaining ones: the best slower-foot advance
    per cycle of points without failure, the lowest CoT of advancing points, whether some
    point advances / walks (§9), and the most common outcome (label or failure)."""
    alive = (result["status"] == "ok").reshape(shape)
    adv_pts = result["advances"].reshape(shape)
    walk_pts = result["walks"].reshape(shape)
    # Walking needs both feet to advance: the slower foot's advance per cycle.
    slower = np.minimum(result["foot_a_per_cycle"], result["foot_b_per_cycle"])
    adv = np.where(alive, slower.reshape(shape), np.nan)
    ct = np.where(adv_pts, result["cost_of_transport"].reshape(shape), np.nan)
    other = tuple(range(2, len(shape)))
    best_adv = np.full(shape[:2], np.nan)
    best_ct = np.full(shape[:2], np.nan)
    any_alive = np.asarray(alive.any(axis=other) if other else alive)
    any_adv = np.asarray(adv_pts.any(axis=other) if other else adv_pts)
    any_walk = np.asarray(walk_pts.any(axis=other) if other else walk_pts)
    with warnings.catch_warnings():  # all-NaN cells are masked out below
        warnings.simplefilter("ignore", RuntimeWarning)
        adv_best_all = np.nanmax(adv, axis=other) if other else adv
        ct_best_all = np.nanmin(ct, axis=other) if other else ct
    best_adv[any_alive] = adv_best_all[any_alive]
    best_ct[any_adv] = ct_best_all[any_adv]
    ends = outcome(result).reshape(shape)
    common = np.empty(shape[:2], dtype=object)
    for idx in np.ndindex(*shape[:2]):
        cell = np.atleast_1d(np.asarray(ends[idx], dtype=object)).ravel().tolist()
        common[idx] = Counter(cell).most_common(1)[0][0]
    return {"adv": best_adv, "cot": best_ct, "any_adv": any_adv, "any_walk": any_walk,
            "common": common}


def plot_heatmaps(
    result: dict[str, np.ndarray], axes: dict[str, np.ndarray], path: str, title: str = ""
) -> None:
    """The first two axes as y/x; over the remaining axes per cell: the best advance per cycle
    of the slower foot among points without failure (+: some point advances, *: some point
    walks by MODEL.md §9), the lowest cost of transport among advancing points, and the most
    common outcome (§9 label, or the failure). Dark grey (:data:`EMPTY_CELL`): no such point
    (the diverging map's zero is a light grey).

    With a ``mount`` column of several mounts (rows mount-major, each the grid of `axes`),
    one column of panels per mount, side by side, on shared colour scales."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = list(axes)
    if len(names) < 2:
        raise ValueError("heat maps need at least two grid axes")
    shape = tuple(len(axes[k]) for k in names)
    mounts = _mount_column(result)
    order = list(dict.fromkeys(mounts.tolist()))
    cells = []
    for mount in order:
        sel = mounts == mount
        if sel.sum() != math.prod(shape):
            raise ValueError(f"mount {mount!r}: {int(sel.sum())} points, the grid has "
                             f"{math.prod(shape)}")
        cells.append(_cell_maps({k: np.asarray(v)[sel] for k, v in result.items()}, shape))
    reasons = sorted({str(c) for m in cells for c in m["common"].ravel()})
    code = {r: k for k, r in enumerate(reasons)}

    def ext(k):
        v = np.asarray(axes[k], dtype=float)
        v = np.degrees(v) if k in ANGLE_KEYS else v
        d = (v[-1] - v[0]) / max(len(v) - 1, 1) / 2
        if d == 0:  # a one-value axis: a cell of width 10 % of the value (or 1)
            d = 0.05 * abs(v[0]) or 0.5
        return v[0] - d, v[-1] + d

    units = {"omega": "rad/s", "impulse": "N s", "impulse2": "N s", "period": "s"}

    def label(k):
        return f"{k} [deg]" if k in ANGLE_KEYS else f"{k} [{units.get(k, '-')}]"

    def shown(k):
        v = np.asarray(axes[k], dtype=float)
        return np.degrees(v) if k in ANGLE_KEYS else v

    extent = (*ext(names[1]), *ext(names[0]))
    finite = np.concatenate([m["adv"][np.isfinite(m["adv"])] for m in cells])
    adv_lim = float(np.max(np.abs(finite))) if finite.size else 1.0
    cots = np.concatenate([m["cot"][np.isfinite(m["cot"])] for m in cells])
    cot_lim = (float(cots.min()), float(cots.max())) if cots.size else (0.0, 1.0)
    ncol = len(order)
    if ncol == 1:  # one mount: the three panels in a row
        fig, row = plt.subplots(1, 3, figsize=(15, 4.2))
        ax = row.reshape(3, 1)
    else:  # a column of panels per mount, side by side
        fig, ax = plt.subplots(3, ncol, figsize=(5.6 * ncol, 11.5), squeeze=False)
    status_cmap = plt.get_cmap("tab10", len(reasons))
    for c, (mount, m) in enumerate(zip(order, cells)):
        head = f"mount {mount}: " if mount else ""
        panels = (
            (ax[0, c], m["adv"], "slower foot advance per cycle [m]", "coolwarm",
             {"vmin": -adv_lim, "vmax": adv_lim}, "best slower-foot advance (no failure)"),
            (ax[1, c], m["cot"], "cost of transport", "magma_r",
             {"vmin": cot_lim[0], "vmax": cot_lim[1]}, "lowest CoT (advancing points)"),
        )
        for a, data, lab, cmap, kw, ttl in panels:
            a.set_facecolor(EMPTY_CELL)
            im = a.imshow(data.astype(float), origin="lower", aspect="auto", extent=extent,
                          cmap=cmap, **kw)
            fig.colorbar(im, ax=a, label=lab)
            a.set(xlabel=label(names[1]), ylabel=label(names[0]), title=head + ttl)
        if not m["any_adv"].any():
            ax[1, c].text(0.5, 0.5, "no point advances", transform=ax[1, c].transAxes,
                          ha="center", color="white")
        for key, marker, lab in (("any_adv", "k+", "advances"), ("any_walk", "g*", "walks (§9)")):
            if m[key].any():
                ys, xs = np.nonzero(m[key])
                ax[0, c].plot(shown(names[1])[xs], shown(names[0])[ys], marker, ms=5, label=lab)
        if m["any_adv"].any() or m["any_walk"].any():
            ax[0, c].legend(loc="upper right", fontsize=8)
        common = np.vectorize(lambda r: code[str(r)])(m["common"])
        im = ax[2, c].imshow(common, origin="lower", aspect="auto", extent=extent,
                             cmap=status_cmap, vmin=-0.5, vmax=len(reasons) - 0.5)
        cb = fig.colorbar(im, ax=ax[2, c], ticks=range(len(reasons)))
        cb.ax.set_yticklabels(reasons)
        ax[2, c].set(xlabel=label(names[1]), ylabel=label(names[0]),
                     title=head + "most common outcome")
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


@dataclass
class OptimumResult:
    x: dict[str, float]
    cost_of_transport: float
    speed: float
    history: list[float]
    evaluations: int
    #: The best candidate advances (else `cost_of_transport` is the penalty 1e3 − progress).
    advances: bool = True


def optimize(
    cfg: StudyConfig,
    bounds: dict[str, tuple[float, float]],
    fixed: dict[str, float] | None = None,
    generations: int = 15,
    popsize: int = 32,
    seed: int = 0,
    x0: dict[str, float] | None = None,
) -> OptimumResult:
    """Minimises the cost of transport over the motion parameters in `bounds`.

    CMA-ES (the ``cma`` package) in the unit cube of the bounds, from the cube's centre or
    `x0` (step 1/4, or 1/8 from `x0`); each generation of `popsize` candidates is one call of
    :func:`evaluate` (one batch per cycle length: with omega free, one per candidate). Points
    that do not advance rank by a penalty 1e3 − hip progress, so the search first finds
    progress, then cheap progress (skating counts, see the ``label`` column). `history`: the
    best score after each generation.
    """
    import cma

    names = list(bounds)
    lo = np.array([bounds[k][0] for k in names])
    hi = np.array([bounds[k][1] for k in names])
    start = np.full(len(names), 0.5) if x0 is None else \
        np.clip((np.array([x0[k] for k in names], dtype=float) - lo) / (hi - lo), 0, 1)
    es = cma.CMAEvolutionStrategy(start, 0.25 if x0 is None else 0.125, {
        "bounds": [0, 1], "popsize": popsize, "seed": seed + 1, "verbose": -9,
        "maxiter": generations})
    best: tuple[float, np.ndarray, float, bool] = (np.inf, lo + start * (hi - lo), np.nan, False)
    history, evaluations = [], 0
    fixed = fixed or {}
    while not es.stop():
        u = np.array(es.ask())
        x = lo + u * (hi - lo)
        pts = {k: x[:, j] for j, k in enumerate(names)}
        pts.update({k: np.full(len(x), v) for k, v in fixed.items()})
        r = evaluate(cfg, pts)
        evaluations += len(x)
        score = np.where(r["advances"], r["cost_of_transport"], 1e3 - np.nan_to_num(r["distance"]))
        es.tell(list(u), [float(v) for v in score])
        k = int(np.argmin(score))
        if score[k] < best[0]:
            best = (float(score[k]), x[k].copy(), float(r["speed"][k]), bool(r["advances"][k]))
        history.append(best[0])
    return OptimumResult(
        {k: float(v) for k, v in zip(names, best[1])},
        best[0],
        best[2],
        history,
        evaluations,
        best[3],
    )


def parse_axis(spec: str) -> tuple[str, np.ndarray]:
    """``name=lo:hi:n`` (inclusive linspace) or ``name=v1,v2,...``; angles in degrees."""
    if "=" not in spec:
        raise ValueError(f"axis {spec!r}: expected name=lo:hi:n or name=v1,v2,...")
    name, vals = spec.split("=", 1)
    name = name.strip()
    if ":" in vals:
        lo, hi, num = vals.split(":")
        v = np.linspace(float(lo), float(hi), int(num))
    else:
        v = np.array([float(s) for s in vals.split(",")])
    if name in ANGLE_KEYS:
        v = np.radians(v)
    return name, v


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(
        prog="python -m stepladder_env.analysis.param_study",
        description="Open-loop parameter study of the stepladder (batched runs, each point over "
        "its own window): CSV table, heat maps, and an optimizer of the cost of transport.",
        epilog="Axes: --axis name=lo:hi:n or name=v1,v2 (angles in degrees). Motion keys: "
        + ", ".join(DEFAULTS)
        + "; physical: any Params field. Default grid: "
        + " ".join(DECORATOR_GRID)
        + " (decorator; MODEL.md §7's 8100 sinusoids), "
        + " ".join(IMPULSE_GRID)
        + " (impulse).",
    )
    ap.add_argument("--actuation", choices=["decorator", "impulse"], default="decorator")
    ap.add_argument("--axis", action="append", default=[], metavar="NAME=SPEC")
    ap.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help="fix a motion key or parameter (angles in degrees)",
    )
    ap.add_argument(
        "--mount",
        nargs="+",
        choices=MOUNTS,
        default=["hip"],
        help="where the decorator's drive reacts (MODEL.md §8), an axis of the study: "
        "hip (the paper's model, default), leg_b, leg_a; two or more give the picture one "
        "column per mount",
    )
    ap.add_argument("--contact", choices=["coulomb", "stick"], default="coulomb")
    ap.add_argument("--settle-cycles", type=int, default=4)
    ap.add_argument("--eval-cycles", type=int, default=10,
                    help="window after settling (MODEL.md §9 labels need ≥ 10)")
    ap.add_argument("--walk-threshold", type=float, default=0.005, help="[m per cycle]")
    ap.add_argument("--csv", default=None, help="write the table (folders are created)")
    ap.add_argument("--png", default=None, help="write the heat maps (folders are created)")
    ap.add_argument(
        "--optimize",
        action="append",
        default=[],
        metavar="NAME=LO:HI",
        help="optimise these motion keys (degrees for angles) after the grid",
    )
    ap.add_argument("--generations", type=int, default=15)
    ap.add_argument("--popsize", type=int, default=32)
    ap.add_argument("--threads", type=int, default=1)
    args = ap.parse_args(argv)
    writable_output(ap, "--csv", args.csv)
    writable_output(ap, "--png", args.png)
    if args.settle_cycles < 1 or args.eval_cycles < 1:
        ap.error("--settle-cycles and --eval-cycles must be ≥ 1")
    fixed: dict[str, float] = {}
    for s in args.set:
        k, v = s.split("=", 1)
        fixed[k.strip()] = math.radians(float(v)) if k.strip() in ANGLE_KEYS else float(v)
    phys = {k: v for k, v in fixed.items() if k in PARAM_FIELDS}
    motion = {k: v for k, v in fixed.items() if k not in PARAM_FIELDS}
    mounts = list(dict.fromkeys(args.mount))
    if args.actuation == "impulse" and mounts != ["hip"]:
        ap.error("--mount: the impulse study has no decorator (4-DOF), so no mount")
    cfg = StudyConfig(
        actuation=args.actuation,
        params=phys,
        contact=args.contact,
        mount=mounts[0],
        settle_cycles=args.settle_cycles,
        eval_cycles=args.eval_cycles,
        walk_threshold=args.walk_threshold,
        num_threads=args.threads,
    )
    specs = args.axis or list(DECORATOR_GRID if args.actuation == "decorator" else IMPULSE_GRID)
    try:
        axes = dict(parse_axis(s) for s in specs)
    except ValueError as e:
        ap.error(str(e))
    pts = grid(axes)
    n = len(next(iter(pts.values())))
    pts.update({k: np.full(n, v) for k, v in motion.items()})
    if args.actuation == "decorator":
        pts = with_mounts(pts, mounts)
    res = evaluate(cfg, pts)
    print(summary(res))
    if args.csv:
        write_csv(res, args.csv)
        print(f"wrote {args.csv}")
    if args.png:
        where = f" per mount, mount {' vs '.join(mounts)}" if "mount" in res else ""
        plot_heatmaps(
            res, axes, args.png,
            title=f"{args.actuation} open loop, {n} points{where}, "
            f"{args.settle_cycles} + {args.eval_cycles} cycles",
        )
        print(f"wrote {args.png}")
    if args.optimize:
        bounds = {}
        for s in args.optimize:
            k, v = s.split("=", 1)
            lo, hi = (float(t) for t in v.split(":"))
            if k in ANGLE_KEYS:
                lo, hi = math.radians(lo), math.radians(hi)
            bounds[k.strip()] = (lo, hi)
        for mount in mounts:
            adv = res["advances"] & (_mount_column(res) == mount if "mount" in res else True)
            # Start from the grid's cheapest advancing point of this mount when there is one.
            x0 = None
            if adv.any():
                j = int(np.argmin(np.where(adv, res["cost_of_transport"], np.inf)))
                x0 = {
                    k: float(np.clip(res[k][j] if k in res else DEFAULTS[k], *bounds[k]))
                    for k in bounds
                }
            cfg.mount = mount
            opt = optimize(
                cfg,
                bounds,
                fixed={k: v for k, v in motion.items() if k not in bounds},
                generations=args.generations,
                popsize=args.popsize,
                x0=x0,
            )
            shown = {
                k: (round(math.degrees(v), 3) if k in ANGLE_KEYS else round(v, 4))
                for k, v in opt.x.items()
            }
            print(
                (f"mount {mount}: " if "mount" in res else "")
                + f"optimum ({opt.evaluations} evaluations, angles in deg): {shown} "
                + (f"CoT {opt.cost_of_transport:.4f} speed {opt.speed:.4f} m/s" if opt.advances
                   else "no candidate advances")
            )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
