//! Continuous dynamics of MODEL.md §2 in extended coordinates q = (xA, yA, θ1, θ2, θ3):
//! the mass matrix D(q), the Coriolis/centrifugal vector h = C(q, q̇)q̇, gravity G = ∂V/∂q,
//! the points of the mechanism and the Jacobians of the feet and the hip.
//!
//! Angles are clockwise from the upward vertical, u(θ) = (sin θ, cos θ).

use nalgebra::{Matrix2x5, Matrix5, Vector2, Vector5};

use super::params::Params;
use super::trig::{sin_cos, Angles};

/// u(θ) = (sin θ, cos θ): the unit vector at angle θ clockwise from the upward vertical.
#[inline(always)]
pub fn u(theta: f64) -> Vector2<f64> {
    let (s, c) = sin_cos(theta);
    Vector2::new(s, c)
}

/// u'(θ) = du/dθ = (cos θ, −sin θ).
#[inline(always)]
pub fn u_prime(theta: f64) -> Vector2<f64> {
    let (s, c) = sin_cos(theta);
    Vector2::new(c, -s)
}

/// The ground line y = −x tan γ: tangent t = (cos γ, −sin γ), normal n = (sin γ, cos γ).
#[derive(Clone, Copy, Debug)]
pub struct Ground {
    pub t: Vector2<f64>,
    pub n: Vector2<f64>,
}

impl Ground {
    pub fn new(slope: f64) -> Self {
        Self {
            t: Vector2::new(slope.cos(), -slope.sin()),
            n: Vector2::new(slope.sin(), slope.cos()),
        }
    }
    /// Height above the ground h(p) = n·p.
    pub fn height(&self, p: &Vector2<f64>) -> f64 {
        self.n.dot(p)
    }
    /// Distance along the slope s(p) = t·p.
    pub fn along(&self, p: &Vector2<f64>) -> f64 {
        self.t.dot(p)
    }
}

/// Where the decorator's drive reacts (MODEL.md §8, option `decorator_mount`). The drive holds
/// θ3 to its prescribed motion with a generalized force Q3 along B = e_θ3 (`Hip`: the paper's
/// idealisation, reacting on nothing inside the system) or B = e_θ3 − e_θk (a torque between
/// the decorator and leg k, which turns that leg). Eliminating Q3 = D_3·q̈ + h_3 + G_3, the θk
/// row of every contact system becomes row θk + row θ3.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum DecoratorMount {
    #[default]
    Hip,
    LegA,
    LegB,
}

impl DecoratorMount {
    pub const ALL: [DecoratorMount; 3] = [Self::Hip, Self::LegA, Self::LegB];

    /// The mount leg: 0 = A (θ1), 1 = B (θ2); `None` for the hip.
    #[inline(always)]
    pub fn leg(self) -> Option<usize> {
        match self {
            Self::Hip => None,
            Self::LegA => Some(0),
            Self::LegB => Some(1),
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            Self::Hip => "hip",
            Self::LegA => "leg_a",
            Self::LegB => "leg_b",
        }
    }

    pub fn from_name(s: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|m| m.name() == s)
    }

    /// The rate the drive's power is measured against: Q3 (θ̇3 − θ̇k), θ̇k = 0 on the hip.
    #[inline(always)]
    pub fn reaction_rate(self, qd_f: &[f64]) -> f64 {
        self.leg().map_or(0.0, |k| qd_f[2 + k])
    }
}

/// Positions of the mechanism's points (world frame).
#[derive(Clone, Copy, Debug)]
pub struct Points {
    pub foot_a: Vector2<f64>,
    pub foot_b: Vector2<f64>,
    pub hip: Vector2<f64>,
    pub com_leg_a: Vector2<f64>,
    pub com_leg_b: Vector2<f64>,
    pub com_torso: Vector2<f64>,
}

/// MODEL.md §1: hip = pA + l u(θ1); foot B = hip − l u(θ2); leg COMs and decorator COM.
pub fn points(p: &Params, q: &Vector5<f64>) -> Points {
    points_at(p, q, &Angles::of(q))
}

