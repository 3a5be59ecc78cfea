//! One-step integrators with dense output, for the flows f_k of the hybrid core.
//!
//! * [`Method::Dopri5`]: Dormand–Prince 5(4), adaptive step, Hairer's 4th-order continuous
//!   extension (dense output) for event location. The default (see the work–precision
//!   benchmark `benchmarks/work_precision.py` and README "Performance").
//! * [`Method::Dop853`]: Dormand–Prince 8(5,3) (Hairer's DOP853), adaptive step, its
//!   7th-order continuous extension computed only for steps that need it
//!   ([`Integrator::complete_dense`]); for tight tolerances on smooth, fast flows
//!   (`rust/hybrid/dop853.rs`).
//! * [`Method::Rk4`]: classic fixed-step RK4 with a cubic Hermite interpolant; the hand-written
//!   baseline the adaptive method is measured against.

use super::same_bits;

/// Integration method and its accuracy settings.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Method {
    /// Adaptive Dormand–Prince 5(4). `rtol`, `atol`: mixed error tolerance per component;
    /// `h_max`: largest step [s] (keeps guard sign changes from hiding inside one step).
    Dopri5 { rtol: f64, atol: f64, h_max: f64 },
    /// Fixed-step RK4 with step `h` [s].
    Rk4 { h: f64 },
    /// Adaptive Dormand–Prince 8(5,3), the same tolerances as [`Method::Dopri5`].
    Dop853 { rtol: f64, atol: f64, h_max: f64 },
}

/// The default, chosen by the work–precision benchmark (`python -m benchmarks.run`, section 2;
/// compass gait from the Goswami point, errors against rtol 1e-12, 2026-12-12 17:30 UTC): with
/// h_max = 0.02 s every rtol from 1e-4 to 1e-8 costs about the same (1.06–1.11 µs per 0.05 s
/// control step; h_max sets the step) and meets the target accuracy (state 1.4e-8 at 1 s,
/// touchdown times 1.1e-8 s against 1e-6 and 1e-7 s); rtol 1e-8 is kept because the energy
/// ledger's identity then holds to ~1e-8 (issue 2); rtol 1e-9 costs 1.46×. rk4 needs h = 0.01
/// to meet the target (1.47 µs); h_max = 0.05 misses it below rtol 1e-8. For the batched
/// control step at control_dt = 0.02 s rtol 1e-6 is 5–14 % cheaper (fewer rejected steps:
/// 493–526 vs 555–576 µs per 1024 envs on 1 thread in three criterion `task_step_1024` runs,
/// 16:52–17:37 UTC) at the same accuracy there.
impl Default for Method {
    fn default() -> Self {
        Method::Dopri5 {
            rtol: 1e-8,
            atol: 1e-9,
            h_max: 0.02,
        }
    }
}

pub use super::dense::Dense;

/// Why a step could not be taken.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum StepError {
    /// The flow returned undefined or non-finite values.
    FlowFailed,
    /// The adaptive step size fell below its floor.
    StepTooSmall,
}

/// Stateful stepper: remembers the step size the error controller proposes next.
#[derive(Clone, Copy, Debug)]
pub struct Integrator {
    pub method: Method,
    pub(super) h_next: f64,
    /// Flow evaluations so far (for the benchmarks; counted per step attempt, so a flow
    /// failing mid-step counts the attempt's remaining stages too).
    pub evaluations: u64,
    /// First same as last: the flow at the end of the last accepted DOPRI5 step, reused as
    /// the next step's first stage when that step starts exactly there (saves 1 of 7
    /// evaluations; bit-identical to recomputing, since the flow is a pure function of
    /// (t, x) until [`Integrator::invalidate`] says it changed).
    pub(super) fsal: Option<Fsal>,
    /// Components from `quadratures.0` on are quadratures measured in units of
    /// `quadratures.1`: their absolute tolerance is atol times that unit
    /// ([`crate::hybrid::HybridSystem::quadratures`]). (usize::MAX, 1): none.
    pub quadratures: (usize, f64),
}

