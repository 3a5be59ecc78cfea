//! Ground contact of the feet (MODEL.md §2–3): per-foot contact state and the constrained
//! (KKT) systems for accelerations and for impulses, which share one matrix:
//!
//! ```text
//! [ D_ff  −Wᵀ ] [ q̈_f ]   [ −D_f3 θ̈3 − h_f − G_f ]        [ D_ff  −Wᵀ ] [ Δq̇_f ]   [ J_hip,fᵀ P ]
//! [ J_c    0  ] [ λ   ] = [ −J̇_c q̇              ]        [ J_c    0  ] [ Λ     ] = [ −J_c q̇⁻    ]
//! ```
//! J_c: the active constraint rows (t and n of a sticking foot, n of a sliding one);
//! W: the force directions (= J_c for sticking rows, J_n − μ s J_t for a foot sliding with
//! sign(v_t) = s, whose friction is λ_t = −μ s λ_n).
//!
//! With the decorator mounted on leg k (MODEL.md §8) row θk of both systems is row θk + row θ3:
//! the first block becomes A = D_ff + e_k D_3f (no longer symmetric) and, for the forces,
//! r_k gains −(D_33 θ̈3 + h_3 + G_3).
//!
//! Solved by the Schur complement on J_c ([`KktSystem`]), the 8 × 8 system as written being the
//! fallback for an ill-conditioned D_ff and the tests' reference; single support on a sticking
//! foot and the rigid arch have closed forms ([`accelerations`]).

use nalgebra::{Matrix4, Matrix5, RowVector4, SMatrix, SVector, Vector2, Vector4, Vector5};

use super::anchored::solve_anchored;
use super::dynamics::{
    coriolis, foot_bias, foot_jacobian, gravity, mass_matrix, DecoratorMount, Ground,
};
use super::lu::solve_leading;
use super::params::Params;
use super::single_support::single_support;
use super::trig::Angles;

/// Contact state of one foot.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Contact {
    Off,
    Stick,
    /// Sliding with sign(v_t) = +1 (forward along t) or −1.
    Slide(i8),
}

impl Contact {
    pub fn on_ground(self) -> bool {
        self != Contact::Off
    }
    pub fn name(self) -> &'static str {
        match self {
            Contact::Off => "off",
            Contact::Stick => "stick",
            Contact::Slide(s) if s > 0 => "slide+",
            Contact::Slide(_) => "slide-",
        }
    }
    /// Code at the array boundary: 0 off, 1 stick, 2 slide+, 3 slide−.
    pub fn code(self) -> u8 {
        match self {
            Contact::Off => 0,
            Contact::Stick => 1,
            Contact::Slide(s) if s > 0 => 2,
            Contact::Slide(_) => 3,
        }
    }
    pub fn from_code(c: u8) -> Option<Self> {
        Some(match c {
            0 => Contact::Off,
            1 => Contact::Stick,
            2 => Contact::Slide(1),
            3 => Contact::Slide(-1),
            _ => return None,
        })
    }
}

/// Solution of a contact system: the first four coordinates' accelerations (or velocity
/// jumps) and the ground forces (or impulses) (λ_t, λ_n) per foot in the slope frame.
#[derive(Clone, Copy, Debug, Default)]
pub struct ContactSolution {
    pub qdd_f: Vector4<f64>,
    pub lambda: [Vector2<f64>; 2],
}

/// Rows (t, n) of a foot's Jacobian over the four free coordinates, in the slope frame.
fn slope_rows(
    p: &Params,
    ground: &Ground,
    a: &Angles,
    foot: usize,
) -> (RowVector4<f64>, RowVector4<f64>) {
    let j = foot_jacobian(p, a, foot);
    let (t, n) = (&ground.t, &ground.n);
    (
        RowVector4::from_fn(|_, c| t[0] * j[(0, c)] + t[1] * j[(1, c)]),
        RowVector4::from_fn(|_, c| n[0] * j[(0, c)] + n[1] * j[(1, c)]),
    )
}

/// D_ff, the leading 4 × 4 block of the mass matrix (copied element-wise: nalgebra's
/// `fixed_view(..).into_owned()` builds it through an iterator; copying so here and for the
/// foot rows took 6 % off the default training env's instructions, cachegrind).
fn leading_block(d: &Matrix5<f64>) -> Matrix4<f64> {
    Matrix4::from_fn(|i, j| d[(i, j)])
}

/// A⁻¹ r and A⁻¹ J_{k,axis}ᵀ of the feet's rows (k foot, axis t or n).
type Schur = (Vector4<f64>, [[Vector4<f64>; 2]; 2]);

/// The decorator's mount row (MODEL.md §8): row `k` of the first block gains `d3` = D_3f.
#[derive(Clone, Copy, Debug)]
pub struct MountRow {
    /// Index of θk among the free coordinates (2: θ1, 3: θ2).
    pub k: usize,
    pub d3: RowVector4<f64>,
}

impl MountRow {
    /// The mount row of `mount` at mass matrix `d`; `None` on the hip.
    #[inline]
    pub fn of(mount: DecoratorMount, d: &Matrix5<f64>) -> Option<Self> {
        mount.leg().map(|leg| Self {
            k: 2 + leg,
            d3: RowVector4::new(d[(4, 0)], d[(4, 1)], d[(4, 2)], d[(4, 3)]),
        })
    }

    /// Adds the mount row to the first block: A = D_ff + e_k D_3f.
    #[inline]
    pub fn add_to(&self, a: &mut Matrix4<f64>) {
        for c in 0..4 {
            a[(self.k, c)] += self.d3[c];
        }
    }
}

