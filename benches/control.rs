//! Speed targets of issue 4 (docs/performance-control.md): one fuzzy inference for both
//! motors of an axis ≤ 2 µs; a 101×101 surface ≤ 20 ms; the full closed loop (plant 1 kHz
//! RK4, IMU 110 Hz, estimator, CFSF) ≥ 5000× real time on one core.
// `criterion_group!` generates undocumented public functions.
#![allow(missing_docs)]

use criterion::{criterion_group, criterion_main, Criterion};
use dtras::control::fuzzy::{self, RuleTable};
use dtras::scenario::Scenario;
use dtras::sim;
use std::hint::black_box;
use std::path::Path;

fn fuzzy_pair(c: &mut Criterion) {
    let t = RuleTable::thesis_pitch();
    let mut k = 0u32;
    c.bench_function("fuzzy_inference_both_motors", |b| {
        b.iter(|| {
            k = k.wrapping_add(1);
            let e = f64::from(k % 181) - 90.0 + 0.37;
            let d = f64::from((k * 7) % 181) - 90.0 + 0.11;
            black_box(fuzzy::infer_pair(&t, black_box(e), black_box(d)))
        });
    });
    c.bench_function("fuzzy_surface_101x101", |b| {
        b.iter(|| black_box(fuzzy::surface(&t, black_box(101))));
    });
}

fn closed_loop(c: &mut Criterion) {
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/scenarios/step_cfsf.toml");
    let sc = Scenario::load(&p).expect("step_cfsf.toml loads");
    // The scenario as shipped: its 6 s pre-roll (SPEC §11) and 10 s recorded, 16 s of
    // simulated time per iteration.
    c.bench_function("closed_loop_cfsf_10s", |b| {
        b.iter(|| black_box(sim::run_scenario(&sc).expect("runs").len()));
    });
    // The loop itself over the target's 10 s: no pre-roll (the run starts at rest), so
    // real-time factor = 10 s / time per iteration.
    let mut from_rest = sc.clone();
    from_rest.file.initial.settle_s = 0.0;
    c.bench_function("closed_loop_cfsf_10s_from_rest", |b| {
        b.iter(|| black_box(sim::run_scenario(&from_rest).expect("runs").len()));
    });
}

criterion_group!(benches, fuzzy_pair, closed_loop);
criterion_main!(benches);
