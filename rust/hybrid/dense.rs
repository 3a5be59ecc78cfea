//! Dense output of one accepted step: the interpolant x(t) on [t0, t0 + h] that event location
//! and the total-variation quadrature read.
//!
//! Two forms. The nested form of Hairer's continuous extensions,
//! x(t0 + s h) = r0 + s (r1 + (1 − s)(r2 + s (r3 + (1 − s)(r4 + …)))), with 5 rows for DOPRI5's
//! 4th-order extension and 8 for DOP853's 7th-order one; and RK4's cubic Hermite
//! (y0, y1, h f0, h f1).

/// Most rows of an interpolant (DOP853: y0 and its seven coefficient rows).
pub const MAX_ROWS: usize = 8;

/// Stages a DOP853 step keeps for completing its interpolant on demand.
pub const STAGES: usize = 16;

/// Dense output of one accepted step on [t0, t0 + h].
#[derive(Clone, Debug)]
pub struct Dense<const N: usize> {
    pub t0: f64,
    pub h: f64,
    /// The rows of the form (Hermite: y0, y1, h f0, h f1).
    pub(super) c: [[f64; N]; MAX_ROWS],
    /// Rows in use of the nested form (0: Hermite).
    pub(super) rows: usize,
    /// DOP853: rows 4–7 wait for the three extra stages ([`Dense::is_complete`]).
    pub(super) pending: bool,
    /// DOP853: the step's stages k_0..k_12 (k_12 at the end) and, once completed, k_13..k_15
    /// (allocated by the first DOP853 step: zeroing them for every DOPRI5 control step cost
    /// the compass task 1 % of its instructions).
    pub(super) k: Option<Box<[[f64; N]; STAGES]>>,
}

impl<const N: usize> Default for Dense<N> {
    fn default() -> Self {
        Self {
            t0: 0.0,
            h: 0.0,
            c: [[0.0; N]; MAX_ROWS],
            rows: 5,
            pending: false,
            k: None,
        }
    }
}

impl<const N: usize> Dense<N> {
    /// Whether the interpolant can be evaluated (a DOP853 step's waits for
    /// [`crate::hybrid::integrator::Integrator::complete_dense`]).
    pub fn is_complete(&self) -> bool {
        !self.pending
    }

    /// x(t) on the step, t ∈ [t0, t0 + h].
    pub fn eval(&self, t: f64) -> [f64; N] {
        debug_assert!(!self.pending, "interpolant not completed");
        let s = (t - self.t0) / self.h;
        let mut y = [0.0; N];
        let c = &self.c;
        match self.rows {
            0 => {
                let (s2, s3) = (s * s, s * s * s);
                let h00 = 2.0 * s3 - 3.0 * s2 + 1.0;
                let h10 = s3 - 2.0 * s2 + s;
                let h01 = -2.0 * s3 + 3.0 * s2;
                let h11 = s3 - s2;
                for i in 0..N {
                    y[i] = h00 * c[0][i] + h01 * c[1][i] + h10 * c[2][i] + h11 * c[3][i];
                }
            }
            5 => {
                let s1 = 1.0 - s;
                for i in 0..N {
                    y[i] = c[0][i] + s * (c[1][i] + s1 * (c[2][i] + s * (c[3][i] + s1 * c[4][i])));
                }
            }
            _ => {
                for (i, v) in y.iter_mut().enumerate() {
                    *v = self.nested(i, s);
                }
            }
        }
        y
    }

    /// The cubic Hermite of the step's ends at t: the nested form's first four rows, which a
    /// DOP853 step has before its interpolant is completed (and DOPRI5's has too).
    pub fn eval_cubic(&self, t: f64) -> [f64; N] {
        debug_assert!(self.rows >= 4);
        let s = (t - self.t0) / self.h;
        let s1 = 1.0 - s;
        let c = &self.c;
        std::array::from_fn(|i| c[0][i] + s * (c[1][i] + s1 * (c[2][i] + s * c[3][i])))
    }

