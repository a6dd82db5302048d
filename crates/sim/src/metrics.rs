//! Per-segment metrics of a run.
//!
//! Force figures are taken at the sensor rate from the sensor's own samples (the measured
//! milling force: the sensor reading less the tool's weight, rotated into the contact frame),
//! as the paper measures them. The tracking error is the paper's measure: the mean absolute
//! deviation between the measured force and the reference in force at that instant (for the
//! normal channel the controller's current reference F_dd, which FDAFC updates; for the
//! tangential channel f_dt).

use serde::Serialize;

/// What the run loop hands the metrics once per control cycle.
#[derive(Debug, Clone, Copy, Default)]
pub struct CycleRecord {
    /// Arc length of the path state, m.
    pub s: f64,
    /// True when a new sensor sample arrived this cycle (force fields are then valid).
    pub new_sample: bool,
    /// Measured milling force in the contact frame [t, n, b], N.
    pub force_tnb: [f64; 3],
    /// Tangential force reference f_dt, N.
    pub f_t_ref: f64,
    /// Normal force reference (F_dd), N.
    pub f_n_ref: f64,
    /// Commanded feed speed, m/s.
    pub feed_speed: f64,
    /// Feed per tooth at that feed, m.
    pub feed_per_tooth: f64,
    /// Where the cutter's side really is along n relative to the intended finished surface,
    /// m (+ = deeper than intended: overcut).
    pub surface_offset: f64,
    /// Where the cutter's side really is along n (the surface it leaves), m.
    pub surface_n: f64,
    /// True when the tool touches the workpiece.
    pub in_contact: bool,
}

/// ISO 4288 cut-off length for Ra in the 0.1–2 µm class, m.
pub const RA_CUTOFF_M: f64 = 0.8e-3;
const RA_WINDOW_CAP: usize = 8192;

/// Accumulates one segment.
#[derive(Debug, Clone)]
pub struct SegmentAccumulator {
    pub name: String,
    from: f64,
    to: f64,
    cutter_radius: f64,
    // force channel, at the sensor rate
    n_samples: u64,
    sum_et: f64,
    sum_en: f64,
    max_et: f64,
    max_en: f64,
    r_n: u64,
    r_mean: f64,
    r_m2: f64,
    r_min: f64,
    r_max: f64,
    // per cycle
    cycles: u64,
    time: f64,
    feed_sum: f64,
    feed_min: f64,
    feed_max: f64,
    fz_sq_sum: f64,
    overcut: f64,
    contact_cycles: u64,
    // roughness windows along s
    win: Vec<f64>,
    win_start: f64,
    ra_sum: f64,
    ra_windows: u64,
}

/// The metrics of one segment.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SegmentMetrics {
    pub name: String,
    pub from_mm: f64,
    pub to_mm: f64,
    /// Mean |F_t − f_dt| at the sensor rate, N.
    pub tangential_error_n: f64,
    /// Mean |F_n − F_dd| at the sensor rate, N.
    pub normal_error_n: f64,
    pub max_tangential_error_n: f64,
    pub max_normal_error_n: f64,
    /// Resultant measured force |F| at the sensor rate: mean, SD, peak-to-peak, N.
    pub mean_n: f64,
    pub sd_n: f64,
    pub p2p_n: f64,
    /// Deepest cut beyond the intended surface (thin-edge overcut), µm (0 = none).
    pub overcut_um: f64,
    /// Mean feed speed and its range, mm/s.
    pub feed_mean_mm_s: f64,
    pub feed_min_mm_s: f64,
    pub feed_max_mm_s: f64,
    /// Time spent in the segment, s.
    pub machining_time_s: f64,
    /// Fraction of the segment's cycles in contact.
    pub contact_fraction: f64,
    /// Roughness estimate Ra, µm = kinematic feed-mark part + deflection-waviness part.
    pub roughness_ra_um: f64,
    pub roughness_kinematic_um: f64,
    pub roughness_deflection_um: f64,
    /// Sensor samples the force figures are taken from.
    pub samples: u64,
}

