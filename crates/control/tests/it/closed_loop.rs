use crate::common;
use railmill_control::{ControlParams, ControllerKind};

fn mean_v(v: &[(f64, f64)], a: f64, b: f64) -> f64 {
    let w: Vec<f64> = v
        .iter()
        .filter(|(t, _)| *t >= a && *t < b)
        .map(|(_, v)| *v)
        .collect();
    w.iter().sum::<f64>() / w.len() as f64
}
fn max_v(v: &[(f64, f64)], a: f64, b: f64) -> f64 {
    v.iter()
        .filter(|(t, _)| *t >= a && *t < b)
        .map(|(_, v)| *v)
        .fold(0.0, f64::max)
}

/// The comparison of the issue: stiffness jumps 3× at 2 s, the reference steps at 0 s and 4 s
/// and ramps over 6–8 s; sensor at 1 kHz and at the paper's 100 Hz (held).
fn compare(sc: common::Scenario, beats_baselines: &[ControllerKind]) {
    let p = ControlParams::preset("paper").unwrap();
    let sensor_period = sc.sensor_period;
    let mut res = Vec::new();
    for k in [
        ControllerKind::Impedance,
        ControllerKind::PiAdmittance,
        ControllerKind::FdafcNormal,
        ControllerKind::Fdafc,
    ] {
        let m = common::run(k, &p, &sc);
        println!(
            "sensor {:>4} Hz {k:>14}: mean |E_n| {:6.3} N, mean |E_t| {:6.3} N, final E_n {:6.3} N, max|x| {:.3} mm",
            (1.0 / sensor_period).round(),
            m.mean_normal_error,
            m.mean_tangential_error,
            m.final_normal_error,
            m.max_abs_x * 1e3,
        );
        res.push((k, m));
    }
    let imp = res[0].1.mean_normal_error;
    let pi = res[1].1.mean_normal_error;
    for (k, m) in &res[2..] {
        // Stable: the force settles, the tool stays within a few mm.
        assert!(
            m.final_normal_error.abs() < 1.0,
            "{k}: final error {}",
            m.final_normal_error
        );
        assert!(
            m.max_abs_x < sc.x_surface + 2.5e-3,
            "{k}: max |x| {}",
            m.max_abs_x
        );
        assert!(m.mck_in_bounds, "{k}: M/C/K left their bounds");
        if beats_baselines.contains(k) {
            assert!(
                m.mean_normal_error < imp && m.mean_normal_error < pi,
                "{k}: {} vs impedance {imp}, pi-admittance {pi}",
                m.mean_normal_error
            );
        }
        // Lyapunov diagnostic: after each disturbance it decays by more than an order of magnitude
        // within a second, and in the quiet stretches it does not grow.
        for &t_ev in sc.events {
            let peak = max_v(&m.lyapunov, t_ev, t_ev + 0.2);
            let later = mean_v(&m.lyapunov, t_ev + 0.9, t_ev + 1.0);
            assert!(
                later < 0.1 * peak,
                "{k}: V after {t_ev} s: peak {peak} → {later}"
            );
        }
        // Quiet stretches: the paper's assumptions (constant reference and parameters) hold for
        // the normal-only loop; in the compound loop F_dd keeps moving with the feed.
        if *k != ControllerKind::FdafcNormal {
            continue;
        }
        for &(a, b) in sc.quiet {
            let first = mean_v(&m.lyapunov, a, a + 0.1);
            let last = mean_v(&m.lyapunov, b - 0.1, b);
            assert!(
                last <= first + 2e-3,
                "{k}: V grew in [{a}, {b}]: {first} → {last}"
            );
        }
    }
    // The compound controller also regulates the tangential force.
    assert!(res[3].1.mean_tangential_error < 0.25 * res[0].1.mean_tangential_error);
}

/// Under the common guarded approach (`safety.approach_speed_mm_s`) both FDAFC variants beat both
/// baselines here; the direct feed-forward of smooth F_dd changes, the lag compensation and the
/// re-anchoring at contact carry it (docs/fdafc.md, "Mechanisms beyond the paper").
#[test]
fn compare_controllers_1khz_sensor() {
    compare(
        common::standard(0.001),
        &[ControllerKind::FdafcNormal, ControllerKind::Fdafc],
    );
}

