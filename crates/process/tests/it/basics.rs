//! Unit and property tests of the process model.
use nalgebra::{Isometry3, Translation3, Vector3};
use proptest::prelude::*;
use railmill_process::*;

fn model() -> MillingProcess {
    MillingProcess::preset("paper-experiment").unwrap()
}

fn kin(fz: f64) -> CutKinematics {
    CutKinematics {
        feed_per_tooth: fz,
        plunge_per_tooth: 0.0,
        angle: 0.0,
        omega: 2513.27,
        dt: 2.0 * std::f64::consts::PI / 2513.27,
    }
}

#[test]
fn presets_load_and_unknown_is_error() {
    for n in ["paper-sim", "paper-experiment", "full-blade"] {
        let m = MillingProcess::preset(n).unwrap();
        assert!(m.length() > 0.9);
    }
    let e = MillingProcess::preset("nope").unwrap_err().to_string();
    assert!(e.contains("unknown rail preset `nope`"), "{e}");
}

#[test]
fn bad_key_and_range_are_named() {
    let text = railmill_process::config::preset_text("paper-sim").unwrap();
    let bad = format!("{text}\n[cutter]\nflutez = 3\n");
    let e = ProcessConfig::from_toml_str(&bad, "my.toml")
        .unwrap_err()
        .to_string();
    assert!(e.contains("my.toml") && e.contains("flutez"), "{e}");
    let bad = format!("{text}\n[cutter]\ndiameter_mm = -6.0\n");
    let e = ProcessConfig::from_toml_str(&bad, "my.toml")
        .unwrap_err()
        .to_string();
    assert!(e.contains("cutter.diameter_mm") && e.contains("-6"), "{e}");
    let bad = text.replace("length_mm = 2098.0", "length_mm = 50000.0");
    let e = ProcessConfig::from_toml_str(&bad, "x.toml")
        .unwrap_err()
        .to_string();
    assert!(e.contains("pass.length_mm"), "{e}");
}

#[test]
fn forty_metres_accepted() {
    let text = railmill_process::config::preset_text("full-blade").unwrap();
    let long = text
        .replace("length_mm = 7500.0", "length_mm = 40000.0")
        .replace("grid_mm = 0.2", "grid_mm = 1.0");
    let cfg = ProcessConfig::from_toml_str(&long, "long").unwrap();
    let m = MillingProcess::new(cfg).unwrap();
    assert!((m.length() - 40.0).abs() < 1e-9);
    assert!(m.task_sample_checked(39.9).is_ok());
}

#[test]
fn s_out_of_range_is_error() {
    let m = model();
    let e = m.edge().frame_checked(1.5).unwrap_err().to_string();
    assert!(e.contains("outside the pass"), "{e}");
    assert!(m.task_sample_checked(-0.1).is_err());
}

#[test]
fn zero_force_out_of_contact() {
    let m = model();
    let mut st = m.new_state();
    let mut tool = m.nominal_tool(0.3, 0.005);
    // 2 mm back from the edge along −n
    let n = m.task_sample(0.3).n;
    tool.pose.translation.vector -= n * 2.0e-3;
    let out = m.step(&mut st, &tool, 1e-3);
    assert!(!out.in_contact);
    assert_eq!(out.force_world, Vector3::zeros());
    assert_eq!(out.torque_world, Vector3::zeros());
    // and far away from the rail
    let far = ToolState {
        pose: Isometry3::from_parts(Translation3::new(0.0, 5.0, 5.0), Default::default()),
        velocity: Vector3::zeros(),
        spindle_rpm: 24000.0,
    };
    let out = m.step(&mut st, &far, 1e-3);
    assert_eq!(out.force_world, Vector3::zeros());
}

#[test]
fn pushing_50um_further_cuts_more_and_pushes_back_harder() {
    for law in [LawKind::Empirical, LawKind::Mechanistic] {
        let m = model().with_law(law);
        let p = probe::StiffnessProbe::at(&m, 0.4, 50e-6);
        let (a0, a1) = (p.nominal.a_e, p.pushed.a_e);
        let (f0, f1) = (p.nominal.f_n, p.pushed.f_n);
        assert!(a1 > a0 + 20e-6, "{law}: a_e {a0} -> {a1}");
        assert!(f1 > f0 + 1.0, "{law}: f_n {f0} -> {f1}");
        // the effective stiffness (force per displacement) is in the paper's 40–90 N/mm band
        // within a factor of 1.5 either way (the band itself is the segment range)
        let k = p.stiffness() * 1e-3;
        assert!(k > 25.0 && k < 140.0, "{law}: effective stiffness {k} N/mm");
    }
}