impl SegmentAccumulator {
    /// A segment from `from` to `to` (m along the path); `cutter_radius` in m.
    pub fn new(name: &str, from: f64, to: f64, cutter_radius: f64) -> Self {
        Self {
            name: name.to_string(),
            from,
            to,
            cutter_radius,
            n_samples: 0,
            sum_et: 0.0,
            sum_en: 0.0,
            max_et: 0.0,
            max_en: 0.0,
            r_n: 0,
            r_mean: 0.0,
            r_m2: 0.0,
            r_min: f64::INFINITY,
            r_max: f64::NEG_INFINITY,
            cycles: 0,
            time: 0.0,
            feed_sum: 0.0,
            feed_min: f64::INFINITY,
            feed_max: f64::NEG_INFINITY,
            fz_sq_sum: 0.0,
            overcut: 0.0,
            contact_cycles: 0,
            win: Vec::with_capacity(RA_WINDOW_CAP),
            win_start: f64::NAN,
            ra_sum: 0.0,
            ra_windows: 0,
        }
    }

    /// True when `s` lies in this segment.
    pub fn contains(&self, s: f64) -> bool {
        s >= self.from && s < self.to
    }

    /// Add one control cycle (`dt` its period). Cycles outside the segment are ignored.
    pub fn push(&mut self, r: &CycleRecord, dt: f64) {
        if !self.contains(r.s) {
            return;
        }
        self.cycles += 1;
        self.time += dt;
        let v = r.feed_speed;
        self.feed_sum += v;
        self.feed_min = self.feed_min.min(v);
        self.feed_max = self.feed_max.max(v);
        self.fz_sq_sum += r.feed_per_tooth * r.feed_per_tooth;
        self.overcut = self.overcut.max(r.surface_offset);
        if r.in_contact {
            self.contact_cycles += 1;
        }
        if r.new_sample {
            let [ft, fn_, fb] = r.force_tnb;
            let et = (ft - r.f_t_ref).abs();
            let en = (fn_ - r.f_n_ref).abs();
            self.n_samples += 1;
            self.sum_et += et;
            self.sum_en += en;
            self.max_et = self.max_et.max(et);
            self.max_en = self.max_en.max(en);
            let res = (ft * ft + fn_ * fn_ + fb * fb).sqrt();
            self.r_n += 1;
            let d = res - self.r_mean;
            self.r_mean += d / self.r_n as f64;
            self.r_m2 += d * (res - self.r_mean);
            self.r_min = self.r_min.min(res);
            self.r_max = self.r_max.max(res);
        }
        // Roughness: the surface left is where the cutter's side really was; its waviness
        // within each cut-off length (mean removed: slow form changes are not roughness) is
        // the deflection part of Ra (force fluctuation → tool deflection → surface).
        if r.in_contact {
            if self.win_start.is_nan() {
                self.win_start = r.s;
            }
            if r.s - self.win_start >= RA_CUTOFF_M || self.win.len() == RA_WINDOW_CAP {
                self.close_window();
                self.win_start = r.s;
            }
            self.win.push(r.surface_n);
        }
    }

    fn close_window(&mut self) {
        if self.win.len() >= 8 {
            let n = self.win.len() as f64;
            let mean = self.win.iter().sum::<f64>() / n;
            let ra = self.win.iter().map(|x| (x - mean).abs()).sum::<f64>() / n;
            self.ra_sum += ra;
            self.ra_windows += 1;
        }
        self.win.clear();
    }

