//! Criterion benches of the batched simulator: env-steps/s of the RL task (impulse mode,
//! walking: the passive compass gait from its fixed point, control_dt = 0.02 s) for 1024
//! envs on 1 and 2 threads, and a hand-written fixed-step RK4 loop over the same equations
//! (single support, no events) as the cost floor the hybrid loop is compared against.
//!
//! The `throughput` group is the Rust-alone row of `benchmarks/` (`python -m benchmarks.run`
//! parses `target/criterion/throughput/*/new/estimates.json`): the three registered tasks at
//! their registered defaults (control_dt = 0.05 s, dopri5 defaults) for num_envs in
//! {1, 16, 256, 1024, 4096} and 1 or 2 threads. The harness passes short `--warm-up-time` and
//! `--measurement-time` on the command line; flat sampling keeps the 4096-env cases (tens of
//! ms per iteration) within that budget instead of criterion's linear ramp. The
//! `random_actions_1024` group puts the stepladder tasks (both decorator mounts; on leg B by
//! DOPRI5 and by DOP853) next to the compass task under random actions (issue 18).

mod rk4_floor;

use criterion::{criterion_group, criterion_main, Criterion, SamplingMode, Throughput};
use stepladder_env::batch::TaskBatch;
use stepladder_env::hybrid::integrator::Method;
use stepladder_env::model::dynamics::DecoratorMount;
use stepladder_env::model::params::Params;
use stepladder_env::model::walker::ModelOptions;
use stepladder_env::task::{Actuation, StepOut, TaskConfig, OBS_DIM};

const N: usize = 1024;
const DT: f64 = 0.02;

fn compass_config(method: Method) -> TaskConfig {
    TaskConfig {
        method,
        control_dt: DT,
        reset_noise: 0.0,
        ..TaskConfig::goswami_compass()
    }
}

fn bench_task(c: &mut Criterion) {
    let mut group = c.benchmark_group("task_step_1024");
    group.throughput(Throughput::Elements(N as u64));
    for (label, method) in [
        ("dopri5_rtol1e-8", Method::default()),
        (
            "dopri5_rtol1e-6",
            Method::Dopri5 {
                rtol: 1e-6,
                atol: 1e-7,
                h_max: 0.02,
            },
        ),
        ("rk4_h0.01", Method::Rk4 { h: 0.01 }),
    ] {
        for threads in [1usize, 2] {
            // A config the core rejects is reported and skipped, not a panic that loses the
            // rest of the run (rk4 h = 0.01 currently fails the fixed-point search of
            // Init::Goswami: "no passive compass gait found").
            let mut b = match TaskBatch::new(compass_config(method), N, 0, Some(threads)) {
                Ok(b) => b,
                Err(e) => {
                    eprintln!("task_step_1024/{label}/threads{threads}: skipped: {e:?}");
                    continue;
                }
            };
            let actions = vec![0.0; N * 2];
            let mut obs = vec![0.0f32; N * OBS_DIM];
            let mut out = vec![StepOut::default(); N];
            group.bench_function(format!("{label}/threads{threads}"), |bench| {
                bench.iter(|| {
                    b.step(&actions, &mut obs, &mut out);
                    // The passive gait is stable: a failed env (none in practice) is reset in
                    // place, as the vector envs do. (Until 2026-12-12 this bench also reset all
                    // 1024 envs every 100 steps, serially: time that was not env-steps.)
                    b.reset_terminated(&out, &mut obs);
                })
            });
        }
    }
    group.finish();
}

