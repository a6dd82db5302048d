//! The process-only check: a rigid tool following the nominal path at a constant feed (no
//! force control), the resultant force sampled by the sensor model, statistics per segment.

use nalgebra::{Isometry3, Vector3};
use serde::Serialize;

use crate::config::LawKind;
use crate::process::MillingProcess;
use crate::sensor::{ForceSensor, SensorInput};

/// Options of the open-loop run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OpenLoopOptions {
    pub law: LawKind,
    /// Physics step, s.
    pub dt: f64,
    /// Feed, m/s (None: the nominal feed).
    pub feed: Option<f64>,
}

impl OpenLoopOptions {
    pub fn new(law: LawKind) -> Self {
        Self {
            law,
            dt: 1.0e-3,
            feed: None,
        }
    }
}

/// Statistics of one segment.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct SegmentStats {
    pub name: String,
    pub from_mm: f64,
    pub to_mm: f64,
    pub samples: usize,
    /// Resultant force (sensor samples, tared): mean, standard deviation, peak-to-peak, N.
    pub mean_n: f64,
    pub sd_n: f64,
    pub p2p_n: f64,
    /// Means of the feed resistance and normal force of the process (unfiltered), N.
    pub mean_ft_n: f64,
    pub mean_fn_n: f64,
    /// Mean reference forces (f_dt, f_dn) over the segment, N.
    pub mean_ft_ref_n: f64,
    pub mean_fn_ref_n: f64,
    /// Mean absolute tracking errors |f_t − f_dt|, |f_n − f_dn| of the uncontrolled tool
    /// (sensor-rate samples, force rotated into t, n), N.
    pub err_t_n: f64,
    pub err_n_n: f64,
    /// Chamfer leg left by the pass: min and mean, mm.
    pub chamfer_min_mm: f64,
    pub chamfer_mean_mm: f64,
}

/// The whole run.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct OpenLoopReport {
    pub rail: String,
    pub law: String,
    pub feed_mm_s: f64,
    pub spindle_rpm: f64,
    pub dt_s: f64,
    pub sample_rate_hz: f64,
    pub segments: Vec<SegmentStats>,
}

struct Acc {
    n: usize,
    sum: f64,
    sum2: f64,
    min: f64,
    max: f64,
    ft: f64,
    fnv: f64,
    np: usize,
    ft_ref: f64,
    fn_ref: f64,
    et: f64,
    en: f64,
}

/// One sensor sample of the open-loop pass, with what the process saw at that step (for
/// diagnosing where the extremes of a segment come from).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct OpenLoopSample {
    /// Pass coordinate of the tool at the step the sample was delivered, m.
    pub s: f64,
    /// Index of the segment the sample counts in (None: outside every segment).
    pub segment: Option<usize>,
    /// Resultant force of the (tared) sensor sample, N.
    pub resultant_n: f64,
    /// The process at this step (unfiltered): feed resistance, normal force, N.
    pub f_t: f64,
    pub f_n: f64,
    /// Radial depth of cut and edge yield, m.
    pub a_e: f64,
    pub deflection: f64,
    /// The fields at s: path-to-edge error (m, + = more material), burr height (m), hard-spot
    /// factor.
    pub edge_error: f64,
    pub burr_height: f64,
    pub hard_spot: f64,
}

/// Run the open-loop check. Allocates its report; not for hot loops.
pub fn open_loop(model: &MillingProcess, opts: &OpenLoopOptions) -> OpenLoopReport {
    open_loop_observed(model, opts, |_| {})
}