    /// The segment's figures.
    pub fn finish(mut self) -> SegmentMetrics {
        self.close_window();
        let ns = self.n_samples.max(1) as f64;
        let nc = self.cycles.max(1) as f64;
        let sd = if self.r_n > 1 {
            (self.r_m2 / (self.r_n - 1) as f64).sqrt()
        } else {
            0.0
        };
        // Kinematic feed-mark roughness of peripheral milling: the scallop of consecutive
        // tooth paths, h = f_z²/(8R), whose circular-arc profile has Ra ≈ f_z²/(31.2 R).
        let fz_rms_sq = self.fz_sq_sum / nc;
        let ra_kin = fz_rms_sq / (31.2 * self.cutter_radius);
        let ra_def = if self.ra_windows > 0 {
            self.ra_sum / self.ra_windows as f64
        } else {
            0.0
        };
        let finite = |x: f64| if x.is_finite() { x } else { 0.0 };
        SegmentMetrics {
            name: self.name,
            from_mm: self.from * 1e3,
            to_mm: self.to * 1e3,
            tangential_error_n: self.sum_et / ns,
            normal_error_n: self.sum_en / ns,
            max_tangential_error_n: self.max_et,
            max_normal_error_n: self.max_en,
            mean_n: self.r_mean,
            sd_n: sd,
            p2p_n: finite(self.r_max - self.r_min),
            overcut_um: self.overcut.max(0.0) * 1e6,
            feed_mean_mm_s: self.feed_sum / nc * 1e3,
            feed_min_mm_s: finite(self.feed_min) * 1e3,
            feed_max_mm_s: finite(self.feed_max) * 1e3,
            machining_time_s: self.time,
            contact_fraction: self.contact_cycles as f64 / nc,
            roughness_ra_um: (ra_kin + ra_def) * 1e6,
            roughness_kinematic_um: ra_kin * 1e6,
            roughness_deflection_um: ra_def * 1e6,
            samples: self.n_samples,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rec(s: f64, ft: f64, fn_: f64, new: bool) -> CycleRecord {
        CycleRecord {
            s,
            new_sample: new,
            force_tnb: [ft, fn_, 0.0],
            f_t_ref: 10.0,
            f_n_ref: 20.0,
            feed_speed: 5e-3,
            feed_per_tooth: 5e-3 / (4.0 * 400.0),
            surface_offset: -1e-6,
            surface_n: 0.0,
            in_contact: true,
        }
    }

    #[test]
    fn errors_and_resultant_statistics_match_hand_values() {
        let mut a = SegmentAccumulator::new("A", 0.0, 0.01, 5e-3);
        // samples: (ft, fn) = (12, 17), (8, 26), (10, 20) → |et| = 2, 2, 0; |en| = 3, 6, 0
        let data = [(12.0, 17.0), (8.0, 26.0), (10.0, 20.0)];
        for (i, (ft, fn_)) in data.iter().enumerate() {
            a.push(&rec(i as f64 * 1e-3, *ft, *fn_, true), 1e-3);
            // a held cycle in between: not a sample
            a.push(&rec(i as f64 * 1e-3 + 5e-4, 1e3, 1e3, false), 1e-3);
        }
        a.push(&rec(0.5, 1e3, 1e3, true), 1e-3); // outside the segment
        let m = a.finish();
        assert_eq!(m.samples, 3);
        assert!((m.tangential_error_n - 4.0 / 3.0).abs() < 1e-12);
        assert!((m.normal_error_n - 3.0).abs() < 1e-12);
        assert_eq!(m.max_normal_error_n, 6.0);
        let r: Vec<f64> = data.iter().map(|(a, b)| f64::hypot(*a, *b)).collect();
        let mean = r.iter().sum::<f64>() / 3.0;
        let sd = (r.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / 2.0).sqrt();
        assert!((m.mean_n - mean).abs() < 1e-12);
        assert!((m.sd_n - sd).abs() < 1e-12);
        let p2p =
            r.iter().cloned().fold(f64::MIN, f64::max) - r.iter().cloned().fold(f64::MAX, f64::min);
        assert!((m.p2p_n - p2p).abs() < 1e-12);
        assert!((m.machining_time_s - 6e-3).abs() < 1e-15);
        assert_eq!(m.overcut_um, 0.0);
        assert!((m.feed_mean_mm_s - 5.0).abs() < 1e-12);
    }

    #[test]
    fn roughness_sees_waviness_and_feed_marks() {
        // A sinusoidal deflection of amplitude 2 µm: Ra of a sine = 2A/π.
        let mut a = SegmentAccumulator::new("C", 0.0, 1.0, 5e-3);
        let v = 5e-3;
        let dt = 1e-3;
        for k in 0..20_000 {
            let s = v * dt * k as f64;
            let mut r = rec(s, 0.0, 0.0, false);
            r.surface_n = 2e-6 * (std::f64::consts::TAU * s / 0.2e-3).sin();
            a.push(&r, dt);
        }
        let m = a.finish();
        let expect = 2.0 * 2.0 / std::f64::consts::PI;
        assert!(
            (m.roughness_deflection_um - expect).abs() < 0.05 * expect,
            "{m:?}"
        );
        let fz: f64 = 5e-3 / 1600.0;
        assert!((m.roughness_kinematic_um - fz * fz / (31.2 * 5e-3) * 1e6).abs() < 1e-12);
    }
}
