//! Instruction-count probe for the hot calls (load-independent, unlike a timer on a shared
//! machine): `valgrind --tool=cachegrind target/release/examples/probe OP N` run for two N and
//! differenced gives instructions per call. OP: fk, fkj, rnea, crba, fd, dls, dlsa; the
//! textbook nalgebra baseline of the benches (`benches/baseline.rs`): b_fk, b_fkj, b_rnea,
//! b_crba, b_fd, b_dls; a third argument `portable` forces the library's portable (non-AVX2)
//! path (`railmill_robot::simd`). Each OP's loop is its own function (never inlined into `main`), so the
//! count of one OP does not depend on which other OPs the probe contains.
use std::hint::black_box;

use nalgebra::Vector6;
use railmill_robot::*;

#[path = "../benches/baseline.rs"]
mod baseline;
use baseline::{Baseline, BaselineWs};

type State = (JointVec<7>, JointVec<7>, JointVec<7>);

/// `n` calls of `f` on the bench states in turn; the sum of one output entry per call.
#[inline(never)]
fn run(n: usize, st: &[State], mut f: impl FnMut(&State) -> f64) -> f64 {
    let mut acc = 0.0;
    for k in 0..n {
        acc += f(black_box(&st[k & 15]));
    }
    acc
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let op = args.get(1).map(String::as_str).unwrap_or("fkj");
    let n: usize = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(1000);
    // A third argument `portable`: the x86-64 baseline code path even where AVX2 is available.
    railmill_robot::simd::force_portable(args.get(3).is_some_and(|a| a == "portable"));
    let m = Robot7::preset("paper-7dof").expect("preset");
    let mut ws = RobotWorkspace::new(&m);
    let mut res = RedundancyResolver::new(&m, RedundancyParams::default()).expect("params");
    let bl = Baseline::new(&m, RedundancyParams::default());
    let mut bw = BaselineWs::<7>::new();
    let st = railmill_robot::timing::bench_states(&m);
    let twist = Vector6::new(0.01, 0.002, -0.003, 0.0, 0.01, 0.0);
    let t0 = railmill_robot::timing::thread_cpu_ns();
    let (m, ws, bw) = (&m, &mut ws, &mut bw);
    let acc = match op {
        "fk" => run(n, &st, |s| {
            forward_kinematics(m, ws, &s.0).translation.vector.x
        }),
        "fkj" => run(n, &st, |s| tool_jacobian(m, ws, &s.0)[(0, 3)]),
        "rnea" => run(n, &st, |s| rnea(m, ws, &s.0, &s.1, &s.2, None)[2]),
        "crba" => run(n, &st, |s| crba(m, ws, &s.0)[(1, 2)]),
        "fd" => run(n, &st, |s| {
            forward_dynamics(m, ws, &s.0, &s.1, &s.2, None)[3]
        }),
        "dls" => run(n, &st, |s| res.velocity(m, ws, &s.0, &twist)[4]),
        "dlsa" => run(n, &st, |s| res.acceleration(m, ws, &s.0, &s.1, &twist)[4]),
        "b_fk" => run(n, &st, |s| bl.fk(bw, &s.0).translation.vector.x),
        "b_fkj" => run(n, &st, |s| bl.jacobian(bw, &s.0)[(0, 3)]),
        "b_rnea" => run(n, &st, |s| bl.rnea(bw, &s.0, &s.1, &s.2)[2]),
        "b_crba" => run(n, &st, |s| bl.mass_matrix(bw, &s.0)[(1, 2)]),
        "b_fd" => run(n, &st, |s| bl.forward_dynamics(bw, &s.0, &s.1, &s.2)[3]),
        "b_dls" => run(n, &st, |s| bl.dls_velocity(bw, &s.0, &twist)[4]),
        _ => {
            eprintln!("unknown op {op}");
            std::process::exit(2);
        }
    };
    let dt = railmill_robot::timing::thread_cpu_ns() - t0;
    println!(
        "{op} {n} calls: {:.1} thread-CPU ns per call (acc {acc:.3})",
        dt as f64 / n as f64
    );
}
