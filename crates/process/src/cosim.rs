//! The co-simulation contact of Section 5.2: the reduced tool–edge interaction the simulated
//! cell integrates at every physics sub-step.
//!
//! The paper's ADAMS model does not cut tooth by tooth: a penalty contact between the cutter
//! and the rail edge gives the normal force, and the empirical law of Eq. 11 gives the cutting
//! force that resists the feed. [`CosimContact`] is that model, built on this crate's own rail
//! ([`crate::RailEdge`]: plan curve and lowering along the blade), burr field, edge error,
//! thin-edge stiffness profile, hard spots, cutter and Eq. 11 exponents, so that the simulator
//! and `railmill process` describe one rail. Its own parameters (`[cosim]`) are the penalty
//! contact and the engagement of the reduced model:
//!
//! * the material face lies `stock(s) = radial_depth + burr(s) + edge_error(s)` in front of the
//!   nominal tool point along the in-material normal n; a tool `depth` into it is pushed back by
//!   `F_n = k_n·factor(s)·depth + c_n·depth_rate` (never pulling: the penalty only pushes);
//! * the feed is resisted by `F_t = hard(s)·Eq. 11(a_e = depth, f_z, a_p) + μ·F_n`.
//!
//! [`MillingProcess::step`](crate::MillingProcess::step) is the full model (engagement from the
//! cross-section, tooth-by-tooth forces, edge yield, removal record); it costs 2.5–24 µs per call,
//! too much for a 5 kHz physics step over a 420 s pass, and its normal force is the cutting
//! force's own radial share, whereas Section 5.2's normal force is the contact's.
//!
//! Everything here is allocation-free after [`CosimContact::new`].

use nalgebra::Vector3;

use crate::config::ProcessConfig;

use crate::error::ProcessError;
use crate::field::Field1D;
use crate::geometry::{EdgeFrame, RailEdge};
use crate::process::MillingProcess;
use crate::profile::Profile;

railmill_core::params! {
    /// `[cosim]`: the reduced model's own parameters (the rest comes from the process config).
    pub struct CosimConfig in "cosim", ranges(p: ProcessConfig), error(ProcessError) {
        /// Penalty stiffness of the full edge along n, N/µm (scaled along the pass by
        /// `contact.k_edge_factor`).
        pub normal_stiffness_n_per_um: f64 = 0.06, "N/µm", Range::Closed(1e-4, 100.0);
        /// Penalty damping along n, N·s/m (acts only while it pushes).
        pub normal_damping_n_s_per_m: f64 = 200.0, "N·s/m", Range::Closed(0.0, 1e5);
        /// Friction coefficient: μ·F_n is added to the feed resistance.
        pub friction: f64 = 0.05, "", Range::Closed(0.0, 3.0);
        /// K_F of Eq. 11 for this model (the cutting force of Eq. 11 taken as the feed
        /// resistance), with the exponents of `[empirical]` and the cutter of `[cutter]`.
        pub k_f: f64 = 122.0, "", Range::Closed(1e-3, 1e4);
        /// Nominal radial depth of cut beyond the burr, mm.
        pub radial_depth_mm: f64 = 0.36, "mm", Range::Closed(0.0, 10.0);
        /// Axial depth of cut a_p (the thin edge's engaged thickness), mm.
        pub axial_depth_mm: f64 = 2.0, "mm", Range::Closed(0.01, 50.0);
        /// Length of the lead-in chamfer at the start of the material, mm: the stock and the
        /// engagement grow smoothly over it, so that the entry does not depend on where a time
        /// step falls.
        pub entry_chamfer_mm: f64 = 0.2, "mm", Range::Closed(1e-3, 10.0);
        /// Tooth-level forces on top of the mean contact ([`crate::ToothForces`]: tooth passing,
        /// the cutter's run-out and helix, regeneration); off, the contact is the tooth-averaged
        /// one the paper's co-simulation cut.
        pub tooth_forces: bool = false, "";
        /// Axial slices of the engagement for the helix lag of the tooth forces (1–32).
        pub tooth_slices: u32 = 4, "", Range::Closed(1.0, 32.0);
        /// With the tooth forces, the regenerative term: each tooth's instantaneous chip against
        /// the surface the teeth before it left, clamped at 0 (a tooth out of the cut takes none).
        pub tooth_regeneration: bool = true, "";
    }
}

