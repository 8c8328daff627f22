//! Estimation speed targets (issue 3): EKF predict + update ≤ 1 µs, UKF ≤ 5 µs, the IMU fusion
//! pipeline per sample ≤ 1 µs. Run with
//! `cargo bench --bench estimation -- --warm-up-time 1 --measurement-time 2`.
// `criterion_group!` generates undocumented public functions.
#![allow(missing_docs)]

use criterion::{criterion_group, criterion_main, Criterion};
use dtras::estimation::covariance::{joseph_update_identity, KalmanConfig};
use dtras::estimation::ekf::ekf_predict;
use dtras::estimation::fusion::{FusionConfig, FusionMethod, ImuFusion};
use dtras::estimation::process::{ProcessInput, ProcessModel};
use dtras::estimation::state::{StateAndCovariance, StateMatrix, StateVector};
use dtras::estimation::ukf::{ukf_predict, UkfWeights};
use dtras::estimation::{self, EstimatorKind, Measurement};
use dtras::model::RigState;
use dtras::propulsion::MotorDuties;
use dtras::scenario::Scenario;
use dtras::sim::replay::context_from_scenario;
use dtras::sim::Simulation;
use std::hint::black_box;
use std::path::Path;

fn scenario() -> Scenario {
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/scenarios/estimators_sine.toml");
    let mut sc = Scenario::load(&p).expect("scenario");
    sc.file.duration_s = 2.0;
    sc
}

fn bench(c: &mut Criterion) {
    let sc = scenario();
    let ctx = context_from_scenario(&sc);
    let recs = Simulation::new(&sc).expect("sim").run_collect();
    let samples: Vec<_> = recs
        .iter()
        .filter(|r| r.imu_fresh)
        .map(|r| (r.imu, r.duties))
        .collect();
    let pm = ProcessModel::new(ctx.model.clone());
    let kc = KalmanConfig::default();
    let (q, r) = (kc.q_si(), kc.r_si().diagonal());
    let u = ProcessInput {
        u_theta_n: 0.05,
        u_psi_n: 0.01,
    };
    let prior = StateAndCovariance {
        x: StateVector::new(0.3, 0.2, 0.5, -0.1),
        p: StateMatrix::identity() * 1e-4,
    };
    let z = StateVector::new(0.301, 0.19, 0.502, -0.11);
    let dt = 1.0 / 110.0;

    c.bench_function("ekf_predict_update_maths", |b| {
        b.iter(|| {
            let p = ekf_predict(&pm, black_box(&prior), &u, dt, &q);
            black_box(joseph_update_identity(&p, black_box(&z), &r, 0.0))
        });
    });
    c.bench_function("ekf_predict_maths", |b| {
        b.iter(|| black_box(ekf_predict(&pm, black_box(&prior), &u, dt, &q)));
    });
    c.bench_function("joseph_update_identity_maths", |b| {
        b.iter(|| {
            black_box(joseph_update_identity(
                black_box(&prior),
                black_box(&z),
                &r,
                0.0,
            ))
        });
    });
    c.bench_function("jacobian_only", |b| {
        b.iter(|| black_box(pm.jacobian(black_box(&prior.x), &u, dt)));
    });
    let w: UkfWeights = UkfWeights::default();
    c.bench_function("ukf_predict_update_maths", |b| {
        b.iter(|| {
            let p = ukf_predict(&pm, &w, black_box(&prior), &u, dt, &q).expect("chol");
            black_box(joseph_update_identity(&p, black_box(&z), &r, 0.0))
        });
    });
    c.bench_function("fusion_pipeline_per_imu_sample", |b| {
        let mut f = ImuFusion::new(
            FusionConfig::default(),
            FusionMethod::Kalman,
            &ctx.imu.calibration,
            ctx.imu_rate_hz,
            &ctx.x0,
        )
        .expect("fusion");
        let mut k = 0;
        b.iter(|| {
            k = (k + 1) % samples.len();
            black_box(f.process(black_box(&samples[k].0)))
        });
    });
    // Whole estimator tick with a fresh IMU sample: fusion + predict + update + IIR.
    for kind in [EstimatorKind::Ekf, EstimatorKind::Ukf, EstimatorKind::Kf] {
        let mut section = sc.file.estimator.clone();
        section.kind = kind;
        let mut est = estimation::build(&section, &ctx).expect("estimator");
        est.reset(&RigState::from_array([0.5, 0.0, 0.0, 0.0]));
        let mut k = 0;
        c.bench_function(&format!("{}_step_with_fresh_imu", kind.as_str()), |b| {
            b.iter(|| {
                k = (k + 1) % samples.len();
                let (imu, duties) = samples[k];
                let m = Measurement {
                    imu: Some(imu),
                    ..Default::default()
                };
                black_box(est.step(0.005, black_box(&m), &duties))
            });
        });
    }
    let mut section = sc.file.estimator.clone();
    section.kind = EstimatorKind::Ekf;
    let mut est = estimation::build(&section, &ctx).expect("estimator");
    est.reset(&ctx.x0);
    c.bench_function("ekf_step_predict_only", |b| {
        b.iter(|| black_box(est.step(0.005, &Measurement::default(), &MotorDuties::zero())));
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