#[test]
fn compare_controllers_100hz_sensor() {
    compare(
        common::standard(0.01),
        &[ControllerKind::FdafcNormal, ControllerKind::Fdafc],
    );
}

/// The harder first contact (common::entry: 3 mm approach onto 90 N/mm, reference step 0.3 s
/// in, falling ramp, softer stretch).
///
/// Both FDAFC variants beat both baselines here. The 90 → 45 N/mm stiffness drop decides it for
/// fdafc: without the at-rest stiffness-decrease rule and the re-placement
/// (`normal.estimator_rest_decrease`, `normal.reschedule_on_estimate`) C_d stays placed on the
/// stiff contact and fdafc loses to pi-admittance (docs/fdafc.md, "The stiffness estimate").
#[test]
fn compare_controllers_entry_1khz_sensor() {
    compare(
        common::entry(0.001),
        &[ControllerKind::FdafcNormal, ControllerKind::Fdafc],
    );
}

#[test]
fn compare_controllers_entry_100hz_sensor() {
    compare(
        common::entry(0.01),
        &[ControllerKind::FdafcNormal, ControllerKind::Fdafc],
    );
}

/// Before/after of the σ-modification on the entry scenario: with the leakage the gradient's
/// K_d excursion at the impact is smaller and the mean normal error lower, at both sensor rates
/// and for both FDAFC variants.
/// `cargo test -p railmill-control --test it closed_loop::leakage -- --nocapture`
#[test]
fn leakage_lowers_the_error_after_first_contact() {
    let p = ControlParams::preset("paper").unwrap();
    let mut pure = p.clone();
    pure.normal.leakage_per_s = 0.0;
    for sp in [0.001, 0.01] {
        for k in [ControllerKind::FdafcNormal, ControllerKind::Fdafc] {
            let with = common::run(k, &p, &common::entry(sp));
            let without = common::run(k, &pure, &common::entry(sp));
            let k_peak = |m: &common::Metrics| {
                m.samples
                    .iter()
                    // The first second after the impact (under the guarded approach the
                    // impact comes later than the scenario's 0.3 s step).
                    .filter(|s| s.0 >= m.first_contact && s.0 < m.first_contact + 1.0)
                    .map(|s| s.3.diag.k_d)
                    .fold(0.0, f64::max)
            };
            println!(
                "sensor {:>4} Hz {k:>13}: mean |E_n| {:.3} N (σ = 0: {:.3} N), K_d peak in the 1 s after contact {:.1} N/m (σ = 0: {:.1})",
                (1.0 / sp).round(),
                with.mean_normal_error,
                without.mean_normal_error,
                k_peak(&with),
                k_peak(&without)
            );
            assert!(with.mean_normal_error < without.mean_normal_error);
            assert!(k_peak(&with) < k_peak(&without));
        }
    }
}

/// The at-rest rule and the re-placement on the entry scenario's stiffness drop (90 → 45 N/mm at 3.0 s), at
/// both sensor rates and for both FDAFC variants: mean |E_n| over 3.0–3.25 s falls with the
/// at-rest rule and falls again with the re-placement on top; the whole-run mean falls too.
/// `cargo test -p railmill-control --test it closed_loop::rest_rule -- --nocapture`
#[test]
fn rest_rule_and_replacement_lower_the_error_at_the_stiffness_drop() {
    let p = ControlParams::preset("paper").unwrap();
    let mut rule_only = p.clone();
    rule_only.normal.reschedule_on_estimate = false;
    let mut neither = rule_only.clone();
    neither.normal.estimator_rest_decrease = false;
    let window = |m: &common::Metrics| {
        let w: Vec<f64> = m
            .samples
            .iter()
            .filter(|s| s.0 >= 3.0 && s.0 < 3.25)
            .map(|s| (s.3.f_n_ref - s.1).abs())
            .collect();
        w.iter().sum::<f64>() / w.len() as f64
    };
    for sp in [0.001, 0.01] {
        for k in [ControllerKind::FdafcNormal, ControllerKind::Fdafc] {
            let runs = [&neither, &rule_only, &p].map(|q| common::run(k, q, &common::entry(sp)));
            let w = runs.each_ref().map(window);
            println!(
                "sensor {:>4} Hz {k:>13}: drop window 3.0–3.25 s {:.2} → {:.2} → {:.2} N, whole run {:.3} → {:.3} → {:.3} N (neither → at-rest rule → with re-placement)",
                (1.0 / sp).round(),
                w[0],
                w[1],
                w[2],
                runs[0].mean_normal_error,
                runs[1].mean_normal_error,
                runs[2].mean_normal_error
            );
            assert!(w[1] < w[0] && w[2] < w[1], "{k} {sp}: {w:?}");
            assert!(runs[2].mean_normal_error < runs[0].mean_normal_error);
        }
    }
}

