//! Trigonometry of the model's angles, computed once per state.
//!
//! Every quantity of MODEL.md §1–3 depends on the angles only through u(θ_i) = (sin θ_i,
//! cos θ_i) and the cosines and sines of their differences, which are products of those. So a
//! state needs three sine–cosine pairs ([`Angles`]), and every difference follows by the
//! addition theorems (exact to rounding, ≤ 2 ulp of 1).
//!
//! [`sin_cos`] is our own (fdlibm's polynomial kernels after a Cody–Waite reduction by π/2,
//! which |x| ≤ π/4 skips), within 1 ulp of the C library's (a test). In a tight loop over
//! angles in [−1.5, 1.5] it costs what glibc's does (`cargo bench --bench batch -- sin_cos`:
//! 7.1 vs 7.0 µs per 1024 pairs), but it inlines into the flow, and it gives the same bits on
//! every platform, so results do not depend on the C library's version. Together with
//! computing [`Angles`] once per state (libm's sincos was 29 % of a control step) it took the
//! compass control step from 1.93 to 1.32 ms per 1024 envs; the short path for |x| ≤ π/4 then
//! 0.93 → 0.83 µs per env-step.

/// (sin x, cos x). |error| ≤ 1 ulp for |x| ≤ 1e5 (one-round reduction, plenty for angles);
/// beyond that, and for NaN, the standard library's.
#[inline]
pub fn sin_cos(x: f64) -> (f64, f64) {
    if x.is_nan() || x.abs() > 1e5 {
        return x.sin_cos();
    }
    reduced_sin_cos(x)
}

// fdlibm's constants as it publishes them (21 digits, each rounds to the intended double).
const INV_PIO2: f64 = std::f64::consts::FRAC_2_PI;
/// π/2 = PIO2_1 + PIO2_1T, PIO2_1 with 33 significant bits: k · PIO2_1 is exact for |k| < 2^20.
#[allow(clippy::excessive_precision)]
const PIO2_1: f64 = 1.570_796_326_734_125_614_17;
#[allow(clippy::excessive_precision)]
const PIO2_1T: f64 = 6.077_100_506_506_192_249_32e-11;
/// 1.5 · 2^52: adding and subtracting it rounds to the nearest integer.
const TO_INT: f64 = 6_755_399_441_055_744.0;

/// Cody–Waite reduction x = k π/2 + (y0 + y1), then fdlibm's kernels and the quadrant of k.
#[inline(always)]
fn reduced_sin_cos(x: f64) -> (f64, f64) {
    // |x| ≤ π/4 (a walker's leg angles, nearly always): k = 0, y0 = x, y1 = 0 exactly, so the
    // kernels directly give the same bits without the reduction's dependent chain.
    if x.abs() <= std::f64::consts::FRAC_PI_4 {
        return (kernel_sin(x, 0.0), kernel_cos(x, 0.0));
    }
    // k = ±1 (a wide stance: |θ| up to 3π/4): k · PIO2_1 and k · PIO2_1T are exact and the
    // quadrant is known, so the same bits come without rounding k or selecting by it (was 2×
    // the short path's cost; the stepladder's 0.8 rad stance lives here). Strict bounds on
    // x · 2/π keep the ties, which round to even k, on the general path.
    let q = x * INV_PIO2;
    if q > 0.5 && q < 1.5 {
        let r = x - PIO2_1;
        let y0 = r - PIO2_1T;
        let y1 = (r - y0) - PIO2_1T;
        return (kernel_cos(y0, y1), -kernel_sin(y0, y1));
    }
    if q < -0.5 && q > -1.5 {
        let r = x - -PIO2_1;
        let y0 = r - -PIO2_1T;
        let y1 = (r - y0) - -PIO2_1T;
        return (-kernel_cos(y0, y1), kernel_sin(y0, y1));
    }
    general_reduced_sin_cos(x)
}

/// The reduction for any k (see [`reduced_sin_cos`]).
#[inline(always)]
fn general_reduced_sin_cos(x: f64) -> (f64, f64) {
    let k = (x * INV_PIO2 + TO_INT) - TO_INT;
    let r = x - k * PIO2_1;
    let w = k * PIO2_1T;
    let y0 = r - w;
    let y1 = (r - y0) - w;
    let (s, c) = (kernel_sin(y0, y1), kernel_cos(y0, y1));
    // Quadrant n = k mod 4 without branches: odd n swaps sin and cos; n = 2, 3 negate sin,
    // n = 1, 2 negate cos.
    let n = k as i64;
    let (s, c) = if n & 1 == 0 { (s, c) } else { (c, s) };
    let sign = |negate: bool| u64::from(negate) << 63;
    (
        f64::from_bits(s.to_bits() ^ sign(n & 2 != 0)),
        f64::from_bits(c.to_bits() ^ sign((n + 1) & 2 != 0)),
    )
}

