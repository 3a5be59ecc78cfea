"""Tests of the readable reference ``stepladder_env/_reference.py`` alone.

Every check here is computed independently of the reference's own derivation: the mass
matrix from body Jacobians differenced out of ``points``, h from the Euler–Lagrange
equations differenced out of the kinetic energy, the double-support forces from free-body
statics, the touchdown map from Goswami's closed form and from angular momentum computed
with differenced velocities, and the gaits against the published numbers of MODEL.md §6. The
decorator's mount (MODEL.md §8) is checked the same way: the drive's power against the change
of a body-by-body energy (complex-step velocities, no D), its impulse against angular momenta,
the rigid arch's statics with the reaction on the mount leg.

The module is loaded from its file, so these tests never need the compiled extension.
"""

import importlib.util
import pathlib
from itertools import product

import numpy as np
import pytest

_PATH = pathlib.Path(__file__).resolve().parents[1] / "stepladder_env" / "_reference.py"
_spec = importlib.util.spec_from_file_location("stepladder_env_reference", _PATH)
ref = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(ref)

PRESET_NAMES = sorted(ref.PRESETS)
STATES = ("off", "stick", "slide+", "slide-")
MOUNTS = ("hip", "leg_a", "leg_b")
ANGLE_OF_MOUNT = {"hip": None, "leg_a": 2, "leg_b": 3}  # MODEL.md §8: θk of the mount leg


def params(name, **changes):
    p = dict(ref.PRESETS[name])
    p.update(changes)
    return p


def random_state(rng, p):
    q = np.concatenate([rng.normal(size=2), rng.uniform(-1.2, 1.2, size=3)])
    qd = rng.normal(size=5)
    return q, qd


def cross(r, v):
    """z-component of the planar cross product r × v."""
    return r[0] * v[1] - r[1] * v[0]


def bodies(p):
    """(COM key, mass, inertia, index of the angle it rotates with; None for the hip point)."""
    return [
        ("com_leg_a", p["m_leg"], p["i_leg"], 2),
        ("com_leg_b", p["m_leg"], p["i_leg"], 3),
        ("com_torso", p["m_torso"], p["i_torso"], 4),
        ("hip", p["m_hip"], 0.0, None),
    ]


def jacobian_fd(p, q, key, eps=1e-6):
    """∂ points[key] / ∂q by central differences."""
    J = np.empty((2, 5))
    for k in range(5):
        dq = np.zeros(5)
        dq[k] = eps
        J[:, k] = (ref.points(p, q + dq)[key] - ref.points(p, q - dq)[key]) / (2 * eps)
    return J


def velocity_fd(p, q, qd, key, eps=1e-6):
    """d points[key] / dt = (r(q + ε q̇) − r(q − ε q̇)) / 2ε."""
    return (ref.points(p, q + eps * qd)[key] - ref.points(p, q - eps * qd)[key]) / (2 * eps)


def velocity_cs(p, q, qd, key, eps=1e-30):
    """d points[key] / dt by complex step, Im r(q + iε q̇)/ε: exact to rounding (points is
    analytic in q), so energies built from it can be differenced again."""
    return ref.points(p, np.asarray(q, float) + 1j * eps * np.asarray(qd, float))[key].imag / eps


def energy_body_by_body(p, q, qd):
    """E = Σ_bodies ½ m |v|² + ½ I θ̇² + m g y, velocities by complex step of ``points``:
    independent of D(q) and of the reference's ``energy``."""
    E = 0.0
    for key, m, inertia, angle in bodies(p):
        v = velocity_cs(p, q, qd, key)
        E += 0.5 * m * (v @ v) + m * p["g"] * ref.points(p, q)[key][1]
        if angle is not None:
            E += 0.5 * inertia * qd[angle] ** 2
    return E


def null_space_velocity(rng, p, q, feet):
    """A random q̇ that satisfies the contact rows of ``feet`` (sticking feet at rest, sliding
    feet tangent to the ground)."""
    t, n = slope_vectors(p)
    rows = []
    for foot, state in zip("AB", feet):
        J = ref.foot_jacobian(p, q, foot)
        rows += {"off": [], "stick": [t @ J, n @ J]}.get(state, [n @ J])
    basis = np.linalg.svd(np.array(rows).reshape(-1, 5))[2][len(rows):] if rows else np.eye(5)
    return basis.T @ rng.normal(size=basis.shape[0])


def angular_momentum(p, q, qd, origin, which=("com_leg_a", "com_leg_b", "com_torso", "hip")):
    """H_O = Σ (r_i − O) × m_i v_i + I_i ω_i (counter-clockwise), velocities differenced.

    A body's angle is clockwise, so its counter-clockwise rate is ω = −θ̇.
    """
    H = 0.0
    for key, m, inertia, angle in bodies(p):
        if key not in which:
            continue
        r = ref.points(p, q)[key]
        H += m * cross(r - origin, velocity_fd(p, q, qd, key))
        if angle is not None:
            H += inertia * (-qd[angle])
    return H


def slope_vectors(p):
    gam = p["slope"]
    return np.array([np.cos(gam), -np.sin(gam)]), np.array([np.sin(gam), np.cos(gam)])


def double_support_state(p, theta1, rates=(0.0, 0.0), theta3=0.0, theta3_d=0.0):
    """Foot A at the origin, both feet on the slope (θ2 = 2γ − θ1), stance foot A at rest."""
    q = np.array([0.0, 0.0, theta1, 2 * p["slope"] - theta1, theta3])
    qd = np.array([0.0, 0.0, rates[0], rates[1], theta3_d])
    return q, qd


# --------------------------------------------------------------------------- parameters


def test_presets_are_complete_and_valid():
    for name in ("goswami", "garcia", "stepladder"):
        p = ref.PRESETS[name]
        assert set(p) == set(ref.PARAM_KEYS)
        ref.check_params(p)
    assert ref.PRESETS["goswami"]["slope"] == pytest.approx(np.pi / 60)


