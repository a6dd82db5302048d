//! Reproducible random fields along the edge (seeded, precomputed on a grid, interpolated).

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Exp, StandardNormal};

/// A scalar field on a uniform grid along the pass coordinate, linearly interpolated
/// (continuous in s), held at its end values outside the grid.
#[derive(Debug, Clone, PartialEq)]
pub struct Field1D {
    x0: f64,
    dx: f64,
    values: Vec<f64>,
}

impl Field1D {
    /// A constant field.
    pub fn constant(value: f64) -> Self {
        Self {
            x0: 0.0,
            dx: 1.0,
            values: vec![value, value],
        }
    }

    /// A Gaussian field with exponential correlation `exp(−|Δx|/corr)` (a discretely sampled
    /// Ornstein–Uhlenbeck process, exact on the grid), mean `mean`, SD `sd`, clamped to
    /// `[lo, hi]` (the physical bounds the configuration gives).
    #[allow(clippy::too_many_arguments)]
    pub fn gaussian(
        seed: u64,
        stream: u64,
        x0: f64,
        x1: f64,
        corr: f64,
        mean: f64,
        sd: f64,
        lo: f64,
        hi: f64,
    ) -> Self {
        Self::lagged(false, seed, stream, x0, x1, corr, (mean, sd), (lo, hi))
    }

    /// A smooth Gaussian field: white noise through two identical first-order lags of length
    /// `scale`, so that the correlation is the Matérn-3/2 one, (1 + |Δx|/scale)·exp(−|Δx|/scale)
    /// (on the grid ρᵏ·(1 + k·tanh(Δx/scale)), within 0.5 % of it at Δx = scale/8), and the
    /// spectrum falls as k⁻⁴: the path is once differentiable, unlike [`Field1D::gaussian`]'s.
    /// Normalised to mean `mean` and SD `sd`, clamped to `[lo, hi]`; started `8·scale` before
    /// `x0` so that it is stationary there.
    #[allow(clippy::too_many_arguments)]
    pub fn gaussian_smooth(
        seed: u64,
        stream: u64,
        x0: f64,
        x1: f64,
        scale: f64,
        mean: f64,
        sd: f64,
        lo: f64,
        hi: f64,
    ) -> Self {
        Self::lagged(true, seed, stream, x0, x1, scale, (mean, sd), (lo, hi))
    }

    /// One (OU) or two (Matérn-3/2) first-order lags of white noise on the grid.
    #[allow(clippy::too_many_arguments)]
    fn lagged(
        twice: bool,
        seed: u64,
        stream: u64,
        x0: f64,
        x1: f64,
        scale: f64,
        (mean, sd): (f64, f64),
        (lo, hi): (f64, f64),
    ) -> Self {
        let dx = (scale / 8.0).clamp(1.0e-5, 1.0e-3);
        let n = (((x1 - x0) / dx).ceil() as usize).max(1) + 1;
        let mut rng = ChaCha8Rng::seed_from_u64(seed ^ stream.wrapping_mul(0x9E37_79B9_7F4A_7C15));
        let rho = (-dx / scale).exp();
        let q = (1.0 - rho * rho).sqrt();
        // z1 is a unit-variance AR(1) (stationary from its first value); z2 = ρ·z2 + q·z1 has
        // variance (1 + ρ²)/(1 − ρ²) and needs a warm-up to forget its start
        let norm = ((1.0 - rho * rho) / (1.0 + rho * rho)).sqrt();
        let warm = if twice {
            (8.0 * scale / dx).ceil() as usize
        } else {
            0
        };
        let mut z1: f64 = StandardNormal.sample(&mut rng);
        let mut z2 = z1 / norm;
        let mut values = Vec::with_capacity(n);
        for i in 0..(warm + n) {
            if i >= warm {
                let z = if twice { norm * z2 } else { z1 };
                values.push((mean + sd * z).clamp(lo, hi));
            }
            let e: f64 = StandardNormal.sample(&mut rng);
            z1 = rho * z1 + q * e;
            z2 = rho * z2 + q * z1;
        }
        Self { x0, dx, values }
    }