/// The registered tasks as `benchmarks/` drives them: CompassGait-v0 (zero action, walks),
/// StepladderImpulse-v0 and StepladderDecorator-v0 (small random actions, |a| <= 0.1).
fn throughput_scenarios() -> [(&'static str, TaskConfig, f64); 3] {
    let compass = TaskConfig::goswami_compass();
    let impulse = TaskConfig::default();
    let decorator = TaskConfig {
        params: Params::stepladder(),
        actuation: Actuation::Decorator,
        ..TaskConfig::default()
    };
    [
        ("compass_impulse", compass, 0.0),
        ("stepladder_impulse", impulse, 0.1),
        ("stepladder_decorator", decorator, 0.1),
    ]
}

/// Env-steps/s of `TaskBatch::step` with failed envs reset in place (as the vector envs do).
fn bench_throughput(c: &mut Criterion) {
    let mut group = c.benchmark_group("throughput");
    group.sampling_mode(SamplingMode::Flat);
    group.sample_size(10);
    for (label, cfg, amplitude) in throughput_scenarios() {
        for n in [1usize, 16, 256, 1024, 4096] {
            for threads in [1usize, 2] {
                group.throughput(Throughput::Elements(n as u64));
                let mut b = match TaskBatch::new(cfg, n, 0, Some(threads)) {
                    Ok(b) => b,
                    Err(e) => {
                        eprintln!("throughput/{label}/n{n}/threads{threads}: skipped: {e:?}");
                        continue;
                    }
                };
                let act_dim = cfg.act_dim();
                let mut actions = vec![0.0; n * act_dim];
                let mut obs = vec![0.0f32; n * OBS_DIM];
                let mut out = vec![StepOut::default(); n];
                // A fixed-seed LCG: the actions are reproducible and cost nothing next to a step.
                let mut lcg: u64 = 0x9E37_79B9_7F4A_7C15;
                b.reset(None, None, &mut obs);
                group.bench_function(format!("{label}/n{n}/threads{threads}"), |bench| {
                    bench.iter(|| {
                        if amplitude > 0.0 {
                            for a in actions.iter_mut() {
                                lcg = lcg
                                    .wrapping_mul(6_364_136_223_846_793_005)
                                    .wrapping_add(1_442_695_040_888_963_407);
                                let u = (lcg >> 11) as f64 / (1u64 << 53) as f64;
                                *a = amplitude * (2.0 * u - 1.0);
                            }
                        }
                        b.step(&actions, &mut obs, &mut out);
                        b.reset_terminated(&out, &mut obs);
                    })
                });
            }
        }
    }
    group.finish();
}

/// Issue 18's operating point: the registered tasks at their defaults (control_dt 0.05 s),
/// 1024 envs, uniform random actions over the whole action box and the resets they cause
/// (failed envs reset in place), the stepladder tasks next to the compass one:
/// `cargo bench --bench batch -- random_actions_1024`. The side-by-side ratios through
/// make_vec are `python -m benchmarks.ratios` (section 5 of `benchmarks.run`).
fn bench_random_actions(c: &mut Criterion) {
    let decorator = TaskConfig {
        params: Params::stepladder(),
        actuation: Actuation::Decorator,
        ..TaskConfig::default()
    };
    let leg_b = TaskConfig {
        model: ModelOptions {
            mount: DecoratorMount::LegB,
            ..ModelOptions::default()
        },
        ..decorator
    };
    let tasks = [
        ("compass", TaskConfig::goswami_compass()),
        ("impulse", TaskConfig::default()),
        ("decorator_hip", decorator),
        ("decorator_leg_b", leg_b),
        // StepladderDecorator-v2: -v1 by DOP853 at the same tolerances.
        (
            "decorator_leg_b_dop853",
            TaskConfig {
                method: Method::Dop853 {
                    rtol: 1e-8,
                    atol: 1e-9,
                    h_max: 0.02,
                },
                ..leg_b
            },
        ),
    ];
    let mut group = c.benchmark_group("random_actions_1024");
    group.sampling_mode(SamplingMode::Flat);
    group.sample_size(10);
    group.throughput(Throughput::Elements(N as u64));
    for threads in [1usize, 2] {
        for (label, cfg) in tasks {
            let mut b = TaskBatch::new(cfg, N, 0, Some(threads)).expect("registered config");
            let mut actions = vec![0.0; N * cfg.act_dim()];
            let mut obs = vec![0.0f32; N * OBS_DIM];
            let mut out = vec![StepOut::default(); N];
            let mut lcg: u64 = 0x9E37_79B9_7F4A_7C15;
            b.reset(None, None, &mut obs);
            group.bench_function(format!("{label}/threads{threads}"), |bench| {
                bench.iter(|| {
                    for a in actions.iter_mut() {
                        lcg = lcg
                            .wrapping_mul(6_364_136_223_846_793_005)
                            .wrapping_add(1_442_695_040_888_963_407);
                        *a = 2.0 * ((lcg >> 11) as f64 / (1u64 << 53) as f64) - 1.0;
                    }
                    b.step(&actions, &mut obs, &mut out);
                    b.reset_terminated(&out, &mut obs);
                })
            });
        }
    }
    group.finish();
}

/// Hand-written RK4 over the same single-support equations, no events, no bookkeeping.
fn bench_rk4_floor(c: &mut Criterion) {
    let floor = rk4_floor::Rk4Floor::goswami();
    let mut group = c.benchmark_group("rk4_floor_1env");
    group.throughput(Throughput::Elements(1));
    group.bench_function("rk4_h0.01_control_step", |bench| {
        let mut x = rk4_floor::START;
        bench.iter(|| {
            floor.control_step(&mut x);
            std::hint::black_box(&x);
        })
    });
    group.finish();
}

/// 1024 sine–cosine pairs of walker-sized angles: libm against `model::trig::sin_cos`.
fn bench_sin_cos(c: &mut Criterion) {
    let xs: Vec<f64> = (0..1024)
        .map(|i| -1.5 + 3.0 * f64::from(i) / 1024.0)
        .collect();
    let mut group = c.benchmark_group("sin_cos_1024");
    group.throughput(Throughput::Elements(xs.len() as u64));
    group.bench_function("libm", |bench| {
        bench.iter(|| {
            let mut acc = 0.0;
            for &x in std::hint::black_box(&xs) {
                let (s, c) = x.sin_cos();
                acc += s * c;
            }
            acc
        })
    });
    group.bench_function("model_trig", |bench| {
        bench.iter(|| {
            let mut acc = 0.0;
            for &x in std::hint::black_box(&xs) {
                let (s, c) = stepladder_env::model::trig::sin_cos(x);
                acc += s * c;
            }
            acc
        })
    });
    group.finish();
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(20).measurement_time(std::time::Duration::from_secs(3)).warm_up_time(std::time::Duration::from_secs(1));
    targets = bench_task, bench_rk4_floor, bench_sin_cos, bench_throughput, bench_random_actions
}
criterion_main!(benches);
