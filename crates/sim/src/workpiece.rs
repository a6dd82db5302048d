//! The workpiece side of the plant: the rail edge the tool follows, the material the cutter
//! meets there, and the milling contact force.
//!
//! The plant talks to the workpiece only through [`Workpiece`]. [`EdgeWorkpiece`] is the
//! implementation the scenarios use: a switch-blade edge whose thin-edge thickness grows from
//! the tip (segment A/B) to its full value (segment C), a seeded burr field, a penalty normal
//! contact (as in the paper's ADAMS model, Section 5.2) and the tangential cutting law of
//! Eq. 11 (so that the feed per tooth, the tangential loop's actuator, sets the tangential
//! force, as Section 4.2 assumes).

use nalgebra::Vector3;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

use crate::scenario::Scenario;

/// The edge at arc length s (world frame): point, unit tangent (feed), unit normal (into the
/// material), binormal b = t × n.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EdgeFrame {
    pub p: Vector3<f64>,
    pub t: Vector3<f64>,
    pub n: Vector3<f64>,
    pub b: Vector3<f64>,
}

/// Milling force magnitudes: F_t resists the feed, F_n pushes the tool out of the material,
/// F_b along the binormal (signed), N.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct MillingForce {
    pub f_t: f64,
    pub f_n: f64,
    pub f_b: f64,
}

/// What the plant needs of a workpiece. Every method must be allocation-free.
pub trait Workpiece: Send + Sync {
    /// Edge length, m (material exists for 0 ≤ s ≤ length).
    fn length(&self) -> f64;
    /// The edge frame at s; outside [0, length] the edge is continued along its end tangents.
    fn frame(&self, s: f64) -> EdgeFrame;
    /// Material to remove beyond the intended surface at s, m (0 where there is no material):
    /// the uncut face lies at x_n = −stock(s) from the nominal tool point along n.
    fn stock(&self, s: f64) -> f64;
    /// The contact force at s for a cutter that is `depth` m into the material (≤ 0: no
    /// contact), moving into it at `depth_rate` m/s, with feed per tooth `fz` m.
    fn force(&self, s: f64, depth: f64, depth_rate: f64, fz: f64) -> MillingForce;
    /// The desired (reference) forces at s at the nominal feed: (f_dt, f_dn), N.
    fn reference(&self, s: f64) -> (f64, f64);
    /// Where the intended finished surface lies along n at s (x_n from the programmed path
    /// point), m: cutting beyond it is overcut. Default: at the programmed point.
    fn intended_surface(&self, _s: f64) -> f64 {
        0.0
    }
}

/// Parameters of [`EdgeWorkpiece`], all SI.
#[derive(Debug, Clone, PartialEq)]
pub struct EdgeParams {
    pub length: f64,
    /// Start point of the edge, world frame.
    pub origin: Vector3<f64>,
    /// Radius of the blade's plan curve (the switch curve), m; the edge bends toward −n.
    pub curve_radius: f64,
    /// Thin-edge thickness engaged by the cutter (a_p) at the tip and in full, m, and the
    /// length over which it grows, m.
    pub a_p_tip: f64,
    pub a_p_full: f64,
    pub ramp_length: f64,
    /// Normal stiffness factor of the thin edge (→ 1 over `stiffening`).
    pub normal_factor_tip: f64,
    /// Real edge vs programmed path along n: knots [s, offset], m.
    pub misalignment: Vec<[f64; 2]>,
    /// Where the normal stiffness grows from the tip factor to full, m.
    pub stiffening: [f64; 2],
    /// Longitudinal shift of the real profile relative to the program, m.
    pub registration: f64,
    /// Nominal radial depth beyond the burr, m.
    pub radial_depth: f64,
    /// Penalty stiffness of the full edge, N/m.
    pub contact_stiffness: f64,
    pub contact_damping: f64,
    /// Friction coefficient adding μ·F_n to the tangential force.
    pub friction: f64,
    /// K_F of Eq. 11.
    pub k_f: f64,
    pub flutes: u32,
    pub diameter: f64,
    /// Nominal feed per tooth, m.
    pub fz_nominal: f64,
    /// Burr field: mean, SD, correlation length, m; seed.
    pub burr_mean: f64,
    pub burr_sd: f64,
    pub burr_corr: f64,
    pub seed: u64,
}

/// The scenario's switch-blade edge.
#[derive(Debug, Clone)]
pub struct EdgeWorkpiece {
    p: EdgeParams,
    burr: Vec<f64>,
    burr_dx: f64,
    /// d^−0.86 of Eq. 11 (d in mm), a constant of the cutter.
    d_pow: f64,
}