/// The KKT system of the module doc at one state, for any contact set, solved by its Schur
/// complement. With D_ff = L Lᵀ (SPD): q̈_f = D_ff⁻¹ (r + Wᵀ λ), and (J_c D_ff⁻¹ Wᵀ) λ =
/// b − J_c D_ff⁻¹ r over the m ≤ 4 active rows: a 4 × 4 Cholesky and an m × m solve in place
/// of the 8 × 8 LU (which was 42 % of a stepladder control step; checked against it in the
/// tests). D_ff is factored once and D_ff⁻¹ r, D_ff⁻¹ J_tᵀ, D_ff⁻¹ J_nᵀ of the feet that may
/// be on the ground are kept, so the contact sets complementarity tries at an event (up to
/// nine on the same state) cost an m × m solve each.
pub struct KktSystem {
    /// The first block A (D_ff, or D_ff + e_k D_3f with a leg mount).
    d_ff: Matrix4<f64>,
    /// (J_t, J_n) of each foot.
    rows: [[RowVector4<f64>; 2]; 2],
    /// Right-hand sides (t, n) of each foot's rows.
    b: [[f64; 2]; 2],
    r: Vector4<f64>,
    mu: f64,
    /// `None`: D_ff is ill-conditioned, solve densely.
    schur: Option<Schur>,
    /// The feet whose rows were prepared.
    prepared: [bool; 2],
}

impl KktSystem {
    /// `rows[k]` = (J_t, J_n) of foot k, `b[k]` its right-hand sides (t, n), `r` the first
    /// block's; `feet_may_touch`: the feet any later contact set may hold on the ground.
    #[inline]
    pub fn new(
        d_ff: Matrix4<f64>,
        rows: [[RowVector4<f64>; 2]; 2],
        mu: f64,
        r: Vector4<f64>,
        b: [[f64; 2]; 2],
        feet_may_touch: [bool; 2],
    ) -> Self {
        Self::with_mount(d_ff, None, rows, mu, r, b, feet_may_touch)
    }

    /// [`KktSystem::new`] with the first block A = D_ff + e_k d3 of a leg mount. D_ff is still
    /// factored by Cholesky; A⁻¹ follows by Sherman–Morrison, A⁻¹x = D⁻¹x − y (d3 D⁻¹x)/(1 +
    /// d3 y) with y = D⁻¹e_k (one more 4 × 4 solve).
    #[inline]
    pub fn with_mount(
        d_ff: Matrix4<f64>,
        mount: Option<MountRow>,
        rows: [[RowVector4<f64>; 2]; 2],
        mu: f64,
        r: Vector4<f64>,
        b: [[f64; 2]; 2],
        feet_may_touch: [bool; 2],
    ) -> Self {
        // A nearly singular D_ff (Garcia's simplest walker: m_leg = 1e-7, i_leg = 0, Cholesky
        // pivot ratio 3e-4) makes J D⁻¹ Wᵀ lose digits the 8 × 8 system keeps (Newton on its
        // step map then stalls): below a pivot ratio of 1e-2 (condition ~1e4; Goswami's and
        // the stepladder's are ≥ 0.2) the dense system is solved instead.
        let schur = Cholesky4::new(&d_ff)
            .filter(|c| {
                let pivots: [f64; 4] = std::array::from_fn(|i| c.l[i][i]);
                let lo = pivots.iter().copied().fold(f64::INFINITY, f64::min);
                let hi = pivots.iter().copied().fold(0.0, f64::max);
                lo >= 1e-2 * hi
            })
            .and_then(|chol| {
                let correction = match mount {
                    None => None,
                    Some(m) => {
                        let mut e = Vector4::zeros();
                        e[m.k] = 1.0;
                        let y = chol.solve(&e);
                        let denom = 1.0 + m.d3.dot(&y.transpose());
                        if !(denom.abs() > 1e-12 && denom.is_finite()) {
                            return None;
                        }
                        Some((y, m.d3 / denom))
                    }
                };
                let solve = |x: &Vector4<f64>| {
                    let z = chol.solve(x);
                    match &correction {
                        None => z,
                        Some((y, w)) => z - y * w.dot(&z.transpose()),
                    }
                };
                let y = [0, 1].map(|k| {
                    if feet_may_touch[k] {
                        rows[k].map(|row| solve(&row.transpose()))
                    } else {
                        [Vector4::zeros(); 2]
                    }
                });
                Some((solve(&r), y))
            });
        let mut d_ff = d_ff;
        if let Some(m) = mount {
            m.add_to(&mut d_ff);
        }
        Self {
            d_ff,
            rows,
            b,
            r,
            mu,
            schur,
            prepared: feet_may_touch,
        }
    }

    /// The solution for contact states `feet`. `None`: singular.
    #[inline]
    pub fn solve(&self, feet: [Contact; 2]) -> Option<ContactSolution> {
        debug_assert!((0..2).all(|k| self.prepared[k] || !feet[k].on_ground()));
        let Some((a0, y)) = &self.schur else {
            return solve_kkt_dense(&self.d_ff, &self.rows, feet, self.mu, &self.r, &self.b);
        };
        let mu = self.mu;
        // Active rows: constraint row J, D⁻¹ Wᵀ of its force direction, right-hand side,
        // (foot, t or n). A sliding foot's force direction is W = J_n − μ s J_t.
        let mut j = [RowVector4::zeros(); 4];
        let mut yw = [Vector4::zeros(); 4];
        let mut rhs_b = [0.0; 4];
        let mut slot = [(0usize, 0usize); 4];
        let mut m = 0;
        for (k, contact) in feet.iter().enumerate() {
            let [jt, jn] = self.rows[k];
            let mut push = |jr: RowVector4<f64>, yr: Vector4<f64>, br: f64, axis: usize| {
                (j[m], yw[m], rhs_b[m], slot[m]) = (jr, yr, br, (k, axis));
                m += 1;
            };
            match *contact {
                Contact::Off => {}
                Contact::Stick => {
                    push(jt, y[k][0], self.b[k][0], 0);
                    push(jn, y[k][1], self.b[k][1], 1);
                }
                Contact::Slide(s) => {
                    push(jn, y[k][1] - mu * f64::from(s) * y[k][0], self.b[k][1], 1)
                }
            }
        }
        let mut g = [[0.0; 4]; 4];
        let mut lam = [0.0; 4];
        for i in 0..m {
            for c in 0..m {
                g[i][c] = j[i].dot(&yw[c].transpose());
            }
            lam[i] = rhs_b[i] - j[i].dot(&a0.transpose());
        }
        schur_finish(a0, g, lam, m, |i| (yw[i], slot[i]), feet, mu)
    }
}

