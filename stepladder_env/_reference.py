"""Slow, readable reference of the stepladder walker (the oracle of the fast Rust path).

This module is the physics contract of ``MODEL.md`` written out in numpy/scipy, one
function per equation, under the symbols of the model. It is derived independently of the
Rust core and never imports it: the fast path is tested against these functions, the way
tiktoken tests its core against ``_educational.py``. Nothing here is fast; everything here
is meant to be read next to ``MODEL.md``.

Conventions (``MODEL.md`` §1)
-----------------------------
- World frame: x forward, y up, gravity −g ŷ. Ground: the line y = −x tan γ.
  Slope tangent t = (cos γ, −sin γ), normal n = (sin γ, cos γ);
  height h(p) = n·p, distance along the slope s(p) = t·p.
- Angles clockwise from the upward vertical, u(θ) = (sin θ, cos θ), u'(θ) = (cos θ, −sin θ).
- Extended coordinates q = (x_A, y_A, θ1, θ2, θ3):
  hip = p_A + l u(θ1),  p_B = hip − l u(θ2),
  COM of leg A = p_A + a u(θ1),  COM of leg B = hip − b u(θ2),
  decorator COM = hip + l_torso u(θ3).
  The index set f = (0, 1, 2, 3) holds the free coordinates; θ3 (index 4) is prescribed.
- Parameters are a plain dict with the keys of ``MODEL.md`` §1 (see ``PARAM_KEYS``).
- Contact state of a foot: ``"off"``, ``"stick"``, ``"slide+"``, ``"slide-"`` (sliding with
  sign(v_t) = ±1, Coulomb force λ_t = −μ λ_n sign(v_t)). Feet are always ordered (A, B);
  λ and Λ are (2, 2) arrays, row k = foot k, columns (tangential, normal) in the slope frame.
- Where the decorator's drive reacts (``MODEL.md`` §8): ``mount`` = ``"hip"`` (the paper's
  model, §2–3, the default of every function), ``"leg_a"`` or ``"leg_b"``. The drive's
  generalized force is Q3 B with B = e_θ3 (hip) or B = e_θ3 − e_θk (mount leg k, θk = θ1 for
  A, θ2 for B); eliminating Q3, row θk of every contact and impact system is row θk + row θ3.

Why some things are done the way they are
-----------------------------------------
- D(q) is written entry by entry as in ``MODEL.md`` §2. Its derivatives ∂D/∂q_k, needed for
  the Christoffel symbols, are taken by complex-step differentiation,
  ∂D/∂q_k = Im D(q + iε e_k)/ε: every entry of D is analytic in q, so this is exact to
  rounding (no subtractive cancellation) and keeps a single closed form (D itself) as the
  only hand-written model of the inertia. A hand-derived C(q, q̇) would be a second,
  unchecked derivation.
- Every linear system is solved (``numpy.linalg.solve``), never inverted.
- Single support is integrated in the reduced coordinates (θ1, θ2) with the stance foot as a
  fixed anchor (the extended coordinates are rebuilt from it), so the stance foot cannot
  drift; the accelerations still come from the extended KKT system below.
"""

from itertools import combinations, product

import numpy as np
from scipy.integrate import solve_ivp

# ---------------------------------------------------------------------------------------
# Parameters (MODEL.md §1)
# ---------------------------------------------------------------------------------------

#: Keys of a parameter dict, with their units.
PARAM_KEYS = {
    "a": "m",  # foot -> leg COM
    "b": "m",  # leg COM -> hip; leg length l = a + b
    "m_leg": "kg",  # mass of one leg
    "i_leg": "kg m^2",  # inertia of one leg about its COM
    "m_hip": "kg",  # point mass at the hip
    "m_torso": "kg",  # decorator mass (0: the 4-DOF model)
    "l_torso": "m",  # hip -> decorator COM
    "i_torso": "kg m^2",  # decorator inertia about its COM
    "g": "m/s^2",  # gravity
    "slope": "rad",  # ground slope γ (>= 0: downhill in +x)
    "mu": "-",  # Coulomb friction coefficient
}

PRESETS = {
    # Goswami, Thuilot, Espiau: the classic passive compass gait.
    "goswami": {"a": 0.5, "b": 0.5, "m_leg": 5.0, "i_leg": 0.0, "m_hip": 10.0,
                "m_torso": 0.0, "l_torso": 0.0, "i_torso": 0.0,
                "g": 9.81, "slope": np.deg2rad(3.0), "mu": 0.7},
    # Garcia, Chatterjee, Ruina, Coleman 1998: the simplest walker (m_leg -> 0).
    "garcia": {"a": 0.0, "b": 1.0, "m_leg": 1e-7, "i_leg": 0.0, "m_hip": 1.0,
               "m_torso": 0.0, "l_torso": 0.0, "i_torso": 0.0,
               "g": 1.0, "slope": 0.009, "mu": 0.7},
    # A realistic ladder: rod-like legs (i_leg = m_leg l^2 / 12) and a decorator.
    "stepladder": {"a": 0.6, "b": 0.6, "m_leg": 3.0, "i_leg": 3.0 * 1.2**2 / 12, "m_hip": 0.5,
                   "m_torso": 20.0, "l_torso": 0.3, "i_torso": 0.2,
                   "g": 9.81, "slope": 0.0, "mu": 0.7},
}