const BURR_DX: f64 = 0.5e-3;
/// Soft bound of the burr field, in SDs of the underlying Gaussian.
pub const BURR_BOUND: f64 = 1.7;
/// Length of the lead-in chamfer at the start of the edge, m.
pub const ENTRY_CHAMFER: f64 = 0.2e-3;

impl EdgeWorkpiece {
    /// Build the edge of a scenario, starting at `origin` (world).
    pub fn from_scenario(sc: &Scenario, origin: Vector3<f64>) -> Self {
        let params = EdgeParams {
            length: sc.rail.length_mm * 1e-3,
            origin,
            curve_radius: 180.0,
            a_p_tip: sc.rail.tip_thickness_fraction * sc.process.axial_depth_mm * 1e-3,
            a_p_full: sc.process.axial_depth_mm * 1e-3,
            ramp_length: sc.rail.ramp_mm * 1e-3,
            normal_factor_tip: sc.process.normal_factor_tip,
            misalignment: sc
                .rail
                .misalignment_mm
                .iter()
                .map(|[s, d]| [s * 1e-3, d * 1e-3])
                .collect(),
            stiffening: [
                sc.rail.stiffening_from_mm * 1e-3,
                sc.rail.stiffening_to_mm * 1e-3,
            ],
            registration: sc.rail.registration_mm * 1e-3,
            radial_depth: sc.process.radial_depth_mm * 1e-3,
            contact_stiffness: sc.process.contact_stiffness_n_per_um * 1e6,
            contact_damping: sc.process.contact_damping_n_s_per_m,
            friction: sc.process.friction,
            k_f: sc.process.k_f,
            flutes: sc.cutter.flutes,
            diameter: sc.cutter.diameter_mm * 1e-3,
            fz_nominal: sc.feed.initial_mm_s * 1e-3
                / (sc.cutter.flutes as f64 * sc.cutter.spindle_rpm / 60.0),
            burr_mean: sc.burrs.mean_height_mm * 1e-3,
            burr_sd: sc.burrs.sd_height_mm * 1e-3,
            burr_corr: sc.burrs.correlation_mm * 1e-3,
            seed: sc.seed,
        };
        Self::new(params)
    }

    /// Build from parameters (the burr field is drawn here, once).
    pub fn new(p: EdgeParams) -> Self {
        let n = (p.length / BURR_DX).ceil() as usize + 2;
        let mut rng = ChaCha8Rng::seed_from_u64(p.seed ^ 0xb022_f1e1_d000);
        let white = Normal::new(0.0, 1.0).expect("unit normal");
        // AR(1) along s: correlation exp(-Δs/ℓ), stationary SD burr_sd.
        let rho = (-BURR_DX / p.burr_corr).exp();
        let innov = (1.0 - rho * rho).sqrt();
        // Burr heights are bounded (the preceding planing pass leaves no arbitrarily tall
        // burr): the Gaussian AR(1) value is softly bounded at ±BURR_BOUND SD by tanh and the
        // result rescaled to unit variance, so `sd_height_mm` is the field's SD.
        let mut x = white.sample(&mut rng);
        let mut z = Vec::with_capacity(n);
        for _ in 0..n {
            z.push(BURR_BOUND * (x / BURR_BOUND).tanh());
            x = rho * x + innov * white.sample(&mut rng);
        }
        let m = z.iter().sum::<f64>() / n as f64;
        let sd = (z.iter().map(|v| (v - m) * (v - m)).sum::<f64>() / n as f64)
            .sqrt()
            .max(1e-12);
        let burr = z
            .iter()
            .map(|v| (p.burr_mean + p.burr_sd * (v - m) / sd).max(0.0))
            .collect();
        let d_pow = (p.diameter * 1e3).powf(-0.86);
        Self {
            p,
            burr,
            burr_dx: BURR_DX,
            d_pow,
        }
    }

    pub fn params(&self) -> &EdgeParams {
        &self.p
    }

    /// Burr height at s, m.
    pub fn burr(&self, s: f64) -> f64 {
        if !(0.0..=self.p.length).contains(&s) {
            return 0.0;
        }
        let u = s / self.burr_dx;
        let i = (u.floor() as usize).min(self.burr.len() - 2);
        let w = u - i as f64;
        self.burr[i] * (1.0 - w) + self.burr[i + 1] * w
    }

    fn ramp(&self, s: f64) -> f64 {
        let u = (s / self.p.ramp_length).clamp(0.0, 1.0);
        u * u * (3.0 - 2.0 * u)
    }