/// The end of a Schur solve: G λ = b − J A⁻¹r over the m active rows (`g`, `lam`), then
/// q̈_f = A⁻¹r + Σ_i A⁻¹W_iᵀ λ_i and each foot's (λ_t, λ_n), a sliding foot's λ_t = −μ s λ_n.
/// `active(i)`: row i's A⁻¹W_iᵀ and (foot, t or n).
#[inline]
fn schur_finish(
    a0: &Vector4<f64>,
    g: [[f64; 4]; 4],
    mut lam: [f64; 4],
    m: usize,
    active: impl Fn(usize) -> (Vector4<f64>, (usize, usize)),
    feet: [Contact; 2],
    mu: f64,
) -> Option<ContactSolution> {
    let mut lambda = [Vector2::zeros(); 2];
    let mut qdd_f = *a0;
    if m > 0 {
        solve_leading(&g, &mut lam, m)?;
        for i in 0..m {
            let (yw, (k, axis)) = active(i);
            qdd_f += yw * lam[i];
            lambda[k][axis] = lam[i];
        }
        for (k, contact) in feet.iter().enumerate() {
            if let Contact::Slide(s) = *contact {
                lambda[k][0] = -mu * f64::from(s) * lambda[k][1];
            }
        }
    }
    Some(ContactSolution { qdd_f, lambda })
}

/// The solves of many contact sets on one [`KktSystem`] (an impulsive event tries up to nine
/// on the same state, MODEL.md §3): every Delassus entry J_r · A⁻¹W_cᵀ and right-hand side
/// b_r − J_r · A⁻¹r of the rows and force directions the prepared feet can hold, computed
/// once, so each set costs its m × m solve. The same operations on the same operands as
/// [`KktSystem::solve`]: the same bits (test).
pub struct SetSolver<'a> {
    sys: &'a KktSystem,
    /// A⁻¹Wᵀ of foot k's force directions: t, n, sliding forward (n − μ t), backward (n + μ t).
    cols: [[Vector4<f64>; 4]; 2],
    /// g[2k + axis][4k' + direction] = J_{k,axis} · cols[k'][direction].
    g: [[f64; 8]; 4],
    /// b_r − J_r · A⁻¹r per row r = 2k + axis.
    rhs: [f64; 4],
}

impl KktSystem {
    /// The solver of [`SetSolver`] for this system.
    #[inline]
    pub fn sets(&self) -> SetSolver<'_> {
        let mut sets = SetSolver {
            sys: self,
            cols: [[Vector4::zeros(); 4]; 2],
            g: [[0.0; 8]; 4],
            rhs: [0.0; 4],
        };
        let Some((a0, y)) = &self.schur else {
            return sets;
        };
        let prepared = [0, 1].map(|k| self.prepared[k].then_some(k));
        let ks = prepared.iter().flatten().copied();
        for k in ks.clone() {
            let slide = |s: i8| y[k][1] - self.mu * f64::from(s) * y[k][0];
            sets.cols[k] = [y[k][0], y[k][1], slide(1), slide(-1)];
        }
        for k in ks.clone() {
            for axis in 0..2 {
                let row = self.rows[k][axis];
                for kc in ks.clone() {
                    for d in 0..4 {
                        sets.g[2 * k + axis][4 * kc + d] = row.dot(&sets.cols[kc][d].transpose());
                    }
                }
                sets.rhs[2 * k + axis] = self.b[k][axis] - row.dot(&a0.transpose());
            }
        }
        sets
    }
}

impl SetSolver<'_> {
    /// [`KktSystem::solve`] for contact states `feet`, from the tables.
    #[inline]
    pub fn solve(&self, feet: [Contact; 2]) -> Option<ContactSolution> {
        let sys = self.sys;
        debug_assert!((0..2).all(|k| sys.prepared[k] || !feet[k].on_ground()));
        let Some((a0, _)) = &sys.schur else {
            return sys.solve(feet);
        };
        // Active rows and force directions, in the order of `KktSystem::solve`.
        let mut row = [0usize; 4];
        let mut col = [0usize; 4];
        let mut m = 0;
        for (k, contact) in feet.iter().enumerate() {
            let mut push = |axis: usize, d: usize| {
                (row[m], col[m]) = (2 * k + axis, 4 * k + d);
                m += 1;
            };
            match *contact {
                Contact::Off => {}
                Contact::Stick => {
                    push(0, 0);
                    push(1, 1);
                }
                Contact::Slide(s) => push(1, if s > 0 { 2 } else { 3 }),
            }
        }
        let mut g = [[0.0; 4]; 4];
        let mut lam = [0.0; 4];
        for i in 0..m {
            for c in 0..m {
                g[i][c] = self.g[row[i]][col[c]];
            }
            lam[i] = self.rhs[row[i]];
        }
        let active = |i: usize| {
            let (r, c) = (row[i], col[i]);
            (self.cols[c / 4][c % 4], (r / 2, r % 2))
        };
        schur_finish(a0, g, lam, m, active, feet, sys.mu)
    }
}

