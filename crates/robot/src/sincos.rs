//! A fast `sin_cos` for joint angles (the FK hot path computes one per revolute joint).
//!
//! Range reduction by k = round(x·2/π) with π/2 split in three parts (the first two with 32
//! significant bits, so `k·part` is exact for |k| < 2^20), then Taylor polynomials on
//! |r| ≤ π/4 (sin to r^17, cos to r^16; the first omitted terms are below 1e-17), evaluated by
//! Estrin's scheme (a short dependency chain). Beyond |x| = 1e5 it falls back to the standard
//! library. The test module checks it against `f64::sin_cos` to 4e-16 absolute.

const PIO2_A: f64 = 1.570_796_326_734_125_6; // 32 significant bits of π/2
const PIO2_B: f64 = 6.077_100_506_303_966e-11; // next 32 bits
const PIO2_C: f64 = 2.022_266_248_795_950_6e-21; // the rest
const TWO_OVER_PI: f64 = std::f64::consts::FRAC_2_PI;

/// Round-to-nearest constant: `x + MAGIC − MAGIC` rounds x to an integer for |x| < 2^51.
const MAGIC: f64 = 6_755_399_441_055_744.0;

/// The arithmetic the kernel needs: f64 itself, and on the AVX2 path four f64 in one register
/// (`lanes::Avx2::sin_cos4`), so that both evaluate the same IEEE operations in the same
/// order and give the same bits.
pub(crate) trait Real:
    Copy + std::ops::Add<Output = Self> + std::ops::Sub<Output = Self> + std::ops::Mul<Output = Self>
{
    /// The constant `x` (in every lane).
    fn c(self, x: f64) -> Self;
}

impl Real for f64 {
    #[inline(always)]
    fn c(self, x: f64) -> f64 {
        x
    }
}

/// Range reduction and the two polynomials: `(t, s, c)` with t = x·2/π + 1.5·2^52 (its low
/// bits hold the quadrant k), s = sin r, c = cos r for r = x − k·π/2.
#[inline(always)]
pub(crate) fn kernel<T: Real>(x: T) -> (T, T, T) {
    // Round to nearest by the 1.5·2^52 trick (no libm call on the x86-64 baseline, where
    // `f64::round` is a function call); exact for |x·2/π| < 2^51.
    let t = x * x.c(TWO_OVER_PI) + x.c(MAGIC);
    let k = t - x.c(MAGIC);
    let r = ((x - k * x.c(PIO2_A)) - k * x.c(PIO2_B)) - k * x.c(PIO2_C);
    let z = r * r;
    // sin r = r + r·z·P(z), cos r = 1 + z·Q(z) with the Taylor coefficients, both evaluated
    // by Estrin's scheme (pairs c_i + c_{i+1} z combined with z², z⁴): a dependency chain of
    // about six operations instead of Horner's sixteen (these polynomials are on the critical
    // path of forward kinematics, hence of the Jacobian and the DLS step).
    let z2 = z * z;
    let z4 = z2 * z2;
    let p01 = x.c(-1.0 / 6.0) + z * x.c(1.0 / 120.0);
    let p23 = x.c(-1.0 / 5040.0) + z * x.c(1.0 / 362_880.0);
    let p45 = x.c(-1.0 / 39_916_800.0) + z * x.c(1.0 / 6_227_020_800.0);
    let p67 = x.c(-1.0 / 1_307_674_368_000.0) + z * x.c(1.0 / 355_687_428_096_000.0);
    let pz = (p01 + z2 * p23) + z4 * (p45 + z2 * p67);
    let s = r + (r * z) * pz;
    let q01 = x.c(-0.5) + z * x.c(1.0 / 24.0);
    let q23 = x.c(-1.0 / 720.0) + z * x.c(1.0 / 40_320.0);
    let q45 = x.c(-1.0 / 3_628_800.0) + z * x.c(1.0 / 479_001_600.0);
    let q67 = x.c(-1.0 / 87_178_291_200.0) + z * x.c(1.0 / 20_922_789_888_000.0);
    let qz = (q01 + z2 * q23) + z4 * (q45 + z2 * q67);
    let c = x.c(1.0) + z * qz;
    (t, s, c)
}