    /// Engaged thin-edge thickness a_p at s on the programmed (nominal) blade, m.
    pub fn a_p_nominal(&self, s: f64) -> f64 {
        self.p.a_p_tip + (self.p.a_p_full - self.p.a_p_tip) * self.ramp(s)
    }

    /// Engaged thin-edge thickness a_p at s on the real blade (profile shifted by the
    /// registration error), m.
    pub fn a_p(&self, s: f64) -> f64 {
        self.a_p_nominal(s - self.p.registration)
    }

    fn stiffness_at(&self, u: f64) -> f64 {
        let [a, b] = self.p.stiffening;
        let v = ((u - a) / (b - a)).clamp(0.0, 1.0);
        let grow = v * v * (3.0 - 2.0 * v);
        self.p.contact_stiffness
            * (self.p.normal_factor_tip + (1.0 - self.p.normal_factor_tip) * grow)
    }

    /// Normal penalty stiffness at s on the real blade, N/m: the full-edge value scaled by
    /// the thin-edge factor.
    pub fn normal_stiffness(&self, s: f64) -> f64 {
        self.stiffness_at(s - self.p.registration)
    }

    /// The real edge's offset from the programmed path along n at s, m (+ = more material).
    pub fn misalignment(&self, s: f64) -> f64 {
        let k = &self.p.misalignment;
        match k.len() {
            0 => 0.0,
            _ if s <= k[0][0] => k[0][1],
            n if s >= k[n - 1][0] => k[n - 1][1],
            _ => {
                let i = k.partition_point(|x| x[0] <= s);
                let ([s0, d0], [s1, d1]) = (k[i - 1], k[i]);
                d0 + (d1 - d0) * (s - s0) / (s1 - s0).max(1e-12)
            }
        }
    }

    /// The contact force where the profile coordinate (programmed-blade arc length) is `u`.
    fn force_at(&self, u: f64, depth: f64, depth_rate: f64, fz: f64) -> MillingForce {
        if depth <= 0.0 {
            return MillingForce::default();
        }
        let a_p = self.a_p_nominal(u);
        let k = self.stiffness_at(u);
        // Penalty contact with damping that only pushes (no sticking pull-back).
        let f_n = (k * depth + self.p.contact_damping * depth_rate).max(0.0);
        let f_t = self.eq11(depth, fz, a_p) + self.p.friction * f_n;
        MillingForce { f_t, f_n, f_b: 0.0 }
    }

    /// Eq. 11 in its own units (lengths in mm, result in N): F = K_F·9.81·a_e^0.88·f_z^0.75·a_p·Z·d^−0.86.
    #[inline]
    fn eq11(&self, a_e: f64, fz: f64, a_p: f64) -> f64 {
        if a_e <= 0.0 || fz <= 0.0 {
            return 0.0;
        }
        self.p.k_f
            * 9.81
            * (a_e * 1e3).powf(0.88)
            * {
                // f_z^0.75 = √f·√√f (two square roots instead of a pow)
                let f = (fz * 1e3).sqrt();
                f * f.sqrt()
            }
            * (a_p * 1e3)
            * self.p.flutes as f64
            * self.d_pow
    }
}

impl Workpiece for EdgeWorkpiece {
    fn length(&self) -> f64 {
        self.p.length
    }

    fn frame(&self, s: f64) -> EdgeFrame {
        // Plan curve y(s) = −s²/(2R) bending away from the material (n ≈ +y), z constant.
        let sc = s.clamp(0.0, self.p.length);
        let r = self.p.curve_radius;
        let phi = sc / r;
        let (sp, cp) = railmill_robot::sincos::sin_cos(phi);
        let p_c = Vector3::new(r * sp, -r * (1.0 - cp), 0.0);
        let t = Vector3::new(cp, -sp, 0.0);
        let p = self.p.origin + p_c + t * (s - sc);
        let n = Vector3::new(sp, cp, 0.0);
        let b = t.cross(&n);
        EdgeFrame { p, t, n, b }
    }

    fn stock(&self, s: f64) -> f64 {
        if (0.0..=self.p.length).contains(&s) {
            // the blade's end has a small lead-in chamfer: the material face does not start as
            // a step (a step would make the entry depend on where a time step falls)
            let u = (s / ENTRY_CHAMFER).min(1.0);
            (self.p.radial_depth + self.burr(s) + self.misalignment(s)) * u * u * (3.0 - 2.0 * u)
        } else {
            0.0
        }
    }