/// The edge at pass coordinate s as the plant sees it (world frame): the nominal tool point
/// (the cutter axis where its periphery touches the real edge line), unit tangent (feed), unit
/// normal (into the material), binormal b = t × n.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CosimFrame {
    pub p: Vector3<f64>,
    pub t: Vector3<f64>,
    pub n: Vector3<f64>,
    pub b: Vector3<f64>,
}

/// Force magnitudes of the reduced model: F_t resists the feed, F_n pushes the tool out of the
/// material, F_b along the binormal (signed), N.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct CosimForce {
    pub f_t: f64,
    pub f_n: f64,
    pub f_b: f64,
}

/// The plant's frame at a rail frame: the nominal tool point is the edge point less one cutter
/// radius along n (the cutter axis where its periphery touches the real edge line).
#[inline]
fn nominal_frame(f: &EdgeFrame, radius: f64) -> CosimFrame {
    CosimFrame {
        p: f.point - f.n * radius,
        t: f.t,
        n: f.n,
        b: f.b,
    }
}

/// Section 5.2's contact on this crate's rail (immutable, allocation-free queries).
#[derive(Debug, Clone)]
pub struct CosimContact {
    edge: RailEdge,
    radius: f64,
    /// Where the material begins (the blade tip, or the pass start if the pass starts on the
    /// blade), m.
    start: f64,
    length: f64,
    burr_h: Field1D,
    burr_mean: f64,
    hard: Field1D,
    edge_err: Field1D,
    edge_knots: Profile,
    k_factor: Profile,
    k_n: f64,
    c_n: f64,
    mu: f64,
    radial_depth: f64,
    a_p_mm: f64,
    chamfer: f64,
    /// K_F·9.81·Z′·d^−e_d of Eq. 11 (d in mm): the constant part.
    eq11_const: f64,
    exp_ae: f64,
    exp_fz: f64,
    fz_nominal: f64,
    /// Eq. 11 at the nominal engagement and feed (without the hard-spot factor), N.
    eq11_nominal: f64,
}

impl CosimContact {
    /// The reduced contact of `process` (its rail, burrs, edge error, stiffness profile, hard
    /// spots, cutter, exponents and nominal cut) with the `[cosim]` parameters of its config.
    pub fn new(process: &MillingProcess) -> Self {
        let cfg = process.config();
        let c = &cfg.cosim;
        let d_mm = cfg.cutter.diameter_mm;
        let teeth = f64::from(cfg.cutter.flutes);
        let e = &cfg.empirical;
        let f = process.fields();
        let mut c = Self {
            edge: process.edge().clone(),
            radius: 0.5 * d_mm * 1e-3,
            start: (-cfg.pass.blade_start_mm * 1e-3).max(0.0),
            length: process.length(),
            burr_h: f.burr_h.clone(),
            burr_mean: cfg.burr.height_mean_mm * 1e-3,
            hard: f.hard.clone(),
            edge_err: f.edge_err.clone(),
            edge_knots: f.edge_knots.clone(),
            k_factor: f.k_factor.clone(),
            k_n: c.normal_stiffness_n_per_um * 1e6,
            c_n: c.normal_damping_n_s_per_m,
            mu: c.friction,
            radial_depth: c.radial_depth_mm * 1e-3,
            a_p_mm: c.axial_depth_mm,
            chamfer: c.entry_chamfer_mm * 1e-3,
            eq11_const: c.k_f * 9.81 * teeth * d_mm.powf(-e.exp_d),
            exp_ae: e.exp_ae,
            exp_fz: e.exp_fz,
            fz_nominal: process.feed_per_tooth(process.nominal_feed(), process.nominal_rpm()),
            eq11_nominal: 0.0,
        };
        c.eq11_nominal = c.eq11(c.radial_depth + c.burr_mean, c.fz_nominal);
        c
    }

