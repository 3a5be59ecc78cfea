//! Dormand–Prince 8(5,3), Hairer's DOP853 (Hairer, Nørsett & Wanner, *Solving Ordinary
//! Differential Equations I*, 2nd ed., §II.5 and §II.10): an explicit Runge–Kutta pair of order
//! 8 with 5th- and 3rd-order error estimates combined, 12 stages per step (the 13th, at the
//! step's end, is the next step's first), and a 7th-order continuous extension that costs three
//! more stages. Those are evaluated only for steps that need the interpolant (a guard changed
//! sign, or a total-variation quadrature's integrand changed sign): [`Integrator::complete_dense`].
//!
//! At a tight tolerance on a smooth, fast flow it takes fewer evaluations than DOPRI5 (the
//! decorator tasks, whose drive tracks targets at ω = 15 rad/s; see docs/performance.md); where
//! h_max sets the step (the compass gait at 0.02 s) it costs twice as much per step.

use super::dense::{Dense, STAGES};
use super::integrator::{combine_into, landing, Fsal, Integrator, StepError, FSAL_MAX};

/// Largest growth of the step size from one accepted step to the next (Hairer's fac2).
pub const FAC_MAX: f64 = 6.0;
/// Largest shrink (Hairer's fac1).
const FAC_MIN: f64 = 0.333;