/// Largest state the FSAL cache holds.
pub(super) const FSAL_MAX: usize = 16;

#[derive(Clone, Copy, Debug)]
pub(super) struct Fsal {
    pub(super) t: f64,
    pub(super) x: [f64; FSAL_MAX],
    pub(super) k: [f64; FSAL_MAX],
}

// Dormand–Prince 5(4) tableau.
const C2: f64 = 1.0 / 5.0;
const C3: f64 = 3.0 / 10.0;
const C4: f64 = 4.0 / 5.0;
const C5: f64 = 8.0 / 9.0;
const A21: f64 = 1.0 / 5.0;
const A31: f64 = 3.0 / 40.0;
const A32: f64 = 9.0 / 40.0;
const A41: f64 = 44.0 / 45.0;
const A42: f64 = -56.0 / 15.0;
const A43: f64 = 32.0 / 9.0;
const A51: f64 = 19372.0 / 6561.0;
const A52: f64 = -25360.0 / 2187.0;
const A53: f64 = 64448.0 / 6561.0;
const A54: f64 = -212.0 / 729.0;
const A61: f64 = 9017.0 / 3168.0;
const A62: f64 = -355.0 / 33.0;
const A63: f64 = 46732.0 / 5247.0;
const A64: f64 = 49.0 / 176.0;
const A65: f64 = -5103.0 / 18656.0;
const A71: f64 = 35.0 / 384.0;
const A73: f64 = 500.0 / 1113.0;
const A74: f64 = 125.0 / 192.0;
const A75: f64 = -2187.0 / 6784.0;
const A76: f64 = 11.0 / 84.0;
const E1: f64 = 71.0 / 57600.0;
const E3: f64 = -71.0 / 16695.0;
const E4: f64 = 71.0 / 1920.0;
const E5: f64 = -17253.0 / 339200.0;
const E6: f64 = 22.0 / 525.0;
const E7: f64 = -1.0 / 40.0;
const D1: f64 = -12715105075.0 / 11282082432.0;
const D3: f64 = 87487479700.0 / 32700410799.0;
const D4: f64 = -10690763975.0 / 1880347072.0;
const D5: f64 = 701980252875.0 / 199316789632.0;
const D6: f64 = -1453857185.0 / 822651844.0;
const D7: f64 = 69997945.0 / 29380423.0;

/// Largest growth of the DOPRI5 step size from one accepted step to the next.
const FAC_MAX: f64 = 5.0;

/// The step from t of size h, or stretched to land exactly on t_limit when h is within 10 % of
/// the remainder, rather than leave a sliver for the next step (measured: without this a
/// control step of h_max took 1.6 steps, 11.4 flow evaluations, on average). Returns the
/// step and its end time.
#[inline(always)]
pub(super) fn landing(t: f64, h: f64, t_limit: f64) -> (f64, f64) {
    let remaining = t_limit - t;
    if h >= remaining * 0.9 {
        (remaining, t_limit)
    } else {
        (h, t + h)
    }
}

/// y = x + h Σ a_j k_j
#[inline(always)]
fn combine<const N: usize>(x: &[f64; N], h: f64, terms: &[(f64, &[f64; N])]) -> [f64; N] {
    let mut y = *x;
    combine_into(&mut y, x, h, terms, N);
    y
}

/// [`combine`] on the first `n` components, into a stage buffer `y` whose components from `n`
/// on already equal x's (they have k_j = 0; the DOPRI5 stages share one buffer: no copy of x
/// per stage).
#[inline(always)]
pub(super) fn combine_into<const N: usize>(
    y: &mut [f64; N],
    x: &[f64; N],
    h: f64,
    terms: &[(f64, &[f64; N])],
    n: usize,
) {
    for i in 0..n {
        let mut v = x[i];
        for (a, k) in terms {
            v += h * a * k[i];
        }
        y[i] = v;
    }
}

fn finite<const N: usize>(x: &[f64; N]) -> bool {
    x.iter().all(|v| v.is_finite())
}

