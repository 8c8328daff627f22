//! The rig's own calibration, measured at bring-up and kept in a scenario's `[calibration]`
//! section: gyro bias, six-position accelerometer offset and scale, and each ESC's
//! zero-throttle duty. The maths that finds them (mean at rest, the six-position solve) and
//! the correction the hardware loop applies to every rig IMU sample before the estimator.
//!
//! (The simulated IMU's *errors*, eq. 3.36, are [`super::ImuCalibration`]; this is the
//! correction a rig owner measures, the other direction.)
//!
//! Must not: read ports or telemetry frames, or know about the app.

use super::ImuSample;
use crate::error::SettingError;
use serde::{Deserialize, Serialize};

/// What bring-up measured on this rig (the scenario's `[calibration]`; identity by default).
///
/// Correction of a rig IMU sample: gyro − `gyro_bias_deg_per_s`; (accel −
/// `accel_offset_m_per_s2`) · `accel_scale`, per axis; the magnetometer is left as read.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RigCalibration {
    /// Gyro bias per axis x, y, z [deg/s] (the mean reading at rest).
    pub gyro_bias_deg_per_s: [f64; 3],
    /// Accelerometer offset per axis x, y, z [m/s²] (six-position test).
    pub accel_offset_m_per_s2: [f64; 3],
    /// Accelerometer scale per axis x, y, z (dimensionless; six-position test).
    pub accel_scale: [f64; 3],
    /// Zero-throttle duty of each ESC, down, up, left, right [%]: the lowest duty at which
    /// that motor starts to turn (nominally 50 %, docs/link-protocol.md).
    pub esc_zero_duty_pct: [f64; 4],
}

impl Default for RigCalibration {
    /// No correction; every ESC at the protocol's nominal zero throttle.
    fn default() -> Self {
        Self {
            gyro_bias_deg_per_s: [0.0; 3],
            accel_offset_m_per_s2: [0.0; 3],
            accel_scale: [1.0; 3],
            esc_zero_duty_pct: [NOMINAL_ZERO_THROTTLE_PCT; 4],
        }
    }
}

/// The protocol's zero throttle [%] (1000 µs pulses, docs/link-protocol.md).
pub const NOMINAL_ZERO_THROTTLE_PCT: f64 = 50.0;
/// Accepted range of an ESC's zero-throttle duty [%]: a value outside is a mistake (a
/// mis-marked slider), not an ESC.
pub const ESC_ZERO_RANGE_PCT: (f64, f64) = (40.0, 60.0);
/// Accepted range of an accelerometer scale: a factor outside is a failed test.
pub const ACCEL_SCALE_RANGE: (f64, f64) = (0.5, 2.0);
/// Largest plausible gyro bias [deg/s] (a UM7 is within a few °/s).
pub const MAX_GYRO_BIAS_DPS: f64 = 50.0;
/// Largest plausible accelerometer offset [m/s²].
pub const MAX_ACCEL_OFFSET_MPS2: f64 = 5.0;

impl RigCalibration {
    /// Whether this is the identity (nothing measured): such a section is not written out.
    pub fn is_identity(&self) -> bool {
        *self == Self::default()
    }

    /// Check every number (fields dotted within the section, e.g. `accel_scale[2]`).
    pub fn validate(&self) -> Result<(), SettingError> {
        let check = |name: &str, vals: &[f64], ok: &dyn Fn(f64) -> bool, want: &str| {
            for (i, v) in vals.iter().enumerate() {
                if !v.is_finite() || !ok(*v) {
                    return Err(SettingError::new(
                        format!("{name}[{i}]"),
                        format!("must be {want}, got {v}"),
                    ));
                }
            }
            Ok(())
        };
        check(
            "gyro_bias_deg_per_s",
            &self.gyro_bias_deg_per_s,
            &|v| v.abs() <= MAX_GYRO_BIAS_DPS,
            &format!("a finite bias within ±{MAX_GYRO_BIAS_DPS} deg/s"),
        )?;
        check(
            "accel_offset_m_per_s2",
            &self.accel_offset_m_per_s2,
            &|v| v.abs() <= MAX_ACCEL_OFFSET_MPS2,
            &format!("a finite offset within ±{MAX_ACCEL_OFFSET_MPS2} m/s²"),
        )?;
        let (s0, s1) = ACCEL_SCALE_RANGE;
        check(
            "accel_scale",
            &self.accel_scale,
            &|v| (s0..=s1).contains(&v),
            &format!("a finite scale in [{s0}, {s1}]"),
        )?;
        let (e0, e1) = ESC_ZERO_RANGE_PCT;
        check(
            "esc_zero_duty_pct",
            &self.esc_zero_duty_pct,
            &|v| (e0..=e1).contains(&v),
            &format!("a finite duty in [{e0}, {e1}] %"),
        )
    }

