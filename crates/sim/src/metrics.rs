//! Per-segment metrics of a run.
//!
//! Force figures are taken at the sensor rate from the sensor's own samples (the measured
//! milling force: the sensor reading less the tool's weight, rotated into the contact frame),
//! as the paper measures them. The tracking error is the mean absolute deviation between the
//! measured force and the path's nominal reference at that instant (f_dt, f_dn): one definition
//! for every controller. Beside it, `normal_error_own_ref_n` is the paper's own measure for a
//! controller that moves its normal reference (FDAFC's F_dd after the feed coupling): the
//! deviation from the reference the controller itself was tracking (equal to the nominal one
//! for the others).
//!
//! (About 460 lines of code; the unit tests of each metric's definition below make the file longer.)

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
    /// Nominal normal force reference of the path f_dn, N (the error definition).
    pub f_n_ref: f64,
    /// The normal force reference the controller was tracking (F_dd for FDAFC), N.
    pub f_n_ref_own: f64,
    /// The controller's estimate of ∂F_n/∂x_c, N/m (0 when it has none or out of contact).
    pub jacobian: f64,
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
    /// The workpiece's contact stiffness along n at s, N/m, for the paper's displacement
    /// error (normal error / stiffness); 0 or not finite where it is not known (a real cell).
    pub contact_stiffness: f64,
}

/// ISO 4288 cut-off length λc for Ra in the 0.1–2 µm class, m.
pub const RA_CUTOFF_M: f64 = 0.8e-3;
/// Pitch along s on which the surface profile is resampled for the roughness filter, m. The
/// profile is the cutter's n-position at the control rate (5 µm apart at 5 mm/s and 1 kHz):
/// it has no content below ~10 µm wavelength; the feed marks are added analytically.
pub const RA_PITCH_M: f64 = 10e-6;
/// The Gaussian weighting function is truncated at ±λc (its weight there is 6.5·10⁻⁷ of the
/// peak), so the filter spans 2·λc/pitch + 1 profile points.
const RA_HALF: usize = (RA_CUTOFF_M / RA_PITCH_M) as usize;
const RA_SPAN: usize = 2 * RA_HALF + 1;
/// α of the ISO 16610-21 Gaussian profile filter, √(ln 2 / π): 50 % transmission at λc.
const RA_ALPHA: f64 = 0.469_718_639_349_825_9;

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
    overcut_sum: f64,
    contact_cycles: u64,
    // roughness: the surface profile resampled on a fixed s pitch in a ring of RA_SPAN points
    // (preallocated), the Gaussian mean line at the ring's centre point, Σ|roughness|
    ra_ring: Vec<f64>,
    ra_weights: Vec<f64>,
    ra_len: usize,
    ra_head: usize,
    ra_next_s: f64,
    ra_prev: (f64, f64),
    ra_abs_sum: f64,
    ra_points: u64,
    sum_dx: f64,
    sum_k: f64,
    n_k: u64,
    sum_en_own: f64,
    // signed errors (F − F_ref) and their squares: the constant and the varying part
    sum_et_signed: f64,
    sum_en_signed: f64,
    sum_et_sq: f64,
    sum_en_sq: f64,
    id: IdAccumulator,
}

/// Sums for the identification figures of a controller's ∂F_n/∂x_c estimate against the
/// contact's stiffness (cycles in contact with an estimate and a known stiffness).
#[derive(Debug, Clone, Copy, Default)]
struct IdAccumulator {
    n: u64,
    sj: f64,
    sk: f64,
    sjj: f64,
    skk: f64,
    sjk: f64,
    s_rel: f64,
}

/// How well a controller's ∂F_n/∂x_c estimate (its `Diagnostics::jacobian`: the least-squares
/// estimate for fdafc and pi-admittance-gs, the RBF network's Eq. 25 for fdafc-paper) matches
/// the contact stiffness of the workpiece where the tool is, over the cycles in contact.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Identification {
    /// Cycles the figures are taken over.
    pub cycles: u64,
    /// Mean estimate and mean true stiffness, N/µm.
    pub estimate_mean_n_per_um: f64,
    pub true_mean_n_per_um: f64,
    /// Mean |estimate − true| / true.
    pub relative_error_mean: f64,
    /// Pearson correlation of estimate and true stiffness over the cycles (0 when either is
    /// constant).
    pub correlation: f64,
}

