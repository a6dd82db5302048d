//! Calibration helper: run a scenario (optionally cut to LENGTH mm) with a controller and print
//! the per-segment figures next to the paper's uncontrolled ones.
//! `cargo run --profile test -p railmill-sim --example calibrate_plant -- paper-sim none [LENGTH]`

use railmill_sim::Scenario;
use railmill_sim::run::{RunOptions, simulate};

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let name = args.get(1).map(String::as_str).unwrap_or("paper-sim");
    let controller: railmill_control::ControllerKind = args
        .get(2)
        .map_or("none", String::as_str)
        .parse()
        .expect("controller");
    let mut sc = Scenario::load(name).expect("scenario");
    // SUBSTEP_FACTOR=2 halves both physics steps (as the step-halving test does)
    if let Some(f) = std::env::var("SUBSTEP_FACTOR")
        .ok()
        .and_then(|v| v.parse::<u32>().ok())
    {
        sc.plant.substeps *= f;
        sc.plant.arm_substeps *= f;
    }
    if let Some(l) = args.get(3).and_then(|s| s.parse::<f64>().ok()) {
        sc.set_length_mm(l);
    }
    let t0 = std::time::Instant::now();
    let r = simulate(
        &sc,
        controller,
        &RunOptions {
            trace: std::env::var("DUMP").is_ok(),
            progress: None,
        },
    )
    .expect("run");
    if std::env::var("DUMP").is_ok() {
        dump(&r);
    }
    let wall = t0.elapsed().as_secs_f64();
    println!(
        "{} / {}: {:.1} s simulated in {:.2} s wall, completed {}",
        r.scenario, r.controller, r.sim_time_s, wall, r.completed
    );
    for m in &r.segments {
        println!(
            "{:>2}: e_t {:7.2}  e_n {:7.2}  max {:7.2}/{:7.2}  mean {:7.2} sd {:6.2} p2p {:7.2}  feed {:.2} [{:.2},{:.2}]  overcut {:.0} um (mean {:.0})  Ra {:.2} um  contact {:.2}",
            m.name,
            m.tangential_error_n,
            m.normal_error_n,
            m.max_tangential_error_n,
            m.max_normal_error_n,
            m.mean_n,
            m.sd_n,
            m.p2p_n,
            m.feed_mean_mm_s,
            m.feed_min_mm_s,
            m.feed_max_mm_s,
            m.overcut_um,
            m.overcut_mean_um,
            m.roughness_ra_um,
            m.contact_fraction
        );
    }
}

#[allow(dead_code)]
fn dump(r: &railmill_sim::RunResult) {
    let t = &r.trace;
    // DUMP=from:to (simulated seconds) prints every trace row in that window
    let window: Option<(f64, f64)> = std::env::var("DUMP").ok().and_then(|v| {
        let (a, b) = v.split_once(':')?;
        Some((a.parse().ok()?, b.parse().ok()?))
    });
    let rows: Vec<usize> = match window {
        Some((a, b)) => (0..t.len())
            .filter(|&i| t.t[i] >= a && t.t[i] <= b)
            .collect(),
        None => (0..t.len()).step_by((t.len() / 25).max(1)).collect(),
    };
    for i in rows {
        println!(
            "t {:7.2} s {:8.2} ft {:7.2} fn {:7.2} ftT {:7.2} fnT {:7.2} ref {:6.2}/{:6.2} feed {:5.2} xc {:8.1} defl {:6.1} depth {:7.1}",
            t.t[i],
            t.s_mm[i],
            t.f_t[i],
            t.f_n[i],
            t.f_t_true[i],
            t.f_n_true[i],
            t.f_t_ref[i],
            t.f_n_ref[i],
            t.feed_mm_s[i],
            t.x_c_um[i],
            t.deflection_um[i],
            t.depth_um[i]
        );
    }
}
