//! IMU model: y = M S x + b + v per sensor (thesis eq. 3.36–3.41, SPEC §4).

use crate::error::SettingError;
use crate::model::RigState;
use crate::propulsion::PerMotor;
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;
use serde::{Deserialize, Serialize};

/// A three-axis vector in sensor axes.
pub type SensorAxes = [f64; 3];

/// One raw IMU sample, in the units the UM7 reports.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ImuSample {
    /// Gyro [deg/s].
    pub gyro_dps: SensorAxes,
    /// Accelerometer (specific force) [m/s²].
    pub accel_mps2: SensorAxes,
    /// Magnetometer [µT].
    pub mag_ut: SensorAxes,
}

impl ImuSample {
    /// True when all nine values are finite.
    pub fn is_finite(&self) -> bool {
        self.gyro_dps
            .iter()
            .chain(&self.accel_mps2)
            .chain(&self.mag_ut)
            .all(|v| v.is_finite())
    }
}

/// Calibration parameters of one sensor triad: y = M diag(scale) x + bias (eq. 3.36).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TriadCalibration {
    /// Misalignment matrix M (rows), 1 on the diagonal.
    pub misalignment: [[f64; 3]; 3],
    /// Scale factors S (diagonal).
    pub scale: [f64; 3],
    /// Bias b, in the sensor's unit.
    pub bias: [f64; 3],
}

impl TriadCalibration {
    /// Identity calibration.
    pub fn identity() -> Self {
        Self {
            misalignment: [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
            scale: [1.0; 3],
            bias: [0.0; 3],
        }
    }
    /// Apply y = M S x + b.
    pub fn apply(&self, x: &SensorAxes) -> SensorAxes {
        let sx = [
            self.scale[0] * x[0],
            self.scale[1] * x[1],
            self.scale[2] * x[2],
        ];
        let m = &self.misalignment;
        let mut y = [0.0; 3];
        for i in 0..3 {
            y[i] = m[i][0] * sx[0] + m[i][1] * sx[1] + m[i][2] * sx[2] + self.bias[i];
        }
        y
    }
    /// Invert: x = S⁻¹ M⁻¹ (y − b) (the calibration step of SPEC §5.1). `None` if M is singular.
    pub fn invert(&self, y: &SensorAxes) -> Option<SensorAxes> {
        let m = nalgebra::Matrix3::from_fn(|i, j| self.misalignment[i][j]);
        let inv = m.try_inverse()?;
        let d = nalgebra::Vector3::new(
            y[0] - self.bias[0],
            y[1] - self.bias[1],
            y[2] - self.bias[2],
        );
        let v = inv * d;
        Some([
            v[0] / self.scale[0],
            v[1] / self.scale[1],
            v[2] / self.scale[2],
        ])
    }
}

/// Calibration of all three sensors.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ImuCalibration {
    /// Gyro [deg/s].
    pub gyro: TriadCalibration,
    /// Accelerometer [m/s²].
    pub accel: TriadCalibration,
    /// Magnetometer [µT].
    pub mag: TriadCalibration,
}

impl Default for ImuCalibration {
    /// Plausible UM7-like errors (assumed; docs/decisions.md): ±2 % cross-axis, ±1–4 % scale.
    fn default() -> Self {
        let m = [
            [1.0, 0.01, -0.005],
            [-0.008, 1.0, 0.012],
            [0.004, -0.01, 1.0],
        ];
        Self {
            gyro: TriadCalibration {
                misalignment: m,
                scale: [1.01, 0.99, 1.005],
                bias: [0.4, -0.3, 0.25],
            },
            accel: TriadCalibration {
                misalignment: m,
                scale: [0.995, 1.004, 1.01],
                bias: [0.05, -0.04, 0.08],
            },
            mag: TriadCalibration {
                misalignment: m,
                scale: [1.03, 0.97, 1.02],
                bias: [4.0, -6.0, 3.0],
            },
        }
    }
}

/// IMU settings (SPEC §4; noise figures from thesis Tables 3.5–3.7).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ImuConfig {
    /// Multiplier on every noise source (0 = noiseless; the UI's "sensor noise scale").
    pub noise_scale: f64,
    /// Gyro white noise per sample [deg/s] (Table 3.5 total RMS 0.06).
    pub gyro_noise_dps: f64,
    /// Gyro bias random walk [deg/s/√s].
    pub gyro_bias_walk_dps_sqrt_s: f64,
    /// Accelerometer noise density [µg/√Hz] (Table 3.6: 400).
    pub accel_noise_density_ug_sqrt_hz: f64,
    /// Magnetometer white noise [µT].
    pub mag_noise_ut: f64,
    /// Accelerometer vibration std at a mean motor speed of 1000 rad/s [m/s²] (grows with speed²).
    pub accel_vibration_mps2: f64,
    /// Gyro vibration std at a mean motor speed of 1000 rad/s [deg/s].
    pub gyro_vibration_dps: f64,
    /// Mounting point in body axes, from the pivot [m] (default: on the hub, 2 cm above it).
    pub mount_offset_m: [f64; 3],
    /// Earth field magnitude [µT].
    pub earth_field_ut: f64,
    /// Earth field inclination (dip, + down) [deg].
    pub earth_dip_deg: f64,
    /// Calibration errors applied by the sensor (the estimator inverts them).
    pub calibration: ImuCalibration,
}

