//! Complementarity of the contact sets (MODEL.md §3–4), checked by brute force.
//!
//! At every impulsive event of a collection of runs (touchdowns of the compass gait with and
//! without sliding, the five-phase stepladder cycle, random hip impulses in double and single
//! support under both contact models, a decorator-rocked stepladder) every stick / slide± / off
//! assignment of the candidate feet is solved and re-checked here, with this file's own
//! kinematics: Λ_n ≥ 0, the friction cone, the slip direction, the post-impact velocities of
//! leaving feet, and the impulse–momentum balance of the whole mechanism. The simulator's
//! outcome must be the consistent one with the most feet on the ground, and it must be unique.
//! Also: a hip impulse that lifts both feet is `flight`, and a decorator motion rocks the
//! stepladder from rest into a clean liftoff under Coulomb friction.

mod common;

use common::*;
use nalgebra::{Vector2, Vector5};
use stepladder_env::hybrid::integrator::Method;
use stepladder_env::hybrid::HybridSystem;
use stepladder_env::model::contact::{impulse_response, Contact};
use stepladder_env::model::decorator::Decorator;
use stepladder_env::model::dynamics::DecoratorMount;
use stepladder_env::model::params::Params;
use stepladder_env::model::walker::{
    ContactModel, EventKind, Failure, FrictionPolicy, Gait, GuardId, ModelOptions, Walker, IX_QD,
    IX_TH3D, NX,
};
use stepladder_env::rng::Rng;

/// Slack of the re-checks [N s], [m/s]: the simulator's own tolerance is 1e-10.
const TOL: f64 = 1e-9;

/// One consistent assignment: contact states, post-event rates and impulses.
#[derive(Clone, Copy, Debug)]
struct Outcome {
    feet: [Contact; 2],
    qd_plus: Vector5<f64>,
}

fn on_ground(feet: &[Contact; 2]) -> usize {
    feet.iter().filter(|c| c.on_ground()).count()
}

/// Checks the impulse–momentum balance of Δq̇ against the impulses, from this file's
/// kinematics: Σ m Δv = P + Σ Λ (linear), and about the hip for each leg (the hip pin has no
/// moment there) and for the decorator (only the drive's Λ3 acts: ΔL = −Λ3, θ3 clockwise).
/// Returns the largest residual.
fn momentum_residual(
    p: &Params,
    q: &Vector5<f64>,
    qd_m: &Vector5<f64>,
    qd_p: &Vector5<f64>,
    lambda: &[Vector2<f64>; 2],
    hip_impulse: &Vector2<f64>,
    drive_impulse: Option<f64>,
) -> f64 {
    let zero = Vector5::zeros();
    let (before, after) = (mechanism(p, q, qd_m, &zero), mechanism(p, q, qd_p, &zero));
    let world = [to_world(p, &lambda[0]), to_world(p, &lambda[1])];
    let linear = momentum(p, q, qd_p) - momentum(p, q, qd_m) - hip_impulse - world[0] - world[1];
    let hip = before.hip.r;
    let mut worst = linear.norm();
    for (k, force) in world.iter().enumerate() {
        let dl = body_angular_momentum(&after.bodies[k], &hip)
            - body_angular_momentum(&before.bodies[k], &hip);
        worst = worst.max((dl - cross(&(before.foot[k].r - hip), force)).abs());
    }
    if let Some(l3) = drive_impulse {
        let dl = body_angular_momentum(&after.bodies[3], &hip)
            - body_angular_momentum(&before.bodies[3], &hip);
        worst = worst.max((dl + l3).abs());
    }
    worst
}

