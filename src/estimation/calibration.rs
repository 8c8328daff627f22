//! Calibration of raw IMU data, the first step of the pipeline (SPEC §5.1, Fig. 3.18): the
//! inverse of the sensor model y = M S x + b (thesis eq. 3.36), x = S⁻¹ M⁻¹ (y − b), with M⁻¹
//! computed once so a sample costs a few multiplications. Also the UM7 range check that
//! refuses a sample before it reaches the filters.
//!
//! Must not: allocate per sample, or keep any state besides the precomputed inverses.

use crate::sensors::imu::{ImuCalibration, ImuSample, SensorAxes, TriadCalibration};
use nalgebra::{Matrix3, Vector3};

/// UM7 gyro range [deg/s] (Table 3.5).
pub const GYRO_RANGE_DPS: f64 = 2000.0;
/// UM7 accelerometer range [m/s²] (Table 3.6: ±8 g).
pub const ACCEL_RANGE_MPS2: f64 = 8.0 * crate::units::STANDARD_GRAVITY;
/// UM7 magnetometer range [µT] (Table 3.7).
pub const MAG_RANGE_UT: f64 = 1200.0;

/// The inverse of one triad's calibration model, precomputed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TriadInverse {
    /// (M S)⁻¹ = S⁻¹ M⁻¹.
    inv_ms: Matrix3<f64>,
    bias: Vector3<f64>,
}

impl TriadInverse {
    /// Precompute; `None` when M is singular or a scale is zero or not finite.
    pub fn new(c: &TriadCalibration) -> Option<Self> {
        let m = Matrix3::from_fn(|i, j| c.misalignment[i][j]);
        let s = Matrix3::from_diagonal(&Vector3::from(c.scale));
        let inv = (m * s).try_inverse()?;
        if !inv.iter().all(|v| v.is_finite()) || !c.bias.iter().all(|v| v.is_finite()) {
            return None;
        }
        Some(Self {
            inv_ms: inv,
            bias: Vector3::from(c.bias),
        })
    }

    /// x = S⁻¹ M⁻¹ (y − b) (inverse of eq. 3.36).
    #[inline]
    pub fn apply(&self, y: &SensorAxes) -> SensorAxes {
        let v = self.inv_ms * (Vector3::from(*y) - self.bias);
        [v[0], v[1], v[2]]
    }
}

/// A calibrated IMU sample in the units the pipeline works in.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct CalibratedImu {
    /// Body rates (p, q, r) [rad/s], FLU axes.
    pub gyro_rad_s: SensorAxes,
    /// Specific force [m/s²].
    pub accel_mps2: SensorAxes,
    /// Magnetic field [µT].
    pub mag_ut: SensorAxes,
}

/// Calibration of all three triads.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ImuCalibrator {
    gyro: TriadInverse,
    accel: TriadInverse,
    mag: TriadInverse,
}

impl ImuCalibrator {
    /// Precompute from the calibration parameters; `None` names no triad, so the caller
    /// reports the whole calibration as singular.
    pub fn new(c: &ImuCalibration) -> Option<Self> {
        Some(Self {
            gyro: TriadInverse::new(&c.gyro)?,
            accel: TriadInverse::new(&c.accel)?,
            mag: TriadInverse::new(&c.mag)?,
        })
    }

    /// Calibrate a raw sample; gyro converted from deg/s to rad/s.
    #[inline]
    pub fn calibrate(&self, s: &ImuSample) -> CalibratedImu {
        let g = self.gyro.apply(&s.gyro_dps);
        CalibratedImu {
            gyro_rad_s: g.map(f64::to_radians),
            accel_mps2: self.accel.apply(&s.accel_mps2),
            mag_ut: self.mag.apply(&s.mag_ut),
        }
    }
}

/// True when every raw value is finite and inside the UM7 ranges (Tables 3.5–3.7); a sample
/// that fails is refused before calibration.
pub fn raw_sample_in_range(s: &ImuSample) -> bool {
    s.is_finite()
        && s.gyro_dps.iter().all(|v| v.abs() <= GYRO_RANGE_DPS)
        && s.accel_mps2.iter().all(|v| v.abs() <= ACCEL_RANGE_MPS2)
        && s.mag_ut.iter().all(|v| v.abs() <= MAG_RANGE_UT)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn calibrator_inverts_the_sensor_model_of_eq_3_36() {
        let c = ImuCalibration::default();
        let cal = ImuCalibrator::new(&c).expect("invertible");
        let w_dps = [10.0, -20.0, 5.0];
        let a = [1.0, -0.5, 9.7];
        let m = [20.0, -3.0, -40.0];
        let raw = ImuSample {
            gyro_dps: c.gyro.apply(&w_dps),
            accel_mps2: c.accel.apply(&a),
            mag_ut: c.mag.apply(&m),
        };
        let out = cal.calibrate(&raw);
        for i in 0..3 {
            assert!((out.gyro_rad_s[i] - w_dps[i].to_radians()).abs() < 1e-12);
            assert!((out.accel_mps2[i] - a[i]).abs() < 1e-12);
            assert!((out.mag_ut[i] - m[i]).abs() < 1e-12);
        }
    }

    #[test]
    fn singular_misalignment_is_refused() {
        let mut c = ImuCalibration::default();
        c.mag.misalignment = [[1.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]];
        assert!(ImuCalibrator::new(&c).is_none());
    }

    #[test]
    fn out_of_range_or_non_finite_raw_samples_are_refused() {
        let ok = ImuSample {
            gyro_dps: [1.0; 3],
            accel_mps2: [0.0, 0.0, 9.8],
            mag_ut: [20.0, 0.0, -40.0],
        };
        assert!(raw_sample_in_range(&ok));
        let mut s = ok;
        s.gyro_dps[1] = 2500.0;
        assert!(!raw_sample_in_range(&s));
        let mut s = ok;
        s.mag_ut[2] = f64::NAN;
        assert!(!raw_sample_in_range(&s));
        let mut s = ok;
        s.accel_mps2[0] = -100.0;
        assert!(!raw_sample_in_range(&s));
    }
}
