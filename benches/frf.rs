//! Frequency-response benchmarks (issue 14 item 8): the response of a 60 s chirp sampled at
//! 1 kHz (60 000 samples) — Welch H1 with coherence alone, and the whole measurement from the
//! run's records (H1, linearisation, model at every bin, margins, poles and zeros). The
//! simulation that makes the records is outside the timing. Results: docs/performance.md.
// `criterion_group!` generates undocumented public functions.
#![allow(missing_docs)]

use criterion::{criterion_group, criterion_main, Criterion};
use dtras::experiments::frf::{self, DEFAULT_OVERLAP};
use dtras::scenario::Scenario;
use dtras::sim::Simulation;
use dtras::spectrum::{self, WelchOptions};
use std::hint::black_box;
use std::path::PathBuf;

fn scenario_1khz() -> Scenario {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("assets/scenarios/frf_pitch.toml");
    let mut sc = Scenario::load(&path).expect("frf_pitch.toml");
    sc.file.rates.control_hz = 1000.0;
    let chirp = sc.file.chirp.clone().expect("chirp");
    frf::with_chirp(&sc, chirp).expect("valid at 1 kHz")
}

fn bench_frf(c: &mut Criterion) {
    let sc = scenario_1khz();
    let chirp = sc.file.chirp.clone().expect("chirp");
    let records = Simulation::new(&sc).expect("sim").run_collect();
    let (x, y): (Vec<f64>, Vec<f64>) = records
        .iter()
        .filter(|r| chirp.active(r.t_s))
        .map(|r| (chirp.eval(r.t_s).0, r.truth.theta_rad))
        .unzip();
    assert_eq!(x.len(), 60_000);
    let welch = WelchOptions {
        segment_len: frf::default_segment_len(x.len()),
        overlap: DEFAULT_OVERLAP,
        ..WelchOptions::default()
    };
    c.bench_function("frf_h1_coherence_60s_chirp_1khz", |b| {
        b.iter(|| black_box(spectrum::h1(black_box(&x), black_box(&y), 1000.0, &welch)));
    });
    c.bench_function("frf_measure_60s_chirp_1khz_with_model", |b| {
        b.iter(|| {
            black_box(
                frf::measure(&sc, &chirp, black_box(&records), None, DEFAULT_OVERLAP)
                    .expect("measure"),
            )
        });
    });
}

criterion_group!(benches, bench_frf);
criterion_main!(benches);
