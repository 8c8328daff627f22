//! The IMU's scaling on the wire (docs/link-protocol.md, `Telemetry`): gyro in 1/16 °/s
//! (the UM7's own rate scaling), accelerometer in 0.01 m/s², magnetometer in 0.1 µT, each an
//! `i16`. Both ends use these: the rig's side (emulator, firmware) to send, the PC's loop to
//! read.
//!
//! Must not: allocate or panic (out-of-range values saturate, non-finite ones send 0).

use crate::sensors::ImuSample;

/// Wire units per °/s of the gyro fields.
pub const GYRO_PER_DPS: f64 = 16.0;
/// Wire units per m/s² of the accelerometer fields.
pub const ACCEL_PER_MPS2: f64 = 100.0;
/// Wire units per µT of the magnetometer fields.
pub const MAG_PER_UT: f64 = 10.0;

/// The three IMU fields of a `Telemetry` frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct ImuWire {
    /// Gyro [1/16 °/s].
    pub gyro: [i16; 3],
    /// Accelerometer [0.01 m/s²].
    pub accel: [i16; 3],
    /// Magnetometer [0.1 µT].
    pub mag: [i16; 3],
}

fn to_i16(v: f64) -> i16 {
    if v.is_finite() {
        v.round().clamp(f64::from(i16::MIN), f64::from(i16::MAX)) as i16
    } else {
        0
    }
}

impl ImuWire {
    /// A raw sample in wire units (saturating; non-finite → 0).
    pub fn from_sample(s: &ImuSample) -> Self {
        Self {
            gyro: s.gyro_dps.map(|v| to_i16(v * GYRO_PER_DPS)),
            accel: s.accel_mps2.map(|v| to_i16(v * ACCEL_PER_MPS2)),
            mag: s.mag_ut.map(|v| to_i16(v * MAG_PER_UT)),
        }
    }

    /// The raw sample these wire values stand for.
    pub fn to_sample(&self) -> ImuSample {
        ImuSample {
            gyro_dps: self.gyro.map(|v| f64::from(v) / GYRO_PER_DPS),
            accel_mps2: self.accel.map(|v| f64::from(v) / ACCEL_PER_MPS2),
            mag_ut: self.mag.map(|v| f64::from(v) / MAG_PER_UT),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_sample_survives_the_wire_to_its_resolution_and_saturates_beyond_it() {
        let s = ImuSample {
            gyro_dps: [1.0, -250.5, 0.03],
            accel_mps2: [0.0, 9.81, -1.234],
            mag_ut: [48.0, -12.34, 5000.0],
        };
        let back = ImuWire::from_sample(&s).to_sample();
        assert_eq!(back.gyro_dps, [1.0, -250.5, 0.0]);
        assert_eq!(back.accel_mps2, [0.0, 9.81, -1.23]);
        assert_eq!(back.mag_ut[..2], [48.0, -12.3]);
        assert_eq!(
            back.mag_ut[2],
            f64::from(i16::MAX) / MAG_PER_UT,
            "saturates"
        );
        let nan = ImuSample {
            gyro_dps: [f64::NAN, f64::INFINITY, f64::NEG_INFINITY],
            ..s
        };
        assert_eq!(ImuWire::from_sample(&nan).gyro, [0, 0, 0]);
    }
}
