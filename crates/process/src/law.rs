//! Cutting-force laws behind one trait.
//!
//! Both laws take the same [`Engagement`] (the local radial depth of cut in axial slices of
//! the cutter, from geometry) and [`CutKinematics`] (feed per tooth, spindle phase, time step)
//! and return the force the workpiece exerts on the tool, averaged over the time step, as
//! components along the contact frame (t, n, b).

use nalgebra::Vector3;

use crate::config::{CutterConfig, EmpiricalConfig, MechanisticConfig, MillingMode};

/// Most axial slices an engagement can have.
pub const MAX_SLICES: usize = 32;

/// The engagement of the cutter with the material, in axial slices.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Engagement {
    /// Number of slices in use.
    pub slices: usize,
    /// Width of one slice along the cutter axis, m.
    pub db: f64,
    /// Local radial depth of cut of each slice, m (≤ 0: not engaged).
    pub depth: [f64; MAX_SLICES],
    /// Axial position of each slice along the cutter axis from the tool point, m.
    pub z: [f64; MAX_SLICES],
    /// Multiplier on the cutting coefficients (hardness, hard spots).
    pub factor: f64,
}

impl Engagement {
    pub fn empty() -> Self {
        Self {
            slices: 0,
            db: 0.0,
            depth: [0.0; MAX_SLICES],
            z: [0.0; MAX_SLICES],
            factor: 1.0,
        }
    }

    /// Radial depth of cut a_e: the deepest slice, m.
    pub fn a_e(&self) -> f64 {
        self.depth[..self.slices]
            .iter()
            .fold(0.0_f64, |m, &d| m.max(d))
    }

    /// Axial depth of cut a_p: the engaged width along the cutter axis, m.
    pub fn a_p(&self) -> f64 {
        self.depth[..self.slices]
            .iter()
            .filter(|&&d| d > 0.0)
            .count() as f64
            * self.db
    }

    /// Engaged cross-section area (in the plane normal to the feed), m².
    pub fn area(&self) -> f64 {
        self.depth[..self.slices]
            .iter()
            .map(|&d| d.max(0.0))
            .sum::<f64>()
            * self.db
    }

    /// The same engagement with every slice `u` shallower (the edge yielded by u).
    pub fn shifted(&self, u: f64) -> Self {
        let mut e = *self;
        for d in e.depth[..e.slices].iter_mut() {
            *d -= u;
        }
        e
    }

    /// A rectangular engagement (a_e × a_p) for tests and references.
    pub fn rectangle(a_e: f64, a_p: f64, slices: usize) -> Self {
        let mut e = Self::empty();
        e.slices = slices.clamp(1, MAX_SLICES);
        e.db = a_p / e.slices as f64;
        for k in 0..e.slices {
            e.depth[k] = a_e;
            e.z[k] = -0.5 * a_p + (k as f64 + 0.5) * e.db;
        }
        e
    }
}

/// Kinematics of the cut over one time step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CutKinematics {
    /// Feed per tooth along t, m (Eq. 10: f_z = V/(Z′·n)).
    pub feed_per_tooth: f64,
    /// Feed per tooth along n (plunge into the material), m.
    pub plunge_per_tooth: f64,
    /// Spindle angle at the step start, rad.
    pub angle: f64,
    /// Spindle speed, rad/s.
    pub omega: f64,
    /// Time step, s.
    pub dt: f64,
}

/// A cutting force on the tool.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CutForce {
    /// Components along (t, n, b) of the force the workpiece exerts on the tool, N.
    pub tnb: Vector3<f64>,
    /// Force-weighted axial position along the cutter axis, m (for the torque).
    pub z_c: f64,
}

impl CutForce {
    pub const ZERO: CutForce = CutForce {
        tnb: Vector3::new(0.0, 0.0, 0.0),
        z_c: 0.0,
    };
}

