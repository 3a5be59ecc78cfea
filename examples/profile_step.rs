//! Steps the benchmark's compass task (1024 envs, control_dt 0.02 s, 1 thread) a fixed number
//! of times: a stable workload for `perf stat` / `perf record` while tuning the hot loop.
//! `cargo run --release --example profile_step -- [steps] [task] [threads] [rtol] [envs]`
//! (rtol `dop853:1e-8`: DOP853 at that tolerance instead of DOPRI5; `1e-8:0.01`: h_max 0.01 s),
//! task: compass | impulse | decorator | decorator_legb | training, or one of the registered
//! ids' configs under uniform random actions over the whole action box (issue 18's operating
//! point, resets included): compass_random | impulse_random | decorator_legb_random;
//! envs default 1024.
use stepladder_env::batch::TaskBatch;
use stepladder_env::hybrid::integrator::Method;
use stepladder_env::model::dynamics::DecoratorMount;
use stepladder_env::model::params::Params;
use stepladder_env::model::walker::ModelOptions;
use stepladder_env::rng::Rng;
use stepladder_env::task::{Actuation, StepOut, TaskConfig, OBS_DIM};

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let steps: usize = args.get(1).and_then(|s| s.parse().ok()).unwrap_or(1000);
    let task = args.get(2).map_or("compass", |s| s.as_str());
    let threads: usize = args.get(3).and_then(|s| s.parse().ok()).unwrap_or(1);
    // rtol, or `dop853:<rtol>` for DOP853 instead of DOPRI5.
    let tol_arg = args.get(4).map_or("1e-8", |s| s.as_str());
    let (dop853, tol_arg) = match tol_arg.strip_prefix("dop853:") {
        Some(r) => (true, r),
        None => (false, tol_arg),
    };
    // `<rtol>:<h_max>` sets h_max too (default 0.02 s).
    let (tol_arg, h_max) = match tol_arg.split_once(':') {
        Some((r, h)) => (r, h.parse().unwrap_or(0.02)),
        None => (tol_arg, 0.02),
    };
    let rtol: f64 = tol_arg.parse().unwrap_or(1e-8);
    let legb = TaskConfig {
        params: Params::stepladder(),
        actuation: Actuation::Decorator,
        model: ModelOptions {
            mount: DecoratorMount::LegB,
            ..ModelOptions::default()
        },
        ..TaskConfig::default()
    };
    let (cfg, amplitude) = match task {
        "impulse" => (TaskConfig::default(), 0.1),
        "compass_random" => (TaskConfig::goswami_compass(), 1.0),
        "impulse_random" => (TaskConfig::default(), 1.0),
        "decorator_legb_random" => (legb, 1.0),
        // The default training config's env options (`training/configs/default.toml`, copied)
        // under uniform random actions in ±0.6 (PPO's first policy has std e^-0.5 ≈ 0.6).
        "training" => (
            TaskConfig {
                stance_half_angle: 0.8,
                control_dt: 0.1,
                impulse_max: 2.0,
                reset_noise: 0.01,
                ..TaskConfig::default()
            },
            0.6,
        ),
        "decorator" => (
            TaskConfig {
                params: Params::stepladder(),
                actuation: Actuation::Decorator,
                ..TaskConfig::default()
            },
            0.1,
        ),
        // The decorator task with its drive reacting on leg B (StepladderDecorator-v1).
        "decorator_legb" => (legb, 0.1),
        _ => (
            TaskConfig {
                control_dt: 0.02,
                reset_noise: 0.0,
                ..TaskConfig::goswami_compass()
            },
            0.0,
        ),
    };
    let cfg = TaskConfig {
        method: if dop853 {
            Method::Dop853 {
                rtol,
                atol: 0.1 * rtol,
                h_max,
            }
        } else {
            Method::Dopri5 {
                rtol,
                atol: 0.1 * rtol,
                h_max,
            }
        },
        ..cfg
    };
    let n: usize = args.get(5).and_then(|s| s.parse().ok()).unwrap_or(1024);
    let mut b = TaskBatch::new(cfg, n, 0, Some(threads)).expect("valid config");
    let act_dim = cfg.act_dim();
    let mut actions = vec![0.0; n * act_dim];
    let mut obs = vec![0.0f32; n * OBS_DIM];
    let mut out = vec![StepOut::default(); n];
    let mut rng = Rng::new(0x9E37_79B9_7F4A_7C15);
    // Sixth argument `events`: also count the events by kind and the contact states the steps
    // end in (outside the timed work's meaning: the timing then includes the counting).
    let tally = args.get(6).is_some_and(|s| s == "events");
    let mut kinds = std::collections::BTreeMap::<String, u64>::new();
    let t0 = std::time::Instant::now();
    let mut events = 0u64;
    for _ in 0..steps {
        for a in actions.iter_mut() {
            *a = amplitude * rng.symmetric();
        }
        b.step(&actions, &mut obs, &mut out);
        events += out.iter().map(|o| u64::from(o.n_events)).sum::<u64>();
        if tally {
            for e in &b.envs {
                for ev in &e.sim.events {
                    *kinds
                        .entry(format!("event {}", ev.kind.name()))
                        .or_default() += 1;
                }
                let feet = e.sim.z.mode.feet;
                *kinds.entry(format!("ends in {:?}", feet)).or_default() += 1;
            }
        }
        b.reset_terminated(&out, &mut obs);
    }
    let dt = t0.elapsed().as_secs_f64();
    let evals: u64 = b.envs.iter().map(|e| e.sim.integrator.evaluations).sum();
    // A digest of the final states: an optimization meant to be bit-identical keeps it.
    let digest = b.envs.iter().fold(0u64, |h, e| {
        e.sim.z.x.iter().fold(h, |h, v| {
            (h ^ v.to_bits()).wrapping_mul(0x0000_0100_0000_01B3)
        })
    });
    println!(
        "{task}: {:.3} us per env-step, {:.3} events and {:.2} flow evaluations per env-step, \
         state digest {digest:016x}",
        dt * 1e6 / (steps * n) as f64,
        events as f64 / (steps * n) as f64,
        evals as f64 / (steps * n) as f64
    );
    for (k, c) in &kinds {
        println!("  {k}: {:.4} per env-step", *c as f64 / (steps * n) as f64);
    }
}