impl Integrator {
    pub fn new(method: Method) -> Self {
        let h_next = match method {
            Method::Dopri5 { h_max, .. } | Method::Dop853 { h_max, .. } => h_max,
            Method::Rk4 { h } => h,
        };
        Self {
            method,
            h_next,
            evaluations: 0,
            fsal: None,
            quadratures: (usize::MAX, 1.0),
        }
    }

    /// Whether this method's steps are long enough to hide a guard's dip (DOP853), so that the
    /// loop also checks the guards at each step's midpoint.
    pub fn long_steps(&self) -> bool {
        matches!(self.method, Method::Dop853 { .. })
    }

    /// The flow changed (new mode, input or parameters): forget the cached last stage.
    pub fn invalidate(&mut self) {
        self.fsal = None;
    }

    /// The state moved to `x` at the end time `t` of the last step without changing the flow
    /// there (see [`crate::hybrid::HybridSystem::after_step`]): the cached last stage is the
    /// first stage at `x` too.
    pub fn rebase<const N: usize>(&mut self, t: f64, x: &[f64; N]) {
        if let Some(c) = self.fsal.as_mut().filter(|c| N <= FSAL_MAX && c.t == t) {
            c.x[..N].copy_from_slice(x);
        }
    }

    /// The step size the error controller proposes next [s] (part of a bit-exact snapshot).
    pub fn proposed_step(&self) -> f64 {
        self.h_next
    }

    /// Restores a proposed step size from a snapshot.
    pub fn set_proposed_step(&mut self, h: f64) {
        self.h_next = h;
    }

    /// The first stage f(t, x) of DOPRI5 and DOP853 alike: the previous step's cached last
    /// stage when this step starts exactly at its end (t and x bit for bit), else evaluated.
    pub(super) fn first_stage<const N: usize>(
        &mut self,
        f: &mut impl FnMut(f64, &[f64; N], &mut [f64; N], bool) -> bool,
        t: f64,
        x: &[f64; N],
    ) -> Result<[f64; N], StepError> {
        let cached = self.fsal.as_ref().filter(|c| {
            N <= FSAL_MAX
                && c.t == t
                && <&[f64; N]>::try_from(&c.x[..N]).is_ok_and(|cx| same_bits(cx, x))
        });
        match cached {
            Some(c) => Ok(std::array::from_fn(|i| c.k[i])),
            None => {
                self.evaluations += 1;
                Self::eval(f, t, x, false)
            }
        }
    }

    /// Start afresh (a new trajectory): the first step tries h_max again.
    pub fn restart(&mut self) {
        *self = Self {
            evaluations: self.evaluations,
            ..Self::new(self.method)
        };
    }

    /// After a jump: the flow changed (no FSAL stage), but the step size the controller last
    /// proposed is kept as the first try. Restarting at h_max instead cost 2–4 rejected steps
    /// per event (measured: 5.1 rejections per control step of the decorator task).
    pub fn after_jump(&mut self) {
        self.fsal = None;
    }

    /// Passes over [t, t_limit] at a rest point (ẋ = 0: every step would return x unchanged
    /// with error 0) as the steps would: the step sizes the controller proposes then grow by
    /// its largest factor up to h_max, the last one landing on `t_limit`. Replaying them
    /// leaves the proposed step bit for bit where integrating would have; no flow evaluation.
    pub fn skip_rest(&mut self, t: f64, t_limit: f64) {
        let (h_max, fac_max) = match self.method {
            Method::Dopri5 { h_max, .. } => (h_max, FAC_MAX),
            Method::Dop853 { h_max, .. } => (h_max, super::dop853::FAC_MAX),
            Method::Rk4 { .. } => return, // RK4 keeps no state between steps.
        };
        let mut t = t;
        while t < t_limit {
            let (h, t1) = landing(t, self.h_next.min(h_max), t_limit);
            t = t1;
            // err = 0: the largest factor (see `step_dopri5`, `step_dop853`).
            self.h_next = (h * fac_max).min(h_max);
        }
    }

