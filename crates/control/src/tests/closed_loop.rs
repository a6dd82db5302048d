//! The controllers in closed loop on the spring–damper test plant ([`super::plant`]).

use super::plant;
use crate::{ControlParams, ControllerKind};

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
fn compare(sc: plant::Scenario, beats_baselines: &[ControllerKind]) {
    let p = ControlParams::preset("paper").unwrap();
    let sensor_period = sc.sensor_period;
    let mut res = Vec::new();
    for k in [
        ControllerKind::Impedance,
        ControllerKind::PiAdmittance,
        ControllerKind::FdafcNormal,
        ControllerKind::Fdafc,
    ] {
        let m = plant::run(k, &p, &sc);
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
        plant::standard(0.001),
        &[ControllerKind::FdafcNormal, ControllerKind::Fdafc],
    );
}

#[test]
fn compare_controllers_100hz_sensor() {
    compare(
        plant::standard(0.01),
        &[ControllerKind::FdafcNormal, ControllerKind::Fdafc],
    );
}

/// The harder first contact (plant::entry: 3 mm approach onto 90 N/mm, reference step 0.3 s
/// in, falling ramp, softer stretch).
///
/// Both FDAFC variants beat both baselines here. The 90 → 45 N/mm stiffness drop decides it for
/// fdafc: without the at-rest stiffness-decrease rule and the re-placement
/// (`normal.estimator_rest_decrease`, `normal.reschedule_on_estimate`) C_d stays placed on the
/// stiff contact and fdafc loses to pi-admittance (docs/fdafc.md, "The stiffness estimate").
#[test]
fn compare_controllers_entry_1khz_sensor() {
    compare(
        plant::entry(0.001),
        &[ControllerKind::FdafcNormal, ControllerKind::Fdafc],
    );
}

#[test]
fn compare_controllers_entry_100hz_sensor() {
    compare(
        plant::entry(0.01),
        &[ControllerKind::FdafcNormal, ControllerKind::Fdafc],
    );
}

/// Before/after of the σ-modification on the entry scenario: with the leakage the gradient's
/// K_d excursion at the impact is smaller and the mean normal error lower, at both sensor rates
/// and for both FDAFC variants.
/// `cargo test -p railmill-control --lib tests::closed_loop::leakage -- --nocapture`
#[test]
fn leakage_lowers_the_error_after_first_contact() {
    let p = ControlParams::preset("paper").unwrap();
    let mut pure = p.clone();
    pure.normal.leakage_per_s = 0.0;
    for sp in [0.001, 0.01] {
        for k in [ControllerKind::FdafcNormal, ControllerKind::Fdafc] {
            let with = plant::run(k, &p, &plant::entry(sp));
            let without = plant::run(k, &pure, &plant::entry(sp));
            let k_peak = |m: &plant::Metrics| {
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
/// `cargo test -p railmill-control --lib tests::closed_loop::rest_rule -- --nocapture`
#[test]
fn rest_rule_and_replacement_lower_the_error_at_the_stiffness_drop() {
    let p = ControlParams::preset("paper").unwrap();
    let mut rule_only = p.clone();
    rule_only.normal.reschedule_on_estimate = false;
    let mut neither = rule_only.clone();
    neither.normal.estimator_rest_decrease = false;
    let window = |m: &plant::Metrics| {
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
            let runs = [&neither, &rule_only, &p].map(|q| plant::run(k, q, &plant::entry(sp)));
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

/// fdafc-paper: the RBF network's settings reach the closed loop. Its Jacobian (Eq. 25) drives
/// the gradient law of Eq. 27, so a different learning rate or centre radius gives a different
/// M_d/C_d/K_d trajectory and force; with the rates of Eq. 27 at zero the same settings change
/// nothing (the network then only identifies), which shows the path is the adaptation.
#[test]
fn fdafc_paper_network_settings_change_the_closed_loop_result() {
    let sc = plant::standard(0.001);
    let base = ControlParams::preset("paper").unwrap();
    let kind = ControllerKind::FdafcPaper;
    let variants = |p: &ControlParams| {
        let mut lr = p.clone();
        lr.fdafc_paper.rbf_learning_rate = 0.05;
        let mut radius = p.clone();
        radius.fdafc_paper.rbf_centre_radius = 0.9;
        [p.clone(), lr, radius].map(|q| plant::run(kind, &q, &sc))
    };
    let k_path = |m: &plant::Metrics| m.samples.iter().map(|s| s.3.diag.k_d).collect::<Vec<_>>();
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
    let x = |m: &plant::Metrics| m.samples.iter().map(|s| s.3.x_c).collect::<Vec<_>>();
    assert_eq!(x(&f0), x(&f1), "η = 0: the learning rate must not matter");
    assert_eq!(x(&f0), x(&f2), "η = 0: the centre radius must not matter");
}