@pytest.mark.parametrize("field, value", [("a", -0.1), ("m_leg", 0.0), ("g", np.nan), ("slope", 2.0)])
def test_invalid_params_name_the_field(field, value):
    with pytest.raises(ValueError, match=field):
        ref.check_params(params("stepladder", **{field: value}))


# --------------------------------------------------------------------------- kinematics


@pytest.mark.parametrize("name", PRESET_NAMES)
def test_both_feet_on_the_slope_iff_theta2_is_2gamma_minus_theta1(name):
    p = params(name, slope=0.05)
    t, n = slope_vectors(p)
    q, _ = double_support_state(p, 0.3)
    r = ref.points(p, q)
    assert n @ r["foot_a"] == pytest.approx(0, abs=1e-15)
    assert n @ r["foot_b"] == pytest.approx(0, abs=1e-14)
    assert t @ (r["foot_b"] - r["foot_a"]) > 0  # θ1 > 0 > θ2: A behind B
    l = ref.leg_length(p)
    assert np.linalg.norm(r["hip"] - r["foot_a"]) == pytest.approx(l)
    assert np.linalg.norm(r["hip"] - r["foot_b"]) == pytest.approx(l)


@pytest.mark.parametrize("name", PRESET_NAMES)
def test_jacobians_are_derivatives_of_the_points(name):
    p = params(name)
    rng = np.random.default_rng(1)
    for _ in range(5):
        q, qd = random_state(rng, p)
        np.testing.assert_allclose(ref.foot_jacobian(p, q, "A"), jacobian_fd(p, q, "foot_a"), atol=1e-9)
        np.testing.assert_allclose(ref.foot_jacobian(p, q, "B"), jacobian_fd(p, q, "foot_b"), atol=1e-9)
        np.testing.assert_allclose(ref.hip_jacobian(p, q), jacobian_fd(p, q, "hip"), atol=1e-9)
        # J̇ q̇ = d²p/dt² along q̈ = 0.
        eps = 1e-4
        for foot, key in (("A", "foot_a"), ("B", "foot_b")):
            r = [ref.points(p, q + s * qd)[key] for s in (eps, 0.0, -eps)]
            acc = (r[0] - 2 * r[1] + r[2]) / eps**2
            np.testing.assert_allclose(ref.foot_velocity_derivative(p, q, qd, foot), acc, atol=1e-6)


# --------------------------------------------------------------------------- dynamics


@pytest.mark.parametrize("name", PRESET_NAMES)
def test_mass_matrix_is_the_sum_of_body_jacobians(name):
    """D = Σ m JᵀJ + I J_ωᵀJ_ω with J differenced from the positions, J_ω = −e_angle."""
    p = params(name)
    rng = np.random.default_rng(2)
    for _ in range(5):
        q, _ = random_state(rng, p)
        D = np.zeros((5, 5))
        for key, m, inertia, angle in bodies(p):
            J = jacobian_fd(p, q, key)
            D += m * J.T @ J
            if angle is not None:
                J_omega = np.zeros(5)
                J_omega[angle] = -1.0
                D += inertia * np.outer(J_omega, J_omega)
        D_ref = ref.mass_matrix(p, q)
        np.testing.assert_allclose(D_ref, D, atol=1e-8 * np.abs(D).max())
        np.testing.assert_array_equal(D_ref, D_ref.T)


@pytest.mark.parametrize("name", PRESET_NAMES)
def test_gravity_is_the_gradient_of_the_potential(name):
    p = params(name)
    rng = np.random.default_rng(3)
    eps = 1e-6
    for _ in range(5):
        q, qd = random_state(rng, p)
        G = np.array([(ref.energy(p, q + eps * e, qd)[1] - ref.energy(p, q - eps * e, qd)[1]) / (2 * eps)
                      for e in np.eye(5)])
        np.testing.assert_allclose(ref.gravity(p, q), G, atol=1e-7 * np.abs(G).max())


@pytest.mark.parametrize("name", PRESET_NAMES)
def test_coriolis_satisfies_the_euler_lagrange_equations(name):
    """h = d/dt(∂T/∂q̇)|_{q̈=0} − ∂T/∂q, both differenced out of T(q, q̇).

    ∂T/∂q̇ is differenced with step 1 (exact: T is quadratic in q̇).
    """
    p = params(name)
    rng = np.random.default_rng(4)

    def T(q, qd):
        return ref.energy(p, q, qd)[0]

    def momentum(q, qd):
        return np.array([(T(q, qd + e) - T(q, qd - e)) / 2 for e in np.eye(5)])

    eps = 1e-5
    for _ in range(5):
        q, qd = random_state(rng, p)
        dp_dt = (momentum(q + eps * qd, qd) - momentum(q - eps * qd, qd)) / (2 * eps)
        dT_dq = np.array([(T(q + eps * e, qd) - T(q - eps * e, qd)) / (2 * eps) for e in np.eye(5)])
        h = dp_dt - dT_dq
        scale = np.abs(ref.mass_matrix(p, q)).max() * (qd @ qd)
        np.testing.assert_allclose(ref.coriolis(p, q, qd), h, atol=1e-7 * scale)


