//! The UM7 binary packet protocol (vendor datasheet rev 1.6; `../shared/STACK.md` summary):
//! bytes in, typed packets out ([`Decoder`]), commands back ([`command`]), and an emulated
//! sensor on an explicit clock ([`emulator`]).
//!
//! ```text
//! 's' 'n' 'p' | PT | ADDR | data (0, 4 or 4·BL bytes) | CHK_hi CHK_lo
//! PT bit 7: has data, 6: batch, 5..2: batch length BL, 1: hidden, 0: command failed
//! CHK: 16-bit sum of every preceding byte, 's' 'n' 'p' included; all fields big-endian
//! ```
//!
//! Must not: open ports, spawn threads, read clocks, or panic on any byte sequence.

pub mod command;
pub mod decoder;
pub mod emulator;
pub mod imu_source;
pub mod registers;

pub use decoder::{Decoder, DecoderStats, Packet};
pub use emulator::{Um7Emulator, Um7EmulatorConfig, Um7Motion};
pub use imu_source::Um7ImuSource;
pub use registers::{register_name, register_value, RegisterValue};

/// Packet-type bit: the packet carries data.
pub const PT_HAS_DATA: u8 = 0x80;
/// Packet-type bit: batch operation.
pub const PT_IS_BATCH: u8 = 0x40;
/// Packet-type bit: hidden register space.
pub const PT_HIDDEN: u8 = 0x02;
/// Packet-type bit: command failed.
pub const PT_COMMAND_FAILED: u8 = 0x01;

/// Number of data bytes a packet type announces (0, 4 or 4·BL).
#[inline]
pub fn data_len(pt: u8) -> usize {
    if pt & PT_HAS_DATA == 0 {
        0
    } else if pt & PT_IS_BATCH != 0 {
        4 * ((pt >> 2) & 0x0F) as usize
    } else {
        4
    }
}

/// 16-bit checksum: the sum of all bytes (header included), wrapping.
#[inline]
pub fn checksum(bytes: &[u8]) -> u16 {
    bytes
        .iter()
        .fold(0u16, |s, b| s.wrapping_add(u16::from(*b)))
}