/// Every consistent assignment for an impulsive event at (q, q̇⁻) with candidate feet
/// `candidate` (on the ground before, or striking) and hip impulse P.
fn consistent_outcomes(
    walker: &Walker,
    q: &Vector5<f64>,
    qd_m: &Vector5<f64>,
    candidate: [bool; 2],
    hip_impulse: Vector2<f64>,
) -> Vec<Outcome> {
    let p = &walker.params;
    let states: &[Contact] = match walker.opts.contact {
        ContactModel::Coulomb => &[
            Contact::Off,
            Contact::Stick,
            Contact::Slide(1),
            Contact::Slide(-1),
        ],
        ContactModel::Stick => &[Contact::Off, Contact::Stick],
    };
    let options = |k: usize| {
        if candidate[k] {
            states
        } else {
            &[Contact::Off][..]
        }
    };
    let mut out = Vec::new();
    for &c0 in options(0) {
        for &c1 in options(1) {
            let feet = [c0, c1];
            let ang = stepladder_env::model::trig::Angles::of(q);
            let Some(sol) = impulse_response(
                p,
                &walker.ground,
                &ang,
                qd_m,
                feet,
                hip_impulse,
                walker.opts.mount,
            ) else {
                println!("singular impulse system for {feet:?} at q = {q:?}");
                continue;
            };
            let mut qd_p = *qd_m;
            for i in 0..4 {
                qd_p[i] += sol.qdd_f[i];
            }
            let scale = 1.0 + hip_impulse.norm() + sol.lambda[0].norm() + sol.lambda[1].norm();
            let r = momentum_residual(p, q, qd_m, &qd_p, &sol.lambda, &hip_impulse, None);
            assert!(r < 1e-10 * scale, "{feet:?}: momentum residual {r:e}");
            let ok = (0..2).all(|k| {
                let lam = sol.lambda[k];
                let v = foot_velocity(p, q, &qd_p, k);
                match feet[k] {
                    Contact::Off => !candidate[k] || v[1] >= -TOL,
                    Contact::Stick => {
                        assert!(
                            v.norm() < 1e-8 * (1.0 + qd_m.norm()),
                            "a sticking foot moves: {v} {feet:?} {qd_m} {q}"
                        );
                        lam[1] >= -TOL
                            && (walker.opts.contact == ContactModel::Stick
                                || lam[0].abs() <= p.mu * lam[1] + TOL)
                    }
                    Contact::Slide(s) => {
                        let s = f64::from(s);
                        assert!(
                            v[1].abs() < 1e-8 * (1.0 + qd_m.norm()),
                            "a sliding foot leaves the ground"
                        );
                        assert!((lam[0] + s * p.mu * lam[1]).abs() < 1e-12 * scale);
                        lam[1] >= -TOL && s * v[0] >= -TOL
                    }
                }
            });
            if ok {
                out.push(Outcome {
                    feet,
                    qd_plus: qd_p,
                });
            }
        }
    }
    out
}

/// What the brute force found over all runs.
#[derive(Default, Debug)]
struct Census {
    touchdowns: usize,
    hip_impulses: usize,
    zeno: usize,
    /// The most negative Λ_n [N s] a Zeno rest used to keep a foot down.
    zeno_min_normal_impulse: f64,
    sliding: usize,
    flights: usize,
    flights_after_settle: usize,
    slips: usize,
    settled_after: usize,
}