@pytest.mark.parametrize("name", PRESET_NAMES)
def test_power_balance_in_every_contact_state(name):
    """dE/dt = Q3 θ̇3 + Σ_sliding λ_t v_t, with dE/dt differenced along (q̇, q̈).

    q̇ is drawn in the null space of the contact rows (sticking feet at rest, sliding feet
    tangent to the ground). The identity holds whatever the sign of v_t; that friction
    opposes the slip is the λ_t = −μσλ_n check.
    """
    p = params(name, slope=0.1)
    t, n = slope_vectors(p)
    rng = np.random.default_rng(5)
    for feet in product(STATES, repeat=2):
        q, _ = random_state(rng, p)
        rows = []
        for foot, state in zip("AB", feet):
            J = ref.foot_jacobian(p, q, foot)
            rows += {"off": [], "stick": [t @ J, n @ J]}.get(state, [n @ J])
        basis = np.linalg.svd(np.array(rows).reshape(-1, 5))[2][len(rows):] if rows else np.eye(5)
        qd = basis.T @ rng.normal(size=basis.shape[0])
        theta3_dd = rng.normal()
        qdd, lam, Q3 = ref.contact_accelerations(p, q, qd, theta3_dd, feet)
        assert qdd[4] == theta3_dd
        eps = 1e-6
        E = [sum(ref.energy(p, q + s * qd, qd + s * qdd)) for s in (eps, -eps)]
        dE_dt = (E[0] - E[1]) / (2 * eps)
        friction_power = 0.0
        for k, (foot, state) in enumerate(zip("AB", feet)):
            v = ref.foot_jacobian(p, q, foot) @ qd
            if state == "off":
                assert np.all(lam[k] == 0)
            elif state == "stick":
                assert np.abs(v).max() < 1e-12
            else:
                sigma = 1 if state == "slide+" else -1
                assert lam[k, 0] == pytest.approx(-p["mu"] * sigma * lam[k, 1])
                friction_power += lam[k, 0] * (t @ v)
            if state != "off":  # the contact holds at acceleration level
                acc = ref.foot_jacobian(p, q, foot) @ qdd + ref.foot_velocity_derivative(p, q, qd, foot)
                assert n @ acc == pytest.approx(0, abs=1e-9)
                if state == "stick":
                    assert t @ acc == pytest.approx(0, abs=1e-9)
        scale = 1 + abs(Q3 * qd[4]) + abs(friction_power) + np.abs(qd).max() * np.abs(qdd).max()
        assert dE_dt == pytest.approx(Q3 * qd[4] + friction_power, abs=1e-7 * scale)


@pytest.mark.parametrize("mount", MOUNTS)
def test_power_balance_with_each_mount_in_every_contact_state(mount):
    """MODEL.md §8: dE/dt = Q3 (θ̇3 − θ̇k) + Σ_sliding λ_t v_t, with E body by body (complex-step
    velocities, no D) differenced along (q̇, q̈), on random states in all 16 contact states.
    And the eliminated drive force is really Q3 (e_θ3 − e_θk): all five rows of
    D q̈ + h + G = J_cᵀ λ + Q3 B hold, the θ3 row included."""
    p = params("stepladder", slope=0.1)
    t, n = slope_vectors(p)
    k = ANGLE_OF_MOUNT[mount]
    B = np.zeros(5)
    B[4] = 1.0
    if k is not None:
        B[k] = -1.0
    np.testing.assert_array_equal(ref.drive_direction(mount), B)
    rng = np.random.default_rng(15)
    for feet in product(STATES, repeat=2):
        for _ in range(2):
            q, _ = random_state(rng, p)
            qd = null_space_velocity(rng, p, q, feet)
            theta3_dd = 3 * rng.normal()
            qdd, lam, Q3 = ref.contact_accelerations(p, q, qd, theta3_dd, feet, mount)
            assert qdd[4] == theta3_dd
            # Equations of motion, every row: the contact forces as world forces on the feet.
            generalized = Q3 * B
            for j, foot in enumerate("AB"):
                generalized += ref.foot_jacobian(p, q, foot).T @ (lam[j, 0] * t + lam[j, 1] * n)
            lhs = ref.mass_matrix(p, q) @ qdd + ref.coriolis(p, q, qd) + ref.gravity(p, q)
            np.testing.assert_allclose(lhs, generalized, atol=1e-9 * (1 + np.abs(lhs).max()))
            # Power.
            eps = 1e-5
            E = [energy_body_by_body(p, q + s * qd, qd + s * qdd) for s in (eps, -eps)]
            dE_dt = (E[0] - E[1]) / (2 * eps)
            friction_power = sum(lam[j, 0] * (t @ ref.foot_jacobian(p, q, foot) @ qd)
                                 for j, (foot, state) in enumerate(zip("AB", feet))
                                 if state.startswith("slide"))
            drive = Q3 * (qd[4] - (qd[k] if k is not None else 0.0))
            assert ref.drive_power(qd, Q3, mount) == pytest.approx(drive, rel=1e-14, abs=1e-14)
            scale = 1 + abs(drive) + abs(friction_power) + np.abs(qd).max() * np.abs(qdd).max()
            assert dE_dt == pytest.approx(drive + friction_power, abs=1e-7 * scale)


def test_mount_changes_nothing_without_a_decorator_mass():
    """m_torso = l_torso = i_torso = 0: row θ3 is zero, so every mount is the 4-DOF model."""
    p = params("stepladder", m_torso=0.0, l_torso=0.0, i_torso=0.0, slope=0.05)
    rng = np.random.default_rng(16)
    for feet in product(STATES, repeat=2):
        q, _ = random_state(rng, p)
        qd = null_space_velocity(rng, p, q, feet)
        hip = ref.contact_accelerations(p, q, qd, 2.0, feet)
        for mount in MOUNTS[1:]:
            other = ref.contact_accelerations(p, q, qd, 2.0, feet, mount)
            np.testing.assert_allclose(other[0], hip[0], rtol=1e-12, atol=1e-12)
            np.testing.assert_allclose(other[1], hip[1], rtol=1e-12, atol=1e-12)
            assert other[2] == hip[2] == 0.0
    for q, qd_minus in pre_touchdown_states(p):
        hip = ref.impact_map(p, q, qd_minus, ("off", "stick"), P=(1.0, -2.0))
        for mount in MOUNTS[1:]:
            other = ref.impact_map(p, q, qd_minus, ("off", "stick"), P=(1.0, -2.0), mount=mount)
            np.testing.assert_allclose(other[0], hip[0], rtol=1e-12, atol=1e-12)
            np.testing.assert_allclose(other[1], hip[1], rtol=1e-12, atol=1e-12)


