//! Effective contact stiffness of the rigid tool pushed further along n, and what sets it:
//! the normal force, radial depth and edge yield at the nominal path and `extra` deeper.
//! `cargo run --profile test -p railmill-process --example stiffness -- [RAIL]`
use railmill_process::{LawKind, MillingProcess};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let name = std::env::args()
        .nth(1)
        .unwrap_or_else(|| "paper-sim".into());
    for law in [LawKind::Empirical, LawKind::Mechanistic] {
        let m = MillingProcess::load(&name)?.with_law(law);
        for (seg, s, extra) in [
            ("A", 0.055, 42e-6),
            ("B", 0.155, 42e-6),
            ("C", 1.174, 54e-6),
        ] {
            let run = |extra: f64| {
                let mut st = m.new_state();
                let (mut f, mut ae, mut u, mut n) = (0.0, 0.0, 0.0, 0.0);
                for i in 0..600 {
                    let si = s - 1.0e-3 + i as f64 * 5e-6;
                    let mut tool = m.nominal_tool(si, 0.005);
                    tool.pose.translation.vector += m.task_sample(si).n * extra;
                    let o = m.step(&mut st, &tool, 1e-3);
                    if i >= 200 {
                        f += o.f_n;
                        ae += o.a_e;
                        u += o.deflection;
                        n += 1.0;
                    }
                }
                (f / n, ae / n, u / n)
            };
            let (f0, a0, u0) = run(0.0);
            let (f1, a1, u1) = run(extra);
            println!(
                "{law} {seg} s={:.0}mm w={:.2}mm k_edge={:.0}N/mm: F_n {f0:.2} -> {f1:.2} N, a_e {:.1} -> {:.1} um, yield {:.1} -> {:.1} um; k_eff {:.1} N/mm, dF/da_e {:.1} N/mm",
                s * 1e3,
                m.edge().section(s).width * 1e3,
                m.edge_stiffness(s) * 1e-3,
                a0 * 1e6,
                a1 * 1e6,
                u0 * 1e6,
                u1 * 1e6,
                (f1 - f0) / (extra * 1e3),
                (f1 - f0) / ((a1 - a0) * 1e3)
            );
        }
    }
    Ok(())
}
