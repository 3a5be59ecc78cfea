//! The contact system of MODEL.md §2–3 in foot A's slope frame: the sliding and double-support
//! modes' fast path.
//!
//! Foot A is the origin of the coordinates, so with its position written along and across the
//! slope, z = (s_A, h_A, θ1, θ2) and q_f = T z (T = diag(R, I), R = [t n]), its constraint rows
//! are unit rows: a foot A on the ground fixes ḧ_A (and s̈_A when it sticks), and its force
//! enters only rows s_A and h_A of Tᵀ(A q̈_f − Wᵀλ − r) = 0. Those rows are set aside (a
//! sliding foot A leaves their combination row_s + μσ row_h, in which its force cancels) and
//! give λ_A afterwards. What remains are the free accelerations, foot B's forces, the kept
//! dynamic rows and foot B's constraint rows: an n × n system, n = 3–5 in the modes the flow
//! takes here, in place of the Schur complement's 4 × 4 Cholesky factorization, five solves
//! with it and an m × m system on top (measured on the default training env, which slides
//! most of the time: about as many instructions, 9 % less wall time). The same equations,
//! solved in another order: checked against the 8 × 8 system of `contact.rs` in every contact
//! state, for every mount, with nonzero constraint right-hand sides (the impulsive maps' form).

use nalgebra::{Matrix4, RowVector4, Vector2, Vector4};

use super::contact::{Contact, ContactSolution};
use super::dynamics::Ground;

/// Largest system: foot A off, foot B sticking (four accelerations, two forces).
const N_MAX: usize = 6;

/// Solves A q̈_f − Σ Wᵀλ = r, J_c q̈_f = b for contact states `feet` in foot A's slope frame.
/// `a`: the first block (D_ff, or D_ff + e_k D_3f with a leg mount); `rows_b` = (J_t, J_n) of
/// foot B over q_f (foot A's are t and n on the anchor coordinates); `b[k]` = the right-hand
/// sides (t, n) of foot k's rows. `None`: singular (a zero pivot).
#[inline(always)]
pub fn solve_anchored(
    a: &Matrix4<f64>,
    ground: &Ground,
    rows_b: &[RowVector4<f64>; 2],
    feet: [Contact; 2],
    mu: f64,
    r: &Vector4<f64>,
    b: &[[f64; 2]; 2],
) -> Option<ContactSolution> {
    let (t, n) = (&ground.t, &ground.n);
    // Ã = Tᵀ A T and r̃ = Tᵀ r.
    let mut left = [[0.0; 4]; 4];
    for c in 0..4 {
        left[0][c] = t[0] * a[(0, c)] + t[1] * a[(1, c)];
        left[1][c] = n[0] * a[(0, c)] + n[1] * a[(1, c)];
        left[2][c] = a[(2, c)];
        left[3][c] = a[(3, c)];
    }
    let at: [[f64; 4]; 4] = std::array::from_fn(|i| {
        let row = &left[i];
        [
            row[0] * t[0] + row[1] * t[1],
            row[0] * n[0] + row[1] * n[1],
            row[2],
            row[3],
        ]
    });
    let rt = [
        t[0] * r[0] + t[1] * r[1],
        n[0] * r[0] + n[1] * r[1],
        r[2],
        r[3],
    ];
    // Foot B's rows over z.
    let jb: [[f64; 4]; 2] = rows_b.map(|j| {
        [
            j[0] * t[0] + j[1] * t[1],
            j[0] * n[0] + j[1] * n[1],
            j[2],
            j[3],
        ]
    });
    // Foot A: its fixed accelerations (b_A) and the free ones. The kept dynamic rows are the
    // free coordinates' rows, row s being row_s + μσ row_h when foot A slides (σ = 0 off).
    let mut z = [0.0; 4];
    let (free, n_free, sigma_a): ([usize; 4], usize, f64) = match feet[0] {
        Contact::Off => ([0, 1, 2, 3], 4, 0.0),
        Contact::Stick => {
            (z[0], z[1]) = (b[0][0], b[0][1]);
            ([2, 3, 0, 0], 2, 0.0)
        }
        Contact::Slide(s) => {
            z[1] = b[0][1];
            ([0, 2, 3, 0], 3, mu * f64::from(s))
        }
    };
    let free = &free[..n_free];
    // Foot B: force directions over z, constraint rows and their right-hand sides.
    let mut forces = [[0.0; 4]; 2];
    let mut cons = [([0.0; 4], 0.0); 2];
    let n_b = match feet[1] {
        Contact::Off => 0,
        Contact::Stick => {
            forces = jb;
            cons = [(jb[0], b[1][0]), (jb[1], b[1][1])];
            2
        }
        Contact::Slide(s) => {
            let ms = mu * f64::from(s);
            forces[0] = std::array::from_fn(|c| jb[1][c] - ms * jb[0][c]);
            cons[0] = (jb[1], b[1][1]);
            1
        }
    };
    let dim = n_free + n_b;
    debug_assert!(dim <= N_MAX);
    let fixed_part = |row: &[f64; 4]| (0..4).map(|c| row[c] * z[c]).sum::<f64>();
    let mut m = [[0.0; N_MAX]; N_MAX];
    let mut rhs = [0.0; N_MAX];
    for (e, &i) in free.iter().enumerate() {
        let w = if i == 0 { sigma_a } else { 0.0 };
        let row: [f64; 4] = std::array::from_fn(|c| at[i][c] + w * at[1][c]);
        for (j, &c) in free.iter().enumerate() {
            m[e][j] = row[c];
        }
        for f in 0..n_b {
            m[e][n_free + f] = -(forces[f][i] + w * forces[f][1]);
        }
        rhs[e] = rt[i] + w * rt[1] - fixed_part(&row);
    }
    for (f, (row, beta)) in cons[..n_b].iter().enumerate() {
        for (j, &c) in free.iter().enumerate() {
            m[n_free + f][j] = row[c];
        }
        rhs[n_free + f] = beta - fixed_part(row);
    }
    solve_dense(&mut m, &mut rhs, dim)?;
    for (j, &c) in free.iter().enumerate() {
        z[c] = rhs[j];
    }
    let lam_b = &rhs[n_free..dim];
    let mut lambda = [Vector2::zeros(); 2];
    match feet[1] {
        Contact::Off => {}
        Contact::Stick => lambda[1] = Vector2::new(lam_b[0], lam_b[1]),
        Contact::Slide(s) => lambda[1] = Vector2::new(-mu * f64::from(s) * lam_b[0], lam_b[0]),
    }
    // Foot A's force: what rows s and h leave, Ã_i z̈ − Σ W̃_i λ_B − r̃_i.
    let residual = |i: usize| {
        let mut v = -rt[i];
        for c in 0..4 {
            v += at[i][c] * z[c];
        }
        for (f, force) in forces[..n_b].iter().enumerate() {
            v -= force[i] * lam_b[f];
        }
        v
    };
    match feet[0] {
        Contact::Off => {}
        Contact::Stick => lambda[0] = Vector2::new(residual(0), residual(1)),
        Contact::Slide(_) => {
            let ln = residual(1);
            lambda[0] = Vector2::new(-sigma_a * ln, ln);
        }
    }
    let p = z[0] * t + z[1] * n;
    Some(ContactSolution {
        qdd_f: Vector4::new(p[0], p[1], z[2], z[3]),
        lambda,
    })
}