/// The metrics of one segment.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SegmentMetrics {
    pub name: String,
    pub from_mm: f64,
    pub to_mm: f64,
    /// Mean |F_t − f_dt| at the sensor rate, N.
    pub tangential_error_n: f64,
    /// Mean |F_n − f_dn| at the sensor rate, N (against the nominal reference, every
    /// controller).
    pub normal_error_n: f64,
    /// Mean |F_n − F_ref| against the reference the controller was tracking (the paper's
    /// measure for FDAFC, F_dd; the nominal f_dn for the others), N.
    pub normal_error_own_ref_n: f64,
    pub max_tangential_error_n: f64,
    pub max_normal_error_n: f64,
    /// The error split into its constant and its varying part: the signed mean of
    /// F_t − f_dt and F_n − f_dn over the segment (the constant part, which integral action
    /// removes), N, and the SD of each about that mean (the varying part), N.
    pub tangential_error_bias_n: f64,
    pub tangential_error_varying_n: f64,
    pub normal_error_bias_n: f64,
    pub normal_error_varying_n: f64,
    /// Resultant measured force |F| at the sensor rate: mean, SD, peak-to-peak, N.
    pub mean_n: f64,
    pub sd_n: f64,
    pub p2p_n: f64,
    /// Deepest cut beyond the intended surface (thin-edge overcut), µm (0 = none).
    pub overcut_um: f64,
    /// Mean cut beyond the intended surface over the cycles in contact (negative offsets, i.e.
    /// material left, count as 0), µm: a sustained overcut, where `overcut_um` is the worst
    /// single place (an entry gouge shows in the maximum, not here).
    pub overcut_mean_um: f64,
    /// Mean feed speed and its range, mm/s.
    pub feed_mean_mm_s: f64,
    pub feed_min_mm_s: f64,
    pub feed_max_mm_s: f64,
    /// Time spent in the segment, s.
    pub machining_time_s: f64,
    /// Fraction of the segment's cycles in contact.
    pub contact_fraction: f64,
    /// Roughness estimate Ra, µm = kinematic feed-mark part + tool-path part (the cutter's
    /// n-position along s through the ISO 16610-21 Gaussian roughness filter, λc = 0.8 mm).
    pub roughness_ra_um: f64,
    pub roughness_kinematic_um: f64,
    pub roughness_deflection_um: f64,
    /// Sensor samples the force figures are taken from.
    pub samples: u64,
    /// The paper's displacement error (Section 5.2, "based on the estimated environmental
    /// stiffness"): mean of |F_n − F_dd| / k(s) over the samples, k(s) the contact stiffness
    /// where each was taken, µm. `None` where the stiffness is not known.
    pub displacement_error_um: Option<f64>,
    /// Mean contact stiffness over those samples, N/µm.
    pub contact_stiffness_n_per_um: Option<f64>,
    /// The controller's ∂F_n/∂x_c estimate against the contact stiffness (`None` when the
    /// controller reports no estimate or the stiffness is not known).
    pub identification: Option<Identification>,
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
            overcut_sum: 0.0,
            contact_cycles: 0,
            ra_ring: vec![0.0; RA_SPAN],
            ra_weights: {
                // s(x) = exp(−π (x / (α λc))²), normalised over the truncated span
                let w: Vec<f64> = (0..RA_SPAN)
                    .map(|i| {
                        let x = (i as f64 - RA_HALF as f64) * RA_PITCH_M / (RA_ALPHA * RA_CUTOFF_M);
                        (-std::f64::consts::PI * x * x).exp()
                    })
                    .collect();
                let sum: f64 = w.iter().sum();
                w.into_iter().map(|v| v / sum).collect()
            },
            ra_len: 0,
            ra_head: 0,
            ra_next_s: f64::NAN,
            ra_prev: (f64::NAN, f64::NAN),
            ra_abs_sum: 0.0,
            ra_points: 0,
            sum_dx: 0.0,
            sum_k: 0.0,
            n_k: 0,
            sum_en_own: 0.0,
            sum_et_signed: 0.0,
            sum_en_signed: 0.0,
            sum_et_sq: 0.0,
            sum_en_sq: 0.0,
            id: IdAccumulator::default(),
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
            self.overcut_sum += r.surface_offset.max(0.0);
            let (j, k) = (r.jacobian, r.contact_stiffness);
            if j != 0.0 && j.is_finite() && k.is_finite() && k > 0.0 {
                let i = &mut self.id;
                i.n += 1;
                i.sj += j;
                i.sk += k;
                i.sjj += j * j;
                i.skk += k * k;
                i.sjk += j * k;
                i.s_rel += (j - k).abs() / k;
            }
        }
        if r.new_sample {
            let [ft, fn_, fb] = r.force_tnb;
            let (et_s, en_s) = (ft - r.f_t_ref, fn_ - r.f_n_ref);
            self.sum_et_signed += et_s;
            self.sum_en_signed += en_s;
            self.sum_et_sq += et_s * et_s;
            self.sum_en_sq += en_s * en_s;
            let et = et_s.abs();
            let en = en_s.abs();
            self.sum_en_own += (fn_ - r.f_n_ref_own).abs();
            self.n_samples += 1;
            self.sum_et += et;
            self.sum_en += en;
            self.max_et = self.max_et.max(et);
            self.max_en = self.max_en.max(en);
            if r.contact_stiffness.is_finite() && r.contact_stiffness > 0.0 {
                self.sum_dx += en / r.contact_stiffness;
                self.sum_k += r.contact_stiffness;
                self.n_k += 1;
            }
            let res = (ft * ft + fn_ * fn_ + fb * fb).sqrt();
            self.r_n += 1;
            let d = res - self.r_mean;
            self.r_mean += d / self.r_n as f64;
            self.r_m2 += d * (res - self.r_mean);
            self.r_min = self.r_min.min(res);
            self.r_max = self.r_max.max(res);
        }
        // Roughness: the surface left is where the cutter's side really was. Its profile along
        // s goes through the ISO 16610-21 Gaussian filter (λc = 0.8 mm): the mean line is the
        // Gaussian-weighted average over ±λc, the roughness profile is the surface less its
        // mean line, and Ra its mean absolute value. Longer waves (the force loop following
        // the burr field, form) are waviness, not roughness. A contact gap restarts the
        // profile; the first and last λc of each stretch are not evaluated (the filter's
        // run-in, as ISO 4288 discards them).
        if r.in_contact {
            let (s0, z0) = self.ra_prev;
            if self.ra_next_s.is_nan() || r.s > s0 + 50.0 * RA_PITCH_M {
                // first point, or a jump along s: restart the profile here
                self.ra_len = 0;
                self.ra_next_s = r.s;
                self.ra_push(r.surface_n);
                self.ra_next_s += RA_PITCH_M;
            } else {
                // the profile points between the previous record and this one, interpolated
                // linearly in s (records come at the control rate, not at a fixed pitch)
                while r.s >= self.ra_next_s && r.s > s0 {
                    let w = (self.ra_next_s - s0) / (r.s - s0);
                    self.ra_push(z0 + (r.surface_n - z0) * w);
                    self.ra_next_s += RA_PITCH_M;
                }
            }
            self.ra_prev = (r.s, r.surface_n);
        } else {
            self.ra_next_s = f64::NAN;
        }
    }

    fn ra_push(&mut self, z: f64) {
        self.ra_ring[self.ra_head] = z;
        self.ra_head += 1;
        if self.ra_head == RA_SPAN {
            self.ra_head = 0;
        }
        self.ra_len = (self.ra_len + 1).min(RA_SPAN);
        if self.ra_len == RA_SPAN {
            // the oldest point is at ra_head; the centre RA_HALF after it. The ring read
            // oldest first is its two contiguous pieces [head..] then [..head]: the weights
            // go over them in that order (the same products summed in the same order as an
            // index taken mod RA_SPAN, without an integer division per point).
            let (newer, older) = self.ra_ring.split_at(self.ra_head);
            let (w_older, w_newer) = self.ra_weights.split_at(older.len());
            let mut mean_line = 0.0;
            for (w, z) in w_older.iter().zip(older) {
                mean_line += w * z;
            }
            for (w, z) in w_newer.iter().zip(newer) {
                mean_line += w * z;
            }
            let centre = self.ra_ring[(self.ra_head + RA_HALF) % RA_SPAN];
            self.ra_abs_sum += (centre - mean_line).abs();
            self.ra_points += 1;
        }
    }

    /// The segment's figures.
    pub fn finish(self) -> SegmentMetrics {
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
        let ra_def = if self.ra_points > 0 {
            self.ra_abs_sum / self.ra_points as f64
        } else {
            0.0
        };
        let finite = |x: f64| if x.is_finite() { x } else { 0.0 };
        // SD about the mean from the sums (sample SD, n − 1), 0 below two samples
        let split = |sum: f64, sq: f64| {
            let mean = sum / ns;
            let n = self.n_samples as f64;
            let sd = if self.n_samples > 1 {
                ((sq - n * mean * mean) / (n - 1.0)).max(0.0).sqrt()
            } else {
                0.0
            };
            (mean, sd)
        };
        let (bias_t, vary_t) = split(self.sum_et_signed, self.sum_et_sq);
        let (bias_n, vary_n) = split(self.sum_en_signed, self.sum_en_sq);
        SegmentMetrics {
            name: self.name,
            from_mm: self.from * 1e3,
            to_mm: self.to * 1e3,
            tangential_error_n: self.sum_et / ns,
            normal_error_n: self.sum_en / ns,
            normal_error_own_ref_n: self.sum_en_own / ns,
            max_tangential_error_n: self.max_et,
            max_normal_error_n: self.max_en,
            tangential_error_bias_n: bias_t,
            tangential_error_varying_n: vary_t,
            normal_error_bias_n: bias_n,
            normal_error_varying_n: vary_n,
            mean_n: self.r_mean,
            sd_n: sd,
            p2p_n: finite(self.r_max - self.r_min),
            overcut_um: self.overcut.max(0.0) * 1e6,
            overcut_mean_um: self.overcut_sum / self.contact_cycles.max(1) as f64 * 1e6,
            feed_mean_mm_s: self.feed_sum / nc * 1e3,
            feed_min_mm_s: finite(self.feed_min) * 1e3,
            feed_max_mm_s: finite(self.feed_max) * 1e3,
            machining_time_s: self.time,
            contact_fraction: self.contact_cycles as f64 / nc,
            roughness_ra_um: (ra_kin + ra_def) * 1e6,
            roughness_kinematic_um: ra_kin * 1e6,
            roughness_deflection_um: ra_def * 1e6,
            samples: self.n_samples,
            displacement_error_um: (self.n_k > 0).then(|| self.sum_dx / self.n_k as f64 * 1e6),
            contact_stiffness_n_per_um: (self.n_k > 0).then(|| self.sum_k / self.n_k as f64 * 1e-6),
            identification: self.id.finish(),
        }
    }
}

