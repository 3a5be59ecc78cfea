//! Determinism of the batch (STYLE.md §6): bit-identical observations and step outputs for 1
//! and 2 threads, and a batch of N envs equal to N single-env batches run one after another.

use stepladder_env::batch::TaskBatch;
use stepladder_env::model::params::Params;
use stepladder_env::rng::Rng;
use stepladder_env::task::{Actuation, StepOut, TaskConfig, OBS_DIM};

/// 96 envs: above `workers`' smallest parallel batch (64), so two threads really split the
/// stepladder tasks' work (the compass task's ~50 µs per step stays on the caller).
const N: usize = 96;
const STEPS: usize = 200;
const SEED: u64 = 7;

/// Every number a step produces, as bits (NaN-safe, −0.0 ≠ 0.0).
fn bits(out: &StepOut) -> Vec<u64> {
    vec![
        out.reward.to_bits(),
        u64::from(out.terminated),
        out.progress.to_bits(),
        out.energy_step.to_bits(),
        out.reward_progress.to_bits(),
        out.reward_energy.to_bits(),
        out.reward_fall.to_bits(),
        out.reward_alive.to_bits(),
        out.distance.to_bits(),
        out.x_position.to_bits(),
        out.energy.to_bits(),
        out.cost_of_transport.to_bits(),
        u64::from(out.failure),
        u64::from(out.n_events),
    ]
}

/// Runs `STEPS` control steps of random actions (one action stream per env, drawn from its
/// own generator so that the streams do not depend on how envs are grouped); terminated envs
/// are reset in place, as an autoreset wrapper would. Returns per step and env the
/// observation bits and the step-output bits.
fn rollout(
    cfg: &TaskConfig,
    first_env: usize,
    num_envs: usize,
    threads: usize,
) -> Vec<Vec<(Vec<u32>, Vec<u64>)>> {
    let seed = SEED + first_env as u64;
    let mut batch = TaskBatch::new(*cfg, num_envs, seed, Some(threads)).unwrap();
    let act_dim = cfg.act_dim();
    let mut action_rngs: Vec<Rng> = (0..num_envs)
        .map(|i| Rng::new(1000 + (first_env + i) as u64))
        .collect();
    let mut obs = vec![0.0f32; num_envs * OBS_DIM];
    let mut out = vec![StepOut::default(); num_envs];
    let mut actions = vec![0.0; num_envs * act_dim];
    let mut trace = Vec::with_capacity(STEPS);
    for _ in 0..STEPS {
        for (i, rng) in action_rngs.iter_mut().enumerate() {
            for a in &mut actions[i * act_dim..(i + 1) * act_dim] {
                *a = rng.symmetric();
            }
        }
        batch.step(&actions, &mut obs, &mut out);
        let step = (0..num_envs)
            .map(|i| {
                let o = obs[i * OBS_DIM..(i + 1) * OBS_DIM]
                    .iter()
                    .map(|v| v.to_bits())
                    .collect();
                (o, bits(&out[i]))
            })
            .collect();
        trace.push(step);
        let done: Vec<bool> = out.iter().map(|o| o.terminated).collect();
        if done.iter().any(|&d| d) {
            batch.reset(None, Some(&done), &mut obs);
        }
    }
    trace
}

fn configs() -> Vec<(&'static str, TaskConfig)> {
    vec![
        (
            "impulse",
            TaskConfig {
                // Gentler than the default 3 N s, so that episodes last and walk.
                impulse_max: 0.8,
                ..TaskConfig::default()
            },
        ),
        (
            "decorator",
            TaskConfig {
                params: Params::stepladder(),
                actuation: Actuation::Decorator,
                ..TaskConfig::default()
            },
        ),
    ]
}

#[test]
fn one_and_two_threads_give_identical_bits() {
    for (name, cfg) in configs() {
        let one = rollout(&cfg, 0, N, 1);
        let two = rollout(&cfg, 0, N, 2);
        let terminations: usize = one.iter().flatten().filter(|(_, b)| b[1] == 1).count();
        let events: u64 = one.iter().flatten().map(|(_, b)| b[13]).sum();
        println!("{name}: {N} envs x {STEPS} steps, {terminations} terminations, {events} events");
        assert!(
            events > 0,
            "{name}: the rollout must exercise the event machinery"
        );
        for (s, (a, b)) in one.iter().zip(&two).enumerate() {
            assert!(a == b, "{name}: 1 vs 2 threads differ at step {s}");
        }
    }
}

#[test]
fn a_batch_is_the_concatenation_of_single_runs() {
    for (name, cfg) in configs() {
        let batch = rollout(&cfg, 0, N, 2);
        // Env i of the batch is seeded with SEED + i: a batch of one seeded so is the same env.
        for i in 0..N {
            let single = rollout(&cfg, i, 1, 1);
            for (s, (one, all)) in single.iter().zip(&batch).enumerate() {
                assert!(
                    one[0] == all[i],
                    "{name}: env {i} differs from its single run at step {s}"
                );
            }
        }
    }
}