/// A cutting-force law. Implementations must not allocate.
pub trait ForceLaw {
    /// Short name (`empirical`, `mechanistic`).
    fn name(&self) -> &'static str;
    /// Force on the tool averaged over [t, t + dt].
    fn force(&self, eng: &Engagement, kin: &CutKinematics) -> CutForce;
}

/// The paper's Eq. 11, F = K_F·9.81·a_e^0.88·f_z^0.75·a_p·Z″·d^−0.86, in the paper's units:
/// F in N with a_e, a_p, f_z, d in mm. Non-rectangular engagements are integrated slice by
/// slice (Eq. 11 is linear in a_p, so this is exact for a rectangle). The resultant is split
/// into tangential, normal (Eq. 14's C₁) and axial parts. Eq. 11 is a mean-force law: it has
/// no tooth-passing content.
#[derive(Debug, Clone, PartialEq)]
pub struct EmpiricalLaw {
    pub k_f: f64,
    pub exp_ae: f64,
    pub exp_fz: f64,
    pub exp_d: f64,
    pub c_t: f64,
    pub c_n: f64,
    pub c_b: f64,
    pub teeth: f64,
    pub diameter_mm: f64,
    /// Resistance sign of the feed-direction force (−1 for up milling, +1 for climb).
    pub t_sign: f64,
    /// K_F·9.81·Z″·d^−exp_d, precomputed (the per-step part is f_z^exp_fz·Σ a_e,k^exp_ae·Δb).
    pub constant: f64,
}

impl EmpiricalLaw {
    pub fn new(cfg: &EmpiricalConfig, cutter: &CutterConfig) -> Self {
        // normalised so that Eq. 11 is exactly the resultant (the config checks |c| ≈ 1)
        let norm = (cfg.c_t * cfg.c_t + cfg.c_n * cfg.c_n + cfg.c_b * cfg.c_b)
            .sqrt()
            .max(1e-12);
        Self {
            k_f: cfg.k_f,
            exp_ae: cfg.exp_ae,
            exp_fz: cfg.exp_fz,
            exp_d: cfg.exp_d,
            c_t: cfg.c_t / norm,
            c_n: cfg.c_n / norm,
            c_b: cfg.c_b / norm,
            teeth: f64::from(cutter.flutes),
            diameter_mm: cutter.diameter_mm,
            t_sign: match cutter.mode {
                MillingMode::Up => -1.0,
                MillingMode::Down => 1.0,
            },
            constant: cfg.k_f
                * 9.81
                * f64::from(cutter.flutes)
                * cutter.diameter_mm.powf(-cfg.exp_d),
        }
    }

    /// Eq. 11 for a rectangular cut, N, with inputs in mm (the paper's units).
    pub fn resultant_mm(&self, a_e_mm: f64, f_z_mm: f64, a_p_mm: f64) -> f64 {
        if a_e_mm <= 0.0 || f_z_mm <= 0.0 || a_p_mm <= 0.0 {
            return 0.0;
        }
        self.k_f
            * 9.81
            * a_e_mm.powf(self.exp_ae)
            * f_z_mm.powf(self.exp_fz)
            * a_p_mm
            * self.teeth
            * self.diameter_mm.powf(-self.exp_d)
    }
}

impl ForceLaw for EmpiricalLaw {
    fn name(&self) -> &'static str {
        "empirical"
    }

    fn force(&self, eng: &Engagement, kin: &CutKinematics) -> CutForce {
        let fz_mm = kin.feed_per_tooth * 1.0e3;
        if fz_mm <= 0.0 || eng.slices == 0 {
            return CutForce::ZERO;
        }
        let base = self.constant * fz_mm.powf(self.exp_fz) * eng.db * 1.0e3 * eng.factor;
        let mut f = 0.0;
        let mut fz = 0.0;
        for k in 0..eng.slices {
            let d = eng.depth[k];
            if d > 0.0 {
                let dfk = base * (d * 1.0e3).powf(self.exp_ae);
                f += dfk;
                fz += dfk * eng.z[k];
            }
        }
        if f <= 0.0 {
            return CutForce::ZERO;
        }
        CutForce {
            tnb: Vector3::new(self.t_sign * self.c_t * f, -self.c_n * f, -self.c_b * f),
            z_c: fz / f,
        }
    }
}

