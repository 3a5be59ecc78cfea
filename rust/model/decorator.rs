//! Decorator motion sources (MODEL.md §5): the decorator angle θ3 is prescribed, never free.

/// Most harmonics of a prescribed Fourier motion.
pub const MAX_HARMONICS: usize = 8;

/// θ3(t) = offset + ρ(t) Σ A_i sin(ω_i t + φ_i): the paper's forward problem. ρ ramps the
/// oscillation in from rest over [0, `ramp`] s (the quintic smoothstep, C²: θ3, θ̇3, θ̈3
/// continuous; ρ = 1 from `ramp` on, and always with `ramp` = 0). Angles [rad], rates [rad/s].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FourierMotion {
    pub offset: f64,
    pub amp: [f64; MAX_HARMONICS],
    pub omega: [f64; MAX_HARMONICS],
    pub phase: [f64; MAX_HARMONICS],
    /// Harmonics in use (≤ [`MAX_HARMONICS`]).
    pub n: usize,
    /// Ramp-in time [s].
    pub ramp: f64,
}

impl Default for FourierMotion {
    /// θ3 ≡ 0.
    fn default() -> Self {
        Self::new(0.0, &[], &[], &[])
    }
}

impl FourierMotion {
    /// A motion from slices (at most [`MAX_HARMONICS`] terms), without ramp.
    pub fn new(offset: f64, amp: &[f64], omega: &[f64], phase: &[f64]) -> Self {
        let n = amp.len().min(MAX_HARMONICS);
        let mut m = Self {
            offset,
            amp: [0.0; MAX_HARMONICS],
            omega: [0.0; MAX_HARMONICS],
            phase: [0.0; MAX_HARMONICS],
            n,
            ramp: 0.0,
        };
        m.amp[..n].copy_from_slice(&amp[..n]);
        m.omega[..n].copy_from_slice(&omega[..n]);
        m.phase[..n].copy_from_slice(&phase[..n]);
        m
    }

    fn ramping(&self, t: f64) -> bool {
        self.ramp > 0.0 && t < self.ramp
    }

    /// θ̈3(t).
    pub fn acceleration(&self, t: f64) -> f64 {
        if self.ramping(t) {
            return self.ramped(t).2;
        }
        let (a, w, ph) = (&self.amp, &self.omega, &self.phase);
        (0..self.n)
            .map(|i| -a[i] * w[i] * w[i] * (w[i] * t + ph[i]).sin())
            .sum()
    }

    /// (θ3(t), θ̇3(t)).
    pub fn exact(&self, t: f64) -> (f64, f64) {
        if self.ramping(t) {
            let (th, thd, _) = self.ramped(t);
            return (th, thd);
        }
        let mut th = self.offset;
        let mut thd = 0.0;
        for i in 0..self.n {
            let arg = self.omega[i] * t + self.phase[i];
            th += self.amp[i] * arg.sin();
            thd += self.amp[i] * self.omega[i] * arg.cos();
        }
        (th, thd)
    }

    /// No motion at all (every amplitude zero).
    pub fn is_constant(&self) -> bool {
        self.amp[..self.n].iter().all(|a| *a == 0.0)
    }

    /// (θ3, θ̇3, θ̈3) during the ramp: offset + ρ S with the quintic smoothstep
    /// ρ(τ) = 10τ³ − 15τ⁴ + 6τ⁵, τ = t/ramp (clamped to [0, 1]).
    fn ramped(&self, t: f64) -> (f64, f64, f64) {
        let (mut s, mut sd, mut sdd) = (0.0, 0.0, 0.0);
        for i in 0..self.n {
            let w = self.omega[i];
            let (sin, cos) = (w * t + self.phase[i]).sin_cos();
            s += self.amp[i] * sin;
            sd += self.amp[i] * w * cos;
            sdd -= self.amp[i] * w * w * sin;
        }
        let r = self.ramp;
        let tau = (t / r).clamp(0.0, 1.0);
        let rho = tau * tau * tau * (10.0 + tau * (-15.0 + 6.0 * tau));
        let rho_d = 30.0 * tau * tau * (1.0 - tau) * (1.0 - tau) / r;
        let rho_dd = 60.0 * tau * (1.0 - tau) * (1.0 - 2.0 * tau) / (r * r);
        (
            self.offset + rho * s,
            rho_d * s + rho * sd,
            rho_dd * s + 2.0 * rho_d * sd + rho * sdd,
        )
    }
}

/// How θ̈3 is determined.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Decorator {
    /// A prescribed time function ([`FourierMotion`]).
    Fourier(FourierMotion),
    /// Critically damped tracking of a target angle: θ̈3 = ω²(θ3* − θ3) − 2ωθ̇3.
    Track { target: f64, omega: f64 },
    /// θ̈3 commanded directly [rad/s²].
    Accel { value: f64 },
    /// A feed-forward motion θ_ff(t) plus a tracked residual δ = θ3 − θ_ff (a policy on top of
    /// an open-loop gait): θ̈3 = θ̈_ff + ω²(δ* − δ) − 2ω δ̇, δ* = `target` [rad].
    Residual {
        base: FourierMotion,
        target: f64,
        omega: f64,
    },
}

impl Default for Decorator {
    /// At rest where it is (no motion): tracking with zero stiffness and zero acceleration.
    fn default() -> Self {
        Decorator::Accel { value: 0.0 }
    }
}

impl Decorator {
    /// A Fourier motion from slices (at most [`MAX_HARMONICS`] terms).
    pub fn fourier(offset: f64, amp: &[f64], omega: &[f64], phase: &[f64]) -> Self {
        Decorator::Fourier(FourierMotion::new(offset, amp, omega, phase))
    }

