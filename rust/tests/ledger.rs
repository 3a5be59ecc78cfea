//! The energy ledger over multi-event runs: E(t) − E(0) = drive_work + hip_work −
//! friction_loss − impact_loss, with E computed body by body (independent of D), through hip
//! impulses, touchdowns, liftoffs and sliding.

mod common;

use common::*;
use nalgebra::Vector2;
use stepladder_env::hybrid::integrator::Method;
use stepladder_env::model::walker::EventKind;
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
