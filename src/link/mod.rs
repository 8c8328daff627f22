//! The DTRAS link protocol v2 (docs/link-protocol.md): COBS framing, CRC-16/CCITT-FALSE,
//! sequence numbers, fixed-size little-endian messages. Bytes in, typed messages out, and back.
//!
//! Must not: open ports, spawn threads, read clocks, allocate per frame, or panic on any input.

pub mod cobs;
pub mod crc;
pub mod decoder;
pub mod message;
pub mod rtt;
pub mod wire;

pub use decoder::{FrameDecoder, LinkStats};
pub use message::{encode_frame, Message, Telemetry, MAX_BODY, MAX_FRAME};
pub use rtt::{RttSummary, RttTracker};
pub use wire::ImuWire;

/// Protocol version carried in `Hello`/`HelloAck` (2: `Telemetry` echoes the PC's `seq`).
pub const PROTOCOL_VERSION: u8 = 2;
/// Magic of the `Arm` message.
pub const ARM_MAGIC: u16 = 0xA55A;
/// MCU watchdog: outputs cut when no valid command arrives for this long [s].
pub const WATCHDOG_S: f64 = 0.100;
/// PC side: telemetry silence that trips the fault [s].
pub const TELEMETRY_TIMEOUT_S: f64 = 0.200;

/// Status bits of `Telemetry`/`Status`.
pub mod status {
    /// Motors armed.
    pub const ARMED: u8 = 1 << 0;
    /// IMU fields hold a new sample.
    pub const IMU_FRESH: u8 = 1 << 1;
    /// A duty was clamped by the ceiling.
    pub const CEILING_CLAMPED: u8 = 1 << 2;
}

/// Fault bits of `Telemetry`/`Status`.
pub mod faults {
    /// The watchdog cut the motors.
    pub const WATCHDOG: u8 = 1 << 0;
    /// A bad frame arrived since the last telemetry.
    pub const BAD_FRAME: u8 = 1 << 1;
    /// An arm request was refused.
    pub const ARM_REFUSED: u8 = 1 << 2;
    /// The IMU stopped delivering.
    pub const IMU_TIMEOUT: u8 = 1 << 3;
}

/// Duty [%] → wire units (0.01 %), clamped to 0–10000; non-finite → 0.
#[inline]
pub fn duty_to_wire(duty_pct: f64) -> u16 {
    if !duty_pct.is_finite() {
        return 0;
    }
    (duty_pct * 100.0).round().clamp(0.0, 10000.0) as u16
}

/// Wire units (0.01 %) → duty [%].
#[inline]
pub fn duty_from_wire(w: u16) -> f64 {
    f64::from(w.min(10000)) / 100.0
}
