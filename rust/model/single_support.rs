//! Fast path of the flow in single support on a sticking foot (the mode a walker spends most
//! of its time in): the equations of MODEL.md §2 in stance-anchored coordinates
//! (θ_st, θ_sw, θ3), solved in closed form (2 × 2) instead of through the 8 × 8 KKT system.
//!
//! Legs are identical (foot → COM distance a on both), so standing on B the mechanism has the
//! same equations as standing on A with θ1 ↔ θ2 exchanged: the stance leg plays leg A. Checked
//! against the generic KKT path in the tests; measured ≈ 6× faster per flow evaluation
//! (README "Performance").

use nalgebra::Vector2;

use super::params::Params;
use super::trig::Angles;

/// Accelerations and the stance foot's ground force in single support.
#[derive(Clone, Copy, Debug)]
pub struct SingleSupport {
    /// θ̈_st, θ̈_sw [rad/s²].
    pub theta_dd: [f64; 2],
    /// Ground force on the stance foot, world frame [N].
    pub force: Vector2<f64>,
    /// Generalized force of the decorator drive [N m].
    pub q3: f64,
}

/// Solves single support: stance leg index `st` and swing leg `sw` into `a` (0 = θ1, 1 = θ2),
/// their rates, θ̇3 and the prescribed θ̈3. `mount_on_stance`: the decorator's drive reacts
/// on the stance leg (`Some(true)`), the swing leg (`Some(false)`) or nothing (`None`, the hip
/// mount); a leg mount adds row θ3 to that leg's row (MODEL.md §8).
#[allow(clippy::too_many_arguments)]
#[inline]
pub fn single_support(
    p: &Params,
    a: &Angles,
    st: usize,
    sw: usize,
    w_st: f64,
    w_sw: f64,
    w3: f64,
    th3_dd: f64,
    mount_on_stance: Option<bool>,
) -> SingleSupport {
    let l = p.l();
    let (s_st, c_st) = (a.s[st], a.c[st]);
    let (s_sw, c_sw) = (a.s[sw], a.c[sw]);
    let (s_3, c_3) = (a.s[2], a.c[2]);
    // Differences by identities: cos(st − sw), sin(st − sw), cos(st − θ3), sin(θ3 − st).
    let c_d = a.cos_diff(st, sw);
    let s_d = a.sin_diff(st, sw);
    let c_d3 = a.cos_diff(st, 2);
    let s_3d = a.sin_diff(2, st);
    let m_up = p.m_hip + p.m_leg + p.m_torso;
    let c = p.m_leg * p.a + m_up * l;
    let mb = p.m_leg * p.b;
    let mt = p.m_torso * p.l_torso;
    let (w_st2, w_sw2, w32) = (w_st * w_st, w_sw * w_sw, w3 * w3);
    // Rows θ_st, θ_sw of D q̈ + h + G = 0 (the anchor rows carry the ground force).
    let d22 = p.m_leg * p.a * p.a + m_up * l * l + p.i_leg;
    let d23 = -mb * l * c_d;
    let d24 = mt * l * c_d3;
    let d33 = p.m_leg * p.b * p.b + p.i_leg;
    let h2 = -mb * l * w_sw2 * s_d - mt * l * w32 * s_3d;
    let h3 = mb * l * w_st2 * s_d;
    let g2 = -p.g * c * s_st;
    let g3 = p.g * mb * s_sw;
    let r2 = -d24 * th3_dd - h2 - g2;
    let r3 = -h3 - g3;
    // Row θ3 (the anchor does not move): d24 θ̈_st + d44 θ̈3 + h4 + g4 = Q3.
    let d44 = p.m_torso * p.l_torso * p.l_torso + p.i_torso;
    let h4 = mt * l * w_st2 * s_3d;
    let g4 = -p.g * mt * s_3;
    let (a_st, a_sw) = match mount_on_stance {
        None => {
            let det = d22 * d33 - d23 * d23;
            ((d33 * r2 - d23 * r3) / det, (d22 * r3 - d23 * r2) / det)
        }
        Some(on_stance) => {
            // [m00 m01; m10 m11] (θ̈_st, θ̈_sw) = (r_st, r_sw) with row θ3 added to the
            // mount leg's row (no longer symmetric).
            let r4 = -d44 * th3_dd - h4 - g4;
            let (m00, m01, m10, m11, rs, rw) = if on_stance {
                (d22 + d24, d23, d23, d33, r2 + r4, r3)
            } else {
                (d22, d23, d23 + d24, d33, r2, r3 + r4)
            };
            let det = m00 * m11 - m01 * m10;
            ((m11 * rs - m01 * rw) / det, (m00 * rw - m10 * rs) / det)
        }
    };
    // Anchor rows: the ground force is D_xθ θ̈ + D_x3 θ̈3 + h_x + G_x.
    let fx = c * c_st * a_st - mb * c_sw * a_sw + mt * c_3 * th3_dd - c * w_st2 * s_st
        + mb * w_sw2 * s_sw
        - mt * w32 * s_3;
    let fy = -c * s_st * a_st + mb * s_sw * a_sw - mt * s_3 * th3_dd - c * w_st2 * c_st
        + mb * w_sw2 * c_sw
        - mt * w32 * c_3
        + p.g * p.total_mass();
    // Q3 = D_3θ θ̈ + D_33 θ̈3 + h_3 + G_3 (the anchor does not move).
    let q3 = d24 * a_st + d44 * th3_dd + h4 + g4;
    SingleSupport {
        theta_dd: [a_st, a_sw],
        force: Vector2::new(fx, fy),
        q3,
    }
}
