"""The fast path (Rust, through the binding) against the slow readable reference
(`stepladder_env._reference`, numpy/scipy, derived independently): contact forces, flows,
guards (event times), jump maps and one step, on random states and parameters; and all of it
again with each place the decorator's drive reacts (MODEL.md §8: hip, leg A, leg B), with the
energy ledger, the massless-decorator limit and the mount's expected physics."""

from __future__ import annotations

import numpy as np
import pytest

from stepladder_env import _core
from stepladder_env import _reference as ref

CONTACT = {0: "off", 1: "stick", 2: "slide+", 3: "slide-"}
TIGHT = {"rtol": 1e-11, "atol": 1e-12, "h_max": 0.01}


def random_params(rng: np.random.Generator, base: str) -> dict[str, float]:
    """A preset with every inertial and geometric field perturbed by up to ±20 %."""
    p = dict(ref.PRESETS[base])
    for key in ("a", "b", "m_leg", "m_hip", "m_torso", "l_torso", "i_torso", "i_leg"):
        if p[key] > 0:
            p[key] *= rng.uniform(0.8, 1.2)
    p["slope"] = rng.uniform(0.0, 0.08)
    return p


def simulator(p: dict[str, float], n: int = 1, **options) -> _core.Simulator:
    return _core.Simulator(_core.Params(**p), num_envs=n, **options)


def random_single_support(rng, p, stance):
    """Stance leg tilted forward or back, the swing foot clear of the ground (> 2 cm)."""
    while True:
        q = np.array([rng.uniform(-1, 1), 0.0, rng.uniform(-0.4, 0.4), rng.uniform(-0.6, 0.6),
                      rng.uniform(-0.5, 0.5)])
        if stance == "B":
            q[2], q[3] = q[3], q[2]
        qd = np.array([0.0, 0.0, rng.uniform(-1.5, 1.5), rng.uniform(-1.5, 1.5), 0.0])
        sim = simulator(p)
        sim.set_state([stance], q[None], qd[None])
        h = ref.guards(p, sim.q[0], sim.qd[0], 0.0,
                       ("stick", "off") if stance == "A" else ("off", "stick"))
        swing_h = h["h_B"] if stance == "A" else h["h_A"]
        if swing_h > 0.02 and h["hip_height"] > 0.6 * ref.leg_length(p):
            return sim


@pytest.mark.parametrize("base", ["goswami", "stepladder"])
def test_contact_forces_match_the_reference(base):
    rng = np.random.default_rng(3)
    for _ in range(10):
        p = random_params(rng, base)
        for stance in ("A", "B"):
            sim = random_single_support(rng, p, stance)
            feet = ("stick", "off") if stance == "A" else ("off", "stick")
            _, lam, _ = ref.contact_accelerations(p, sim.q[0], sim.qd[0], 0.0, feet)
            np.testing.assert_allclose(sim.contact_forces()[0], lam, rtol=1e-9, atol=1e-9)
        # Double support at rest: the rigid three-hinged arch, statically determinate.
        alpha = rng.uniform(0.15, 0.6)
        q = np.array([0.0, 0.0, p["slope"] + alpha, p["slope"] - alpha, rng.uniform(-0.5, 0.5)])
        sim = simulator(p)
        sim.set_state(["DS"], q[None], np.zeros((1, 5)))
        _, lam, _ = ref.contact_accelerations(p, sim.q[0], sim.qd[0], 0.0, ("stick", "stick"))
        np.testing.assert_allclose(sim.contact_forces()[0], lam, rtol=1e-9, atol=1e-9)


@pytest.mark.parametrize("stance", ["A", "B"])
def test_single_support_flow_matches_the_reference(stance):
    rng = np.random.default_rng(11)
    compared = 0
    for _ in range(12):
        p = random_params(rng, "stepladder")
        sim = random_single_support(rng, p, stance)
        q0, qd0 = sim.q[0].copy(), sim.qd[0].copy()
        fast = simulator(p, **TIGHT)
        fast.set_state([stance], q0[None], qd0[None])
        fast.advance(0.05)
        if fast.events()[0]:
            continue  # an event inside the window: compared by the tests below
        slow = ref.simulate_swing(p, q0, qd0, stance, 0.05)
        assert slow["t_touchdown"] is None
        np.testing.assert_allclose(fast.q[0], slow["q"], rtol=0, atol=1e-8)
        np.testing.assert_allclose(fast.qd[0], slow["qd"], rtol=0, atol=1e-7)
        compared += 1
    assert compared >= 6