    /// Pass length, m.
    pub fn length(&self) -> f64 {
        self.length
    }

    /// Where the material begins along the pass, m (the blade tip when the pass starts before
    /// it, else 0): material exists for start ≤ s ≤ length.
    pub fn material_start(&self) -> f64 {
        self.start
    }

    #[inline]
    fn on_material(&self, s: f64) -> bool {
        (self.start..=self.length).contains(&s)
    }

    /// Cutter radius, m.
    pub fn cutter_radius(&self) -> f64 {
        self.radius
    }

    /// The frame at s; outside [0, length] the rail's own smooth continuation.
    #[inline]
    pub fn frame(&self, s: f64) -> CosimFrame {
        nominal_frame(&self.edge.frame_at(s), self.radius)
    }

    /// Burr height at s, m (0 outside the pass).
    #[inline]
    pub fn burr(&self, s: f64) -> f64 {
        if self.on_material(s) {
            self.burr_h.at(s)
        } else {
            0.0
        }
    }

    /// The real edge's offset from the programmed path along n at s, m (+ = more material):
    /// the random edge error plus the knots of `edge_error.knots_mm`.
    #[inline]
    pub fn misalignment(&self, s: f64) -> f64 {
        self.edge_err.at(s) + self.edge_knots.at(s)
    }

    /// Normal penalty stiffness at s, N/m.
    #[inline]
    pub fn normal_stiffness(&self, s: f64) -> f64 {
        self.k_n * self.k_factor.at(s)
    }

    /// Smoothstep weight of the lead-in chamfer at s.
    #[inline]
    fn lead_in(&self, s: f64) -> f64 {
        let u = ((s - self.start) / self.chamfer).clamp(0.0, 1.0);
        u * u * (3.0 - 2.0 * u)
    }

    /// Material to remove beyond the nominal tool point at s, m (0 where there is none): the
    /// uncut face lies at x_n = −stock(s) along n.
    #[inline]
    pub fn stock(&self, s: f64) -> f64 {
        if self.on_material(s) {
            (self.radial_depth + self.burr(s) + self.misalignment(s)) * self.lead_in(s)
        } else {
            0.0
        }
    }

    /// The force at s on a cutter `depth` m into the material (≤ 0: none), moving into it at
    /// `depth_rate` m/s, with feed per tooth `fz` m.
    #[inline]
    pub fn force(&self, s: f64, depth: f64, depth_rate: f64, fz: f64) -> CosimForce {
        if depth <= 0.0 || !self.on_material(s) {
            return CosimForce::default();
        }
        // Over the lead-in the engagement grows with the stock, so that a cutter arriving
        // deeper than the programmed surface does not meet the full depth as a step.
        let w = if s < self.start + self.chamfer {
            self.lead_in(s)
        } else {
            1.0
        };
        self.force_at(s, depth * w, depth_rate * w, fz)
    }

    #[inline]
    fn force_at(&self, s: f64, depth: f64, depth_rate: f64, fz: f64) -> CosimForce {
        if depth <= 0.0 {
            return CosimForce::default();
        }
        let f_n = (self.normal_stiffness(s) * depth + self.c_n * depth_rate).max(0.0);
        let f_t = self.hard.at(s) * self.eq11(depth, fz) + self.mu * f_n;
        CosimForce { f_t, f_n, f_b: 0.0 }
    }