    /// The corrected sample (see the type's doc): what the estimator gets from the rig.
    pub fn correct(&self, raw: &ImuSample) -> ImuSample {
        let mut s = *raw;
        for i in 0..3 {
            s.gyro_dps[i] = raw.gyro_dps[i] - self.gyro_bias_deg_per_s[i];
            s.accel_mps2[i] =
                (raw.accel_mps2[i] - self.accel_offset_m_per_s2[i]) * self.accel_scale[i];
        }
        s
    }

    /// The raw sample a corrected one came from (the inverse of [`Self::correct`]; the scale
    /// is never 0 in a validated calibration). Bring-up measures on raw samples, so a new
    /// calibration never depends on the one the loop ran with.
    pub fn uncorrect(&self, corrected: &ImuSample) -> ImuSample {
        let mut s = *corrected;
        for i in 0..3 {
            s.gyro_dps[i] = corrected.gyro_dps[i] + self.gyro_bias_deg_per_s[i];
            s.accel_mps2[i] =
                corrected.accel_mps2[i] / self.accel_scale[i] + self.accel_offset_m_per_s2[i];
        }
        s
    }
}

/// Why a calibration could not be computed from what was captured.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CalibrationError {
    /// Too few samples for a mean.
    #[error("{what}: {got} samples, at least {need} needed (hold still a little longer)")]
    TooFewSamples {
        /// Which capture.
        what: String,
        /// Samples captured.
        got: usize,
        /// Samples needed.
        need: usize,
    },
    /// The sensor moved during a capture that must be at rest.
    #[error(
        "{what}: not at rest ({quantity} axis {axis} spread {spread:.3}, at most {limit} allowed)"
    )]
    NotAtRest {
        /// Which capture.
        what: String,
        /// "gyro [deg/s]" or "accel [m/s²]".
        quantity: &'static str,
        /// Axis index (0 x, 1 y, 2 z).
        axis: usize,
        /// Peak-to-peak spread seen.
        spread: f64,
        /// The limit.
        limit: f64,
    },
    /// A six-position capture does not have the expected axis along gravity.
    #[error("{position}: axis {axis} reads {reading_m_per_s2:.2} m/s², expected about {expected_m_per_s2:+.2} (is the {position} face down on the table?)")]
    WrongOrientation {
        /// Which position.
        position: SixPosition,
        /// The axis that should read ±g.
        axis: usize,
        /// What it read (mean).
        reading_m_per_s2: f64,
        /// What it should read.
        expected_m_per_s2: f64,
    },
    /// A position of the six was not captured.
    #[error("six-position test: {0} not captured yet")]
    Missing(SixPosition),
    /// The result is outside what [`RigCalibration::validate`] accepts.
    #[error("the result is implausible: {0}")]
    Implausible(SettingError),
}

/// Fewest samples a mean at rest is taken over (about 0.5 s of a 110 Hz IMU).
pub const MIN_REST_SAMPLES: usize = 50;
/// Largest peak-to-peak gyro spread accepted as "at rest" [deg/s] (UM7 noise is ~0.1–0.5).
pub const REST_GYRO_SPREAD_DPS: f64 = 5.0;
/// Largest peak-to-peak accelerometer spread accepted as "static" [m/s²].
pub const REST_ACCEL_SPREAD_MPS2: f64 = 1.5;