impl IdAccumulator {
    fn finish(&self) -> Option<Identification> {
        if self.n == 0 {
            return None;
        }
        let n = self.n as f64;
        let (mj, mk) = (self.sj / n, self.sk / n);
        let vj = (self.sjj / n - mj * mj).max(0.0);
        let vk = (self.skk / n - mk * mk).max(0.0);
        let cov = self.sjk / n - mj * mk;
        let den = (vj * vk).sqrt();
        Some(Identification {
            cycles: self.n,
            estimate_mean_n_per_um: mj * 1e-6,
            true_mean_n_per_um: mk * 1e-6,
            relative_error_mean: self.s_rel / n,
            correlation: if den > 0.0 { cov / den } else { 0.0 },
        })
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
            f_n_ref_own: 21.0,
            jacobian: 0.0,
            feed_speed: 5e-3,
            feed_per_tooth: 5e-3 / (4.0 * 400.0),
            surface_offset: -1e-6,
            surface_n: 0.0,
            in_contact: true,
            contact_stiffness: 5e4,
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
        // against the controller's own reference 21 N: |en| = 4, 5, 1
        assert!((m.normal_error_own_ref_n - 10.0 / 3.0).abs() < 1e-12);
        assert_eq!(m.max_normal_error_n, 6.0);
        // the split: signed et = 2, −2, 0 (constant 0, SD 2); signed en = −3, 6, 0 (constant
        // 1, SD √((16 + 25 + 1)/2) = √21)
        assert!(m.tangential_error_bias_n.abs() < 1e-12);
        assert!((m.tangential_error_varying_n - 2.0).abs() < 1e-12);
        assert!((m.normal_error_bias_n - 1.0).abs() < 1e-12);
        assert!((m.normal_error_varying_n - 21f64.sqrt()).abs() < 1e-12);
        assert_eq!(m.identification, None);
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
        // displacement error: mean |en| / k = 3 N / 5·10⁴ N/m = 60 µm
        assert!((m.displacement_error_um.unwrap() - 60.0).abs() < 1e-9);
        assert!((m.contact_stiffness_n_per_um.unwrap() - 0.05).abs() < 1e-12);
        // unknown stiffness (a real cell's records): no displacement error
        let mut b = SegmentAccumulator::new("B", 0.0, 0.01, 5e-3);
        b.push(
            &CycleRecord {
                contact_stiffness: 0.0,
                ..rec(0.0, 12.0, 17.0, true)
            },
            1e-3,
        );
        assert_eq!(b.finish().displacement_error_um, None);
    }