/// [`points`] with the angles' trigonometry given.
pub fn points_at(p: &Params, q: &Vector5<f64>, a: &Angles) -> Points {
    let l = p.l();
    let foot_a = Vector2::new(q[0], q[1]);
    let hip = foot_a + l * a.u(0);
    Points {
        foot_a,
        foot_b: hip - l * a.u(1),
        hip,
        com_leg_a: foot_a + p.a * a.u(0),
        com_leg_b: hip - p.b * a.u(1),
        com_torso: hip + p.l_torso * a.u(2),
    }
}

/// Centre of mass of the whole mechanism.
pub fn center_of_mass(p: &Params, q: &Vector5<f64>) -> Vector2<f64> {
    let pts = points(p, q);
    (p.m_leg * (pts.com_leg_a + pts.com_leg_b) + p.m_hip * pts.hip + p.m_torso * pts.com_torso)
        / p.total_mass()
}

/// c = m_leg a + (m_hip + m_leg + m_torso) l: the first moment of the mechanism about foot A
/// along leg A.
fn c_moment(p: &Params) -> f64 {
    p.m_leg * p.a + (p.m_hip + p.m_leg + p.m_torso) * p.l()
}

/// D(q) = Σ_bodies (m JᵀJ + I J_ωᵀJ_ω), written entry by entry as MODEL.md §2.
/// The angles enter through `a` = (sin θ_i, cos θ_i), i = 1, 2, 3 (the same for the functions below).
pub fn mass_matrix(p: &Params, a: &Angles) -> Matrix5<f64> {
    let (s, co) = (&a.s, &a.c);
    let l = p.l();
    let m = p.total_mass();
    let c = c_moment(p);
    let mb = p.m_leg * p.b;
    let mt = p.m_torso * p.l_torso;
    let d02 = c * co[0];
    let d12 = -c * s[0];
    let d03 = -mb * co[1];
    let d13 = mb * s[1];
    let d04 = mt * co[2];
    let d14 = -mt * s[2];
    let d22 = p.m_leg * p.a * p.a + (p.m_hip + p.m_leg + p.m_torso) * l * l + p.i_leg;
    let d23 = -mb * l * a.cos_diff(0, 1);
    let d24 = mt * l * a.cos_diff(0, 2);
    let d33 = p.m_leg * p.b * p.b + p.i_leg;
    let d44 = p.m_torso * p.l_torso * p.l_torso + p.i_torso;
    #[rustfmt::skip]
    let d = Matrix5::new(
        m,   0.0, d02, d03, d04,
        0.0, m,   d12, d13, d14,
        d02, d12, d22, d23, d24,
        d03, d13, d23, d33, 0.0,
        d04, d14, d24, 0.0, d44,
    );
    d
}

/// h = C(q, q̇)q̇. For point-mass bodies at pA + Σ r_i u(θ_i) this is Σ m Jᵀ(J̇q̇) with the
/// centripetal accelerations J̇q̇ = −Σ r_i θ̇_i² u(θ_i) (the rotational Jacobians are constant).
/// Equal to the Christoffel-symbol form (checked in the tests).
pub fn coriolis(p: &Params, a: &Angles, qd: &Vector5<f64>) -> Vector5<f64> {
    let (s, co) = (&a.s, &a.c);
    let (w1, w2, w3) = (qd[2] * qd[2], qd[3] * qd[3], qd[4] * qd[4]);
    let l = p.l();
    let c = c_moment(p);
    let mb = p.m_leg * p.b;
    let mt = p.m_torso * p.l_torso;
    Vector5::new(
        -c * w1 * s[0] + mb * w2 * s[1] - mt * w3 * s[2],
        -c * w1 * co[0] + mb * w2 * co[1] - mt * w3 * co[2],
        mb * l * w2 * a.sin_diff(1, 0) - mt * l * w3 * a.sin_diff(2, 0),
        mb * l * w1 * a.sin_diff(0, 1),
        -mt * l * w1 * a.sin_diff(0, 2),
    )
}

