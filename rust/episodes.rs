//! A vector env's episode bookkeeping around one [`TaskBatch`] step, as Gymnasium specifies
//! it for vector envs (and SB3 for its VecEnv): the step counter, the time limit and the
//! autoreset.
//!
//! The counters and flags belong to the caller (the Python vector env keeps them as arrays,
//! pickled with it); this does, in the one batch call, what would otherwise be a dozen numpy
//! operations per step, each run on caches the batch step has just evicted.

use std::ops::Range;

use crate::batch::TaskBatch;
use crate::task::StepOut;

/// When an env whose episode ended is reset.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Autoreset {
    /// At the next step, in place of it (its action ignored; Gymnasium's default).
    NextStep,
    /// Within the step that ended it, after the final observation is kept (SB3).
    SameStep,
    /// Never: the caller resets.
    Disabled,
}

impl Autoreset {
    /// Gymnasium's `AutoresetMode` values.
    pub fn from_name(name: &str) -> Option<Self> {
        match name {
            "NextStep" => Some(Self::NextStep),
            "SameStep" => Some(Self::SameStep),
            "Disabled" => Some(Self::Disabled),
            _ => None,
        }
    }
}

/// The caller's per-env episode state.
pub struct Episodes<'a> {
    /// Steps since the env's last reset.
    pub elapsed: &'a mut [i64],
    /// The env's episode ended at the last step ([`Autoreset::NextStep`]: reset at this one).
    pub pending: &'a mut [bool],
    /// Truncation after this many steps (Gymnasium's `TimeLimit`); None: never.
    pub max_steps: Option<i64>,
}

/// What a step adds to the batch's observations and [`StepOut`]s, per env.
pub struct EpisodeOut<'a> {
    /// The time limit ended the episode (also on a terminating step, as `TimeLimit` does).
    pub truncated: &'a mut [bool],
    /// The env was reset in this call ([`Autoreset::NextStep`]: instead of stepped, its
    /// outputs the fresh state's; [`Autoreset::SameStep`]: after its episode ended).
    pub reset: &'a mut [bool],
    /// [`Autoreset::SameStep`]: the step's observations before the resets (empty if none).
    pub final_obs: &'a mut Vec<f32>,
}