    /// The identification figures: an estimate 10 % high that follows the true stiffness has
    /// relative error 0.1 and correlation 1; a constant estimate has correlation 0.
    #[test]
    fn identification_figures_match_hand_values() {
        let run = |est: fn(f64) -> f64| {
            let mut a = SegmentAccumulator::new("I", 0.0, 1.0, 5e-3);
            for i in 0..100 {
                let k = 4e4 + 100.0 * i as f64;
                let mut r = rec(i as f64 * 1e-3, 0.0, 0.0, false);
                r.contact_stiffness = k;
                r.jacobian = est(k);
                a.push(&r, 1e-3);
            }
            a.finish().identification.unwrap()
        };
        let i = run(|k| 1.1 * k);
        assert_eq!(i.cycles, 100);
        assert!((i.relative_error_mean - 0.1).abs() < 1e-12);
        assert!((i.correlation - 1.0).abs() < 1e-9);
        assert!((i.estimate_mean_n_per_um / i.true_mean_n_per_um - 1.1).abs() < 1e-12);
        assert_eq!(run(|_| 5e4).correlation, 0.0);
    }

    /// Ra of the tool-path part for a sinusoidal surface of amplitude `amp` and wavelength
    /// `lambda` (m), cut at 5 mm/s with 1 kHz records, optionally with a slow ramp on top.
    fn ra_of(amp: f64, lambda: f64, ramp: f64) -> SegmentMetrics {
        let mut a = SegmentAccumulator::new("C", 0.0, 1.0, 5e-3);
        let v = 5e-3;
        let dt = 1e-3;
        for k in 0..20_000 {
            let s = v * dt * k as f64;
            let mut r = rec(s, 0.0, 0.0, false);
            r.surface_n = amp * (std::f64::consts::TAU * s / lambda).sin() + ramp * s;
            a.push(&r, dt);
        }
        a.finish()
    }