/// [`open_loop`], calling `observe` with every sensor sample delivered during the pass.
pub fn open_loop_observed(
    model: &MillingProcess,
    opts: &OpenLoopOptions,
    mut observe: impl FnMut(&OpenLoopSample),
) -> OpenLoopReport {
    let model = model.clone().with_law(opts.law);
    let cfg = model.config().clone();
    let feed = opts.feed.unwrap_or_else(|| model.nominal_feed());
    let len = model.length();
    // (name, from, to in m for the pass, and from, to in mm as the file gives them: m → mm
    // would print 350.00000000000006)
    let mut segs: Vec<(String, f64, f64, (f64, f64))> = cfg
        .pass
        .segments
        .iter()
        .map(|s| {
            let mm = (s.from_mm, s.to_mm);
            (s.name.clone(), s.from_mm * 1e-3, s.to_mm * 1e-3, mm)
        })
        .collect();
    if segs.is_empty() {
        segs.push(("all".into(), 0.0, len, (0.0, len * 1e3)));
    }
    let mut acc: Vec<Acc> = segs
        .iter()
        .map(|_| Acc {
            n: 0,
            sum: 0.0,
            sum2: 0.0,
            min: f64::INFINITY,
            max: f64::NEG_INFINITY,
            ft: 0.0,
            fnv: 0.0,
            np: 0,
            ft_ref: 0.0,
            fn_ref: 0.0,
            et: 0.0,
            en: 0.0,
        })
        .collect();
    let mut state = model.new_state();
    let mut sensor = ForceSensor::new(&cfg.sensor, cfg.seed);
    let bias = sensor.bias();
    let dt = opts.dt;
    let steps = (len / (feed * dt)).floor() as usize;
    for i in 0..=steps {
        let s = (i as f64 * feed * dt).min(len);
        let tool = model.nominal_tool(s, feed);
        let out = model.step(&mut state, &tool, dt);
        let ts = model.task_sample(s);
        // the sensor frame is taken aligned with the tool frame at the tool point (tared, no
        // weight): the open-loop figure is the milling force alone
        let input = SensorInput {
            force_world: out.force_world,
            torque_world: out.torque_world,
            tool_point: tool.pose.translation.vector,
            sensor_pose: Isometry3::from_parts(tool.pose.translation, tool.pose.rotation),
            tool_mass: 0.0,
            tool_com: tool.pose.translation.vector,
            gravity: Vector3::zeros(),
        };
        let sample = sensor.step(&input, dt);
        if let Some(smp) = sample {
            let f = smp.force - Vector3::new(bias[0], bias[1], bias[2]);
            observe(&OpenLoopSample {
                s,
                segment: segs.iter().position(|(_, a, b, _)| s >= *a && s < *b),
                resultant_n: f.norm(),
                f_t: out.f_t,
                f_n: out.f_n,
                a_e: out.a_e,
                deflection: out.deflection,
                edge_error: model.edge_error(s),
                burr_height: model.burr_height(s),
                hard_spot: model.hard_spot_factor(s),
            });
        }
        for (k, (_, a, b, _)) in segs.iter().enumerate() {
            if s >= *a && s < *b {
                let c = &mut acc[k];
                c.np += 1;
                c.ft += out.f_t;
                c.fnv += out.f_n;
                c.ft_ref += ts.f_t_ref;
                c.fn_ref += ts.f_n_ref;
                if let Some(smp) = sample {
                    let f = smp.force - Vector3::new(bias[0], bias[1], bias[2]);
                    let fw = tool.pose.rotation * f;
                    let r = f.norm();
                    c.n += 1;
                    c.sum += r;
                    c.sum2 += r * r;
                    c.min = c.min.min(r);
                    c.max = c.max.max(r);
                    c.et += (-fw.dot(&ts.t) - ts.f_t_ref).abs();
                    c.en += (-fw.dot(&ts.n) - ts.f_n_ref).abs();
                }
            }
        }
    }
    let segments = segs
        .iter()
        .zip(acc.iter())
        .map(|((name, a, b, (from_mm, to_mm)), c)| {
            let n = c.n.max(1) as f64;
            let mean = c.sum / n;
            let var = (c.sum2 / n - mean * mean).max(0.0);
            let np = c.np.max(1) as f64;
            // chamfer leg left along the segment
            let mut cmin = f64::INFINITY;
            let mut csum = 0.0;
            let mut cn = 0usize;
            let mut x = *a;
            while x < *b {
                let d = model.cut_depth(&state, x);
                if d.is_finite() && model.edge().section(x).width > 0.0 {
                    let half = 0.5 * model.edge().section(x).included_angle;
                    let leg = d / half.cos() * 1e3;
                    cmin = cmin.min(leg);
                    csum += leg;
                    cn += 1;
                }
                x += 1.0e-3;
            }
            SegmentStats {
                name: name.clone(),
                from_mm: *from_mm,
                to_mm: *to_mm,
                samples: c.n,
                mean_n: mean,
                sd_n: var.sqrt(),
                p2p_n: if c.n > 0 { c.max - c.min } else { 0.0 },
                mean_ft_n: c.ft / np,
                mean_fn_n: c.fnv / np,
                mean_ft_ref_n: c.ft_ref / np,
                mean_fn_ref_n: c.fn_ref / np,
                err_t_n: c.et / n,
                err_n_n: c.en / n,
                chamfer_min_mm: if cn > 0 { cmin } else { f64::NAN },
                chamfer_mean_mm: if cn > 0 { csum / cn as f64 } else { f64::NAN },
            }
        })
        .collect();
    OpenLoopReport {
        rail: cfg.name.clone(),
        law: opts.law.to_string(),
        feed_mm_s: feed * 1e3,
        spindle_rpm: model.nominal_rpm(),
        dt_s: dt,
        sample_rate_hz: cfg.sensor.rate_hz,
        segments,
    }
}