    /// Hard spots: Poisson-placed raised-cosine bumps of length `len` (m) with peak factor
    /// `peak`, on a base of 1. Overlapping bumps multiply.
    pub fn hard_spots(
        seed: u64,
        stream: u64,
        x0: f64,
        x1: f64,
        rate_per_m: f64,
        len: f64,
        peak: f64,
    ) -> Self {
        let dx = (len / 16.0).clamp(1.0e-5, 1.0e-3);
        let n = (((x1 - x0) / dx).ceil() as usize).max(1) + 1;
        let mut values = vec![1.0; n];
        if rate_per_m > 0.0 && peak > 1.0 {
            let mut rng =
                ChaCha8Rng::seed_from_u64(seed ^ stream.wrapping_mul(0x9E37_79B9_7F4A_7C15));
            let gap = Exp::new(rate_per_m).expect("rate > 0 checked");
            let mut c = x0 - len + gap.sample(&mut rng);
            while c < x1 + len {
                // Peak factor varies a little from spot to spot (±20 % of the excess).
                let p = 1.0 + (peak - 1.0) * rng.random_range(0.8..1.2);
                let i0 = (((c - len / 2.0 - x0) / dx).floor().max(0.0)) as usize;
                let i1 = ((((c + len / 2.0 - x0) / dx).ceil()).max(0.0) as usize).min(n - 1);
                for (i, v) in values.iter_mut().enumerate().take(i1 + 1).skip(i0) {
                    let x = x0 + i as f64 * dx;
                    let u = (x - c) / len;
                    if u.abs() < 0.5 {
                        let bump = 0.5 * (1.0 + (2.0 * std::f64::consts::PI * u).cos());
                        *v *= 1.0 + (p - 1.0) * bump;
                    }
                }
                c += gap.sample(&mut rng);
            }
        }
        Self { x0, dx, values }
    }

    /// Value at x (allocation-free).
    #[inline]
    pub fn at(&self, x: f64) -> f64 {
        let u = (x - self.x0) / self.dx;
        if u <= 0.0 || !u.is_finite() {
            return self.values[0];
        }
        let last = self.values.len() - 1;
        // u > 0: truncation is the floor (without a libm call); u ≥ last is held at the end
        // value (and keeps the cast in range)
        if u >= last as f64 {
            return self.values[last];
        }
        let i = u as usize;
        let f = u - i as f64;
        self.values[i] * (1.0 - f) + self.values[i + 1] * f
    }

    /// Grid spacing, m.
    pub fn spacing(&self) -> f64 {
        self.dx
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The interpolation as first written (`floor`, then the end check), to hold `at` to. (As
    /// first written, `i + 1` overflowed for u ≥ 2⁶⁴ (x ≈ 1e16 m on a 1 mm grid) and the
    /// index then panicked; `at` holds the end value there, as here with the saturating add.)
    fn at_by_floor(f: &Field1D, x: f64) -> f64 {
        let u = (x - f.x0) / f.dx;
        if u <= 0.0 || !u.is_finite() {
            return f.values[0];
        }
        let i = u.floor() as usize;
        if i.saturating_add(1) >= f.values.len() {
            return f.values[f.values.len() - 1];
        }
        let fr = u - i as f64;
        f.values[i] * (1.0 - fr) + f.values[i + 1] * fr
    }

    #[test]
    fn at_is_the_floor_interpolation_bit_for_bit_and_holds_its_ends() {
        let f = Field1D::gaussian(3, 1, 0.1, 0.2, 1e-3, 0.0, 1.0, -5.0, 5.0);
        let n = f.values.len();
        let last = *f.values.last().unwrap();
        let mut xs = vec![
            -1e300,
            -1.0,
            0.0,
            0.1,
            f64::NAN,
            f64::INFINITY,
            f64::NEG_INFINITY,
        ];
        xs.extend([1e300, 0.2, 0.3, f64::MAX]);
        // every grid point, just below and above it, and between
        for i in 0..n {
            let x = f.x0 + i as f64 * f.dx;
            xs.extend([x, x.next_down(), x.next_up(), x + 0.37 * f.dx]);
        }
        for x in xs {
            let (a, b) = (f.at(x), at_by_floor(&f, x));
            assert!(
                a == b || (a.is_nan() && b.is_nan()),
                "x = {x:e}: {a} vs {b}"
            );
        }
        assert_eq!(f.at(1e300), last);
        assert_eq!(f.at(f.x0 + (n - 1) as f64 * f.dx), last);
        let c = Field1D::constant(2.5);
        assert_eq!(c.at(0.5), 2.5);
        assert_eq!(c.at(7.0), 2.5);
    }
}
