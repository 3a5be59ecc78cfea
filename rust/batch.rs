//! N independent environments stepped in parallel with rayon into flat buffers.
//!
//! Each env owns its state and RNG; work is split by env, never across one, so results are
//! bit-identical for any thread count. No allocation in the hot loop: buffers are owned by
//! the caller and each env's event list keeps its capacity.

use nalgebra::{Vector2, Vector4};
use rayon::prelude::*;

use crate::model::walker::EventKind;
use crate::sim::WalkerSim;
use crate::task::{ConfigError, StepOut, TaskConfig, TaskEnv, OBS_DIM};

/// Run on the caller's thread: with one thread, or one chunk, waking the pool buys nothing
/// and costs (measured: 3 % of a 1024-env step on 1 thread; at N = 1 on 2 threads 18.6 µs per
/// step against 2.1 µs on the caller's). The work per env is the same either way.
fn sequential(pool: &rayon::ThreadPool, num_envs: usize) -> bool {
    pool.current_num_threads() == 1 || num_envs <= CHUNK
}

/// One chunk of a batch step: envs, their actions, observations and step outputs.
type Chunk<'a> = (
    ((&'a mut [TaskEnv], &'a [f64]), &'a mut [f32]),
    &'a mut [StepOut],
);

/// A rayon pool with an explicit thread count (None: one per core).
pub fn thread_pool(num_threads: Option<usize>) -> rayon::ThreadPool {
    let mut b = rayon::ThreadPoolBuilder::new();
    if let Some(n) = num_threads {
        b = b.num_threads(n.max(1));
    }
    b.build().expect("rayon thread pool")
}

/// Envs per rayon task: small enough to balance 2 cores, large enough to amortize scheduling.
const CHUNK: usize = 16;

/// Task-independent batch of simulated walkers (the Python `Simulator`).
pub struct SimBatch {
    pub sims: Vec<WalkerSim>,
    pool: rayon::ThreadPool,
}

impl SimBatch {
    pub fn new(sims: Vec<WalkerSim>, num_threads: Option<usize>) -> Self {
        Self {
            sims,
            pool: thread_pool(num_threads),
        }
    }

    /// Advances every env by `duration` seconds (events of the call replace the previous).
    pub fn advance(&mut self, duration: f64) {
        self.advance_until(duration, None);
    }

    /// Advances every env by at most `duration` seconds; with `until`, each env stops right
    /// after its first event of that kind (e.g. decide at each touchdown).
    pub fn advance_until(&mut self, duration: f64, until: Option<EventKind>) {
        let sims = &mut self.sims;
        let chunk = |chunk: &mut [WalkerSim]| {
            for s in chunk {
                s.clear_events();
                match until {
                    None => s.advance(duration),
                    Some(kind) => s.advance_until(duration, |e| e.kind == kind),
                };
            }
        };
        if sequential(&self.pool, sims.len()) {
            sims.chunks_mut(CHUNK).for_each(chunk);
        } else {
            self.pool
                .install(|| sims.par_chunks_mut(CHUNK).for_each(chunk));
        }
    }

    /// Applies a hip impulse per env (events of the call replace the previous).
    pub fn apply_hip_impulse(&mut self, impulses: &[[f64; 2]]) {
        for (s, p) in self.sims.iter_mut().zip(impulses) {
            s.clear_events();
            s.apply_hip_impulse(Vector2::new(p[0], p[1]));
        }
    }
}

/// The RL task for N envs.
pub struct TaskBatch {
    pub cfg: TaskConfig,
    pub envs: Vec<TaskEnv>,
    compass_start: Option<Vector4<f64>>,
    pool: rayon::ThreadPool,
}

impl TaskBatch {
    /// Env i is seeded with seed + i.
    pub fn new(
        cfg: TaskConfig,
        num_envs: usize,
        seed: u64,
        num_threads: Option<usize>,
    ) -> Result<Self, ConfigError> {
        cfg.validate()?;
        if num_envs == 0 {
            return Err(ConfigError {
                field: "num_envs",
                message: "must be >= 1".into(),
            });
        }
        let compass_start = match cfg.init {
            crate::task::Init::Goswami => Some(cfg.compass_start().ok_or_else(|| ConfigError {
                field: "init",
                message: "no passive compass gait found for these parameters".into(),
            })?),
            crate::task::Init::Stand => None,
        };
        let envs = (0..num_envs)
            .map(|i| TaskEnv::new(&cfg, seed.wrapping_add(i as u64)))
            .collect();
        let mut b = Self {
            cfg,
            envs,
            compass_start,
            pool: thread_pool(num_threads),
        };
        let mut obs = vec![0.0f32; num_envs * OBS_DIM];
        b.reset(None, None, &mut obs);
        Ok(b)
    }

    pub fn num_envs(&self) -> usize {
        self.envs.len()
    }

    /// Resets the masked envs (all if `mask` is None), reseeding those given a seed; writes
    /// every env's observation.
    pub fn reset(&mut self, seeds: Option<&[u64]>, mask: Option<&[bool]>, obs: &mut [f32]) {
        let (cfg, start) = (&self.cfg, self.compass_start);
        for (i, env) in self.envs.iter_mut().enumerate() {
            if mask.is_none_or(|m| m[i]) {
                env.reset(cfg, start, seeds.map(|s| s[i]));
            }
            env.observe(&mut obs[i * OBS_DIM..(i + 1) * OBS_DIM]);
        }
    }

    /// Resets, in place, the envs whose step in `out` ended their episode (as the vector envs
    /// do) and writes every env's observation; returns whether any was reset.
    pub fn reset_terminated(&mut self, out: &[StepOut], obs: &mut [f32]) -> bool {
        if !out.iter().any(|o| o.terminated) {
            return false;
        }
        let mask: Vec<bool> = out.iter().map(|o| o.terminated).collect();
        self.reset(None, Some(&mask), obs);
        true
    }

    /// One control step of every env: actions (N × act_dim, row-major) in, observations
    /// (N × OBS_DIM) and per-env step outputs out.
    pub fn step(&mut self, actions: &[f64], obs: &mut [f32], out: &mut [StepOut]) {
        let act_dim = self.cfg.act_dim();
        let cfg = &self.cfg;
        let envs = &mut self.envs;
        let chunk = |(((envs, acts), obs), outs): Chunk<'_>| {
            for (k, env) in envs.iter_mut().enumerate() {
                let act = &acts[k * act_dim..(k + 1) * act_dim];
                outs[k] = env.step_observe(cfg, act, &mut obs[k * OBS_DIM..(k + 1) * OBS_DIM]);
            }
        };
        if sequential(&self.pool, envs.len()) {
            envs.chunks_mut(CHUNK)
                .zip(actions.chunks(CHUNK * act_dim))
                .zip(obs.chunks_mut(CHUNK * OBS_DIM))
                .zip(out.chunks_mut(CHUNK))
                .for_each(chunk);
        } else {
            self.pool.install(|| {
                envs.par_chunks_mut(CHUNK)
                    .zip(actions.par_chunks(CHUNK * act_dim))
                    .zip(obs.par_chunks_mut(CHUNK * OBS_DIM))
                    .zip(out.par_chunks_mut(CHUNK))
                    .for_each(chunk)
            });
        }
    }
}
