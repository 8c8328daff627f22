//! Estimation capability tests (issue 3): the estimators on simulated runs of the scenarios in
//! `assets/scenarios/`, KF = EKF on a linear plant, covariance hygiene with a NaN mid-run, and
//! replay of a `dtras sim` log.

use dtras::estimation::covariance::is_positive_definite;
use dtras::estimation::process::{ProcessInput, ProcessModel};
use dtras::estimation::state::StateVector;
use dtras::estimation::{
    self, snr_db, AccelFilter, AccelFilterConfig, Estimator, EstimatorContext, EstimatorKind,
    KalmanEstimator, Measurement,
};
use dtras::propulsion::MotorDuties;
use dtras::scenario::Scenario;
use dtras::sim::replay::{context_from_scenario, parse_log, replay};
use dtras::sim::{LoopRecord, Simulation, TelemetryWriter};
use std::path::{Path, PathBuf};

/// Counts heap allocations per thread, so a test can prove `step` allocates nothing.
struct CountingAlloc;

thread_local! {
    static ALLOCATIONS: std::cell::Cell<u64> = const { std::cell::Cell::new(0) };
}

// SAFETY: forwards every call to the system allocator unchanged; only counts.
unsafe impl std::alloc::GlobalAlloc for CountingAlloc {
    unsafe fn alloc(&self, layout: std::alloc::Layout) -> *mut u8 {
        let _ = ALLOCATIONS.try_with(|c| c.set(c.get() + 1));
        // SAFETY: same contract as the caller's.
        unsafe { std::alloc::System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: std::alloc::Layout) {
        // SAFETY: same contract as the caller's.
        unsafe { std::alloc::System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: std::alloc::Layout, new: usize) -> *mut u8 {
        let _ = ALLOCATIONS.try_with(|c| c.set(c.get() + 1));
        // SAFETY: same contract as the caller's.
        unsafe { std::alloc::System.realloc(ptr, layout, new) }
    }
}

#[global_allocator]
static GLOBAL: CountingAlloc = CountingAlloc;

fn allocations() -> u64 {
    ALLOCATIONS.with(std::cell::Cell::get)
}

fn scenario_path(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("assets/scenarios")
        .join(name)
}

fn load(name: &str) -> Scenario {
    Scenario::load(&scenario_path(name)).expect("scenario loads")
}

fn run(sc: &Scenario) -> Vec<LoopRecord> {
    Simulation::new(sc).expect("builds").run_collect()
}

fn rms(v: impl Iterator<Item = f64>) -> f64 {
    let (s, n) = v.fold((0.0, 0usize), |(s, n), x| (s + x * x, n + 1));
    (s / n.max(1) as f64).sqrt()
}

/// Feed recorded ticks to an estimator as the loop does (duties of the previous tick).
fn feed(
    recs: &[LoopRecord],
    est: &mut dyn Estimator,
    dt: f64,
    mut each: impl FnMut(
        usize,
        &mut dyn Estimator,
        Option<dtras::sensors::ImuSample>,
    ) -> Option<dtras::sensors::ImuSample>,
) -> Vec<estimation::Estimate> {
    let mut duties = MotorDuties::zero();
    let mut out = Vec::with_capacity(recs.len());
    for (k, r) in recs.iter().enumerate() {
        let imu = r.imu_fresh.then_some(r.imu);
        let imu = each(k, est, imu);
        let m = Measurement {
            t_s: r.t_s,
            imu,
            encoders: Some(r.encoders),
            truth: None,
        };
        out.push(est.step(dt, &m, &duties));
        duties = r.duties;
    }
    out
}

#[test]
fn every_estimator_kind_builds_from_a_scenario_and_runs() {
    let mut sc = load("estimators_sine.toml");
    sc.file.duration_s = 2.0;
    for thesis_exact in [false, true] {
        sc.file.thesis_exact = thesis_exact;
        for kind in ["truth", "complementary", "kf", "ekf", "ukf"] {
            sc.file.estimator.kind = kind.parse::<EstimatorKind>().expect("kind");
            let recs = run(&sc);
            let last = recs.last().expect("records");
            assert!(last.estimate.state.is_finite(), "{kind}");
            let e = dtras::metrics::estimator_rms_error(&recs);
            assert!(
                e[0] < 2.0,
                "{kind} (thesis_exact {thesis_exact}): θ RMS {}°",
                e[0]
            );
        }
    }
}

#[test]
fn ekf_jacobian_equals_central_differences_through_the_public_api() {
    let sc = load("estimators_sine.toml");
    let ctx = context_from_scenario(&sc);
    let pm = ProcessModel::new(ctx.model.clone());
    for k in 0..50 {
        let f = f64::from(k);
        let x = StateVector::new(
            (0.37 * f).sin() * 1.3,
            (0.91 * f).cos() * 2.0,
            (0.13 * f).sin() * 3.0,
            (0.53 * f).cos() * 2.5,
        );
        let u = ProcessInput {
            u_theta_n: (0.7 * f).sin() * 0.5,
            u_psi_n: (0.3 * f).cos() * 0.5,
        };
        let a = pm.jacobian(&x, &u, 0.005);
        let n = pm.jacobian_fd(&x, &u, 0.005, 1e-5);
        for i in 0..4 {
            for j in 0..4 {
                let scale = a[(i, j)].abs().max(n[(i, j)].abs()).max(1e-3);
                assert!((a[(i, j)] - n[(i, j)]).abs() <= 1e-6 * scale, "({i},{j})");
            }
        }
    }
}

#[test]
fn rig_still_with_motors_idle_gives_ekf_angle_rms_error_at_most_half_a_degree() {
    let sc = load("rig_still.toml");
    assert_eq!(sc.file.estimator.kind, EstimatorKind::Ekf);
    let recs = run(&sc);
    let e = dtras::metrics::estimator_rms_error(&recs);
    assert!(e[0] <= 0.5 && e[2] <= 0.5, "RMS θ {}°, ψ {}°", e[0], e[2]);
    // The rig really is still: the truth hardly moves.
    let span = recs
        .iter()
        .map(|r| r.truth.theta_rad.to_degrees())
        .fold((f64::MAX, f64::MIN), |(a, b), v| (a.min(v), b.max(v)));
    assert!(span.1 - span.0 < 0.5, "{span:?}");
}

#[test]
fn on_the_sine_scenario_the_ekf_angle_error_is_below_the_raw_fused_measurement_error() {
    let sc = load("estimators_sine.toml");
    let recs = run(&sc);
    // Compare on the ticks with a fused measurement, after the start-up second.
    let fresh: Vec<&LoopRecord> = recs
        .iter()
        .filter(|r| r.t_s > 1.0 && r.estimate.fused_measurement.is_some())
        .collect();
    assert!(fresh.len() > 2500);
    let z_err = |i: usize| {
        rms(fresh
            .iter()
            .map(|r| r.estimate.fused_measurement.expect("fresh")[i] - r.truth.to_array()[i]))
        .to_degrees()
    };
    let ekf_err = |i: usize| {
        rms(fresh
            .iter()
            .map(|r| r.estimate.state.to_array()[i] - r.truth.to_array()[i]))
        .to_degrees()
    };
    let (z_th, e_th, z_ps, e_ps) = (z_err(0), ekf_err(0), z_err(2), ekf_err(2));
    eprintln!("θ RMS: fused {z_th:.4}° EKF {e_th:.4}°; ψ RMS: fused {z_ps:.4}° EKF {e_ps:.4}°");
    assert!(e_th < z_th, "θ: EKF {e_th}° vs fused {z_th}°");
    // Yaw has only the magnetometer as absolute reference; its slow heading error passes
    // through any filter, so the EKF may only remove the fast part: no worse than fused.
    assert!(e_ps <= 1.02 * z_ps, "ψ: EKF {e_ps}° vs fused {z_ps}°");
    // The motion is real: several tens of degrees of pitch.
    let amp = recs
        .iter()
        .map(|r| r.truth.theta_rad.to_degrees())
        .fold(f64::MIN, f64::max)
        - recs
            .iter()
            .map(|r| r.truth.theta_rad.to_degrees())
            .fold(f64::MAX, f64::min);
    assert!(amp > 10.0, "pitch span {amp}°");
}

#[test]
fn iir_acceleration_has_a_higher_snr_than_raw_differentiation_on_the_sine_scenario() {
    let mut sc = load("estimators_sine.toml");
    let recs = run(&sc);
    let skip = 400; // 2 s start-up
    let dt = 1.0 / sc.file.rates.control_hz;
    let truth: Vec<f64> = recs[skip..]
        .iter()
        .map(|r| r.truth_accel_rad_s2[0])
        .collect();
    let ekf_iir: Vec<f64> = recs[skip..]
        .iter()
        .map(|r| r.estimate.accel_rad_s2[0])
        .collect();
    // Thesis Fig. 3.23: the measured (gyro, fused) rate differentiated sample to sample
    // (eq. 3.84), and the same signal through the IIR low-pass.
    let mut f = AccelFilter::new(&AccelFilterConfig::default(), [0.0; 2]);
    let imu_dt = 1.0 / sc.file.rates.imu_hz;
    let (mut t_gyro, mut raw_gyro, mut iir_gyro) = (Vec::new(), Vec::new(), Vec::new());
    for r in &recs {
        if let Some(z) = r.estimate.fused_measurement {
            let y = f.update([z[1], z[3]], imu_dt);
            if r.t_s > 2.0 {
                t_gyro.push(r.truth_accel_rad_s2[0]);
                raw_gyro.push(f.raw()[0]);
                iir_gyro.push(y[0]);
            }
        }
    }
    let snr_raw_gyro = snr_db(&t_gyro, &raw_gyro).expect("finite");
    let snr_iir_gyro = snr_db(&t_gyro, &iir_gyro).expect("finite");
    let snr_ekf_iir = snr_db(&truth, &ekf_iir).expect("finite");
    // The complementary estimator: its (gyro) rate differentiated tick to tick vs its output.
    sc.file.estimator.kind = EstimatorKind::Complementary;
    let comp = run(&sc);
    let t_c: Vec<f64> = comp[skip..]
        .iter()
        .map(|r| r.truth_accel_rad_s2[0])
        .collect();
    let raw_c: Vec<f64> = comp[skip..]
        .iter()
        .zip(&comp[skip - 1..])
        .map(|(r, p)| (r.estimate.state.theta_rate_rad_s - p.estimate.state.theta_rate_rad_s) / dt)
        .collect();
    let iir_c: Vec<f64> = comp[skip..]
        .iter()
        .map(|r| r.estimate.accel_rad_s2[0])
        .collect();
    let snr_raw_c = snr_db(&t_c, &raw_c).expect("finite");
    let snr_iir_c = snr_db(&t_c, &iir_c).expect("finite");
    eprintln!(
        "pitch SNR (eq. 3.85): gyro rate raw diff {snr_raw_gyro:.2} dB, IIR {snr_iir_gyro:.2} dB; \
         complementary raw diff {snr_raw_c:.2} dB, IIR {snr_iir_c:.2} dB; EKF + IIR {snr_ekf_iir:.2} dB"
    );
    assert!(
        snr_iir_gyro > snr_raw_gyro + 6.0,
        "{snr_iir_gyro} vs {snr_raw_gyro}"
    );
    assert!(snr_iir_c > snr_raw_c + 6.0, "{snr_iir_c} vs {snr_raw_c}");
    assert!(
        snr_ekf_iir > snr_raw_gyro,
        "{snr_ekf_iir} vs {snr_raw_gyro}"
    );
}

#[test]
fn covariance_stays_positive_definite_for_60_s_with_vibration_and_a_nan_mid_run() {
    let mut sc = load("estimators_sine.toml");
    sc.file.duration_s = 60.0;
    let recs = run(&sc);
    let ctx = context_from_scenario(&sc);
    let dt = 1.0 / sc.file.rates.control_hz;
    let nan_tick = recs
        .iter()
        .position(|r| r.t_s >= 30.0 && r.imu_fresh)
        .expect("a fresh tick mid-run");
    for kind in [EstimatorKind::Kf, EstimatorKind::Ekf, EstimatorKind::Ukf] {
        let mut section = sc.file.estimator.clone();
        section.kind = kind;
        let mut est = KalmanEstimator::new(&section, &ctx).expect("builds");
        let mut accepted_after = 0;
        let mut tail_err = Vec::new();
        let mut pre_err = Vec::new();
        let mut before_nan = None;
        let mut duties = MotorDuties::zero();
        for (k, r) in recs.iter().enumerate() {
            let mut imu = r.imu_fresh.then_some(r.imu);
            if k == nan_tick {
                let mut s = r.imu;
                s.accel_mps2[1] = f64::NAN;
                imu = Some(s);
                before_nan = Some(est.state_and_covariance());
            }
            let m = Measurement {
                t_s: r.t_s,
                imu,
                encoders: Some(r.encoders),
                truth: None,
            };
            let e = est.step(dt, &m, &duties);
            duties = r.duties;
            let sc_now = est.state_and_covariance();
            assert!(
                e.state.is_finite() && sc_now.is_finite(),
                "{kind:?} tick {k}"
            );
            if r.t_s > 50.0 {
                tail_err.push(e.state.theta_rad - r.truth.theta_rad);
            } else if (20.0..30.0).contains(&r.t_s) {
                pre_err.push(e.state.theta_rad - r.truth.theta_rad);
            }
            assert!(
                is_positive_definite(&sc_now.p),
                "{kind:?} tick {k}: P not SPD"
            );
            if k == nan_tick {
                assert_eq!(e.rejected_count, 1, "{kind:?}");
                let rep = est.last_report();
                assert!(rep.refused && rep.update.is_none());
                // Only the prediction moved the state: no update used the NaN.
                let prior = before_nan.expect("saved");
                assert!((sc_now.x - prior.x).amax() < 0.05);
            }
            if k > nan_tick && imu.is_some() && est.last_report().update.is_some_and(|u| u.accepted)
            {
                accepted_after += 1;
            }
        }
        assert!(
            accepted_after > 3000,
            "{kind:?}: {accepted_after} updates after the NaN"
        );
        // Later updates still track: the last 10 s are as good as the 10 s before the NaN,
        // and good in absolute terms (the linear KF, linearised once at level, carries the
        // model's nonlinearity over a ±30° sine: a looser bound).
        let tail = rms(tail_err.iter().copied()).to_degrees();
        let pre = rms(pre_err.iter().copied()).to_degrees();
        assert!(
            tail <= 1.2 * pre + 0.05,
            "{kind:?}: θ RMS {tail}° over the last 10 s, {pre}° before the NaN"
        );
        let bound = if kind == EstimatorKind::Kf { 2.5 } else { 0.5 };
        assert!(tail < bound, "{kind:?}: θ RMS {tail}° over the last 10 s");
    }
}

#[test]
fn a_nan_measurement_leaves_the_ekf_state_exactly_where_prediction_puts_it() {
    let sc = load("rig_still.toml");
    let ctx = context_from_scenario(&sc);
    let mut a = KalmanEstimator::new(&sc.file.estimator, &ctx).expect("builds");
    let mut b = a.clone();
    let d = MotorDuties::zero();
    let bad = dtras::sensors::ImuSample {
        gyro_dps: [f64::NAN, 0.0, 0.0],
        ..Default::default()
    };
    let ea = a.step(
        0.005,
        &Measurement {
            imu: Some(bad),
            ..Default::default()
        },
        &d,
    );
    let eb = b.step(0.005, &Measurement::default(), &d);
    assert_eq!(ea.state, eb.state);
    assert_eq!(ea.std_dev, eb.std_dev);
    assert_eq!((ea.rejected_count, eb.rejected_count), (1, 0));
    // An out-of-range (but finite) sample is refused too.
    let big = dtras::sensors::ImuSample {
        gyro_dps: [5000.0, 0.0, 0.0],
        accel_mps2: [0.0, 0.0, 9.81],
        mag_ut: [20.0, 0.0, -30.0],
    };
    let e = a.step(
        0.005,
        &Measurement {
            imu: Some(big),
            ..Default::default()
        },
        &d,
    );
    assert_eq!(e.rejected_count, 2);
}

#[test]
fn linear_kf_and_ekf_give_the_same_estimates_on_a_linear_system() {
    let mut sc = load("ekf_vs_encoder.toml");
    sc.file.duration_s = 10.0;
    let recs = run(&sc);
    let mut ctx: EstimatorContext = context_from_scenario(&sc);
    // Make the model linear: no gravity moment (cos θ, sin θ terms), K1 = K2 (J_ψ constant, no
    // Coriolis or centrifugal terms); the yaw input is zero (yaw motors off in this scenario),
    // so l_t cos θ U_ψ vanishes.
    ctx.model.grav_cos_nm = 0.0;
    ctx.model.grav_sin_nm = 0.0;
    ctx.model.k2 = ctx.model.k1;
    ctx.model.yaw_reaction = 0.0;
    ctx.model.theta_max = 10.0; // no stop inside the run
    assert!(recs
        .iter()
        .all(|r| r.duties.left == 0.0 && r.duties.right == 0.0));
    let mut section = sc.file.estimator.clone();
    section.kf.equilibrium_theta_deg = 10.0; // any point: the model is linear
    section.kind = EstimatorKind::Kf;
    let mut kf = estimation::build(&section, &ctx).expect("kf");
    section.kind = EstimatorKind::Ekf;
    let mut ekf = estimation::build(&section, &ctx).expect("ekf");
    kf.reset(&ctx.x0);
    ekf.reset(&ctx.x0);
    let dt = 1.0 / sc.file.rates.control_hz;
    let a = feed(&recs, kf.as_mut(), dt, |_, _, i| i);
    let b = feed(&recs, ekf.as_mut(), dt, |_, _, i| i);
    let mut worst: f64 = 0.0;
    for (x, y) in a.iter().zip(&b) {
        for i in 0..4 {
            worst = worst.max((x.state.to_array()[i] - y.state.to_array()[i]).abs());
            worst = worst.max((x.std_dev[i] - y.std_dev[i]).abs());
        }
    }
    assert!(worst < 1e-9, "largest KF − EKF difference {worst}");
    // And on the real (nonlinear) model they differ.
    let ctx = context_from_scenario(&sc);
    section.kind = EstimatorKind::Kf;
    let mut kf = estimation::build(&section, &ctx).expect("kf");
    section.kind = EstimatorKind::Ekf;
    let mut ekf = estimation::build(&section, &ctx).expect("ekf");
    kf.reset(&ctx.x0);
    ekf.reset(&ctx.x0);
    let a = feed(&recs, kf.as_mut(), dt, |_, _, i| i);
    let b = feed(&recs, ekf.as_mut(), dt, |_, _, i| i);
    let diff = a
        .iter()
        .zip(&b)
        .map(|(x, y)| (x.state.theta_rad - y.state.theta_rad).abs())
        .fold(0.0, f64::max);
    assert!(diff > 1e-4, "{diff}");
}

#[test]
fn set_config_changes_r_without_resetting_and_reset_is_separate() {
    let sc = load("estimators_sine.toml");
    let recs = run(&{
        let mut s = sc.clone();
        s.file.duration_s = 4.0;
        s
    });
    let ctx = context_from_scenario(&sc);
    let dt = 1.0 / sc.file.rates.control_hz;
    let mut est = estimation::build(&sc.file.estimator, &ctx).expect("ekf");
    est.reset(&ctx.x0);
    let half = recs.len() / 2;
    let first = feed(&recs[..half], est.as_mut(), dt, |_, _, i| i);
    let mut cfg = sc.file.estimator.clone();
    cfg.ekf.r_diag_deg2 = [1e6; 4];
    est.set_config(&cfg).expect("valid");
    // The next step starts from the same state: predicting only, as the huge R makes it.
    let e = est.step(dt, &Measurement::default(), &recs[half - 1].duties);
    let last = first.last().expect("estimates");
    assert!((e.state.theta_rad - last.state.theta_rad).abs() < 0.01);
    assert!(e.rejected_count == last.rejected_count);
    // Invalid settings are refused and change nothing; another kind is refused.
    cfg.ekf.q_diag_deg2[0] = f64::NAN;
    assert!(est.set_config(&cfg).is_err());
    cfg.kind = EstimatorKind::Ukf;
    assert!(est.set_config(&sc.file.estimator.clone()).is_ok());
    assert!(est.set_config(&cfg).is_err());
    // Reset goes back to x0.
    est.reset(&ctx.x0);
    let e = est.step(0.0, &Measurement::default(), &MotorDuties::zero());
    assert_eq!(e.state, ctx.x0);
}

#[test]
fn replay_of_a_sim_log_reproduces_the_in_loop_estimates() {
    let mut sc = load("estimators_sine.toml");
    sc.file.duration_s = 10.0;
    for kind in [
        EstimatorKind::Ekf,
        EstimatorKind::Ukf,
        EstimatorKind::Complementary,
    ] {
        sc.file.estimator.kind = kind;
        let recs = run(&sc);
        let mut buf = Vec::new();
        let mut w = TelemetryWriter::new(&mut buf).expect("header");
        for r in &recs {
            w.write(r).expect("row");
        }
        w.into_inner().expect("flush");
        let text = String::from_utf8(buf).expect("utf8");
        let log = parse_log(&text, Path::new("memory.csv")).expect("parses");
        assert_eq!(log.rows.len(), recs.len());
        let ctx = context_from_scenario(&sc);
        let mut est = estimation::build(&sc.file.estimator, &ctx).expect("builds");
        est.reset(&ctx.x0);
        let out = replay(
            &log,
            est.as_mut(),
            Some(1.0 / sc.file.rates.control_hz),
            &ctx.encoders,
        );
        let mut worst: f64 = 0.0;
        for (r, e) in recs.iter().zip(&out.estimates) {
            for (a, b) in r.estimate.state.to_array().iter().zip(e.state.to_array()) {
                worst = worst.max((a - b).abs());
            }
        }
        assert!(worst < 1e-9, "{kind:?}: replay differs by {worst}");
        let rms = out.rms_vs_truth.expect("sim logs have the truth");
        let inloop = dtras::metrics::estimator_rms_error(&recs);
        for i in 0..4 {
            assert!((rms[i] - inloop[i]).abs() < 1e-6);
        }
    }
}

/// SPEC §11: the thesis's EKF knows the duties but not the hand on the beam, and drifts from
/// the encoder while the beam is held; with a disturbance state per axis (6 states) the EKF
/// and the UKF stay within 1° of the encoder until the release, and after it.
#[test]
fn while_the_beam_is_held_the_six_state_ekf_and_ukf_stay_within_a_degree_of_the_encoder() {
    let base = load("hold_release.toml");
    assert!(
        base.file.estimator.ekf.disturbance_states,
        "hold_release.toml uses the 6-state filter"
    );
    let release_s = 3.0;
    let worst = |sc: &Scenario| {
        let enc = &sc.file.sensors.encoders;
        let (mut held, mut after) = (0.0f64, 0.0f64);
        for r in run(sc) {
            let (theta_enc, _) = enc.angles_rad(&r.encoders);
            let err = (r.estimate.state.theta_rad - theta_enc).to_degrees().abs();
            if r.t_s < release_s {
                held = held.max(err);
            } else {
                after = after.max(err);
            }
        }
        (held, after)
    };
    for kind in [EstimatorKind::Ekf, EstimatorKind::Ukf] {
        let mut sc = base.clone();
        sc.file.estimator.kind = kind;
        sc.file.estimator.ukf = sc.file.estimator.ekf.clone();
        let (held, after) = worst(&sc);
        assert!(
            held < 1.0,
            "{kind:?}: {held:.2}° from the encoder while held"
        );
        assert!(
            after < 2.0,
            "{kind:?}: {after:.2}° from the encoder after release"
        );
        // The 4-state filter on the same run drifts (what the disturbance states are for).
        sc.file.estimator.ekf.disturbance_states = false;
        sc.file.estimator.ukf.disturbance_states = false;
        let (held4, _) = worst(&sc);
        assert!(
            held4 > 5.0,
            "{kind:?} without disturbance states: {held4:.2}°"
        );
    }
}

#[test]
fn no_estimator_allocates_inside_step() {
    // The counter sees allocations at all.
    let a = allocations();
    std::hint::black_box(vec![1u8; 8]);
    assert!(allocations() > a);
    let mut sc = load("estimators_sine.toml");
    sc.file.duration_s = 3.0;
    let recs = run(&sc);
    let ctx = context_from_scenario(&sc);
    let dt = 1.0 / sc.file.rates.control_hz;
    for kind in [
        EstimatorKind::Truth,
        EstimatorKind::Complementary,
        EstimatorKind::Kf,
        EstimatorKind::Ekf,
        EstimatorKind::Ukf,
    ] {
        let mut section = sc.file.estimator.clone();
        section.kind = kind;
        let mut est = estimation::build(&section, &ctx).expect("builds");
        est.reset(&ctx.x0);
        let meas: Vec<Measurement> = recs
            .iter()
            .map(|r| Measurement {
                t_s: r.t_s,
                imu: r.imu_fresh.then_some(r.imu),
                encoders: Some(r.encoders),
                truth: Some(r.truth),
            })
            .collect();
        let before = allocations();
        let mut duties = MotorDuties::zero();
        for (m, r) in meas.iter().zip(&recs) {
            let e = est.step(dt, m, &duties);
            std::hint::black_box(e);
            duties = r.duties;
        }
        assert_eq!(allocations() - before, 0, "{kind:?} allocated inside step");
    }
    // The 6-state variants too.
    for kind in [EstimatorKind::Kf, EstimatorKind::Ekf, EstimatorKind::Ukf] {
        let mut section = sc.file.estimator.clone();
        section.kind = kind;
        section.kf.disturbance_states = true;
        section.ekf.disturbance_states = true;
        section.ukf.disturbance_states = true;
        let mut est = estimation::build(&section, &ctx).expect("builds");
        est.reset(&ctx.x0);
        let before = allocations();
        let mut duties = MotorDuties::zero();
        for r in &recs {
            let m = Measurement {
                t_s: r.t_s,
                imu: r.imu_fresh.then_some(r.imu),
                encoders: Some(r.encoders),
                truth: None,
            };
            std::hint::black_box(est.step(dt, &m, &duties));
            duties = r.duties;
        }
        assert_eq!(allocations() - before, 0, "6-state {kind:?} allocated");
    }
}

#[test]
fn an_invalid_estimator_setting_in_a_scenario_names_file_line_and_field() {
    let text = std::fs::read_to_string(scenario_path("estimators_sine.toml")).expect("read");
    let bad = text.replace(
        "r_diag_deg2 = [0.02, 0.5, 0.03, 0.6]",
        "r_diag_deg2 = [0.02, -0.5, 0.03, 0.6]",
    );
    assert_ne!(bad, text);
    let line = bad
        .lines()
        .position(|l| l.contains("-0.5"))
        .expect("edited line")
        + 1;
    let err = Scenario::from_toml_str(&bad, &scenario_path("estimators_sine.toml"))
        .expect_err("refused")
        .to_string();
    assert!(
        err.contains(&format!("estimators_sine.toml:{line}:"))
            && err.contains("estimator.ekf.r_diag_deg2[1]"),
        "{err}"
    );
    let unknown = text.replace("[estimator.ekf]", "[estimator.ekf]\nq_diag = 1");
    assert!(Scenario::from_toml_str(&unknown, &scenario_path("x.toml")).is_err());
}

#[test]
fn dtras_replay_cli_reruns_an_estimator_on_a_sim_log_and_writes_estimates() {
    let dir = tempfile::tempdir().expect("tempdir");
    let log = dir.path().join("run.csv");
    let est = dir.path().join("est.csv");
    let text = std::fs::read_to_string(scenario_path("estimators_sine.toml")).expect("read");
    let short = dir.path().join("short.toml");
    // A 3 s copy of the scenario with absolute paths to its parameter and duty files.
    let body = text
        .replace("duration_s = 30.0", "duration_s = 3.0")
        .replace(
            "../params/",
            &format!("{}/", scenario_path("../params").display()),
        )
        .replace(
            "csv = \"estimators_sine_duties.csv\"",
            &format!(
                "csv = \"{}\"",
                scenario_path("estimators_sine_duties.csv").display()
            ),
        );
    std::fs::write(&short, body).expect("write scenario");
    let bin = env!("CARGO_BIN_EXE_dtras");
    let ok = std::process::Command::new(bin)
        .args([
            "sim",
            short.to_str().expect("utf8"),
            "--out",
            log.to_str().expect("utf8"),
        ])
        .status()
        .expect("runs");
    assert!(ok.success());
    let out = std::process::Command::new(bin)
        .args([
            "replay",
            log.to_str().expect("utf8"),
            "--estimator",
            "ukf",
            "--scenario",
            short.to_str().expect("utf8"),
            "--r",
            "0.02,0.1,0.03,0.1",
            "--out",
            est.to_str().expect("utf8"),
        ])
        .output()
        .expect("runs");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let json: serde_json::Value = serde_json::from_slice(&out.stdout).expect("json");
    assert_eq!(json["estimator"], "ukf");
    assert!(json["rms_vs_truth"]["theta_deg"].as_f64().expect("number") < 1.0);
    let csv = std::fs::read_to_string(&est).expect("estimates");
    assert!(csv.starts_with("t_s,est_theta_deg"));
    assert_eq!(csv.lines().count(), 602);
    // Bad input: unknown estimator, malformed --q, a NaN in the log.
    let bad = std::process::Command::new(bin)
        .args([
            "replay",
            log.to_str().expect("utf8"),
            "--estimator",
            "magic",
        ])
        .output()
        .expect("runs");
    assert!(!bad.status.success());
    let bad = std::process::Command::new(bin)
        .args([
            "replay",
            log.to_str().expect("utf8"),
            "--estimator",
            "ekf",
            "--q",
            "1,2,3",
        ])
        .output()
        .expect("runs");
    assert!(!bad.status.success());
    let text = std::fs::read_to_string(&log).expect("log");
    let mut lines: Vec<String> = text.lines().map(String::from).collect();
    let mut cells: Vec<String> = lines[5].split(',').map(String::from).collect();
    cells[12] = "NaN".into();
    lines[5] = cells.join(",");
    let nan_log = dir.path().join("nan.csv");
    std::fs::write(&nan_log, lines.join("\n")).expect("write");
    let bad = std::process::Command::new(bin)
        .args([
            "replay",
            nan_log.to_str().expect("utf8"),
            "--estimator",
            "ekf",
        ])
        .output()
        .expect("runs");
    let err = String::from_utf8_lossy(&bad.stderr);
    assert!(!bad.status.success());
    assert!(err.contains("nan.csv:6: column `gyro_x_dps`"), "{err}");
}

/// Known answer: each estimator's state every 0.5 s on the first 10 s of `estimators_sine`,
/// kept in `tests/data/golden/estimators_sine_10s.csv` (made by this test with
/// `UPDATE_GOLDEN=1 cargo test --test estimation golden`), so any change in estimator output
/// shows up in review. Tolerance 1e-9 (rad, rad/s).
#[test]
fn golden_estimates_on_the_sine_scenario_are_unchanged() {
    let mut sc = load("estimators_sine.toml");
    sc.file.duration_s = 10.0;
    let recs = run(&sc);
    let ctx = context_from_scenario(&sc);
    let dt = 1.0 / sc.file.rates.control_hz;
    let mut text =
        String::from("estimator,t_s,theta_rad,theta_rate_rad_s,psi_rad,psi_rate_rad_s\n");
    for kind in [
        EstimatorKind::Complementary,
        EstimatorKind::Kf,
        EstimatorKind::Ekf,
        EstimatorKind::Ukf,
    ] {
        let mut section = sc.file.estimator.clone();
        section.kind = kind;
        let mut est = estimation::build(&section, &ctx).expect("builds");
        est.reset(&ctx.x0);
        let out = feed(&recs, est.as_mut(), dt, |_, _, i| i);
        for (r, e) in recs.iter().zip(&out).step_by(100) {
            let x = e.state.to_array();
            text.push_str(&format!(
                "{},{},{},{},{},{}\n",
                kind.as_str(),
                r.t_s,
                x[0],
                x[1],
                x[2],
                x[3]
            ));
        }
    }
    let path =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/golden/estimators_sine_10s.csv");
    if std::env::var_os("UPDATE_GOLDEN").is_some() {
        std::fs::create_dir_all(path.parent().expect("parent")).expect("mkdir");
        std::fs::write(&path, &text).expect("write golden");
    }
    let golden = std::fs::read_to_string(&path).expect("golden file (run with UPDATE_GOLDEN=1)");
    let (a, b): (Vec<&str>, Vec<&str>) = (golden.lines().collect(), text.lines().collect());
    assert_eq!(a.len(), b.len(), "row count");
    assert_eq!(a[0], b[0], "header");
    for (k, (ga, gb)) in a.iter().zip(&b).enumerate().skip(1) {
        let fa: Vec<&str> = ga.split(',').collect();
        let fb: Vec<&str> = gb.split(',').collect();
        assert_eq!(fa[0], fb[0], "line {}", k + 1);
        for (va, vb) in fa[1..].iter().zip(&fb[1..]) {
            let (va, vb): (f64, f64) = (va.parse().expect("num"), vb.parse().expect("num"));
            assert!(
                (va - vb).abs() <= 1e-9,
                "line {}: golden {va}, now {vb}",
                k + 1
            );
        }
    }
}

/// Issue 12: the Kalman filter's update report (innovation, its variance, the gate) reaches
/// the estimate and the telemetry columns; a tight gate shows refused updates as code 2.
#[test]
fn the_update_report_reaches_the_estimate_and_the_telemetry_columns() {
    use dtras::sim::telemetry::{update_code, CSV_COLUMNS};
    let col = |name: &str| CSV_COLUMNS.iter().position(|c| *c == name).expect(name);
    let (upd, gate, innov) = (
        col("est_update_code"),
        col("est_gate_sigma"),
        col("est_innov_theta_deg"),
    );
    let mut sc = load("estimators_sine.toml");
    sc.file.duration_s = 3.0;
    sc.file.estimator.kind = EstimatorKind::Ekf;
    let recs = run(&sc);
    let updates: Vec<_> = recs.iter().filter_map(|r| r.estimate.update).collect();
    let fresh = recs.iter().filter(|r| r.imu_fresh).count();
    assert!(
        updates.len() > fresh / 2,
        "{} updates, {fresh} IMU samples",
        updates.len()
    );
    assert!(updates
        .iter()
        .all(|u| u.accepted && u.innovation_var.iter().all(|v| *v > 0.0)));
    for r in &recs {
        let v = r.values();
        match r.estimate.update {
            Some(u) => {
                assert_eq!(v[upd], update_code::APPLIED);
                assert_eq!(v[gate], u.gate_ratio);
                assert_eq!(v[innov], u.innovation[0].to_degrees());
            }
            None => assert_eq!((v[upd], v[gate]), (update_code::NONE, 0.0)),
        }
    }
    // A gate tighter than the innovations it sees refuses some updates, and says so.
    sc.file.estimator.ekf.gate_sigma = 0.5;
    let gated = run(&sc);
    let refused = gated
        .iter()
        .filter(|r| r.values()[upd] == update_code::REFUSED)
        .count();
    assert!(refused > 0, "no update refused by a 0.5 σ gate");
    assert!(gated
        .iter()
        .filter(|r| r.values()[upd] == update_code::REFUSED)
        .all(|r| r
            .estimate
            .update
            .is_some_and(|u| !u.accepted && u.gate_ratio > 0.5)));
}

/// SPEC §11 (Table 5.2): `sensors.fused_noise_r_diag_deg2` adds white noise of that variance
/// [deg², (deg/s)²] to the fused measurement the filter sees, from the scenario's seed: the
/// same scenario gives the same noise, a reset replays it, and its spread is √R.
#[test]
fn fused_measurement_noise_has_the_scenarios_variance_and_replays_after_a_reset() {
    let sc = load("rig_still.toml");
    let recs = run(&sc);
    let mut noisy_sc = sc.clone();
    noisy_sc.file.sensors.fused_noise_r_diag_deg2 = [1.0, 4.0, 1.0, 4.0];
    let dt = 1.0 / sc.file.rates.control_hz;
    let fused = |s: &Scenario| -> Vec<[f64; 4]> {
        let ctx = s.estimator_context(s.initial_state());
        let mut est = KalmanEstimator::new(&s.file.estimator, &ctx).expect("builds");
        let mut out = Vec::new();
        for r in &recs {
            let m = Measurement {
                t_s: r.t_s,
                imu: r.imu_fresh.then_some(r.imu),
                encoders: Some(r.encoders),
                truth: None,
            };
            if let Some(z) = est.step(dt, &m, &r.duties).fused_measurement {
                out.push(z);
            }
        }
        out
    };
    let (clean, noisy) = (fused(&sc), fused(&noisy_sc));
    assert_eq!(clean.len(), noisy.len());
    assert!(clean.len() > 2000, "{} fused samples", clean.len());
    for (k, var) in [1.0f64, 4.0, 1.0, 4.0].iter().enumerate() {
        let d: Vec<f64> = clean
            .iter()
            .zip(&noisy)
            .map(|(a, b)| (b[k] - a[k]).to_degrees())
            .collect();
        let mean = d.iter().sum::<f64>() / d.len() as f64;
        let sd = (d.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / d.len() as f64).sqrt();
        assert!(mean.abs() < 0.1, "component {k}: mean {mean}");
        assert!(
            (sd / var.sqrt() - 1.0).abs() < 0.06,
            "component {k}: σ {sd}, want {}",
            var.sqrt()
        );
    }
    // Deterministic: the same scenario again gives the same noisy measurements, bit for bit.
    assert_eq!(fused(&noisy_sc), noisy);
}