GOSWAMI_X = np.array([-0.2187, 0.3234, 1.0918, 0.3772])  # (θ_st, θ_sw, θ̇_st, θ̇_sw), ours


def test_touchdown_time_guard_and_impact_map_match_the_reference():
    """One compass step from near the Goswami point on random slopes: the guard's event time
    (touchdown of B, swing foot ahead) and the post-impact state of the jump map."""
    rng = np.random.default_rng(5)
    for _ in range(5):
        p = dict(ref.PRESETS["goswami"], slope=np.deg2rad(rng.uniform(2.5, 3.5)))
        x = GOSWAMI_X + rng.uniform(-0.01, 0.01, 4)
        x[1] = 2 * p["slope"] - x[0]  # both feet on the ground at the section
        q = np.array([0.0, 0.0, x[0], x[1], 0.0])
        qd = np.array([0.0, 0.0, x[2], x[3], 0.0])
        x_next, t_step = ref.compass_step_map(p, x)
        fast = simulator(p, gait="compass", **TIGHT)
        fast.set_state(["A"], q[None], qd[None])
        fast.advance(t_step + 1e-7, until="touchdown")
        events = fast.events()[0]
        assert [e["type"] for e in events] == ["touchdown"]
        assert events[0]["foot"] == "B"
        assert abs(events[0]["t"] - t_step) < 1e-8
        qf, qdf = fast.q[0], fast.qd[0]
        np.testing.assert_allclose([qf[3], qf[2], qdf[3], qdf[2]], x_next, rtol=0, atol=1e-7)


def test_hip_impulse_map_matches_the_reference_brute_force():
    """Hip impulses on the standing 4-DOF ladder: the contact set the fast path picks (and its
    impulses and post-impulse velocities) is the reference's brute-force answer."""
    rng = np.random.default_rng(8)
    checked = 0
    for _ in range(30):
        p = random_params(rng, "stepladder")
        p.update(m_torso=0.0, l_torso=0.0, i_torso=0.0)
        alpha = rng.uniform(0.2, 0.8)
        q = np.array([0.0, 0.0, p["slope"] + alpha, p["slope"] - alpha, 0.0])
        P = np.array([rng.uniform(-4, 4), rng.uniform(-6, 0.5)])
        fast = simulator(p)
        fast.set_state(["DS"], q[None], np.zeros((1, 5)))
        q0 = fast.q[0].copy()
        fast.apply_hip_impulse(P[None])
        slow = ref.choose_impact(p, q0, np.zeros(5), ("A", "B"), P=tuple(P))
        if slow["kind"] != "ok":
            assert fast.status[0] == slow["kind"]
            continue
        (event,) = fast.events()[0]
        assert event["type"] == "hip_impulse"
        np.testing.assert_allclose(np.array(event["impulse"]), slow["Lam"], rtol=1e-8, atol=1e-9)
        np.testing.assert_allclose(fast.qd[0][:4], slow["qd_plus"][:4], rtol=1e-8, atol=1e-9)
        checked += 1
    assert checked >= 10


def test_one_task_step_matches_the_reference():
    """One env step of CompassGait-v0 deciding at touchdowns is the reference's step map."""
    batch = _core.TaskBatch({"preset": "goswami", "gait": "compass", "init": "goswami",
                             "decision": "touchdown", "reset_noise": 0.0, "rtol": 1e-11,
                             "atol": 1e-12, "h_max": 0.01}, 1, 0, 1)
    q0, qd0 = batch.q[0].copy(), batch.qd[0].copy()
    x0 = np.array([q0[2], q0[3], qd0[2], qd0[3]])
    p = dict(ref.PRESETS["goswami"])
    x_next, t_step = ref.compass_step_map(p, x0)
    batch.step(np.zeros((1, 2)))
    q1, qd1 = batch.q[0], batch.qd[0]
    assert abs(batch.t[0] - t_step) < 1e-8
    np.testing.assert_allclose([q1[3], q1[2], qd1[3], qd1[2]], x_next, rtol=0, atol=1e-7)
    # The passive fixed point maps onto itself, in both.
    np.testing.assert_allclose(x_next, x0, atol=1e-7)