// The tableau: the double values of the published rational coefficients (those of Hairer's
// dop853.f), rows of stages 13–15 for the continuous extension.
/// Nodes c_i of the 16 stages.
pub(super) const C: [f64; 16] = [
    0.0,
    0.05260015195876773,
    0.0789002279381516,
    0.1183503419072274,
    0.2816496580927726,
    0.3333333333333333,
    0.25,
    0.3076923076923077,
    0.6512820512820513,
    0.6,
    0.8571428571428571,
    1.0,
    1.0,
    0.1,
    0.2,
    0.7777777777777778,
];
/// a_ij (row i: stage i's weights of stages j < i; row 12 is the solution's b).
pub(super) const A: [[f64; 16]; 16] = [
    [
        0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0,
    ],
    [
        0.05260015195876773,
        0.0,
        0.0,
        0.0,
        0.0,
        0.0,
        0.0,
        0.0,
        0.0,
        0.0,
        0.0,
        0.0,
        0.0,
        0.0,
        0.0,
        0.0,
    ],
    [
        0.0197250569845379,
        0.0591751709536137,
        0.0,
        0.0,
        0.0,
        0.0,
        0.0,
        0.0,
        0.0,
        0.0,
        0.0,
        0.0,
        0.0,
        0.0,
        0.0,
        0.0,
    ],
    [
        0.02958758547680685,
        0.0,
        0.08876275643042054,
        0.0,
        0.0,
        0.0,
        0.0,
        0.0,
        0.0,
        0.0,
        0.0,
        0.0,
        0.0,
        0.0,
        0.0,
        0.0,
    ],
    [
        0.2413651341592667,
        0.0,
        -0.8845494793282861,
        0.924834003261792,
        0.0,
        0.0,
        0.0,
        0.0,
        0.0,
        0.0,
        0.0,
        0.0,
        0.0,
        0.0,
        0.0,
        0.0,
    ],
    [
        0.037037037037037035,
        0.0,
        0.0,
        0.17082860872947386,
        0.12546768756682242,
        0.0,
        0.0,
        0.0,
        0.0,
        0.0,
        0.0,
        0.0,
        0.0,
        0.0,
        0.0,
        0.0,
    ],
    [
        0.037109375,
        0.0,
        0.0,
        0.17025221101954405,
        0.06021653898045596,
        -0.017578125,
        0.0,
        0.0,
        0.0,
        0.0,
        0.0,
        0.0,
        0.0,
        0.0,
        0.0,
        0.0,
    ],
    [
        0.03709200011850479,
        0.0,
        0.0,
        0.17038392571223998,
        0.10726203044637328,
        -0.015319437748624402,
        0.008273789163814023,
        0.0,
        0.0,
        0.0,
        0.0,
        0.0,
        0.0,
        0.0,
        0.0,
        0.0,
    ],
    [
        0.6241109587160757,
        0.0,
        0.0,
        -3.3608926294469414,
        -0.868219346841726,
        27.59209969944671,
        20.154067550477894,
        -43.48988418106996,
        0.0,
        0.0,
        0.0,
        0.0,
        0.0,
        0.0,
        0.0,
        0.0,
    ],
    [
        0.47766253643826434,
        0.0,
        0.0,
        -2.4881146199716677,
        -0.590290826836843,
        21.230051448181193,
        15.279233632882423,
        -33.28821096898486,
        -0.020331201708508627,
        0.0,
        0.0,
        0.0,
        0.0,
        0.0,
        0.0,
        0.0,
    ],
    [
        -0.9371424300859873,
        0.0,
        0.0,
        5.186372428844064,
        1.0914373489967295,
        -8.149787010746927,
        -18.52006565999696,
        22.739487099350505,
        2.4936055526796523,
        -3.0467644718982196,
        0.0,
        0.0,
        0.0,
        0.0,
        0.0,
        0.0,
    ],
    [
        2.273310147516538,
        0.0,
        0.0,
        -10.53449546673725,
        -2.0008720582248625,
        -17.9589318631188,
        27.94888452941996,
        -2.8589982771350235,
        -8.87285693353063,
        12.360567175794303,
        0.6433927460157636,
        0.0,
        0.0,
        0.0,
        0.0,
        0.0,
    ],
    [
        0.054293734116568765,
        0.0,
        0.0,
        0.0,
        0.0,
        4.450312892752409,
        1.8915178993145003,
        -5.801203960010585,
        0.3111643669578199,
        -0.1521609496625161,
        0.20136540080403034,
        0.04471061572777259,
        0.0,
        0.0,
        0.0,
        0.0,
    ],
    [
        0.056167502283047954,
        0.0,
        0.0,
        0.0,
        0.0,
        0.0,
        0.25350021021662483,
        -0.2462390374708025,
        -0.12419142326381637,
        0.15329179827876568,
        0.00820105229563469,
        0.007567897660545699,
        -0.008298,
        0.0,
        0.0,
        0.0,
    ],
    [
        0.03183464816350214,
        0.0,
        0.0,
        0.0,
        0.0,
        0.028300909672366776,
        0.053541988307438566,
        -0.05492374857139099,
        0.0,
        0.0,
        -0.00010834732869724932,
        0.0003825710908356584,
        -0.00034046500868740456,
        0.1413124436746325,
        0.0,
        0.0,
    ],
    [
        -0.42889630158379194,
        0.0,
        0.0,
        0.0,
        0.0,
        -4.697621415361164,
        7.683421196062599,
        4.06898981839711,
        0.3567271874552811,
        0.0,
        0.0,
        0.0,
        -0.0013990241651590145,
        2.9475147891527724,
        -9.15095847217987,
        0.0,
    ],
];
/// Weights b_i of the 8th-order solution (stages 0–11): row 12 of A.
pub(super) const B: [f64; 12] = {
    let mut b = [0.0; 12];
    let mut j = 0;
    while j < 12 {
        b[j] = A[12][j];
        j += 1;
    }
    b
};
/// Error weights of the 5th-order (E5) and 3rd-order (E3) embedded estimates (stages 0–11).
pub(super) const E5: [f64; 12] = [
    0.01312004499419488,
    0.0,
    0.0,
    0.0,
    0.0,
    -1.2251564463762044,
    -0.4957589496572502,
    1.6643771824549864,
    -0.35032884874997366,
    0.3341791187130175,
    0.08192320648511571,
    -0.022355307863886294,
];
pub(super) const E3: [f64; 12] = [
    -0.18980075407240762,
    0.0,
    0.0,
    0.0,
    0.0,
    4.450312892752409,
    1.8915178993145003,
    -5.801203960010585,
    -0.4226823213237919,
    -0.1521609496625161,
    0.20136540080403034,
    0.02265179219836082,
];
/// The continuous extension's rows d_4..d_7 over the 16 stages.
pub(super) const D: [[f64; 16]; 4] = [
    [
        -8.428938276109013,
        0.0,
        0.0,
        0.0,
        0.0,
        0.5667149535193777,
        -3.0689499459498917,
        2.38466765651207,
        2.117034582445028,
        -0.871391583777973,
        2.2404374302607883,
        0.6315787787694688,
        -0.08899033645133331,
        18.148505520854727,
        -9.194632392478356,
        -4.436036387594894,
    ],
    [
        10.427508642579134,
        0.0,
        0.0,
        0.0,
        0.0,
        242.28349177525817,
        165.20045171727028,
        -374.5467547226902,
        -22.113666853125306,
        7.733432668472264,
        -30.674084731089398,
        -9.332130526430229,
        15.697238121770845,
        -31.139403219565178,
        -9.35292435884448,
        35.81684148639408,
    ],
    [
        19.985053242002433,
        0.0,
        0.0,
        0.0,
        0.0,
        -387.0373087493518,
        -189.17813819516758,
        527.8081592054236,
        -11.57390253995963,
        6.8812326946963,
        -1.0006050966910838,
        0.7777137798053443,
        -2.778205752353508,
        -60.19669523126412,
        84.32040550667716,
        11.99229113618279,
    ],
    [
        -25.69393346270375,
        0.0,
        0.0,
        0.0,
        0.0,
        -154.18974869023643,
        -231.5293791760455,
        357.6391179106141,
        93.40532418362432,
        -37.45832313645163,
        104.0996495089623,
        29.8402934266605,
        -43.53345659001114,
        96.32455395918828,
        -39.17726167561544,
        -149.72683625798564,
    ],
];

