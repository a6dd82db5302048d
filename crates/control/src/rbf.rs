//! The RBF network of Eqs. 19–25: six Gaussian neurons on the normalised input
//! E_net = [e_K, e_C, e_M] (Eq. 24, e = x_c of Eq. 23), centres fixed a priori and spread
//! uniformly over the normalised input cube (the six face centres ±r·e_i: symmetric, every
//! input axis covered by two neurons), a common width b = mean distance between centres,
//! weights initialised to zero.
//!
//! Reading of Eqs. 20–22/28: the network is the standard RBF identifier of the plant output
//! y = F_n/F_s (the normalised measured normal force) as a function of the impedance state;
//! its weights follow Δw_j = η·(y − y_m)·r_j / (ε + RᵀR) (the normalised form of the usual
//! identifier update Δw_j = η·(y − y_m)·r_j, stable for 0 < η < 2 whatever RᵀR is; η = 0.5 at
//! 1 ms). Eq. 25: ∂y/∂e_K ≈ Σ w_j r_j (c_j1 − e_K)/b², the plant Jacobian ∂F_n/∂x_c that the
//! gradient law of Eq. 27 needs.

use nalgebra::Vector3;

pub(crate) const NEURONS: usize = 6;

#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Rbf {
    centres: [Vector3<f64>; NEURONS],
    b2: f64,
    w: [f64; NEURONS],
    r: [f64; NEURONS],
    y_m: f64,
    pub eta: f64,
}

impl Rbf {
    pub fn new(radius: f64, eta: f64) -> Self {
        let mut centres = [Vector3::zeros(); NEURONS];
        for (i, c) in centres.iter_mut().enumerate() {
            c[i / 2] = if i % 2 == 0 { radius } else { -radius };
        }
        let mut sum = 0.0;
        let mut n = 0.0;
        for i in 0..NEURONS {
            for j in (i + 1)..NEURONS {
                sum += (centres[i] - centres[j]).norm();
                n += 1.0;
            }
        }
        let b = sum / n;
        Self {
            centres,
            b2: b * b,
            w: [0.0; NEURONS],
            r: [0.0; NEURONS],
            y_m: 0.0,
            eta,
        }
    }
    pub fn reset(&mut self) {
        self.w = [0.0; NEURONS];
        self.r = [0.0; NEURONS];
        self.y_m = 0.0;
    }
    /// Eqs. 19 and 21: hidden layer r_j and output y_m = Σ w_j r_j.
    pub fn forward(&mut self, xi: &Vector3<f64>) -> f64 {
        let mut y = 0.0;
        for j in 0..NEURONS {
            let d2 = (xi - self.centres[j]).norm_squared();
            self.r[j] = (-d2 / (2.0 * self.b2)).exp();
            y += self.w[j] * self.r[j];
        }
        self.y_m = y;
        y
    }
    /// Weight update (reading of Eq. 28) at the last `forward` point; returns y − y_m.
    pub fn learn(&mut self, y: f64) -> f64 {
        let err = y - self.y_m;
        let rr: f64 = self.r.iter().map(|r| r * r).sum();
        let g = self.eta * err / (1e-6 + rr);
        for j in 0..NEURONS {
            self.w[j] += g * self.r[j];
        }
        err
    }
    /// Eq. 25 at the last `forward` point (reuses its hidden layer; current weights).
    pub fn jacobian_at_last(&self, xi: &Vector3<f64>) -> f64 {
        let mut s = 0.0;
        for j in 0..NEURONS {
            s += self.w[j] * self.r[j] * (self.centres[j].x - xi.x) / self.b2;
        }
        s
    }
}

/// The network's shape and, at any point, its slope (Eq. 25), for the tests.
#[cfg(test)]
impl Rbf {
    pub fn centres(&self) -> &[Vector3<f64>; NEURONS] {
        &self.centres
    }
    pub fn width(&self) -> f64 {
        self.b2.sqrt()
    }
    pub fn weights(&self) -> &[f64; NEURONS] {
        &self.w
    }
    /// Eq. 25 at `xi` (uses the current weights): ∂y_m/∂ξ₁.
    pub fn jacobian(&self, xi: &Vector3<f64>) -> f64 {
        let mut s = 0.0;
        for j in 0..NEURONS {
            let d2 = (xi - self.centres[j]).norm_squared();
            let r = (-d2 / (2.0 * self.b2)).exp();
            s += self.w[j] * r * (self.centres[j].x - xi.x) / self.b2;
        }
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    #[test]
    fn eq19_centres_width_weights() {
        let r = Rbf::new(0.5, 0.5);
        let c = r.centres();
        assert_eq!(c.len(), 6);
        let mean: Vector3<f64> = c.iter().sum::<Vector3<f64>>() / 6.0;
        assert!(mean.norm() < 1e-12, "centres symmetric about the origin");
        for i in 0..3 {
            assert_eq!(
                c.iter().filter(|v| v[i].abs() > 0.0).count(),
                2,
                "two neurons per input axis"
            );
        }
        // Mean pairwise distance: 3 pairs at 2r, 12 pairs at r√2.
        let expect = (3.0 * 1.0 + 12.0 * 0.5 * 2f64.sqrt()) / 15.0;
        assert_relative_eq!(r.width(), expect, max_relative = 1e-12);
        assert!(r.weights().iter().all(|w| *w == 0.0));
    }

    #[test]
    fn eq21_25_28_identifier_learns_and_jacobian_matches_finite_difference() {
        let mut r = Rbf::new(0.5, 0.5);
        // Persistently exciting input, plant y = 0.3 + 0.6 ξ1.
        let mut err0 = 0.0;
        let mut err_end = 0.0;
        for k in 0..20_000 {
            let t = k as f64 * 1e-3;
            let xi = Vector3::new(
                0.5 * (7.0 * t).sin(),
                0.2 * (3.0 * t).cos(),
                0.1 * (11.0 * t).sin(),
            );
            r.forward(&xi);
            let e = r.learn(0.3 + 0.6 * xi.x).abs();
            if k < 100 {
                err0 += e;
            }
            if k >= 19_900 {
                err_end += e;
            }
        }
        assert!(err_end < 0.2 * err0, "identifier error {err0} → {err_end}");
        let xi = Vector3::new(0.1, 0.0, 0.0);
        let j = r.jacobian(&xi);
        let h = 1e-6;
        let (mut a, mut b) = (r, r);
        let fd = (a.forward(&(xi + Vector3::new(h, 0.0, 0.0)))
            - b.forward(&(xi - Vector3::new(h, 0.0, 0.0))))
            / (2.0 * h);
        assert_relative_eq!(j, fd, max_relative = 1e-5);
        // The slope itself is poorly identified at η = 0.5 (the fast normalised update tracks the
        // current value rather than the global shape); printed, and the reason fdafc takes the
        // Jacobian from a least-squares stiffness estimate instead (docs/paper-mapping.md, Eq. 25).
        println!("learned slope at ξ1 = 0.1: {j:.3} (plant: 0.6)");
    }
}