# --------------------------------------------------------------------------------------
# The decorator's mount (MODEL.md §8): every comparison above, with each mount
# --------------------------------------------------------------------------------------

MOUNTS = ("hip", "leg_a", "leg_b")
#: Contact states a mount's comparisons must reach (slide± merged).
CONTACT_KINDS = {("stick", "off"), ("off", "stick"), ("stick", "stick"), ("slide", "off"),
                 ("off", "slide"), ("slide", "slide"), ("stick", "slide"), ("slide", "stick")}


def kind_of(feet):
    return tuple("slide" if s.startswith("slide") else s for s in feet)


def fourier(offset, amp, omega, phase):
    """θ3(t) = offset + amp sin(ω t + φ) as the reference's ``theta3(t) -> (θ3, θ̇3, θ̈3)``."""
    def theta3(t):
        s, c = np.sin(omega * t + phase), np.cos(omega * t + phase)
        return offset + amp * s, amp * omega * c, -amp * omega**2 * s

    return theta3


def set_fourier(sim, deco):
    """Prescribes θ3(t) = offset + amp sin(ω t + φ), deco = (offset, amp, ω, φ), on a 1-env
    Simulator (``fourier(*deco)`` is the same motion for the reference)."""
    offset, amp, omega, phase = deco
    sim.set_decorator_fourier(np.array([offset]), np.array([[amp]]), np.array([[omega]]), np.array([[phase]]))


def net_input(e):
    """The ledger's E(t) − E(0): drive and hip work in, friction and impact losses out."""
    return e["drive_work"] + e["hip_work"] - e["friction_loss"] - e["impact_loss"]


def mounted_scenarios(rng, mount):
    """Random settled states of the fast path with a moving decorator, forever: single support
    on A or B (swing foot > 2 cm up) or double support at rest, μ 0.2–0.8 so that feet also
    slide (``advance(0)`` settles the contacts: a foot outside its cone starts sliding, one
    the ground would pull leaves). Yields (p, sim, feet, theta3)."""
    while True:
        p = random_params(rng, "stepladder")
        p["mu"] = rng.uniform(0.2, 0.8)
        mode = ("A", "B", "DS")[rng.integers(3)]
        if mode == "DS":
            alpha = rng.uniform(0.15, 0.6)
            q = np.array([0.0, 0.0, p["slope"] + alpha, p["slope"] - alpha, 0.0])
            qd = np.zeros(5)
        else:
            q = np.array([0.0, 0.0, rng.uniform(-0.4, 0.4), rng.uniform(-0.6, 0.6), 0.0])
            if mode == "B":
                q[2], q[3] = q[3], q[2]
            qd = np.array([0.0, 0.0, rng.uniform(-1.5, 1.5), rng.uniform(-1.5, 1.5), 0.0])
        deco = (rng.uniform(-0.8, 0.8), rng.uniform(0.1, 0.8), rng.uniform(2.0, 12.0),
                rng.uniform(0.0, 2 * np.pi))
        sim = simulator(p, decorator_mount=mount, **TIGHT)
        sim.set_state([mode], q[None], qd[None])
        set_fourier(sim, deco)
        sim.advance(0.0)
        if sim.status[0] != "ok":
            continue
        feet = tuple(CONTACT[c] for c in sim.feet[0])
        g = ref.guards(p, sim.q[0], sim.qd[0], 0.0, feet)
        if g["hip_height"] < 0.6 * ref.leg_length(p) or any(
                g[f"h_{foot}"] < 0.02 for foot, s in zip("AB", feet) if s == "off"):
            continue
        yield p, sim, feet, fourier(*deco)