/// Trace of one run (`K=<controller> SP=<sensor period> SC=standard|entry`), for looking at the loop.
#[test]
#[ignore]
fn debug_trace() {
    let p = ControlParams::preset("paper").unwrap();
    let kind: ControllerKind = std::env::var("K")
        .unwrap_or("fdafc-normal".into())
        .parse()
        .unwrap();
    let per: f64 = std::env::var("SP")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(0.001);
    // `SC=entry` for the harder first contact; `P='[normal]\nkey = value'` overrides keys.
    let p = match std::env::var("P") {
        Ok(t) => ControlParams::from_toml_str(&t.replace("\\n", "\n"), "P").unwrap(),
        Err(_) => p,
    };
    let sc = match std::env::var("SC").as_deref() {
        Ok("entry") => common::entry(per),
        _ => common::standard(per),
    };
    let m = common::run(kind, &p, &sc);
    let env = |k: &str, d: f64| {
        std::env::var(k)
            .ok()
            .and_then(|s| s.parse().ok())
            .unwrap_or(d)
    };
    let (t0, t1, every) = (env("T0", 0.0), env("T1", 10.0), env("EVERY", 20.0) as usize);
    for (t, f_n, f_t, o) in m
        .samples
        .iter()
        .filter(|s| s.0 >= t0 && s.0 <= t1)
        .step_by(every)
    {
        println!(
            "{t:6.3} Fn {f_n:7.2} Fdd {:7.2} Ft {f_t:6.2} v {:6.3} x {:7.4} xff {:7.4} M {:6.1} C {:7.1} K {:7.1} J {:9.0} V {:.3e} sat {}",
            o.f_n_ref,
            o.feed_speed * 1e3,
            o.x_c * 1e3,
            o.diag.x_ff * 1e3,
            o.diag.m_d,
            o.diag.c_d,
            o.diag.k_d,
            o.diag.jacobian,
            o.diag.lyapunov,
            o.diag.x_c_saturated
        );
    }
}

/// Diagnostic: which adapted parameters keep the loop stable at each sensor rate (docs/fdafc.md,
/// "The Eq. 27 gradient step"). `CFLOOR=1` also raises c_min to the
/// largest value the damping condition allows.
/// `cargo test -p railmill-control --test it closed_loop::diagnose_adaptation_variants -- --ignored --nocapture`
#[test]
#[ignore]
fn diagnose_adaptation_variants() {
    for sp in [0.001, 0.01] {
        for (name, em, ec, ek) in [
            ("all", 1.0, 1.0, 1.0),
            ("none", 0.0, 0.0, 0.0),
            ("k", 0.0, 0.0, 1.0),
            ("kc", 0.0, 1.0, 1.0),
            ("km", 1.0, 0.0, 1.0),
        ] {
            let mut p = ControlParams::preset("paper").unwrap();
            p.normal.eta_m_per_s *= em;
            p.normal.eta_c_per_s = p.normal.eta_k_per_s * ec;
            p.normal.eta_k_per_s *= ek;
            if std::env::var("CFLOOR").is_ok() {
                let n = &mut p.normal;
                n.c_min_ns_per_m = 2.0
                    * n.zeta_max
                    * (n.m_min_kg * (n.k_min_n_per_m + n.k_contact_min_n_per_mm * 1000.0)).sqrt()
                    - 1e-9;
            }
            let m = common::run(ControllerKind::FdafcNormal, &p, &common::standard(sp));
            println!(
                "sp {sp} {name:>5}: mean {:.3} final {:.3} max|x| {:.3}",
                m.mean_normal_error,
                m.final_normal_error,
                m.max_abs_x * 1e3
            );
        }
    }
}