def test_decorator_on_leg_b_turns_foot_b_forward():
    """MODEL.md §8, expected physics: stance on A, B lifted. Swinging the decorator forward
    (θ̈3 > 0) turns leg B's foot forward (θ2 decreasing) far more with the drive mounted on B
    than with the hip pin, on random states; from rest with the decorator upright it turns B
    forward outright with ``leg_b`` and not with ``hip`` (gravity swings the free leg back)."""
    p = params("stepladder")
    rng = np.random.default_rng(17)
    feet = ("stick", "off")
    for _ in range(10):
        q = np.array([0.0, 0.0, rng.uniform(-0.4, 0.4), rng.uniform(-0.6, 0.6), rng.uniform(-1, 1)])
        qd = np.array([0.0, 0.0, rng.uniform(-1.5, 1.5), rng.uniform(-1.5, 1.5), rng.uniform(-2, 2)])
        response = {}
        for mount in ("hip", "leg_b"):
            # ∂θ̈2/∂θ̈3 (q̈ is affine in θ̈3).
            still, swung = (ref.contact_accelerations(p, q, qd, a, feet, mount)[0][3] for a in (0.0, 1.0))
            response[mount] = swung - still
        assert response["leg_b"] < response["hip"] < 0
        assert response["leg_b"] < 1.5 * response["hip"]
    q = np.array([0.0, 0.0, 0.3, -0.35, 0.0])  # B 1.9 cm up, ahead of A; at rest
    th2_dd = {m: ref.contact_accelerations(p, q, np.zeros(5), 5.0, feet, m)[0][3] for m in MOUNTS}
    assert th2_dd["leg_b"] < 0 < th2_dd["hip"]
    assert th2_dd["leg_b"] < th2_dd["leg_a"]


@pytest.mark.parametrize("mount", MOUNTS)
def test_double_support_is_a_statically_determinate_rigid_arch(mount):
    """Both feet sticking, equal legs: q̈_f = 0, and λ from free-body statics.

    Unknowns F_A, F_B (world). Whole system: F_A + F_B − M g ŷ = m_t a_torso. Each leg is at
    rest and pinned at the hip: its moments about the hip balance. Torso about the (resting)
    hip: −Q3 + (r_t − hip) × (−m_t g ŷ) = m_t (r_t − hip) × a_t − i_t θ̈3 (Q3 is the
    clockwise generalized force, so the drive torque is −Q3 counter-clockwise). With the drive
    mounted on a leg (MODEL.md §8) that leg takes the reaction, +Q3 counter-clockwise.
    """
    p = params("stepladder", slope=0.04)
    t, n = slope_vectors(p)
    g, mt, lt = p["g"], p["m_torso"], p["l_torso"]
    y = np.array([0.0, 1.0])
    for theta1, th3, th3d, th3dd in [(0.35, 0.2, 0.0, 0.0), (0.25, -0.4, 1.5, -7.0), (0.5, 1.0, -2.0, 3.0)]:
        q, qd = double_support_state(p, theta1, theta3=th3, theta3_d=th3d)
        qdd, lam, Q3 = ref.contact_accelerations(p, q, qd, th3dd, ("stick", "stick"), mount)
        np.testing.assert_allclose(qdd[:4], 0, atol=1e-12)
        r = ref.points(p, q)
        u3, du3 = np.array([np.sin(th3), np.cos(th3)]), np.array([np.cos(th3), -np.sin(th3)])
        a_t = lt * (du3 * th3dd - u3 * th3d**2)
        # Linear system in (F_Ax, F_Ay, F_Bx, F_By).
        A = np.zeros((4, 4))
        rhs = np.zeros(4)
        A[0:2, 0:2] = A[0:2, 2:4] = np.eye(2)
        rhs[0:2] = ref.total_mass(p) * g * y + mt * a_t
        d_t = r["com_torso"] - r["hip"]
        Q3_statics = cross(d_t, -mt * g * y) - mt * cross(d_t, a_t) + p["i_torso"] * th3dd
        for row, (foot, com, cols) in enumerate([("foot_a", "com_leg_a", slice(0, 2)),
                                                 ("foot_b", "com_leg_b", slice(2, 4))]):
            d = r[foot] - r["hip"]
            A[2 + row, cols] = [-d[1], d[0]]  # (d × F)
            rhs[2 + row] = -cross(r[com] - r["hip"], -p["m_leg"] * g * y)
            if mount == ("leg_a", "leg_b")[row]:
                rhs[2 + row] -= Q3_statics  # the drive's reaction on this leg
        F = np.linalg.solve(A, rhs)
        lam_statics = np.array([[t @ F[0:2], n @ F[0:2]], [t @ F[2:4], n @ F[2:4]]])
        np.testing.assert_allclose(lam, lam_statics, rtol=1e-10, atol=1e-10)
        assert Q3 == pytest.approx(Q3_statics, rel=1e-10, abs=1e-10)


def test_guards_report_the_contact_quantities():
    p = params("stepladder", slope=0.02)
    q, qd = double_support_state(p, 0.3, theta3=0.1)
    g = ref.guards(p, q, qd, 2.0, ("stick", "stick"))
    _, lam, _ = ref.contact_accelerations(p, q, qd, 2.0, ("stick", "stick"))
    assert g["h_A"] == pytest.approx(0, abs=1e-15) and g["h_B"] == pytest.approx(0, abs=1e-14)
    assert g["ds_BA"] == pytest.approx(2 * ref.leg_length(p) * np.sin(0.3 - p["slope"]))
    assert g["lam_n_A"] == lam[0, 1] and g["lam_n_B"] == lam[1, 1]
    assert g["friction_margin_A"] == pytest.approx(p["mu"] * lam[0, 1] - abs(lam[0, 0]))
    assert g["v_t_A"] == 0 and g["v_t_B"] == pytest.approx(0, abs=1e-15)
    assert "lam_n_B" not in ref.guards(p, q, qd, 0.0, ("stick", "off"))
    assert "friction_margin_B" not in ref.guards(p, q, qd, 0.0, ("stick", "slide+"))


# --------------------------------------------------------------------------- swing flow


def relative_energy_drift(p, res):
    E = np.array([sum(ref.energy(p, q, qd)) for q, qd in zip(res["qs"], res["qds"])])
    return np.abs(E - E[0]).max() / abs(E[0])


