//! Link messages and their fixed little-endian layouts (docs/link-protocol.md).

use super::{cobs, crc::crc16};

/// Largest body: type + seq + 41-byte telemetry + CRC, with room to spare.
pub const MAX_BODY: usize = 64;
/// Largest encoded frame: COBS overhead + delimiter.
pub const MAX_FRAME: usize = MAX_BODY + 2;

/// Telemetry from the MCU (raw integers, as on the wire).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Telemetry {
    /// µs since MCU reset.
    pub mcu_time_us: u32,
    /// Pitch encoder counts.
    pub enc_pitch: i32,
    /// Yaw encoder counts.
    pub enc_yaw: i32,
    /// Gyro [1/16 °/s].
    pub gyro: [i16; 3],
    /// Accelerometer [0.01 m/s²].
    pub accel: [i16; 3],
    /// Magnetometer [0.1 µT].
    pub mag: [i16; 3],
    /// Duties the outputs carry [0.01 %] (down, up, left, right).
    pub duty_echo: [u16; 4],
    /// Status bits ([`super::status`]).
    pub status: u8,
    /// Fault bits ([`super::faults`]).
    pub faults: u8,
    /// `seq` of the last valid frame the MCU received from the PC (v2; round-trip latency).
    pub cmd_echo: u8,
}

/// A link message.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Message {
    /// PC → MCU: start, with the PC's protocol version.
    Hello {
        /// Protocol version.
        version: u8,
    },
    /// PC → MCU: four duties [0.01 %] (down, up, left, right).
    SetDuties {
        /// Duties.
        duties: [u16; 4],
    },
    /// PC → MCU: arm (with magic).
    Arm {
        /// Must be [`super::ARM_MAGIC`].
        magic: u16,
    },
    /// PC → MCU: disarm now.
    Disarm,
    /// PC → MCU: keep-alive.
    Heartbeat {
        /// PC time [ms], wrapping.
        pc_time_ms: u16,
    },
    /// MCU → PC: handshake answer.
    HelloAck {
        /// MCU protocol version.
        version: u8,
        /// MCU duty ceiling [0.01 %].
        duty_ceiling: u16,
        /// Telemetry rate [Hz].
        telemetry_hz: u16,
    },
    /// MCU → PC: telemetry.
    Telemetry(Telemetry),
    /// MCU → PC: status report.
    Status {
        /// Status bits.
        status: u8,
        /// Fault bits.
        faults: u8,
        /// Type of the message this answers.
        echo_type: u8,
    },
}

impl Message {
    /// Type byte.
    pub fn type_byte(&self) -> u8 {
        match self {
            Message::Hello { .. } => 0x01,
            Message::SetDuties { .. } => 0x02,
            Message::Arm { .. } => 0x03,
            Message::Disarm => 0x04,
            Message::Heartbeat { .. } => 0x05,
            Message::HelloAck { .. } => 0x81,
            Message::Telemetry(_) => 0x82,
            Message::Status { .. } => 0x83,
        }
    }

    /// Payload size of a type, `None` for unknown types.
    pub fn payload_len(type_byte: u8) -> Option<usize> {
        Some(match type_byte {
            0x01 => 1,
            0x02 => 8,
            0x03 => 2,
            0x04 => 0,
            0x05 => 2,
            0x81 => 5,
            0x82 => 41,
            0x83 => 3,
            _ => return None,
        })
    }

    /// Write the payload into `out` (sized by `payload_len`); returns the length.
    fn write_payload(&self, out: &mut [u8; MAX_BODY]) -> usize {
        let mut w = Writer { buf: out, n: 0 };
        match *self {
            Message::Hello { version } => w.u8(version),
            Message::SetDuties { duties } => duties.iter().for_each(|d| w.u16(*d)),
            Message::Arm { magic } => w.u16(magic),
            Message::Disarm => {}
            Message::Heartbeat { pc_time_ms } => w.u16(pc_time_ms),
            Message::HelloAck {
                version,
                duty_ceiling,
                telemetry_hz,
            } => {
                w.u8(version);
                w.u16(duty_ceiling);
                w.u16(telemetry_hz);
            }
            Message::Telemetry(t) => {
                w.u32(t.mcu_time_us);
                w.i32(t.enc_pitch);
                w.i32(t.enc_yaw);
                for v in t.gyro.iter().chain(&t.accel).chain(&t.mag) {
                    w.u16(*v as u16);
                }
                t.duty_echo.iter().for_each(|d| w.u16(*d));
                w.u8(t.status);
                w.u8(t.faults);
                w.u8(t.cmd_echo);
            }
            Message::Status {
                status,
                faults,
                echo_type,
            } => {
                w.u8(status);
                w.u8(faults);
                w.u8(echo_type);
            }
        }
        w.n
    }

