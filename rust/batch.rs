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

/// How a batch step is split over the pool, from the measured cost per env of the previous
/// steps. Envs cost from ~0.5 µs (compass walking) to ~15 µs (stepladder sliding) per control
/// step, so a fixed split either wakes the pool for too little work (at N = 1 on 2 threads
/// 18.6 µs per step against 2.1 µs on the caller's, measured) or leaves a core idle (16
/// stepladder envs, ~200 µs, in one chunk). The split never changes a result: work is divided
/// by env, never across one.
#[derive(Clone, Copy, Debug)]
struct Schedule {
    /// Estimated single-thread cost of one env's step [ns] (running mean of the last steps).
    ns_per_env: f64,
}

/// Below this much work per step [ns] the caller's thread runs it alone: the pool's wake-up
/// costs ~16 µs, and the envs' costs are uneven (one sliding env can cost 30 µs, one at rest
/// 1 µs), so halving less than this gains little.
const PARALLEL_MIN_NS: f64 = 100_000.0;

/// Work per rayon task [ns]: small enough to balance 2 cores, large enough to amortize
/// scheduling; at most [`CHUNK`] envs.
const TASK_NS: f64 = 16_000.0;

impl Schedule {
    fn new() -> Self {
        // Until measured: a compass env's cost (16-env chunks from N > 50).
        Self { ns_per_env: 1000.0 }
    }

    /// Envs per task, `None`: run on the caller's thread.
    fn chunk(&self, pool: &rayon::ThreadPool, num_envs: usize) -> Option<usize> {
        let threads = pool.current_num_threads();
        if threads == 1 || self.ns_per_env * num_envs as f64 <= PARALLEL_MIN_NS {
            return None;
        }
        let by_cost = (TASK_NS / self.ns_per_env).clamp(1.0, CHUNK as f64) as usize;
        // At least two tasks per thread, so that work stealing can even out the envs' costs.
        Some(by_cost.min(num_envs.div_ceil(2 * threads)).max(1))
    }

    /// Records a step of `num_envs` envs that took `elapsed` on `threads` threads.
    fn record(&mut self, elapsed: std::time::Duration, num_envs: usize, threads: usize) {
        let v = elapsed.as_nanos() as f64 * threads as f64 / num_envs.max(1) as f64;
        self.ns_per_env = 0.5 * (self.ns_per_env + v);
    }

    /// Runs `work` sequentially or on the pool with the chunk size chosen, and records it.
    fn run(
        &mut self,
        pool: &rayon::ThreadPool,
        num_envs: usize,
        work: impl FnOnce(Option<usize>) + Send,
    ) {
        let chunk = self.chunk(pool, num_envs);
        let t0 = std::time::Instant::now();
        match chunk {
            None => work(None),
            Some(_) => pool.install(|| work(chunk)),
        }
        let threads = if chunk.is_some() {
            pool.current_num_threads()
        } else {
            1
        };
        self.record(t0.elapsed(), num_envs, threads);
    }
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

/// Most envs per rayon task, and the sequential loop's block.
const CHUNK: usize = 16;

/// Task-independent batch of simulated walkers (the Python `Simulator`).
pub struct SimBatch {
    pub sims: Vec<WalkerSim>,
    pool: rayon::ThreadPool,
    schedule: Schedule,
}

impl SimBatch {
    pub fn new(sims: Vec<WalkerSim>, num_threads: Option<usize>) -> Self {
        Self {
            sims,
            pool: thread_pool(num_threads),
            schedule: Schedule::new(),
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
        let n = sims.len();
        self.schedule.run(&self.pool, n, |split| match split {
            None => sims.chunks_mut(CHUNK).for_each(chunk),
            Some(c) => sims.par_chunks_mut(c).for_each(chunk),
        });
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
    schedule: Schedule,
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
            schedule: Schedule::new(),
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
        let n = envs.len();
        self.schedule.run(&self.pool, n, |split| match split {
            None => envs
                .chunks_mut(CHUNK)
                .zip(actions.chunks(CHUNK * act_dim))
                .zip(obs.chunks_mut(CHUNK * OBS_DIM))
                .zip(out.chunks_mut(CHUNK))
                .for_each(chunk),
            Some(c) => envs
                .par_chunks_mut(c)
                .zip(actions.par_chunks(c * act_dim))
                .zip(obs.par_chunks_mut(c * OBS_DIM))
                .zip(out.par_chunks_mut(c))
                .for_each(chunk),
        });
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::params::Params;
    use crate::model::walker::{Gait, ModelOptions};
    use crate::task::Init;

    #[test]
    fn schedule_splits_by_measured_cost() {
        let two = thread_pool(Some(2));
        let one = thread_pool(Some(1));
        let at = |ns| Schedule { ns_per_env: ns };
        // Compass-cheap envs: 16 stay on the caller's thread, 1024 go in 16-env tasks.
        assert_eq!(at(600.0).chunk(&two, 16), None);
        assert_eq!(at(600.0).chunk(&two, 1024), Some(CHUNK));
        // Stepladder-expensive envs: 16 are split, one env per task; one env never is.
        assert_eq!(at(14_000.0).chunk(&two, 16), Some(1));
        assert_eq!(at(14_000.0).chunk(&two, 1), None);
        assert_eq!(at(4_000.0).chunk(&two, 64), Some(4));
        // At least two tasks per thread.
        assert_eq!(at(2_000.0).chunk(&two, 60), Some(8));
        assert_eq!(at(1e6).chunk(&one, 1024), None);
        let mut s = at(1000.0);
        s.record(std::time::Duration::from_micros(100), 10, 2);
        assert_eq!(s.ns_per_env, 0.5 * (1000.0 + 20_000.0));
    }

    /// The split is the schedule's only output: forcing every env into its own task or all
    /// onto the caller's thread gives the same bits.
    #[test]
    fn any_split_gives_the_same_bits() {
        let cfg = TaskConfig {
            params: Params::goswami(),
            model: ModelOptions {
                gait: Gait::Compass,
                ..ModelOptions::default()
            },
            init: Init::Goswami,
            control_dt: 0.05,
            ..TaskConfig::default()
        };
        let n = 40;
        let run = |ns_per_env: f64| {
            let mut b = TaskBatch::new(cfg, n, 3, Some(2)).unwrap();
            let mut obs = vec![0.0f32; n * OBS_DIM];
            let mut out = vec![StepOut::default(); n];
            let actions: Vec<f64> = (0..n * cfg.act_dim())
                .map(|i| 0.3 * ((i * 7919) % 13) as f64 / 13.0 - 0.15)
                .collect();
            let mut trace = Vec::new();
            for _ in 0..60 {
                b.schedule.ns_per_env = ns_per_env;
                b.step(&actions, &mut obs, &mut out);
                trace.extend(obs.iter().map(|v| u64::from(v.to_bits())));
                trace.extend(out.iter().map(|o| o.reward.to_bits()));
                b.reset_terminated(&out, &mut obs);
            }
            (b.schedule.chunk(&b.pool, n), trace)
        };
        let (split_all, all) = run(1e9);
        let (split_none, none) = run(1.0);
        assert_eq!(split_none, None);
        assert!(split_all.is_some());
        assert!(all == none);
    }
}
