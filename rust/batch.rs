//! N independent environments stepped in parallel with rayon into flat buffers.
//!
//! Each env owns its state and RNG; work is split by env, never across one, so results are
//! bit-identical for any thread count. No allocation in the hot loop: buffers are owned by
//! the caller and each env's event list keeps its capacity.

use std::ops::Range;

use nalgebra::{Vector2, Vector4};

use crate::model::walker::EventKind;
use crate::sim::WalkerSim;
use crate::task::{ConfigError, StepOut, TaskConfig, TaskEnv};
use crate::workers::{Shared, Workers};

/// Task-independent batch of simulated walkers (the Python `Simulator`).
pub struct SimBatch {
    pub sims: Vec<WalkerSim>,
    workers: Workers,
}

impl SimBatch {
    pub fn new(sims: Vec<WalkerSim>, num_threads: Option<usize>) -> Self {
        Self {
            sims,
            workers: Workers::new(num_threads),
        }
    }

    /// Advances every env by `duration` seconds (events of the call replace the previous).
    pub fn advance(&mut self, duration: f64) {
        self.advance_until(duration, None);
    }

    /// Advances every env by at most `duration` seconds; with `until`, each env stops right
    /// after its first event of that kind (e.g. decide at each touchdown).
    pub fn advance_until(&mut self, duration: f64, until: Option<EventKind>) {
        let n = self.sims.len();
        let sims = Shared::new(&mut self.sims);
        self.workers.for_each_chunk(n, |r| {
            // SAFETY: `for_each_chunk` hands out disjoint ranges, each once.
            for s in unsafe { sims.range(r) } {
                s.clear_events();
                match until {
                    None => s.advance(duration),
                    Some(kind) => s.advance_until(duration, |e| e.kind == kind),
                };
            }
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
    workers: Workers,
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
            workers: Workers::new(num_threads),
        };
        let mut obs = vec![0.0f32; num_envs * b.cfg.obs_dim()];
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
        let od = cfg.obs_dim();
        for (i, env) in self.envs.iter_mut().enumerate() {
            if mask.is_none_or(|m| m[i]) {
                env.reset(cfg, start, seeds.map(|s| s[i]));
            }
            env.observe(&mut obs[i * od..(i + 1) * od]);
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
    /// (N × obs_dim) and per-env step outputs out.
    pub fn step(&mut self, actions: &[f64], obs: &mut [f32], out: &mut [StepOut]) {
        self.step_then(actions, None, obs, out, |_, _| {});
    }

    /// [`TaskBatch::step`], except that the envs flagged in `reset` are reset instead (their
    /// actions ignored; [`TaskEnv::reset_observe`]), on the same worker threads: a vector
    /// env's next-step autoreset in one call. Bit for bit the step, then
    /// [`TaskBatch::reset`] of those envs (a step from an ended episode changes nothing the
    /// reset keeps). `then(range, outputs)` is called for each range of envs on the thread
    /// that stepped them, right after, while their outputs are in its cache (the bindings copy
    /// them into numpy's columns there instead of in a serial pass after).
    pub fn step_then(
        &mut self,
        actions: &[f64],
        reset: Option<&[bool]>,
        obs: &mut [f32],
        out: &mut [StepOut],
        then: impl Fn(Range<usize>, &[StepOut]) + Sync,
    ) {
        let act_dim = self.cfg.act_dim();
        let od = self.cfg.obs_dim();
        let (cfg, start) = (&self.cfg, self.compass_start);
        let n = self.envs.len();
        let (envs, obs, out) = (
            Shared::new(&mut self.envs),
            Shared::new(obs),
            Shared::new(out),
        );
        self.workers.for_each_chunk(n, |r| {
            // SAFETY: `for_each_chunk` hands out disjoint ranges of envs, each once, and the
            // rows of obs and out follow them.
            let (envs, obs, outs) = unsafe {
                (
                    envs.range(r.clone()),
                    obs.range(r.start * od..r.end * od),
                    out.range(r.clone()),
                )
            };
            let acts = &actions[r.start * act_dim..r.end * act_dim];
            for (k, env) in envs.iter_mut().enumerate() {
                let row = &mut obs[k * od..(k + 1) * od];
                outs[k] = if reset.is_some_and(|m| m[r.start + k]) {
                    env.reset_observe(cfg, start, row)
                } else {
                    env.step_observe(cfg, &acts[k * act_dim..(k + 1) * act_dim], row)
                };
            }
            then(r, outs);
        });
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The split is the workers' only output: forcing every env into its own task or all
    /// onto the caller's thread gives the same bits.
    #[test]
    fn any_split_gives_the_same_bits() {
        let cfg = TaskConfig {
            control_dt: 0.05,
            ..TaskConfig::goswami_compass()
        };
        let n = 80;
        let run = |ns_per_env: f64| {
            let mut b = TaskBatch::new(cfg, n, 3, Some(2)).unwrap();
            let mut obs = vec![0.0f32; n * cfg.obs_dim()];
            let mut out = vec![StepOut::default(); n];
            let actions: Vec<f64> = (0..n * cfg.act_dim())
                .map(|i| 0.3 * ((i * 7919) % 13) as f64 / 13.0 - 0.15)
                .collect();
            let mut trace = Vec::new();
            let mut splits = Vec::new();
            for _ in 0..60 {
                b.workers.set_cost_estimate(ns_per_env);
                splits.push(b.workers.chunk_for(n));
                b.step(&actions, &mut obs, &mut out);
                trace.extend(obs.iter().map(|v| u64::from(v.to_bits())));
                trace.extend(out.iter().map(|o| o.reward.to_bits()));
                b.reset_terminated(&out, &mut obs);
            }
            (splits, trace)
        };
        let (split_all, all) = run(1e9);
        let (split_none, none) = run(1.0);
        assert!(split_none.iter().all(Option::is_none));
        assert!(split_all.iter().all(|c| *c == Some(1)));
        assert!(all == none);
    }
}