@pytest.mark.parametrize("mount", MOUNTS)
def test_each_mount_matches_the_reference_in_every_contact_state(mount):
    """With the drive on the hip, leg A or leg B, in single support, double support and with
    sliding feet (all eight stick/slide/off kinds reached), on random states and parameters
    with a prescribed θ3(t):
      - the contact forces λ at the state (rtol 1e-9, as above);
      - the accelerations q̈, differenced out of the fast flow (Richardson on
        (q̇(h) − q̇(0))/h, error O(h²) < 1e-6 at h = 1e-5);
      - the contact state the fast path settled on is consistent (acceleration-level
        complementarity, ``ref.consistent_contacts``);
      - the flow over 30 ms where no event falls in it (``simulate_swing`` on a sticking
        stance foot, ``simulate_flow`` otherwise; atol 1e-8 on q, 1e-7 on q̇, as above);
      - the ledger over that window: its drive work is the reference's ∫ Q3 (θ̇3 − θ̇k) dt, its
        friction loss −∫ Σ λ_t v_t dt, and E(t) − E(0) equals its net input."""
    rng = np.random.default_rng({"hip": 21, "leg_a": 22, "leg_b": 23}[mount])
    forces_seen, flows_seen = set(), set()
    h = 1e-5  # Richardson's error: θ3's fourth derivative × h²/3 ≤ 6e-7 rad/s² (ω ≤ 12 rad/s)
    for _, (p, sim, feet, theta3) in zip(range(400), mounted_scenarios(rng, mount)):
        kind = kind_of(feet)
        if kind in forces_seen and (kind in flows_seen or len(flows_seen) >= 6):
            if forces_seen == CONTACT_KINDS:
                break
            continue
        q0, qd0 = sim.q[0].copy(), sim.qd[0].copy()
        e0 = sim.energy()
        qdd, lam, _ = ref.contact_accelerations(p, q0, qd0, theta3(0.0)[2], feet, mount)
        np.testing.assert_allclose(sim.contact_forces()[0], lam, rtol=1e-9, atol=1e-9)
        on_ground = [foot for foot, s in zip("AB", feet) if s != "off"]
        settled_from = [foot for foot, s in zip("AB", sim.events()[0][0]["feet_before"])
                        if s != "off"] if sim.events()[0] else on_ground
        assert feet in ref.consistent_contacts(p, q0, qd0, theta3(0.0)[2], settled_from, mount)
        sim.advance(h)
        qd_h = sim.qd[0].copy()
        sim.advance(h)
        if sim.events()[0] or tuple(CONTACT[c] for c in sim.feet[0]) != feet:
            continue
        fast_qdd = 2 * (qd_h - qd0) / h - (sim.qd[0] - qd0) / (2 * h)
        np.testing.assert_allclose(fast_qdd, qdd, rtol=0, atol=1e-6 * (1 + np.abs(qdd).max()))
        forces_seen.add(kind)
        sim.advance(0.03 - 2 * h)
        if sim.events()[0] or sim.status[0] != "ok":
            continue
        if kind in (("stick", "off"), ("off", "stick")):
            slow = ref.simulate_swing(p, q0, qd0, "A" if feet[0] == "stick" else "B", 0.03,
                                      theta3=theta3, mount=mount)
            assert slow["t_touchdown"] is None
            slow["friction_work"] = 0.0
        else:
            slow = ref.simulate_flow(p, q0, qd0, feet, 0.03, theta3=theta3, mount=mount)
        np.testing.assert_allclose(sim.q[0], slow["q"], rtol=0, atol=1e-8)
        np.testing.assert_allclose(sim.qd[0], slow["qd"], rtol=0, atol=1e-7)
        e = {k: v[0] - e0[k][0] for k, v in sim.energy().items()}
        scale = 1 + abs(slow["drive_work"]) + abs(slow["friction_work"])
        assert e["drive_work"] == pytest.approx(slow["drive_work"], abs=1e-8 * scale)
        assert e["friction_loss"] == pytest.approx(-slow["friction_work"], abs=1e-8 * scale)
        assert e["kinetic"] + e["potential"] == pytest.approx(net_input(e), abs=1e-8 * scale)
        flows_seen.add(kind)
    assert forces_seen == CONTACT_KINDS
    assert len(flows_seen) >= 6, flows_seen