    /// Parse a payload of a known type (length already checked).
    fn parse(type_byte: u8, p: &[u8]) -> Option<Message> {
        let mut r = Reader { buf: p, i: 0 };
        Some(match type_byte {
            0x01 => Message::Hello { version: r.u8()? },
            0x02 => Message::SetDuties {
                duties: [r.u16()?, r.u16()?, r.u16()?, r.u16()?],
            },
            0x03 => Message::Arm { magic: r.u16()? },
            0x04 => Message::Disarm,
            0x05 => Message::Heartbeat {
                pc_time_ms: r.u16()?,
            },
            0x81 => Message::HelloAck {
                version: r.u8()?,
                duty_ceiling: r.u16()?,
                telemetry_hz: r.u16()?,
            },
            0x82 => {
                let mcu_time_us = r.u32()?;
                let enc_pitch = r.u32()? as i32;
                let enc_yaw = r.u32()? as i32;
                let mut tri = [[0i16; 3]; 3];
                for t in &mut tri {
                    for v in t.iter_mut() {
                        *v = r.u16()? as i16;
                    }
                }
                let duty_echo = [r.u16()?, r.u16()?, r.u16()?, r.u16()?];
                Message::Telemetry(Telemetry {
                    mcu_time_us,
                    enc_pitch,
                    enc_yaw,
                    gyro: tri[0],
                    accel: tri[1],
                    mag: tri[2],
                    duty_echo,
                    status: r.u8()?,
                    faults: r.u8()?,
                    cmd_echo: r.u8()?,
                })
            }
            0x83 => Message::Status {
                status: r.u8()?,
                faults: r.u8()?,
                echo_type: r.u8()?,
            },
            _ => return None,
        })
    }

    /// Parse a decoded body `type | seq | payload | crc` whose CRC has been checked.
    /// Returns (seq, message); `None` for an unknown type or a wrong payload length.
    pub fn from_body(body: &[u8]) -> Option<(u8, Message)> {
        if body.len() < 4 {
            return None;
        }
        let t = body[0];
        let len = Self::payload_len(t)?;
        if body.len() != 2 + len + 2 {
            return None;
        }
        Some((body[1], Self::parse(t, &body[2..2 + len])?))
    }
}

struct Writer<'a> {
    buf: &'a mut [u8; MAX_BODY],
    n: usize,
}

impl Writer<'_> {
    fn u8(&mut self, v: u8) {
        if let Some(b) = self.buf.get_mut(self.n) {
            *b = v;
            self.n += 1;
        }
    }
    fn u16(&mut self, v: u16) {
        v.to_le_bytes().iter().for_each(|b| self.u8(*b));
    }
    fn u32(&mut self, v: u32) {
        v.to_le_bytes().iter().for_each(|b| self.u8(*b));
    }
    fn i32(&mut self, v: i32) {
        self.u32(v as u32);
    }
}

struct Reader<'a> {
    buf: &'a [u8],
    i: usize,
}

impl Reader<'_> {
    fn u8(&mut self) -> Option<u8> {
        let v = *self.buf.get(self.i)?;
        self.i += 1;
        Some(v)
    }
    fn u16(&mut self) -> Option<u16> {
        Some(u16::from_le_bytes([self.u8()?, self.u8()?]))
    }
    fn u32(&mut self) -> Option<u32> {
        Some(u32::from_le_bytes([
            self.u8()?,
            self.u8()?,
            self.u8()?,
            self.u8()?,
        ]))
    }
}

/// Encode one frame (`COBS(type | seq | payload | crc) 0x00`) into `out`; returns its length.
pub fn encode_frame(msg: &Message, seq: u8, out: &mut [u8; MAX_FRAME]) -> usize {
    let mut body = [0u8; MAX_BODY];
    let mut payload = [0u8; MAX_BODY];
    let n = msg.write_payload(&mut payload);
    body[0] = msg.type_byte();
    body[1] = seq;
    body[2..2 + n].copy_from_slice(&payload[..n]);
    let crc = crc16(&body[..2 + n]);
    body[2 + n..4 + n].copy_from_slice(&crc.to_le_bytes());
    // MAX_FRAME leaves room for COBS overhead of a MAX_BODY body and the delimiter.
    let m = cobs::encode(&body[..4 + n], &mut out[..MAX_FRAME - 1]).unwrap_or(0);
    out[m] = 0;
    m + 1
}