/// [`sin_cos`] of L angles at once, lane by lane the same operations as
/// [`general_reduced_sin_cos`] (so the same bits: the short and quarter-turn paths of
/// [`reduced_sin_cos`] are that path's bits too, tests `short_path_is_the_reduced_path` and
/// `quarter_turn_path_is_the_reduced_path`), without a branch per angle, so the stages
/// vectorize. The quadrant comes from the low bits of k + 1.5 · 2^52 (the integer k sits in
/// the mantissa's low bits, two's complement mod 4). Every |x| ≤ 1e5 and finite (the caller
/// checks); `None` otherwise.
#[inline(always)]
fn sin_cos_lanes<const L: usize>(x: [f64; L]) -> Option<([f64; L], [f64; L])> {
    if !x.iter().all(|v| v.abs() <= 1e5) {
        return None; // NaN, or a reduction the one-round scheme does not cover
    }
    let mut y0 = [0.0; L];
    let mut y1 = [0.0; L];
    let mut quadrant = [0u64; L];
    for i in 0..L {
        let shifted = x[i] * INV_PIO2 + TO_INT;
        let k = shifted - TO_INT;
        let r = x[i] - k * PIO2_1;
        let w = k * PIO2_1T;
        y0[i] = r - w;
        y1[i] = (r - y0[i]) - w;
        quadrant[i] = shifted.to_bits();
    }
    let mut s = [0.0; L];
    let mut c = [0.0; L];
    for i in 0..L {
        let (ks, kc) = (kernel_sin(y0[i], y1[i]), kernel_cos(y0[i], y1[i]));
        let n = quadrant[i];
        // odd n swaps sin and cos; n = 2, 3 negate sin, n = 1, 2 negate cos (as the scalar path)
        let swap = (n & 1).wrapping_neg();
        let (sb, cb) = (ks.to_bits(), kc.to_bits());
        let (sv, cv) = ((sb & !swap) | (cb & swap), (cb & !swap) | (sb & swap));
        s[i] = f64::from_bits(sv ^ ((n & 2) << 62));
        c[i] = f64::from_bits(cv ^ ((n.wrapping_add(1) & 2) << 62));
    }
    Some((s, c))
}

/// sin(x + y) for |x| ≤ π/4, |y| ≪ ulp(x) (fdlibm `__kernel_sin`).
#[allow(clippy::excessive_precision)]
#[inline(always)]
fn kernel_sin(x: f64, y: f64) -> f64 {
    const S1: f64 = -1.666_666_666_666_663_243_48e-1;
    const S2: f64 = 8.333_333_333_322_489_461_24e-3;
    const S3: f64 = -1.984_126_982_985_794_931_34e-4;
    const S4: f64 = 2.755_731_370_707_006_767_89e-6;
    const S5: f64 = -2.505_076_025_340_686_341_95e-8;
    const S6: f64 = 1.589_690_995_211_550_102_21e-10;
    let z = x * x;
    let v = z * x;
    let r = S2 + z * (S3 + z * (S4 + z * (S5 + z * S6)));
    x - ((z * (0.5 * y - v * r) - y) - v * S1)
}

/// cos(x + y) for |x| ≤ π/4, |y| ≪ ulp(x) (fdlibm `__kernel_cos`, musl's form).
#[allow(clippy::excessive_precision)]
#[inline(always)]
fn kernel_cos(x: f64, y: f64) -> f64 {
    const C1: f64 = 4.166_666_666_666_660_190_37e-2;
    const C2: f64 = -1.388_888_888_887_410_957_49e-3;
    const C3: f64 = 2.480_158_728_947_672_941_78e-5;
    const C4: f64 = -2.755_731_435_139_066_330_35e-7;
    const C5: f64 = 2.087_572_321_298_174_827_90e-9;
    const C6: f64 = -1.135_964_755_778_819_482_65e-11;
    let z = x * x;
    let w = z * z;
    let r = z * (C1 + z * (C2 + z * C3)) + w * w * (C4 + z * (C5 + z * C6));
    let hz = 0.5 * z;
    let w = 1.0 - hz;
    w + (((1.0 - w) - hz) + (z * r - x * y))
}

/// sin θ_i and cos θ_i of the three angles θ1, θ2, θ3 of a state (indices 0, 1, 2).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Angles {
    pub s: [f64; 3],
    pub c: [f64; 3],
}