/// Re-checks one jump of the simulator against the brute force.
fn check_jump(walker: &Walker, j: &Jumped, census: &mut Census) {
    let striking = match j.cause {
        Cause::Guard(g @ GuardId::Touchdown(_)) => g.foot(),
        Cause::HipImpulse => None,
        _ => return, // continuous transitions: no impulse
    };
    let p = &walker.params;
    let (q, qd_m) = (q_x(&j.x_before), qd_x(&j.x_before));
    let candidate = [0, 1].map(|k| j.mode_before.feet[k].on_ground() || striking == Some(k));
    let found = consistent_outcomes(walker, &q, &qd_m, candidate, j.hip_impulse);
    let top = found.iter().map(|o| on_ground(&o.feet)).max();
    let best: Vec<&Outcome> = found
        .iter()
        .filter(|o| Some(on_ground(&o.feet)) == top)
        .collect();
    let same = |a: &Vector5<f64>, b: &Vector5<f64>| (a - b).norm() < 1e-9 * (1.0 + a.norm());
    let mut distinct: Vec<&Outcome> = Vec::new();
    for o in &best {
        if !distinct.iter().any(|d| same(&d.qd_plus, &o.qd_plus)) {
            distinct.push(o);
        }
    }
    let what = format!(
        "{:?} at t = {:.6}, {} -> {}, consistent: {:?}",
        j.event.kind,
        j.t,
        feet_name(&j.mode_before.feet),
        feet_name(&j.mode_after.feet),
        found.iter().map(|o| feet_name(&o.feet)).collect::<Vec<_>>()
    );
    if striking.is_some() {
        census.touchdowns += 1;
    } else {
        census.hip_impulses += 1;
    }
    match j.event.kind {
        EventKind::Failure(Failure::Flight) => {
            // Either only the empty set is consistent, or the feet that stay (at zero normal
            // velocity) are pulled right after the impact and lift: acceleration-level
            // complementarity (and a Zeno rest may not keep them: it would need a pull).
            if top == Some(0) {
                census.flights += 1;
            } else {
                census.flights_after_settle += 1;
            }
            return;
        }
        EventKind::Failure(Failure::Slip) => {
            // Stick model: no sticking set is consistent; it would have to slide.
            assert!(found.is_empty(), "slip, but {what}");
            census.slips += 1;
            return;
        }
        EventKind::Failure(f) => panic!("unexpected failure {f:?}: {what}"),
        _ => {}
    }
    assert_eq!(
        distinct.len(),
        1,
        "not exactly one consistent outcome: {what}"
    );
    let qd_sim = qd_x(&j.x_after);
    let impulse_scale = 1.0 + j.event.impulse[0].norm() + j.event.impulse[1].norm();
    // After the event the state is projected onto the ground; for a grazing touchdown (found
    // at h = −sink_depth = −1e-9 m) that moves q̇ by ~1e-9 relative. Hence the slack below.
    let projected = |a: &Vector5<f64>, b: &Vector5<f64>| (a - b).norm() < 1e-8 * (1.0 + a.norm());
    if j.event.zeno {
        // Zeno rest: the consistent outcome has a foot leaving slower than zeno_speed, and
        // the simulator kept that foot down instead: zero normal velocity after the event
        // (acceleration-level complementarity may still release it, at zero speed).
        let o = distinct[0];
        let slow = (0..2).any(|k| {
            let vn = foot_velocity(p, &q, &o.qd_plus, k)[1];
            candidate[k]
                && !o.feet[k].on_ground()
                && vn < walker.opts.zeno_speed
                && foot_velocity(p, &q_x(&j.x_after), &qd_sim, k)[1].abs() < 1e-9
        });
        assert!(slow, "zeno without a slow foot: {what}");
        // Keeping a foot down that would have left may take a small pull (Λ_n < 0), no more
        // than stopping the whole mass at zeno_speed would.
        for k in 0..2 {
            if j.mode_after.feet[k].on_ground() {
                let lam_n = j.event.impulse[k][1];
                assert!(
                    lam_n >= -p.total_mass() * walker.opts.zeno_speed - 1e-12,
                    "zeno pull {lam_n}: {what}"
                );
                census.zeno_min_normal_impulse = census.zeno_min_normal_impulse.min(lam_n);
            }
        }
        // The reported impulses are the ones that keep it down.
        let momentum = momentum_residual(
            p,
            &q,
            &qd_m,
            &qd_sim,
            &j.event.impulse,
            &j.hip_impulse,
            Some(j.event.drive_impulse),
        );
        let scale = p.total_mass() * (1.0 + qd_m.norm());
        assert!(
            momentum < 1e-8 * scale,
            "zeno momentum {momentum:e}: {what}"
        );
        census.zeno += 1;
        return;
    }
    let o = distinct[0];
    // The reported impulses (and drive impulse Λ3) are the consistent outcome's, exactly.
    let momentum = momentum_residual(
        p,
        &q,
        &qd_m,
        &o.qd_plus,
        &j.event.impulse,
        &j.hip_impulse,
        Some(j.event.drive_impulse),
    );
    assert!(
        momentum < 1e-10 * impulse_scale,
        "momentum residual {momentum:e}: {what}"
    );
    assert!(
        projected(&o.qd_plus, &qd_sim),
        "simulator q̇⁺ {qd_sim} vs consistent {}: {what}",
        o.qd_plus
    );
    if o.feet.iter().any(|c| matches!(c, Contact::Slide(_))) {
        census.sliding += 1;
    }
    if o.feet != j.mode_after.feet {
        // After the impact the feet that stay have zero normal velocity and the contact state
        // is settled by acceleration-level complementarity (a foot that is pulled lifts).
        let settled = walker.resolve_contacts(o.feet, j.t, &j.x_after, None);
        assert_eq!(settled, Some(j.mode_after.feet), "{what}");
        census.settled_after += 1;
    }
}