#[test]
fn laws_grow_with_ae_ap_fz() {
    let m = model();
    let emp = m.empirical_law();
    let mech = m.mechanistic_law();
    let laws: [&dyn ForceLaw; 2] = [emp, mech];
    for law in laws {
        let f = |ae: f64, ap: f64, fz: f64| {
            law.force(&Engagement::rectangle(ae, ap, 16), &kin(fz))
                .tnb
                .norm()
        };
        let base = f(1.0e-3, 1.0e-3, 3.125e-6);
        assert!(base > 0.0);
        assert!(f(1.2e-3, 1.0e-3, 3.125e-6) > base, "{} a_e", law.name());
        assert!(f(1.0e-3, 1.2e-3, 3.125e-6) > base, "{} a_p", law.name());
        assert!(f(1.0e-3, 1.0e-3, 4.0e-6) > base, "{} f_z", law.name());
        // not engaged (the periphery 10 µm short of the surface, beyond the 2 µm run-out)
        assert_eq!(
            law.force(&Engagement::rectangle(-10.0e-6, 1.0e-3, 16), &kin(3e-6))
                .tnb,
            Vector3::zeros()
        );
    }
    // Eq. 11 exponents exactly (paper units: N with mm)
    let r = emp.resultant_mm(1.0, 0.003125, 1.0);
    assert!((emp.resultant_mm(2.0, 0.003125, 1.0) / r - 2f64.powf(0.88)).abs() < 1e-12);
    assert!((emp.resultant_mm(1.0, 0.00625, 1.0) / r - 2f64.powf(0.75)).abs() < 1e-12);
    assert!((emp.resultant_mm(1.0, 0.003125, 2.0) / r - 2.0).abs() < 1e-12);
    // the sliced integration equals Eq. 11 for a rectangle
    let fr = emp
        .force(&Engagement::rectangle(1e-3, 1e-3, 8), &kin(0.003125e-3))
        .tnb
        .norm();
    assert!((fr - r).abs() < 1e-9 * r, "{fr} vs {r}");
}

#[test]
fn laws_agree_on_mean_force_over_operating_range() {
    // Calibrated to each other at the nominal point; over f_z ±30 % and a_e 0.8–1.6 mm,
    // a_p 0.8–1.6 mm the resultant mean forces agree within 25 %.
    let m = model();
    let emp = m.empirical_law();
    let mech = m.mechanistic_law();
    let mut worst: f64 = 0.0;
    for fz in [0.7, 1.0, 1.3] {
        for ae in [0.8e-3, 1.2e-3, 1.6e-3] {
            for ap in [0.8e-3, 1.6e-3] {
                let k = kin(3.125e-6 * fz);
                let e = Engagement::rectangle(ae, ap, 16);
                let a = emp.force(&e, &k).tnb.norm();
                let b = mech.force(&e, &k).tnb.norm();
                worst = worst.max((a / b - 1.0).abs());
            }
        }
    }
    assert!(worst < 0.25, "worst relative disagreement {worst}");
}

#[test]
fn mechanistic_step_average_is_exact_time_average() {
    // Averaging over one full revolution in one step equals the mean of many short steps.
    let mech = model().mechanistic_law().clone();
    let e = Engagement::rectangle(1.2e-3, 1.0e-3, 16);
    let omega = 2513.27;
    let rev = 2.0 * std::f64::consts::PI / omega;
    let one = mech
        .force(
            &e,
            &CutKinematics {
                dt: rev,
                ..kin(3.125e-6)
            },
        )
        .tnb;
    let n = 1000;
    let mut acc = Vector3::zeros();
    for i in 0..n {
        let k = CutKinematics {
            angle: omega * rev * i as f64 / n as f64,
            dt: rev / n as f64,
            ..kin(3.125e-6)
        };
        acc += mech.force(&e, &k).tnb;
    }
    acc /= n as f64;
    assert!((acc - one).norm() < 1e-6 * one.norm(), "{acc} vs {one}");
    // a 1 kHz step still sees tooth forces: successive 1 ms averages differ (1600 Hz teeth,
    // 400 Hz run-out)
    let a = mech
        .force(
            &e,
            &CutKinematics {
                dt: 1e-3,
                ..kin(3.125e-6)
            },
        )
        .tnb;
    let b = mech
        .force(
            &e,
            &CutKinematics {
                angle: omega * 1e-3,
                dt: 1e-3,
                ..kin(3.125e-6)
            },
        )
        .tnb;
    assert!((a - b).norm() > 1e-3 * a.norm());
}

