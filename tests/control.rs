//! Controllers in the closed loop (issue 4): step requirements, anti-windup, the thesis
//! pattern (SPEC §9), LQR stability, allocator invariants.

use dtras::control::{self, ControllerKind, ControllerSection, FEEDBACK_KINDS};
use dtras::estimation::{Estimate, EstimatorKind, EstimatorSection};
use dtras::metrics::{self, Signal, StepMetrics};
use dtras::model::{Model, RigState};
use dtras::scenario::Scenario;
use dtras::sim;
use dtras::sim::LoopRecord;
use dtras::trajectory::{Axis, Disturbance, Reference, Trajectory};
use std::path::{Path, PathBuf};

/// The estimator in the loop for these tests. Until the EKF lands (branch `est`) this is the
/// encoder-quantised truth; the lead switches it to `EstimatorKind::Ekf` after merging.
fn loop_estimator() -> EstimatorSection {
    let mut e = EstimatorSection {
        kind: EstimatorKind::Truth,
        ..Default::default()
    };
    e.truth.quantize_encoders = true;
    e
}

fn scenario_path(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("assets/scenarios")
        .join(name)
}

/// The shipped step scenario of a controller, with one axis stepping and the other at 0°.
fn step_scenario(kind: ControllerKind, axis: Axis, final_deg: f64) -> Scenario {
    let mut sc = Scenario::load(&scenario_path(&format!("step_{}.toml", kind.as_str())))
        .expect("step scenario loads");
    sc.file.estimator = loop_estimator();
    let step = Trajectory::Step {
        initial_deg: 0.0,
        final_deg,
        at_s: 1.0,
    };
    let hold = Trajectory::Constant { value_deg: 0.0 };
    match axis {
        Axis::Pitch => {
            sc.file.trajectory.pitch = step;
            sc.file.trajectory.yaw = hold;
        }
        Axis::Yaw => {
            sc.file.trajectory.pitch = hold;
            sc.file.trajectory.yaw = step;
        }
    }
    sc
}

fn angle_deg(r: &LoopRecord, axis: Axis) -> f64 {
    match axis {
        Axis::Pitch => r.truth.theta_rad.to_degrees(),
        Axis::Yaw => r.truth.psi_rad.to_degrees(),
    }
}

fn step_of(sc: &Scenario, recs: &[LoopRecord], axis: Axis) -> StepMetrics {
    let enc = &sc.file.sensors.encoders;
    let m = metrics::run_metrics(
        recs,
        [&sc.file.trajectory.pitch, &sc.file.trajectory.yaw],
        sc.file.metrics.settle_band_pct,
        [enc.pitch_rad_per_count(), enc.yaw_rad_per_count()],
    );
    *m.axes
        .iter()
        .find(|a| a.axis == axis && a.signal == Signal::True)
        .and_then(|a| a.steps.first())
        .expect("step metrics")
}

#[test]
fn each_controller_brings_a_20_deg_pitch_and_30_deg_yaw_step_within_2_deg_in_5_s() {
    for kind in FEEDBACK_KINDS {
        for (axis, target) in [(Axis::Pitch, 20.0), (Axis::Yaw, 30.0)] {
            let sc = step_scenario(kind, axis, target);
            let recs = sim::run_scenario(&sc).expect("runs");
            // Step at 1 s: from 6 s to the end (10 s) the angle stays within 2°.
            let worst = recs
                .iter()
                .filter(|r| r.t_s >= 6.0)
                .map(|r| (angle_deg(r, axis) - target).abs())
                .fold(0.0, f64::max);
            assert!(
                worst <= 2.0,
                "{} {:?}: |error| reaches {worst:.2}° after 5 s",
                kind.as_str(),
                axis
            );
        }
    }
}

#[test]
#[ignore = "tuning aid: prints the step metrics of every controller"]
fn print_step_metrics() {
    for (axis, target) in [(Axis::Pitch, 20.0), (Axis::Yaw, 30.0)] {
        for kind in FEEDBACK_KINDS {
            let sc = step_scenario(kind, axis, target);
            let recs = sim::run_scenario(&sc).expect("runs");
            let m = step_of(&sc, &recs, axis);
            let end = recs
                .iter()
                .filter(|r| r.t_s >= 6.0)
                .map(|r| (angle_deg(r, axis) - target).abs())
                .fold(0.0, f64::max);
            println!(
                "{:?} {:6}: OS {:6.1} %  tp {:5.2} s  ts {:?}  sse {:5.2}°  worst after 5 s {:5.2}°",
                axis,
                kind.as_str(),
                m.overshoot_pct,
                m.peak_time_s,
                m.settling_time_s,
                m.steady_state_error_deg,
                end
            );
        }
    }
}