fn check_run(run: &TappedRun, census: &mut Census) {
    for j in &run.log {
        check_jump(&run.walker, j, census);
    }
}

fn compass_run(mu: f64) -> TappedRun {
    let mut p = Params::goswami();
    p.mu = mu;
    let sim = sim_at(
        p,
        ModelOptions {
            gait: Gait::Compass,
            ..ModelOptions::default()
        },
        Method::default(),
        [Contact::Stick, Contact::Off],
        Vector5::new(0.0, 0.0, -0.2187, 0.3234, 0.0),
        Vector5::new(0.0, 0.0, 1.0918, 0.3772, 0.0),
        Decorator::default(),
    );
    TappedRun::from_sim(&sim)
}

#[test]
fn every_impact_and_impulse_takes_the_consistent_contact_set() {
    let mut census = Census::default();
    // Goswami's gait: 3 touchdowns, B sticks and A leaves.
    let mut run = compass_run(0.7);
    run.advance(2.3);
    assert!(run.log.len() >= 3 && run.failure.is_none());
    check_run(&run, &mut census);
    // μ = 0.1 from just before the touchdown (earlier the stance foot would slide away): the
    // touchdown impulse needs |Λ_t|/Λ_n = 0.2456, so the striking foot skids.
    let mut run = compass_run(0.7);
    run.advance(0.7);
    run.walker.params.mu = 0.1;
    run.advance(0.1);
    let td = run
        .log
        .iter()
        .find(|j| j.event.kind == EventKind::Touchdown)
        .expect("a touchdown");
    assert_eq!(td.mode_after.feet[1], Contact::Slide(1));
    check_run(&run, &mut census);

    // The five-phase stepladder cycle, twice.
    let ladder = Params::stepladder().without_decorator();
    let sim = sim_at(
        ladder,
        ModelOptions::default(),
        Method::default(),
        [Contact::Stick, Contact::Stick],
        Vector5::new(0.0, 0.0, 0.26, -0.26, 0.0),
        Vector5::zeros(),
        Decorator::default(),
    );
    let mut run = TappedRun::from_sim(&sim);
    for _ in 0..2 {
        run.hip_impulse(Vector2::new(1.7, 0.0));
        run.advance(0.5);
    }
    check_run(&run, &mut census);

    // Random hip impulses: one from rest in DS, a second 0.1 s later (often in single
    // support), under both contact models.
    let mut rng = Rng::new(2024);
    for contact in [ContactModel::Coulomb, ContactModel::Stick] {
        for _ in 0..60 {
            let alpha = 0.15 + 0.35 * rng.uniform();
            let sim = sim_at(
                ladder,
                ModelOptions {
                    contact,
                    friction: FrictionPolicy::Flag,
                    ..ModelOptions::default()
                },
                Method::default(),
                [Contact::Stick, Contact::Stick],
                Vector5::new(0.0, 0.0, alpha, -alpha, 0.0),
                Vector5::zeros(),
                Decorator::default(),
            );
            let mut run = TappedRun::from_sim(&sim);
            for _ in 0..2 {
                let angle = std::f64::consts::TAU * rng.uniform();
                let size = 3.0 * rng.uniform();
                run.hip_impulse(size * Vector2::new(angle.cos(), angle.sin()));
                run.advance(0.1);
            }
            check_run(&run, &mut census);
        }
    }

    // The stepladder rocked by its decorator: touchdowns with drive impulses Λ3.
    let sim = sim_at(
        Params::stepladder(),
        ModelOptions::default(),
        Method::default(),
        [Contact::Stick, Contact::Stick],
        Vector5::new(0.0, 0.0, 0.35, -0.35, 0.0),
        Vector5::zeros(),
        Decorator::fourier(0.6, &[-0.6], &[7.0], &[std::f64::consts::FRAC_PI_2]),
    );
    let mut run = TappedRun::from_sim(&sim);
    run.advance(2.0);
    check_run(&run, &mut census);

    println!("brute force agrees on every jump: {census:?}");
    assert!(census.touchdowns >= 40 && census.hip_impulses >= 200);
    assert!(census.sliding >= 5 && census.flights >= 1 && census.slips >= 1);
}

