//! Median cost of one process step (rigid tool on the nominal path of paper-experiment).
use criterion::{Criterion, criterion_group, criterion_main};
use railmill_process::{LawKind, MillingProcess};

fn bench(c: &mut Criterion) {
    for law in [LawKind::Mechanistic, LawKind::Empirical] {
        let m = MillingProcess::preset("paper-experiment")
            .unwrap()
            .with_law(law);
        for dt in [0.25e-3, 1.0e-3] {
            let mut st = m.new_state();
            let v = m.nominal_feed();
            let mut s = 0.1;
            c.bench_function(
                &format!("process_step_{law}_dt{}us", (dt * 1e6) as u32),
                |b| {
                    b.iter(|| {
                        s += v * dt;
                        if s > 0.9 {
                            s = 0.1;
                            st = m.new_state();
                        }
                        let tool = m.nominal_tool(s, v);
                        std::hint::black_box(m.step(&mut st, &tool, dt))
                    })
                },
            );
        }
        c.bench_function(&format!("task_sample_{law}"), |b| {
            let mut s = 0.0;
            b.iter(|| {
                s = (s + 1e-4) % 1.0;
                std::hint::black_box(m.task_sample(s))
            })
        });
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