    /// Eq. 11 in its own units (lengths in mm, N): K_F·9.81·a_e^0.88·f_z^0.75·a_p·Z′·d^−0.86.
    #[inline]
    fn eq11(&self, a_e: f64, fz: f64) -> f64 {
        if a_e <= 0.0 || fz <= 0.0 {
            return 0.0;
        }
        let fz_mm = fz * 1e3;
        let fz_pow = if self.exp_fz == 0.75 {
            // f^0.75 = √f·√√f: two square roots instead of a pow
            let r = fz_mm.sqrt();
            r * r.sqrt()
        } else {
            fz_mm.powf(self.exp_fz)
        };
        self.eq11_const * (a_e * 1e3).powf(self.exp_ae) * fz_pow * self.a_p_mm
    }

    /// The desired forces at s: the nominal engagement (radial depth plus the mean burr, the
    /// edge where it was programmed, no deflection) at the nominal feed, (f_dt, f_dn), N.
    /// Where the program has no material to cut (before the blade's end, after the pass) the
    /// desired force is zero, and over the lead-in chamfer at the start of the material it
    /// grows with the nominal stock, as the stock itself does ([`CosimContact::stock`]): a
    /// force loop is not asked to push into free space.
    pub fn reference(&self, s: f64) -> (f64, f64) {
        if !self.on_material(s) {
            return (0.0, 0.0);
        }
        let a = self.radial_depth + self.burr_mean;
        if s < self.start + self.chamfer {
            let f = self.force_at(s, a * self.lead_in(s), 0.0, self.fz_nominal);
            return (f.f_t, f.f_n);
        }
        // force_at at the nominal engagement, with Eq. 11's constant part computed once
        let f_n = self.normal_stiffness(s) * a;
        (self.hard.at(s) * self.eq11_nominal + self.mu * f_n, f_n)
    }

    /// Where the intended finished surface lies along n at s (x_n from the nominal tool
    /// point), m: cutting beyond it is overcut. The programmed removal is taken from the real
    /// edge, so it moves with the edge error.
    pub fn intended_surface(&self, s: f64) -> f64 {
        -self.misalignment(s.clamp(0.0, self.length))
    }

    /// The reduced contact of the process configuration `cfg` (validated), without building
    /// the full model's reference-force table (which runs the configured force law along the
    /// whole pass and which this model does not use).
    pub fn from_config(cfg: ProcessConfig) -> Result<Self, ProcessError> {
        Ok(Self::new(&MillingProcess::build(cfg, false)?))
    }

    /// [`CosimContact::from_config`] with the rail placed so that the nominal tool point at
    /// s = 0 is `start` (world): `placement.origin_m` is replaced; the rail's heading is its
    /// own.
    pub fn placed_at(mut cfg: ProcessConfig, start: Vector3<f64>) -> Result<Self, ProcessError> {
        cfg.placement.origin_m = [0.0; 3];
        let at_origin = RailEdge::new(&cfg.blade, &cfg.pass, &cfg.placement).frame_at(0.0);
        let p0 = nominal_frame(&at_origin, 0.5 * cfg.cutter.diameter_mm * 1e-3).p;
        cfg.placement.origin_m = (start - p0).into();
        Self::from_config(cfg)
    }

