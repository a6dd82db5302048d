//! Diagnostic tools on the spring–damper test plant ([`super::plant`]): ignored tests that print
//! traces, ablations and identification figures (run them by name with `--ignored --nocapture`).

use super::plant;
use crate::{ControlParams, ControllerKind};

/// The environment variable `key` as a number, or `default`.
fn env_f64(key: &str, default: f64) -> f64 {
    std::env::var(key)
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(default)
}

/// `base` with the keys of `P='[normal]\nkey = value'` overridden (for exploring variants).
fn params_from_env(base: ControlParams) -> ControlParams {
    match std::env::var("P") {
        Ok(t) => ControlParams::from_toml_str(&t.replace("\\n", "\n"), "P").unwrap(),
        Err(_) => base,
    }
}

/// Trace of one run (`K=<controller> SP=<sensor period> SC=standard|entry`), for looking at the loop.
#[test]
#[ignore]
fn debug_trace() {
    let kind: ControllerKind = std::env::var("K")
        .unwrap_or("fdafc-normal".into())
        .parse()
        .unwrap();
    let per = env_f64("SP", 0.001);
    // `SC=entry` for the harder first contact; `P='[normal]\nkey = value'` overrides keys.
    let p = params_from_env(ControlParams::preset("paper").unwrap());
    let sc = match std::env::var("SC").as_deref() {
        Ok("entry") => plant::entry(per),
        _ => plant::standard(per),
    };
    let m = plant::run(kind, &p, &sc);
    let (t0, t1) = (env_f64("T0", 0.0), env_f64("T1", 10.0));
    let every = env_f64("EVERY", 20.0) as usize;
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
/// `cargo test -p railmill-control --lib tests::closed_loop_tools::diagnose_adaptation_variants -- --ignored --nocapture`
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
            let m = plant::run(ControllerKind::FdafcNormal, &p, &plant::standard(sp));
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
/// `cargo test -p railmill-control --lib tests::closed_loop_tools::error_windows -- --ignored --nocapture`
#[test]
#[ignore]
fn error_windows() {
    let p = params_from_env(ControlParams::preset("paper").unwrap());
    // `SC=entry` for the entry scenario (windows of 0.5 s), `W=<s>` for another window length.
    let entry = std::env::var("SC").as_deref() == Ok("entry");
    let width = env_f64("W", if entry { 0.5 } else { 2.0 });
    for sp in [0.001, 0.01] {
        for k in [
            ControllerKind::Impedance,
            ControllerKind::PiAdmittance,
            ControllerKind::FdafcNormal,
            ControllerKind::Fdafc,
        ] {
            let sc = if entry {
                plant::entry(sp)
            } else {
                plant::standard(sp)
            };
            let m = plant::run(k, &p, &sc);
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
/// `cargo test -p railmill-control --lib tests::closed_loop_tools::ablation -- --ignored --nocapture`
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
    type Make = fn(f64) -> plant::Scenario;
    let scenarios: [(&str, Make); 2] = [("standard", plant::standard), ("entry", plant::entry)];
    for (sname, sc) in scenarios {
        for sp in [0.001, 0.01] {
            let base = ControlParams::preset("paper").unwrap();
            let imp = plant::run(ControllerKind::Impedance, &base, &sc(sp)).mean_normal_error;
            let pi = plant::run(ControllerKind::PiAdmittance, &base, &sc(sp)).mean_normal_error;
            println!("{sname} sp {sp}: impedance {imp:.3} pi-admittance {pi:.3}");
            for (vname, edit) in variants {
                let mut p = base.clone();
                edit(&mut p);
                let a = plant::run(ControllerKind::FdafcNormal, &p, &sc(sp)).mean_normal_error;
                let b = plant::run(ControllerKind::Fdafc, &p, &sc(sp)).mean_normal_error;
                println!("{sname} sp {sp} {vname:>28}: {a:.3} / {b:.3}");
            }
        }
    }
}

/// The guarded approach's cost (docs/fdafc.md, "The guarded approach"): mean |E_n| after first contact of the
/// four normal-loop controllers, the preset against the preset with the guard lifted
/// (`safety.approach_speed_mm_s = 999`, above every free-space speed these loops reach, i.e. no
/// guard), on both scenarios at both sensor rates.
/// `cargo test -p railmill-control --lib tests::closed_loop_tools::guarded_approach_before_after -- --ignored --nocapture`
#[test]
#[ignore]
fn guarded_approach_before_after() {
    let p = ControlParams::preset("paper").unwrap();
    let mut free = p.clone();
    free.safety.approach_speed_mm_s = 999.0;
    for (name, sc) in [
        ("standard", plant::standard as fn(f64) -> plant::Scenario),
        ("entry", plant::entry),
    ] {
        for sp in [0.001, 0.01] {
            for k in [
                ControllerKind::Impedance,
                ControllerKind::PiAdmittance,
                ControllerKind::FdafcNormal,
                ControllerKind::Fdafc,
            ] {
                let before = plant::run(k, &free, &sc(sp));
                let after = plant::run(k, &p, &sc(sp));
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
/// `cargo test -p railmill-control --lib tests::closed_loop_tools::feed_loop_ablation -- --ignored --nocapture`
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
    type Make = fn(f64) -> plant::Scenario;
    let scenarios: [(&str, Make); 2] = [("standard", plant::standard), ("entry", plant::entry)];
    for (sname, sc) in scenarios {
        for sp in [0.001, 0.01] {
            for (vname, edit) in variants {
                let mut p = ControlParams::preset("paper").unwrap();
                edit(&mut p);
                let e = |k| plant::run(k, &p, &sc(sp));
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
fn identification(m: &plant::Metrics, sc: &plant::Scenario) -> (f64, f64, f64) {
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

/// How well fdafc-paper's network identifies the contact (its Eq. 25 Jacobian against the
/// test plant's stiffness, 30 → 90 N/mm at 2 s in `standard`, 90 → 45 N/mm at 3 s in `entry`),
/// beside fdafc's least-squares estimate, for both gradient signs and sensor rates; the
/// normal error of each run beside it.
/// `cargo test --release -p railmill-control --lib tests::closed_loop_tools::identification_quality -- --ignored --nocapture`
#[test]
#[ignore]
fn identification_quality() {
    use crate::params::GradientSign;
    type Make = fn(f64) -> plant::Scenario;
    let scenarios: [(&str, Make); 2] = [("standard", plant::standard), ("entry", plant::entry)];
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
                let m = plant::run(kind, &p, &sc);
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
