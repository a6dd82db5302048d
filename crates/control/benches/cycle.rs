use criterion::{Criterion, criterion_group, criterion_main};
use railmill_control::ControllerKind;
use railmill_control::bench::BenchCycle;

fn cycle(c: &mut Criterion) {
    for kind in [
        ControllerKind::Fdafc,
        ControllerKind::Impedance,
        ControllerKind::Railmill,
    ] {
        let mut b = BenchCycle::new(kind).unwrap();
        c.bench_function(&format!("control_cycle_{kind}"), |bench| {
            bench.iter(|| std::hint::black_box(b.step()))
        });
    }
}

criterion_group!(benches, cycle);
criterion_main!(benches);