/// Where the error is made: mean |E_n| per 2 s window (the disturbances are at 0, 2, 4, 6–8 s).
/// `cargo test -p railmill-control --test it closed_loop::error_windows -- --ignored --nocapture`
#[test]
#[ignore]
fn error_windows() {
    // `P='[normal]\nkey = value'` overrides keys of the defaults (for exploring variants).
    let p = match std::env::var("P") {
        Ok(t) => ControlParams::from_toml_str(&t.replace("\\n", "\n"), "P").unwrap(),
        Err(_) => ControlParams::preset("paper").unwrap(),
    };
    // `SC=entry` for the entry scenario (windows of 0.5 s), `W=<s>` for another window length.
    let entry = std::env::var("SC").as_deref() == Ok("entry");
    let width: f64 = std::env::var("W")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(if entry { 0.5 } else { 2.0 });
    for sp in [0.001, 0.01] {
        for k in [
            ControllerKind::Impedance,
            ControllerKind::PiAdmittance,
            ControllerKind::FdafcNormal,
            ControllerKind::Fdafc,
        ] {
            let sc = if entry {
                common::entry(sp)
            } else {
                common::standard(sp)
            };
            let m = common::run(k, &p, &sc);
            let nw = (sc.duration / width).ceil() as usize;
            let mut w = vec![0.0f64; nw];
            let mut n = vec![0usize; nw];
            for (t, f_n, _, o) in &m.samples {
                if *t < m.first_contact {
                    continue;
                }
                let i = ((*t / width) as usize).min(nw - 1);
                w[i] += (o.f_n_ref - f_n).abs();
                n[i] += 1;
            }
            let s: Vec<String> = (0..nw)
                .map(|i| format!("{:6.2}", w[i] / n[i].max(1) as f64))
                .collect();
            println!(
                "sp {sp} {k:>14}: total {:6.3} windows {}",
                m.mean_normal_error,
                s.join(" ")
            );
        }
    }
}