@pytest.mark.parametrize("name, stance, x0", [
    ("goswami", "A", (-0.2187, 0.3234, 1.0924, 0.3774)),  # near the period-one gait
    ("stepladder", "A", (0.3, -0.3, -0.8, 2.0)),
    ("stepladder", "B", (0.5, -0.1, 2.5, -0.5)),
    ("garcia", "A", (-0.19, 0.21, 0.2, 0.18)),
])
def test_energy_is_conserved_in_a_passive_swing(name, stance, x0):
    p = params(name)
    q0 = np.array([0.2, -0.1, x0[0], x0[1], 0.3])
    qd0 = np.array([0.0, 0.0, x0[2], x0[3], 0.0])
    if stance == "B":  # make foot B the resting anchor
        qd0[0:2] = -ref.foot_jacobian(p, q0, "B")[:, 2:4] @ qd0[2:4]
    res = ref.simulate_swing(p, q0, qd0, stance, t_end=0.6 if name != "garcia" else 3.0)
    assert res["ts"][-1] > 0.3
    assert relative_energy_drift(p, res) < 1e-9
    anchor = "foot_a" if stance == "A" else "foot_b"
    drift = max(np.abs(ref.points(p, q)[anchor] - ref.points(p, q0)[anchor]).max() for q in res["qs"])
    assert drift < 1e-14


@pytest.mark.parametrize("mount", MOUNTS)
def test_drive_work_equals_the_energy_change(mount):
    """A prescribed θ3(t): E(t) − E(0) = ∫ Q3 (θ̇3 − θ̇k) dt (θ̇k = 0 on the hip, MODEL.md §8)."""
    p = params("stepladder", slope=0.05)
    A, w = 0.4, 3.0

    def theta3(t):
        return A * np.sin(w * t), A * w * np.cos(w * t), -A * w**2 * np.sin(w * t)

    q0 = np.array([0.0, 0.0, 0.2, -0.25, 0.0])
    qd0 = np.array([0.0, 0.0, 0.5, -1.0, A * w])
    res = ref.simulate_swing(p, q0, qd0, "A", t_end=0.8, theta3=theta3, mount=mount)
    E0, E1 = (energy_body_by_body(p, res["qs"][i], res["qds"][i]) for i in (0, -1))
    assert abs(res["drive_work"]) > 0.5  # the drive does work...
    assert E1 - E0 == pytest.approx(res["drive_work"], abs=1e-9 * abs(E0))  # ...and all of it


@pytest.mark.parametrize("mount", MOUNTS)
def test_sliding_flow_balances_drive_and_friction_work(mount):
    """Both feet sliding apart (wide stance, μ = 0.2) under a prescribed θ3(t):
    E(t) − E(0) = ∫ Q3 (θ̇3 − θ̇k) dt + ∫ Σ λ_t v_t dt, the friction part dissipative."""
    p = params("stepladder", slope=0.03, mu=0.2)
    A, w = 0.5, 5.0

    def theta3(t):
        return A * np.sin(w * t), A * w * np.cos(w * t), -A * w**2 * np.sin(w * t)

    q0, qd0 = double_support_state(p, 0.5, rates=(0.4, -0.4))  # opening: B moves ahead of A
    v_ba = ref.foot_jacobian(p, q0, "B") @ qd0  # foot A at rest; the feet separate at v_ba
    qd0[0:2] = -0.5 * v_ba  # A slides back as fast as B forward
    res = ref.simulate_flow(p, q0, qd0, ("slide-", "slide+"), 0.15, theta3=theta3, mount=mount)
    t, _ = slope_vectors(p)
    for q, qd in zip(res["qs"], res["qds"]):  # A slides back, B forward: the states assumed
        assert t @ ref.foot_jacobian(p, q, "A") @ qd < 0 < t @ ref.foot_jacobian(p, q, "B") @ qd
    E0, E1 = (energy_body_by_body(p, res["qs"][i], res["qds"][i]) for i in (0, -1))
    assert res["friction_work"] < -1.0 and abs(res["drive_work"]) > 0.5
    assert E1 - E0 == pytest.approx(res["drive_work"] + res["friction_work"], abs=1e-9 * abs(E0))


def test_touchdown_ignores_the_mid_swing_scuff():
    """On the Goswami cycle the swing foot dips below the ground behind/near the stance foot."""
    p = params("goswami")
    x = (-0.21867, 0.32339, 1.09238, 0.37737)
    res = ref.simulate_swing(p, [0, 0, x[0], x[1], 0], [0, 0, x[2], x[3], 0], "A", t_end=2.0)
    _, n = slope_vectors(p)
    h_B = np.array([n @ ref.points(p, q)["foot_b"] for q in res["qs"]])
    assert h_B.min() < -3e-3  # it scuffs (MODEL.md §4: −3.6 mm)...
    assert res["t_touchdown"] == pytest.approx(0.7343, abs=1e-3)  # ...and steps on
    assert n @ ref.points(p, res["q"])["foot_b"] == pytest.approx(0, abs=1e-12)


# --------------------------------------------------------------------------- impacts


def goswami_Q(p, alpha):
    """Goswami, Thuilot, Espiau (1998): Q⁺(α) θ̇⁺ = Q⁻(α) θ̇⁻, θ = (θ_ns, θ_s) counter-clockwise,
    α = half the inter-leg angle, legs relabelled across the impact (legs without inertia)."""
    m, mh, a, b = p["m_leg"], p["m_hip"], p["a"], p["b"]
    l, c = a + b, np.cos(2 * alpha)
    Q_minus = np.array([[-m * a * b, -m * a * b + (mh * l**2 + 2 * m * a * l) * c],
                        [0.0, -m * a * b]])
    Q_plus = np.array([[m * b * (b - l * c), m * l * (l - b * c) + m * a**2 + mh * l**2],
                       [m * b**2, -m * b * l * c]])
    return Q_plus, Q_minus


