//! The threads a batch steps its envs on: the calling thread and `threads − 1` rayon helpers,
//! which share a step's chunks by claiming them one at a time.
//!
//! The caller works too, so a step is never slower than on the caller alone by more than the
//! cost of claiming chunks: a helper that wakes late (or not at all) finds the chunks taken.
//! That matters in training, where a learner runs between the steps and the helpers have gone
//! to sleep: with `pool.install` (the caller waiting while 2 workers ran every chunk) 16
//! stepladder envs of the default training config took 31 instead of 19 µs per env-step with
//! 0.3 ms of Python work between the steps, with the caller working 19–26 µs (2 cores). Which
//! thread steps which env never changes a result: work is divided by env, never across one.

use std::marker::PhantomData;
use std::ops::Range;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::{Duration, Instant};

/// Most envs per chunk.
pub const CHUNK: usize = 16;

/// Below this much work per step [ns] the caller runs it alone. Waking a helper costs ~16 µs
/// in a tight loop (N = 1 on 2 threads: 18.6 against 2.1 µs per step, measured), but with
/// Python work between the steps a helper costs more than it saves at small sizes on this
/// 2-core machine even with the caller working (through the SB3 VecEnv, 1 ms between steps:
/// 256 compass envs, ~130 µs of work, 2.6–2.7 → 3.0–4.0 µs per env-step; 16 stepladder envs
/// of the training config, ~200 µs, 17.7 → 19–26 µs with 0.3 ms between), while 1024 compass
/// envs (~500 µs) break even there (2.7–2.8 → 2.8–3.0 µs) and gain in a tight loop (2.5 →
/// 2.1 µs).
const PARALLEL_MIN_NS: f64 = 250_000.0;

/// ... and batches smaller than this stay on the caller whatever their cost: after a pause
/// the first step's cost is inflated by cold caches, and 16 stepladder envs (3 ms of Python
/// work between the steps) then went parallel and took 36 instead of 18–26 µs per env-step.
const PARALLEL_MIN_ENVS: usize = 64;

/// Work per chunk [ns]: small enough to balance uneven envs (one sliding stepladder env can
/// cost 30 µs, one at rest 1 µs), large enough to amortize claiming it; at most [`CHUNK`] envs.
const CHUNK_NS: f64 = 16_000.0;

/// The caller and its helpers, with the running estimate of one env's cost that sizes the
/// chunks.
pub struct Workers {
    /// `threads − 1` helper threads (`None` with one thread).
    helpers: Option<rayon::ThreadPool>,
    threads: usize,
    /// Estimated single-thread cost of one env's step [ns] (running mean of the last steps).
    ns_per_env: f64,
}

impl Workers {
    /// `num_threads` threads in all, the caller's included (None: one per core).
    pub fn new(num_threads: Option<usize>) -> Self {
        let threads = num_threads
            .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()))
            .max(1);
        let helpers = (threads > 1).then(|| {
            rayon::ThreadPoolBuilder::new()
                .num_threads(threads - 1)
                .build()
                .expect("rayon thread pool")
        });
        Self {
            helpers,
            threads,
            // Until measured: a compass env's cost.
            ns_per_env: 1000.0,
        }
    }

    pub fn threads(&self) -> usize {
        self.threads
    }

    /// Envs per chunk for a step of `num_envs` envs, `None`: the caller alone.
    fn chunk(&self, num_envs: usize) -> Option<usize> {
        if self.threads == 1
            || num_envs < PARALLEL_MIN_ENVS
            || self.ns_per_env * num_envs as f64 <= PARALLEL_MIN_NS
        {
            return None;
        }
        let by_cost = (CHUNK_NS / self.ns_per_env).clamp(1.0, CHUNK as f64) as usize;
        // At least two chunks per thread, so that the threads even out the envs' costs.
        Some(by_cost.min(num_envs.div_ceil(2 * self.threads)).max(1))
    }

    /// Records a step of `num_envs` envs that took `elapsed` on `threads` threads.
    fn record(&mut self, elapsed: Duration, num_envs: usize, threads: usize) {
        let v = elapsed.as_nanos() as f64 * threads as f64 / num_envs.max(1) as f64;
        self.ns_per_env = 0.5 * (self.ns_per_env + v);
    }

    /// Calls `work` on ranges that partition 0..n, each range exactly once, on the caller and
    /// the helpers (see the module doc), and updates the cost estimate.
    pub fn for_each_chunk(&mut self, n: usize, work: impl Fn(Range<usize>) + Sync) {
        let t0 = Instant::now();
        match (self.chunk(n), &self.helpers) {
            (Some(c), Some(pool)) => {
                let chunks = n.div_ceil(c);
                let next = AtomicUsize::new(0);
                // Threads that stepped at least one chunk: the cost estimate is wall time
                // times these (a helper that woke too late did not share the work).
                let working = AtomicUsize::new(0);
                let drain = || {
                    let mut first = true;
                    loop {
                        let i = next.fetch_add(1, Ordering::Relaxed);
                        if i >= chunks {
                            break;
                        }
                        if first {
                            working.fetch_add(1, Ordering::Relaxed);
                            first = false;
                        }
                        work(i * c..((i + 1) * c).min(n));
                    }
                };
                pool.in_place_scope(|s| {
                    for _ in 0..(self.threads - 1).min(chunks - 1) {
                        s.spawn(|_| drain());
                    }
                    drain();
                });
                self.record(t0.elapsed(), n, working.into_inner().max(1));
            }
            _ => {
                work(0..n);
                self.record(t0.elapsed(), n, 1);
            }
        }
    }
}