/// One control step of every env with the episode bookkeeping of `mode`.
///
/// Bit for bit what the Python vector envs did around [`TaskBatch::step_then`]: a reset
/// env's counter restarts at 0, a stepped env's counts the step, and a reset env has reward 0
/// and neither flag (its [`StepOut`] is the fresh state's).
///
/// `then` is [`TaskBatch::step_then`]'s: called on the worker threads with each range of
/// envs and their outputs (before the same-step resets, which change no output).
#[allow(clippy::too_many_arguments)]
pub fn step(
    batch: &mut TaskBatch,
    actions: &[f64],
    mode: Autoreset,
    ep: Episodes<'_>,
    obs: &mut [f32],
    out: &mut [StepOut],
    eo: EpisodeOut<'_>,
    then: impl Fn(Range<usize>, &[StepOut]) + Sync,
) {
    let reset_first = mode == Autoreset::NextStep && ep.pending.iter().any(|&p| p);
    if reset_first {
        eo.reset.copy_from_slice(ep.pending);
    } else {
        eo.reset.fill(false);
    }
    batch.step_then(actions, reset_first.then_some(&*eo.reset), obs, out, then);
    eo.final_obs.clear();
    for i in 0..out.len() {
        if eo.reset[i] {
            ep.elapsed[i] = 0;
            eo.truncated[i] = false;
        } else {
            ep.elapsed[i] += 1;
            eo.truncated[i] = ep.max_steps.is_some_and(|m| ep.elapsed[i] >= m);
        }
        let ended = out[i].terminated || eo.truncated[i];
        ep.pending[i] = mode == Autoreset::NextStep && ended;
        if mode == Autoreset::SameStep && ended {
            // Reset below, after the step's observations are kept.
            eo.reset[i] = true;
            ep.elapsed[i] = 0;
        }
    }
    if mode == Autoreset::SameStep && eo.reset.iter().any(|&r| r) {
        eo.final_obs.extend_from_slice(obs);
        batch.reset(None, Some(eo.reset), obs);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::task::TaskConfig;

    struct Run {
        obs: Vec<f32>,
        reward: Vec<f64>,
        terminated: Vec<bool>,
        truncated: Vec<bool>,
        reset: Vec<bool>,
        final_obs: Vec<f32>,
        elapsed: Vec<i64>,
    }

    fn run(mode: Autoreset, steps: usize) -> Vec<Run> {
        let cfg = TaskConfig {
            control_dt: 0.05,
            ..TaskConfig::goswami_compass()
        };
        let n = 6;
        let mut b = TaskBatch::new(cfg, n, 11, Some(1)).unwrap();
        let (mut elapsed, mut pending) = (vec![0i64; n], vec![false; n]);
        let mut obs = vec![0.0f32; n * cfg.obs_dim()];
        let mut out = vec![StepOut::default(); n];
        let (mut truncated, mut reset, mut final_obs) = (vec![false; n], vec![false; n], vec![]);
        (0..steps)
            .map(|_| {
                // Strong pushes, a function of the env and its step in the episode (so both
                // modes give an episode the same actions): some envs fall, the limit ends
                // the others.
                let ad = cfg.act_dim();
                let actions: Vec<f64> = (0..n * ad)
                    .map(|k| {
                        let (i, e) = (k / ad, elapsed[k / ad] as usize);
                        (((k + 3 * i + 5 * e) * 7919) % 17) as f64 / 8.0 - 1.0
                    })
                    .collect();
                let ep = Episodes {
                    elapsed: &mut elapsed,
                    pending: &mut pending,
                    max_steps: Some(5),
                };
                let eo = EpisodeOut {
                    truncated: &mut truncated,
                    reset: &mut reset,
                    final_obs: &mut final_obs,
                };
                step(
                    &mut b,
                    &actions,
                    mode,
                    ep,
                    &mut obs,
                    &mut out,
                    eo,
                    |_, _| {},
                );
                Run {
                    obs: obs.clone(),
                    reward: out.iter().map(|o| o.reward).collect(),
                    terminated: out.iter().map(|o| o.terminated).collect(),
                    truncated: truncated.clone(),
                    reset: reset.clone(),
                    final_obs: final_obs.clone(),
                    elapsed: elapsed.clone(),
                }
            })
            .collect()
    }

    /// Next-step autoreset: an env that ended is reset by the next call (reward 0, neither
    /// flag, counter 0), the time limit truncates at step 5, and the observations the two
    /// modes return after a reset are the same fresh states.
    #[test]
    fn next_step_and_same_step_reset_the_ended_envs() {
        let next = run(Autoreset::NextStep, 14);
        let same = run(Autoreset::SameStep, 14);
        let od = next[0].obs.len() / 6;
        let mut resets = 0;
        for s in 1..next.len() {
            for i in 0..6 {
                let ended = next[s - 1].terminated[i] || next[s - 1].truncated[i];
                assert_eq!(next[s].reset[i], ended, "step {s} env {i}");
                if ended {
                    resets += 1;
                    assert_eq!(next[s].reward[i], 0.0);
                    assert!(!next[s].terminated[i] && !next[s].truncated[i]);
                    assert_eq!(next[s].elapsed[i], 0);
                }
            }
        }
        assert!(resets > 0, "no episode ended");
        assert!(
            next.iter().any(|r| r.terminated.iter().any(|&t| t)),
            "no env fell: the limit alone ended the episodes"
        );
        // Same-step: the trajectory of each env is next-step's with the reset calls left out.
        for i in 0..6 {
            let mut k = 0;
            for s in 0..same.len() {
                if k < next.len() && next[k].reset[i] {
                    k += 1;
                }
                if k >= next.len() {
                    break;
                }
                let row = |r: &[f32]| r[i * od..(i + 1) * od].to_vec();
                assert_eq!(
                    same[s].terminated[i], next[k].terminated[i],
                    "env {i} step {s}"
                );
                assert_eq!(
                    same[s].truncated[i], next[k].truncated[i],
                    "env {i} step {s}"
                );
                assert_eq!(same[s].reward[i].to_bits(), next[k].reward[i].to_bits());
                if same[s].reset[i] {
                    assert_eq!(row(&same[s].final_obs), row(&next[k].obs));
                    assert_eq!(same[s].elapsed[i], 0);
                } else {
                    assert_eq!(row(&same[s].obs), row(&next[k].obs));
                    assert_eq!(same[s].elapsed[i], next[k].elapsed[i]);
                }
                k += 1;
            }
        }
    }

    /// Disabled: nothing is reset; the counter runs on past the limit, truncating each step.
    #[test]
    fn disabled_only_counts() {
        let runs = run(Autoreset::Disabled, 7);
        for (s, r) in runs.iter().enumerate() {
            assert!(r.reset.iter().all(|&x| !x) && r.final_obs.is_empty());
            assert!(r.elapsed.iter().all(|&e| e == s as i64 + 1));
            assert!(r.truncated.iter().all(|&t| t == (s + 1 >= 5)));
        }
    }
}