/// G = ∂V/∂q with V = g Σ m y_COM (MODEL.md §2).
pub fn gravity(p: &Params, a: &Angles) -> Vector5<f64> {
    let g = p.g;
    Vector5::new(
        0.0,
        g * p.total_mass(),
        -g * c_moment(p) * a.s[0],
        g * p.m_leg * p.b * a.s[1],
        -g * p.m_torso * p.l_torso * a.s[2],
    )
}

/// ∂p_foot/∂q (world x, y rows) for foot 0 = A, 1 = B.
pub fn foot_jacobian(p: &Params, a: &Angles, foot: usize) -> Matrix2x5<f64> {
    if foot == 0 {
        #[rustfmt::skip]
        let j = Matrix2x5::new(
            1.0, 0.0, 0.0, 0.0, 0.0,
            0.0, 1.0, 0.0, 0.0, 0.0,
        );
        j
    } else {
        let l = p.l();
        let (a1, a2) = (l * a.u_prime(0), l * a.u_prime(1));
        #[rustfmt::skip]
        let j = Matrix2x5::new(
            1.0, 0.0, a1[0], -a2[0], 0.0,
            0.0, 1.0, a1[1], -a2[1], 0.0,
        );
        j
    }
}

/// J̇ q̇ of a foot: its acceleration at q̈ = 0.
pub fn foot_bias(p: &Params, a: &Angles, qd: &Vector5<f64>, foot: usize) -> Vector2<f64> {
    if foot == 0 {
        Vector2::zeros()
    } else {
        let l = p.l();
        -l * qd[2] * qd[2] * a.u(0) + l * qd[3] * qd[3] * a.u(1)
    }
}

/// ∂p_hip/∂q.
pub fn hip_jacobian(p: &Params, a: &Angles) -> Matrix2x5<f64> {
    let a1 = p.l() * a.u_prime(0);
    #[rustfmt::skip]
    let j = Matrix2x5::new(
        1.0, 0.0, a1[0], 0.0, 0.0,
        0.0, 1.0, a1[1], 0.0, 0.0,
    );
    j
}

/// Kinetic energy ½ q̇ᵀ D q̇ [J].
pub fn kinetic_energy(p: &Params, q: &Vector5<f64>, qd: &Vector5<f64>) -> f64 {
    kinetic_energy_of(&mass_matrix(p, &Angles::of(q)), qd)
}

/// T = ½ q̇ᵀ D q̇ with the mass matrix D of the state already at hand.
#[inline]
pub fn kinetic_energy_of(d: &Matrix5<f64>, qd: &Vector5<f64>) -> f64 {
    0.5 * qd.dot(&(d * qd))
}

/// Potential energy V = g Σ m y_COM [J] (zero at y = 0 of the world frame).
pub fn potential_energy(p: &Params, q: &Vector5<f64>) -> f64 {
    p.g * p.total_mass() * center_of_mass(p, q)[1]
}

#[cfg(test)]
mod tests {
    use super::*;