def pre_touchdown_states(p):
    """Stance A at rest, B touching down ahead of it (θ1 > 0 > θ2) and moving down."""
    rng = np.random.default_rng(6)
    states = [double_support_state(p, 0.32339, (1.49420, 1.80568))]  # the Goswami cycle
    for _ in range(6):
        theta1 = rng.uniform(0.1, 0.6)
        states.append(double_support_state(p, theta1, rng.normal(size=2) + (1.5, 1.5),
                                           theta3=rng.uniform(-1, 1), theta3_d=rng.normal()))
    return states


def test_touchdown_map_equals_goswamis_closed_form():
    p = params("goswami")
    for q, qd_minus in pre_touchdown_states(p):
        qd_plus, _, Lam3 = ref.impact_map(p, q, qd_minus, ("off", "stick"))
        alpha = (q[2] - q[3]) / 2  # θ_ns − θ_s = −θ2 + θ1
        Q_plus, Q_minus = goswami_Q(p, alpha)
        # Goswami's pre (θ̇_ns, θ̇_s) = −(θ̇2, θ̇1); post, relabelled, = −(θ̇1⁺, θ̇2⁺).
        goswami_post = np.linalg.solve(Q_plus, Q_minus @ -qd_minus[[3, 2]])
        np.testing.assert_allclose(-qd_plus[[2, 3]], goswami_post, rtol=1e-12, atol=1e-12)
        assert qd_plus[4] == qd_minus[4] and Lam3 == 0.0
        np.testing.assert_allclose(ref.foot_jacobian(p, q, "B") @ qd_plus, 0, atol=1e-13)


@pytest.mark.parametrize("name", ["goswami", "stepladder", "garcia"])
def test_touchdown_conserves_angular_momentum(name):
    """About the striking foot B for the whole system (changed only by the drive's angular
    impulse −Λ3 when a decorator is present), and about the hip for the trailing leg A."""
    p = params(name)
    for q, qd_minus in pre_touchdown_states(p):
        qd_plus, _, Lam3 = ref.impact_map(p, q, qd_minus, ("off", "stick"))
        foot_b, hip = ref.points(p, q)["foot_b"], ref.points(p, q)["hip"]
        H_minus = angular_momentum(p, q, qd_minus, foot_b)
        H_plus = angular_momentum(p, q, qd_plus, foot_b)
        scale = abs(H_minus) + 1e-6
        assert H_plus - H_minus == pytest.approx(-Lam3, abs=1e-8 * scale)
        leg_a = ("com_leg_a",)
        assert angular_momentum(p, q, qd_plus, hip, leg_a) == pytest.approx(
            angular_momentum(p, q, qd_minus, hip, leg_a), abs=1e-8 * scale)
        if p["m_torso"] == 0:
            assert Lam3 == 0.0


@pytest.mark.parametrize("mount", MOUNTS)
def test_impacts_with_each_mount_balance_momentum_and_energy(mount):
    """MODEL.md §8 at an impact. The drive's impulse Λ3 (e_θ3 − e_θk) is internal with a leg
    mount: the whole system's angular momentum about the striking foot is conserved (on the hip
    it changes by −Λ3), the decorator's about the hip changes by −Λ3 and the mount leg's by +Λ3.
    ΔKE (body by body) = P·v̄_hip + Σ Λ·v̄_foot + the drive's work Λ3 (θ̇3 − θ̄̇k), v̄ the mean of
    the velocities before and after."""
    p = params("stepladder", slope=0.04)
    t, n = slope_vectors(p)
    rng = np.random.default_rng(18)
    whole = ("com_leg_a", "com_leg_b", "com_torso", "hip")
    for q, qd_minus in pre_touchdown_states(p):
        for staying, P in ((("off", "stick"), (0.0, 0.0)), (("stick", "stick"), (0.0, 0.0)),
                           (("stick", "off"), tuple(rng.normal(size=2) * 5)),
                           (("slide-", "slide+"), tuple(rng.normal(size=2) * 5))):
            qd_plus, Lam, Lam3 = ref.impact_map(p, q, qd_minus, staying, P, mount)
            assert qd_plus[4] == qd_minus[4]
            assert Lam3 == pytest.approx(ref.mass_matrix(p, q)[4, :4] @ (qd_plus - qd_minus)[:4])
            r = ref.points(p, q)
            scale = 1 + abs(Lam3) + np.abs(Lam).max() + np.abs(P).max()
            if staying == ("off", "stick"):  # a touchdown of B: no other external impulse
                H = [angular_momentum(p, q, qd, r["foot_b"], whole) for qd in (qd_minus, qd_plus)]
                assert H[1] - H[0] == pytest.approx(-Lam3 if mount == "hip" else 0.0, abs=1e-8 * scale)
                # Leg A is free of the ground: about the hip only a drive mounted on it acts.
                H = [angular_momentum(p, q, qd, r["hip"], ("com_leg_a",)) for qd in (qd_minus, qd_plus)]
                assert H[1] - H[0] == pytest.approx(Lam3 if mount == "leg_a" else 0.0, abs=1e-8 * scale)
            H = [angular_momentum(p, q, qd, r["hip"], ("com_torso",)) for qd in (qd_minus, qd_plus)]
            assert H[1] - H[0] == pytest.approx(-Lam3, abs=1e-8 * scale)
            # Energy across the impact.
            mean = 0.5 * (qd_minus + qd_plus)
            work = np.asarray(P) @ ref.hip_jacobian(p, q) @ mean
            for k, foot in enumerate("AB"):
                work += (Lam[k, 0] * t + Lam[k, 1] * n) @ ref.foot_jacobian(p, q, foot) @ mean
            drive = ref.impact_drive_work(qd_minus, qd_plus, Lam3, mount)
            k = ANGLE_OF_MOUNT[mount]
            assert drive == pytest.approx(Lam3 * (mean[4] - (mean[k] if k is not None else 0.0)))
            dKE = energy_body_by_body(p, q, qd_plus) - energy_body_by_body(p, q, qd_minus)
            assert dKE == pytest.approx(work + drive, abs=1e-9 * (1 + abs(dKE)))