#[test]
fn burr_field_reproducible_by_seed() {
    let a = model();
    let b = model();
    let mut cfg = a.config().clone();
    cfg.seed += 1;
    let c = MillingProcess::new(cfg).unwrap();
    // where both fields sit on the lower clamp (height_min_mm) they are equal by construction;
    // everywhere else another seed must give another burr
    let floor = a.config().burr.height_min_mm * 1e-3 + 1e-12;
    let (mut differ, mut free) = (0, 0);
    for i in 0..1000 {
        let s = i as f64 * 1e-3;
        assert_eq!(a.burr_height(s), b.burr_height(s));
        assert_eq!(a.edge_error(s), b.edge_error(s));
        if a.burr_height(s) > floor || c.burr_height(s) > floor {
            free += 1;
            if (a.burr_height(s) - c.burr_height(s)).abs() > 1e-6 {
                differ += 1;
            }
        }
    }
    assert!(free > 500 && differ * 10 > free * 9, "{differ} of {free}");
    // statistics near the configuration
    let cfg = a.config();
    let n = 1000;
    let hs: Vec<f64> = (0..n)
        .map(|i| a.burr_height(i as f64 * 1e-3) * 1e3)
        .collect();
    let mean = hs.iter().sum::<f64>() / n as f64;
    assert!((mean - cfg.burr.height_mean_mm).abs() < 0.1, "{mean}");
    assert!(
        hs.iter()
            .all(|&h| h >= cfg.burr.height_min_mm - 1e-12 && h <= cfg.burr.height_max_mm + 1e-12)
    );
}

proptest! {
    #[test]
    fn geometry_continuous_in_s(s in 0.0f64..7.49) {
        static M: std::sync::OnceLock<MillingProcess> = std::sync::OnceLock::new();
        let m = M.get_or_init(|| MillingProcess::preset("full-blade").unwrap());
        let e = m.edge();
        let ds = 1e-4;
        let a = e.frame_at(s);
        let b = e.frame_at(s + ds);
        prop_assert!((b.section.width - a.section.width).abs() < 0.05 * ds + 1e-12);
        prop_assert!((b.n - a.n).norm() < 0.05 * ds / 1e-3 * 1e-3 + 1e-4);
        prop_assert!((b.section.included_angle - a.section.included_angle).abs() < 1e-4);
        prop_assert!((b.point - a.point).norm() < 1.01 * ds);
        // frame orthonormal, b = t × n
        prop_assert!((a.t.norm() - 1.0).abs() < 1e-12 && (a.n.norm() - 1.0).abs() < 1e-12);
        prop_assert!(a.t.dot(&a.n).abs() < 1e-12);
        prop_assert!((a.t.cross(&a.n) - a.b).norm() < 1e-12);
    }
}

#[test]
fn width_matches_blade_data() {
    // the No. 9 default: 1:18 data with lengths scaled by 0.6
    let m = MillingProcess::preset("full-blade").unwrap();
    let e = m.edge();
    let w = |sigma: f64| e.section(sigma + 0.020).width * 1e3; // blade_start = −20 mm
    assert!((w(0.963 * 0.6) - 5.0).abs() < 0.01);
    assert!((w(5.277 * 0.6) - 27.4).abs() < 0.01);
    assert!((w(10.96 * 0.6) - 72.2).abs() < 0.01);
    let h = e.section(3.0).lowering * 1e3;
    let ww = e.section(3.0).width * 1e3;
    assert!((h - 22.4 * (-ww / 9.4).exp()).abs() < 1e-9);
    assert!(w(-0.01) == 0.0);
}