    #[test]
    fn roughness_is_the_iso_gaussian_filtered_profile_plus_feed_marks() {
        // Ra of a sine = 2A/π; the Gaussian filter passes a wave of wavelength λ with
        // 1 − exp(−π (α λc/λ)²): 50 % at λ = λc, ~100 % well below it, ~0 well above.
        let filt = |lambda: f64| {
            1.0 - (-std::f64::consts::PI * (RA_ALPHA * RA_CUTOFF_M / lambda).powi(2)).exp()
        };
        // (wavelengths of 20 profile points and more: the profile is sampled at 10 µm)
        for lambda in [0.2e-3, 0.4e-3, 0.8e-3, 4e-3] {
            let m = ra_of(2e-6, lambda, 0.0);
            let expect = 2.0 * 2.0 / std::f64::consts::PI * filt(lambda);
            assert!(
                (m.roughness_deflection_um - expect).abs() < 0.03 * expect + 1e-3,
                "λ = {lambda}: {} vs {expect} µm",
                m.roughness_deflection_um
            );
        }
        assert!(
            (filt(0.8e-3) - 0.5).abs() < 1e-9,
            "50 % transmission at the cut-off"
        );
        // a slow form change (a ramp of 100 µm over 100 mm) is waviness, not roughness: the
        // filter's mean line follows it exactly (a mean-removed window would report it)
        let m = ra_of(0.0, 1.0, 1e-3);
        assert!(m.roughness_deflection_um < 1e-6, "{m:?}");
        let fz: f64 = 5e-3 / 1600.0;
        assert!((m.roughness_kinematic_um - fz * fz / (31.2 * 5e-3) * 1e6).abs() < 1e-12);
    }

    #[test]
    fn the_ring_read_in_two_pieces_sums_as_the_modulo_index_did() {
        let mut a = SegmentAccumulator::new("R", 0.0, 1.0, 5e-3);
        let mut ring = vec![0.0; RA_SPAN];
        let (mut head, mut len, mut abs_sum) = (0usize, 0usize, 0.0f64);
        for k in 0..(3 * RA_SPAN + 17) {
            let z = 1e-6 * ((k as f64 * 0.731).sin() + 0.1 * (k as f64 * 7.3).cos());
            a.ra_push(z);
            // the sum as first written: every ring index taken mod RA_SPAN
            ring[head] = z;
            head = (head + 1) % RA_SPAN;
            len = (len + 1).min(RA_SPAN);
            if len == RA_SPAN {
                let mut mean_line = 0.0;
                for (j, w) in a.ra_weights.iter().enumerate() {
                    mean_line += w * ring[(head + j) % RA_SPAN];
                }
                abs_sum += (ring[(head + RA_HALF) % RA_SPAN] - mean_line).abs();
            }
            assert_eq!(a.ra_head, head);
            assert_eq!(a.ra_abs_sum.to_bits(), abs_sum.to_bits(), "push {k}");
        }
        assert_eq!(a.ra_points, (2 * RA_SPAN + 18) as u64);
    }
}