FEET = ("A", "B")
CONTACT_STATES = ("off", "stick", "slide+", "slide-")
_FREE = slice(0, 4)  # f: the free coordinates (x_A, y_A, θ1, θ2)
_TH3 = 4  # index of the prescribed decorator angle θ3
#: Where the decorator's drive reacts (MODEL.md §8) → the index of the coordinate θk whose row
#: gains row θ3 (None: the hip, the drive reacts on nothing inside the system).
MOUNTS = {"hip": None, "leg_a": 2, "leg_b": 3}


def check_params(p):
    """Raise ``ValueError`` naming the field when a parameter dict is not a valid model."""
    missing = [k for k in PARAM_KEYS if k not in p]
    if missing:
        raise ValueError(f"missing parameter(s): {', '.join(missing)}")
    for k in PARAM_KEYS:
        if not np.isfinite(p[k]):
            raise ValueError(f"parameter {k!r} must be finite, got {p[k]!r}")
    for k in ("a", "b", "m_leg", "i_leg", "m_hip", "m_torso", "l_torso", "i_torso", "mu"):
        if p[k] < 0:
            raise ValueError(f"parameter {k!r} must be >= 0, got {p[k]!r}")
    if p["a"] + p["b"] <= 0:
        raise ValueError("leg length l = a + b must be > 0")
    if p["m_leg"] <= 0:
        raise ValueError("parameter 'm_leg' must be > 0")
    if p["g"] <= 0:
        raise ValueError("parameter 'g' must be > 0")
    if not 0 <= p["slope"] < np.pi / 2:
        raise ValueError("parameter 'slope' must be in [0, pi/2)")


def leg_length(p):
    """l = a + b."""
    return p["a"] + p["b"]


def total_mass(p):
    """M = m_hip + 2 m_leg + m_torso."""
    return p["m_hip"] + 2 * p["m_leg"] + p["m_torso"]


def slope_frame(p):
    """(t, n): slope tangent t = (cos γ, −sin γ) and normal n = (sin γ, cos γ)."""
    gam = p["slope"]
    return np.array([np.cos(gam), -np.sin(gam)]), np.array([np.sin(gam), np.cos(gam)])


def _u(theta):
    """u(θ) = (sin θ, cos θ): unit vector at angle θ clockwise from the upward vertical."""
    return np.array([np.sin(theta), np.cos(theta)])


def _du(theta):
    """u'(θ) = du/dθ = (cos θ, −sin θ)."""
    return np.array([np.cos(theta), -np.sin(theta)])


def _vector(x, n=5):
    """x as a length-n array, float64 (complex kept, for complex-step differentiation)."""
    x = np.asarray(x)
    if not np.iscomplexobj(x):
        x = x.astype(np.float64)
    if x.shape != (n,):
        raise ValueError(f"expected shape ({n},), got {x.shape}")
    return x


def _check_foot(foot):
    if foot not in FEET:
        raise ValueError(f"foot must be 'A' or 'B', got {foot!r}")


def _check_states(feet):
    if len(feet) != 2 or any(s not in CONTACT_STATES for s in feet):
        raise ValueError(f"feet must be two of {CONTACT_STATES}, got {feet!r}")


def _mount_row(mount):
    """Index k of the mount leg's angle θk (2: θ1, 3: θ2), None on the hip."""
    if mount not in MOUNTS:
        raise ValueError(f"mount must be one of {tuple(MOUNTS)}, got {mount!r}")
    return MOUNTS[mount]


# ---------------------------------------------------------------------------------------
# Kinematics (MODEL.md §1)
# ---------------------------------------------------------------------------------------


def points(p, q):
    """Positions of the feet, the hip and the three COMs (world frame).

    p_A = (x_A, y_A),  hip = p_A + l u(θ1),  p_B = hip − l u(θ2),
    COM_A = p_A + a u(θ1),  COM_B = hip − b u(θ2),  COM_torso = hip + l_torso u(θ3).
    """
    q = _vector(q)
    l = leg_length(p)
    foot_a = q[0:2]
    hip = foot_a + l * _u(q[2])
    return {
        "foot_a": foot_a,
        "foot_b": hip - l * _u(q[3]),
        "hip": hip,
        "com_leg_a": foot_a + p["a"] * _u(q[2]),
        "com_leg_b": hip - p["b"] * _u(q[3]),
        "com_torso": hip + p["l_torso"] * _u(q[4]),
    }


def foot_jacobian(p, q, foot):
    """J_k = ∂p_k/∂q (2×5, world rows x, y).

    J_A = [I₂ | 0 0 0];   J_B = [I₂ | l u'(θ1) | −l u'(θ2) | 0].
    """
    _check_foot(foot)
    q = _vector(q)
    l = leg_length(p)
    J = np.zeros((2, 5), dtype=q.dtype)
    J[:, 0:2] = np.eye(2)
    if foot == "B":
        J[:, 2] = l * _du(q[2])
        J[:, 3] = -l * _du(q[3])
    return J


def hip_jacobian(p, q):
    """J_hip = ∂hip/∂q = [I₂ | l u'(θ1) | 0 | 0] (2×5, world rows x, y)."""
    q = _vector(q)
    J = np.zeros((2, 5), dtype=q.dtype)
    J[:, 0:2] = np.eye(2)
    J[:, 2] = leg_length(p) * _du(q[2])
    return J


def foot_velocity_derivative(p, q, qd, foot):
    """J̇_k q̇ (world frame): the part of the foot acceleration not proportional to q̈.

    d/dt [u'(θ) θ̇] = u'(θ) θ̈ − u(θ) θ̇², so J̇_A q̇ = 0 and
    J̇_B q̇ = −l u(θ1) θ̇1² + l u(θ2) θ̇2².
    """
    _check_foot(foot)
    q, qd = _vector(q), _vector(qd)
    if foot == "A":
        return np.zeros(2)
    l = leg_length(p)
    return -l * _u(q[2]) * qd[2] ** 2 + l * _u(q[3]) * qd[3] ** 2