    /// Takes one accepted step from (t, x), never past `t_limit`. Returns the end time and the
    /// end state; writes the step's dense output into `dense` (in place: it is 5 N numbers,
    /// and moving it through the return value was 4 % of a control step). Contract: the last
    /// evaluation of `f` in a successful step is at the returned end (t1, x1), and `f`'s last
    /// argument says so (`true` for the end-of-step stage: callers keep its by-products).
    /// `active`: the components from this index on have derivative exactly 0 over the step
    /// ([`crate::hybrid::HybridSystem::active_len`]); the adaptive method skips their
    /// arithmetic (N for none), with bit-identical results.
    #[allow(clippy::too_many_arguments)]
    pub fn step<const N: usize>(
        &mut self,
        f: &mut impl FnMut(f64, &[f64; N], &mut [f64; N], bool) -> bool,
        t: f64,
        x: &[f64; N],
        t_limit: f64,
        dense: &mut Dense<N>,
        active: usize,
    ) -> Result<(f64, [f64; N]), StepError> {
        match self.method {
            Method::Rk4 { h } => self.step_rk4(f, t, x, h.min(t_limit - t), dense),
            Method::Dopri5 { rtol, atol, h_max } => {
                // The active width rounded up to a multiple of 4 (the extra components have zero
                // derivative as well, so the result is the same) and fixed at compile time: the
                // stage loops then unroll and vectorize (a runtime width: 6 % more instructions
                // per compass control step, cachegrind).
                let tol = (rtol, atol, h_max);
                match active.min(N) {
                    0..=4 => self.step_dopri5::<N, 4>(f, t, x, t_limit, tol, dense),
                    5..=8 => self.step_dopri5::<N, 8>(f, t, x, t_limit, tol, dense),
                    9..=12 => self.step_dopri5::<N, 12>(f, t, x, t_limit, tol, dense),
                    _ => self.step_dopri5::<N, N>(f, t, x, t_limit, tol, dense),
                }
            }
            Method::Dop853 { rtol, atol, h_max } => {
                let tol = (rtol, atol, h_max);
                match active.min(N) {
                    0..=4 => self.step_dop853::<N, 4>(f, t, x, t_limit, tol, dense),
                    5..=8 => self.step_dop853::<N, 8>(f, t, x, t_limit, tol, dense),
                    9..=12 => self.step_dop853::<N, 12>(f, t, x, t_limit, tol, dense),
                    _ => self.step_dop853::<N, N>(f, t, x, t_limit, tol, dense),
                }
            }
        }
    }

    /// One flow evaluation; non-finite values are the caller's to catch (RK4 checks every
    /// stage; DOPRI5 its error estimate, through which every stage used reaches the result).
    /// `at_end`: this is the evaluation at the step's end (the flow's by-products are kept).
    /// Free of `self`: a counter bumped per evaluation was reloaded and stored around every
    /// flow call (62 instructions per compass control step); the steps count their attempts.
    #[inline(always)]
    pub(super) fn eval<const N: usize>(
        f: &mut impl FnMut(f64, &[f64; N], &mut [f64; N], bool) -> bool,
        t: f64,
        x: &[f64; N],
        at_end: bool,
    ) -> Result<[f64; N], StepError> {
        let mut k = [0.0; N];
        if !f(t, x, &mut k, at_end) {
            return Err(StepError::FlowFailed);
        }
        Ok(k)
    }