/// The rigid tool pushed the paper's displacement further into the edge at the probe points of
/// each segment of `paper-sim` (`probe::PAPER_STIFFNESS`), per law (empirical, mechanistic):
/// measured once (≈ 18 s per law) for the two tests below.
fn paper_sim_stiffness() -> &'static [(LawKind, MillingProcess, Vec<probe::SegmentStiffness>)] {
    static MEASURED: std::sync::OnceLock<
        Vec<(LawKind, MillingProcess, Vec<probe::SegmentStiffness>)>,
    > = std::sync::OnceLock::new();
    MEASURED.get_or_init(|| {
        [LawKind::Empirical, LawKind::Mechanistic]
            .into_iter()
            .map(|law| {
                let m = MillingProcess::preset("paper-sim").unwrap().with_law(law);
                let segs = probe::PAPER_STIFFNESS
                    .iter()
                    .map(|paper| probe::SegmentStiffness::measure(&m, paper))
                    .collect();
                (law, m, segs)
            })
            .collect()
    })
}

#[test]
fn effective_contact_stiffness_rises_from_a_to_c_as_in_the_paper() {
    // Section 5.2: normal errors 1.67 N ↔ 42 µm (A), 2.92 N ↔ 42 µm (B), 4.90 N ↔ 54 µm (C)
    // imply an environment of 39.8 / 69.5 / 90.7 N/mm: ×1.75 from A to B, ×2.28 from A to C.
    // ΔF_n/Δx averaged per segment. What the model meets (docs/process.md, "Effective
    // contact stiffness"): the rise (the thin tip offers less material per µm of push than the full
    // chamfer: its top face and the burr fin on it are narrow), B/A ≥ 1.4 and C/A ≥ 1.8 with
    // A < B < C; the level is 0.5–0.7 of the paper's in every segment (asserted 0.5–1.1; why
    // the paper's level cannot be met is the next test).
    let mut bad = Vec::new();
    for (law, _, segs) in paper_sim_stiffness() {
        let mut k = [0.0; 3];
        for (ki, seg) in k.iter_mut().zip(segs) {
            let paper = &seg.paper;
            *ki = seg.stiffness();
            let ratio = *ki / paper.stiffness();
            let line = format!(
                "{law} {}: {:.1} N/mm (paper {:.1}, ratio {ratio:.2}), mean F_n {:.1} N",
                paper.segment,
                *ki * 1e-3,
                paper.stiffness() * 1e-3,
                seg.mean_force()
            );
            eprintln!("{line}");
            if !(0.5..=1.1).contains(&ratio) {
                bad.push(line);
            }
        }
        let line = format!(
            "{law}: B/A {:.2} (paper 1.75), C/A {:.2} (paper 2.28)",
            k[1] / k[0],
            k[2] / k[0]
        );
        eprintln!("{line}");
        if !(k[0] < k[1] && k[1] < k[2] && k[1] >= 1.4 * k[0] && k[2] >= 1.8 * k[0]) {
            bad.push(line);
        }
    }
    assert!(bad.is_empty(), "{bad:#?}");
}

#[test]
fn papers_stiffness_at_the_models_forces_needs_a_cut_shallower_than_the_chamfer_standard() {
    // The reading taken for Section 5.2's stiffness (docs/process.md,
    // "Effective contact stiffness"). Locally the cut's normal force is a power of its radial
    // depth, F_n ∝ a_e^n (n measured by the push: ln(F₁/F₀)/ln(a₁/a₀)), so its stiffness is
    // dF_n/da_e = n·F_n/a_e, and an edge yield in series only lowers it. At the forces the
    // model is calibrated to (Table 5's level; A's is the paper's Table 2 level too) the
    // paper's stiffness k_p therefore needs a_e = n·F_n/k_p, whatever the cutting coefficients
    // and the yield. In every segment that is shallower than the depth along n of the
    // standard's smallest chamfer (1 mm legs: cos(α/2)·1 mm), which the cut must remove below
    // the burr: the paper's stiffness and a cut that leaves the standard chamfer cannot both
    // hold at these forces. For C it holds even with Eq. 11's largest exponent on a wedge
    // (n = 1.88: a_e^0.88 per slice over a width that grows with the depth).
    let mut bad = Vec::new();
    for (law, m, segs) in paper_sim_stiffness() {
        let leg = m.config().cut.chamfer_min_mm * 1e-3;
        for seg in segs {
            let k_p = seg.paper.stiffness();
            let np = seg.probes.len() as f64;
            let mean = |f: &dyn Fn(&probe::StiffnessProbe) -> f64| {
                seg.probes.iter().map(f).sum::<f64>() / np
            };
            let f_n = mean(&|p| p.nominal.f_n);
            let a_e = mean(&|p| p.nominal.a_e);
            let n = mean(&|p| {
                (p.pushed.f_n / p.nominal.f_n).ln() / (p.pushed.a_e / p.nominal.a_e).ln()
            });
            let standard = mean(&|p| leg * (0.5 * m.edge().section(p.s).included_angle).cos());
            let need = n * f_n / k_p;
            let need_188 = 1.88 * f_n / k_p;
            let line = format!(
                "{law} {}: F_n {f_n:.1} N, a_e {:.0} µm, n {n:.2}: the paper's {:.1} N/mm needs a_e {:.0} µm \
                 ({:.0} µm at n = 1.88) against the standard chamfer's {:.0} µm",
                seg.paper.segment,
                a_e * 1e6,
                k_p * 1e-3,
                need * 1e6,
                need_188 * 1e6,
                standard * 1e6
            );
            eprintln!("{line}");
            // the measured exponent is the law's on this section (0.5–1.88: between a
            // ploughing edge force and Eq. 11 on a full wedge)
            if !(0.5..=1.88).contains(&n) || need >= standard {
                bad.push(line.clone());
            }
            if seg.paper.segment == "C" && need_188 >= standard {
                bad.push(line);
            }
        }
    }
    assert!(bad.is_empty(), "{bad:#?}");
}

