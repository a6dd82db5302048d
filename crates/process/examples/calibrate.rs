//! Prints the open-loop statistics of a rail preset with both laws (the calibration run).
//! `cargo run --release -p railmill-process --example calibrate -- paper-experiment`
use railmill_process::{LawKind, MillingProcess, OpenLoopOptions, open_loop};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let name = std::env::args()
        .nth(1)
        .unwrap_or_else(|| "paper-experiment".into());
    let model = MillingProcess::load(&name)?;
    for s in [0.0, 0.05, 0.1, 0.25, 0.5, 1.0] {
        if s <= model.length() {
            let t = model.task_sample(s);
            let e = model.clone().with_law(LawKind::Empirical).task_sample(s);
            println!(
                "s={s:.3} w={:.2}mm ref mech ft={:.2} fn={:.2} | emp ft={:.2} fn={:.2}",
                model.edge().section(s).width * 1e3,
                t.f_t_ref,
                t.f_n_ref,
                e.f_t_ref,
                e.f_n_ref
            );
        }
    }
    // Calibration of the empirical law to the mechanistic one at the nominal engagement
    // (s = 0.5 m of the pass): direction from the mechanistic reference, magnitude by K_F.
    {
        use railmill_process::{CutKinematics, Engagement, ForceLaw};
        let mech = model.clone().with_law(LawKind::Mechanistic);
        let emp = model.clone().with_law(LawKind::Empirical);
        let omega = model.nominal_rpm() / 60.0 * std::f64::consts::TAU;
        let kin = CutKinematics {
            feed_per_tooth: model.feed_per_tooth(model.nominal_feed(), model.nominal_rpm()),
            plunge_per_tooth: 0.0,
            angle: 0.0,
            omega,
            dt: std::f64::consts::TAU / omega,
        };
        let e = Engagement::rectangle(1.4e-3, 1.2e-3, 16);
        let fm = mech.mechanistic_law().force(&e, &kin).tnb;
        let d = fm / fm.norm();
        let m = mech.task_sample(0.5);
        let q = emp.task_sample(0.5);
        let kf =
            emp.config().empirical.k_f * m.f_t_ref.hypot(m.f_n_ref) / q.f_t_ref.hypot(q.f_n_ref);
        println!(
            "suggested: c_t = {:.4} c_n = {:.4} c_b = {:.4} k_f = {:.1}",
            -d.x, -d.y, -d.z, kf
        );
    }
    for law in [LawKind::Mechanistic, LawKind::Empirical] {
        let t0 = std::time::Instant::now();
        let r = open_loop(&model, &OpenLoopOptions::new(law));
        println!("{law} ({:.2} s)", t0.elapsed().as_secs_f64());
        for s in &r.segments {
            println!(
                "  {:>5} mean {:6.2} sd {:6.2} p2p {:6.2} | ft {:6.2} fn {:6.2} ref {:6.2} {:6.2} err {:6.2} {:6.2} chamfer min {:.3} mean {:.3}",
                s.name,
                s.mean_n,
                s.sd_n,
                s.p2p_n,
                s.mean_ft_n,
                s.mean_fn_n,
                s.mean_ft_ref_n,
                s.mean_fn_ref_n,
                s.err_t_n,
                s.err_n_n,
                s.chamfer_min_mm,
                s.chamfer_mean_mm
            );
        }
    }
    Ok(())
}
