//! Runs the benchmark cycle (`railmill bench control`'s fixture) for a given number of cycles,
//! optionally with the deadband compensation switched off, for a load-independent
//! instruction count under callgrind (the machine's wall-clock figures move 3-4x with load):
//! `valgrind --tool=callgrind target/release/examples/cycle_count fdafc on 20000`, and the same
//! with 0 cycles; the difference over the cycles is the per-cycle count.
use railmill_control::bench::BenchCycle;
use railmill_control::{ControlParams, ControllerKind};

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let usage = "usage: cycle_count CONTROLLER on|off CYCLES";
    let (Some(kind), Some(sw), Some(n)) = (args.get(1), args.get(2), args.get(3)) else {
        eprintln!("{usage}");
        std::process::exit(2);
    };
    let kind: ControllerKind = match kind.parse() {
        Ok(k) => k,
        Err(e) => {
            eprintln!("{e}\n{usage}");
            std::process::exit(2);
        }
    };
    let Ok(n) = n.parse::<u64>() else {
        eprintln!("CYCLES must be a whole number\n{usage}");
        std::process::exit(2);
    };
    let mut b = BenchCycle::new(kind).expect("benchmark cycle");
    let mut p = ControlParams::default();
    match sw.as_str() {
        "on" => {}
        "off" => {
            p.conditioning.deadband_compensation = false;
        }
        _ => {
            eprintln!("{usage}");
            std::process::exit(2);
        }
    }
    p.slew.time_constant_s = 0.0;
    b.cycle.set_params(&p).expect("valid parameters");
    // Past the (instant) parameter change and the tare, the same warm-up for every variant.
    let mut x = 0.0;
    for _ in 0..2000 {
        x += b.step();
    }
    for _ in 0..n {
        x += std::hint::black_box(b.step());
    }
    println!("{x}");
}