def _contact_rows(p, q, foot):
    """The foot Jacobian in the slope frame: rows (t·J_k, n·J_k), 2×5."""
    t, n = slope_frame(p)
    J = foot_jacobian(p, q, foot)
    return np.vstack([t @ J, n @ J])


def _foot_key(foot):
    return "foot_a" if foot == "A" else "foot_b"


def _other(foot):
    return "B" if foot == "A" else "A"


# ---------------------------------------------------------------------------------------
# Continuous dynamics (MODEL.md §2, §8):  D(q) q̈ + h(q, q̇) + G(q) = J_cᵀ λ + Q3 B
# ---------------------------------------------------------------------------------------


def mass_matrix(p, q):
    """Extended mass matrix D(q) = Σ_bodies (m JᵀJ + I J_ωᵀ J_ω), 5×5, symmetric.

    With M = m_hip + 2 m_leg + m_torso and c = m_leg a + (m_hip + m_leg + m_torso) l:

        D00 = D11 = M          D02 = c cos θ1     D12 = −c sin θ1
        D03 = −m_leg b cos θ2  D13 = m_leg b sin θ2
        D04 = m_torso l_torso cos θ3               D14 = −m_torso l_torso sin θ3
        D22 = m_leg a² + (m_hip + m_leg + m_torso) l² + i_leg
        D23 = −m_leg l b cos(θ1 − θ2)              D24 = m_torso l l_torso cos(θ1 − θ3)
        D33 = m_leg b² + i_leg                     D34 = 0
        D44 = m_torso l_torso² + i_torso

    Complex q is accepted (complex-step differentiation of D in ``christoffel_symbols``).
    """
    q = _vector(q)
    a, b, l = p["a"], p["b"], leg_length(p)
    m, i_leg = p["m_leg"], p["i_leg"]
    mt, lt, it = p["m_torso"], p["l_torso"], p["i_torso"]
    M = total_mass(p)
    c = m * a + (p["m_hip"] + m + mt) * l
    th1, th2, th3 = q[2], q[3], q[4]
    cos, sin = np.cos, np.sin

    D = np.zeros((5, 5), dtype=q.dtype)
    # Upper triangle, row by row (D01 = D34 = 0).
    D[0, 0] = M
    D[0, 2] = c * cos(th1)
    D[0, 3] = -m * b * cos(th2)
    D[0, 4] = mt * lt * cos(th3)

    D[1, 1] = M
    D[1, 2] = -c * sin(th1)
    D[1, 3] = m * b * sin(th2)
    D[1, 4] = -mt * lt * sin(th3)

    D[2, 2] = m * a**2 + (p["m_hip"] + m + mt) * l**2 + i_leg
    D[2, 3] = -m * l * b * cos(th1 - th2)
    D[2, 4] = mt * l * lt * cos(th1 - th3)

    D[3, 3] = m * b**2 + i_leg

    D[4, 4] = mt * lt**2 + it
    # Lower triangle by symmetry.
    return np.triu(D) + np.triu(D, 1).T


def christoffel_symbols(p, q):
    """Γ_ijk = ½ (∂D_ij/∂q_k + ∂D_ik/∂q_j − ∂D_jk/∂q_i), a 5×5×5 array [i, j, k].

    ∂D/∂q_k by complex step: ∂D/∂q_k = Im D(q + iε e_k) / ε (ε = 1e-30), exact to rounding.
    """
    q = _vector(q).astype(np.float64)
    eps = 1e-30
    dD = np.empty((5, 5, 5))  # dD[k, i, j] = ∂D_ij / ∂q_k
    for k in range(5):
        qc = q.astype(np.complex128)
        qc[k] += 1j * eps
        dD[k] = mass_matrix(p, qc).imag / eps
    d_ij_k = np.transpose(dD, (1, 2, 0))  # [i, j, k] = ∂D_ij/∂q_k
    d_ik_j = np.transpose(dD, (1, 0, 2))  # [i, j, k] = ∂D_ik/∂q_j
    d_jk_i = dD  # [i, j, k] = ∂D_jk/∂q_i
    return 0.5 * (d_ij_k + d_ik_j - d_jk_i)


def coriolis(p, q, qd):
    """Coriolis/centrifugal vector h = C(q, q̇) q̇, h_i = Σ_jk Γ_ijk q̇_j q̇_k."""
    qd = _vector(qd)
    return np.einsum("ijk,j,k->i", christoffel_symbols(p, q), qd, qd)


def gravity(p, q):
    """G = ∂V/∂q = (0, g M, −g c sin θ1, g m_leg b sin θ2, −g m_torso l_torso sin θ3)."""
    q = _vector(q)
    g, m, b, l = p["g"], p["m_leg"], p["b"], leg_length(p)
    c = m * p["a"] + (p["m_hip"] + m + p["m_torso"]) * l
    return np.array([
        0.0,
        g * total_mass(p),
        -g * c * np.sin(q[2]),
        g * m * b * np.sin(q[3]),
        -g * p["m_torso"] * p["l_torso"] * np.sin(q[4]),
    ])