@pytest.mark.parametrize("integrator", ["dopri5", "dop853"])
@pytest.mark.parametrize("mount", MOUNTS)
def test_touchdown_with_each_mount_matches_the_reference(mount, integrator):
    """Stance A, B swinging down onto the ground under a prescribed θ3(t), random parameters:
    the touchdown time (1e-8 s), the state there, the plastic map's impulses, q̇⁺, the drive's
    impulse Λ3 and work Λ3 (θ̇3 − (θ̇k⁻ + θ̇k⁺)/2), the kinetic energies, the feet's
    positions ``feet_s``, a consistent contact state after the impact, and the ledger across
    it. ``zeno_speed=0``: the reference's complementarity knows no Zeno rest. With either
    adaptive integrator (DOP853's event located on its 7th-order interpolant)."""
    rng = np.random.default_rng({"hip": 31, "leg_a": 32, "leg_b": 33}[mount])
    checked = 0
    for _ in range(8):
        p = random_params(rng, "stepladder")
        p["mu"] = rng.uniform(0.6, 1.0)
        alpha = rng.uniform(0.2, 0.5)
        q = np.array([0.0, 0.0, p["slope"] + alpha, p["slope"] - alpha - rng.uniform(0.02, 0.08), 0.0])
        qd = np.array([0.0, 0.0, rng.uniform(-0.5, 0.5), rng.uniform(0.5, 2.0), 0.0])
        deco = (rng.uniform(-0.5, 0.5), rng.uniform(0.1, 0.5), rng.uniform(2.0, 8.0),
                rng.uniform(0.0, 2 * np.pi))
        theta3 = fourier(*deco)
        fast = simulator(p, decorator_mount=mount, zeno_speed=0.0, integrator=integrator, **TIGHT)
        fast.set_state(["A"], q[None], qd[None])
        set_fourier(fast, deco)
        q0, qd0 = fast.q[0].copy(), fast.qd[0].copy()
        fast.advance(1.0, until="touchdown")
        events = fast.events()[0]
        if [e["type"] for e in events] != ["touchdown"]:
            continue  # the stance foot slipped first, or B never came down
        (event,) = events
        slow = ref.simulate_swing(p, q0, qd0, "A", 1.0, theta3=theta3, mount=mount)
        assert event["foot"] == "B"
        assert abs(event["t"] - slow["t_touchdown"]) < 1e-8
        np.testing.assert_allclose(fast.q[0], slow["q"], rtol=0, atol=1e-8)
        r = ref.choose_impact(p, slow["q"], slow["qd"], ("B", "A"), mount=mount)
        assert r["kind"] == "ok"
        np.testing.assert_allclose(np.array(event["impulse"]), r["Lam"], rtol=1e-8, atol=1e-9)
        np.testing.assert_allclose(fast.qd[0], r["qd_plus"], rtol=0, atol=1e-7)
        scale = 1 + abs(r["Lam3"])
        assert event["drive_impulse"] == pytest.approx(r["Lam3"], abs=1e-8 * scale)
        assert event["drive_work"] == pytest.approx(r["drive_work"], abs=1e-8 * scale)
        assert event["ke_minus"] == pytest.approx(ref.energy(p, slow["q"], slow["qd"])[0], rel=1e-8)
        assert event["ke_plus"] == pytest.approx(ref.energy(p, slow["q"], r["qd_plus"])[0], rel=1e-8)
        t_hat, _ = ref.slope_frame(p)
        feet_s = [t_hat @ ref.points(p, slow["q"])[key] for key in ("foot_a", "foot_b")]
        np.testing.assert_allclose(event["feet_s"], feet_s, rtol=0, atol=1e-8)
        staying = [foot for foot, s in zip("AB", r["staying"]) if s != "off"]
        assert event["feet_after"] in ref.consistent_contacts(
            p, fast.q[0], fast.qd[0], theta3(event["t"])[2], staying, mount)
        e = {k: v[0] for k, v in fast.energy().items()}
        assert e["drive_work"] == pytest.approx(slow["drive_work"] + r["drive_work"], abs=1e-8 * scale)
        E0 = sum(ref.energy(p, q0, qd0))
        assert e["kinetic"] + e["potential"] - E0 == pytest.approx(net_input(e), abs=1e-9 * abs(E0))
        checked += 1
    assert checked >= 4