    fn step_rk4<const N: usize>(
        &mut self,
        f: &mut impl FnMut(f64, &[f64; N], &mut [f64; N], bool) -> bool,
        t: f64,
        x: &[f64; N],
        h: f64,
        dense: &mut Dense<N>,
    ) -> Result<(f64, [f64; N]), StepError> {
        self.evaluations += 5;
        let k1 = Self::eval(f, t, x, false)?;
        let k2 = Self::eval(f, t + 0.5 * h, &combine(x, h, &[(0.5, &k1)]), false)?;
        let k3 = Self::eval(f, t + 0.5 * h, &combine(x, h, &[(0.5, &k2)]), false)?;
        let k4 = Self::eval(f, t + h, &combine(x, h, &[(1.0, &k3)]), false)?;
        let y = combine(
            x,
            h,
            &[
                (1.0 / 6.0, &k1),
                (1.0 / 3.0, &k2),
                (1.0 / 3.0, &k3),
                (1.0 / 6.0, &k4),
            ],
        );
        if !finite(&y) {
            return Err(StepError::FlowFailed);
        }
        let f1 = Self::eval(f, t + h, &y, true)?;
        if !finite(&f1) {
            return Err(StepError::FlowFailed);
        }
        let c = &mut dense.c;
        c[0] = *x;
        c[1] = y;
        for i in 0..N {
            c[2][i] = h * k1[i];
            c[3][i] = h * f1[i];
        }
        (dense.t0, dense.h, dense.rows, dense.pending) = (t, h, 0, false);
        Ok((t + h, y))
    }

