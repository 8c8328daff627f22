//! UM7 register names and their physical values (datasheet rev 1.6 register map).

/// A register's value in physical units, as `dtras um7 decode` prints it.
#[derive(Debug, Clone, PartialEq)]
pub enum RegisterValue {
    /// Values in physical units (deg, deg/s, m/s², s, …).
    Values(Vec<f64>),
    /// An unrecognised or configuration register: the raw 32-bit word.
    Raw(u32),
}

/// Register name (without the DREG_/CREG_ prefix); `None` when unknown.
pub fn register_name(addr: u8) -> Option<&'static str> {
    Some(match addr {
        0x00 => "COM_SETTINGS",
        0x01 => "COM_RATES1",
        0x02 => "COM_RATES2",
        0x03 => "COM_RATES3",
        0x04 => "COM_RATES4",
        0x05 => "COM_RATES5",
        0x06 => "COM_RATES6",
        0x07 => "COM_RATES7",
        0x55 => "HEALTH",
        0x56 => "GYRO_RAW_XY",
        0x57 => "GYRO_RAW_Z",
        0x58 => "GYRO_RAW_TIME",
        0x59 => "ACCEL_RAW_XY",
        0x5A => "ACCEL_RAW_Z",
        0x5B => "ACCEL_RAW_TIME",
        0x5C => "MAG_RAW_XY",
        0x5D => "MAG_RAW_Z",
        0x5E => "MAG_RAW_TIME",
        0x5F => "TEMPERATURE",
        0x60 => "TEMPERATURE_TIME",
        0x61 => "GYRO_PROC_X",
        0x62 => "GYRO_PROC_Y",
        0x63 => "GYRO_PROC_Z",
        0x64 => "GYRO_PROC_TIME",
        0x65 => "ACCEL_PROC_X",
        0x66 => "ACCEL_PROC_Y",
        0x67 => "ACCEL_PROC_Z",
        0x68 => "ACCEL_PROC_TIME",
        0x69 => "MAG_PROC_X",
        0x6A => "MAG_PROC_Y",
        0x6B => "MAG_PROC_Z",
        0x6C => "MAG_PROC_TIME",
        0x6D => "QUAT_AB",
        0x6E => "QUAT_CD",
        0x6F => "QUAT_TIME",
        0x70 => "EULER_PHI_THETA",
        0x71 => "EULER_PSI",
        0x72 => "EULER_PHI_THETA_DOT",
        0x73 => "EULER_PSI_DOT",
        0x74 => "EULER_TIME",
        0xAA => "GET_FW_REVISION",
        0xAB => "FLASH_COMMIT",
        0xAC => "RESET_TO_FACTORY",
        0xAD => "ZERO_GYROS",
        0xB3 => "RESET_EKF",
        0xFD => "BAD_CHECKSUM",
        0xFE => "UNKNOWN_ADDRESS",
        0xFF => "INVALID_BATCH_SIZE",
        _ => return None,
    })
}

/// Euler angle scale: int16 counts per degree.
pub const EULER_COUNTS_PER_DEG: f64 = 91.02222;
/// Euler rate scale: int16 counts per deg/s.
pub const EULER_RATE_COUNTS_PER_DPS: f64 = 16.0;

/// Physical value of a data register (float registers → [v]; raw XY → [x, y]; raw Z → [z];
/// 0x70 → [roll, pitch] deg; 0x71 → [yaw] deg; 0x72 → [roll rate, pitch rate] deg/s;
/// 0x73 → [yaw rate]; anything else → raw u32).
pub fn register_value(addr: u8, word: u32) -> RegisterValue {
    let hi = f64::from((word >> 16) as u16 as i16);
    let lo = f64::from(word as u16 as i16);
    match addr {
        0x58 | 0x5B | 0x5E | 0x5F | 0x60 | 0x61..=0x6C | 0x6F | 0x74 => {
            RegisterValue::Values(vec![f64::from(f32::from_bits(word))])
        }
        0x56 | 0x59 | 0x5C => RegisterValue::Values(vec![hi, lo]),
        0x57 | 0x5A | 0x5D => RegisterValue::Values(vec![hi]),
        0x70 => RegisterValue::Values(vec![hi / EULER_COUNTS_PER_DEG, lo / EULER_COUNTS_PER_DEG]),
        0x71 => RegisterValue::Values(vec![hi / EULER_COUNTS_PER_DEG]),
        0x72 => RegisterValue::Values(vec![
            hi / EULER_RATE_COUNTS_PER_DPS,
            lo / EULER_RATE_COUNTS_PER_DPS,
        ]),
        0x73 => RegisterValue::Values(vec![hi / EULER_RATE_COUNTS_PER_DPS]),
        _ => RegisterValue::Raw(word),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn euler_registers_scale_to_degrees() {
        let word = (u32::from((-9102i16) as u16) << 16) | u32::from(4551u16);
        match register_value(0x70, word) {
            RegisterValue::Values(v) => {
                assert!((v[0] + 100.0).abs() < 0.01 && (v[1] - 50.0).abs() < 0.01);
            }
            other => panic!("{other:?}"),
        }
        assert_eq!(
            register_value(0x73, (160u32) << 16),
            RegisterValue::Values(vec![10.0])
        );
        assert_eq!(register_value(0x55, 7), RegisterValue::Raw(7));
    }
}