@pytest.mark.parametrize("mount", MOUNTS)
def test_hip_impulse_with_each_mount_matches_the_reference_brute_force(mount):
    """Hip impulses on the ladder with its decorator (m_torso > 0) moving, standing in double
    support at rest or on A with B swinging: the contact set, impulses, q̇⁺, drive impulse and
    work, the work of P and the post-impulse contact state are the reference's brute-force
    answer (``choose_impact`` over the feet on the ground). With a leg mount the plastic map
    often has several consistent outcomes (``test_reference``): the fast path reports those
    as ``painleve`` too."""
    rng = np.random.default_rng({"hip": 41, "leg_a": 42, "leg_b": 43}[mount])
    checked, sets, ambiguous = 0, set(), 0
    for i in range(24):
        p = random_params(rng, "stepladder")
        alpha = rng.uniform(0.2, 0.8)
        q = np.array([0.0, 0.0, p["slope"] + alpha, p["slope"] - alpha, 0.0])
        qd = np.zeros(5)
        mode = ("DS", "A")[i % 2]
        if mode == "A":  # B lifted ahead, the frame moving
            q[3] -= rng.uniform(0.03, 0.1)
            qd[2:4] = rng.uniform(-1, 1, 2)
        deco = (rng.uniform(-0.5, 0.5), rng.uniform(0.1, 0.5), rng.uniform(2.0, 8.0),
                rng.uniform(0.0, 2 * np.pi))
        P = np.array([rng.uniform(-4, 4), rng.uniform(-6, 0.5)])
        fast = simulator(p, decorator_mount=mount, zeno_speed=0.0, **TIGHT)
        fast.set_state([mode], q[None], qd[None])
        set_fourier(fast, deco)
        q0, qd0 = fast.q[0].copy(), fast.qd[0].copy()
        fast.apply_hip_impulse(P[None])
        candidates = ("A", "B") if mode == "DS" else ("A",)
        slow = ref.choose_impact(p, q0, qd0, candidates, P=tuple(P), mount=mount)
        if slow["kind"] == "painleve" and slow["reason"].startswith("ambiguous"):
            # MODEL.md §3: several distinct outcomes of the largest S are a failure, not a guess.
            assert fast.status[0] == "painleve"
            ambiguous += 1
            continue
        if slow["kind"] != "ok":
            assert fast.status[0] == slow["kind"]
            continue
        staying = [foot for foot, s in zip("AB", slow["staying"]) if s != "off"]
        theta3_dd = fourier(*deco)(0.0)[2]
        if fast.status[0] == "painleve":
            # The impulse is consistent but what it leaves is not at acceleration level (e.g. a
            # foot sliding on that the ground would have to pull and that would sink if let go:
            # Painlevé's paradox), a failure after the jump (MODEL.md §3–4).
            assert ref.consistent_contacts(p, q0, slow["qd_plus"], theta3_dd, staying, mount) == []
            continue
        (event,) = fast.events()[0]
        assert event["type"] == "hip_impulse"
        np.testing.assert_allclose(np.array(event["impulse"]), slow["Lam"], rtol=1e-8, atol=1e-9)
        np.testing.assert_allclose(fast.qd[0][:4], slow["qd_plus"][:4], rtol=1e-8, atol=1e-9)
        scale = 1 + abs(slow["Lam3"])
        assert event["drive_impulse"] == pytest.approx(slow["Lam3"], abs=1e-9 * scale)
        assert event["drive_work"] == pytest.approx(slow["drive_work"], abs=1e-9 * scale)
        J_hip = ref.hip_jacobian(p, q0)
        assert event["work_hip"] == pytest.approx(P @ J_hip @ (qd0 + slow["qd_plus"]) / 2, abs=1e-9)
        assert event["feet_after"] in ref.consistent_contacts(
            p, fast.q[0], fast.qd[0], theta3_dd, staying, mount)
        sets.add(kind_of(slow["staying"]))
        checked += 1
    assert checked >= 10 and len(sets) >= 3, sets
    assert (ambiguous > 0) == (mount != "hip")


@pytest.mark.parametrize("mount", ["leg_a", "leg_b"])
def test_an_ambiguous_hip_impulse_with_a_leg_mount_is_a_painleve_failure(mount):
    """The stepladder preset standing at rest (α = 0.4, decorator still), P = (0, −3) N s: with
    a leg mount, sticking and sliding the other foot are both consistent outcomes of S = {A, B}
    (``test_reference.test_leg_mounts_make_the_contact_problems_ambiguous``)."""
    p = dict(ref.PRESETS["stepladder"])
    q = np.array([0.0, 0.0, 0.4, -0.4, 0.0])
    assert ref.choose_impact(p, q, np.zeros(5), ("A", "B"), P=(0.0, -3.0), mount=mount)["kind"] == "painleve"
    fast = simulator(p, decorator_mount=mount, zeno_speed=0.0, **TIGHT)
    fast.set_state(["DS"], q[None], np.zeros((1, 5)))
    fast.apply_hip_impulse(np.array([[0.0, -3.0]]))
    assert fast.status[0] == "painleve"


