//! IMU data figures (Fig. 3.15–3.17): raw and calibrated gyro, accelerometer and magnetometer
//! readings with the beam held at home (θ = ψ = 0), and the vibration the running motors add.
//! The simulated IMU is the scenario's (white noise, bias, misalignment, calibration errors,
//! and vibration growing with motor speed; SPEC §3).
//!
//! Must not: draw.

use super::{panel, Assets, FigureError, Panel, Series, Style};
use crate::estimation::calibration::ImuCalibrator;
use crate::propulsion::MotorDuties;
use crate::sensors::ImuSample;
use crate::sim::{run_scenario, LoopRecord};
use crate::trajectory::{Axis, Disturbance};

/// How long the figure records [s].
const DURATION_S: f64 = 5.0;
/// Duty of every motor in the vibration run ("a nominal voltage signal", thesis §3.7) [%].
const VIBRATION_DUTY_PCT: f64 = 55.0;

/// The rig still, the beam held at θ = 0, every motor at `duty` [%].
fn held_run(assets: &Assets, duty: f64) -> Result<Vec<LoopRecord>, FigureError> {
    let mut sc = assets.scenario("rig_still.toml")?;
    sc.file.duration_s = DURATION_S;
    sc.file.initial.theta_deg = 0.0;
    sc.file.disturbance = vec![Disturbance::HoldRelease {
        axis: Axis::Pitch,
        angle_deg: 0.0,
        release_s: DURATION_S + 1.0,
    }];
    sc.file.controller.open_loop.duties_pct = MotorDuties {
        down: duty,
        up: duty,
        left: duty,
        right: duty,
    };
    Ok(run_scenario(&sc)?)
}

/// Three series (x, y, z) of one triad from the fresh samples.
fn triad(recs: &[LoopRecord], what: impl Fn(&ImuSample) -> [f64; 3], suffix: &str) -> Vec<Series> {
    (0..3)
        .map(|i| Series {
            name: format!("{}{suffix}", ["x", "y", "z"][i]),
            points: recs
                .iter()
                .filter(|r| r.imu_fresh)
                .map(|r| [r.t_s, what(&r.imu)[i]])
                .collect(),
            style: Style::Line,
        })
        .collect()
}

/// Figures 3.15–3.17.
pub(super) fn imu(assets: &Assets) -> Result<Vec<Panel>, FigureError> {
    let still = held_run(assets, 0.0)?;
    let running = held_run(assets, VIBRATION_DUTY_PCT)?;
    let cal = assets
        .scenario("rig_still.toml")?
        .file
        .sensors
        .imu
        .calibration;
    let cal = ImuCalibrator::new(&cal).ok_or_else(|| FigureError::SingularCalibration {
        scenario: "rig_still.toml".into(),
    })?;
    let calibrated = |f: fn(&crate::estimation::calibration::CalibratedImu) -> [f64; 3]| {
        move |s: &ImuSample| f(&cal.calibrate(s))
    };
    let t = "time [s]";
    let mut vib_accel = triad(&still, |s| s.accel_mps2, " (motors off)");
    vib_accel.extend(triad(
        &running,
        |s| s.accel_mps2,
        &format!(" (motors {VIBRATION_DUTY_PCT} %)"),
    ));
    let mut vib_gyro = triad(&still, |s| s.gyro_dps, " (motors off)");
    vib_gyro.extend(triad(
        &running,
        |s| s.gyro_dps,
        &format!(" (motors {VIBRATION_DUTY_PCT} %)"),
    ));
    Ok(vec![
        panel(
            "Fig. 3.16: raw gyro",
            t,
            "ω [deg/s]",
            triad(&still, |s| s.gyro_dps, ""),
        ),
        panel(
            "Fig. 3.16: raw accelerometer",
            t,
            "f [m/s²]",
            triad(&still, |s| s.accel_mps2, ""),
        ),
        panel(
            "Fig. 3.16: raw magnetometer",
            t,
            "B [µT]",
            triad(&still, |s| s.mag_ut, ""),
        ),
        panel(
            "Fig. 3.15: calibrated gyro",
            t,
            "ω [deg/s]",
            triad(
                &still,
                calibrated(|c| c.gyro_rad_s.map(f64::to_degrees)),
                "",
            ),
        ),
        panel(
            "Fig. 3.15: calibrated accelerometer",
            t,
            "f [m/s²]",
            triad(&still, calibrated(|c| c.accel_mps2), ""),
        ),
        panel(
            "Fig. 3.15: calibrated magnetometer",
            t,
            "B [µT]",
            triad(&still, calibrated(|c| c.mag_ut), ""),
        ),
        panel(
            "Fig. 3.17: vibration, accelerometer",
            t,
            "f [m/s²]",
            vib_accel,
        ),
        panel("Fig. 3.17: vibration, gyro", t, "ω [deg/s]", vib_gyro),
    ])
}
