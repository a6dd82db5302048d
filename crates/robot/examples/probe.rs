//! Instruction-count probe for the hot calls (load-independent, unlike a timer on a shared
//! machine): `valgrind --tool=cachegrind target/release/examples/probe OP N` run for two N and
//! differenced gives instructions per call. OP: fk, fkj, rnea, crba, fd, dls, dlsa; the
//! textbook nalgebra baseline of the benches (`benches/baseline.rs`): b_fk, b_fkj, b_rnea,
//! b_crba, b_fd, b_dls.
use std::hint::black_box;

use nalgebra::Vector6;
use railmill_robot::*;

#[path = "../benches/baseline.rs"]
mod baseline;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let op = args.get(1).map(String::as_str).unwrap_or("fkj");
    let n: usize = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(1000);
    let m = Robot7::preset("paper-7dof").expect("preset");
    let mut ws = RobotWorkspace::new(&m);
    let mut res = RedundancyResolver::new(&m, RedundancyParams::default()).expect("params");
    let st = railmill_robot::timing::bench_states(&m);
    let bl = baseline::Baseline::new(&m, RedundancyParams::default());
    let mut bw = baseline::BaselineWs::<7>::new();
    let twist = Vector6::new(0.01, 0.002, -0.003, 0.0, 0.01, 0.0);
    let mut acc = 0.0;
    let t0 = railmill_robot::timing::thread_cpu_ns();
    for k in 0..n {
        let s = &st[k & 15];
        let q = black_box(&s.0);
        acc += match op {
            "fk" => forward_kinematics(&m, &mut ws, q).translation.vector.x,
            "fkj" => tool_jacobian(&m, &mut ws, q)[(0, 3)],
            "rnea" => rnea(&m, &mut ws, q, &s.1, &s.2, None)[2],
            "crba" => crba(&m, &mut ws, q)[(1, 2)],
            "fd" => forward_dynamics(&m, &mut ws, q, &s.1, &s.2, None)[3],
            "dls" => res.velocity(&m, &mut ws, q, &twist)[4],
            "dlsa" => res.acceleration(&m, &mut ws, q, &s.1, &twist)[4],
            "b_fk" => bl.fk(&mut bw, q).translation.vector.x,
            "b_fkj" => bl.jacobian(&mut bw, q)[(0, 3)],
            "b_rnea" => bl.rnea(&mut bw, q, &s.1, &s.2)[2],
            "b_crba" => bl.mass_matrix(&mut bw, q)[(1, 2)],
            "b_fd" => bl.forward_dynamics(&mut bw, q, &s.1, &s.2)[3],
            "b_dls" => bl.dls_velocity(&mut bw, q, &twist)[4],
            _ => panic!("unknown op {op}"),
        };
    }
    let dt = railmill_robot::timing::thread_cpu_ns() - t0;
    println!(
        "{op} {n} calls: {:.1} thread-CPU ns per call (acc {acc:.3}, manipulability {:.3})",
        dt as f64 / n as f64,
        res.status().manipulability
    );
}