/// The same KKT system assembled as the module doc writes it (unknowns q̈_f, then (λ_t, λ_n)
/// per foot; rows of inactive unknowns are the identity) and LU-solved: the readable form,
/// the fallback for an ill-conditioned D_ff and the tests' reference.
fn solve_kkt_dense(
    d_ff: &Matrix4<f64>,
    rows: &[[RowVector4<f64>; 2]; 2],
    feet: [Contact; 2],
    mu: f64,
    r: &Vector4<f64>,
    b: &[[f64; 2]; 2],
) -> Option<ContactSolution> {
    let mut a = SMatrix::<f64, 8, 8>::zeros();
    a.fixed_view_mut::<4, 4>(0, 0).copy_from(d_ff);
    let mut rhs = SVector::<f64, 8>::zeros();
    rhs.fixed_rows_mut::<4>(0).copy_from(r);
    for (k, contact) in feet.iter().enumerate() {
        let (it, in_) = (4 + 2 * k, 5 + 2 * k);
        let [jt, jn] = rows[k];
        match *contact {
            Contact::Off => {
                a[(it, it)] = 1.0;
                a[(in_, in_)] = 1.0;
            }
            Contact::Stick => {
                for c in 0..4 {
                    a[(c, it)] = -jt[c];
                    a[(c, in_)] = -jn[c];
                    a[(it, c)] = jt[c];
                    a[(in_, c)] = jn[c];
                }
                rhs[it] = b[k][0];
                rhs[in_] = b[k][1];
            }
            Contact::Slide(s) => {
                let w = jn - mu * f64::from(s) * jt;
                a[(it, it)] = 1.0;
                for c in 0..4 {
                    a[(c, in_)] = -w[c];
                    a[(in_, c)] = jn[c];
                }
                rhs[in_] = b[k][1];
            }
        }
    }
    let z = a.lu().solve(&rhs)?;
    let mut lambda = [Vector2::zeros(); 2];
    for (k, contact) in feet.iter().enumerate() {
        lambda[k] = match *contact {
            Contact::Off => Vector2::zeros(),
            Contact::Stick => Vector2::new(z[4 + 2 * k], z[5 + 2 * k]),
            Contact::Slide(s) => {
                let ln = z[5 + 2 * k];
                Vector2::new(-mu * f64::from(s) * ln, ln)
            }
        };
    }
    Some(ContactSolution {
        qdd_f: Vector4::new(z[0], z[1], z[2], z[3]),
        lambda,
    })
}

/// D = L Lᵀ of a symmetric positive definite 4 × 4 matrix, written out: with nalgebra's generic
/// decomposition and solves the Schur solver was 36 % of a stepladder control step; written
/// out, the decorator task went from 19.0 to 17.1 µs per env-step.
struct Cholesky4 {
    l: [[f64; 4]; 4],
}

impl Cholesky4 {
    /// `None` unless D is numerically positive definite.
    fn new(d: &Matrix4<f64>) -> Option<Self> {
        let mut l = [[0.0; 4]; 4];
        for j in 0..4 {
            let mut diag = d[(j, j)];
            for k in 0..j {
                diag -= l[j][k] * l[j][k];
            }
            if !(diag > 0.0 && diag.is_finite()) {
                return None;
            }
            let ljj = diag.sqrt();
            l[j][j] = ljj;
            for i in j + 1..4 {
                let mut v = d[(i, j)];
                for k in 0..j {
                    v -= l[i][k] * l[j][k];
                }
                l[i][j] = v / ljj;
            }
        }
        Some(Self { l })
    }

    /// D⁻¹ b by forward (L y = b) and back (Lᵀ x = y) substitution.
    fn solve(&self, b: &Vector4<f64>) -> Vector4<f64> {
        let l = &self.l;
        let mut y = [0.0; 4];
        for i in 0..4 {
            let mut v = b[i];
            for k in 0..i {
                v -= l[i][k] * y[k];
            }
            y[i] = v / l[i][i];
        }
        let mut x = [0.0; 4];
        for i in (0..4).rev() {
            let mut v = y[i];
            for k in i + 1..4 {
                v -= l[k][i] * x[k];
            }
            x[i] = v / l[i][i];
        }
        Vector4::from(x)
    }
}

/// Rows (J_t, J_n) of both feet.
fn both_rows(p: &Params, ground: &Ground, ang: &Angles) -> [[RowVector4<f64>; 2]; 2] {
    [0, 1].map(|k| {
        let (jt, jn) = slope_rows(p, ground, ang, k);
        [jt, jn]
    })
}

/// Accelerations and contact forces with the decorator prescribed (θ̈3 given), MODEL.md §2
/// (and §8 for a decorator mounted on a leg). Also returns Q3, the generalized force the
/// decorator drive supplies. Single support on a sticking foot takes the closed-form fast
/// path; every other contact state the KKT system. The angles enter through `ang` =
/// (sin θ_i, cos θ_i) of the state (q̇ = `qd`).
pub fn accelerations(
    p: &Params,
    ground: &Ground,
    ang: &Angles,
    qd: &Vector5<f64>,
    theta3_dd: f64,
    feet: [Contact; 2],
    mount: DecoratorMount,
) -> Option<(ContactSolution, f64)> {
    let stance = match feet {
        [Contact::Stick, Contact::Off] => 0,
        [Contact::Off, Contact::Stick] => 1,
        [Contact::Stick, Contact::Stick] => {
            let f = FlowTerms::new(p, ang, qd, theta3_dd, mount);
            return rigid_arch(p, ground, ang, &f, theta3_dd, mount);
        }
        _ => return accelerations_anchored(p, ground, ang, qd, theta3_dd, feet, mount),
    };
    single_stance(p, ground, ang, qd, theta3_dd, stance, mount)
}

/// [`accelerations`] of the modes without a closed form ([`AnchoredTerms`]). (Its own
/// function: inlined into the flow it cost the default training env 3 % more instructions.)
#[inline(never)]
fn accelerations_anchored(
    p: &Params,
    ground: &Ground,
    ang: &Angles,
    qd: &Vector5<f64>,
    theta3_dd: f64,
    feet: [Contact; 2],
    mount: DecoratorMount,
) -> Option<(ContactSolution, f64)> {
    let f = FlowTerms::new(p, ang, qd, theta3_dd, mount);
    AnchoredTerms::new(p, ground, ang, qd, &f.d, mount).solve(p, ground, &f, feet, theta3_dd)
}

