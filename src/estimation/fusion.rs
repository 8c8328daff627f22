//! The IMU pipeline of thesis Fig. 3.18 (SPEC §5.1–5.5): calibrate → accelerometer angles →
//! gyro Euler rates with trapezoidal integration → fusion (complementary filter or a per-axis
//! linear Kalman filter) → tilt-compensated heading, fused with the integrated yaw rate. The
//! result is the fused measurement z = [θ, θ̇, ψ, ψ̇] that the model-based filters update with.
//!
//! Must not: use the encoders, see the true state, or allocate per sample.

use super::attitude::{
    accel_angles, euler_rates, tilt_compensated_heading, trapezoid, unwrap_near,
};
use super::calibration::{raw_sample_in_range, ImuCalibrator};
use super::complementary::blend;
use crate::error::SettingError;
use crate::model::RigState;
use crate::sensors::imu::{ImuCalibration, ImuSample};
use serde::{Deserialize, Serialize};

/// How gyro-integrated angles are fused with the accelerometer and magnetometer angles.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum FusionMethod {
    /// Fixed blend factor (complementary filter).
    Complementary,
    /// One linear Kalman filter per angle (gyro increment as input, absolute angle as
    /// measurement), as the thesis does before its EKF (§3.10.3).
    #[default]
    Kalman,
}

/// Settings of the IMU pipeline (the `[estimator.fusion]` table).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FusionConfig {
    /// Fusion used by the model-based filters (`kf`, `ekf`, `ukf`); the `complementary`
    /// estimator always blends.
    pub method: FusionMethod,
    /// Complementary blend factor α per IMU sample: angle = α (gyro path) + (1 − α) (absolute).
    pub complementary_alpha: f64,
    /// Per-axis KF: std of the gyro rate error (white noise, vibration, bias drift) [deg/s].
    pub gyro_noise_dps: f64,
    /// Per-axis KF: std of the accelerometer pitch/roll angle (noise and vibration) [deg].
    pub accel_angle_noise_deg: f64,
    /// Per-axis KF: std of the magnetometer heading [deg].
    pub mag_heading_noise_deg: f64,
    /// Magnetic heading of the rig's ψ = 0 direction [deg] (0 in simulation, where ψ = 0 points
    /// to magnetic north); ψ = heading − offset.
    pub heading_offset_deg: f64,
}

impl Default for FusionConfig {
    fn default() -> Self {
        Self {
            method: FusionMethod::Kalman,
            complementary_alpha: 0.98,
            gyro_noise_dps: 0.5,
            accel_angle_noise_deg: 3.0,
            mag_heading_noise_deg: 2.0,
            heading_offset_deg: 0.0,
        }
    }
}

impl FusionConfig {
    /// Check the settings; the error's field is relative to this value.
    pub fn validate(&self) -> Result<(), SettingError> {
        if !(self.complementary_alpha.is_finite()
            && (0.0..=1.0).contains(&self.complementary_alpha))
        {
            return Err(SettingError::new(
                "complementary_alpha",
                format!("must be in [0, 1], got {}", self.complementary_alpha),
            ));
        }
        for (n, v) in [
            ("gyro_noise_dps", self.gyro_noise_dps),
            ("accel_angle_noise_deg", self.accel_angle_noise_deg),
            ("mag_heading_noise_deg", self.mag_heading_noise_deg),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(SettingError::new(
                    n,
                    format!("must be finite and > 0, got {v}"),
                ));
            }
        }
        if !self.heading_offset_deg.is_finite() {
            return Err(SettingError::new(
                "heading_offset_deg",
                format!("must be finite, got {}", self.heading_offset_deg),
            ));
        }
        Ok(())
    }
}

/// One fused IMU sample.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct FusedMeasurement {
    /// z = [θ, θ̇, ψ, ψ̇] (SI).
    pub z: [f64; 4],
    /// Fused roll φ [rad] (≈ 0 on the rig).
    pub phi_rad: f64,
    /// Accelerometer pitch θ_a [rad] (eq. 3.43), before fusion.
    pub accel_theta_rad: f64,
    /// Magnetometer heading [rad] (eq. 3.50), unwrapped near the gyro-predicted yaw.
    pub mag_psi_rad: f64,
}

/// Scalar Kalman filter of one angle: predict with the gyro increment, update with the
/// absolute angle (variance in rad²).
#[derive(Debug, Clone, Copy, PartialEq)]
struct AxisKalman {
    p_rad2: f64,
}

impl AxisKalman {
    #[inline]
    fn fuse(&mut self, predicted: f64, measured: f64, q_rad2: f64, r_rad2: f64) -> f64 {
        let p = self.p_rad2 + q_rad2;
        let k = p / (p + r_rad2);
        self.p_rad2 = (1.0 - k) * p;
        predicted + k * (measured - predicted)
    }
}