def energy(p, q, qd):
    """(T, V): kinetic energy T = ½ q̇ᵀ D(q) q̇ and potential V = g Σ m_i y_i (world y of COMs)."""
    q, qd = _vector(q), _vector(qd)
    kinetic = 0.5 * qd @ mass_matrix(p, q) @ qd
    r = points(p, q)
    potential = p["g"] * (p["m_leg"] * (r["com_leg_a"][1] + r["com_leg_b"][1])
                          + p["m_hip"] * r["hip"][1] + p["m_torso"] * r["com_torso"][1])
    return float(kinetic), float(potential)


def drive_direction(mount="hip"):
    """B: the direction of the drive's generalized force Q3 B (MODEL.md §8), a 5-vector.

    B = e_θ3 on the hip (the drive reacts on nothing inside the system); B = e_θ3 − e_θk with
    the drive mounted on leg k (a torque between the decorator and that leg).
    """
    k = _mount_row(mount)
    B = np.zeros(5)
    B[_TH3] = 1.0
    if k is not None:
        B[k] = -1.0
    return B


def drive_power(qd, Q3, mount="hip"):
    """Power of the decorator drive, Q3 B·q̇ = Q3 (θ̇3 − θ̇k) (θ̇k = 0 on the hip), MODEL.md §8."""
    return float(Q3 * (drive_direction(mount) @ _vector(qd)))


def impact_drive_work(qd_minus, qd_plus, Lam3, mount="hip"):
    """Work of the drive at an impact, Λ3 (θ̇3 − (θ̇k⁻ + θ̇k⁺)/2) (θ̇3 does not jump; θ̇k = 0
    on the hip), MODEL.md §3, §8: the drive impulse Λ3 B times the mean velocity across it."""
    B = drive_direction(mount)
    return float(Lam3 * (B @ (0.5 * (_vector(qd_minus) + _vector(qd_plus)))))


def _slide_sign(state):
    return {"slide+": 1.0, "slide-": -1.0}[state]


def _assemble_contacts(p, q, feet):
    """Constraint rows C, generalized force columns W and bookkeeping for the contact feet.

    A sticking foot k contributes both rows R_k = (t·J_k, n·J_k) as constraints and the
    force columns R_kᵀ for (λ_t, λ_n). A sliding foot keeps only its normal row n·J_k; its
    unknown is λ_n and its force column is (n − μσ t)·J_k, i.e. the Coulomb force
    λ_t = −μ σ λ_n (σ = sign v_t) is folded into the matrix.
    Returns (C, W, unknowns) with unknowns = [(foot index, "tn" | "n", σ)].
    """
    rows, cols, unknowns = [], [], []
    for k, (foot, state) in enumerate(zip(FEET, feet)):
        if state == "off":
            continue
        R = _contact_rows(p, q, foot)
        if state == "stick":
            rows += [R[0], R[1]]
            cols += [R[0], R[1]]
            unknowns.append((k, "tn", 0.0))
        else:
            sigma = _slide_sign(state)
            rows.append(R[1])
            cols.append(R[1] - p["mu"] * sigma * R[0])
            unknowns.append((k, "n", sigma))
    C = np.array(rows).reshape(-1, 5)
    W = np.array(cols).reshape(-1, 5).T
    return C, W, unknowns


def _forces_per_foot(p, x, unknowns):
    """Unpack the multipliers x into the (2, 2) array of (λ_t, λ_n) per foot."""
    lam = np.zeros((2, 2))
    i = 0
    for k, kind, sigma in unknowns:
        if kind == "tn":
            lam[k] = x[i], x[i + 1]
            i += 2
        else:
            lam[k] = -p["mu"] * sigma * x[i], x[i]
            i += 1
    return lam


def contact_accelerations(p, q, qd, theta3_dd, feet, mount="hip"):
    """Accelerations, ground forces and decorator drive force in contact state ``feet``.

    Solves the KKT system of MODEL.md §2 with θ3 prescribed (θ̈3 = ``theta3_dd``):

        [ D_ff  −W ] [ q̈_f ]   [ −D_f3 θ̈3 − h_f − G_f ]
        [ C      0 ] [ λ   ] = [ −(J̇_c q̇)            ]

    (C: contact rows, W: their force columns, see ``_assemble_contacts``), then

        Q3 = D_3f q̈_f + D_33 θ̈3 + h_3 + G_3

    (the contact Jacobians have no θ3 column). With the drive mounted on leg k (``mount``
    ``"leg_a"``: k = θ1, ``"leg_b"``: k = θ2; MODEL.md §8) the drive force is Q3 (e_θ3 − e_θk);
    eliminating Q3 with the line above, row θk of the first block becomes row θk + row θ3:

        (D_kf + D_3f) q̈_f − (W λ)_k = −(D_k3 + D_33) θ̈3 − (h_k + h_3) − (G_k + G_3).

    Returns (q̈ (5,), λ (2, 2), Q3) with q̈[4] = θ̈3 and λ[k] = (λ_t, λ_n) of foot k, zero for
    a foot that is off.
    """
    _check_states(feet)
    k = _mount_row(mount)
    q, qd = _vector(q), _vector(qd)
    D = mass_matrix(p, q)
    h = coriolis(p, q, qd)
    G = gravity(p, q)
    C, W, unknowns = _assemble_contacts(p, q, feet)
    t, n = slope_frame(p)
    bias = []
    for foot, state in zip(FEET, feet):
        if state == "off":
            continue
        jdqd = foot_velocity_derivative(p, q, qd, foot)
        bias += [t @ jdqd, n @ jdqd] if state == "stick" else [n @ jdqd]
    nc = C.shape[0]
    f = _FREE
    K = np.zeros((4 + nc, 4 + nc))
    K[:4, :4] = D[f, f]
    K[:4, 4:] = -W[f, :]
    K[4:, :4] = C[:, f]
    rhs = np.concatenate([-D[f, _TH3] * theta3_dd - h[f] - G[f], -np.array(bias, dtype=float)])
    if k is not None:  # MODEL.md §8: row θk + row θ3 (W's θ3 row is zero: feet have no θ3)
        K[k, :4] = D[k, f] + D[_TH3, f]
        K[k, 4:] = -(W[k, :] + W[_TH3, :])
        rhs[k] = -(D[k, _TH3] + D[_TH3, _TH3]) * theta3_dd - (h[k] + h[_TH3]) - (G[k] + G[_TH3])
    x = np.linalg.solve(K, rhs)
    qdd = np.append(x[:4], theta3_dd)
    Q3 = D[_TH3, f] @ qdd[f] + D[_TH3, _TH3] * theta3_dd + h[_TH3] + G[_TH3]
    return qdd, _forces_per_foot(p, x[4:], unknowns), float(Q3)