impl Angles {
    /// From θ1, θ2, θ3. A zero θ3 (no decorator) costs nothing. The legs' pairs are computed
    /// side by side ([`sin_cos_lanes`], two lanes), the same bits as two [`sin_cos`] calls
    /// (test `lanes_are_the_scalar_path`). Instructions per env-step (cachegrind,
    /// `profile_step`, 256 envs, random actions over the whole box): compass 18.8 k → 18.0 k,
    /// impulse 33.1 k → 31.9 k, decorator on leg B 97.8 k → 94.9 k, the default training env
    /// 122.4 k → 115.0 k. θ3 in a third and a (padding) fourth lane too measured worse (the
    /// decorator task 97.8 k → 98.2 k), so θ3 keeps the scalar path.
    #[inline]
    pub fn new(th1: f64, th2: f64, th3: f64) -> Self {
        let Some((s, c)) = sin_cos_lanes([th1, th2]) else {
            return Self::new_scalar(th1, th2, th3);
        };
        let (s3, c3) = if th3 == 0.0 { (0.0, 1.0) } else { sin_cos(th3) };
        Self {
            s: [s[0], s[1], s3],
            c: [c[0], c[1], c3],
        }
    }

    /// [`Angles::new`] one angle at a time (the lanes' reference, and NaN / huge angles).
    pub fn new_scalar(th1: f64, th2: f64, th3: f64) -> Self {
        let (s1, c1) = sin_cos(th1);
        let (s2, c2) = sin_cos(th2);
        let (s3, c3) = if th3 == 0.0 { (0.0, 1.0) } else { sin_cos(th3) };
        Self {
            s: [s1, s2, s3],
            c: [c1, c2, c3],
        }
    }

    /// Of the extended coordinates q = (xA, yA, θ1, θ2, θ3).
    #[inline]
    pub fn of(q: &nalgebra::Vector5<f64>) -> Self {
        Self::new(q[2], q[3], q[4])
    }

    /// cos(θ_i − θ_j).
    #[inline(always)]
    pub fn cos_diff(&self, i: usize, j: usize) -> f64 {
        self.c[i] * self.c[j] + self.s[i] * self.s[j]
    }

    /// sin(θ_i − θ_j).
    #[inline(always)]
    pub fn sin_diff(&self, i: usize, j: usize) -> f64 {
        self.s[i] * self.c[j] - self.c[i] * self.s[j]
    }

    /// u(θ_i) = (sin θ_i, cos θ_i).
    #[inline(always)]
    pub fn u(&self, i: usize) -> nalgebra::Vector2<f64> {
        nalgebra::Vector2::new(self.s[i], self.c[i])
    }