/// Gaussian elimination with partial pivoting on the leading `dim` × `dim` block (`rhs` becomes
/// the solution), dispatched to a compile-time size. `None`: a zero or non-finite pivot.
fn solve_dense(m: &mut [[f64; N_MAX]; N_MAX], rhs: &mut [f64; N_MAX], dim: usize) -> Option<()> {
    match dim {
        0 => Some(()),
        1 => solve_n::<1>(m, rhs),
        2 => solve_n::<2>(m, rhs),
        3 => solve_n::<3>(m, rhs),
        4 => solve_n::<4>(m, rhs),
        5 => solve_n::<5>(m, rhs),
        _ => solve_n::<6>(m, rhs),
    }
}

#[inline(always)]
fn solve_n<const M: usize>(m: &mut [[f64; N_MAX]; N_MAX], rhs: &mut [f64; N_MAX]) -> Option<()> {
    for col in 0..M {
        let mut piv = col;
        let mut best = m[col][col].abs();
        for row in col + 1..M {
            let v = m[row][col].abs();
            if v > best {
                (piv, best) = (row, v);
            }
        }
        if !(best > 0.0 && best.is_finite()) {
            return None;
        }
        if piv != col {
            m.swap(col, piv);
            rhs.swap(col, piv);
        }
        let inv = 1.0 / m[col][col];
        for row in col + 1..M {
            let f = m[row][col] * inv;
            for c in col + 1..M {
                m[row][c] -= f * m[col][c];
            }
            rhs[row] -= f * rhs[col];
        }
    }
    for row in (0..M).rev() {
        let mut v = rhs[row];
        for c in row + 1..M {
            v -= m[row][c] * rhs[c];
        }
        rhs[row] = v / m[row][row];
    }
    Some(())
}