    fn force(&self, s: f64, depth: f64, depth_rate: f64, fz: f64) -> MillingForce {
        if depth <= 0.0 || !(0.0..=self.p.length).contains(&s) {
            return MillingForce::default();
        }
        // The blade's end face: a cutter that arrives deeper than the programmed surface (a
        // force loop that advanced in free space) would otherwise meet the full depth as a
        // step at s = 0, whose timing within a step sets the entry impact. Its engagement
        // grows over the same lead-in as the stock (`ENTRY_CHAMFER`) instead.
        let (depth, depth_rate) = if s < ENTRY_CHAMFER {
            let u = s / ENTRY_CHAMFER;
            let w = u * u * (3.0 - 2.0 * u);
            (depth * w, depth_rate * w)
        } else {
            (depth, depth_rate)
        };
        self.force_at(s - self.p.registration, depth, depth_rate, fz)
    }

    fn intended_surface(&self, s: f64) -> f64 {
        // the programmed removal (radial depth and burr) taken from the real edge
        -self.misalignment(s.clamp(0.0, self.p.length))
    }

    fn reference(&self, s: f64) -> (f64, f64) {
        // The desired forces at the nominal engagement (nominal radial depth plus the mean
        // burr, the edge where it was programmed, no deflection) and the nominal feed.
        let s = s.clamp(0.0, self.p.length);
        let a_e = self.p.radial_depth + self.p.burr_mean;
        let f = self.force_at(s, a_e, 0.0, self.p.fz_nominal);
        (f.f_t, f.f_n)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn wp() -> EdgeWorkpiece {
        EdgeWorkpiece::from_scenario(&Scenario::preset("paper-sim").unwrap(), Vector3::zeros())
    }

    #[test]
    fn frame_is_orthonormal_and_right_handed_and_continuous() {
        let w = wp();
        for &s in &[-0.01, 0.0, 0.3, 1.0, 2.098, 2.2] {
            let f = w.frame(s);
            assert!((f.t.norm() - 1.0).abs() < 1e-12 && (f.n.norm() - 1.0).abs() < 1e-12);
            assert!(f.t.dot(&f.n).abs() < 1e-12);
            assert!((f.t.cross(&f.n) - f.b).norm() < 1e-12);
            let g = w.frame(s + 1e-6);
            assert!(((g.p - f.p) / 1e-6 - f.t).norm() < 1e-5, "s={s}");
        }
    }

    #[test]
    fn burr_field_has_its_statistics_and_is_seeded() {
        let w = wp();
        let n = 4000;
        let xs: Vec<f64> = (0..n).map(|i| w.burr(i as f64 * 0.5e-3)).collect();
        let mean = xs.iter().sum::<f64>() / n as f64;
        assert!((mean - w.p.burr_mean).abs() < 0.5 * w.p.burr_sd, "{mean}");
        let w2 = wp();
        assert_eq!(w.burr(0.7777), w2.burr(0.7777));
    }

    #[test]
    fn force_grows_with_depth_and_feed_and_reference_grows_into_c() {
        let w = wp();
        assert!(w.p.normal_factor_tip < 1.0);
        let fz = w.p.fz_nominal;
        let a = w.force(1.0, 50e-6, 0.0, fz);
        let b = w.force(1.0, 100e-6, 0.0, fz);
        let c = w.force(1.0, 50e-6, 0.0, 1.3 * fz);
        assert!(b.f_n > a.f_n && b.f_t > a.f_t && c.f_t > a.f_t);
        assert!(
            (c.f_n - a.f_n).abs() < 1e-12,
            "normal penalty does not depend on feed"
        );
        // Eq. 11: F_t ∝ f_z^0.75 (friction part aside)
        let ratio = (c.f_t - w.p.friction * c.f_n) / (a.f_t - w.p.friction * a.f_n);
        assert!((ratio - 1.3f64.powf(0.75)).abs() < 1e-9);
        assert_eq!(w.force(1.0, -1e-6, 0.0, fz), MillingForce::default());
        // the thin edge is softer along n than the full edge; the tangential law is the same
        let (ta, na) = w.reference(0.01);
        let (tc, nc) = w.reference(1.0);
        assert!(nc > 2.0 * na && tc > ta);
        assert!((w.normal_stiffness(1.0) - w.p.contact_stiffness).abs() < 1e-9);
        // the real edge lies where the misalignment knots put it (piecewise linear, held)
        let k = w.p.misalignment.clone();
        let mid = 0.5 * (k[1][0] + k[2][0]);
        assert!((w.misalignment(mid) - 0.5 * (k[1][1] + k[2][1])).abs() < 1e-12);
        assert_eq!(w.misalignment(5.0), k[k.len() - 1][1]);
        assert_eq!(w.misalignment(-1.0), k[0][1]);
    }
}