/// Single support on the sticking foot `stance`: the closed form ([`single_support`]).
#[inline(always)]
fn single_stance(
    p: &Params,
    ground: &Ground,
    ang: &Angles,
    qd: &Vector5<f64>,
    theta3_dd: f64,
    stance: usize,
    mount: DecoratorMount,
) -> Option<(ContactSolution, f64)> {
    let sw = 1 - stance;
    let ss = single_support(
        p,
        ang,
        stance,
        sw,
        qd[2 + stance],
        qd[2 + sw],
        qd[4],
        theta3_dd,
        mount.leg().map(|leg| leg == stance),
    );
    let mut qdd_f = Vector4::zeros();
    qdd_f[2 + stance] = ss.theta_dd[0];
    qdd_f[2 + sw] = ss.theta_dd[1];
    if stance == 1 {
        // Foot A hangs from the hip: p_A = p_B + l u(θ2) − l u(θ1).
        let l = p.l();
        let a = l * (qdd_f[3] * ang.u_prime(1) - qd[3] * qd[3] * ang.u(1))
            - l * (qdd_f[2] * ang.u_prime(0) - qd[2] * qd[2] * ang.u(0));
        qdd_f[0] = a[0];
        qdd_f[1] = a[1];
    }
    if !(ss.theta_dd[0].is_finite() && ss.theta_dd[1].is_finite()) {
        return None;
    }
    let mut lambda = [Vector2::zeros(); 2];
    lambda[stance] = Vector2::new(ground.t.dot(&ss.force), ground.n.dot(&ss.force));
    Some((ContactSolution { qdd_f, lambda }, ss.q3))
}

/// Both feet sticking: equal legs make the mechanism a rigid three-hinged arch (MODEL.md §2),
/// q̈_f = 0, and the ground forces are statically determinate. With q̈_f = 0 the rows of
/// D q̈ + h + G = J_Aᵀ f_A + J_Bᵀ f_B read: f_A + f_B = r_xy (anchor rows) and
/// [l u'(θ1)ᵀ; −l u'(θ2)ᵀ] f_B = (r_θ1, r_θ2), with r = D_f3 θ̈3 + h_f + G_f.
///
/// A leg mount k moves the drive's reaction −Q3 = −r_θ3 into row θk: r_θk + r_θ3.
#[inline(always)]
fn rigid_arch(
    p: &Params,
    ground: &Ground,
    ang: &Angles,
    f: &FlowTerms,
    theta3_dd: f64,
    mount: DecoratorMount,
) -> Option<(ContactSolution, f64)> {
    let (d, h, g) = (&f.d, &f.h, &f.g);
    let mut r: [f64; 5] = std::array::from_fn(|i| d[(i, 4)] * theta3_dd + h[i] + g[i]);
    if let Some(leg) = mount.leg() {
        r[2 + leg] += r[4];
    }
    let l = p.l();
    let (a1, a2) = (l * ang.u_prime(0), -l * ang.u_prime(1));
    let det = a1[0] * a2[1] - a1[1] * a2[0];
    if det.abs() < 1e-12 * l * l {
        return None;
    }
    let f_b = Vector2::new(
        (r[2] * a2[1] - a1[1] * r[3]) / det,
        (a1[0] * r[3] - r[2] * a2[0]) / det,
    );
    let f_a = Vector2::new(r[0], r[1]) - f_b;
    let world_to_slope = |f: Vector2<f64>| Vector2::new(ground.t.dot(&f), ground.n.dot(&f));
    let sol = ContactSolution {
        qdd_f: Vector4::zeros(),
        lambda: [world_to_slope(f_a), world_to_slope(f_b)],
    };
    // Q3 = D_33 θ̈3 + h_3 + G_3 (q̈_f = 0)
    Some((sol, r[4]))
}

/// The modes without a closed form are solved in foot A's slope frame ([`solve_anchored`]):
/// A = D_ff (+ the mount row), foot B's rows and its bias. Foot A's bias acceleration is zero
/// (it is the origin of the coordinates), foot B's is −J̇_B q̇.
struct AnchoredTerms {
    a: Matrix4<f64>,
    rows_b: [RowVector4<f64>; 2],
    b: [[f64; 2]; 2],
}

impl AnchoredTerms {
    #[inline(always)]
    fn new(
        p: &Params,
        ground: &Ground,
        ang: &Angles,
        qd: &Vector5<f64>,
        d: &Matrix5<f64>,
        mount: DecoratorMount,
    ) -> Self {
        let bias = foot_bias(p, ang, qd, 1);
        let b = [[0.0; 2], [-ground.t.dot(&bias), -ground.n.dot(&bias)]];
        let mut a = leading_block(d);
        if let Some(m) = MountRow::of(mount, d) {
            m.add_to(&mut a);
        }
        let (jt, jn) = slope_rows(p, ground, ang, 1);
        Self {
            a,
            rows_b: [jt, jn],
            b,
        }
    }

    #[inline(always)]
    fn solve(
        &self,
        p: &Params,
        ground: &Ground,
        f: &FlowTerms,
        feet: [Contact; 2],
        theta3_dd: f64,
    ) -> Option<(ContactSolution, f64)> {
        let sol = solve_anchored(&self.a, ground, &self.rows_b, feet, p.mu, &f.r, &self.b)?;
        Some((sol, f.q3(&sol.qdd_f, theta3_dd)))
    }
}

