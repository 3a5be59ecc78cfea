//! Issue 2's single-thread ratio, measured side by side: the compass task's control step (1024
//! envs in one `TaskBatch`, 1 thread, control_dt 0.02 s, DOPRI5 at the given rtol) against the
//! hand-written RK4 floor (`benches/rk4_floor.rs`) over 1024 env states, in interleaved rounds
//! so that both see the same machine load. Prints min and median ns per env-step of each and
//! their ratios.
//! `cargo run --release --example floor_ratio -- [rounds] [steps per round] [rtol]`
#[path = "../benches/rk4_floor.rs"]
mod rk4_floor;

use std::time::Instant;

use stepladder_env::batch::TaskBatch;
use stepladder_env::hybrid::integrator::Method;
use stepladder_env::task::{StepOut, TaskConfig, OBS_DIM};

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let rounds: usize = args.get(1).and_then(|s| s.parse().ok()).unwrap_or(15);
    let steps: usize = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(200);
    let rtol: f64 = args.get(3).and_then(|s| s.parse().ok()).unwrap_or(1e-6);
    let n = 1024;
    let cfg = TaskConfig {
        method: Method::Dopri5 {
            rtol,
            atol: 0.1 * rtol,
            h_max: 0.02,
        },
        control_dt: 0.02,
        reset_noise: 0.0,
        ..TaskConfig::goswami_compass()
    };
    let mut batch = TaskBatch::new(cfg, n, 0, Some(1)).expect("valid config");
    let actions = vec![0.0; n * cfg.act_dim()];
    let mut obs = vec![0.0f32; n * OBS_DIM];
    let mut out = vec![StepOut::default(); n];
    let floor = rk4_floor::Rk4Floor::goswami();
    let mut states = vec![rk4_floor::START; n];
    let per_env_step = |t: Instant| t.elapsed().as_secs_f64() * 1e9 / (steps * n) as f64;
    let (mut task_ns, mut floor_ns) = (Vec::new(), Vec::new());
    for _ in 0..rounds {
        let t = Instant::now();
        for _ in 0..steps {
            batch.step(&actions, &mut obs, &mut out);
            batch.reset_terminated(&out, &mut obs);
        }
        task_ns.push(per_env_step(t));
        let t = Instant::now();
        for _ in 0..steps {
            for x in states.iter_mut() {
                floor.control_step(x);
            }
        }
        std::hint::black_box(&states);
        floor_ns.push(per_env_step(t));
    }
    let stats = |v: &mut Vec<f64>| {
        v.sort_by(f64::total_cmp);
        (v[0], v[v.len() / 2])
    };
    let (task_min, task_med) = stats(&mut task_ns);
    let (floor_min, floor_med) = stats(&mut floor_ns);
    println!(
        "{rounds} interleaved rounds of {steps} control steps × {n} envs, 1 thread, rtol {rtol:e}"
    );
    println!();
    println!("| | min ns/env-step | median ns/env-step |");
    println!("|---|---|---|");
    println!("| compass task (TaskBatch, dopri5) | {task_min:.0} | {task_med:.0} |");
    println!("| hand-written RK4 floor (h = 0.01) | {floor_min:.0} | {floor_med:.0} |");
    println!(
        "| ratio | {:.2} | {:.2} |",
        task_min / floor_min,
        task_med / floor_med
    );
}