def guards(p, q, qd, theta3_dd, feet, mount="hip"):
    """The guard functions s_i of MODEL.md §4 at one state.

    Keys: ``h_A``, ``h_B`` (foot heights n·p), ``ds_BA`` (s_B − s_A: the ``legs_crossed``
    guard), ``hip_height`` (n·hip: the ``fall`` guard), ``v_t_A``, ``v_t_B`` (tangential
    foot velocities t·J_k q̇: the slide → stick guard); ``lam_n_A``/``lam_n_B`` for each foot
    in contact (the ``liftoff`` guard) and ``friction_margin_A``/``_B`` = μλ_n − |λ_t| for
    each sticking foot (the stick → slide guard). ``mount``: see ``contact_accelerations``.
    """
    _check_states(feet)
    q, qd = _vector(q), _vector(qd)
    t, n = slope_frame(p)
    r = points(p, q)
    out = {
        "h_A": float(n @ r["foot_a"]),
        "h_B": float(n @ r["foot_b"]),
        "ds_BA": float(t @ (r["foot_b"] - r["foot_a"])),
        "hip_height": float(n @ r["hip"]),
    }
    for foot in FEET:
        out[f"v_t_{foot}"] = float(t @ foot_jacobian(p, q, foot) @ qd)
    _, lam, _ = contact_accelerations(p, q, qd, theta3_dd, feet, mount)
    for k, (foot, state) in enumerate(zip(FEET, feet)):
        if state != "off":
            out[f"lam_n_{foot}"] = float(lam[k, 1])
        if state == "stick":
            out[f"friction_margin_{foot}"] = float(p["mu"] * lam[k, 1] - abs(lam[k, 0]))
    return out


def consistent_contacts(p, q, qd, theta3_dd, on_ground, mount="hip", tol=1e-9):
    """Acceleration-level complementarity of MODEL.md §4, by brute force: every contact state
    of the feet in ``on_ground`` (a subset of ``FEET``; the others stay off) consistent at
    (q, q̇) with θ̈3 = ``theta3_dd``. A foot
      - sticks when it is at rest along the ground (|v_t| ≤ 1e-8 m/s), λ_n ≥ 0 and
        |λ_t| ≤ μλ_n;
      - slides with σ when λ_n ≥ 0 and it moves that way (σ v_t > 0), or, at rest, accelerates
        that way (σ a_t ≥ 0);
      - leaves when its normal acceleration a_n ≥ 0.
    Inequalities hold to ``tol`` × (M g for forces, g for accelerations). More than one
    consistent state is an ambiguous (Painlevé) case; none, an inconsistent one. Returns the
    list of consistent (state_A, state_B), in the order tried.
    """
    for foot in on_ground:
        _check_foot(foot)
    q, qd = _vector(q), _vector(qd)
    t, n = slope_frame(p)
    force_tol, accel_tol = tol * total_mass(p) * p["g"], tol * p["g"]
    options = [("stick", "slide+", "slide-", "off") if foot in on_ground else ("off",) for foot in FEET]
    found = []
    for feet in product(*options):
        qdd, lam, _ = contact_accelerations(p, q, qd, theta3_dd, feet, mount)
        ok = True
        for k, (foot, state) in enumerate(zip(FEET, feet)):
            if foot not in on_ground:
                continue
            v_t = t @ foot_jacobian(p, q, foot) @ qd
            acc = foot_jacobian(p, q, foot) @ qdd + foot_velocity_derivative(p, q, qd, foot)
            if state == "off":
                ok &= n @ acc >= -accel_tol
            elif state == "stick":
                ok &= abs(v_t) <= 1e-8 and lam[k, 1] >= -force_tol
                ok &= abs(lam[k, 0]) <= p["mu"] * lam[k, 1] + force_tol
            else:
                sigma = _slide_sign(state)
                ok &= lam[k, 1] >= -force_tol
                ok &= sigma * v_t > 0 if abs(v_t) > 1e-8 else sigma * (t @ acc) >= -accel_tol
        if ok:
            found.append(feet)
    return found


# ---------------------------------------------------------------------------------------
# Discrete dynamics (MODEL.md §3): the plastic impact map
# ---------------------------------------------------------------------------------------