/// The flow's equations at one state for every contact state of the feet, [`accelerations`]'s
/// bits for each, with what the states' solutions share (the mass matrix, Coriolis and gravity
/// terms; foot B's slope rows and bias) computed once, on first use: a complementarity search
/// over contact states ([`crate::model::walker::Walker::resolve_contacts`], up to 16 of them)
/// pays for it once. (The flow's one solve per state keeps [`accelerations`]: through this
/// struct it cost the default training env 5 % more instructions; test
/// `contact_problem_is_accelerations_bit_for_bit` keeps the two dispatches equal.)
pub struct ContactProblem<'a> {
    p: &'a Params,
    ground: &'a Ground,
    ang: &'a Angles,
    qd: &'a Vector5<f64>,
    theta3_dd: f64,
    mount: DecoratorMount,
    terms: Option<(FlowTerms, Option<AnchoredTerms>)>,
}

impl<'a> ContactProblem<'a> {
    pub fn new(
        p: &'a Params,
        ground: &'a Ground,
        ang: &'a Angles,
        qd: &'a Vector5<f64>,
        theta3_dd: f64,
        mount: DecoratorMount,
    ) -> Self {
        Self {
            p,
            ground,
            ang,
            qd,
            theta3_dd,
            mount,
            terms: None,
        }
    }

    /// Accelerations, contact forces and Q3 with the feet in contact states `feet`.
    pub fn solve(&mut self, feet: [Contact; 2]) -> Option<(ContactSolution, f64)> {
        let (p, ground, ang, qd, th3dd, mount) = (
            self.p,
            self.ground,
            self.ang,
            self.qd,
            self.theta3_dd,
            self.mount,
        );
        let stance = match feet {
            [Contact::Stick, Contact::Off] => 0,
            [Contact::Off, Contact::Stick] => 1,
            _ => {
                let (f, anchored) = self
                    .terms
                    .get_or_insert_with(|| (FlowTerms::new(p, ang, qd, th3dd, mount), None));
                if feet == [Contact::Stick; 2] {
                    return rigid_arch(p, ground, ang, f, th3dd, mount);
                }
                let a = anchored
                    .get_or_insert_with(|| AnchoredTerms::new(p, ground, ang, qd, &f.d, mount));
                return a.solve(p, ground, f, feet, th3dd);
            }
        };
        single_stance(p, ground, ang, qd, th3dd, stance, mount)
    }
}

/// The KKT system of MODEL.md §2 (§8) for any contact states, by the Schur complement: the
/// reference the flow's paths are tested against (`fast_paths_match_kkt`).
pub fn accelerations_kkt(
    p: &Params,
    ground: &Ground,
    ang: &Angles,
    qd: &Vector5<f64>,
    theta3_dd: f64,
    feet: [Contact; 2],
    mount: DecoratorMount,
) -> Option<(ContactSolution, f64)> {
    let f = FlowTerms::new(p, ang, qd, theta3_dd, mount);
    // The constraints' right-hand side −J̇_c q̇ (the feet's bias accelerations).
    let b = [0, 1].map(|k| {
        let bias = foot_bias(p, ang, qd, k);
        [-ground.t.dot(&bias), -ground.n.dot(&bias)]
    });
    let d_ff = leading_block(&f.d);
    let on = feet.map(Contact::on_ground);
    let mount_row = MountRow::of(mount, &f.d);
    let sol = KktSystem::with_mount(d_ff, mount_row, both_rows(p, ground, ang), p.mu, f.r, b, on)
        .solve(feet)?;
    Some((sol, f.q3(&sol.qdd_f, theta3_dd)))
}

/// The flow's mass matrix and first-block right-hand side r = −D_f3 θ̈3 − h_f − G_f (a leg
/// mount k adds row θ3's −(D_33 θ̈3 + h_3 + G_3) to r_k), with h and G for Q3.
struct FlowTerms {
    d: Matrix5<f64>,
    h: Vector5<f64>,
    g: Vector5<f64>,
    r: Vector4<f64>,
}

impl FlowTerms {
    #[inline(always)]
    fn new(
        p: &Params,
        ang: &Angles,
        qd: &Vector5<f64>,
        theta3_dd: f64,
        mount: DecoratorMount,
    ) -> Self {
        let d = mass_matrix(p, ang);
        let h = coriolis(p, ang, qd);
        let g = gravity(p, ang);
        let mut r = Vector4::from_fn(|i, _| -d[(i, 4)] * theta3_dd - h[i] - g[i]);
        if let Some(leg) = mount.leg() {
            r[2 + leg] -= d[(4, 4)] * theta3_dd + h[4] + g[4];
        }
        Self { d, h, g, r }
    }

    /// Q3 = D_3f q̈_f + D_33 θ̈3 + h_3 + G_3.
    #[inline]
    fn q3(&self, qdd_f: &Vector4<f64>, theta3_dd: f64) -> f64 {
        let mut qdd = Vector5::zeros();
        qdd.fixed_rows_mut::<4>(0).copy_from(qdd_f);
        qdd[4] = theta3_dd;
        self.d.row(4).dot(&qdd.transpose()) + self.h[4] + self.g[4]
    }
}

/// The plastic impulsive map of MODEL.md §3 for a given staying set `feet` (Off for feet not in
/// S) and hip impulse P (world frame): returns the velocity jump Δq̇_f and the ground impulses.
pub fn impulse_response(
    p: &Params,
    ground: &Ground,
    ang: &Angles,
    qd_minus: &Vector5<f64>,
    feet: [Contact; 2],
    hip_impulse: Vector2<f64>,
    mount: DecoratorMount,
) -> Option<ContactSolution> {
    let on = feet.map(Contact::on_ground);
    impulse_system(p, ground, ang, qd_minus, hip_impulse, on, mount).solve(feet)
}