@pytest.mark.parametrize("mount", ["leg_a", "leg_b"])
def test_leg_mounts_make_the_contact_problems_ambiguous(mount):
    """MODEL.md §8 with §3–4: the drive holds θ3, an absolute angle, so as its mount leg turns
    it works (Λ3 (θ̇3 − θ̄̇k) ≠ 0 with the decorator still) and the contact problems lose their
    uniqueness (first block D_ff + e_k D_3f, not symmetric). The stepladder preset standing at
    rest, α = 0.4:
      - a hip impulse P = (0, −3) N s: the hip mount's outcome is unique (both feet stick, the
        arch takes it all); with a leg mount the other foot may also slide, each outcome
        satisfying every impulse row, the complementarity and the energy balance
        ΔKE = P·v̄_hip + Σ Λ·v̄_foot + the drive's work: ``choose_impact`` says ``painleve``;
      - θ3 = ±0.5, θ̈3 = ±10 rad/s² (leaning and swinging away from the mount leg): both
        feet sticking, the other foot sliding and it leaving are all consistent at acceleration
        level, where the hip mount has the one answer (both stick)."""
    p = params("stepladder")
    t, n = slope_vectors(p)
    q = np.array([0.0, 0.0, 0.4, -0.4, 0.0])
    P = (0.0, -3.0)
    assert ref.choose_impact(p, q, np.zeros(5), ("A", "B"), P=P)["staying"] == ("stick", "stick")
    r = ref.choose_impact(p, q, np.zeros(5), ("A", "B"), P=P, mount=mount)
    assert r["kind"] == "painleve" and r["reason"].startswith("ambiguous: 2 distinct")
    other = {"leg_a": ("slide-", "stick"), "leg_b": ("stick", "slide+")}[mount]
    assert r["all_consistent"][:2] == [("stick", "stick"), other]
    for staying in r["all_consistent"][:2]:
        result = dict(zip(("qd_plus", "Lam", "Lam3"), ref.impact_map(p, q, np.zeros(5), staying, P, mount)),
                      staying=staying, P=P)
        consistent(p, q, np.zeros(5), result, ("A", "B"), "coulomb", mount=mount)
        qd_plus, Lam, Lam3 = result["qd_plus"], result["Lam"], result["Lam3"]
        mean = qd_plus / 2
        work = (np.asarray(P) @ ref.hip_jacobian(p, q) @ mean
                + ref.impact_drive_work(np.zeros(5), qd_plus, Lam3, mount))
        for k, foot in enumerate("AB"):
            work += (Lam[k, 0] * t + Lam[k, 1] * n) @ ref.foot_jacobian(p, q, foot) @ mean
        dKE = energy_body_by_body(p, q, qd_plus) - energy_body_by_body(p, q, np.zeros(5))
        assert dKE == pytest.approx(work, abs=1e-12)
    sign = {"leg_a": 1.0, "leg_b": -1.0}[mount]
    q[4] = 0.5 * sign
    assert ref.consistent_contacts(p, q, np.zeros(5), 10.0 * sign, ("A", "B")) == [("stick", "stick")]
    other = {"leg_a": [("slide-", "stick"), ("off", "stick")],
             "leg_b": [("stick", "slide+"), ("stick", "off")]}
    assert ref.consistent_contacts(p, q, np.zeros(5), 10.0 * sign, ("A", "B"), mount) == [
        ("stick", "stick"), *other[mount]]


def consistent(p, q, qd_minus, result, candidates, contact, tol=1e-10, mount="hip"):
    """Complementarity conditions of MODEL.md §3, checked from scratch on a result."""
    t, n = slope_vectors(p)
    for k, foot in enumerate("AB"):
        state = result["staying"][k]
        v = ref.foot_jacobian(p, q, foot) @ result["qd_plus"]
        lam_t, lam_n = result["Lam"][k]
        if state == "off":
            assert lam_t == lam_n == 0
            if foot in candidates:
                assert n @ v >= -tol
        else:
            assert lam_n >= -tol and abs(n @ v) < 1e-10
            if state == "stick":
                assert abs(t @ v) < 1e-10 and abs(lam_t) <= p["mu"] * lam_n + tol
            else:
                assert contact == "coulomb"
                sigma = 1 if state == "slide+" else -1
                assert sigma * (t @ v) >= -tol and lam_t == pytest.approx(-sigma * p["mu"] * lam_n)
    # Impulse-momentum balance (the hip impulse, the feet's impulses and, with the drive on a
    # leg, its reaction −Λ3 on θk; MODEL.md §8) from scratch.
    J_hip = ref.hip_jacobian(p, q)
    impulse = J_hip.T @ np.asarray(result.get("P", (0.0, 0.0)))
    if mount != "hip":
        impulse[ANGLE_OF_MOUNT[mount]] -= result["Lam3"]
    for k, foot in enumerate("AB"):
        impulse += ref.foot_jacobian(p, q, foot).T @ (result["Lam"][k, 0] * t + result["Lam"][k, 1] * n)
    D = ref.mass_matrix(p, q)
    dqd = result["qd_plus"] - qd_minus
    np.testing.assert_allclose((D @ dqd)[:4], impulse[:4], atol=1e-10 * (1 + np.abs(impulse).max()))


def test_complementarity_picks_goswamis_contact_set_at_touchdown():
    """The trailing foot A leaves, the striking foot B sticks; keeping both down would need
    the ground to pull on A; it is the only consistent choice."""
    p = params("goswami")
    q, qd_minus = pre_touchdown_states(p)[0]
    r = ref.choose_impact(p, q, qd_minus, ("B", "A"))
    assert r["kind"] == "ok" and r["staying"] == ("off", "stick")
    assert r["all_consistent"] == [("off", "stick")]
    consistent(p, q, qd_minus, r, ("B", "A"), "coulomb")
    _, Lam_ds, _ = ref.impact_map(p, q, qd_minus, ("stick", "stick"))
    assert Lam_ds[0, 1] < 0
    assert abs(r["Lam"][1, 0]) / r["Lam"][1, 1] == pytest.approx(0.2456, abs=1e-4)