    /// Component i of the nested form at s.
    fn nested(&self, i: usize, s: f64) -> f64 {
        let r = self.rows;
        let mut acc = self.c[r - 1][i];
        for j in (0..r - 1).rev() {
            acc = self.c[j][i] + if j % 2 == 0 { s } else { 1.0 - s } * acc;
        }
        acc
    }

    /// Component i of x(t) (what [`Dense::eval`] gives for it).
    fn eval_component(&self, i: usize, t: f64) -> f64 {
        let s = (t - self.t0) / self.h;
        let c = &self.c;
        match self.rows {
            0 => {
                let (s2, s3) = (s * s, s * s * s);
                (2.0 * s3 - 3.0 * s2 + 1.0) * c[0][i]
                    + (-2.0 * s3 + 3.0 * s2) * c[1][i]
                    + (s3 - 2.0 * s2 + s) * c[2][i]
                    + (s3 - s2) * c[3][i]
            }
            5 => {
                let s1 = 1.0 - s;
                c[0][i] + s * (c[1][i] + s1 * (c[2][i] + s * (c[3][i] + s1 * c[4][i])))
            }
            _ => self.nested(i, s),
        }
    }

    /// Monomial coefficients in s = (t − t0)/h of component i's interpolant, lowest first.
    fn monomials(&self, i: usize) -> [f64; MAX_ROWS] {
        let c = |r: usize| self.c[r][i];
        let mut m = [0.0; MAX_ROWS];
        if self.rows == 0 {
            // h00 c0 + h01 c1 + h10 c2 + h11 c3 expanded.
            let (c0, c1, c2, c3) = (c(0), c(1), c(2), c(3));
            m[0] = c0;
            m[1] = c2;
            m[2] = -3.0 * c0 + 3.0 * c1 - 2.0 * c2 - c3;
            m[3] = 2.0 * c0 - 2.0 * c1 + c2 + c3;
            return m;
        }
        if self.rows == 5 {
            // c0 + s (c1 + (1 − s)(c2 + s (c3 + (1 − s) c4))) expanded.
            let (c0, c1, c2, c3, c4) = (c(0), c(1), c(2), c(3), c(4));
            m[..5].copy_from_slice(&[c0, c1 + c2, c3 + c4 - c2, -(c3 + 2.0 * c4), c4]);
            return m;
        }
        // Horner on polynomials: p ← c_j + (s or 1 − s) p, innermost row first.
        let r = self.rows;
        m[0] = c(r - 1);
        for j in (0..r - 1).rev() {
            let mut next = [0.0; MAX_ROWS];
            for d in 0..MAX_ROWS - 1 {
                if j % 2 == 0 {
                    next[d + 1] += m[d]; // s p
                } else {
                    next[d] += m[d]; // (1 − s) p
                    next[d + 1] -= m[d];
                }
            }
            next[0] += c(j);
            m = next;
        }
        m
    }

