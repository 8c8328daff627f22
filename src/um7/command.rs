//! UM7 command builder: packets to read, batch-read and write registers, set broadcast rates,
//! zero the gyros and read the firmware revision; and how the UM7 answers them ([`reply_to`]).
//!
//! The UM7 answers a register write or a command with a packet at the same address and no
//! data (COMMAND_COMPLETE), with the command-failed bit set when it failed; a packet it could
//! not take is answered at address 253 (bad checksum), 254 (unknown address) or 255 (bad batch
//! size).

use super::{checksum, PT_HAS_DATA, PT_IS_BATCH};

/// Register 0x05 (CREG_COM_RATES4… in rev 1.6 numbering: quaternion rate 31..24, Euler 23..16).
pub const REG_EULER_RATE: u8 = 0x05;
/// Register 0x03, CREG_COM_RATES3: processed accel 31..24, gyro 23..16, mag 15..8 [Hz] (each
/// its own packet).
pub const REG_COM_RATES3: u8 = 0x03;
/// Register 0x04, CREG_COM_RATES4: bits 7..0 the rate [Hz] of the all-processed batch (gyro,
/// accel, mag and their times, registers 0x61–0x6C, in one packet).
pub const REG_COM_RATES4: u8 = 0x04;
/// First register of the all-processed batch (processed gyro x).
pub const ALL_PROCESSED_FIRST: u8 = 0x61;
/// Registers in the all-processed batch (gyro, accel, mag: x, y, z, time each).
pub const ALL_PROCESSED_COUNT: u8 = 12;
/// Bytes of one all-processed batch packet on the wire (header 5, 48 data, checksum 2).
pub const ALL_PROCESSED_PACKET_BYTES: u32 = 55;
/// Reply address: the UM7 received a packet with a bad checksum.
pub const ADDR_BAD_CHECKSUM: u8 = 0xFD;
/// Reply address: the UM7 received a packet for an unknown address.
pub const ADDR_UNKNOWN_ADDRESS: u8 = 0xFE;
/// Reply address: the UM7 received a batch of a size it cannot take.
pub const ADDR_BAD_BATCH_SIZE: u8 = 0xFF;
/// Command: get firmware revision.
pub const CMD_GET_FW_REVISION: u8 = 0xAA;
/// Command: zero gyros.
pub const CMD_ZERO_GYROS: u8 = 0xAD;
/// Command: reset the on-board EKF.
pub const CMD_RESET_EKF: u8 = 0xB3;

/// Build a packet with its checksum.
pub fn packet(pt: u8, addr: u8, data: &[u8]) -> Vec<u8> {
    let mut v = Vec::with_capacity(7 + data.len());
    v.extend_from_slice(b"snp");
    v.push(pt);
    v.push(addr);
    v.extend_from_slice(data);
    let c = checksum(&v);
    v.extend_from_slice(&c.to_be_bytes());
    v
}

/// Read one register (or run a command when `addr` is a command address).
pub fn read_register(addr: u8) -> Vec<u8> {
    packet(0, addr, &[])
}

/// Read the firmware revision (`73 6E 70 00 AA 01 FB`).
pub fn read_firmware_revision() -> Vec<u8> {
    read_register(CMD_GET_FW_REVISION)
}

/// Zero the gyros (the rig must be still).
pub fn zero_gyros() -> Vec<u8> {
    read_register(CMD_ZERO_GYROS)
}

/// Batch-read `count` (1–15) registers from `addr`; `None` for a count the protocol cannot carry.
pub fn batch_read(addr: u8, count: u8) -> Option<Vec<u8>> {
    if !(1..=15).contains(&count) {
        return None;
    }
    Some(packet(PT_IS_BATCH | (count << 2), addr, &[]))
}

/// Write a 32-bit value into a register.
pub fn write_register(addr: u8, value: u32) -> Vec<u8> {
    packet(PT_HAS_DATA, addr, &value.to_be_bytes())
}

/// Set the Euler-angle broadcast rate [Hz] (register 5, bits 23..16; the other fields of the
/// register are written as 0, i.e. quaternion broadcast off).
pub fn set_euler_rate(rate_hz: u8) -> Vec<u8> {
    write_register(REG_EULER_RATE, u32::from(rate_hz) << 16)
}

/// Set a broadcast-rate field: register `addr` (0x01–0x07), bit offset of the field, rate [Hz].
pub fn set_broadcast_rate(addr: u8, shift: u8, rate_hz: u8) -> Option<Vec<u8>> {
    if !(0x01..=0x07).contains(&addr) || shift > 24 || shift % 8 != 0 {
        return None;
    }
    Some(write_register(addr, u32::from(rate_hz) << shift))
}

/// Set the all-processed broadcast rate [Hz] (register 0x04, bits 7..0; 0 = off).
pub fn set_all_processed_rate(rate_hz: u8) -> Vec<u8> {
    write_register(REG_COM_RATES4, u32::from(rate_hz))
}