fn mean_and_spread(
    samples: &[ImuSample],
    pick: impl Fn(&ImuSample) -> [f64; 3],
) -> ([f64; 3], [f64; 3]) {
    let mut sum = [0.0; 3];
    let mut lo = [f64::INFINITY; 3];
    let mut hi = [f64::NEG_INFINITY; 3];
    for s in samples {
        let v = pick(s);
        for i in 0..3 {
            sum[i] += v[i];
            lo[i] = lo[i].min(v[i]);
            hi[i] = hi[i].max(v[i]);
        }
    }
    let n = samples.len().max(1) as f64;
    (
        sum.map(|s| s / n),
        [hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2]],
    )
}

fn check_rest(
    what: &str,
    n: usize,
    spread: [f64; 3],
    quantity: &'static str,
    limit: f64,
) -> Result<(), CalibrationError> {
    if n < MIN_REST_SAMPLES {
        return Err(CalibrationError::TooFewSamples {
            what: what.into(),
            got: n,
            need: MIN_REST_SAMPLES,
        });
    }
    if let Some(axis) = (0..3).find(|&i| spread[i].is_nan() || spread[i] > limit) {
        return Err(CalibrationError::NotAtRest {
            what: what.into(),
            quantity,
            axis,
            spread: spread[axis],
            limit,
        });
    }
    Ok(())
}

/// Gyro bias [deg/s]: the mean of raw samples taken with the beam at rest (a rate gyro at
/// rest reads its bias plus noise; the earth's rate, 0.004 °/s, is below the UM7's
/// resolution). Refused when too few samples or when the beam moved.
pub fn gyro_bias_from_rest(raw: &[ImuSample]) -> Result<[f64; 3], CalibrationError> {
    let (mean, spread) = mean_and_spread(raw, |s| s.gyro_dps);
    check_rest(
        "gyro bias",
        raw.len(),
        spread,
        "gyro [deg/s]",
        REST_GYRO_SPREAD_DPS,
    )?;
    Ok(mean)
}

/// The six static orientations of the accelerometer test: which sensor axis points up.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum SixPosition {
    /// +x up (the x axis reads +g).
    XUp,
    /// +x down.
    XDown,
    /// +y up.
    YUp,
    /// +y down.
    YDown,
    /// +z up (the rig's level pose).
    ZUp,
    /// +z down.
    ZDown,
}

impl SixPosition {
    /// All six, in the order the app asks for them.
    pub const ALL: [SixPosition; 6] = [
        SixPosition::ZUp,
        SixPosition::ZDown,
        SixPosition::XUp,
        SixPosition::XDown,
        SixPosition::YUp,
        SixPosition::YDown,
    ];
    /// The sensor axis along gravity (0 x, 1 y, 2 z) and whether it points up.
    pub fn axis_up(self) -> (usize, bool) {
        match self {
            Self::XUp => (0, true),
            Self::XDown => (0, false),
            Self::YUp => (1, true),
            Self::YDown => (1, false),
            Self::ZUp => (2, true),
            Self::ZDown => (2, false),
        }
    }
    /// Index in [`SixPosition::ALL`].
    pub fn index(self) -> usize {
        Self::ALL.iter().position(|p| *p == self).unwrap_or(0)
    }
}

impl std::fmt::Display for SixPosition {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let (axis, up) = self.axis_up();
        let name = ["x", "y", "z"][axis];
        write!(f, "+{name} {}", if up { "up" } else { "down" })
    }
}

/// The mean raw accelerometer reading of one static orientation [m/s²], checked to be at rest
/// and to have the expected axis along gravity (|reading| > g/2 with the right sign).
pub fn accel_position_mean(
    position: SixPosition,
    raw: &[ImuSample],
    g_mps2: f64,
) -> Result<[f64; 3], CalibrationError> {
    let what = format!("accelerometer {position}");
    let (mean, spread) = mean_and_spread(raw, |s| s.accel_mps2);
    check_rest(
        &what,
        raw.len(),
        spread,
        "accel [m/s²]",
        REST_ACCEL_SPREAD_MPS2,
    )?;
    let (axis, up) = position.axis_up();
    let expected = if up { g_mps2 } else { -g_mps2 };
    let along = mean[axis] * expected.signum();
    if along.is_nan() || along <= 0.5 * g_mps2 {
        return Err(CalibrationError::WrongOrientation {
            position,
            axis,
            reading_m_per_s2: mean[axis],
            expected_m_per_s2: expected,
        });
    }
    Ok(mean)
}

