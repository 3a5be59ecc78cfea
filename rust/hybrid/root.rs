//! Guard crossing location on a bracket [t_lo, t_hi] with s(t_lo) > 0 ≥ s(t_hi): regula falsi
//! with the Anderson–Björck modification (when the same end is replaced twice in a row, the
//! value kept at the other end is scaled by m = 1 − s_new / s_replaced, or ½ if m ≤ 0;
//! Illinois always halves), and SUNDIALS' rule of keeping each trial point at least t_tol/2
//! inside the bracket, so that a secant point at an end closes the bracket on the next
//! evaluation. Evaluations per located crossing of the three tasks (a temporary counter here,
//! `examples/profile_step.rs` runs of 1024 envs × 50 steps, t_tol = 1e-11): compass
//! 12.3 → 4.9, stepladder impulse 15.1 → 8.7, decorator 15.3 → 5.4 (was Illinois with a
//! bisection fallback at the ends; the walker's force guards are ~0 near their roots with a
//! kink there, and one end never moved).

/// Returns the right end of the final bracket: a time at which s ≤ 0, within `t_tol` of the
/// crossing. `s` is evaluated on the step's interpolant, never by re-integrating.
pub fn find_crossing(
    mut s: impl FnMut(f64) -> f64,
    mut t_lo: f64,
    mut s_lo: f64,
    mut t_hi: f64,
    mut s_hi: f64,
    t_tol: f64,
) -> f64 {
    debug_assert!(s_lo > 0.0 && s_hi <= 0.0);
    // Which end was replaced last time (−1 lo, +1 hi): replacing it again scales the other.
    let mut side = 0i8;
    for _ in 0..200 {
        if t_hi - t_lo <= t_tol {
            break;
        }
        let mut t = (t_lo * s_hi - t_hi * s_lo) / (s_hi - s_lo);
        // At least t_tol/2 inside the bracket (as SUNDIALS' rootfinding): a secant point at
        // an end means that end is within t_tol of the crossing, and the probe half a
        // tolerance away closes the bracket. (Bisecting there instead cost up to 8 halvings
        // per crossing of the walker's slip guards, whose values are ~0 near the root.)
        let half = 0.5 * t_tol;
        if !t.is_finite() {
            t = 0.5 * (t_lo + t_hi);
        }
        t = t.clamp(t_lo + half, t_hi - half);
        let st = s(t);
        if st > 0.0 {
            if side == -1 {
                s_hi *= scale(st, s_lo);
            }
            t_lo = t;
            s_lo = st;
            side = -1;
        } else {
            if st == 0.0 {
                t_hi = t;
                break;
            }
            if side == 1 {
                s_lo *= scale(st, s_hi);
            }
            t_hi = t;
            s_hi = st;
            side = 1;
        }
    }
    t_hi
}

/// Anderson–Björck's factor for the retained end, from the new value and the value it replaces
/// (same sign).
#[inline]
fn scale(s_new: f64, s_replaced: f64) -> f64 {
    let m = 1.0 - s_new / s_replaced;
    if m > 0.0 {
        m
    } else {
        0.5
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// (root, evaluations) of `s` on [lo, hi] to `tol`.
    fn solve(s: impl Fn(f64) -> f64, lo: f64, hi: f64, tol: f64) -> (f64, usize) {
        let mut n = 0;
        let r = find_crossing(
            |t| {
                n += 1;
                s(t)
            },
            lo,
            s(lo),
            hi,
            s(hi),
            tol,
        );
        (r, n)
    }

    #[test]
    fn finds_cubic_root_to_tolerance() {
        let f = |t: f64| 0.3 - t * t * t;
        let (r, n) = solve(f, 0.0, 1.0, 1e-13);
        assert!((r - 0.3f64.cbrt()).abs() < 1e-12);
        assert!(f(r) <= 0.0);
        assert!(n <= 12, "{n} evaluations");
    }

    /// A force guard's shape near its crossing in a control step's bracket: linear on one side,
    /// a kink (slope × 50) on the other. The former Illinois-with-bisection took 56 evaluations.
    #[test]
    fn closes_the_bracket_at_a_kink() {
        let root = 0.011_922_128_837;
        let s = |t: f64| {
            if t < root {
                2e-4 * (root - t)
            } else {
                1e-2 * (root - t)
            }
        };
        let (r, n) = solve(s, 0.0, 0.02, 1e-11);
        assert!(
            s(r) <= 0.0 && r - root < 1e-11 && r >= root,
            "{r} vs {root}"
        );
        assert!(n <= 10, "{n} evaluations");
    }

    /// A root at the bracket's very end (a guard crossing right after the step began).
    #[test]
    fn root_at_an_end() {
        let s = |t: f64| 1e-9 - t - 40.0 * t * t;
        let (r, n) = solve(s, 0.0, 0.02, 1e-11);
        assert!((r - 1e-9).abs() <= 1e-11 && s(r) <= 0.0, "{r}");
        assert!(n <= 8, "{n} evaluations");
    }
}