    /// The Fourier motion ramped in over its first `ramp` seconds (≤ 0: none).
    pub fn with_ramp(mut self, seconds: f64) -> Self {
        if let Decorator::Fourier(m) = &mut self {
            m.ramp = seconds.max(0.0);
        }
        self
    }

    /// θ̈3 at time t in decorator state (θ3, θ̇3).
    pub fn acceleration(&self, t: f64, theta3: f64, theta3_d: f64) -> f64 {
        match self {
            Decorator::Fourier(m) => m.acceleration(t),
            Decorator::Residual {
                base,
                target,
                omega,
            } => {
                let (th, thd) = base.exact(t);
                base.acceleration(t) + omega * omega * (target - (theta3 - th))
                    - 2.0 * omega * (theta3_d - thd)
            }
            // Some for every other source.
            _ => self.feedback_acceleration(theta3, theta3_d).unwrap_or(0.0),
        }
    }

    /// θ̈3 of the state-feedback sources (`Track`, `Accel`), inlined into the flow; `None` for
    /// the functions of time (`Fourier`, `Residual`: [`Decorator::acceleration`]).
    #[inline]
    pub fn feedback_acceleration(&self, theta3: f64, theta3_d: f64) -> Option<f64> {
        match self {
            Decorator::Track { target, omega } => {
                Some(omega * omega * (target - theta3) - 2.0 * omega * theta3_d)
            }
            Decorator::Accel { value } => Some(*value),
            Decorator::Fourier(_) | Decorator::Residual { .. } => None,
        }
    }

    /// True when a decorator at rest at `theta3` stays there: θ̈3 = 0 exactly at every t while
    /// θ̇3 = 0 (no motion commanded, a tracked target reached bit for bit, zero amplitudes).
    /// The flow's θ3, θ̇3 and drive-work components then have zero derivative.
    pub fn is_still(&self, theta3: f64) -> bool {
        match self {
            Decorator::Fourier(m) => m.is_constant(),
            Decorator::Track { target, .. } => *target == theta3,
            Decorator::Accel { value } => *value == 0.0,
            Decorator::Residual { .. } => false,
        }
    }

    /// The exact (θ3, θ̇3) of a prescribed time function, `None` for state-feedback sources.
    pub fn exact(&self, t: f64) -> Option<(f64, f64)> {
        match self {
            Decorator::Fourier(m) => Some(m.exact(t)),
            _ => None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fourier_derivatives_are_consistent() {
        let d = Decorator::fourier(0.1, &[0.3, 0.05], &[2.0, 5.0], &[0.2, -1.0]);
        let (t, e) = (0.7, 1e-5);
        let (th_p, thd_p) = d.exact(t + e).unwrap();
        let (th_m, thd_m) = d.exact(t - e).unwrap();
        let (_, thd) = d.exact(t).unwrap();
        assert!(((th_p - th_m) / (2.0 * e) - thd).abs() < 1e-8);
        assert!(((thd_p - thd_m) / (2.0 * e) - d.acceleration(t, 0.0, 0.0)).abs() < 1e-7);
    }

    #[test]
    fn ramped_fourier_is_c2_and_joins_the_motion() {
        let plain = Decorator::fourier(0.1, &[0.3, 0.05], &[2.0, 5.0], &[0.2, -1.0]);
        let d = plain.with_ramp(1.4);
        // At rest at the offset at t = 0; equal to the plain motion from the ramp's end on.
        assert_eq!(d.exact(0.0), Some((0.1, 0.0)));
        assert_eq!(d.acceleration(0.0, 0.0, 0.0), 0.0);
        assert_eq!(d.exact(1.4), plain.exact(1.4));
        assert_eq!(d.exact(2.0), plain.exact(2.0));
        let e = 1e-5;
        for t in [0.3, 0.7, 1.1, 1.4 - 2.0 * e, 1.4 + 2.0 * e] {
            let (th_p, thd_p) = d.exact(t + e).unwrap();
            let (th_m, thd_m) = d.exact(t - e).unwrap();
            let (_, thd) = d.exact(t).unwrap();
            assert!(((th_p - th_m) / (2.0 * e) - thd).abs() < 1e-8, "t = {t}");
            assert!(
                ((thd_p - thd_m) / (2.0 * e) - d.acceleration(t, 0.0, 0.0)).abs() < 1e-6,
                "t = {t}"
            );
        }
        // C² across the ramp's end.
        let (a_m, a_p) = (
            d.acceleration(1.4 - 1e-9, 0.0, 0.0),
            d.acceleration(1.4, 0.0, 0.0),
        );
        assert!((a_m - a_p).abs() < 1e-6);
    }

    /// The residual source on its feed-forward with δ* = 0 reproduces the feed-forward's θ̈3;
    /// off it, it pulls δ back with the critically damped drive.
    #[test]
    fn residual_tracks_around_the_feed_forward() {
        let base = FourierMotion::new(0.2, &[0.4], &[5.0], &[0.3]);
        let d = Decorator::Residual {
            base,
            target: 0.0,
            omega: 15.0,
        };
        for t in [0.0, 0.4, 1.3] {
            let (th, thd) = base.exact(t);
            assert!((d.acceleration(t, th, thd) - base.acceleration(t)).abs() < 1e-12);
            // δ = 0.1 above the motion, at rest relative to it: pulled down by ω² δ.
            let a = d.acceleration(t, th + 0.1, thd) - base.acceleration(t);
            assert!((a + 225.0 * 0.1).abs() < 1e-9);
        }
    }
}