/// The six-position accelerometer solve: per axis k, with f⁺ its mean reading pointing up
/// and f⁻ pointing down, offset = (f⁺ + f⁻)/2 and scale = 2g/(f⁺ − f⁻), so that the corrected
/// (f − offset)·scale reads ±g (the standard static "six-position" / tumble test: IEEE Std
/// 1293-1998 §12 for accelerometers; Titterton & Weston, *Strapdown Inertial Navigation
/// Technology*, 2nd ed., §8.6). Cross-axis terms are not identified by it and are left out.
/// `means[i]` is the mean of position [`SixPosition::ALL`]`[i]`.
pub fn six_position_solve(
    means: &[Option<[f64; 3]>; 6],
    g_mps2: f64,
) -> Result<([f64; 3], [f64; 3]), CalibrationError> {
    let mut offset = [0.0; 3];
    let mut scale = [1.0; 3];
    for axis in 0..3 {
        let pick = |up: bool| {
            let p = SixPosition::ALL
                .into_iter()
                .find(|p| p.axis_up() == (axis, up))
                .unwrap_or(SixPosition::ZUp);
            means[p.index()]
                .map(|m| m[axis])
                .ok_or(CalibrationError::Missing(p))
        };
        let (fp, fm) = (pick(true)?, pick(false)?);
        offset[axis] = (fp + fm) / 2.0;
        scale[axis] = 2.0 * g_mps2 / (fp - fm);
    }
    let c = RigCalibration {
        accel_offset_m_per_s2: offset,
        accel_scale: scale,
        ..Default::default()
    };
    c.validate().map_err(CalibrationError::Implausible)?;
    Ok((offset, scale))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample(gyro: [f64; 3], accel: [f64; 3]) -> ImuSample {
        ImuSample {
            gyro_dps: gyro,
            accel_mps2: accel,
            mag_ut: [20.0, 0.0, -40.0],
        }
    }

    #[test]
    fn gyro_bias_is_the_mean_at_rest_and_motion_or_too_few_samples_are_refused() {
        // ±0.2 °/s alternating noise about a bias of (0.5, −1.25, 2): the mean is exact.
        let raw: Vec<_> = (0..100)
            .map(|i| {
                let n = if i % 2 == 0 { 0.2 } else { -0.2 };
                sample([0.5 + n, -1.25 - n, 2.0 + n], [0.0, 0.0, 9.81])
            })
            .collect();
        let b = gyro_bias_from_rest(&raw).expect("at rest");
        for (got, want) in b.iter().zip([0.5, -1.25, 2.0]) {
            assert!((got - want).abs() < 1e-12, "{b:?}");
        }
        let mut moving = raw.clone();
        moving[40].gyro_dps[1] = 30.0;
        assert!(matches!(
            gyro_bias_from_rest(&moving),
            Err(CalibrationError::NotAtRest { axis: 1, .. })
        ));
        assert!(matches!(
            gyro_bias_from_rest(&raw[..10]),
            Err(CalibrationError::TooFewSamples { got: 10, .. })
        ));
    }

    /// Readings of a sensor with known offset o and scale error k: f = g_true/k + o, so that
    /// the correction (f − o)·k gives g_true back.
    fn six_means(o: [f64; 3], k: [f64; 3], g: f64) -> [Option<[f64; 3]>; 6] {
        let mut m = [None; 6];
        for p in SixPosition::ALL {
            let (axis, up) = p.axis_up();
            let mut truth = [0.0; 3];
            truth[axis] = if up { g } else { -g };
            m[p.index()] = Some([0, 1, 2].map(|i| truth[i] / k[i] + o[i]));
        }
        m
    }

    #[test]
    fn six_position_solve_recovers_a_known_offset_and_scale() {
        let g = crate::units::STANDARD_GRAVITY;
        let (o, k) = ([0.12, -0.3, 0.45], [1.02, 0.97, 1.005]);
        let (off, sc) = six_position_solve(&six_means(o, k, g), g).expect("solve");
        for i in 0..3 {
            assert!((off[i] - o[i]).abs() < 1e-12, "offset {off:?}");
            assert!((sc[i] - k[i]).abs() < 1e-12, "scale {sc:?}");
        }
        // Worked by hand for z: up 9.9, down −9.7 → offset 0.1, scale 2·9.80665/19.6.
        let mut m = six_means([0.0; 3], [1.0; 3], g);
        m[SixPosition::ZUp.index()] = Some([0.0, 0.0, 9.9]);
        m[SixPosition::ZDown.index()] = Some([0.0, 0.0, -9.7]);
        let (off, sc) = six_position_solve(&m, g).expect("solve");
        assert!((off[2] - 0.1).abs() < 1e-12);
        assert!((sc[2] - 2.0 * g / 19.6).abs() < 1e-12);
        // The corrected readings are ±g in every position.
        let cal = RigCalibration {
            accel_offset_m_per_s2: off,
            accel_scale: sc,
            ..Default::default()
        };
        let up = cal.correct(&sample([0.0; 3], [0.0, 0.0, 9.9]));
        assert!((up.accel_mps2[2] - g).abs() < 1e-12);
    }

    #[test]
    fn a_missing_position_or_a_wrong_orientation_is_refused_with_what_to_do() {
        let g = 9.81;
        let mut m = six_means([0.0; 3], [1.0; 3], g);
        m[SixPosition::YDown.index()] = None;
        assert_eq!(
            six_position_solve(&m, g),
            Err(CalibrationError::Missing(SixPosition::YDown))
        );
        // Captured level (z up) while the app asked for +x up.
        let level: Vec<_> = (0..60).map(|_| sample([0.0; 3], [0.0, 0.0, g])).collect();
        let e = accel_position_mean(SixPosition::XUp, &level, g).expect_err("wrong face");
        assert!(e.to_string().contains("+x up"), "{e}");
        let m = accel_position_mean(SixPosition::ZUp, &level, g).expect("level is z up");
        assert!(
            m[0] == 0.0 && m[1] == 0.0 && (m[2] - g).abs() < 1e-12,
            "{m:?}"
        );
    }

    #[test]
    fn correct_and_uncorrect_are_inverse_and_the_magnetometer_is_untouched() {
        let cal = RigCalibration {
            gyro_bias_deg_per_s: [0.5, -1.0, 0.25],
            accel_offset_m_per_s2: [0.1, -0.2, 0.3],
            accel_scale: [1.01, 0.99, 1.02],
            esc_zero_duty_pct: [51.0, 50.5, 49.5, 50.0],
        };
        let raw = sample([1.0, 2.0, 3.0], [0.5, -0.5, 9.7]);
        let c = cal.correct(&raw);
        assert_eq!(c.gyro_dps, [0.5, 3.0, 2.75]);
        assert!((c.accel_mps2[2] - (9.7 - 0.3) * 1.02).abs() < 1e-12);
        assert_eq!(c.mag_ut, raw.mag_ut);
        let back = cal.uncorrect(&c);
        for i in 0..3 {
            assert!((back.gyro_dps[i] - raw.gyro_dps[i]).abs() < 1e-12);
            assert!((back.accel_mps2[i] - raw.accel_mps2[i]).abs() < 1e-12);
        }
    }

    #[test]
    fn validation_names_the_field_and_the_value() {
        let mut c = RigCalibration::default();
        assert!(c.validate().is_ok() && c.is_identity());
        c.gyro_bias_deg_per_s[1] = f64::NAN;
        let e = c.validate().expect_err("nan");
        assert_eq!(e.field, "gyro_bias_deg_per_s[1]");
        assert!(e.reason.contains("NaN"), "{e:?}");
        let mut c = RigCalibration::default();
        c.accel_scale[2] = 0.0;
        assert_eq!(
            c.validate().expect_err("zero scale").field,
            "accel_scale[2]"
        );
        let mut c = RigCalibration::default();
        c.esc_zero_duty_pct[3] = 75.0;
        assert_eq!(c.validate().expect_err("esc").field, "esc_zero_duty_pct[3]");
    }
}