def test_complementarity_slides_or_slips_outside_the_friction_cone():
    p = params("goswami", mu=0.1)  # the touchdown impulse needs |Λ_t|/Λ_n = 0.2456
    q, qd_minus = pre_touchdown_states(p)[0]
    r = ref.choose_impact(p, q, qd_minus, ("B", "A"), contact="stick")
    assert r["kind"] == "slip" and r["staying"] is None
    r = ref.choose_impact(p, q, qd_minus, ("B", "A"), contact="coulomb")
    assert r["kind"] == "ok" and r["staying"] == ("off", "slide+")
    consistent(p, q, qd_minus, r, ("B", "A"), "coulomb")
    assert (ref.foot_jacobian(p, q, "B") @ r["qd_plus"])[0] > 0  # the striking foot skids forward


@pytest.mark.parametrize(
    "P", [(0.0, 0.0), (5.0, 0.0), (0.0, -10.0), (-30.0, -5.0), (-3.0, 3.0), (4.0, -20.0)]
)
def test_complementarity_of_hip_impulses_in_double_support(P):
    """Brute force over S ⊆ {A, B} and stick/slide±: the answer is consistent and no larger
    S is; which feet stay is read off independently from the impulses."""
    p = params("stepladder")
    q, qd = double_support_state(p, 0.35, theta3=0.1)
    r = ref.choose_impact(p, q, qd, ("A", "B"), P=P)
    assert r["kind"] in ("ok", "flight")
    consistent(p, q, qd, dict(r, P=P), ("A", "B"), "coulomb")
    size = sum(s != "off" for s in r["staying"])
    assert all(sum(s != "off" for s in c) <= size for c in r["all_consistent"])
    assert r["staying"] in r["all_consistent"]
    assert (r["kind"] == "flight") == (size == 0)


# --------------------------------------------------------------------------- published gaits


def fixed_point(p, x, tol, max_iter=12, eps=1e-6):
    """Newton on F(x) = P(x) − x with a centrally differenced Jacobian of the step map P."""
    def step(x):
        return ref.compass_step_map(p, x)[0]

    for _ in range(max_iter):
        jac = np.column_stack([(step(x + eps * e) - step(x - eps * e)) / (2 * eps) for e in np.eye(4)])
        residual = step(x) - x
        if np.abs(residual).max() < tol:
            return x, jac, ref.compass_step_map(p, x)[1]
        x = x - np.linalg.solve(jac - np.eye(4), residual)
    raise AssertionError(f"Newton did not converge: residual {np.abs(residual).max():.2e}")


def rounds_to(value, published):
    """True when ``value`` rounded to the digits of the ``published`` string equals it."""
    digits = len(published.split(".")[1]) if "." in published else 0
    return abs(value - float(published)) <= 0.5 * 10.0**-digits


def test_goswami_period_one_gait():
    """MODEL.md §6. Goswami's (θ_ns, θ_s, θ̇_ns, θ̇_s) is ours (−θ2, −θ1, −θ̇2, −θ̇1), g = 9.8."""
    published = ("-0.3234", "0.2187", "-0.3772", "-1.0918")
    for g, period in ((9.8, "0.7347"), (9.81, "0.7343")):
        p = params("goswami", g=g)
        guess = np.array([-0.2187, 0.3234, 1.0918, 0.3772])
        x, jac, T = fixed_point(p, guess, tol=1e-11)
        assert rounds_to(T, period)
        assert x[0] + x[1] == pytest.approx(2 * p["slope"], abs=1e-12)  # post impact: both feet down
        assert rounds_to(np.rad2deg(x[1] - x[0]) / 2, "15.53")
        if g == 9.8:
            for value, pub in zip((-x[1], -x[0], -x[3], -x[2]), published):
                assert rounds_to(value, pub), (value, pub)
        moduli = sorted(np.abs(np.linalg.eigvals(jac)), reverse=True)
        assert rounds_to(moduli[0], "0.58") and rounds_to(moduli[1], "0.58")  # a complex pair
        assert rounds_to(moduli[2], "0.13")
        assert moduli[3] < 1e-6  # the post-impact states form a 3-manifold
        q_minus = np.array([0, 0, x[1], x[0], 0.0])  # the touchdown state of the cycle
        res = ref.simulate_swing(p, [0, 0, x[0], x[1], 0], [0, 0, x[2], x[3], 0], "A", 2.0)
        r = ref.choose_impact(p, res["q"], res["qd"], ("B", "A"))
        np.testing.assert_allclose(res["q"], q_minus, atol=1e-10)
        assert r["kind"] == "ok" and r["staying"] == ("off", "stick")


@pytest.mark.parametrize("published, step_time, multipliers", [
    (("0.200311", "-0.199832"), "3.8825", ("-0.190", "0.558")),  # stable long step
    (("0.193937", "-0.203867"), None, ("4.00", "0.46")),  # unstable short step
])
def test_garcia_simplest_walker(published, step_time, multipliers):
    """MODEL.md §6: Garcia's θ = −(θ_stance − γ), θ̇ = −θ̇_stance, time in √(l/g) = 1."""
    p = params("garcia")
    gam = p["slope"]
    theta, theta_d = map(float, published)
    guess = np.array([gam - theta, gam + theta, -theta_d, -theta_d * np.cos(2 * theta)])
    x, jac, T = fixed_point(p, guess, tol=1e-9)  # the near-massless swing leg limits accuracy
    assert rounds_to(gam - x[0], published[0]) and rounds_to(-x[2], published[1])
    if step_time is not None:
        assert rounds_to(T, step_time)
    ev = sorted(np.linalg.eigvals(jac), key=abs, reverse=True)
    if multipliers[0].startswith("-"):  # a complex pair −0.190 ± 0.558i
        assert rounds_to(ev[0].real, multipliers[0]) and rounds_to(abs(ev[0].imag), multipliers[1])
        assert ev[0].imag == pytest.approx(-ev[1].imag)
    else:
        assert rounds_to(ev[0].real, multipliers[0]) and rounds_to(ev[1].real, multipliers[1])