/// The mechanistic tooth-by-tooth law.
///
/// Each tooth j at immersion φ (measured from n toward the feed t) cuts a chip
/// h = f_t·sin φ + f_n·cos φ + (ρ_j − ρ_{j−1}) (feed and plunge per tooth, run-out ρ), where
/// it is inside the material (0 ≤ φ ≤ φ_ex = acos(1 − a_e/R) for that slice and tooth) and
/// h > 0. Forces per unit engaged edge length: tangential K_tc·h + K_te, radial K_rc·h + K_re,
/// axial K_ac·h + K_ae, with the Kienzle coefficient K_tc = kc1.1·h_m^−mc taken at the mean
/// chip thickness h_m of the slice's arc. The linear-in-h forces are integrated in closed
/// form over the angle the tooth sweeps in the step, so the result is the exact time average
/// over the step (a 1 kHz step sees the 1600 Hz tooth forces as a sensor would).
#[derive(Debug, Clone, PartialEq)]
pub struct MechanisticLaw {
    pub(crate) kc11: f64,
    pub(crate) mc: f64,
    pub(crate) radial_ratio: f64,
    pub(crate) axial_ratio: f64,
    pub(crate) k_te: f64,
    pub(crate) k_re: f64,
    pub(crate) k_ae: f64,
    pub(crate) radius: f64,
    pub(crate) teeth: usize,
    /// Helix lag per metre of axial position, rad/m.
    pub(crate) lag_per_m: f64,
    pub(crate) runout: [f64; 16],
    pub(crate) up: bool,
}

impl MechanisticLaw {
    pub fn new(cfg: &MechanisticConfig, cutter: &CutterConfig) -> Self {
        let teeth = (cutter.flutes as usize).min(16);
        let radius = 0.5 * cutter.diameter_mm * 1.0e-3;
        let mut runout = [0.0; 16];
        for (j, r) in runout.iter_mut().enumerate().take(teeth) {
            let pitch = 2.0 * std::f64::consts::PI * j as f64 / teeth as f64;
            *r = cutter.runout_um * 1.0e-6 * (cutter.runout_phase_deg.to_radians() + pitch).cos();
        }
        Self {
            kc11: cfg.kc11_n_mm2 * 1.0e6,
            mc: cfg.mc,
            radial_ratio: cfg.radial_ratio,
            axial_ratio: cfg.axial_ratio,
            k_te: cfg.k_te_n_mm * 1.0e3,
            k_re: cfg.k_re_n_mm * 1.0e3,
            k_ae: cfg.k_ae_n_mm * 1.0e3,
            radius,
            teeth,
            lag_per_m: cutter.helix_deg.to_radians().tan() / radius,
            runout,
            up: cutter.mode == MillingMode::Up,
        }
    }
}

/// Antiderivatives at φ of [1, sin, cos, sin·cos, sin², cos²].
#[inline]
pub(crate) fn prims(phi: f64) -> [f64; 6] {
    let (s, c) = phi.sin_cos();
    prims_sc(phi, s, c)
}

/// [`prims`] at φ with its sine `s` and cosine `c` known.
#[inline]
pub(crate) fn prims_sc(phi: f64, s: f64, c: f64) -> [f64; 6] {
    [
        phi,
        -c,
        s,
        0.5 * s * s,
        0.5 * phi - 0.5 * s * c,
        0.5 * phi + 0.5 * s * c,
    ]
}

