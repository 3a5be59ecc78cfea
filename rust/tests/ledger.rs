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

/// The first episodes of the leg-B decorator task under uniform random targets (±`amp` of
/// θ3_max every 0.05 s, 128 envs × 100 steps): (energy cost, θ1, steps) per env, and the flow
/// evaluations of the whole run.
fn decorator_episodes(method: Method, amp: f64) -> (Vec<(f64, f64, usize)>, u64) {
    use stepladder_env::batch::TaskBatch;
    use stepladder_env::rng::Rng;
    use stepladder_env::task::{StepOut, OBS_DIM};
    let cfg = legb_decorator_task(method);
    let n = 128;
    let mut b = TaskBatch::new(cfg, n, 0, Some(1)).unwrap();
    let mut actions = vec![0.0; n];
    let mut obs = vec![0.0f32; n * OBS_DIM];
    let mut out = vec![StepOut::default(); n];
    let mut rng = Rng::new(1);
    let mut first = vec![(0.0, 0.0, 0usize); n];
    let mut ended = vec![false; n];
    let mut evaluations = 0;
    for _ in 0..100 {
        for a in actions.iter_mut() {
            *a = amp * rng.symmetric();
        }
        let before: u64 = b.envs.iter().map(|e| e.sim.integrator.evaluations).sum();
        b.step(&actions, &mut obs, &mut out);
        evaluations += b
            .envs
            .iter()
            .map(|e| e.sim.integrator.evaluations)
            .sum::<u64>()
            - before;
        for i in 0..n {
            ended[i] |= out[i].terminated;
            if !ended[i] {
                first[i].0 += out[i].energy_step;
                first[i].1 = out[i].q[2];
                first[i].2 += 1;
            }
        }
        b.reset_terminated(&out, &mut obs);
    }
    (first, evaluations)
}

/// Worst relative energy-cost and absolute θ1 differences over the episodes that lasted as
/// long in both runs and more than `min_steps` steps, and how many there were.
fn compare(
    a: &[(f64, f64, usize)],
    r: &[(f64, f64, usize)],
    min_steps: usize,
) -> (usize, f64, f64) {
    let (mut compared, mut energy, mut angle) = (0, 0.0f64, 0.0f64);
    for (a, r) in a.iter().zip(r) {
        if a.2 == r.2 && r.2 > min_steps {
            compared += 1;
            energy = energy.max((a.0 - r.0).abs() / r.0);
            angle = angle.max((a.1 - r.1).abs());
        }
    }
    (compared, energy, angle)
}

const TIGHT: Method = Method::Dopri5 {
    rtol: 1e-12,
    atol: 1e-13,
    h_max: 0.02,
};

/// The gross drive work ∫|Q3 w3| dt (the decorator task's energy cost) is the total variation
/// of the signed work (`HybridSystem::variation`), not an integral with a kink at every sign
/// change of the power. On the leg-B decorator task under random targets (±0.24 rad) its sums
/// per episode agree with rtol 1e-12 to 9e-8 at the default tolerance (integrated with the
/// kinks: 2.8e-5 on 64 of these envs), and the trajectories to 8e-9 rad.
#[test]
fn gross_drive_work_is_accurate_through_its_kinks() {
    let (tight, _) = decorator_episodes(TIGHT, 0.2);
    let (default, _) = decorator_episodes(Method::default(), 0.2);
    let (compared, energy, angle) = compare(&default, &tight, 10);
    println!("{compared} episodes: energy cost {energy:.2e} (relative), θ1 {angle:.2e} rad");
    assert!(compared >= 30, "{compared}");
    assert!(energy < 1e-6, "{energy:e}");
    assert!(angle < 1e-7, "{angle:e}");
}

/// DOP853 at the default tolerances on the decorator task under large random targets
/// (±0.6 rad, where the drive's transients set the step; episodes longer than 0.1 s): as accurate as DOPRI5 against
/// rtol 1e-12 (within 3× of its errors), in ≥ 30 % fewer flow evaluations (measured 47 %).
#[test]
fn dop853_matches_the_reference_in_fewer_evaluations() {
    let (tight, _) = decorator_episodes(TIGHT, 0.5);
    let (dopri5, e5) = decorator_episodes(Method::default(), 0.5);
    let (dop853, e8) = decorator_episodes(
        Method::Dop853 {
            rtol: 1e-8,
            atol: 1e-9,
            h_max: 0.02,
        },
        0.5,
    );
    let (n5, energy5, angle5) = compare(&dopri5, &tight, 2);
    let (n8, energy8, angle8) = compare(&dop853, &tight, 2);
    println!(
        "DOPRI5: {n5} episodes, energy {energy5:.2e}, θ1 {angle5:.2e}, {e5} evaluations; \
         DOP853: {n8} episodes, energy {energy8:.2e}, θ1 {angle8:.2e}, {e8} evaluations"
    );
    assert!(n8 >= 20 && n8 == n5, "{n8} vs {n5}");
    // Both err alike where an episode is sensitive (one branch of a grazing contact, measured:
    // energy 3.6e-6 / 6.6e-6, θ1 1.9e-7 for both).
    assert!(energy8 < 3.0 * energy5 + 1e-9, "{energy8:e} vs {energy5:e}");
    assert!(angle8 < 3.0 * angle5 + 1e-12, "{angle8:e} vs {angle5:e}");
    assert!((e8 as f64) < 0.7 * e5 as f64, "{e8} vs {e5}");
}