    #[allow(clippy::too_many_arguments)]
    fn step_dopri5<const N: usize, const A: usize>(
        &mut self,
        f: &mut impl FnMut(f64, &[f64; N], &mut [f64; N], bool) -> bool,
        t: f64,
        x: &[f64; N],
        t_limit: f64,
        (rtol, atol, h_max): (f64, f64, f64),
        dense: &mut Dense<N>,
    ) -> Result<(f64, [f64; N]), StepError> {
        let n = const {
            if A < N {
                A
            } else {
                N
            }
        };
        let h_min = 1e-14 * (1.0 + t.abs());
        let (q_from, q_unit) = self.quadratures;
        let k1 = self.first_stage(f, t, x)?;
        let mut h = self.h_next.min(h_max);
        loop {
            let (h_landing, t1) = landing(t, h, t_limit);
            h = h_landing;
            self.evaluations += 6;
            let mut ys = *x;
            combine_into(&mut ys, x, h, &[(A21, &k1)], n);
            let k2 = Self::eval(f, t + C2 * h, &ys, false)?;
            combine_into(&mut ys, x, h, &[(A31, &k1), (A32, &k2)], n);
            let k3 = Self::eval(f, t + C3 * h, &ys, false)?;
            combine_into(&mut ys, x, h, &[(A41, &k1), (A42, &k2), (A43, &k3)], n);
            let k4 = Self::eval(f, t + C4 * h, &ys, false)?;
            let terms = [(A51, &k1), (A52, &k2), (A53, &k3), (A54, &k4)];
            combine_into(&mut ys, x, h, &terms, n);
            let k5 = Self::eval(f, t + C5 * h, &ys, false)?;
            let terms = [(A61, &k1), (A62, &k2), (A63, &k3), (A64, &k4), (A65, &k5)];
            combine_into(&mut ys, x, h, &terms, n);
            let k6 = Self::eval(f, t + h, &ys, false)?;
            let terms = [(A71, &k1), (A73, &k3), (A74, &k4), (A75, &k5), (A76, &k6)];
            combine_into(&mut ys, x, h, &terms, n);
            let y = ys;
            let k7 = Self::eval(f, t1, &y, true)?;
            // The inactive components add exactly 0 (their stages are 0); the mean stays over N.
            let mut err2 = 0.0;
            for i in 0..n {
                let e = h
                    * (E1 * k1[i] + E3 * k3[i] + E4 * k4[i] + E5 * k5[i] + E6 * k6[i] + E7 * k7[i]);
                let a = if i < q_from { atol } else { atol * q_unit };
                let sc = a + rtol * x[i].abs().max(y[i].abs());
                err2 += (e / sc) * (e / sc);
            }
            let err = (err2 / N as f64).sqrt();
            // The one finiteness check of the step: a non-finite stage reaches err (every stage
            // but k2 has a nonzero error weight; k2 enters stages 3–6).
            if !err.is_finite() {
                return Err(StepError::FlowFailed);
            }
            // fac = 0.9 err^(-1/5) clamped to [0.2, 5], and h_next = min(h fac, h_max). The pow
            // (3 % of a control step) is skipped where its value cannot matter, same result:
            // below err = 1e-4 fac is 5 (0.9 · 1e-4^(-1/5) = 5.68); and where h fac ≥ h_max for
            // sure (5 h ≥ h_max and err < (0.9 h / h_max)^5, with 1 % margin) h_next is h_max.
            let fac = if err < 1e-4 {
                FAC_MAX
            } else if err <= 1.0
                && 5.0 * h >= 1.01 * h_max
                && err < 0.99 * (0.9 * h / h_max).powi(5)
            {
                f64::INFINITY
            } else {
                (0.9 * err.powf(-0.2)).clamp(0.2, FAC_MAX)
            };
            if err <= 1.0 {
                self.h_next = (h * fac).min(h_max);
                let c = &mut dense.c;
                c[0] = *x;
                for row in &mut c[1..5] {
                    row[n..].fill(0.0);
                }
                for i in 0..n {
                    let ydiff = y[i] - x[i];
                    let bspl = h * k1[i] - ydiff;
                    c[1][i] = ydiff;
                    c[2][i] = bspl;
                    c[3][i] = ydiff - h * k7[i] - bspl;
                    c[4][i] = h
                        * (D1 * k1[i]
                            + D3 * k3[i]
                            + D4 * k4[i]
                            + D5 * k5[i]
                            + D6 * k6[i]
                            + D7 * k7[i]);
                }
                if N <= FSAL_MAX {
                    let c = self.fsal.get_or_insert(Fsal {
                        t: t1,
                        x: [0.0; FSAL_MAX],
                        k: [0.0; FSAL_MAX],
                    });
                    c.t = t1;
                    c.x[..N].copy_from_slice(&y);
                    c.k[..N].copy_from_slice(&k7);
                }
                (dense.t0, dense.h, dense.rows, dense.pending) = (t, h, 5, false);
                return Ok((t1, y));
            }
            h *= fac.min(1.0);
            if h < h_min {
                return Err(StepError::StepTooSmall);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Harmonic oscillator x'' = -x: exact solution (cos t, -sin t).
    fn oscillator(_t: f64, x: &[f64; 2], dx: &mut [f64; 2], _at_end: bool) -> bool {
        dx[0] = x[1];
        dx[1] = -x[0];
        true
    }

    fn run(method: Method, t_end: f64) -> ([f64; 2], Vec<Dense<2>>) {
        let mut integ = Integrator::new(method);
        let (mut t, mut x) = (0.0, [1.0, 0.0]);
        let mut dense = Vec::new();
        while t < t_end {
            let mut d = Dense::default();
            let (t1, x1) = integ
                .step(&mut oscillator, t, &x, t_end, &mut d, 2)
                .unwrap();
            dense.push(d);
            t = t1;
            x = x1;
        }
        assert_eq!(t, t_end);
        (x, dense)
    }

    #[test]
    fn dopri5_meets_tolerance_and_dense_output_is_accurate() {
        let (x, dense) = run(
            Method::Dopri5 {
                rtol: 1e-10,
                atol: 1e-12,
                h_max: 1.0,
            },
            10.0,
        );
        assert!((x[0] - 10f64.cos()).abs() < 1e-8, "{}", x[0] - 10f64.cos());
        for d in &dense {
            let tm = d.t0 + 0.37 * d.h;
            let y = d.eval(tm);
            assert!((y[0] - tm.cos()).abs() < 1e-8);
            assert!((y[1] + tm.sin()).abs() < 1e-8);
        }
    }

    #[test]
    fn rk4_error_is_fourth_order() {
        let e = |h: f64| (run(Method::Rk4 { h }, 2.0).0[0] - 2f64.cos()).abs();
        let ratio = e(0.02) / e(0.01);
        assert!((ratio - 16.0).abs() < 1.0, "ratio {ratio}");
    }
}