    fn random_state(seed: u64) -> (Params, Vector5<f64>, Vector5<f64>) {
        let mut s = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        let mut r = || {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((s >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
        };
        let mut p = Params::stepladder();
        p.a = 0.4 + 0.2 * r().abs();
        p.b = 0.5 + 0.2 * r().abs();
        p.i_leg = 0.1 + 0.1 * r().abs();
        p.m_torso = 10.0 + 5.0 * r();
        let q = Vector5::new(r(), r(), r(), r(), 2.0 * r());
        let qd = Vector5::new(r(), r(), 2.0 * r(), 2.0 * r(), 3.0 * r());
        (p, q, qd)
    }

    /// Kinetic energy summed body by body, independently of D.
    fn kinetic_by_bodies(p: &Params, q: &Vector5<f64>, qd: &Vector5<f64>) -> f64 {
        let eps = 1e-6;
        let vel = |f: &dyn Fn(&Points) -> Vector2<f64>| {
            let (qp, qm) = (q + eps * qd, q - eps * qd);
            (f(&points(p, &qp)) - f(&points(p, &qm))) / (2.0 * eps)
        };
        let v_a = vel(&|x| x.com_leg_a);
        let v_b = vel(&|x| x.com_leg_b);
        let v_h = vel(&|x| x.hip);
        let v_t = vel(&|x| x.com_torso);
        0.5 * p.m_leg * (v_a.norm_squared() + v_b.norm_squared())
            + 0.5 * p.m_hip * v_h.norm_squared()
            + 0.5 * p.m_torso * v_t.norm_squared()
            + 0.5 * p.i_leg * (qd[2] * qd[2] + qd[3] * qd[3])
            + 0.5 * p.i_torso * qd[4] * qd[4]
    }

    #[test]
    fn mass_matrix_matches_body_kinetic_energy() {
        for seed in 0..20 {
            let (p, q, qd) = random_state(seed);
            let ke = kinetic_energy(&p, &q, &qd);
            let ke_bodies = kinetic_by_bodies(&p, &q, &qd);
            assert!(
                (ke - ke_bodies).abs() < 1e-7 * (1.0 + ke),
                "{ke} vs {ke_bodies}"
            );
        }
    }

    #[test]
    fn coriolis_matches_christoffel_symbols() {
        for seed in 0..20 {
            let (p, q, qd) = random_state(seed);
            let eps = 1e-6;
            // h_i = Σ_jk (∂D_ij/∂q_k − ½ ∂D_jk/∂q_i) q̇_j q̇_k, derivatives by central differences.
            let dd = |k: usize| {
                let mut e = Vector5::zeros();
                e[k] = eps;
                (mass_matrix(&p, &Angles::of(&(q + e))) - mass_matrix(&p, &Angles::of(&(q - e))))
                    / (2.0 * eps)
            };
            let dks: Vec<Matrix5<f64>> = (0..5).map(dd).collect();
            let mut h = Vector5::zeros();
            for i in 0..5 {
                for j in 0..5 {
                    for k in 0..5 {
                        h[i] += (dks[k][(i, j)] - 0.5 * dks[i][(j, k)]) * qd[j] * qd[k];
                    }
                }
            }
            let hc = coriolis(&p, &Angles::of(&q), &qd);
            assert!((h - hc).norm() < 1e-6 * (1.0 + h.norm()), "{h} vs {hc}");
        }
    }

    #[test]
    fn gravity_is_gradient_of_potential() {
        for seed in 0..20 {
            let (p, q, _) = random_state(seed);
            let eps = 1e-6;
            let g = gravity(&p, &Angles::of(&q));
            for k in 0..5 {
                let mut e = Vector5::zeros();
                e[k] = eps;
                let fd =
                    (potential_energy(&p, &(q + e)) - potential_energy(&p, &(q - e))) / (2.0 * eps);
                assert!(
                    (fd - g[k]).abs() < 1e-6 * (1.0 + g[k].abs()),
                    "k={k}: {fd} vs {}",
                    g[k]
                );
            }
        }
    }

    #[test]
    fn foot_jacobians_and_bias_match_finite_differences() {
        for seed in 0..10 {
            let (p, q, qd) = random_state(seed);
            let eps = 1e-5;
            let pos = |q: &Vector5<f64>| points(&p, q).foot_b;
            let v = (pos(&(q + eps * qd)) - pos(&(q - eps * qd))) / (2.0 * eps);
            assert!((foot_jacobian(&p, &Angles::of(&q), 1) * qd - v).norm() < 1e-8);
            let acc = (pos(&(q + eps * qd)) - 2.0 * pos(&q) + pos(&(q - eps * qd))) / (eps * eps);
            assert!(
                (foot_bias(&p, &Angles::of(&q), &qd, 1) - acc).norm() < 1e-4,
                "{}",
                foot_bias(&p, &Angles::of(&q), &qd, 1) - acc
            );
        }
    }
}