/// Nonzero a_ij of the interpolant's extra stages 13–15 (stages 1–11 are written out in
/// `step_dop853`).
const NZ_EXTRA: [&[usize]; 3] = [
    &[0, 6, 7, 8, 9, 10, 11, 12],
    &[0, 5, 6, 7, 10, 11, 12, 13],
    &[0, 5, 6, 7, 8, 12, 13, 14],
];

/// Extra stage `st`'s (13–15) argument x + h Σ_j a_st,j k_j on the first n components.
#[inline(always)]
fn stage_state<const N: usize>(
    x: &[f64; N],
    h: f64,
    k: &[[f64; N]; STAGES],
    st: usize,
    n: usize,
) -> [f64; N] {
    let mut terms = [(0.0, &k[0]); 8];
    let nz = NZ_EXTRA[st - 13];
    for (slot, &j) in terms.iter_mut().zip(nz) {
        *slot = (A[st][j], &k[j]);
    }
    let mut ys = *x;
    combine_into(&mut ys, x, h, &terms[..nz.len()], n);
    ys
}

impl Integrator {
    /// One accepted DOP853 step (see [`Integrator::step`]); the interpolant is left pending.
    #[allow(clippy::too_many_arguments)]
    pub(super) fn step_dop853<const N: usize, const W: usize>(
        &mut self,
        f: &mut impl FnMut(f64, &[f64; N], &mut [f64; N], bool) -> bool,
        t: f64,
        x: &[f64; N],
        t_limit: f64,
        (rtol, atol, h_max): (f64, f64, f64),
        dense: &mut Dense<N>,
    ) -> Result<(f64, [f64; N]), StepError> {
        let (q_from, q_unit) = self.quadratures;
        let n = const {
            if W < N {
                W
            } else {
                N
            }
        };
        let h_min = 1e-14 * (1.0 + t.abs());
        let k = &mut **dense.k.get_or_insert_with(|| Box::new([[0.0; N]; STAGES]));
        k[0] = self.first_stage(f, t, x)?;
        let mut h = self.h_next.min(h_max);
        loop {
            let (h_landing, t1) = landing(t, h, t_limit);
            h = h_landing;
            self.evaluations += 12;
            // Each stage written out with its nonzero weights (constant indices: the loops over
            // the components unroll and vectorize; a runtime list of terms cost 40 % more).
            macro_rules! stage {
                ($st:literal, $j0:literal $(, $j:literal)*) => {{
                    let mut ys = *x;
                    for i in 0..n {
                        ys[i] = x[i] + h * (A[$st][$j0] * k[$j0][i] $(+ A[$st][$j] * k[$j][i])*);
                    }
                    k[$st] = Self::eval(f, t + C[$st] * h, &ys, false)?;
                }};
            }
            stage!(1, 0);
            stage!(2, 0, 1);
            stage!(3, 0, 2);
            stage!(4, 0, 2, 3);
            stage!(5, 0, 3, 4);
            stage!(6, 0, 3, 4, 5);
            stage!(7, 0, 3, 4, 5, 6);
            stage!(8, 0, 3, 4, 5, 6, 7);
            stage!(9, 0, 3, 4, 5, 6, 7, 8);
            stage!(10, 0, 3, 4, 5, 6, 7, 8, 9);
            stage!(11, 0, 3, 4, 5, 6, 7, 8, 9, 10);
            let mut y = *x;
            let (mut e5, mut e3) = (0.0, 0.0);
            for i in 0..n {
                // b, E5 and E3 vanish on stages 1–4.
                let w = |c: &[f64; 12]| {
                    c[0] * k[0][i]
                        + c[5] * k[5][i]
                        + c[6] * k[6][i]
                        + c[7] * k[7][i]
                        + c[8] * k[8][i]
                        + c[9] * k[9][i]
                        + c[10] * k[10][i]
                        + c[11] * k[11][i]
                };
                let (b, d5, d3) = (w(&B), w(&E5), w(&E3));
                y[i] = x[i] + h * b;
                let a = if i < q_from { atol } else { atol * q_unit };
                let sc = a + rtol * x[i].abs().max(y[i].abs());
                e5 += (d5 / sc) * (d5 / sc);
                e3 += (d3 / sc) * (d3 / sc);
            }
            // Hairer's combination of the two estimates: h e5² / sqrt(N (e5² + 0.01 e3²)).
            let den = e5 + 0.01 * e3;
            let err = if den > 0.0 {
                h * e5 / (den * N as f64).sqrt()
            } else {
                0.0
            };
            if !err.is_finite() {
                return Err(StepError::FlowFailed);
            }
            let fac = if err == 0.0 {
                FAC_MAX
            } else {
                (0.9 * err.powf(-0.125)).clamp(FAC_MIN, FAC_MAX)
            };
            if err <= 1.0 {
                let k12 = Self::eval(f, t1, &y, true)?;
                if !k12.iter().all(|v| v.is_finite()) {
                    return Err(StepError::FlowFailed);
                }
                k[12] = k12;
                self.h_next = (h * fac).min(h_max);
                let c = &mut dense.c;
                c[0] = *x;
                for i in 0..N {
                    let dy = y[i] - x[i];
                    c[1][i] = dy;
                    c[2][i] = h * k[0][i] - dy;
                    c[3][i] = 2.0 * dy - h * (k12[i] + k[0][i]);
                }
                if N <= FSAL_MAX {
                    let c = self.fsal.get_or_insert(Fsal {
                        t: t1,
                        x: [0.0; FSAL_MAX],
                        k: [0.0; FSAL_MAX],
                    });
                    c.t = t1;
                    c.x[..N].copy_from_slice(&y);
                    c.k[..N].copy_from_slice(&k12);
                }
                (dense.t0, dense.h, dense.rows, dense.pending) = (t, h, 8, true);
                return Ok((t1, y));
            }
            h *= fac.min(1.0);
            if h < h_min {
                return Err(StepError::StepTooSmall);
            }
        }
    }