    /// Nominal feed per tooth of the process's nominal cut (Eq. 10), m.
    pub fn nominal_feed_per_tooth(&self) -> f64 {
        self.fz_nominal
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ProcessConfig;

    fn contact() -> CosimContact {
        let mut cfg = ProcessConfig::preset("paper-sim").unwrap();
        cfg.pass.blade_start_mm = 0.0;
        cfg.placement.normal = crate::NormalConvention::Horizontal;
        cfg.edge_error.sd_mm = 0.0;
        cfg.edge_error.knots_mm = vec![[0.0, 1.0], [100.0, 2.0]];
        cfg.contact.k_edge_factor = vec![[0.0, 0.25], [250.0, 0.25], [400.0, 1.0]];
        CosimContact::new(&MillingProcess::new(cfg).unwrap())
    }

    #[test]
    fn frame_is_orthonormal_right_handed_and_continuous() {
        let c = contact();
        for &s in &[-0.01, 0.0, 0.3, 1.0, 2.098, 2.2] {
            let f = c.frame(s);
            assert!((f.t.norm() - 1.0).abs() < 1e-12 && (f.n.norm() - 1.0).abs() < 1e-12);
            assert!(f.t.dot(&f.n).abs() < 1e-12);
            assert!((f.t.cross(&f.n) - f.b).norm() < 1e-12);
            let g = c.frame(s + 1e-6);
            // the point moves along t in plan; the lowering's slope (≤ 2.5 %) is along b
            let d = (g.p - f.p) / 1e-6;
            assert!((d - f.t).dot(&f.t).abs() < 1e-4, "s={s}");
            assert!((d - f.t).dot(&f.n).abs() < 1e-4, "s={s}");
            assert!(d.dot(&f.b).abs() < 0.03, "s={s}");
        }
    }

    #[test]
    fn force_grows_with_depth_and_feed_and_only_pushes() {
        let c = contact();
        let fz = c.nominal_feed_per_tooth();
        let a = c.force(1.0, 50e-6, 0.0, fz);
        let b = c.force(1.0, 100e-6, 0.0, fz);
        let f = c.force(1.0, 50e-6, 0.0, 1.3 * fz);
        assert!(b.f_n > a.f_n && b.f_t > a.f_t && f.f_t > a.f_t);
        assert_eq!(
            f.f_n, a.f_n,
            "the penalty normal force does not depend on the feed"
        );
        let mu = c.mu;
        let ratio = (f.f_t - mu * f.f_n) / (a.f_t - mu * a.f_n);
        assert!((ratio - 1.3f64.powf(0.75)).abs() < 1e-9, "{ratio}");
        assert_eq!(c.force(1.0, -1e-6, 0.0, fz), CosimForce::default());
        // a fast retreat does not pull the tool in
        assert!(c.force(1.0, 10e-6, -1.0, fz).f_n == 0.0);
        // no material outside the pass
        assert_eq!(c.force(-1e-3, 1e-3, 0.0, fz), CosimForce::default());
        assert_eq!(c.stock(c.length() + 1e-3), 0.0);
    }

    #[test]
    fn thin_edge_is_softer_and_edge_error_follows_its_knots() {
        let c = contact();
        assert!((c.normal_stiffness(1.0) - 0.06e6).abs() < 1e-6);
        assert!((c.normal_stiffness(0.1) - 0.25 * 0.06e6).abs() < 1e-6);
        assert!((c.misalignment(0.05) - 1.5e-3).abs() < 1e-12);
        assert!((c.misalignment(1.0) - 2.0e-3).abs() < 1e-12);
        let (ta, na) = c.reference(0.1);
        let (tc, nc) = c.reference(1.0);
        assert!(nc > 3.0 * na && tc > ta);
        // the stock is the radial depth, the burr and the edge error (past the lead-in)
        let s = 0.5;
        let want = c.radial_depth + c.burr(s) + c.misalignment(s);
        assert!((c.stock(s) - want).abs() < 1e-15);
        assert!(c.stock(0.05e-3) < 0.5 * c.stock(0.5e-3));
    }

    #[test]
    fn material_begins_at_the_blade_tip() {
        let mut cfg = ProcessConfig::preset("paper-sim").unwrap();
        cfg.pass.blade_start_mm = -30.0;
        let c = CosimContact::new(&MillingProcess::new(cfg).unwrap());
        assert!((c.material_start() - 0.03).abs() < 1e-15);
        let fz = c.nominal_feed_per_tooth();
        assert_eq!(c.stock(0.029), 0.0);
        assert_eq!(c.force(0.029, 1e-3, 0.0, fz), CosimForce::default());
        assert!(c.stock(0.031) > 0.0 && c.force(0.031, 1e-4, 0.0, fz).f_n > 0.0);
    }

    #[test]
    fn reference_is_the_force_at_the_nominal_engagement() {
        let c = contact();
        let a = c.radial_depth + c.burr_mean;
        let s0 = c.material_start() + c.chamfer;
        for &s in &[s0, 0.1, 0.3, 1.0, 2.0] {
            let f = c.force_at(s, a, 0.0, c.fz_nominal);
            let (t, n) = c.reference(s);
            assert!((t - f.f_t).abs() < 1e-9 * f.f_t && (n - f.f_n).abs() < 1e-9 * f.f_n);
        }
        // no material, no desired force: before the blade's end and after the pass
        for s in [
            c.material_start() - 1e-3,
            c.material_start() - 1e-9,
            c.length() + 1e-6,
        ] {
            assert_eq!(c.reference(s), (0.0, 0.0), "at s = {s}");
        }
        // over the lead-in it grows from zero with the nominal stock
        let mut last = (0.0, 0.0);
        for k in 0..=20 {
            let s = c.material_start() + c.chamfer * k as f64 / 20.0;
            let r = c.reference(s);
            let f = c.force_at(s, a * c.lead_in(s), 0.0, c.fz_nominal);
            assert!((r.0 - f.f_t).abs() <= 1e-12 && (r.1 - f.f_n).abs() <= 1e-12);
            assert!(r.0 >= last.0 && r.1 >= last.1, "not monotone at s = {s}");
            last = r;
        }
        assert_eq!(c.reference(c.material_start()), (0.0, 0.0));
        let cfg = MillingProcess::preset("paper-sim")
            .unwrap()
            .config()
            .clone();
        let a = CosimContact::from_config(cfg.clone()).unwrap();
        let b = CosimContact::new(&MillingProcess::new(cfg).unwrap());
        assert_eq!(a.reference(0.5), b.reference(0.5));
        assert_eq!(a.stock(0.5), b.stock(0.5));
    }

    #[test]
    fn placed_at_puts_the_nominal_tool_point_at_s0_on_the_start() {
        let cfg = MillingProcess::preset("paper-experiment")
            .unwrap()
            .config()
            .clone();
        let start = Vector3::new(0.3, -1.1, 0.25);
        let c = CosimContact::placed_at(cfg.clone(), start).unwrap();
        assert!((c.frame(0.0).p - start).norm() < 1e-12);
        // the rest of the rail moves with it, unchanged
        let u = CosimContact::from_config(cfg).unwrap();
        let d = c.frame(0.0).p - u.frame(0.0).p;
        assert!((c.frame(0.7).p - u.frame(0.7).p - d).norm() < 1e-12);
        assert_eq!(c.stock(0.7), u.stock(0.7));
    }

    #[test]
    fn a_pass_that_ends_before_the_blade_tip_has_no_material_and_no_panic() {
        let mut cfg = ProcessConfig::preset("paper-sim").unwrap();
        cfg.pass.length_mm = 10.0;
        cfg.pass.blade_start_mm = -50.0;
        cfg.pass.segments.clear();
        let c = CosimContact::from_config(cfg).unwrap();
        assert!(c.material_start() > c.length());
        let fz = c.nominal_feed_per_tooth();
        assert_eq!(c.stock(0.005), 0.0);
        assert_eq!(c.force(0.005, 1e-3, 0.0, fz), CosimForce::default());
        assert!(c.reference(0.005).0.is_finite());
    }

    #[test]
    fn burr_is_the_process_burr_field() {
        let mut cfg = ProcessConfig::preset("paper-sim").unwrap();
        cfg.pass.blade_start_mm = 0.0;
        let p = MillingProcess::new(cfg).unwrap();
        let c = CosimContact::new(&p);
        for &s in &[0.01, 0.5, 1.7] {
            assert_eq!(c.burr(s), p.burr_height(s));
        }
    }
}