def impact_map(p, q, qd_minus, staying, P=(0.0, 0.0), mount="hip"):
    """Plastic impact for a given set S of staying feet (``staying`` = (state_A, state_B)).

        D_ff (q̇_f⁺ − q̇_f⁻) = J_hip,fᵀ P + W Λ_S,   C q̇⁺ = 0,   θ̇3⁺ = θ̇3⁻

    with P the hip impulse (world x, y), C/W the contact rows/force columns of the staying
    feet (a sliding foot keeps only its normal row and Λ_t = −μσΛ_n). As a KKT system:

        [ D_ff  −W ] [ q̇_f⁺ ]   [ D_ff q̇_f⁻ + J_hip,fᵀ P ]
        [ C      0 ] [ Λ    ] = [ 0                       ]

    With the drive mounted on leg k (MODEL.md §8) its impulse Λ3 (e_θ3 − e_θk) reacts on θk;
    eliminating Λ3 = D_3f Δq̇_f, row θk becomes row θk + row θ3:

        (D_kf + D_3f) Δq̇_f = (J_hip,fᵀ P + W Λ_S)_k   (J_hip and W have no θ3 entry).

    Returns (q̇⁺ (5,), Λ (2, 2) per foot (Λ_t, Λ_n), Λ3 = D_3f Δq̇_f: the drive impulse that
    keeps θ̇3 unchanged; its work is ``impact_drive_work``).
    """
    _check_states(staying)
    k = _mount_row(mount)
    q, qd_minus = _vector(q), _vector(qd_minus)
    D = mass_matrix(p, q)
    C, W, unknowns = _assemble_contacts(p, q, staying)
    f = _FREE
    nc = C.shape[0]
    generalized_P = hip_jacobian(p, q).T @ np.asarray(P, float)  # J_hipᵀ P, 5-vector
    K = np.zeros((4 + nc, 4 + nc))
    K[:4, :4] = D[f, f]
    K[:4, 4:] = -W[f, :]
    K[4:, :4] = C[:, f]
    rhs = np.concatenate([D[f, f] @ qd_minus[f] + generalized_P[f], np.zeros(nc)])
    if k is not None:  # MODEL.md §8: row θk + row θ3
        K[k, :4] = D[k, f] + D[_TH3, f]
        K[k, 4:] = -(W[k, :] + W[_TH3, :])
        rhs[k] = (D[k, f] + D[_TH3, f]) @ qd_minus[f] + generalized_P[k] + generalized_P[_TH3]
    x = np.linalg.solve(K, rhs)
    qd_plus = np.append(x[:4], qd_minus[_TH3])
    Lam3 = D[_TH3, f] @ (qd_plus[f] - qd_minus[f])
    return qd_plus, _forces_per_foot(p, x[4:], unknowns), float(Lam3)


def choose_impact(p, q, qd_minus, candidates_feet, P=(0.0, 0.0), contact="coulomb", tol=1e-10,
                  mount="hip"):
    """Brute-force complementarity of MODEL.md §3 over every set S ⊆ ``candidates_feet``.

    For each S (largest first) and each stick/slide± choice of its feet (``contact="stick"``:
    stick only), solve ``impact_map`` and accept the choice when
      - Λ_n ≥ −tol for every foot in S,
      - a sticking foot is inside the cone, |Λ_t| ≤ μΛ_n + tol,
      - a sliding foot leaves with the slip direction it assumed, σ v_t⁺ ≥ −tol,
      - every candidate foot not in S leaves the ground, v_n⁺ ≥ −tol.
    The answer is the consistent choice of the largest S. Choices giving the same q̇⁺
    (e.g. stick exactly on the cone and slide with v_t⁺ = 0) are one outcome.

    ``mount``: where the decorator's drive reacts (``impact_map``).

    Returns dict(kind, staying, qd_plus, Lam, Lam3, drive_work, all_consistent, reason):
    kind = ``"ok"``; ``"flight"`` (the accepted S is empty); ``"slip"`` (``contact="stick"``
    and only a sliding contact would be consistent); ``"painleve"`` (no consistent choice at
    all, or several distinct outcomes for the largest S: ambiguous). ``all_consistent`` lists
    the ``staying`` tuple of every consistent choice, in the order tried. ``drive_work`` is
    ``impact_drive_work`` of the outcome.
    """
    _mount_row(mount)
    if contact not in ("coulomb", "stick"):
        raise ValueError(f"contact must be 'coulomb' or 'stick', got {contact!r}")
    for foot in candidates_feet:
        _check_foot(foot)
    q, qd_minus = _vector(q), _vector(qd_minus)
    mu = p["mu"]

    def try_choices(modes, friction_cone):
        found = []
        for size in range(len(candidates_feet), -1, -1):
            for subset in combinations(candidates_feet, size):
                for choice in product(modes, repeat=size):
                    state = dict(zip(subset, choice))
                    staying = tuple(state.get(foot, "off") for foot in FEET)
                    qd_plus, Lam, Lam3 = impact_map(p, q, qd_minus, staying, P, mount)
                    ok = True
                    for k, foot in enumerate(FEET):
                        v_t, v_n = _contact_rows(p, q, foot) @ qd_plus
                        s = staying[k]
                        if s == "off":
                            ok &= foot not in candidates_feet or v_n >= -tol
                        else:
                            ok &= Lam[k, 1] >= -tol
                            if s == "stick" and friction_cone:
                                ok &= abs(Lam[k, 0]) <= mu * Lam[k, 1] + tol
                            if s.startswith("slide"):
                                ok &= _slide_sign(s) * v_t >= -tol
                    if ok:
                        found.append((size, staying, qd_plus, Lam, Lam3))
        return found

    modes = ("stick", "slide+", "slide-") if contact == "coulomb" else ("stick",)
    found = try_choices(modes, friction_cone=True)
    result = {"kind": None, "staying": None, "qd_plus": None, "Lam": None, "Lam3": None,
              "drive_work": None, "all_consistent": [c[1] for c in found], "reason": ""}
    if not found:
        if contact == "stick" and try_choices(("stick",), friction_cone=False):
            result.update(kind="slip", reason="a staying foot would have to leave the friction cone")
        else:
            result.update(kind="painleve", reason="no consistent contact set (inconsistent case)")
        return result
    top = max(c[0] for c in found)
    outcomes = []  # distinct outcomes among the largest consistent S
    for c in found:
        if c[0] == top and not any(np.allclose(c[2], o[2], rtol=1e-9, atol=1e-9) for o in outcomes):
            outcomes.append(c)
    if len(outcomes) > 1:
        result.update(kind="painleve",
                      reason=f"ambiguous: {len(outcomes)} distinct consistent outcomes "
                             f"{[o[1] for o in outcomes]}")
        return result
    _, staying, qd_plus, Lam, Lam3 = outcomes[0]
    result.update(kind="flight" if top == 0 else "ok", staying=staying, qd_plus=qd_plus,
                  Lam=Lam, Lam3=Lam3, drive_work=impact_drive_work(qd_minus, qd_plus, Lam3, mount))
    return result