/// A mutable slice lent to several threads by disjoint ranges (those of one
/// [`Workers::for_each_chunk`], each given once).
pub struct Shared<'a, T> {
    ptr: *mut T,
    len: usize,
    _borrow: PhantomData<&'a mut [T]>,
}

// SAFETY: `Shared` hands out `&mut [T]` to disjoint parts only (the contract of `range`), so
// sharing it between threads is sharing `&mut [T]` pieces, which needs `T: Send`.
unsafe impl<T: Send> Sync for Shared<'_, T> {}
unsafe impl<T: Send> Send for Shared<'_, T> {}

impl<'a, T> Shared<'a, T> {
    pub fn new(s: &'a mut [T]) -> Self {
        Self {
            ptr: s.as_mut_ptr(),
            len: s.len(),
            _borrow: PhantomData,
        }
    }

    /// The elements in `r`.
    ///
    /// # Safety
    /// No two slices obtained from one `Shared` may overlap while both are alive: the
    /// callers take the disjoint ranges of one [`Workers::for_each_chunk`] (scaled by the
    /// same row length).
    #[allow(clippy::mut_from_ref)]
    pub unsafe fn range(&self, r: Range<usize>) -> &'a mut [T] {
        assert!(
            r.start <= r.end && r.end <= self.len,
            "range out of the slice"
        );
        // SAFETY: in bounds (checked) and, by the caller's contract, not aliased.
        unsafe { std::slice::from_raw_parts_mut(self.ptr.add(r.start), r.end - r.start) }
    }
}

#[cfg(test)]
impl Workers {
    /// Sets the cost estimate (tests force a split with it).
    pub(crate) fn set_cost_estimate(&mut self, ns_per_env: f64) {
        self.ns_per_env = ns_per_env;
    }
    /// The chunk size the next step of `n` envs would use.
    pub(crate) fn chunk_for(&self, n: usize) -> Option<usize> {
        self.chunk(n)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn at(threads: usize, ns: f64) -> Workers {
        let mut w = Workers::new(Some(threads));
        w.ns_per_env = ns;
        w
    }

    #[test]
    fn chunks_by_measured_cost() {
        // Compass-cheap envs: 256 stay on the caller, 1024 go in 16-env chunks.
        assert_eq!(at(2, 600.0).chunk(256), None);
        assert_eq!(at(2, 600.0).chunk(1024), Some(CHUNK));
        // Stepladder-expensive envs: 16 or 32 stay (small batches), 64 are split, one env
        // per chunk.
        assert_eq!(at(2, 14_000.0).chunk(16), None);
        assert_eq!(at(2, 14_000.0).chunk(32), None);
        assert_eq!(at(2, 14_000.0).chunk(64), Some(1));
        assert_eq!(at(2, 4_000.0).chunk(256), Some(4));
        // At least two chunks per thread.
        assert_eq!(at(2, 6_000.0).chunk(64), Some(2));
        assert_eq!(at(2, 4_000.0).chunk(64), Some(4));
        assert_eq!(at(1, 1e6).chunk(1024), None);
        let mut w = at(2, 1000.0);
        w.record(Duration::from_micros(100), 10, 2);
        assert_eq!(w.ns_per_env, 0.5 * (1000.0 + 20_000.0));
    }

    /// Every index is visited exactly once, whichever thread claims its chunk.
    #[test]
    fn chunks_partition_the_range() {
        for (threads, ns, n) in [(2, 1e6, 97), (3, 1e6, 100), (2, 1.0, 80), (1, 1e6, 70)] {
            let mut w = at(threads, ns);
            let parallel = w.chunk(n).is_some();
            assert_eq!(
                parallel,
                threads > 1 && ns > 1.0,
                "{threads} threads, n {n}"
            );
            let mut hits = vec![0u32; n];
            let shared = Shared::new(&mut hits);
            w.for_each_chunk(n, |r| {
                // SAFETY: the disjoint ranges of this call.
                for h in unsafe { shared.range(r) } {
                    *h += 1;
                }
            });
            assert!(
                hits.iter().all(|&h| h == 1),
                "{threads} threads, n {n}: {hits:?}"
            );
        }
    }
}
