//! UM7 command builder: packets to read, batch-read and write registers, set broadcast rates,
//! zero the gyros and read the firmware revision.

use super::{checksum, PT_HAS_DATA, PT_IS_BATCH};

/// Register 0x05 (CREG_COM_RATES4… in rev 1.6 numbering: quaternion rate 31..24, Euler 23..16).
pub const REG_EULER_RATE: u8 = 0x05;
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
    }
}
