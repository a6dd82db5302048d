//! Calibration explorer: the effective contact stiffness at the paper's three points (paper-sim) and
//! the Table 5 open-loop figures (paper-experiment) under parameter overrides from environment
//! variables (LEG chamfer leg mm, BM burr mean mm, KTE/KRE/KC/KF/KS coefficient factors, EES edge-error
//! SD factor, HSF/HSR hard spots, AUTO=1 recalibrates the empirical law to the mechanistic one).
//! `cargo run --profile test -p railmill-process --example explore`
use railmill_process::{LawKind, MillingProcess, OpenLoopOptions, ProcessConfig, open_loop};

fn env(k: &str, d: f64) -> f64 {
    std::env::var(k)
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(d)
}

fn tweak(mut c: ProcessConfig) -> ProcessConfig {
    let ks = env("KS", 1.0);
    c.cut.chamfer_leg_mm = env("LEG", c.cut.chamfer_leg_mm);
    c.mechanistic.k_te_n_mm *= ks * env("KTE", 1.0);
    c.mechanistic.k_re_n_mm *= ks * env("KRE", 1.0);
    c.mechanistic.kc11_n_mm2 *= ks * env("KC", 1.0);
    c.empirical.k_f *= ks * env("KF", 1.0);
    c.burr.height_mean_mm = env("BM", c.burr.height_mean_mm);
    c.burr.root_mean_mm = env("RM", c.burr.root_mean_mm);
    c.contact.k_edge_n_mm = env("KE0", c.contact.k_edge_n_mm);
    c.contact.k_edge_per_width_n_mm2 = env("KE1", c.contact.k_edge_per_width_n_mm2);
    c.edge_error.sd_mm *= env("EES", 1.0);
    c.burr.height_sd_mm *= env("BSS", 1.0);
    c.burr.hard_spot_rate_per_m = env("HSR", c.burr.hard_spot_rate_per_m);
    c.burr.hard_spot_factor = env("HSF", c.burr.hard_spot_factor);
    c.edge_error.corr_length_mm = env("EEC", c.edge_error.corr_length_mm);
    c
}

fn stiff(m: &MillingProcess, s: f64, extra: f64) -> (f64, f64) {
    let mean_fn = |extra: f64| {
        let mut st = m.new_state();
        let n = 400;
        let mut acc = 0.0;
        for i in 0..(n + 200) {
            let si = s - 1.0e-3 + i as f64 * 5e-6;
            let mut tool = m.nominal_tool(si, 0.005);
            tool.pose.translation.vector += m.task_sample(si).n * extra;
            let o = m.step(&mut st, &tool, 1e-3);
            if i >= 200 {
                acc += o.f_n;
            }
        }
        acc / n as f64
    };
    let f0 = mean_fn(0.0);
    ((mean_fn(extra) - f0) / (extra * 1e3), f0)
}

fn autokf(mut c: ProcessConfig) -> ProcessConfig {
    use railmill_process::{CutKinematics, Engagement, ForceLaw};
    let exp =
        MillingProcess::new(tweak(ProcessConfig::preset("paper-experiment").unwrap())).unwrap();
    let mech = exp.clone().with_law(LawKind::Mechanistic);
    let omega = exp.nominal_rpm() / 60.0 * std::f64::consts::TAU;
    let kin = CutKinematics {
        feed_per_tooth: exp.feed_per_tooth(exp.nominal_feed(), exp.nominal_rpm()),
        plunge_per_tooth: 0.0,
        angle: 0.0,
        omega,
        dt: std::f64::consts::TAU / omega,
    };
    let e = Engagement::rectangle(1.4e-3, 1.2e-3, 16);
    let fm = mech.mechanistic_law().force(&e, &kin).tnb;
    let d = fm / fm.norm();
    let mut ce = exp.config().clone();
    ce.empirical.c_t = -d.x;
    ce.empirical.c_n = -d.y;
    ce.empirical.c_b = -d.z;
    let emp = MillingProcess::new(ce.clone())
        .unwrap()
        .with_law(LawKind::Empirical);
    let m = mech.task_sample(0.5);
    let q = emp.task_sample(0.5);
    let kf = ce.empirical.k_f * m.f_t_ref.hypot(m.f_n_ref) / q.f_t_ref.hypot(q.f_n_ref);
    eprintln!(
        "auto: c = ({:.4}, {:.4}, {:.4}) k_f = {:.1}",
        -d.x, -d.y, -d.z, kf
    );
    c.empirical.c_t = -d.x;
    c.empirical.c_n = -d.y;
    c.empirical.c_b = -d.z;
    c.empirical.k_f = kf;
    c
}

fn cfg(name: &str) -> ProcessConfig {
    let c = tweak(ProcessConfig::preset(name).unwrap());
    if env("AUTO", 0.0) > 0.0 { autokf(c) } else { c }
}

fn main() {
    for law in [LawKind::Empirical, LawKind::Mechanistic] {
        let m = MillingProcess::new(cfg("paper-sim")).unwrap().with_law(law);
        let mut line = format!("{law:>11} k:");
        for (s, e) in [
            (0.045, 42e-6),
            (0.055, 42e-6),
            (0.155, 42e-6),
            (1.174, 54e-6),
        ] {
            let (k, f) = stiff(&m, s, e);
            line += &format!(" {k:5.1}({f:4.1}N)");
        }
        println!("{line}");
    }
    if env("T5", 1.0) > 0.0 {
        let m = MillingProcess::new(cfg("paper-experiment")).unwrap();
        for law in [LawKind::Mechanistic, LawKind::Empirical] {
            let r = open_loop(&m, &OpenLoopOptions::new(law));
            let mut line = format!("{law:>11} T5:");
            for s in &r.segments {
                line += &format!(
                    " {} {:5.1}/{:4.1}/{:5.1} c{:.2}/{:.2}",
                    s.name, s.mean_n, s.sd_n, s.p2p_n, s.chamfer_min_mm, s.chamfer_mean_mm
                );
            }
            println!("{line}");
        }
    }
}
