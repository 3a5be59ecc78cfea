//! The energy ledger over multi-event runs: E(t) − E(0) = drive_work + hip_work −
//! friction_loss − impact_loss, with E computed body by body (independent of D), through hip
//! impulses, touchdowns, liftoffs and sliding.

mod common;

use common::*;
use nalgebra::Vector2;
use stepladder_env::hybrid::integrator::Method;
use stepladder_env::model::contact::Contact;
use stepladder_env::model::dynamics::DecoratorMount;
use stepladder_env::model::walker::{EventKind, NX};
use stepladder_env::sim::WalkerSim;

/// What a run went through, for the report and the coverage assertions.
#[derive(Default, Debug)]
struct Tally {
    impulses: usize,
    touchdowns: usize,
    liftoffs: usize,
    slip_events: usize,
}

/// Advances in control steps of `dt`, applying `push(t)` hip impulses at step starts, and
/// returns the worst |E − E0 − net input| relative to the gross energy exchanged.
fn ledger_error(
    sim: &mut WalkerSim,
    dt: f64,
    steps: usize,
    push: &dyn Fn(usize) -> Option<Vector2<f64>>,
) -> (f64, f64, Tally) {
    let p = sim.walker.params;
    let e0 = energy_of(&p, &sim.z.x);
    let mut worst = 0.0f64;
    let mut tally = Tally::default();
    for i in 0..steps {
        sim.clear_events();
        if let Some(impulse) = push(i) {
            sim.apply_hip_impulse(impulse);
        }
        sim.advance(dt);
        for e in &sim.events {
            match e.kind {
                EventKind::HipImpulse => tally.impulses += 1,
                EventKind::Touchdown => tally.touchdowns += 1,
                EventKind::Liftoff => tally.liftoffs += 1,
                EventKind::SlipStart | EventKind::SlipStop => tally.slip_events += 1,
                _ => {}
            }
        }
        // A failure (e.g. legs crossing) ends the run; the ledger must hold up to there.
        let failed = sim.status.is_some();
        let en = sim.energy();
        let de = energy_of(&p, &sim.z.x) - e0;
        // The simulator's own E (from D) agrees with the independent one.
        assert!(
            ((en.kinetic + en.potential) - energy_of(&p, &sim.z.x)).abs()
                < 1e-12 * (1.0 + energy_of(&p, &sim.z.x).abs())
        );
        worst = worst.max((de - en.net_input()).abs());
        if failed {
            println!("  run ended at t = {:.3} s: {:?}", sim.z.t, sim.status);
            break;
        }
    }
    let l = sim.energy().ledger;
    let gross =
        l.drive_work_abs + l.hip_work_abs.max(l.hip_work.abs()) + l.friction_loss + l.impact_loss;
    (worst, gross, tally)
}

/// Checks one scenario at the default tolerances (what the task runs: the residual is the
/// integrator's error, ~1e-8 of the energy exchanged) and at tight ones (the bookkeeping itself:
/// the residual must vanish with the tolerance).
fn check(
    name: &str,
    make: impl Fn(Method) -> WalkerSim,
    dt: f64,
    steps: usize,
    push: &dyn Fn(usize) -> Option<Vector2<f64>>,
) -> Tally {
    let mut tally = Tally::default();
    for (label, method, bound) in [
        ("default", Method::default(), 5e-8),
        ("tight", TIGHT, 1e-10),
    ] {
        let mut sim = make(method);
        let (worst, gross, t) = ledger_error(&mut sim, dt, steps, push);
        println!(
            "{name} ({label} tolerances): |ΔE - ledger| <= {worst:.2e} J = {:.1e} of {gross:.3} J exchanged; {t:?}",
            worst / gross
        );
        assert!(
            worst < bound * gross,
            "{name}, {label}: {worst:e} of {gross}"
        );
        if label == "default" {
            tally = t;
        }
    }
    tally
}