/// Integrals over [a, b] of [1, sin, cos, sin·cos, sin², cos²].
#[inline]
pub(crate) fn integrals(a: f64, b: f64) -> [f64; 6] {
    let pa = prims(a);
    let pb = prims(b);
    [
        pb[0] - pa[0],
        pb[1] - pa[1],
        pb[2] - pa[2],
        pb[3] - pa[3],
        pb[4] - pa[4],
        pb[5] - pa[5],
    ]
}

const TWO_PI: f64 = 2.0 * std::f64::consts::PI;

impl ForceLaw for MechanisticLaw {
    fn name(&self) -> &'static str {
        "mechanistic"
    }

    fn force(&self, eng: &Engagement, kin: &CutKinematics) -> CutForce {
        let ft = kin.feed_per_tooth.max(0.0);
        let fnp = kin.plunge_per_tooth;
        let sweep = (kin.omega * kin.dt).abs();
        if eng.slices == 0 || sweep <= 0.0 {
            return CutForce::ZERO;
        }
        let r = self.radius;
        let zt = self.teeth;
        // Per tooth: run-out step dr = ρ_j − ρ_{j−1} and the angles where the chip
        // h = ft·sin φ + fn·cos φ + dr is positive: A·sin(φ+γ) > −dr (main lobe).
        let mut chip = [(0.0, 0.0, -1.0); 16];
        let amp = (ft * ft + fnp * fnp).sqrt();
        let gamma = fnp.atan2(ft);
        for (j, c) in chip.iter_mut().enumerate().take(zt) {
            let dr = self.runout[j] - self.runout[(j + zt - 1) % zt];
            *c = if amp <= 0.0 {
                if dr > 0.0 {
                    (dr, 0.0, std::f64::consts::PI)
                } else {
                    (dr, 0.0, -1.0)
                }
            } else {
                let q = -dr / amp;
                if q >= 1.0 {
                    (dr, 0.0, -1.0)
                } else if q <= -1.0 {
                    (dr, 0.0, std::f64::consts::PI)
                } else {
                    let a0 = q.asin();
                    (dr, (a0 - gamma).max(0.0), std::f64::consts::PI - a0 - gamma)
                }
            };
        }
        let mut acc = Vector3::zeros();
        let mut mz = 0.0;
        let mut wsum = 0.0;
        for k in 0..eng.slices {
            let d0 = eng.depth[k];
            if d0 + 1.0e-5 <= 0.0 {
                continue;
            }
            // Mean chip thickness of this slice's arc for the Kienzle coefficient.
            let a_mean = d0.clamp(1.0e-7, 2.0 * r);
            let phi_m = (1.0 - a_mean / r).clamp(-1.0, 1.0).acos();
            let h_m = (ft * (1.0 - phi_m.cos()) / phi_m.max(1.0e-9)).max(1.0e-7);
            let k_tc = eng.factor * self.kc11 * (h_m / 1.0e-3).powf(-self.mc);
            let k_rc = k_tc * self.radial_ratio;
            let k_ac = k_tc * self.axial_ratio;
            let (k_te, k_re, k_ae) = (
                eng.factor * self.k_te,
                eng.factor * self.k_re,
                eng.factor * self.k_ae,
            );
            let lag = self.lag_per_m * eng.z[k];
            // integrated force components in the slice, per unit slice width, angle-summed
            let mut st = 0.0;
            let mut sn = 0.0;
            let mut sb = 0.0;
            #[allow(clippy::needless_range_loop)]
            for j in 0..zt {
                let rho = self.runout[j];
                let d = d0 + rho;
                if d <= 0.0 {
                    continue;
                }
                let phi_ex = (1.0 - d / r).clamp(-1.0, 1.0).acos();
                let dr = chip[j].0;
                let (lo, hi) = (chip[j].1, chip[j].2.min(phi_ex));
                if hi <= lo {
                    continue;
                }
                // Tooth angle at the step start (φ increases with time for up milling).
                let base = kin.angle + TWO_PI * j as f64 / zt as f64 - lag;
                let (a, b) = if self.up {
                    (base, base + sweep)
                } else {
                    // climb: the tooth travels φ downward; mirror the sweep
                    (-(base + sweep), -base)
                };
                let ii = swept_integrals(a, b, lo, hi);
                if ii[0] == 0.0 {
                    continue;
                }
                // ∫h, ∫h·sin, ∫h·cos with h = ft·sin + fn·cos + dr
                let ih = ft * ii[1] + fnp * ii[2] + dr * ii[0];
                let ihs = ft * ii[4] + fnp * ii[3] + dr * ii[1];
                let ihc = ft * ii[3] + fnp * ii[5] + dr * ii[2];
                // dF_t·cos, dF_t·sin, dF_r·cos, dF_r·sin integrated
                let ft_c = k_tc * ihc + k_te * ii[2];
                let ft_s = k_tc * ihs + k_te * ii[1];
                let fr_c = k_rc * ihc + k_re * ii[2];
                let fr_s = k_rc * ihs + k_re * ii[1];
                let fa = k_ac * ih + k_ae * ii[0];
                if self.up {
                    // on the tool: t: −F_t cos φ − F_r sin φ; n: F_t sin φ − F_r cos φ
                    st += -ft_c - fr_s;
                    sn += ft_s - fr_c;
                } else {
                    // climb: the tooth velocity is reversed
                    st += ft_c - fr_s;
                    sn += -ft_s - fr_c;
                }
                sb += -fa;
            }
            let w = eng.db / sweep;
            let fk = Vector3::new(st * w, sn * w, sb * w);
            acc += fk;
            let mag = fk.norm();
            mz += mag * eng.z[k];
            wsum += mag;
        }
        CutForce {
            tnb: acc,
            z_c: if wsum > 0.0 { mz / wsum } else { 0.0 },
        }
    }
}

