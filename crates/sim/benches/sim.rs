//! Criterion benchmarks: the whole paper-sim pass with the 7-DOF dynamics in the loop, and
//! one control period of the plant alone.

use criterion::{Criterion, criterion_group, criterion_main};
use railmill_sim::plant::{Plant, PlantModel};
use railmill_sim::run::{RunOptions, build, plant_params, simulate};
use railmill_sim::{Scenario, SimSensor};
use std::sync::Arc;

fn paper_sim_pass(c: &mut Criterion) {
    let sc = Scenario::preset("paper-sim").unwrap();
    let mut g = c.benchmark_group("paper_sim");
    g.sample_size(10);
    g.bench_function("full_pass_fdafc", |b| {
        b.iter(|| {
            simulate(
                &sc,
                railmill_control::ControllerKind::Fdafc,
                &RunOptions::default(),
            )
            .unwrap()
        })
    });
    g.finish();
}

fn plant_advance(c: &mut Criterion) {
    let sc = Scenario::preset("paper-sim").unwrap();
    let (model, wp, q0) = build(&sc).unwrap();
    let sensor = SimSensor::new(
        sc.sensor.rate_hz,
        sc.sensor.bandwidth_hz,
        sc.sensor.noise_sd_n,
        sc.seed,
    );
    let model = Arc::new(PlantModel::new(model, plant_params(&sc), q0));
    let mut plant = Plant::new(model, wp, sensor);
    c.bench_function("plant_advance_1ms", |b| b.iter(|| plant.advance(1e-3)));
}

criterion_group!(benches, paper_sim_pass, plant_advance);
criterion_main!(benches);