#[test]
fn ledger_balances_through_impulses_touchdowns_and_sliding() {
    // 1. The stepladder without decorator walked by a schedule of hip impulses (Coulomb):
    //    lifts, touchdowns (grazing ones too), both feet sliding and sticking again.
    let schedule = [
        Vector2::new(1.7, 0.0),
        Vector2::new(2.0, 0.5),
        Vector2::new(-1.2, 0.3),
        Vector2::new(1.0, -0.5),
        Vector2::new(2.5, 0.0),
    ];
    let push = |i: usize| (i % 10 == 0).then(|| schedule[(i / 10) % schedule.len()]);
    let tally = check("impulse schedule", ladder_standing, 0.05, 50, &push);
    assert!(tally.impulses >= 5 && tally.touchdowns >= 5 && tally.slip_events >= 4);

    // 2. The stepladder rocked by its decorator (Coulomb): sliding, liftoffs, touchdowns with
    //    drive impulses Λ3, the drive's work both ways.
    let tally = check("decorator rocking", ladder_rocked, 0.05, 40, &|_| None);
    assert!(tally.touchdowns >= 3 && tally.liftoffs >= 2 && tally.slip_events >= 8);

    // 3. Goswami's passive compass gait: gravity in, touchdown losses out.
    let tally = check("goswami gait", goswami_sim, 0.02, 200, &|_| None);
    assert!(tally.touchdowns >= 5);
}

/// MODEL.md §8: with the decorator's drive reacting on a leg, the ledger closes with the drive's
/// power Q3 (θ̇3 − θ̇k) and its impact work Λ3 (θ̇3 − (θ̇k⁻ + θ̇k⁺)/2), E computed body by body;
/// the runs go through sliding and touchdowns with drive impulses (and, with mount B, end in
/// crossed legs: the ledger is checked up to there).
#[test]
fn ledger_balances_with_the_decorator_mounted_on_a_leg() {
    // Mounted on B the run has touchdowns with drive impulses; mounted on A the drive turns the
    // rear leg and the run slides into flight (no touchdown).
    for (mount, touchdowns) in [(DecoratorMount::LegB, 1), (DecoratorMount::LegA, 0)] {
        let make = |method: Method| {
            let mut sim = ladder_rocked(method);
            sim.walker.opts.mount = mount;
            sim
        };
        let tally = check(
            &format!("decorator rocking, mount {}", mount.name()),
            make,
            0.05,
            40,
            &|_| None,
        );
        assert!(
            tally.touchdowns >= touchdowns && tally.slip_events >= 2,
            "{mount:?}: {tally:?}"
        );
    }
}

/// Without a decorator (m_torso = 0) the mount changes nothing: the three mounts give the
/// same trajectory, bit for bit, through hip impulses, touchdowns and sliding.
#[test]
fn every_mount_is_the_4dof_model_without_a_decorator() {
    let schedule = [
        Vector2::new(1.7, 0.0),
        Vector2::new(2.0, 0.5),
        Vector2::new(-1.2, 0.3),
    ];
    let run = |mount: DecoratorMount| {
        let mut sim = ladder_standing(Method::default());
        sim.walker.opts.mount = mount;
        let mut states = Vec::new();
        for i in 0..60 {
            if i % 10 == 0 {
                sim.apply_hip_impulse(schedule[(i / 10) % schedule.len()]);
            }
            sim.advance(0.05);
            states.push((sim.z.x, sim.z.mode.feet, sim.status));
        }
        states
    };
    let hip = run(DecoratorMount::Hip);
    assert!(hip.iter().any(|s| s.1 != [Contact::Stick, Contact::Stick]));
    for mount in [DecoratorMount::LegA, DecoratorMount::LegB] {
        let other = run(mount);
        for (a, b) in hip.iter().zip(&other) {
            assert_eq!(a.1, b.1, "{mount:?}");
            assert_eq!(a.2, b.2, "{mount:?}");
            for i in 0..NX {
                assert!(
                    (a.0[i] - b.0[i]).abs() <= 1e-12 * (1.0 + a.0[i].abs()),
                    "{mount:?} x[{i}]"
                );
            }
        }
    }
}