/// Why the pipeline refused a sample.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FusionRefusal {
    /// A raw value is non-finite or outside the UM7 range.
    RawOutOfRange,
    /// The calibrated accelerometer or magnetometer vector is degenerate.
    Degenerate,
}

/// The pipeline and its integrator state.
#[derive(Debug, Clone)]
pub struct ImuFusion {
    cfg: FusionConfig,
    method: FusionMethod,
    calibrator: ImuCalibrator,
    dt_s: f64,
    angles: [f64; 3],
    prev_rates: [f64; 3],
    axis_kf: [AxisKalman; 3],
}

/// Index of roll, pitch and yaw in the pipeline's angle arrays.
const PHI: usize = 0;
const TH: usize = 1;
const PS: usize = 2;

impl ImuFusion {
    /// New pipeline with the calibration to invert and the IMU period (trapezoidal steps use
    /// the nominal period 1/rate, not the control-tick spacing at which samples are seen).
    /// `None` when the calibration is singular or the rate not positive.
    pub fn new(
        cfg: FusionConfig,
        method: FusionMethod,
        cal: &ImuCalibration,
        imu_rate_hz: f64,
        x0: &RigState,
    ) -> Option<Self> {
        if !(imu_rate_hz.is_finite() && imu_rate_hz > 0.0) {
            return None;
        }
        let mut f = Self {
            cfg,
            method,
            calibrator: ImuCalibrator::new(cal)?,
            dt_s: 1.0 / imu_rate_hz,
            angles: [0.0; 3],
            prev_rates: [0.0; 3],
            axis_kf: [AxisKalman { p_rad2: 0.0 }; 3],
        };
        f.reset(x0);
        Some(f)
    }

    /// Restart the integrators at a known state.
    pub fn reset(&mut self, x0: &RigState) {
        self.angles = [0.0, x0.theta_rad, x0.psi_rad];
        self.prev_rates = [0.0, x0.theta_rate_rad_s, x0.psi_rate_rad_s];
        let p0 = (1f64.to_radians()).powi(2);
        self.axis_kf = [AxisKalman { p_rad2: p0 }; 3];
    }

    /// Change settings, keeping the integrator state (the method stays as built).
    pub fn set_config(&mut self, cfg: FusionConfig) {
        self.cfg = cfg;
    }

    /// Settings in use.
    pub fn config(&self) -> &FusionConfig {
        &self.cfg
    }