#[test]
fn a_hip_impulse_that_lifts_both_feet_is_flight() {
    for contact in [ContactModel::Coulomb, ContactModel::Stick] {
        let sim = sim_at(
            Params::stepladder().without_decorator(),
            ModelOptions {
                contact,
                ..ModelOptions::default()
            },
            Method::default(),
            [Contact::Stick, Contact::Stick],
            Vector5::new(0.0, 0.0, 0.35, -0.35, 0.0),
            Vector5::zeros(),
            Decorator::default(),
        );
        let mut run = TappedRun::from_sim(&sim);
        // 30 N s up at the hip: 6.5 kg leave the ground at several m/s.
        run.hip_impulse(Vector2::new(0.0, 30.0));
        assert_eq!(run.failure, Some(Failure::Flight));
        let j = run.log[0];
        assert_eq!(j.event.kind, EventKind::Failure(Failure::Flight));
        let found = consistent_outcomes(
            &run.walker,
            &q_x(&j.x_before),
            &qd_x(&j.x_before),
            [true, true],
            j.hip_impulse,
        );
        // Only the empty set is consistent.
        assert_eq!(found.len(), 1, "{found:?}");
        assert_eq!(found[0].feet, [Contact::Off, Contact::Off]);
        let mut sim = sim;
        sim.apply_hip_impulse(Vector2::new(0.0, 30.0));
        assert_eq!(sim.status, Some(Failure::Flight));
    }
}

/// Rocks the stepladder (with decorator, Coulomb) from rest in DS; returns the tapped run
/// after the first touchdown (or `t_max`) and the lifted foot's peak height.
fn rock(decorator: Decorator, opts: ModelOptions, t_max: f64) -> (TappedRun, f64) {
    let sim = sim_at(
        Params::stepladder(),
        opts,
        Method::default(),
        [Contact::Stick, Contact::Stick],
        Vector5::new(0.0, 0.0, 0.35, -0.35, 0.0),
        Vector5::zeros(),
        decorator,
    );
    let mut run = TappedRun::from_sim(&sim);
    let mut peak = 0.0f64;
    while run.z.t < t_max && run.failure.is_none() {
        run.advance(1e-3);
        let (h_a, h_b, _, _) = run.walker.heights(&run.z.x);
        peak = peak.max(h_a.max(h_b));
        if run.log.iter().any(|j| j.event.kind == EventKind::Touchdown) {
            break;
        }
    }
    (run, peak)
}

