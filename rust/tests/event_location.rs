//! Event location (MODEL.md §4): the touchdown time converges at the integrator's order, and
//! an event that falls exactly on a control-step boundary is handled once.

mod common;

use common::*;
use stepladder_env::hybrid::integrator::Method;
use stepladder_env::model::contact::Contact;
use stepladder_env::model::walker::EventKind;
use stepladder_env::sim::WalkerSim;

fn touchdowns(sim: &WalkerSim) -> Vec<f64> {
    sim.events
        .iter()
        .filter(|e| e.kind == EventKind::Touchdown)
        .map(|e| e.t)
        .collect()
}

/// The first touchdown time, integrating in one call (RK4 keeps its uniform grid).
fn first_touchdown(method: Method) -> f64 {
    let mut sim = goswami_sim(method);
    sim.advance(1.0);
    touchdowns(&sim)[0]
}

#[test]
fn touchdown_time_converges_at_the_integrators_order() {
    let reference = first_touchdown(TIGHT);
    let steps = [0.04, 0.02, 0.01, 0.005];
    let errors: Vec<f64> = steps
        .iter()
        .map(|&h| (first_touchdown(Method::Rk4 { h }) - reference).abs())
        .collect();
    println!("reference touchdown at {reference:.12} s");
    for (i, (h, e)) in steps.iter().zip(&errors).enumerate() {
        if i == 0 {
            println!("RK4 h = {h}: |Δt| = {e:.3e} s");
        } else {
            let ratio = errors[i - 1] / e;
            println!(
                "RK4 h = {h}: |Δt| = {e:.3e} s, ratio {ratio:.2}, observed order {:.2}",
                ratio.log2()
            );
            // RK4 (global error h⁴) located on its cubic Hermite interpolant (h⁴): p ≥ 3.
            assert!(ratio > 8.0, "h = {h}: ratio {ratio}");
        }
    }
    // Still far above the root finder's tolerance (1e-11 s), so the ratios measure the flow.
    assert!(errors[3] > 1e-10);
    // The default DOPRI5 meets the 1e-7 s event-time target of the issue.
    let default = (first_touchdown(Method::default()) - reference).abs();
    println!("DOPRI5 default tolerances: |Δt| = {default:.3e} s");
    assert!(default < 1e-7);
}

#[test]
fn an_event_on_a_control_step_boundary_is_handled_once() {
    let t_td = first_touchdown(Method::default());
    // The rest of the window holds no second touchdown (the next step takes ~0.73 s).
    let window = 0.3;
    let mut uninterrupted = goswami_sim(Method::default());
    uninterrupted.advance(t_td + window);
    assert_eq!(touchdowns(&uninterrupted).len(), 1);
    for offset in [0.0, 1e-12, -1e-12, 1e-10, -1e-10, 1e-9, -1e-9] {
        let boundary = t_td + offset;
        // One call ending exactly at (or a hair around) the touchdown, then the next.
        let mut sim = goswami_sim(Method::default());
        sim.advance(boundary);
        let in_first = touchdowns(&sim).len();
        if in_first == 1 {
            // The jump left the state strictly on the safe side of every guard.
            assert!(
                sim.guard_values().iter().all(|&g| g > 0.0),
                "offset {offset:e}: guards {:?}",
                sim.guard_values()
            );
        }
        sim.advance(t_td + window - sim.z.t);
        let all = touchdowns(&sim);
        println!(
            "boundary at t_td {offset:+.0e}: touchdown in the first call: {}, total {}, \
             at {:.12} s",
            in_first == 1,
            all.len(),
            all[0]
        );
        assert_eq!(all.len(), 1, "offset {offset:e}: {all:?}");
        assert!((all[0] - t_td).abs() < 1e-9, "offset {offset:e}");
        assert!(sim.status.is_none());
        assert_eq!(sim.z.mode.feet, [Contact::Off, Contact::Stick]);
        // And the trajectory continues as if the boundary were not there.
        let d = (sim.q() - uninterrupted.q()).norm() + (sim.qd() - uninterrupted.qd()).norm();
        assert!(d < 1e-7, "offset {offset:e}: {d:e}");
    }
    // The same with the boundary reached in many control steps that sum to t_td exactly.
    let n = 16;
    let dt = t_td / n as f64;
    let mut sim = goswami_sim(Method::default());
    for _ in 0..n - 1 {
        sim.advance(dt);
    }
    sim.advance(t_td - sim.z.t);
    sim.advance(window);
    assert_eq!(touchdowns(&sim).len(), 1);
}

/// Touchdowns per episode (until the first termination) and steps survived, for 2000 envs of
/// the leg-B decorator task under uniform random targets over the whole action box.
fn decorator_touchdowns(method: Method) -> Vec<(usize, usize)> {
    use stepladder_env::batch::TaskBatch;
    use stepladder_env::rng::Rng;
    use stepladder_env::task::{StepOut, OBS_DIM};
    let cfg = legb_decorator_task(method);
    let n = 2000;
    let mut b = TaskBatch::new(cfg, n, 3, Some(2)).unwrap();
    let mut actions = vec![0.0; n];
    let mut obs = vec![0.0f32; n * OBS_DIM];
    let mut out = vec![StepOut::default(); n];
    let mut rng = Rng::new(5);
    let mut tally = vec![(0usize, 0usize); n];
    let mut ended = vec![false; n];
    for _ in 0..40 {
        for a in actions.iter_mut() {
            *a = rng.symmetric();
        }
        b.step(&actions, &mut obs, &mut out);
        for i in 0..n {
            if ended[i] {
                continue;
            }
            tally[i].0 += b.envs[i]
                .sim
                .events
                .iter()
                .filter(|e| e.kind == EventKind::Touchdown)
                .count();
            tally[i].1 += 1;
            ended[i] = out[i].terminated;
        }
    }
    tally
}

/// DOP853's steps are about twice DOPRI5's on the decorator task (8 ms), long enough for a
/// guard to dip below 0 and come back inside one step, both ends positive: a swing foot's
/// re-touchdown 2.6 ms after an impact, a sliding foot's normal force that goes negative
/// (flight) for 3 ms. The loop checks every guard at each DOP853 step's midpoint too: every
/// episode then has the touchdowns of the rtol 1e-12 reference and lasts as long.
#[test]
fn dop853_sees_every_touchdown_of_the_reference() {
    let reference = decorator_touchdowns(TIGHT);
    let dop853 = decorator_touchdowns(Method::Dop853 {
        rtol: 1e-8,
        atol: 1e-9,
        h_max: 0.02,
    });
    let touchdowns: usize = reference.iter().map(|t| t.0).sum();
    let differ: Vec<usize> = (0..reference.len())
        .filter(|&i| reference[i] != dop853[i])
        .collect();
    println!(
        "{touchdowns} touchdowns in {} episodes; episodes that differ: {differ:?}",
        reference.len()
    );
    assert!(touchdowns >= 30, "{touchdowns}");
    assert!(
        differ.is_empty(),
        "{:?}",
        differ
            .iter()
            .map(|&i| (reference[i], dop853[i]))
            .collect::<Vec<_>>()
    );
}