/// Integrals of [1, sin, cos, sin·cos, sin², cos²] over the part of the swept angle range
/// [a, b] (any reals, b ≥ a) that falls inside the engaged arc [lo, hi] ⊂ [0, 2π) repeated
/// every 2π.
#[inline]
pub(crate) fn swept_integrals(a: f64, b: f64, lo: f64, hi: f64) -> [f64; 6] {
    let mut out = [0.0; 6];
    // copies k of [lo, hi] + 2πk that overlap [a, b]
    let k0 = ((a - hi) / TWO_PI).ceil() as i64;
    let k1 = ((b - lo) / TWO_PI).floor() as i64;
    let mut full: Option<[f64; 6]> = None;
    let mut k = k0;
    while k <= k1 {
        let off = k as f64 * TWO_PI;
        let l = (lo + off).max(a);
        let h = (hi + off).min(b);
        if h > l {
            let p = if l == lo + off && h == hi + off {
                *full.get_or_insert_with(|| integrals(lo, hi))
            } else {
                integrals(l - off, h - off)
            };
            for i in 0..6 {
                out[i] += p[i];
            }
        }
        k += 1;
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn swept_integrals_cover_whole_turns() {
        // one full turn sees the whole arc once
        let full = integrals(0.1, 0.5);
        let got = swept_integrals(3.0, 3.0 + TWO_PI, 0.1, 0.5);
        for i in 0..6 {
            assert!(
                (got[i] - full[i]).abs() < 1e-12,
                "{i}: {} vs {}",
                got[i],
                full[i]
            );
        }
        // half inside
        let got = swept_integrals(0.3, 0.9, 0.1, 0.5);
        let want = integrals(0.3, 0.5);
        assert!((got[0] - want[0]).abs() < 1e-12);
        // outside
        let got = swept_integrals(1.0, 2.0, 0.1, 0.5);
        assert_eq!(got[0], 0.0);
        // wraps across 2π
        let got = swept_integrals(TWO_PI - 0.1, TWO_PI + 0.2, 0.1, 0.5);
        assert!((got[0] - 0.1).abs() < 1e-12);
    }
}