#[test]
fn the_decorator_rocks_the_stepladder_into_a_clean_liftoff() {
    let (stick, off) = (Contact::Stick, Contact::Off);
    let motions = [
        // The forward problem's Fourier form, θ3 = A (3/4 − cos ωt + cos 2ωt / 4) with
        // A = 0.3 rad, ω = 15 rad/s, starting from rest (θ̈3(0) = 0): the front foot B slides
        // back first (its tangential force reaches μ λ_n while it unloads), then lifts.
        (
            "smooth Fourier A = 0.3, omega = 15",
            smooth_fourier(0.3, 15.0),
            vec![
                (EventKind::SlipStart, [stick, Contact::Slide(-1)]),
                (EventKind::Liftoff, [stick, off]),
                (EventKind::Touchdown, [off, stick]),
            ],
            0.03,
        ),
        // The RL action: a target step θ3* = 1.0 rad tracked by the task's default drive
        // (critically damped, ω = 15 rad/s). θ̈3 jumps to ω² θ3* = 225 rad/s² at t = 0 and
        // with it B's normal force to < 0: the settle at the start of the advance lifts B at
        // once, before any sliding.
        (
            "target step 1.0 rad, omega 15",
            Decorator::Track {
                target: 1.0,
                omega: 15.0,
            },
            vec![
                (EventKind::Liftoff, [stick, off]),
                (EventKind::Touchdown, [off, stick]),
            ],
            0.05,
        ),
    ];
    for (name, decorator, expected, min_peak) in motions {
        let (run, peak) = rock(decorator, ModelOptions::default(), 1.0);
        let seq: Vec<String> = run
            .log
            .iter()
            .map(|j| {
                format!(
                    "{} @ {:.4} -> {}",
                    j.event.kind.name(),
                    j.t,
                    feet_name(&j.mode_after.feet)
                )
            })
            .collect();
        println!("{name}: {}; peak foot height {peak:.4} m", seq.join(" | "));
        assert!(run.failure.is_none(), "{name}: {:?}", run.failure);
        let got: Vec<_> = run
            .log
            .iter()
            .map(|j| (j.event.kind, j.mode_after.feet))
            .collect();
        assert_eq!(got, expected, "{name}");
        assert!(peak > min_peak, "{name}: peak {peak}");
        // The liftoff is clean: B's normal force is zero at a located liftoff (the guard) or
        // negative where the settle released it, and released, B's normal acceleration is
        // ≥ 0 (this file's kinematics with the flow's q̈).
        let lift = run
            .log
            .iter()
            .find(|j| j.event.kind == EventKind::Liftoff)
            .unwrap();
        let p = run.walker.params;
        let (sol, _) = run
            .walker
            .solve(lift.mode_before.feet, lift.t, &lift.x_before)
            .unwrap();
        let lambda_n = sol.lambda[1][1];
        match lift.cause {
            Cause::Guard(_) => assert!(lambda_n.abs() < 1e-6 * p.total_mass() * p.g),
            _ => assert!(lambda_n < 0.0, "{name}: settled away a pushing foot"),
        }
        let mut dx = [0.0; NX];
        assert!(run
            .walker
            .flow(&lift.mode_after, lift.t, &lift.x_after, &mut dx));
        let qdd = Vector5::new(
            dx[IX_QD],
            dx[IX_QD + 1],
            dx[IX_QD + 2],
            dx[IX_QD + 3],
            dx[IX_TH3D],
        );
        let (q, qd) = (q_x(&lift.x_after), qd_x(&lift.x_after));
        let (_, n) = slope_frame(&p);
        let a_n = n.dot(&mechanism(&p, &q, &qd, &qdd).foot[1].a);
        // ≥ 0 up to rounding: at the located liftoff λ_n is 0 to ~1e-16 N, and so is the
        // released foot's acceleration (−3.6e-15 m/s² in one case): 1e-12 g is that noise,
        // not a foot driven into the ground.
        assert!(
            a_n >= -1e-12 * p.g,
            "{name}: released foot accelerates into the ground: {a_n}"
        );
        assert!(foot_height(&p, &q, 1).abs() < 1e-9);
    }
    // Without sliding the smooth motion cannot lift a foot: the friction cone is violated
    // first (MODEL.md §4), and with policy `fail` that is the end.
    let (run, _) = rock(
        smooth_fourier(0.3, 15.0),
        ModelOptions {
            contact: ContactModel::Stick,
            friction: FrictionPolicy::Fail,
            ..ModelOptions::default()
        },
        1.0,
    );
    assert_eq!(run.failure, Some(Failure::Slip));
    assert!(run.log.iter().all(|j| j.event.kind != EventKind::Liftoff));
}