/// Set the individual processed accel, gyro and mag broadcast rates [Hz] (register 0x03).
pub fn set_processed_rates(accel_hz: u8, gyro_hz: u8, mag_hz: u8) -> Vec<u8> {
    write_register(
        REG_COM_RATES3,
        (u32::from(accel_hz) << 24) | (u32::from(gyro_hz) << 16) | (u32::from(mag_hz) << 8),
    )
}

/// The highest all-processed broadcast rate a link at `baud_bd` carries [Hz] (10 bits a byte).
pub fn max_all_processed_rate_hz(baud_bd: u32) -> f64 {
    f64::from(baud_bd) / (10.0 * f64::from(ALL_PROCESSED_PACKET_BYTES))
}

/// Why a broadcast rate cannot be set.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RateError {
    /// Not a whole number of hertz in 1–255 (what the rate register holds).
    #[error("UM7 broadcast rate must be a whole number of Hz in 1–255, got {got_hz}")]
    OutOfRange {
        /// The rate asked for [Hz].
        got_hz: f64,
    },
    /// More packets than the serial link carries.
    #[error("UM7 broadcast rate {rate_hz} Hz is more than {baud_bd} baud carries (at most {max_hz:.0} Hz of 55-byte packets)")]
    TooFastForBaud {
        /// The rate asked for [Hz].
        rate_hz: u8,
        /// The port's baud rate.
        baud_bd: u32,
        /// The most the link carries [Hz].
        max_hz: f64,
    },
}

/// A broadcast rate [Hz] the UM7 can send at `baud_bd` (`None`: the baud is not known).
pub fn valid_rate(rate_hz: f64, baud_bd: Option<u32>) -> Result<u8, RateError> {
    if !(rate_hz.is_finite() && rate_hz.fract() == 0.0 && (1.0..=255.0).contains(&rate_hz)) {
        return Err(RateError::OutOfRange { got_hz: rate_hz });
    }
    let r = rate_hz as u8;
    if let Some(b) = baud_bd {
        let max_hz = max_all_processed_rate_hz(b);
        if f64::from(r) > max_hz {
            return Err(RateError::TooFastForBaud {
                rate_hz: r,
                baud_bd: b,
                max_hz,
            });
        }
    }
    Ok(r)
}

/// How the UM7 answered a packet sent to register or command `addr`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Reply {
    /// COMMAND_COMPLETE (or the register's data, for a read).
    Complete,
    /// The command-failed bit was set.
    Failed,
    /// The UM7 saw a bad checksum (address 253).
    BadChecksum,
    /// The UM7 does not know the address (254).
    UnknownAddress,
    /// The UM7 cannot take the batch size (255).
    BadBatchSize,
}

impl std::fmt::Display for Reply {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Reply::Complete => "command complete",
            Reply::Failed => "command failed",
            Reply::BadChecksum => "bad checksum",
            Reply::UnknownAddress => "unknown address",
            Reply::BadBatchSize => "bad batch size",
        })
    }
}

/// Whether `p` answers a packet sent to `addr`, and how (`None`: it does not, e.g. a broadcast).
pub fn reply_to(p: &super::Packet, addr: u8) -> Option<Reply> {
    match p.address {
        a if a == addr && p.command_failed() => Some(Reply::Failed),
        a if a == addr => Some(Reply::Complete),
        ADDR_BAD_CHECKSUM => Some(Reply::BadChecksum),
        ADDR_UNKNOWN_ADDRESS => Some(Reply::UnknownAddress),
        ADDR_BAD_BATCH_SIZE => Some(Reply::BadBatchSize),
        _ => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn hex(v: &[u8]) -> String {
        v.iter()
            .map(|b| format!("{b:02X}"))
            .collect::<Vec<_>>()
            .join(" ")
    }

    #[test]
    fn worked_examples_from_the_datasheet_are_produced() {
        assert_eq!(hex(&read_firmware_revision()), "73 6E 70 00 AA 01 FB");
        assert_eq!(
            hex(&set_euler_rate(100)),
            "73 6E 70 80 05 00 64 00 00 02 3A"
        );
        assert_eq!(
            hex(&batch_read(0x70, 5).expect("valid count")),
            "73 6E 70 54 70 02 15"
        );
        assert!(batch_read(0x70, 16).is_none());
        assert_eq!(
            hex(&set_all_processed_rate(50)),
            "73 6E 70 80 04 00 00 00 32 02 07"
        );
    }

    #[test]
    fn rates_are_checked_against_the_register_and_the_baud() {
        assert_eq!(valid_rate(100.0, Some(115_200)), Ok(100));
        assert!(matches!(
            valid_rate(0.0, None),
            Err(RateError::OutOfRange { .. })
        ));
        assert!(matches!(
            valid_rate(20.5, None),
            Err(RateError::OutOfRange { .. })
        ));
        // 115200 baud carries 209 Hz of 55-byte packets.
        let e = valid_rate(250.0, Some(115_200)).unwrap_err();
        assert!(e.to_string().contains("209 Hz"), "{e}");
        assert_eq!(valid_rate(250.0, Some(460_800)), Ok(250));
    }
}