/// The impulsive map's KKT system at one state, for the staying sets of an event: r = J_hipᵀ P
/// and b = −J_c q̇⁻ (the rows that stay have zero velocity after the event). With a leg mount
/// row θk is (D_kf + D_3f) Δq̇_f = (J_hip,fᵀ P + J_S,fᵀ Λ_S)_k (θ̇3⁺ = θ̇3⁻, MODEL.md §8).
pub fn impulse_system(
    p: &Params,
    ground: &Ground,
    ang: &Angles,
    qd_minus: &Vector5<f64>,
    hip_impulse: Vector2<f64>,
    feet_may_stay: [bool; 2],
    mount: DecoratorMount,
) -> KktSystem {
    let j_hip = super::dynamics::hip_jacobian(p, ang);
    let gen = j_hip.transpose() * hip_impulse;
    let r = Vector4::from_fn(|i, _| gen[i]);
    let rows = both_rows(p, ground, ang);
    let qd_f = Vector4::new(qd_minus[0], qd_minus[1], qd_minus[2], qd_minus[3]);
    let b = [0, 1].map(|k| {
        [
            -rows[k][0].dot(&qd_f.transpose()),
            -rows[k][1].dot(&qd_f.transpose()),
        ]
    });
    let d = mass_matrix(p, ang);
    let d_ff = leading_block(&d);
    KktSystem::with_mount(
        d_ff,
        MountRow::of(mount, &d),
        rows,
        p.mu,
        r,
        b,
        feet_may_stay,
    )
}

/// Velocity (v_t, v_n) of a foot in the slope frame.
pub fn foot_velocity(
    p: &Params,
    ground: &Ground,
    ang: &Angles,
    qd: &Vector5<f64>,
    foot: usize,
) -> Vector2<f64> {
    let v = foot_jacobian(p, ang, foot) * qd;
    Vector2::new(ground.t.dot(&v), ground.n.dot(&v))
}

/// Acceleration (a_t, a_n) of a foot in the slope frame for accelerations q̈.
pub fn foot_acceleration(
    p: &Params,
    ground: &Ground,
    ang: &Angles,
    qd: &Vector5<f64>,
    qdd: &Vector5<f64>,
    foot: usize,
) -> Vector2<f64> {
    let a = foot_jacobian(p, ang, foot) * qdd + foot_bias(p, ang, qd, foot);
    Vector2::new(ground.t.dot(&a), ground.n.dot(&a))
}

#[cfg(test)]
mod tests {
    use super::*;
    const STATES: [Contact; 4] = [
        Contact::Off,
        Contact::Stick,
        Contact::Slide(1),
        Contact::Slide(-1),
    ];

    /// A random state's contact system: parameters, mass matrix D, the feet's rows, the first
    /// block's right-hand side and the rows'.
    type System = (
        Params,
        Matrix5<f64>,
        [[RowVector4<f64>; 2]; 2],
        Vector4<f64>,
        [[f64; 2]; 2],
    );

    /// `per_preset` random systems of each of Goswami's and the stepladder's parameters.
    fn random_systems(seed: u64, per_preset: usize) -> Vec<System> {
        let mut rng = crate::rng::Rng::new(seed);
        let mut r = || rng.symmetric();
        let mut out = Vec::new();
        for preset in ["goswami", "stepladder"] {
            let mut p = Params::preset(preset).unwrap();
            p.slope = 0.04;
            let gr = Ground::new(p.slope);
            for _ in 0..per_preset {
                let q = Vector5::new(r(), r(), 0.8 * r(), 0.8 * r(), 1.5 * r());
                let ang = Angles::of(&q);
                let rhs_r = Vector4::new(r(), r(), r(), r()) * 50.0;
                let b = [[r(), r()], [r(), r()]];
                out.push((p, mass_matrix(&p, &ang), both_rows(&p, &gr, &ang), rhs_r, b));
            }
        }
        out
    }

    /// The set solver's tables give the bits of the system's own solve, for every contact set,
    /// mount and subset of prepared feet.
    #[test]
    fn set_solver_is_the_solve_bit_for_bit() {
        let bits = |s: &ContactSolution| {
            let mut v: Vec<u64> = s.qdd_f.iter().map(|x| x.to_bits()).collect();
            v.extend(s.lambda.iter().flat_map(|l| l.iter().map(|x| x.to_bits())));
            v
        };
        let mut checked = 0;
        for (p, d, rows, rhs_r, b) in random_systems(5, 30) {
            for mount in DecoratorMount::ALL {
                for prepared in [[true, true], [true, false], [false, true]] {
                    let m = MountRow::of(mount, &d);
                    let sys =
                        KktSystem::with_mount(leading_block(&d), m, rows, p.mu, rhs_r, b, prepared);
                    let sets = sys.sets();
                    for f0 in STATES {
                        for f1 in STATES {
                            let feet = [f0, f1];
                            if (0..2).any(|k| feet[k].on_ground() && !prepared[k]) {
                                continue;
                            }
                            let (a, b) = (sys.solve(feet), sets.solve(feet));
                            assert_eq!(a.as_ref().map(bits), b.as_ref().map(bits), "{feet:?}");
                            checked += 1;
                        }
                    }
                }
            }
        }
        assert!(checked > 1000, "{checked}");
    }