# ---------------------------------------------------------------------------------------
# Flows (single support; any fixed contact state) and the compass-gait step map
# ---------------------------------------------------------------------------------------


def simulate_swing(p, q0, qd0, stance, t_end, theta3=None, rtol=1e-11, atol=1e-12, mount="hip"):
    """Single support: ``stance`` foot sticking, the other foot off (MODEL.md §2, §4).

    Integrated by ``solve_ivp`` (DOP853) in the reduced state (θ1, θ2, θ3, θ̇1, θ̇2, θ̇3, W)
    with the stance foot as a fixed anchor, W = ∫ Q3 (θ̇3 − θ̇k) dt the work of the decorator
    drive (``drive_power``; θ̇k = 0 with ``mount="hip"``, MODEL.md §8).
    θ3: ``theta3=None`` holds θ̈3 = 0 (θ̇3 = θ̇3(0): with θ̇3(0) = 0 the decorator is locked
    and the swing is passive); otherwise ``theta3(t) -> (θ3, θ̇3, θ̈3)`` prescribes it (the
    values of ``q0[4]``, ``qd0[4]`` are then taken from ``theta3(0)``).

    Stops at ``t_end`` or at the touchdown of the swing foot: its height h = n·p crosses 0
    downwards while it is ahead of the stance foot, s_swing − s_stance > 1e-3 l (equal legs
    scuff the ground at mid-swing; those crossings do not count). Implemented as two phases,
    each with a terminal event root-found on the DOP853 interpolant: first until the swing
    foot passes 1e-3 l ahead (skipped if already ahead), then until h crosses 0 downwards.

    Returns dict(t, q, qd (end state), t_touchdown (None if t_end came first), drive_work,
    ts (N,), qs (N, 5), qds (N, 5): the trajectory at the integrator's steps).
    """
    _check_foot(stance)
    _mount_row(mount)
    q0, qd0 = _vector(q0).copy(), _vector(qd0).copy()
    swing = _other(stance)
    feet = ("stick", "off") if stance == "A" else ("off", "stick")
    l = leg_length(p)
    t_hat, n_hat = slope_frame(p)
    if theta3 is not None:
        th3, th3d, _ = theta3(0.0)
        q0[4], qd0[4] = th3, th3d
    v_stance = foot_jacobian(p, q0, stance) @ qd0
    if np.max(np.abs(v_stance)) > 1e-8 * (1 + np.max(np.abs(qd0))):
        raise ValueError(f"stance foot {stance} is moving (velocity {v_stance}); single support "
                         "needs it at rest")
    anchor = points(p, q0)[_foot_key(stance)].copy()

    def extended(t, y):
        """(q, q̇, θ̈3) from the reduced state: p_A from the anchor, ṗ_A from J_stance q̇ = 0."""
        th1, th2, th3, w1, w2, w3 = y[:6]
        th3dd = 0.0
        if theta3 is not None:
            th3, w3, th3dd = theta3(t)
        if stance == "A":
            pA, vA = anchor, np.zeros(2)
        else:  # p_B = p_A + l u(θ1) − l u(θ2) is the anchor
            pA = anchor - l * _u(th1) + l * _u(th2)
            vA = -l * _du(th1) * w1 + l * _du(th2) * w2
        q = np.array([pA[0], pA[1], th1, th2, th3])
        qd = np.array([vA[0], vA[1], w1, w2, w3])
        return q, qd, th3dd

    def rhs(t, y):
        q, qd, th3dd = extended(t, y)
        qdd, _, Q3 = contact_accelerations(p, q, qd, th3dd, feet, mount)
        return [qd[2], qd[3], qd[4], qdd[2], qdd[3], th3dd, drive_power(qd, Q3, mount)]

    def swing_lead(t, y):
        r = points(p, extended(t, y)[0])
        return t_hat @ (r[_foot_key(swing)] - r[_foot_key(stance)]) - 1e-3 * l

    swing_lead.terminal, swing_lead.direction = True, 1.0

    def swing_height(t, y):
        return n_hat @ points(p, extended(t, y)[0])[_foot_key(swing)]

    swing_height.terminal, swing_height.direction = True, -1.0

    y = np.concatenate([q0[2:5], qd0[2:5], [0.0]])
    t0, ts, ys, t_touchdown = 0.0, [np.array([0.0])], [y[:, None]], None
    phase = "ahead" if swing_lead(0.0, y) > 0 else "behind"
    while t0 < t_end:
        event = swing_lead if phase == "behind" else swing_height
        sol = solve_ivp(rhs, (t0, t_end), y, method="DOP853", rtol=rtol, atol=atol, events=event)
        if sol.status < 0:
            raise RuntimeError(f"integration failed: {sol.message}")
        ts.append(sol.t[1:])
        ys.append(sol.y[:, 1:])
        t0, y = sol.t[-1], sol.y[:, -1]
        if sol.status != 1:  # reached t_end
            break
        if phase == "behind":
            phase = "ahead"
        else:
            t_touchdown = t0
            break
    ts = np.concatenate(ts)
    ys = np.concatenate(ys, axis=1)
    qs, qds = zip(*[extended(t, yk)[:2] for t, yk in zip(ts, ys.T)])
    return {"t": float(ts[-1]), "q": qs[-1], "qd": qds[-1], "t_touchdown": t_touchdown,
            "drive_work": float(ys[6, -1]), "ts": ts, "qs": np.array(qs), "qds": np.array(qds)}


