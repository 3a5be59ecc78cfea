//! The contact system of MODEL.md §2–3 in foot A's slope frame: the sliding and double-support
//! modes' fast path.
//!
//! Foot A is the origin of the coordinates, so with its position written along and across the
//! slope, z = (s_A, h_A, θ1, θ2) and q_f = T z (T = diag(R, I), R = [t n]), its constraint rows
//! are unit rows: a foot A on the ground fixes ḧ_A (and s̈_A when it sticks), and its force
//! enters only rows s_A and h_A of Tᵀ(A q̈_f − Wᵀλ − r) = 0. Those rows are set aside (a
//! sliding foot A leaves their combination row_s + μσ row_h, in which its force cancels) and
//! give λ_A afterwards. What remains are the free accelerations z_F (2–4 of them) with the kept
//! dynamic rows, K z_F = R + G λ_B, and foot B's forces λ_B (0–2) with its constraint rows,
//! C z_F = β: solved by the Schur complement of K (one LU of K, n_b + 1 solves with it, an
//! n_b × n_b system), in place of the KKT system's 4 × 4 Cholesky factorization, five solves
//! and an m × m system on top. The same equations, solved in another order: checked against
//! the 8 × 8 system of `contact.rs` in every contact state, for every mount, with nonzero
//! constraint right-hand sides (the impulsive maps' form; test
//! `fast_solvers_match_the_dense_kkt_system`). Instructions per env-step of the default
//! training env, which slides most of the time (callgrind, `profile_step`): the KKT system's
//! Schur solve 117.8 k, elimination of the bordered n × n system (n = 3–5) 112.6 k, the Schur
//! complement of K 100.2 k.

use nalgebra::{Matrix4, RowVector4, Vector2, Vector4};

use super::contact::{Contact, ContactSolution};
use super::dynamics::Ground;
use super::lu::Lu;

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
    let sigma_a = match feet[0] {
        Contact::Off => 0.0,
        Contact::Stick => {
            (z[0], z[1]) = (b[0][0], b[0][1]);
            0.0
        }
        Contact::Slide(s) => {
            z[1] = b[0][1];
            mu * f64::from(s)
        }
    };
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
    let system = Reduced {
        at: &at,
        rt: &rt,
        sigma_a,
        fixed: z,
        forces: &forces,
        cons: &cons,
        n_b,
    };
    let lam_b = match feet[0] {
        Contact::Off => system.solve([0, 1, 2, 3], &mut z),
        Contact::Stick => system.solve([2, 3], &mut z),
        Contact::Slide(_) => system.solve([0, 2, 3], &mut z),
    }?;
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

/// The system left for the free coordinates F (2–4 of z) and foot B's n_b forces:
/// K z_F = R + G λ_B (the kept dynamic rows) and C z_F = β (foot B's constraint rows), solved
/// by the Schur complement of K: z_F = K⁻¹R + K⁻¹G λ_B with (C K⁻¹ G) λ_B = β − C K⁻¹R.
struct Reduced<'a> {
    at: &'a [[f64; 4]; 4],
    rt: &'a [f64; 4],
    /// Row s is row_s + σ row_h (a sliding foot A's μσ; 0 else).
    sigma_a: f64,
    /// z with foot A's fixed accelerations (0 in the free coordinates).
    fixed: [f64; 4],
    forces: &'a [[f64; 4]; 2],
    cons: &'a [([f64; 4], f64); 2],
    n_b: usize,
}

impl Reduced<'_> {
    /// Writes z_F into `z` (the free coordinates `free`) and returns λ_B. `None`: singular.
    #[inline(always)]
    fn solve<const F: usize>(&self, free: [usize; F], z: &mut [f64; 4]) -> Option<[f64; 2]> {
        let (at, rt, fixed) = (self.at, self.rt, &self.fixed);
        let fixed_part = |row: &[f64; 4]| (0..4).map(|c| row[c] * fixed[c]).sum::<f64>();
        let mut k = [[0.0; F]; F];
        let mut r = [0.0; F];
        let mut g = [[0.0; F]; 2];
        for (e, &i) in free.iter().enumerate() {
            let w = if i == 0 { self.sigma_a } else { 0.0 };
            let row: [f64; 4] = std::array::from_fn(|c| at[i][c] + w * at[1][c]);
            for (j, &c) in free.iter().enumerate() {
                k[e][j] = row[c];
            }
            r[e] = rt[i] + w * rt[1] - fixed_part(&row);
            for f in 0..self.n_b {
                g[f][e] = self.forces[f][i] + w * self.forces[f][1];
            }
        }
        let lu = Lu::factor(k)?;
        let y = lu.solve(r);
        let mut lam = [0.0; 2];
        let mut z_f = y;
        if self.n_b > 0 {
            let u = [
                lu.solve(g[0]),
                if self.n_b == 2 {
                    lu.solve(g[1])
                } else {
                    [0.0; F]
                },
            ];
            // C K⁻¹ G and β − C K⁻¹ R over foot B's rows.
            let dot = |row: &[f64; 4], v: &[f64; F]| {
                free.iter()
                    .enumerate()
                    .map(|(j, &c)| row[c] * v[j])
                    .sum::<f64>()
            };
            let mut s = [[0.0; 2]; 2];
            let mut rhs = [0.0; 2];
            for f in 0..self.n_b {
                let (row, beta) = &self.cons[f];
                for (h, uh) in u[..self.n_b].iter().enumerate() {
                    s[f][h] = dot(row, uh);
                }
                rhs[f] = beta - fixed_part(row) - dot(row, &y);
            }
            if self.n_b == 1 {
                if s[0][0] == 0.0 || !s[0][0].is_finite() {
                    return None;
                }
                lam[0] = rhs[0] / s[0][0];
            } else {
                lam = Lu::factor(s)?.solve(rhs);
            }
            for e in 0..F {
                for (f, uf) in u[..self.n_b].iter().enumerate() {
                    z_f[e] += uf[e] * lam[f];
                }
            }
        }
        for (e, &c) in free.iter().enumerate() {
            z[c] = z_f[e];
        }
        Some(lam)
    }
}