/// The ablation on the test plant (docs/fdafc.md, "The closed-loop test plant"): mean |E_n| of fdafc-normal
/// and fdafc for the preset and for the preset with one part switched off, on the standard and
/// the entry scenario, at 1 kHz and 100 Hz; baselines for reference.
/// `cargo test -p railmill-control --test it closed_loop::ablation -- --ignored --nocapture`
#[test]
#[ignore]
fn ablation() {
    type Edit = fn(&mut ControlParams);
    let variants: [(&str, Edit); 19] = [
        ("preset", |_| {}),
        ("no leakage (sigma = 0)", |p| p.normal.leakage_per_s = 0.0),
        ("no gradient (eta = 0)", |p| {
            p.normal.eta_m_per_s = 0.0;
            p.normal.eta_c_per_s = 0.0;
            p.normal.eta_k_per_s = 0.0;
        }),
        ("no gradient, no leakage", |p| {
            p.normal.eta_m_per_s = 0.0;
            p.normal.eta_c_per_s = 0.0;
            p.normal.eta_k_per_s = 0.0;
            p.normal.leakage_per_s = 0.0;
        }),
        ("leakage 2λ", |p| p.normal.leakage_per_s *= 2.0),
        ("leakage λ/2", |p| p.normal.leakage_per_s *= 0.5),
        ("dead-zone 1 N, no leakage", |p| {
            p.normal.adaptation_dead_zone_n = 1.0;
            p.normal.leakage_per_s = 0.0;
        }),
        ("no stiffness estimate", |p| {
            p.normal.estimator_excitation_mm_s = 1e9;
            p.normal.estimator_rest_decrease = false;
        }),
        ("session 3 (none of session 4's three)", |p| {
            p.normal.estimator_rest_decrease = false;
            p.normal.reschedule_on_estimate = false;
            p.normal.anchor_rate_per_s = 0.0;
        }),
        ("no at-rest decrease, no re-placement", |p| {
            p.normal.estimator_rest_decrease = false;
            p.normal.reschedule_on_estimate = false;
        }),
        ("no continuous anchor", |p| p.normal.anchor_rate_per_s = 0.0),
        ("at-rest decrease, no re-placement", |p| {
            p.normal.reschedule_on_estimate = false
        }),
        ("no feed-forward", |p| p.normal.feedforward = false),
        ("no force-rate term", |p| p.normal.force_rate_gain_s = 0.0),
        ("no direct feed-forward", |p| {
            p.normal.feedforward_direct = false
        }),
        ("no lag compensation", |p| p.normal.lag_compensation = false),
        ("no re-anchoring at contact", |p| {
            p.normal.anchor_at_contact = false
        }),
        ("session 2 fall limit on k̂", |p| {
            p.normal.estimator_fall_limit = true
        }),
        ("session 2 (none of the four)", |p| {
            p.normal.feedforward_direct = false;
            p.normal.lag_compensation = false;
            p.normal.anchor_at_contact = false;
            p.normal.estimator_fall_limit = true;
            p.normal.estimator_rest_decrease = false;
            p.normal.reschedule_on_estimate = false;
            p.normal.anchor_rate_per_s = 0.0;
        }),
    ];
    type Make = fn(f64) -> common::Scenario;
    let scenarios: [(&str, Make); 2] = [("standard", common::standard), ("entry", common::entry)];
    for (sname, sc) in scenarios {
        for sp in [0.001, 0.01] {
            let base = ControlParams::preset("paper").unwrap();
            let imp = common::run(ControllerKind::Impedance, &base, &sc(sp)).mean_normal_error;
            let pi = common::run(ControllerKind::PiAdmittance, &base, &sc(sp)).mean_normal_error;
            println!("{sname} sp {sp}: impedance {imp:.3} pi-admittance {pi:.3}");
            for (vname, edit) in variants {
                let mut p = base.clone();
                edit(&mut p);
                let a = common::run(ControllerKind::FdafcNormal, &p, &sc(sp)).mean_normal_error;
                let b = common::run(ControllerKind::Fdafc, &p, &sc(sp)).mean_normal_error;
                println!("{sname} sp {sp} {vname:>28}: {a:.3} / {b:.3}");
            }
        }
    }
}

/// The guarded approach's cost (docs/fdafc.md, "The guarded approach"): mean |E_n| after first contact of the
/// four normal-loop controllers, the preset against the preset with the guard lifted
/// (`safety.approach_speed_mm_s = 999`, above every free-space speed these loops reach, i.e. no
/// guard), on both scenarios at both sensor rates.
/// `cargo test -p railmill-control --test it closed_loop::guarded_approach_before_after -- --ignored --nocapture`
#[test]
#[ignore]
fn guarded_approach_before_after() {
    let p = ControlParams::preset("paper").unwrap();
    let mut free = p.clone();
    free.safety.approach_speed_mm_s = 999.0;
    for (name, sc) in [
        ("standard", common::standard as fn(f64) -> common::Scenario),
        ("entry", common::entry),
    ] {
        for sp in [0.001, 0.01] {
            for k in [
                ControllerKind::Impedance,
                ControllerKind::PiAdmittance,
                ControllerKind::FdafcNormal,
                ControllerKind::Fdafc,
            ] {
                let before = common::run(k, &free, &sc(sp));
                let after = common::run(k, &p, &sc(sp));
                println!(
                    "{name:>8} {:>4} Hz {k:>14}: before {:.3} N (first contact {:.3} s), after {:.3} N (first contact {:.3} s)",
                    (1.0 / sp).round(),
                    before.mean_normal_error,
                    before.first_contact,
                    after.mean_normal_error,
                    after.first_contact
                );
            }
        }
    }
}