#[test]
fn table5_copy_matches_the_papers_tables() {
    let text = include_str!("../../../../presets/paper/tables.toml");
    let t: toml::Table = toml::from_str(text).unwrap();
    for (seg, mean, sd, p2p) in probe::TABLE5_OPEN_LOOP {
        let none = &t["experiment"][seg]["none"];
        for (key, v) in [("mean_n", mean), ("sd_n", sd), ("p2p_n", p2p)] {
            assert_eq!(none[key].as_float(), Some(v), "{seg}.{key}");
        }
    }
}

#[test]
fn smooth_edge_error_field_has_its_sd_and_matern_correlation() {
    // edge_error.kernel = "smooth": correlation (1 + h/ℓ)·exp(−h/ℓ) (Matérn-3/2) against the
    // exponential field's exp(−h/ℓ); a once-differentiable path, so its short-lag increments
    // are much smaller than the exponential field's of the same SD and scale.
    use railmill_process::field::Field1D;
    let (l, sd, len) = (15.0e-3, 0.2e-3, 60.0);
    let smooth = Field1D::gaussian_smooth(7, 4, 0.0, len, l, 0.0, sd, -1.0, 1.0);
    let rough = Field1D::gaussian(7, 4, 0.0, len, l, 0.0, sd, -1.0, 1.0);
    let dx = smooth.spacing();
    let k = (l / dx).round() as usize; // lag ℓ in grid steps
    assert!(
        (k as f64 * dx - l).abs() < 1e-9,
        "ℓ a whole number of grid steps"
    );
    let n = (len / dx) as usize - 2 * k;
    let stats = |f: &Field1D| {
        let at = |i: usize| f.at(i as f64 * dx);
        let var = (0..n).map(|i| at(i) * at(i)).sum::<f64>() / n as f64;
        let corr = |k: usize| (0..n).map(|i| at(i) * at(i + k)).sum::<f64>() / n as f64 / var;
        let step = ((0..n).map(|i| (at(i + 1) - at(i)).powi(2)).sum::<f64>() / n as f64).sqrt();
        (var.sqrt(), corr(k), corr(2 * k), step)
    };
    let (s_sd, s_c1, s_c2, s_step) = stats(&smooth);
    let (r_sd, r_c1, _, r_step) = stats(&rough);
    eprintln!(
        "smooth: sd {s_sd:.3e} corr(ℓ) {s_c1:.3} corr(2ℓ) {s_c2:.3} step {s_step:.2e}; exponential: sd {r_sd:.3e} corr(ℓ) {r_c1:.3} step {r_step:.2e}"
    );
    assert!((s_sd / sd - 1.0).abs() < 0.08, "{s_sd}");
    assert!((s_c1 - 2.0 * (-1.0f64).exp()).abs() < 0.06, "{s_c1}");
    assert!((s_c2 - 3.0 * (-2.0f64).exp()).abs() < 0.06, "{s_c2}");
    assert!((r_c1 - (-1.0f64).exp()).abs() < 0.06, "{r_c1}");
    assert!(s_step < 0.4 * r_step, "{s_step} vs {r_step}");
}