    /// Completes a DOP853 step's interpolant: its three extra stages (with `f` the step's flow;
    /// not an end-of-step evaluation) and rows 4–7. Does nothing for a complete one.
    pub fn complete_dense<const N: usize>(
        &mut self,
        f: &mut impl FnMut(f64, &[f64; N], &mut [f64; N], bool) -> bool,
        dense: &mut Dense<N>,
    ) -> Result<(), StepError> {
        if !dense.pending {
            return Ok(());
        }
        let (t, h, x) = (dense.t0, dense.h, dense.c[0]);
        let k = dense
            .k
            .as_mut()
            .expect("a pending interpolant keeps its stages");
        self.evaluations += 3;
        for st in 13..STAGES {
            let ys = stage_state(&x, h, k, st, N);
            k[st] = Self::eval(f, t + C[st] * h, &ys, false)?;
        }
        for r in 0..4 {
            for i in 0..N {
                let mut v = 0.0;
                for (j, kj) in k.iter().enumerate() {
                    v += D[r][j] * kj[i];
                }
                dense.c[4 + r][i] = h * v;
            }
        }
        dense.pending = false;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::hybrid::integrator::Method;

    fn oscillator(_t: f64, x: &[f64; 2], dx: &mut [f64; 2], _at_end: bool) -> bool {
        dx[0] = x[1];
        dx[1] = -x[0];
        true
    }

    /// Order 8: the error falls by ~10^(8/9) per decade of tolerance at far fewer evaluations
    /// than DOPRI5; the completed interpolant is 7th-order accurate inside the steps.
    #[test]
    fn dop853_meets_tolerance_with_fewer_evaluations_and_its_interpolant_is_accurate() {
        for tol in [1e-6, 1e-8, 1e-10] {
            let run = |method| {
                let mut integ = Integrator::new(method);
                let (mut t, mut x) = (0.0, [1.0, 0.0]);
                let mut worst_dense = 0.0f64;
                while t < 10.0 {
                    let mut d = Dense::default();
                    let (t1, x1) = integ.step(&mut oscillator, t, &x, 10.0, &mut d, 2).unwrap();
                    integ.complete_dense(&mut oscillator, &mut d).unwrap();
                    for s in [0.13, 0.5, 0.91] {
                        let tm = t + s * (t1 - t);
                        let y = d.eval(tm);
                        worst_dense = worst_dense.max((y[0] - tm.cos()).abs());
                    }
                    (t, x) = (t1, x1);
                }
                ((x[0] - 10f64.cos()).abs(), worst_dense, integ.evaluations)
            };
            let (err8, dense8, evals8) = run(Method::Dop853 {
                rtol: tol,
                atol: 0.01 * tol,
                h_max: 1.0,
            });
            let (err5, _, evals5) = run(Method::Dopri5 {
                rtol: tol,
                atol: 0.01 * tol,
                h_max: 1.0,
            });
            assert!(err8 < 20.0 * tol, "tol {tol}: error {err8:e}");
            assert!(
                dense8 < 50.0 * tol,
                "tol {tol}: interpolant error {dense8:e}"
            );
            assert!(
                evals8 < evals5,
                "tol {tol}: {evals8} vs {evals5} evaluations"
            );
            if tol <= 1e-8 {
                assert!(
                    2 * evals8 < evals5,
                    "tol {tol}: {evals8} vs {evals5} evaluations"
                );
            }
            let _ = err5;
        }
    }
}