/// Whether `x` takes the kernel (otherwise the standard library: NaN, |x| ≥ 1e5).
#[inline(always)]
pub(crate) fn in_kernel_range(x: f64) -> bool {
    !(x.is_nan() || x.abs() >= 1.0e5)
}

/// `(sin x, cos x)`.
#[inline(always)]
pub fn sin_cos(x: f64) -> (f64, f64) {
    if !in_kernel_range(x) {
        return x.sin_cos();
    }
    let (t, s, c) = kernel(x);
    // Quadrant without branches: swap on odd k, sign flips from bits of k.
    // k mod 4 from the bits of t (= 1.5·2^52 + k, one unit per ulp, and 2^51 ≡ 0 mod 4): the
    // same two low bits as `k as i64`, without a float-to-integer conversion on the chain.
    let ki = t.to_bits();
    let odd = ki & 1 == 1;
    let (a, b) = if odd { (c, s) } else { (s, c) };
    let sin = f64::from_bits(a.to_bits() ^ ((ki & 2) << 62));
    let cos = f64::from_bits(b.to_bits() ^ ((ki.wrapping_add(1) & 2) << 62));
    (sin, cos)
}

#[cfg(test)]
mod tests {
    use super::sin_cos;
    use crate::lanes::Lanes;

    /// `Lanes::sin_cos4` gives `sin_cos`'s bits on every lane implementation, in every
    /// quadrant and on the fallback (NaN, ±∞, |x| ≥ 1e5 in one lane of four).
    #[test]
    fn four_lane_sin_cos_is_bit_identical_to_the_scalar_one() {
        fn check<L: Lanes>(l: L, x: [f64; 4]) {
            let (s, c) = l.sin_cos4(x);
            for i in 0..4 {
                let (s0, c0) = sin_cos(x[i]);
                assert_eq!(s[i].to_bits(), s0.to_bits(), "sin {}", x[i]);
                assert_eq!(c[i].to_bits(), c0.to_bits(), "cos {}", x[i]);
            }
        }
        let n = 200_000;
        let specials = [f64::NAN, f64::INFINITY, -1e5, 3e7, -0.0, 0.0];
        for i in 0..n {
            let x = |k: usize| -40.0 + 80.0 * ((4 * i + k) as f64) / (4 * n) as f64;
            let mut v = [x(0), x(1), x(2), x(3)];
            check(crate::lanes::Portable::new(), v);
            check(crate::lanes::scalar::Scalar, v);
            #[cfg(target_arch = "x86_64")]
            if std::arch::is_x86_feature_detected!("avx2") {
                // SAFETY: AVX2 has just been detected, the contract of `new_unchecked`.
                let avx = unsafe { crate::lanes::Avx2::new_unchecked() };
                check(avx, v);
                if i % 1000 == 0 {
                    v[i / 1000 % 4] = specials[i / 1000 % specials.len()];
                    check(avx, v);
                }
            }
        }
    }

    #[test]
    fn matches_std() {
        let mut worst: f64 = 0.0;
        let n = 2_000_000;
        for i in 0..=n {
            let x = -40.0 + 80.0 * (i as f64) / (n as f64);
            let (s, c) = sin_cos(x);
            let (s0, c0) = x.sin_cos();
            worst = worst.max((s - s0).abs()).max((c - c0).abs());
        }
        assert!(worst < 4e-16, "worst abs error {worst:e}");
        for x in [0.0, -0.0, 1e-300, 1e5, -2e5, 1e300, f64::NAN, f64::INFINITY] {
            let (s, c) = sin_cos(x);
            let (s0, c0) = x.sin_cos();
            assert!((s - s0).abs() < 1e-15 || (s.is_nan() && s0.is_nan()), "{x}");
            assert!((c - c0).abs() < 1e-15 || (c.is_nan() && c0.is_nan()), "{x}");
        }
    }
}