/// MODEL.md §4: a foot whose λ_n crosses zero leaves. A compass walker vaulting over its stance
/// leg (stance A, B off, a fast stance rate) reaches λ_n = 0 on A: with Coulomb friction
/// |λ_t| ≤ μ λ_n lets A leave cleanly (or slide first); with the stick model A cannot stay
/// stuck at λ_n ≈ 0 (it would go on pulling, λ_n → −47 … −116 N: the former bug) and, since
/// leaving would accelerate it into the ground (its tangential force does not vanish with
/// λ_n), the contact would have to slide: `slip`.
#[test]
fn a_foot_whose_normal_force_vanishes_leaves() {
    let p = Params::goswami();
    for contact in [ContactModel::Stick, ContactModel::Coulomb] {
        for rate in [2.4, 2.7, 3.0, 3.2] {
            let opts = ModelOptions {
                contact,
                ..compass()
            };
            let mut sim = sim_at(
                p,
                opts,
                Method::default(),
                [Contact::Stick, Contact::Off],
                Vector5::new(0.0, 0.0, 0.0, 0.5, 0.0),
                Vector5::new(0.0, 0.0, rate, 0.0, 0.0),
                Decorator::default(),
            );
            let mut min_lambda_n = f64::INFINITY;
            for _ in 0..60 {
                sim.advance(0.005);
                if sim.status.is_some() {
                    break;
                }
                let f = sim.contact_forces();
                for (foot, lam) in sim.z.mode.feet.iter().zip(f) {
                    if foot.on_ground() {
                        min_lambda_n = min_lambda_n.min(lam[1]);
                    }
                }
            }
            assert!(
                min_lambda_n >= 0.0,
                "{contact:?} {rate}: λ_n {min_lambda_n}"
            );
            if contact == ContactModel::Stick {
                assert_eq!(sim.status, Some(Failure::Slip), "{rate}");
                let last = sim.events.last().unwrap();
                assert_eq!(last.kind, EventKind::Failure(Failure::Slip));
            }
        }
    }
}

/// No foot on the ground is ever pulled by it: random single- and double-support states of the
/// compass walker and the stepladder (with and without its decorator rocking, mounted on the
/// hip or on leg B), both contact models, sampled every 5 ms for 0.4 s.
#[test]
fn no_foot_on_the_ground_is_pulled() {
    let mut rng = Rng::new(23);
    let mut samples = 0;
    for contact in [ContactModel::Stick, ContactModel::Coulomb] {
        for case in 0..60 {
            let mut r = || rng.symmetric();
            let (p, gait, decorator) = match case % 3 {
                0 => (Params::goswami(), Gait::Compass, Decorator::default()),
                1 => (
                    Params::stepladder().without_decorator(),
                    Gait::Stepladder,
                    Decorator::default(),
                ),
                _ => (
                    Params::stepladder(),
                    Gait::Stepladder,
                    smooth_fourier(0.4 + 0.3 * r().abs(), 5.0 + 2.0 * r()),
                ),
            };
            let mount = if case % 2 == 0 {
                DecoratorMount::Hip
            } else {
                DecoratorMount::LegB
            };
            let opts = ModelOptions {
                contact,
                gait,
                mount,
                ..ModelOptions::default()
            };
            let single = case % 4 < 2;
            let th1 = 0.35 * r();
            let (feet, q, qd) = if single {
                (
                    [Contact::Stick, Contact::Off],
                    Vector5::new(0.0, 0.0, th1, th1 - 0.5 - 0.3 * r().abs(), 0.0),
                    Vector5::new(0.0, 0.0, 3.0 * r(), 3.0 * r(), 0.0),
                )
            } else {
                let a = 0.2 + 0.3 * r().abs();
                (
                    [Contact::Stick, Contact::Stick],
                    Vector5::new(0.0, 0.0, a + p.slope, -a + p.slope, 0.0),
                    Vector5::zeros(),
                )
            };
            let mut sim = sim_at(p, opts, Method::default(), feet, q, qd, decorator);
            for _ in 0..80 {
                sim.advance(0.005);
                if sim.status.is_some() {
                    break;
                }
                let f = sim.contact_forces();
                for (k, (foot, lam)) in sim.z.mode.feet.iter().zip(f).enumerate() {
                    if foot.on_ground() {
                        assert!(
                            lam[1] >= -1e-6 * p.total_mass() * p.g,
                            "{contact:?} case {case}: foot {k} pulled, λ = {lam}"
                        );
                        samples += 1;
                    }
                }
            }
        }
    }
    assert!(samples > 5000, "{samples}");
}
