//! Gaussian elimination with partial pivoting for the contact solves' small dense systems
//! (2 × 2 to 4 × 4), at a compile-time size: the loops unroll, without bounds checks.

/// P A = L U of an M × M matrix: L's multipliers below the diagonal, U on and above it, and
/// the row exchanged with row k at step k.
#[derive(Clone, Copy, Debug)]
pub struct Lu<const M: usize> {
    lu: [[f64; M]; M],
    swaps: [usize; M],
}

impl<const M: usize> Lu<M> {
    /// `None`: a zero or non-finite pivot (singular, or not a number).
    #[inline(always)]
    pub fn factor(mut a: [[f64; M]; M]) -> Option<Self> {
        let mut swaps = [0; M];
        for col in 0..M {
            let mut piv = col;
            for row in col + 1..M {
                if a[row][col].abs() > a[piv][col].abs() {
                    piv = row;
                }
            }
            let p = a[piv][col];
            if p == 0.0 || !p.is_finite() {
                return None;
            }
            a.swap(col, piv);
            swaps[col] = piv;
            for row in col + 1..M {
                let f = a[row][col] / p;
                a[row][col] = f;
                for c in col + 1..M {
                    a[row][c] -= f * a[col][c];
                }
            }
        }
        Some(Self { lu: a, swaps })
    }

    /// A⁻¹ b.
    #[inline(always)]
    pub fn solve(&self, mut b: [f64; M]) -> [f64; M] {
        let a = &self.lu;
        for (k, &s) in self.swaps.iter().enumerate() {
            b.swap(k, s);
        }
        for i in 1..M {
            for j in 0..i {
                b[i] -= a[i][j] * b[j];
            }
        }
        for i in (0..M).rev() {
            for j in i + 1..M {
                b[i] -= a[i][j] * b[j];
            }
            b[i] /= a[i][i];
        }
        b
    }
}

/// Solves the leading m × m block of G x = rhs (m ≤ W ≤ 4; rhs becomes x), dispatched to a
/// compile-time size. `None`: singular.
#[inline]
pub fn solve_leading<const W: usize>(
    g: &[[f64; W]; W],
    rhs: &mut [f64; W],
    m: usize,
) -> Option<()> {
    fn block<const M: usize, const W: usize>(g: &[[f64; W]; W], rhs: &mut [f64; W]) -> Option<()> {
        let lu = Lu::<M>::factor(std::array::from_fn(|i| std::array::from_fn(|j| g[i][j])))?;
        let x = lu.solve(std::array::from_fn(|i| rhs[i]));
        rhs[..M].copy_from_slice(&x);
        Some(())
    }
    match m {
        0 => Some(()),
        1 => block::<1, W>(g, rhs),
        2 => block::<2, W>(g, rhs),
        3 => block::<3, W>(g, rhs),
        _ => block::<4, W>(g, rhs),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Against the residual, on matrices that need pivoting (a zero leading entry) and not.
    #[test]
    fn solves_with_pivoting() {
        let a = [
            [0.0, 2.0, 1.0, -1.0],
            [3.0, 1.0, 0.5, 2.0],
            [1.0, -1.0, 4.0, 0.0],
            [2.0, 0.0, 1.0, 5.0],
        ];
        let b = [1.0, -2.0, 0.5, 3.0];
        let x = Lu::factor(a).unwrap().solve(b);
        for i in 0..4 {
            let r: f64 = (0..4).map(|j| a[i][j] * x[j]).sum::<f64>() - b[i];
            assert!(r.abs() < 1e-14, "row {i}: residual {r}");
        }
        let mut rhs = b;
        solve_leading(&a, &mut rhs, 2).unwrap();
        let (a2, b2) = ([[0.0, 2.0], [3.0, 1.0]], [1.0, -2.0]);
        assert_eq!(&rhs[..2], &Lu::factor(a2).unwrap().solve(b2)[..]);
        assert_eq!(&rhs[2..], &b[2..]);
    }

    #[test]
    fn singular_and_non_finite_pivots_are_none() {
        assert!(Lu::factor([[1.0, 2.0], [2.0, 4.0]]).is_none());
        assert!(Lu::factor([[f64::NAN, 0.0], [0.0, 1.0]]).is_none());
        assert!(Lu::factor([[0.0, 0.0], [0.0, 1.0]]).is_none());
    }
}