#: Decorator runs (half opening α [rad], amplitudes [rad], ω [rad/s], phases [rad]) on the
#: stepladder preset that lift, land and slide for 2 s (searched, one per mount).
DECORATOR_RUNS = {
    "hip": (0.5, (0.35, 0.17), 7.9, (1.0, 3.4)),
    "leg_a": (0.3, (0.32, 0.08), 8.8, (5.0, 4.2)),
    "leg_b": (0.33, (0.68, 0.04), 7.5, (4.9, 3.7)),
}


@pytest.mark.parametrize("mount", MOUNTS)
def test_energy_ledger_closes_over_a_mounted_decorator_run(mount):
    """θ3(t) of two harmonics (ω, 2ω) ramped in over 1 s, a hip impulse at 0.5 s, at the
    default tolerances: after every 50 ms, E(t) − E(0) equals the ledger's net input (drive
    work Q3 (θ̇3 − θ̇k) in the flow and Λ3 (θ̇3 − θ̄̇k) at impacts, hip work, friction and
    impact losses) to 1e-6 of the energy exchanged, through touchdowns and slides; the fast
    path's E is the reference's at every state."""
    alpha, amp, omega, phase = DECORATOR_RUNS[mount]
    params = _core.Params.preset("stepladder")
    p = params.to_dict()
    sim = _core.Simulator(params, decorator_mount=mount)
    sim.set_state(["DS"], np.array([[0.0, 0.0, alpha, -alpha, 0.0]]), np.zeros((1, 5)))
    sim.set_decorator_fourier(np.zeros(1), np.array([amp]), np.array([[omega, 2 * omega]]),
                              np.array([phase]), ramp=1.0)
    E0 = sum(ref.energy(p, sim.q[0], sim.qd[0]))
    kinds, residuals = [], []
    for step in range(40):
        if step == 10:
            # (1, −0.5) N s is ambiguous with the leg-B mount (two consistent outcomes: a
            # Painlevé failure, MODEL.md §3); (1, −1) is not.
            sim.apply_hip_impulse(np.array([[1.0, -1.0 if mount == "leg_b" else -0.5]]))
            kinds += [e["type"] for e in sim.events()[0]]
        sim.advance(0.05)
        kinds += [e["type"] for e in sim.events()[0]]
        e = {k: v[0] for k, v in sim.energy().items()}
        E = sum(ref.energy(p, sim.q[0], sim.qd[0]))
        assert e["kinetic"] + e["potential"] == pytest.approx(E, rel=1e-12)
        residuals.append(E - E0 - net_input(e))
    assert sim.status[0] == "ok"
    assert kinds.count("touchdown") >= 3 and kinds.count("hip_impulse") == 1 and "slip_start" in kinds
    gross = e["drive_work_abs"] + e["hip_work_abs"] + e["friction_loss"] + e["impact_loss"]
    assert e["drive_work_abs"] > 10.0 and e["impact_loss"] > 0.1
    assert np.abs(residuals).max() < 1e-6 * gross