/// The deadband compensation on the test plant: mean |E_n| / mean |E_t| of fdafc for the
/// preset and with each loop's compensation off, both scenarios, both sensor rates
/// (docs/fdafc.md, "The closed-loop test plant").
/// `cargo test -p railmill-control --test it closed_loop::feed_loop_ablation -- --ignored --nocapture`
#[test]
#[ignore]
fn feed_loop_ablation() {
    type Edit = fn(&mut ControlParams);
    let variants: [(&str, Edit); 3] = [
        ("preset", |_| {}),
        ("no deadband compensation", |p| {
            p.conditioning.deadband_compensation = false
        }),
        ("deadband_n = 0", |p| p.conditioning.deadband_n = 0.0),
    ];
    type Make = fn(f64) -> common::Scenario;
    let scenarios: [(&str, Make); 2] = [("standard", common::standard), ("entry", common::entry)];
    for (sname, sc) in scenarios {
        for sp in [0.001, 0.01] {
            for (vname, edit) in variants {
                let mut p = ControlParams::preset("paper").unwrap();
                edit(&mut p);
                let e = |k| common::run(k, &p, &sc(sp));
                let [imp, pi, a, b] = [
                    ControllerKind::Impedance,
                    ControllerKind::PiAdmittance,
                    ControllerKind::FdafcNormal,
                    ControllerKind::Fdafc,
                ]
                .map(e);
                println!(
                    "{sname} sp {sp} {vname:>30}: |E_n| impedance {:.3} pi-admittance {:.3} fdafc-normal {:.3} fdafc {:.3}, fdafc |E_t| {:.3}",
                    imp.mean_normal_error,
                    pi.mean_normal_error,
                    a.mean_normal_error,
                    b.mean_normal_error,
                    b.mean_tangential_error
                );
            }
        }
    }
}

/// Identification figures of a run: over the recorded samples in contact, the controller's
/// ∂F_n/∂x_c estimate (`Diagnostics::jacobian`) against the plant's contact stiffness k_env(t):
/// (mean |ĵ − k|/k, Pearson correlation, mean ĵ/k).
fn identification(m: &common::Metrics, sc: &common::Scenario) -> (f64, f64, f64) {
    let pts: Vec<(f64, f64)> = m
        .samples
        .iter()
        .filter(|(_, f_n, _, _)| *f_n > 0.0)
        .map(|(t, _, _, o)| (o.diag.jacobian, (sc.k_env)(*t)))
        .collect();
    let n = pts.len().max(1) as f64;
    let rel = pts.iter().map(|(j, k)| (j - k).abs() / k).sum::<f64>() / n;
    let ratio = pts.iter().map(|(j, k)| j / k).sum::<f64>() / n;
    let (mj, mk) = (
        pts.iter().map(|p| p.0).sum::<f64>() / n,
        pts.iter().map(|p| p.1).sum::<f64>() / n,
    );
    let cov = pts.iter().map(|(j, k)| (j - mj) * (k - mk)).sum::<f64>() / n;
    let vj = pts.iter().map(|(j, _)| (j - mj).powi(2)).sum::<f64>() / n;
    let vk = pts.iter().map(|(_, k)| (k - mk).powi(2)).sum::<f64>() / n;
    let corr = if vj > 0.0 && vk > 0.0 {
        cov / (vj * vk).sqrt()
    } else {
        0.0
    };
    (rel, corr, ratio)
}