    /// u'(θ_i) = (cos θ_i, −sin θ_i).
    #[inline(always)]
    pub fn u_prime(&self, i: usize) -> nalgebra::Vector2<f64> {
        nalgebra::Vector2::new(self.c[i], -self.s[i])
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::FRAC_PI_4;

    fn ulp(v: f64) -> f64 {
        let a = v.abs();
        f64::from_bits(a.to_bits() + 1) - a
    }

    /// |fast − libm| ≤ 1 ulp of the result, or ≤ 2^-53 (half an ulp of 1) absolute near a zero
    /// of sin or cos, where the angles' own rounding (≥ 2^-53 at |θ| ≥ 1) is larger anyway.
    fn check(x: f64) {
        let (s, c) = sin_cos(x);
        let (s0, c0) = x.sin_cos();
        let tol = |v: f64| ulp(v).max(2f64.powi(-53));
        assert!((s - s0).abs() <= tol(s0), "sin({x:e}): {s:e} vs {s0:e}");
        assert!((c - c0).abs() <= tol(c0), "cos({x:e}): {c:e} vs {c0:e}");
    }

    #[test]
    fn within_one_ulp_of_libm() {
        let mut seed = 0x1234_5678_9abc_def0u64;
        for _ in 0..400_000 {
            seed = seed
                .wrapping_mul(6_364_136_223_846_793_005)
                .wrapping_add(1_442_695_040_888_963_407);
            let u = 2.0 * ((seed >> 11) as f64 / (1u64 << 53) as f64) - 1.0;
            for scale in [1e-3, 1.0, 20.0, 1e5] {
                check(scale * u);
            }
        }
        // Around multiples of π/4 and π/2, where quadrants change and the reduction cancels.
        for k in -64..=64 {
            for base in [std::f64::consts::FRAC_PI_2, std::f64::consts::FRAC_PI_4] {
                let x = f64::from(k) * base;
                for d in [-1e-12, -1e-15, 0.0, 1e-15, 1e-12] {
                    check(x + d);
                }
            }
        }
        for x in [0.0, -0.0, 1e-300, 5e-324, 1e5, -1e5] {
            check(x);
        }
    }

    /// The short path for |x| ≤ π/4 is the reduction's k = 0 case, bit for bit.
    #[test]
    fn short_path_is_the_reduced_path() {
        let reduce = |x: f64| {
            assert_eq!((x * INV_PIO2 + TO_INT) - TO_INT, 0.0);
            general_reduced_sin_cos(x)
        };
        for i in -1000..=1000 {
            let x = f64::from(i) / 1000.0 * std::f64::consts::FRAC_PI_4;
            let (s, c) = sin_cos(x);
            let (s0, c0) = reduce(x);
            assert_eq!(
                (s.to_bits(), c.to_bits()),
                (s0.to_bits(), c0.to_bits()),
                "{x}"
            );
        }
    }

    /// The k = ±1 shortcut gives the general reduction's bits, on a grid over
    /// π/4 < |x| < 3π/4 and at the ulps around the bounds (where x · 2/π ties).
    #[test]
    fn quarter_turn_path_is_the_reduced_path() {
        let mut xs: Vec<f64> = (0..=20_000)
            .map(|i| 0.7 + 1.8 * f64::from(i) / 20_000.0)
            .collect();
        for edge in [
            std::f64::consts::FRAC_PI_4,
            3.0 * std::f64::consts::FRAC_PI_4,
        ] {
            let mut v = edge;
            for _ in 0..64 {
                v = f64::from_bits(v.to_bits() - 1);
            }
            for _ in 0..128 {
                xs.push(v);
                v = f64::from_bits(v.to_bits() + 1);
            }
        }
        let mut shortcut = 0;
        for &x in &xs {
            for x in [x, -x] {
                let q = x * INV_PIO2;
                shortcut += usize::from(q.abs() > 0.5 && q.abs() < 1.5 && x.abs() > FRAC_PI_4);
                let (s, c) = sin_cos(x);
                let (s0, c0) = if x.abs() <= FRAC_PI_4 {
                    (kernel_sin(x, 0.0), kernel_cos(x, 0.0))
                } else {
                    general_reduced_sin_cos(x)
                };
                assert_eq!(
                    (s.to_bits(), c.to_bits()),
                    (s0.to_bits(), c0.to_bits()),
                    "{x:e}"
                );
            }
        }
        assert!(shortcut > 20_000, "{shortcut}");
    }

    /// The lanes give the scalar path's bits: over a grid through every quadrant, the
    /// octant bounds and their neighbouring ulps, signed zeros, and the fallbacks (NaN,
    /// ±inf, beyond 1e5). Fails on any one-bit difference.
    #[test]
    fn lanes_are_the_scalar_path() {
        let mut xs: Vec<f64> = (-4000..=4000).map(|i| f64::from(i) * 1e-3 * 2.3).collect();
        for k in -8..=8 {
            let b = f64::from(k) * FRAC_PI_4;
            let mut v = b;
            for _ in 0..4 {
                xs.push(v);
                v = v.next_up();
            }
            let mut v = b;
            for _ in 0..4 {
                xs.push(v);
                v = v.next_down();
            }
        }
        xs.extend([
            0.0,
            -0.0,
            1e-300,
            -1e-300,
            1e5,
            -1e5,
            1.00001e5,
            f64::NAN,
            f64::INFINITY,
        ]);
        let bits = |a: &Angles| (a.s.map(f64::to_bits), a.c.map(f64::to_bits));
        for (i, &x) in xs.iter().enumerate() {
            let y = xs[(i * 7 + 3) % xs.len()];
            for th3 in [0.0, -0.0, y, 0.3] {
                let (fast, slow) = (Angles::new(x, y, th3), Angles::new_scalar(x, y, th3));
                assert_eq!(bits(&fast), bits(&slow), "θ = ({x:e}, {y:e}, {th3:e})");
            }
        }
    }

    #[test]
    fn non_finite_and_large_arguments_fall_back() {
        assert!(sin_cos(f64::NAN).0.is_nan());
        assert!(sin_cos(f64::INFINITY).1.is_nan());
        assert_eq!(sin_cos(1e6), 1e6f64.sin_cos());
    }

    #[test]
    fn differences_match_direct_evaluation() {
        let a = Angles::new(0.7, -1.9, 2.4);
        let th: [f64; 3] = [0.7, -1.9, 2.4];
        for i in 0..3 {
            for j in 0..3 {
                assert!((a.cos_diff(i, j) - (th[i] - th[j]).cos()).abs() < 4e-16);
                assert!((a.sin_diff(i, j) - (th[i] - th[j]).sin()).abs() < 4e-16);
            }
        }
        assert_eq!(Angles::new(0.1, 0.2, 0.0).s[2], 0.0);
    }
}