/// The segment figures of [`open_loop`] over several seeds of the random fields (burrs, hard
/// spots, edge error, sensor noise): per segment the average over the seeds, the smallest and
/// largest value of each figure, and its 10th, 50th and 90th percentiles (linear between the
/// order statistics: with N seeds the p-th percentile sits at rank p·(N − 1)).
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct SeedSpread {
    pub name: String,
    pub seeds: usize,
    /// Averages over the seeds of the segment's mean, SD and peak-to-peak, N.
    pub mean_n: f64,
    pub sd_n: f64,
    pub p2p_n: f64,
    /// Smallest and largest over the seeds: [mean, SD, p2p], N.
    pub min_n: [f64; 3],
    pub max_n: [f64; 3],
    /// Percentiles over the seeds: [mean, SD, p2p], N.
    pub p10_n: [f64; 3],
    pub p50_n: [f64; 3],
    pub p90_n: [f64; 3],
}

/// The p-th quantile (0 ≤ p ≤ 1) of sorted values, linear between order statistics.
fn quantile(sorted: &[f64], p: f64) -> f64 {
    match sorted.len() {
        0 => f64::NAN,
        n => {
            let r = p * (n - 1) as f64;
            let (i, f) = (r.floor() as usize, r - r.floor());
            let next = sorted[(i + 1).min(n - 1)];
            sorted[i] + (next - sorted[i]) * f
        }
    }
}

/// Run [`open_loop`] for the seeds `cfg.seed, cfg.seed + 1, …` (`seeds` of them), hand each
/// seed's report to `each`, and summarise each segment. Allocates; not for hot loops.
pub fn open_loop_seeds(
    cfg: &crate::config::ProcessConfig,
    opts: &OpenLoopOptions,
    seeds: u64,
    mut each: impl FnMut(u64, &OpenLoopReport),
) -> Result<Vec<SeedSpread>, crate::ProcessError> {
    let mut out: Vec<SeedSpread> = Vec::new();
    // per segment, per figure: the value of every seed (for the percentiles)
    let mut values: Vec<[Vec<f64>; 3]> = Vec::new();
    for k in 0..seeds.max(1) {
        let mut c = cfg.clone();
        c.seed = cfg.seed.wrapping_add(k);
        let r = open_loop(&MillingProcess::new(c.clone())?, opts);
        each(c.seed, &r);
        if out.is_empty() {
            out = r
                .segments
                .iter()
                .map(|s| SeedSpread {
                    name: s.name.clone(),
                    seeds: 0,
                    mean_n: 0.0,
                    sd_n: 0.0,
                    p2p_n: 0.0,
                    min_n: [f64::INFINITY; 3],
                    max_n: [f64::NEG_INFINITY; 3],
                    p10_n: [f64::NAN; 3],
                    p50_n: [f64::NAN; 3],
                    p90_n: [f64::NAN; 3],
                })
                .collect();
            values = vec![Default::default(); out.len()];
        }
        for ((o, s), all) in out.iter_mut().zip(&r.segments).zip(&mut values) {
            let v = [s.mean_n, s.sd_n, s.p2p_n];
            for (a, x) in all.iter_mut().zip(v) {
                a.push(x);
            }
            o.seeds += 1;
            o.mean_n += v[0];
            o.sd_n += v[1];
            o.p2p_n += v[2];
            for ((lo, hi), x) in o.min_n.iter_mut().zip(o.max_n.iter_mut()).zip(v) {
                *lo = lo.min(x);
                *hi = hi.max(x);
            }
        }
    }
    for (o, all) in out.iter_mut().zip(&mut values) {
        let n = o.seeds.max(1) as f64;
        o.mean_n /= n;
        o.sd_n /= n;
        o.p2p_n /= n;
        for (j, a) in all.iter_mut().enumerate() {
            a.sort_by(f64::total_cmp);
            o.p10_n[j] = quantile(a, 0.1);
            o.p50_n[j] = quantile(a, 0.5);
            o.p90_n[j] = quantile(a, 0.9);
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::quantile;

    #[test]
    fn quantile_is_linear_between_order_statistics() {
        let v = [1.0, 2.0, 3.0, 4.0, 5.0];
        assert_eq!(quantile(&v, 0.0), 1.0);
        assert_eq!(quantile(&v, 1.0), 5.0);
        assert_eq!(quantile(&v, 0.5), 3.0);
        assert!((quantile(&v, 0.1) - 1.4).abs() < 1e-12);
        assert!((quantile(&v, 0.9) - 4.6).abs() < 1e-12);
        assert_eq!(quantile(&[7.0], 0.9), 7.0);
        assert!(quantile(&[], 0.5).is_nan());
    }
}
