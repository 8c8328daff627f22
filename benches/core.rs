//! Core benchmarks (issue 2): open-loop plant + propulsion RK4 step at 1 kHz, and a whole
//! open-loop simulated second through the runner. Results: docs/performance.md.
// `criterion_group!` generates undocumented public functions.
#![allow(missing_docs)]

use criterion::{criterion_group, criterion_main, Criterion};
use dtras::model::dynamics::Torques;
use dtras::model::{Model, ParamSet, PlantState, RigState};
use dtras::propulsion::{MotorDuties, PerMotor};
use dtras::scenario::Scenario;
use dtras::sim::Simulation;
use std::hint::black_box;
use std::path::PathBuf;

fn assets() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("assets")
}

fn bench_rk4(c: &mut Criterion) {
    let p = ParamSet::load(&assets().join("params/default.toml")).expect("params");
    let m = Model::from_params(&p, false);
    let cmd = m.propulsion.command(&MotorDuties {
        down: 56.0,
        up: 52.0,
        left: 55.0,
        right: 53.0,
    });
    let mut s = PlantState {
        body: RigState {
            theta_rad: 0.2,
            theta_rate_rad_s: 0.1,
            psi_rad: 0.3,
            psi_rate_rad_s: 0.5,
        },
        motor_rad_s: PerMotor::splat(500.0),
    };
    let tq = Torques::default();
    c.bench_function("plant_rk4_step_1khz", |b| {
        b.iter(|| {
            s = m.rk4_step(black_box(&s), black_box(&cmd), &tq, 1e-3);
            black_box(&s);
        });
    });
}

fn bench_open_loop_second(c: &mut Criterion) {
    let sc = Scenario::load(&assets().join("scenarios/open_loop_level.toml")).expect("scenario");
    let mut sc1 = sc.clone();
    sc1.file.duration_s = 1.0;
    c.bench_function("open_loop_sim_1s_with_sensors", |b| {
        b.iter(|| {
            let mut sim = Simulation::new(&sc1).expect("sim");
            let mut n = 0usize;
            sim.run(|r| n += usize::from(r.imu_fresh));
            black_box(n)
        });
    });
}

criterion_group!(benches, bench_rk4, bench_open_loop_second);
criterion_main!(benches);