/// fdafc-paper: the RBF network's settings reach the closed loop. Its Jacobian (Eq. 25) drives
/// the gradient law of Eq. 27, so a different learning rate or centre radius gives a different
/// M_d/C_d/K_d trajectory and force; with the rates of Eq. 27 at zero the same settings change
/// nothing (the network then only identifies), which shows the path is the adaptation.
#[test]
fn fdafc_paper_network_settings_change_the_closed_loop_result() {
    let sc = common::standard(0.001);
    let base = ControlParams::preset("paper").unwrap();
    let kind = ControllerKind::FdafcPaper;
    let variants = |p: &ControlParams| {
        let mut lr = p.clone();
        lr.fdafc_paper.rbf_learning_rate = 0.05;
        let mut radius = p.clone();
        radius.fdafc_paper.rbf_centre_radius = 0.9;
        [p.clone(), lr, radius].map(|q| common::run(kind, &q, &sc))
    };
    let k_path = |m: &common::Metrics| m.samples.iter().map(|s| s.3.diag.k_d).collect::<Vec<_>>();
    let [b, lr, radius] = variants(&base);
    println!(
        "fdafc-paper mean |E_n|: preset {:.4} N, learning rate 0.05 {:.4} N, centre radius 0.9 {:.4} N",
        b.mean_normal_error, lr.mean_normal_error, radius.mean_normal_error
    );
    for (what, m) in [("learning rate", &lr), ("centre radius", &radius)] {
        assert_ne!(k_path(&b), k_path(m), "{what}: K_d trajectory unchanged");
        assert!(
            (m.mean_normal_error - b.mean_normal_error).abs() > 1e-3,
            "{what}: mean |E_n| {} vs {}",
            m.mean_normal_error,
            b.mean_normal_error
        );
    }
    // The adaptation moves K_d at all.
    let ks = k_path(&b);
    assert!(ks.iter().any(|k| (k - ks[0]).abs() > 1e-3 * ks[0]));
    let mut frozen = base.clone();
    frozen.fdafc_paper.eta_m_per_s = 0.0;
    frozen.fdafc_paper.eta_c_per_s = 0.0;
    frozen.fdafc_paper.eta_k_per_s = 0.0;
    let [f0, f1, f2] = variants(&frozen);
    let x = |m: &common::Metrics| m.samples.iter().map(|s| s.3.x_c).collect::<Vec<_>>();
    assert_eq!(x(&f0), x(&f1), "η = 0: the learning rate must not matter");
    assert_eq!(x(&f0), x(&f2), "η = 0: the centre radius must not matter");
}

/// How well fdafc-paper's network identifies the contact (its Eq. 25 Jacobian against the
/// test plant's stiffness, 30 → 90 N/mm at 2 s in `standard`, 90 → 45 N/mm at 3 s in `entry`),
/// beside fdafc's least-squares estimate, for both gradient signs and sensor rates; the
/// normal error of each run beside it.
/// `cargo test --release -p railmill-control --test closed_loop identification_quality -- --ignored --nocapture`
#[test]
#[ignore]
fn identification_quality() {
    use railmill_control::params::GradientSign;
    type Make = fn(f64) -> common::Scenario;
    let scenarios: [(&str, Make); 2] = [("standard", common::standard), ("entry", common::entry)];
    for (sname, make) in scenarios {
        for sp in [0.001, 0.01] {
            let sc = make(sp);
            for (label, kind, sign, eta) in [
                (
                    "fdafc-paper printed",
                    ControllerKind::FdafcPaper,
                    GradientSign::Printed,
                    1.0,
                ),
                (
                    "fdafc-paper descent",
                    ControllerKind::FdafcPaper,
                    GradientSign::Descent,
                    1.0,
                ),
                (
                    "fdafc-paper η = 0",
                    ControllerKind::FdafcPaper,
                    GradientSign::Printed,
                    0.0,
                ),
                (
                    "fdafc (LS estimate)",
                    ControllerKind::Fdafc,
                    GradientSign::Printed,
                    1.0,
                ),
                (
                    "pi-admittance",
                    ControllerKind::PiAdmittance,
                    GradientSign::Printed,
                    1.0,
                ),
            ] {
                let mut p = ControlParams::preset("paper").unwrap();
                p.fdafc_paper.gradient_sign = sign;
                p.fdafc_paper.eta_m_per_s *= eta;
                p.fdafc_paper.eta_c_per_s *= eta;
                p.fdafc_paper.eta_k_per_s *= eta;
                let m = common::run(kind, &p, &sc);
                let (rel, corr, ratio) = identification(&m, &sc);
                let kd = m.samples.last().map(|s| s.3.diag.k_d).unwrap_or(0.0);
                println!(
                    "{sname:8} {:>4} Hz {label:22}: mean |E_n| {:7.3} N, |E_t| {:6.3} N; Jacobian rel. error {rel:8.3}, corr {corr:6.3}, mean ĵ/k {ratio:8.4}; final K_d {kd:8.1} N/m",
                    (1.0 / sp).round(),
                    m.mean_normal_error,
                    m.mean_tangential_error,
                );
            }
        }
    }
}