    /// The total variation over [ta, tb] ⊆ [t0, t0 + h] of component i, which is xa at ta and
    /// xb at tb: |xb − xa| plus the excursions to the interpolant's extrema between them, the
    /// roots of its derivative (bracketed on a grid of 8 and bisected):
    /// Σ |x(e_{k+1}) − x(e_k)| over ta, the extrema, tb.
    pub fn variation(&self, i: usize, ta: f64, xa: f64, tb: f64, xb: f64) -> f64 {
        const GRID: usize = 8;
        let m = self.monomials(i);
        if m[1..].iter().all(|c| *c == 0.0) {
            // A constant interpolant (a still decorator's work): nothing to search.
            return (xb - xa).abs();
        }
        // The derivative's coefficients (degree ≤ 6).
        let dm: [f64; MAX_ROWS - 1] = std::array::from_fn(|p| (p + 1) as f64 * m[p + 1]);
        let degree = if self.rows == 8 { MAX_ROWS - 1 } else { 4 };
        if degree == 4 {
            // The cubic derivative's Bernstein coefficients on [0, 1]: of one strict sign, it
            // has no root on the step (convex hull), the common case, at a fifth of the grid's
            // cost (the stepper env's cycles: the variation was 2.7 % of their instructions).
            let [a0, a1, a2, a3, ..] = dm;
            let b = [
                a0,
                a0 + a1 / 3.0,
                a0 + (2.0 * a1 + a2) / 3.0,
                a0 + a1 + a2 + a3,
            ];
            if b.iter().all(|v| *v > 0.0) || b.iter().all(|v| *v < 0.0) {
                return (xb - xa).abs();
            }
        }
        let slope = |s: f64| dm[..degree].iter().rev().fold(0.0, |d, c| d * s + c);
        let (sa, sb) = ((ta - self.t0) / self.h, (tb - self.t0) / self.h);
        let mut total = 0.0;
        let mut x_prev = xa;
        let mut lo = sa;
        let mut d_lo = slope(lo);
        for k in 1..=GRID {
            let hi = sa + (sb - sa) * k as f64 / GRID as f64;
            let d_hi = slope(hi);
            // A point between ta and tb that is no extremum leaves the sum as it was: only
            // a missed extremum would cost. A zero of the slope on the grid is one.
            if d_hi == 0.0 && k < GRID {
                let xe = self.eval_component(i, self.t0 + hi * self.h);
                total += (xe - x_prev).abs();
                x_prev = xe;
            } else if (d_lo > 0.0 && d_hi < 0.0) || (d_lo < 0.0 && d_hi > 0.0) {
                // Bisected to 2⁻²⁴ of the cell (h/8): the extremum's value is then off by
                // ~x''·(2⁻²⁷ h)²/2, far below the integration error.
                let (mut a, mut b) = (lo, hi);
                for _ in 0..24 {
                    let mid = 0.5 * (a + b);
                    if (slope(mid) > 0.0) == (d_lo > 0.0) {
                        a = mid;
                    } else {
                        b = mid;
                    }
                }
                let xe = self.eval_component(i, self.t0 + 0.5 * (a + b) * self.h);
                total += (xe - x_prev).abs();
                x_prev = xe;
            }
            lo = hi;
            d_lo = d_hi;
        }
        total + (xb - x_prev).abs()
    }

    /// A DOP853 step whose interpolant is still pending: whether component i's derivative has
    /// one strict sign at all 13 stages (then its variation over the step is |Δx_i| without
    /// the interpolant). `false` for every other step.
    pub fn monotone_by_stages(&self, i: usize) -> bool {
        let Some(k) = self.k.as_ref().filter(|_| self.pending) else {
            return false;
        };
        let (pos, neg) = k[..13]
            .iter()
            .fold((true, true), |(p, n), k| (p && k[i] > 0.0, n && k[i] < 0.0));
        pos || neg
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The monomial expansion reproduces the nested and Hermite forms, and the variation of a
    /// known polynomial counts its excursion.
    #[test]
    fn monomials_match_the_forms_and_variation_counts_extrema() {
        let mut d = Dense::<1> {
            t0: 1.0,
            h: 0.5,
            ..Dense::default()
        };
        for rows in [0, 5, 8] {
            d.rows = rows;
            for (j, row) in d.c.iter_mut().enumerate() {
                row[0] = 0.3 * (j as f64 + 1.0) * if j % 3 == 0 { -1.0 } else { 1.0 };
            }
            let m = d.monomials(0);
            for s in [0.0, 0.2, 0.55, 1.0] {
                let p: f64 = m.iter().rev().fold(0.0, |a, c| a * s + c);
                let direct = d.eval_component(0, 1.0 + 0.5 * s);
                assert!((p - direct).abs() < 1e-12, "rows {rows}: {p} vs {direct}");
                assert_eq!(d.eval(1.0 + 0.5 * s)[0], direct);
            }
        }
        // x(s) = s (1 − s) (5-row form: r1 = 0, r2 = 1): up 1/4, back down.
        d.rows = 5;
        d.c = [[0.0]; MAX_ROWS];
        d.c[2][0] = 1.0;
        let tv = d.variation(0, 1.0, 0.0, 1.5, 0.0);
        assert!((tv - 0.5).abs() < 1e-15, "{tv}");
        assert_eq!(
            d.variation(0, 1.0, 0.0, 1.2, d.eval(1.2)[0]),
            d.eval(1.2)[0]
        );
    }
}
