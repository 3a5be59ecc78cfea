//! `HybridSystem::active_len`: the integrator skips the components whose derivative is exactly
//! zero in a mode (the compass walker's θ3, θ̇3 and ledger; the friction work while no foot
//! slides). The claim is bit-identity: the same runs integrated over all 13 components give the
//! same states, modes and events, bit for bit, through touchdowns, impulses, sliding and a
//! moving decorator.

mod common;

use common::*;
use nalgebra::Vector2;
use stepladder_env::hybrid::integrator::Method;
use stepladder_env::hybrid::HybridSystem;
use stepladder_env::model::walker::{IX_TH3, NX};
use stepladder_env::sim::WalkerSim;

/// Runs `steps` control steps of `dt` twice, skipping and integrating every component, and
/// asserts the two agree bit for bit; returns how many steps ran narrow (active_len < NX) and
/// how many of those started at a rest point (active_len 0: the loop skips the integration).
fn same_bits(
    sim: &WalkerSim,
    dt: f64,
    steps: usize,
    push: &dyn Fn(usize) -> Option<Vector2<f64>>,
) -> (usize, usize) {
    let mut narrow = TappedRun::from_sim(sim);
    let mut full = TappedRun::from_sim(sim);
    full.full_width = true;
    let (mut narrow_steps, mut rest_steps) = (0, 0);
    for i in 0..steps {
        for run in [&mut narrow, &mut full] {
            if let Some(p) = push(i) {
                run.hip_impulse(p);
            }
        }
        let width = narrow
            .walker
            .active_len(&narrow.z.mode, narrow.z.t, &narrow.z.x);
        narrow_steps += usize::from(width < NX);
        rest_steps += usize::from(width == 0);
        for run in [&mut narrow, &mut full] {
            run.advance(dt);
        }
        let bits = |x: &[f64; NX]| x.map(f64::to_bits);
        assert_eq!(narrow.z.t.to_bits(), full.z.t.to_bits(), "step {i}");
        assert_eq!(bits(&narrow.z.x), bits(&full.z.x), "step {i}");
        assert!(narrow.z.mode == full.z.mode, "step {i}");
        assert_eq!(narrow.log.len(), full.log.len(), "step {i}");
        assert_eq!(narrow.failure, full.failure, "step {i}");
        assert_eq!(
            narrow.integrator.proposed_step().to_bits(),
            full.integrator.proposed_step().to_bits(),
            "step {i}"
        );
        if narrow.failure.is_some() {
            break;
        }
    }
    assert!(narrow.log.len() >= 3, "the run went through events");
    (narrow_steps, rest_steps)
}

#[test]
fn skipping_zero_components_changes_no_bit() {
    for method in [Method::default(), TIGHT] {
        // Goswami's passive gait: 8 of 13 components all the way.
        let sim = goswami_sim(method);
        assert_eq!(sim.walker.active_len(&sim.z.mode, 0.0, &sim.z.x), IX_TH3);
        assert_eq!(same_bits(&sim, 0.02, 200, &|_| None), (200, 0));

        // Hip impulses on the stepladder: sticking (narrow) and sliding (all 13) phases.
        let schedule = [
            Vector2::new(1.7, 0.0),
            Vector2::new(2.0, 0.5),
            Vector2::new(2.5, 0.0),
        ];
        let push = |i: usize| (i % 10 == 0).then(|| schedule[(i / 10) % schedule.len()]);
        let sim = ladder_standing(method);
        let (narrow, rest) = same_bits(&sim, 0.05, 40, &push);
        assert!(narrow > 0 && narrow < 40, "{narrow}");
        assert!(rest > 0, "the frame came to rest between the pushes");

        // The decorator rocking it (θ3 moves: 12 or 13 components; never 8).
        let sim = ladder_rocked(method);
        same_bits(&sim, 0.05, 30, &|_| None);
    }
}