def test_every_mount_is_the_4dof_model_without_a_decorator_mass():
    """m_torso = l_torso = i_torso = 0 (a massless decorator, moving): row θ3 vanishes, so the
    hip, leg A and leg B mounts give one trajectory, through hip impulses, touchdowns and
    slides (bit for bit today; compared to 1e-12)."""
    params = _core.Params.preset("stepladder").replace(m_torso=0.0, l_torso=0.0, i_torso=0.0)
    runs = {}
    for mount in MOUNTS:
        sim = _core.Simulator(params, decorator_mount=mount)
        sim.set_state(["DS"], np.array([[0.0, 0.0, 0.21, -0.21, 0.2]]), np.zeros((1, 5)))
        sim.set_decorator_fourier(np.zeros(1), np.array([[0.4]]), np.array([[6.0]]), np.zeros((1, 1)))
        states, events = [], []
        for step in range(20):
            if step % 3 == 0:
                sim.apply_hip_impulse(np.array([[0.8, -2.7]]))
                events += sim.events()[0]
            sim.advance(0.1)
            events += sim.events()[0]
            states.append(np.concatenate([sim.t, sim.q[0], sim.qd[0]]))
        assert sim.status[0] == "ok"
        runs[mount] = (np.array(states), events, sim.energy())
    states, events, energy = runs["hip"]
    kinds = [e["type"] for e in events]
    assert kinds.count("touchdown") >= 5 and kinds.count("hip_impulse") == 7
    for mount in MOUNTS[1:]:
        other_states, other_events, other_energy = runs[mount]
        np.testing.assert_allclose(other_states, states, rtol=0, atol=1e-12)
        assert [e["type"] for e in other_events] == kinds
        for e, o in zip(events, other_events):
            np.testing.assert_allclose(np.array(o["impulse"]), np.array(e["impulse"]), rtol=0, atol=1e-12)
            assert o["drive_impulse"] == e["drive_impulse"] == 0.0
        for key in energy:
            np.testing.assert_allclose(other_energy[key], energy[key], rtol=0, atol=1e-12)
        assert other_energy["drive_work_abs"][0] == 0.0


def test_decorator_on_leg_b_turns_foot_b_forward_on_the_fast_path():
    """MODEL.md §8's expected physics on the fast path. Stance A, B lifted 2.3 cm, at rest:
    swinging the decorator forward (θ̈3 = 5 rad/s²) turns B's foot forward (θ̈2 < 0) with
    ``leg_b`` and not with ``hip``, θ̈2 as the reference's. Tracking a forward target
    (θ̈3 = ω²(θ3* − θ3) − 2ωθ̇3, closed form θ3 = θ3*(1 − (1 + ωt)e^{−ωt})), B lands behind
    where it started with the hip pin (a free pendulum swings back under the hip) and well
    ahead with ``leg_b``, at the reference's time and place."""
    params = _core.Params.preset("stepladder")
    p = params.to_dict()
    q = np.array([0.0, 0.0, 0.3, -0.36, 0.0])
    h = 1e-5
    th2_dd = {}
    for mount in ("hip", "leg_b"):
        sim = _core.Simulator(params, decorator_mount=mount, **TIGHT)
        sim.set_state(["A"], q[None], np.zeros((1, 5)))
        sim.set_decorator_accel(np.array([5.0]))
        sim.advance(h)
        qd_h = sim.qd[0].copy()
        sim.advance(h)
        th2_dd[mount] = 2 * qd_h[3] / h - sim.qd[0][3] / (2 * h)
        slow = ref.contact_accelerations(p, q, np.zeros(5), 5.0, ("stick", "off"), mount)[0][3]
        assert th2_dd[mount] == pytest.approx(slow, abs=1e-6)
    assert th2_dd["leg_b"] < 0 < th2_dd["hip"]
    target, omega = 0.3, 10.0

    def theta3(t):
        e = np.exp(-omega * t)
        return (target * (1 - (1 + omega * t) * e), target * omega**2 * t * e,
                target * omega**2 * (1 - omega * t) * e)

    t_hat, _ = ref.slope_frame(p)
    s_start = t_hat @ ref.points(p, q)["foot_b"]
    landing = {}
    for mount in ("hip", "leg_b"):
        sim = _core.Simulator(params, decorator_mount=mount, **TIGHT)
        sim.set_state(["A"], q[None], np.zeros((1, 5)))
        sim.set_decorator_target(np.array([target]), omega=omega)
        sim.advance(2.0, until="touchdown")
        (event,) = sim.events()[0]
        assert event["type"] == "touchdown" and event["foot"] == "B"
        slow = ref.simulate_swing(p, q, np.zeros(5), "A", 2.0, theta3=theta3, mount=mount)
        assert event["t"] == pytest.approx(slow["t_touchdown"], abs=1e-8)
        landing[mount] = event["feet_s"][1]
        assert landing[mount] == pytest.approx(t_hat @ ref.points(p, slow["q"])["foot_b"], abs=1e-8)
    assert landing["hip"] < s_start - 0.03
    assert landing["leg_b"] > s_start + 0.3