impl Default for ImuConfig {
    fn default() -> Self {
        Self {
            noise_scale: 1.0,
            gyro_noise_dps: 0.06,
            gyro_bias_walk_dps_sqrt_s: 0.002,
            accel_noise_density_ug_sqrt_hz: 400.0,
            mag_noise_ut: 0.3,
            accel_vibration_mps2: 0.8,
            gyro_vibration_dps: 0.6,
            mount_offset_m: [0.0, 0.0, 0.02],
            earth_field_ut: 48.0,
            earth_dip_deg: 56.0,
            calibration: ImuCalibration::default(),
        }
    }
}

impl ImuConfig {
    /// Check noise levels (the rate is the scenario's `rates.imu_hz`); the error's field is
    /// relative to this value.
    pub fn validate(&self) -> Result<(), SettingError> {
        for (n, v) in [
            ("noise_scale", self.noise_scale),
            ("gyro_noise_dps", self.gyro_noise_dps),
            ("gyro_bias_walk_dps_sqrt_s", self.gyro_bias_walk_dps_sqrt_s),
            (
                "accel_noise_density_ug_sqrt_hz",
                self.accel_noise_density_ug_sqrt_hz,
            ),
            ("mag_noise_ut", self.mag_noise_ut),
            ("accel_vibration_mps2", self.accel_vibration_mps2),
            ("gyro_vibration_dps", self.gyro_vibration_dps),
            ("earth_field_ut", self.earth_field_ut),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(SettingError::new(
                    n,
                    format!("must be a finite number ≥ 0, got {v}"),
                ));
            }
        }
        if !self.earth_dip_deg.is_finite() || self.mount_offset_m.iter().any(|v| !v.is_finite()) {
            return Err(SettingError::new("mount_offset_m", "must be finite"));
        }
        Ok(())
    }

    /// White accelerometer noise std per sample [m/s²] from the density and the sample rate
    /// [Hz] (`rates.imu_hz` of the scenario: the IMU rate's one home).
    pub fn accel_noise_mps2(&self, rate_hz: f64) -> f64 {
        self.accel_noise_density_ug_sqrt_hz
            * 1e-6
            * crate::units::STANDARD_GRAVITY
            * (rate_hz / 2.0).sqrt()
    }
}

/// Ideal (error-free) readings of the IMU at a state: body rates [rad/s], specific force
/// [m/s²] at the mounting point, and magnetic field [µT], in the FLU sensor axes.
pub fn ideal_readings(
    cfg: &ImuConfig,
    x: &RigState,
    accel_rad_s2: [f64; 2],
    g: f64,
) -> (SensorAxes, SensorAxes, SensorAxes) {
    let (st, ct) = x.theta_rad.sin_cos();
    let (thd, psd) = (x.theta_rate_rad_s, x.psi_rate_rad_s);
    let (thdd, psdd) = (accel_rad_s2[0], accel_rad_s2[1]);
    // Body rates ω_b = (ψ̇ sin θ, −θ̇, ψ̇ cos θ) and their derivative.
    let w = [psd * st, -thd, psd * ct];
    let wd = [
        psdd * st + psd * thd * ct,
        -thdd,
        psdd * ct - psd * thd * st,
    ];
    let r = cfg.mount_offset_m;
    let cross = |a: [f64; 3], b: [f64; 3]| {
        [
            a[1] * b[2] - a[2] * b[1],
            a[2] * b[0] - a[0] * b[2],
            a[0] * b[1] - a[1] * b[0],
        ]
    };
    let tang = cross(wd, r);
    let cent = cross(w, cross(w, r));
    // Gravity part of the specific force: +g along world up, in body axes (sin θ, 0, cos θ).
    let f = [
        tang[0] + cent[0] + g * st,
        tang[1] + cent[1],
        tang[2] + cent[2] + g * ct,
    ];
    // Earth field in world axes (X = north at ψ = 0, Z up): B (cos I, 0, −sin I).
    let (si, ci) = cfg.earth_dip_deg.to_radians().sin_cos();
    let (sp, cp) = x.psi_rad.sin_cos();
    let mw = [cfg.earth_field_ut * ci, 0.0, -cfg.earth_field_ut * si];
    // Body axes in world: x = (cθcψ, cθsψ, sθ), y = (−sψ, cψ, 0), z = (−sθcψ, −sθsψ, cθ).
    let bx = [ct * cp, ct * sp, st];
    let by = [-sp, cp, 0.0];
    let bz = [-st * cp, -st * sp, ct];
    let dot = |a: [f64; 3], b: [f64; 3]| a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
    let m = [dot(bx, mw), dot(by, mw), dot(bz, mw)];
    (w, f, m)
}