    /// Both fast solvers equal the dense 8 × 8 system as the module doc writes it, in every
    /// contact state and for every mount: the Schur solver (with a leg mount the dense
    /// system's first block is A = D_ff + e_k D_3f as MODEL.md §8 writes it, the Schur
    /// solver's A⁻¹ Sherman–Morrison on D_ff's Cholesky factor) and the anchored solve in foot
    /// A's slope frame (`anchored.rs`), the random right-hand sides nonzero on both feet's rows.
    #[test]
    fn fast_solvers_match_the_dense_kkt_system() {
        let close = |fast: &ContactSolution, slow: &ContactSolution, tol: f64, what: &str| {
            let scale = 1.0 + slow.qdd_f.norm();
            assert!(
                (fast.qdd_f - slow.qdd_f).norm() < tol * scale,
                "{what}: {} vs {}",
                fast.qdd_f,
                slow.qdd_f
            );
            for k in 0..2 {
                let ls = slow.lambda[k];
                assert!(
                    (fast.lambda[k] - ls).norm() < tol * (1.0 + ls.norm()),
                    "{what} λ{k}: {} vs {ls}",
                    fast.lambda[k]
                );
            }
        };
        let mut checked = 0;
        for (p, d, rows, rhs_r, b) in random_systems(3, 40) {
            let d_ff = leading_block(&d);
            let gr = Ground::new(p.slope);
            for mount in DecoratorMount::ALL {
                let m = MountRow::of(mount, &d);
                let mut a = d_ff;
                if let Some(m) = m {
                    m.add_to(&mut a);
                }
                for f0 in STATES {
                    for f1 in STATES {
                        let feet = [f0, f1];
                        let slow = solve_kkt_dense(&a, &rows, feet, p.mu, &rhs_r, &b).unwrap();
                        let schur = KktSystem::with_mount(d_ff, m, rows, p.mu, rhs_r, b, [true; 2])
                            .solve(feet)
                            .unwrap();
                        close(&schur, &slow, 1e-9, &format!("Schur {feet:?} {mount:?}"));
                        let anchored =
                            super::solve_anchored(&a, &gr, &rows[1], feet, p.mu, &rhs_r, &b)
                                .unwrap();
                        close(
                            &anchored,
                            &slow,
                            1e-10,
                            &format!("anchored {feet:?} {mount:?}"),
                        );
                        checked += 1;
                    }
                }
            }
        }
        assert_eq!(checked, 2 * 40 * 3 * 16);
    }

    /// A complementarity search's shared problem gives `accelerations`' bits in every contact
    /// state, whatever the order the states are tried in (its terms are computed by the first
    /// state that needs them).
    #[test]
    fn contact_problem_is_accelerations_bit_for_bit() {
        let mut seed = 11u64;
        let mut r = || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((seed >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
        };
        let bits = |s: &Option<(ContactSolution, f64)>| {
            s.map(|(sol, q3)| {
                let mut v: Vec<u64> = sol.qdd_f.iter().map(|x| x.to_bits()).collect();
                v.extend(
                    sol.lambda
                        .iter()
                        .flat_map(|l| [l[0].to_bits(), l[1].to_bits()]),
                );
                v.push(q3.to_bits());
                v
            })
        };
        let mut states = Vec::new();
        for f0 in STATES {
            for f1 in STATES {
                states.push([f0, f1]);
            }
        }
        for preset in ["goswami", "stepladder"] {
            let mut p = Params::preset(preset).unwrap();
            p.slope = 0.05;
            let gr = Ground::new(p.slope);
            for round in 0..20 {
                let q = Vector5::new(r(), r(), 0.6 * r(), 0.6 * r(), r());
                let qd = Vector5::new(r(), r(), 2.0 * r(), 2.0 * r(), 2.0 * r());
                let (th3dd, a) = (3.0 * r(), Angles::of(&q));
                states.rotate_left(round % 16);
                for mount in DecoratorMount::ALL {
                    let mut problem = ContactProblem::new(&p, &gr, &a, &qd, th3dd, mount);
                    for &feet in &states {
                        let direct = accelerations(&p, &gr, &a, &qd, th3dd, feet, mount);
                        assert_eq!(
                            bits(&problem.solve(feet)),
                            bits(&direct),
                            "{feet:?} {mount:?}"
                        );
                    }
                }
            }
        }
    }

    #[test]
    fn fast_paths_match_kkt() {
        let mut seed = 7u64;
        let mut r = || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((seed >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
        };
        let mut checked = 0;
        for preset in ["goswami", "stepladder"] {
            let mut p = Params::preset(preset).unwrap();
            p.slope = 0.05;
            let gr = Ground::new(p.slope);
            for _ in 0..50 {
                let mut q = Vector5::new(r(), r(), 0.6 * r(), 0.6 * r(), r());
                let mut qd = Vector5::new(r(), r(), 2.0 * r(), 2.0 * r(), 2.0 * r());
                let th3dd = 3.0 * r();
                for feet in [
                    [Contact::Stick, Contact::Off],
                    [Contact::Off, Contact::Stick],
                    // The anchored path (sliding and double support, off the DS manifold too).
                    [Contact::Stick, Contact::Slide(1)],
                    [Contact::Slide(-1), Contact::Slide(1)],
                    [Contact::Slide(1), Contact::Stick],
                    [Contact::Slide(1), Contact::Off],
                    [Contact::Off, Contact::Slide(-1)],
                    [Contact::Stick, Contact::Stick],
                ] {
                    if feet == [Contact::Stick, Contact::Stick] {
                        // The rigid arch: both feet on the ground and at rest.
                        q[3] = 2.0 * p.slope - q[2];
                        for i in 0..4 {
                            qd[i] = 0.0;
                        }
                    }
                    for mount in DecoratorMount::ALL {
                        let a = Angles::of(&q);
                        let (fast, q3f) =
                            accelerations(&p, &gr, &a, &qd, th3dd, feet, mount).unwrap();
                        let (slow, q3s) =
                            accelerations_kkt(&p, &gr, &a, &qd, th3dd, feet, mount).unwrap();
                        let scale = 1.0 + slow.qdd_f.norm();
                        assert!(
                            (fast.qdd_f - slow.qdd_f).norm() < 1e-9 * scale,
                            "{feet:?} {mount:?}: {} vs {}",
                            fast.qdd_f,
                            slow.qdd_f
                        );
                        for k in 0..2 {
                            let ls = slow.lambda[k];
                            assert!(
                                (fast.lambda[k] - ls).norm() < 1e-8 * (1.0 + ls.norm()),
                                "{feet:?} {mount:?} λ{k}: {} vs {ls}",
                                fast.lambda[k]
                            );
                        }
                        assert!((q3f - q3s).abs() < 1e-8 * (1.0 + q3s.abs()), "{mount:?}");
                        checked += 1;
                    }
                }
            }
        }
        assert_eq!(checked, 2 * 50 * 8 * 3);
    }
}
