mod common;
use railmill_control::{ControlParams, ControllerKind};

#[test]
fn compare_controllers_1khz_sensor() {
    let p = ControlParams::preset("paper").unwrap();
    let sc = common::standard(0.001);
    for k in ControllerKind::ALL {
        let m = common::run(k, &p, &sc);
        println!(
            "{k:>14}: mean |E_n| {:7.3} N, mean |E_t| {:7.3} N, final E_n {:7.3}, max|x| {:.3} mm, bounds {}",
            m.mean_normal_error,
            m.mean_tangential_error,
            m.final_normal_error,
            m.max_abs_x * 1e3,
            m.mck_in_bounds
        );
    }
}

#[test]
fn compare_controllers_100hz_sensor() {
    let p = ControlParams::preset("paper").unwrap();
    let sc = common::standard(0.01);
    for k in ControllerKind::ALL {
        let m = common::run(k, &p, &sc);
        println!(
            "{k:>14}: mean |E_n| {:7.3} N, mean |E_t| {:7.3} N, final E_n {:7.3}, max|x| {:.3} mm, bounds {}",
            m.mean_normal_error,
            m.mean_tangential_error,
            m.final_normal_error,
            m.max_abs_x * 1e3,
            m.mck_in_bounds
        );
    }
}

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
    let m = common::run(kind, &p, &common::standard(per));
    for (t, f_n, f_t, o) in m.samples.iter().step_by(20) {
        println!(
            "{t:6.2} Fn {f_n:7.2} Fdd {:7.2} Ft {f_t:6.2} v {:6.3} x {:7.4} M {:6.1} C {:7.1} K {:7.1} J {:9.0} V {:.3e} sat {}",
            o.f_n_ref,
            o.feed_speed * 1e3,
            o.x_c * 1e3,
            o.diag.m_d,
            o.diag.c_d,
            o.diag.k_d,
            o.diag.jacobian,
            o.diag.lyapunov,
            o.diag.x_c_saturated
        );
    }
}