def simulate_flow(p, q0, qd0, feet, t_end, theta3=None, rtol=1e-11, atol=1e-12, mount="hip"):
    """The flow in one fixed contact state ``feet`` (any stick/slide±/off per foot), no events.

    Integrated by ``solve_ivp`` (DOP853) in the extended state (q, q̇, W, W_f), q̈ from
    ``contact_accelerations``; W = ∫ Q3 (θ̇3 − θ̇k) dt is the drive's work (``drive_power``)
    and W_f = ∫ Σ_sliding λ_t v_t dt the work of sliding friction (≤ 0 while each sliding foot
    keeps the slip direction its state assumes). ``theta3`` as in ``simulate_swing``.

    The contacts hold at acceleration level only, so the constraints drift by the
    integrator's error (the fast path projects them back): meant for short windows that the
    caller knows to be free of events. Sliding is where this is needed: in single support on
    a sticking foot ``simulate_swing`` is the drift-free form.

    Returns dict(t, q, qd (end state), drive_work, friction_work, ts (N,), qs (N, 5),
    qds (N, 5)).
    """
    _check_states(feet)
    _mount_row(mount)
    q0, qd0 = _vector(q0).copy(), _vector(qd0).copy()
    if theta3 is not None:
        q0[4], qd0[4], _ = theta3(0.0)
    t_hat, _ = slope_frame(p)

    def rhs(t, y):
        q, qd = y[0:5].copy(), y[5:10].copy()
        th3dd = 0.0
        if theta3 is not None:
            q[4], qd[4], th3dd = theta3(t)
        qdd, lam, Q3 = contact_accelerations(p, q, qd, th3dd, feet, mount)
        friction_power = sum(lam[k, 0] * (t_hat @ foot_jacobian(p, q, foot) @ qd)
                             for k, (foot, state) in enumerate(zip(FEET, feet))
                             if state.startswith("slide"))
        return np.concatenate([qd, qdd, [drive_power(qd, Q3, mount), friction_power]])

    y0 = np.concatenate([q0, qd0, [0.0, 0.0]])
    sol = solve_ivp(rhs, (0.0, t_end), y0, method="DOP853", rtol=rtol, atol=atol)
    if sol.status < 0:
        raise RuntimeError(f"integration failed: {sol.message}")
    qs, qds = sol.y[0:5].T.copy(), sol.y[5:10].T.copy()
    if theta3 is not None:
        for i, t in enumerate(sol.t):
            qs[i, 4], qds[i, 4], _ = theta3(t)
    return {"t": float(sol.t[-1]), "q": qs[-1], "qd": qds[-1], "drive_work": float(sol.y[10, -1]),
            "friction_work": float(sol.y[11, -1]), "ts": sol.t, "qs": qs, "qds": qds}


def compass_step_map(p, x_post, mount="hip"):
    """Goswami's step-to-step map of the compass gait (MODEL.md §6).

    x = (θ_stance, θ_swing, θ̇_stance, θ̇_swing) just after a touchdown, stance = A, swing = B.
    Flow: ``simulate_swing`` on A until B touches down ahead of A. Jump: ``impact_map`` with
    S = {B} sticking and A leaving (Goswami's model; whether that is the consistent set is
    ``choose_impact``'s business, checked in the tests). Relabel: B is the new stance leg,
    x_next = (θ2⁺, θ1⁺, θ̇2⁺, θ̇1⁺) (equal legs: foot → COM is a on both).
    The decorator is held still (θ̇3 = θ̈3 = 0); with a decorator mass, ``mount`` says where
    its drive reacts (MODEL.md §8).
    Returns (x_next (4,), step_time); raises ``RuntimeError`` if no touchdown within 20 √(l/g).
    """
    x_post = _vector(x_post, 4)
    q = np.array([0.0, 0.0, x_post[0], x_post[1], 0.0])
    qd = np.array([0.0, 0.0, x_post[2], x_post[3], 0.0])
    res = simulate_swing(p, q, qd, "A", 20.0 * np.sqrt(leg_length(p) / p["g"]), mount=mount)
    if res["t_touchdown"] is None:
        raise RuntimeError("compass step: no touchdown of the swing foot")
    q_minus = res["q"]
    qd_plus, _, _ = impact_map(p, q_minus, res["qd"], ("off", "stick"), mount=mount)
    x_next = np.array([q_minus[3], q_minus[2], qd_plus[3], qd_plus[2]])
    return x_next, res["t_touchdown"]
