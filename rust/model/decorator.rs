//! Decorator motion sources (MODEL.md §5): the decorator angle θ3 is prescribed, never free.

/// Most harmonics of a prescribed Fourier motion.
pub const MAX_HARMONICS: usize = 8;

/// How θ̈3 is determined.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Decorator {
    /// θ3(t) = offset + Σ A_i sin(ω_i t + φ_i): the paper's forward problem.
    Fourier {
        offset: f64,
        amp: [f64; MAX_HARMONICS],
        omega: [f64; MAX_HARMONICS],
        phase: [f64; MAX_HARMONICS],
        n: usize,
    },
    /// Critically damped tracking of a target angle: θ̈3 = ω²(θ3* − θ3) − 2ωθ̇3.
    Track { target: f64, omega: f64 },
    /// θ̈3 commanded directly [rad/s²].
    Accel { value: f64 },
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
        let n = amp.len().min(MAX_HARMONICS);
        let mut d = Decorator::Fourier {
            offset,
            amp: [0.0; MAX_HARMONICS],
            omega: [0.0; MAX_HARMONICS],
            phase: [0.0; MAX_HARMONICS],
            n,
        };
        if let Decorator::Fourier {
            amp: a,
            omega: w,
            phase: ph,
            ..
        } = &mut d
        {
            a[..n].copy_from_slice(&amp[..n]);
            w[..n].copy_from_slice(&omega[..n]);
            ph[..n].copy_from_slice(&phase[..n]);
        }
        d
    }

    /// θ̈3 at time t in decorator state (θ3, θ̇3).
    pub fn acceleration(&self, t: f64, theta3: f64, theta3_d: f64) -> f64 {
        match self {
            Decorator::Fourier {
                amp,
                omega,
                phase,
                n,
                ..
            } => (0..*n)
                .map(|i| -amp[i] * omega[i] * omega[i] * (omega[i] * t + phase[i]).sin())
                .sum(),
            // Some for every other source.
            _ => self.feedback_acceleration(theta3, theta3_d).unwrap_or(0.0),
        }
    }

    /// θ̈3 of the state-feedback sources (`Track`, `Accel`), inlined into the flow; `None` for
    /// `Fourier`, a function of time ([`Decorator::acceleration`]).
    #[inline]
    pub fn feedback_acceleration(&self, theta3: f64, theta3_d: f64) -> Option<f64> {
        match self {
            Decorator::Track { target, omega } => {
                Some(omega * omega * (target - theta3) - 2.0 * omega * theta3_d)
            }
            Decorator::Accel { value } => Some(*value),
            Decorator::Fourier { .. } => None,
        }
    }

    /// True when a decorator at rest at `theta3` stays there: θ̈3 = 0 exactly at every t while
    /// θ̇3 = 0 (no motion commanded, a tracked target reached bit for bit, zero amplitudes).
    /// The flow's θ3, θ̇3 and drive-work components then have zero derivative.
    pub fn is_still(&self, theta3: f64) -> bool {
        match self {
            Decorator::Fourier { amp, n, .. } => amp[..*n].iter().all(|a| *a == 0.0),
            Decorator::Track { target, .. } => *target == theta3,
            Decorator::Accel { value } => *value == 0.0,
        }
    }

    /// The exact (θ3, θ̇3) of a prescribed time function, `None` for state-feedback sources.
    pub fn exact(&self, t: f64) -> Option<(f64, f64)> {
        match self {
            Decorator::Fourier {
                offset,
                amp,
                omega,
                phase,
                n,
            } => {
                let mut th = *offset;
                let mut thd = 0.0;
                for i in 0..*n {
                    let arg = omega[i] * t + phase[i];
                    th += amp[i] * arg.sin();
                    thd += amp[i] * omega[i] * arg.cos();
                }
                Some((th, thd))
            }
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
}