/// The IMU with its random state (bias walk).
#[derive(Debug, Clone)]
pub struct ImuModel {
    /// Settings.
    pub cfg: ImuConfig,
    rate_hz: f64,
    gyro_bias_walk_dps: SensorAxes,
}

impl ImuModel {
    /// New IMU sampling at `rate_hz` (the scenario's `rates.imu_hz`) with zero bias walk.
    pub fn new(cfg: ImuConfig, rate_hz: f64) -> Self {
        Self {
            cfg,
            rate_hz,
            gyro_bias_walk_dps: [0.0; 3],
        }
    }

    /// Current uncalibrated part of the gyro bias [deg/s] (for tests and telemetry).
    pub fn bias_walk_dps(&self) -> SensorAxes {
        self.gyro_bias_walk_dps
    }

    /// Take one sample at the true state; `motor_rad_s` drives the vibration noise.
    pub fn sample(
        &mut self,
        x: &RigState,
        accel_rad_s2: [f64; 2],
        motor_rad_s: &PerMotor<f64>,
        g: f64,
        rng: &mut ChaCha8Rng,
    ) -> ImuSample {
        let c = &self.cfg;
        let k = c.noise_scale;
        let dt = 1.0 / self.rate_hz;
        let (w, f, m) = ideal_readings(c, x, accel_rad_s2, g);
        let mean_w = motor_rad_s.to_array().iter().sum::<f64>() / 4.0;
        let vib = (mean_w / 1000.0).powi(2);
        let mut n = || -> f64 { rng.sample(StandardNormal) };
        let mut gyro = [0.0; 3];
        let mut acc = [0.0; 3];
        let mut mag = [0.0; 3];
        for i in 0..3 {
            self.gyro_bias_walk_dps[i] += k * c.gyro_bias_walk_dps_sqrt_s * dt.sqrt() * n();
            gyro[i] = w[i].to_degrees();
            acc[i] = f[i];
            mag[i] = m[i];
        }
        let g_cal = c.calibration.gyro.apply(&gyro);
        let a_cal = c.calibration.accel.apply(&acc);
        let m_cal = c.calibration.mag.apply(&mag);
        let mut out = ImuSample::default();
        for i in 0..3 {
            out.gyro_dps[i] = g_cal[i]
                + self.gyro_bias_walk_dps[i]
                + k * (c.gyro_noise_dps + c.gyro_vibration_dps * vib) * n();
            out.accel_mps2[i] = a_cal[i]
                + k * (c.accel_noise_mps2(self.rate_hz) + c.accel_vibration_mps2 * vib) * n();
            out.mag_ut[i] = m_cal[i] + k * c.mag_noise_ut * n();
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn level_rig_at_rest_reads_plus_g_on_z_and_zero_rates() {
        let cfg = ImuConfig::default();
        let (w, f, m) = ideal_readings(&cfg, &RigState::default(), [0.0, 0.0], 9.81);
        assert_eq!(w, [0.0, 0.0, 0.0]);
        assert!((f[2] - 9.81).abs() < 1e-12 && f[0].abs() < 1e-12);
        // Pointing north: field along +x horizontally, dipping down (−z).
        assert!(m[0] > 0.0 && m[1].abs() < 1e-12 && m[2] < 0.0);
    }

    #[test]
    fn pitch_up_gives_positive_x_specific_force_and_negative_q() {
        let cfg = ImuConfig {
            mount_offset_m: [0.0; 3],
            ..Default::default()
        };
        let x = RigState {
            theta_rad: 0.3,
            theta_rate_rad_s: 0.5,
            ..Default::default()
        };
        let (w, f, _) = ideal_readings(&cfg, &x, [0.0, 0.0], 9.81);
        assert!((f[0] / 9.81 - 0.3f64.sin()).abs() < 1e-12);
        assert_eq!(w[1], -0.5);
    }

    #[test]
    fn calibration_inverse_recovers_input() {
        let c = ImuCalibration::default();
        let x = [1.0, -2.0, 3.5];
        let y = c.gyro.apply(&x);
        let back = c.gyro.invert(&y).expect("invertible");
        for i in 0..3 {
            assert!((back[i] - x[i]).abs() < 1e-12);
        }
    }

    #[test]
    fn same_seed_same_noise_other_seed_other_noise() {
        let mk = |seed| {
            let mut imu = ImuModel::new(ImuConfig::default(), 110.0);
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            imu.sample(
                &RigState::default(),
                [0.0; 2],
                &PerMotor::splat(0.0),
                9.81,
                &mut rng,
            )
        };
        assert_eq!(mk(1), mk(1));
        assert_ne!(mk(1), mk(2));
    }
}