    /// Process one raw sample. A refused sample leaves the state untouched.
    pub fn process(&mut self, raw: &ImuSample) -> Result<FusedMeasurement, FusionRefusal> {
        if !raw_sample_in_range(raw) {
            return Err(FusionRefusal::RawOutOfRange);
        }
        // 1. Calibration (inverse of eq. 3.36).
        let cal = self.calibrator.calibrate(raw);
        // 2. Accelerometer angles (eq. 3.43–3.44).
        let (theta_a, phi_a) = accel_angles(&cal.accel_mps2).ok_or(FusionRefusal::Degenerate)?;
        // 3. Euler rates at the current attitude (eq. 3.45 in FLU), trapezoidal integration
        //    (eq. 3.46–3.47).
        let (phi_rate, theta_rate, psi_rate) =
            euler_rates(&cal.gyro_rad_s, self.angles[TH], self.angles[PHI]);
        let rates = [phi_rate, theta_rate, psi_rate];
        let dt = self.dt_s;
        let mut pred = [0.0; 3];
        for i in 0..3 {
            pred[i] = self.angles[i] + trapezoid(self.prev_rates[i], rates[i], dt);
        }
        // 4. Fuse pitch and roll with the accelerometer angles.
        let alpha = self.cfg.complementary_alpha;
        let q = (self.cfg.gyro_noise_dps.to_radians() * dt).powi(2);
        let r_acc = self.cfg.accel_angle_noise_deg.to_radians().powi(2);
        let r_mag = self.cfg.mag_heading_noise_deg.to_radians().powi(2);
        let mut out = [0.0; 3];
        let abs_tilt = [phi_a, theta_a];
        for i in [PHI, TH] {
            out[i] = match self.method {
                FusionMethod::Complementary => blend(pred[i], abs_tilt[i], alpha),
                FusionMethod::Kalman => self.axis_kf[i].fuse(pred[i], abs_tilt[i], q, r_acc),
            };
        }
        // 5. Heading from the tilt-compensated magnetometer (eq. 3.48–3.50) at the fused tilt,
        //    unwrapped next to the gyro-predicted yaw, then fused the same way.
        let heading = tilt_compensated_heading(&cal.mag_ut, out[TH], out[PHI])
            .ok_or(FusionRefusal::Degenerate)?;
        let mag_psi = unwrap_near(heading - self.cfg.heading_offset_deg.to_radians(), pred[PS]);
        out[PS] = match self.method {
            FusionMethod::Complementary => blend(pred[PS], mag_psi, alpha),
            FusionMethod::Kalman => self.axis_kf[PS].fuse(pred[PS], mag_psi, q, r_mag),
        };
        if !(out.iter().all(|v| v.is_finite()) && rates.iter().all(|v| v.is_finite())) {
            return Err(FusionRefusal::Degenerate);
        }
        self.angles = out;
        self.prev_rates = rates;
        Ok(FusedMeasurement {
            z: [out[TH], theta_rate, out[PS], psi_rate],
            phi_rad: out[PHI],
            accel_theta_rad: theta_a,
            mag_psi_rad: mag_psi,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sensors::imu::{ideal_readings, ImuConfig};

    fn sample(cfg: &ImuConfig, x: &RigState) -> ImuSample {
        let (w, f, m) = ideal_readings(cfg, x, [0.0; 2], 9.81);
        let c = &cfg.calibration;
        ImuSample {
            gyro_dps: c.gyro.apply(&w.map(f64::to_degrees)),
            accel_mps2: c.accel.apply(&f),
            mag_ut: c.mag.apply(&m),
        }
    }

    #[test]
    fn noiseless_static_samples_give_the_true_attitude_with_either_method() {
        let cfg = ImuConfig {
            mount_offset_m: [0.0; 3],
            ..Default::default()
        };
        let x = RigState {
            theta_rad: 0.3,
            psi_rad: -1.2,
            ..Default::default()
        };
        for method in [FusionMethod::Complementary, FusionMethod::Kalman] {
            let mut f =
                ImuFusion::new(FusionConfig::default(), method, &cfg.calibration, 110.0, &x)
                    .expect("valid");
            let s = sample(&cfg, &x);
            for _ in 0..10 {
                let z = f.process(&s).expect("fused").z;
                assert!((z[0] - 0.3).abs() < 1e-9 && (z[2] + 1.2).abs() < 1e-9);
                assert!(z[1].abs() < 1e-9 && z[3].abs() < 1e-9);
            }
        }
    }

    #[test]
    fn a_wrong_start_converges_to_the_absolute_angles() {
        let cfg = ImuConfig::default();
        let x = RigState {
            theta_rad: -0.4,
            psi_rad: 0.5,
            ..Default::default()
        };
        let mut f = ImuFusion::new(
            FusionConfig::default(),
            FusionMethod::Complementary,
            &cfg.calibration,
            110.0,
            &RigState::default(),
        )
        .expect("valid");
        let s = sample(&cfg, &x);
        let mut z = [0.0; 4];
        for _ in 0..1000 {
            z = f.process(&s).expect("fused").z;
        }
        assert!(
            (z[0] + 0.4).abs() < 1e-3 && (z[2] - 0.5).abs() < 1e-3,
            "{z:?}"
        );
    }

    #[test]
    fn heading_offset_shifts_the_yaw_zero() {
        let cfg = ImuConfig::default();
        let x = RigState {
            psi_rad: 0.7,
            ..Default::default()
        };
        let fc = FusionConfig {
            heading_offset_deg: 30.0,
            ..Default::default()
        };
        let x0 = RigState {
            psi_rad: 0.7 - 30f64.to_radians(),
            ..Default::default()
        };
        let mut f =
            ImuFusion::new(fc, FusionMethod::Kalman, &cfg.calibration, 110.0, &x0).expect("valid");
        let fm = f.process(&sample(&cfg, &x)).expect("fused");
        assert!((fm.mag_psi_rad - x0.psi_rad).abs() < 1e-9);
        assert!((fm.z[2] - x0.psi_rad).abs() < 1e-9);
    }

    #[test]
    fn a_nan_sample_is_refused_and_leaves_the_pipeline_state_alone() {
        let cfg = ImuConfig::default();
        let x = RigState::default();
        let mut f = ImuFusion::new(
            FusionConfig::default(),
            FusionMethod::Kalman,
            &cfg.calibration,
            110.0,
            &x,
        )
        .expect("valid");
        let before = f.clone();
        let mut s = sample(&cfg, &x);
        s.gyro_dps[0] = f64::NAN;
        assert_eq!(f.process(&s), Err(FusionRefusal::RawOutOfRange));
        assert_eq!(f.angles, before.angles);
        assert_eq!(f.prev_rates, before.prev_rates);
    }
}
