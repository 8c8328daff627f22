//! An emulated UM7 on an explicit clock: it broadcasts processed gyro, accel and mag packets
//! at the rates of its rate registers (0x03 individual, 0x04 the all-processed batch) from a
//! fixed or scripted motion plus an injected gyro bias, and answers register writes and the
//! ZERO_GYROS, GET_FW_REVISION and RESET_EKF commands as the real sensor does
//! ([`super::command`]'s module doc). ZERO_GYROS averages the raw gyro for
//! [`Um7EmulatorConfig::zero_gyros_s`] and then trims it away, answering COMMAND_COMPLETE.
//!
//! Faults to inject: corrupted packets (one data byte altered), non-finite gyro values,
//! commands answered with the failed bit or not at all, and silence.
//!
//! Must not: open ports, spawn threads or read clocks (`hardware::Um7Pty` runs it in real time
//! on a pseudo-terminal).

use super::command::{self, ALL_PROCESSED_COUNT, ALL_PROCESSED_FIRST};
use super::imu_source::AxisMap;
use super::{Decoder, Packet, PT_COMMAND_FAILED, PT_HAS_DATA, PT_IS_BATCH};
use crate::sensors::ImuSample;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// What the emulated sensor feels (rig axes of `sensors`: x toward the main-beam end, y left,
/// z up), before its gyro bias and trim.
#[derive(Debug, Clone, PartialEq)]
pub enum Um7Motion {
    /// The same sample at every instant.
    Fixed(ImuSample),
    /// `base` plus a sine on the gyro: `gyro_amplitude_dps · sin(2π·freq_hz·t)`.
    Sine {
        /// The sample the sine is added to.
        base: ImuSample,
        /// Amplitude per gyro axis [°/s].
        gyro_amplitude_dps: [f64; 3],
        /// Frequency [Hz].
        freq_hz: f64,
    },
}

impl Um7Motion {
    /// At rest and level: gyro 0, accel (0, 0, 9.81) m/s², mag 48 µT at 56° dip (the defaults
    /// of `src/sensors/imu.rs`, as the firmware harness's `--plant none`).
    pub fn rest() -> Self {
        Um7Motion::Fixed(ImuSample {
            gyro_dps: [0.0; 3],
            accel_mps2: [0.0, 0.0, 9.81],
            mag_ut: [26.84, 0.0, -39.79],
        })
    }

    /// The sample at time `t_s`.
    pub fn at(&self, t_s: f64) -> ImuSample {
        match self {
            Um7Motion::Fixed(s) => *s,
            Um7Motion::Sine {
                base,
                gyro_amplitude_dps,
                freq_hz,
            } => {
                let k = (std::f64::consts::TAU * freq_hz * t_s).sin();
                let mut s = *base;
                for (g, a) in s.gyro_dps.iter_mut().zip(gyro_amplitude_dps) {
                    *g += a * k;
                }
                s
            }
        }
    }
}

/// How the emulated UM7 answers commands and register writes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum CommandReplies {
    /// As the real sensor: COMMAND_COMPLETE when done.
    #[default]
    Answer,
    /// Every command answered with the command-failed bit set (nothing changes).
    Fail,
    /// Commands are not answered (nothing changes).
    Ignore,
}

/// Settings of the emulated UM7.
#[derive(Debug, Clone, PartialEq)]
pub struct Um7EmulatorConfig {
    /// All-processed broadcast rate at power-up [Hz] (register 0x04; 0 = off).
    pub all_processed_rate_hz: u8,
    /// What the sensor feels.
    pub motion: Um7Motion,
    /// Gyro bias added to the motion [°/s, rig axes] (ZERO_GYROS removes it).
    pub gyro_bias_dps: [f64; 3],
    /// How long ZERO_GYROS averages before it answers [s].
    pub zero_gyros_s: f64,
    /// Probability that a broadcast packet has one data or checksum byte altered (never one
    /// that already carries a NaN).
    pub corrupt: f64,
    /// Probability that a broadcast carries a NaN gyro x (valid checksum).
    pub non_finite: f64,
    /// How commands are answered.
    pub replies: CommandReplies,
    /// Seed of the fault injector.
    pub seed: u64,
    /// Mounting: UM7 axes to rig axes (the inverse is applied to what it sends).
    pub axes: AxisMap,
    /// µT per unit of the UM7's unit-normalised magnetometer.
    pub mag_scale_ut: f64,
}

impl Default for Um7EmulatorConfig {
    fn default() -> Self {
        Self {
            all_processed_rate_hz: 100,
            motion: Um7Motion::rest(),
            gyro_bias_dps: [0.0; 3],
            zero_gyros_s: 0.5,
            corrupt: 0.0,
            non_finite: 0.0,
            replies: CommandReplies::Answer,
            seed: 1,
            axes: AxisMap::default(),
            mag_scale_ut: 48.0,
        }
    }
}

/// What the emulated UM7 did.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Um7EmulatorStats {
    /// Broadcast packets put out (corrupted and non-finite ones included).
    pub broadcasts_sent: u64,
    /// Broadcast packets deliberately corrupted.
    pub corrupted_injected: u64,
    /// Broadcast packets deliberately given a NaN gyro value.
    pub non_finite_injected: u64,
    /// Replies sent to commands and register writes (failures included).
    pub replies_sent: u64,
    /// Packets received with a bad checksum.
    pub bad_packets_received: u64,
    /// Gyro zeroings completed.
    pub zeroings: u64,
}

/// One broadcast stream: a rate and the packets sent since the rate was set.
#[derive(Debug, Clone, Copy)]
struct Stream {
    rate_hz: u8,
    origin_s: f64,
    sent: u64,
}

impl Stream {
    fn new(rate_hz: u8) -> Self {
        Self {
            rate_hz,
            origin_s: 0.0,
            sent: 0,
        }
    }
    /// A new rate from `now_s` on.
    fn set(&mut self, rate_hz: u8, now_s: f64) {
        *self = Self {
            rate_hz,
            origin_s: now_s,
            sent: 0,
        };
    }
    /// The time of the next packet, if it is due by `now_s`.
    fn due(&self, now_s: f64) -> Option<f64> {
        if self.rate_hz == 0 {
            return None;
        }
        let t = self.origin_s + (self.sent + 1) as f64 / f64::from(self.rate_hz);
        (t <= now_s + 1e-12).then_some(t)
    }
}

/// Which packet a stream sends.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Kind {
    All,
    Accel,
    Mag,
    Gyro,
}

/// The emulated UM7 (see module doc).
#[derive(Debug, Clone)]
pub struct Um7Emulator {
    cfg: Um7EmulatorConfig,
    decoder: Decoder,
    regs: [u32; 256],
    /// Streams in the order packets due at the same instant go out (gyro last: it completes a
    /// sample, as on the real sensor).
    streams: [(Kind, Stream); 4],
    trim_dps: [f64; 3],
    zeroing_since_s: Option<f64>,
    rng: ChaCha8Rng,
    out: Vec<u8>,
    silent: bool,
    stats: Um7EmulatorStats,
}

/// Baud code of 115 200 in COM_SETTINGS bits 31..28 (the UM7's default).
const BAUD_CODE_115200: u32 = 5;

impl Um7Emulator {
    /// A freshly powered-up UM7.
    pub fn new(cfg: Um7EmulatorConfig) -> Self {
        let mut regs = [0u32; 256];
        regs[0x00] = BAUD_CODE_115200 << 28;
        regs[usize::from(command::REG_COM_RATES4)] = u32::from(cfg.all_processed_rate_hz);
        let rng = ChaCha8Rng::seed_from_u64(cfg.seed ^ 0x554d_3745);
        Self {
            streams: [
                (Kind::All, Stream::new(cfg.all_processed_rate_hz)),
                (Kind::Accel, Stream::new(0)),
                (Kind::Mag, Stream::new(0)),
                (Kind::Gyro, Stream::new(0)),
            ],
            cfg,
            decoder: Decoder::new(),
            regs,
            trim_dps: [0.0; 3],
            zeroing_since_s: None,
            rng,
            out: Vec::new(),
            silent: false,
            stats: Um7EmulatorStats::default(),
        }
    }

    /// Counters.
    pub fn stats(&self) -> Um7EmulatorStats {
        self.stats
    }
    /// The all-processed broadcast rate now [Hz].
    pub fn all_processed_rate_hz(&self) -> u8 {
        self.streams[0].1.rate_hz
    }
    /// The gyro trim set by the last ZERO_GYROS [°/s, rig axes].
    pub fn gyro_trim_dps(&self) -> [f64; 3] {
        self.trim_dps
    }
    /// Whether a ZERO_GYROS is averaging.
    pub fn zeroing(&self) -> bool {
        self.zeroing_since_s.is_some()
    }
    /// A register's value.
    pub fn register(&self, addr: u8) -> u32 {
        self.regs[usize::from(addr)]
    }
    /// Stop (true) or resume (false) sending anything, as a sensor without power.
    pub fn set_silent(&mut self, silent: bool) {
        self.silent = silent;
    }

    fn reply(&mut self, pt: u8, addr: u8, data: &[u8]) {
        self.out.extend(command::packet(pt, addr, data));
        self.stats.replies_sent += 1;
    }

    /// Bytes from the PC at `now_s`.
    pub fn receive(&mut self, now_s: f64, bytes: &[u8]) {
        if self.silent {
            return;
        }
        let before = self.decoder.stats().rejected_packets;
        let mut packets: Vec<Packet> = Vec::new();
        self.decoder.feed(bytes, |p| packets.push(p));
        let bad = self.decoder.stats().rejected_packets - before;
        self.stats.bad_packets_received += bad;
        if self.cfg.replies == CommandReplies::Ignore {
            return;
        }
        for _ in 0..bad {
            self.reply(0, command::ADDR_BAD_CHECKSUM, &[]);
        }
        for p in packets {
            self.on_packet(now_s, &p);
        }
    }

    fn on_packet(&mut self, now_s: f64, p: &Packet) {
        let addr = p.address;
        if self.cfg.replies == CommandReplies::Fail {
            self.reply(PT_COMMAND_FAILED, addr, &[]);
            return;
        }
        let writes = !p.data().is_empty();
        match addr {
            command::CMD_ZERO_GYROS => {
                // Answered when the averaging is done (see `advance`).
                self.zeroing_since_s = Some(now_s);
            }
            command::CMD_GET_FW_REVISION => self.reply(PT_HAS_DATA, addr, b"EMU7"),
            command::CMD_RESET_EKF => self.reply(0, addr, &[]),
            // Configuration registers: written (a batch writes several) or read.
            0x00..=0x54 if writes => {
                let regs: Vec<(u8, u32)> = p.registers().collect();
                for (a, v) in regs {
                    self.write_register(now_s, a, v);
                }
                self.reply(0, addr, &[]);
            }
            0x00..=0x54 => {
                let n = if p.is_batch() {
                    usize::from((p.packet_type >> 2) & 0x0F)
                } else {
                    1
                };
                let mut data = Vec::with_capacity(4 * n);
                for k in 0..n {
                    let a = usize::from(addr) + k;
                    data.extend(self.regs.get(a).copied().unwrap_or(0).to_be_bytes());
                }
                let pt = if p.is_batch() {
                    PT_HAS_DATA | PT_IS_BATCH | (n as u8) << 2
                } else {
                    PT_HAS_DATA
                };
                self.reply(pt, addr, &data);
            }
            _ => self.reply(0, command::ADDR_UNKNOWN_ADDRESS, &[]),
        }
    }

    fn write_register(&mut self, now_s: f64, addr: u8, value: u32) {
        self.regs[usize::from(addr)] = value;
        let byte = |shift: u32| ((value >> shift) & 0xFF) as u8;
        match addr {
            command::REG_COM_RATES3 => {
                for (kind, s) in &mut self.streams {
                    let r = match kind {
                        Kind::Accel => byte(24),
                        Kind::Gyro => byte(16),
                        Kind::Mag => byte(8),
                        Kind::All => continue,
                    };
                    s.set(r, now_s);
                }
            }
            command::REG_COM_RATES4 => self.streams[0].1.set(byte(0), now_s),
            _ => {}
        }
    }

    /// The gyro the sensor outputs at `t_s` without the trim [°/s, rig axes].
    fn raw_gyro(&self, t_s: f64) -> [f64; 3] {
        let g = self.cfg.motion.at(t_s).gyro_dps;
        [0, 1, 2].map(|i| g[i] + self.cfg.gyro_bias_dps[i])
    }

    /// Advance to `now_s`: finish a zeroing that is due, then put out every broadcast due.
    pub fn advance(&mut self, now_s: f64) {
        if self.silent {
            return;
        }
        if let Some(t0) = self.zeroing_since_s {
            let t1 = t0 + self.cfg.zero_gyros_s;
            if now_s >= t1 {
                // The average over the window at 1 kHz, as the sensor samples its gyros.
                let n = ((self.cfg.zero_gyros_s * 1000.0).round() as usize).max(1);
                let mut sum = [0.0; 3];
                for k in 0..n {
                    let g = self.raw_gyro(t0 + k as f64 * 1e-3);
                    for i in 0..3 {
                        sum[i] += g[i];
                    }
                }
                self.trim_dps = sum.map(|s| -s / n as f64);
                self.zeroing_since_s = None;
                self.stats.zeroings += 1;
                self.reply(0, command::CMD_ZERO_GYROS, &[]);
            }
        }
        loop {
            // The earliest due packet; ties go in stream order.
            let mut next: Option<(usize, f64)> = None;
            for (i, (_, s)) in self.streams.iter().enumerate() {
                if let Some(t) = s.due(now_s) {
                    if next.is_none_or(|(_, tn)| t < tn - 1e-12) {
                        next = Some((i, t));
                    }
                }
            }
            let Some((i, t)) = next else { break };
            self.streams[i].1.sent += 1;
            let kind = self.streams[i].0;
            self.broadcast(kind, t);
        }
    }

    fn broadcast(&mut self, kind: Kind, t_s: f64) {
        let s = self.cfg.motion.at(t_s);
        let raw = self.raw_gyro(t_s);
        let mut gyro = self
            .cfg
            .axes
            .to_um7([0, 1, 2].map(|i| raw[i] + self.trim_dps[i]));
        let nan = self.cfg.non_finite > 0.0 && self.rng.random::<f64>() < self.cfg.non_finite;
        if nan {
            gyro[0] = f64::NAN;
            self.stats.non_finite_injected += 1;
        }
        let accel = self.cfg.axes.to_um7(s.accel_mps2);
        let mag = self
            .cfg
            .axes
            .to_um7(s.mag_ut)
            .map(|v| v / self.cfg.mag_scale_ut);
        let mut data = Vec::with_capacity(48);
        let mut push = |v: [f64; 3]| {
            for x in v.into_iter().chain([t_s]) {
                data.extend((x as f32).to_be_bytes());
            }
        };
        let first = match kind {
            Kind::All => {
                push(gyro);
                push(accel);
                push(mag);
                ALL_PROCESSED_FIRST
            }
            Kind::Gyro => {
                push(gyro);
                0x61
            }
            Kind::Accel => {
                push(accel);
                0x65
            }
            Kind::Mag => {
                push(mag);
                0x69
            }
        };
        let count = (data.len() / 4) as u8;
        debug_assert!(count <= ALL_PROCESSED_COUNT);
        let mut p = command::packet(PT_HAS_DATA | PT_IS_BATCH | (count << 2), first, &data);
        // At most one fault a packet, so that each is counted once on the other side.
        if !nan && self.cfg.corrupt > 0.0 && self.rng.random::<f64>() < self.cfg.corrupt {
            // A data or checksum byte (never the header, PT or address: the packet's length
            // stays as announced, so exactly this packet fails its checksum).
            let i = self.rng.random_range(5..p.len());
            p[i] ^= self.rng.random_range(1u8..=255);
            self.stats.corrupted_injected += 1;
        }
        self.out.extend(p);
        self.stats.broadcasts_sent += 1;
    }

    /// The bytes put out since the last call.
    pub fn take_output(&mut self) -> Vec<u8> {
        std::mem::take(&mut self.out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::um7::{decoder::decode_all, Um7ImuSource};

    fn samples(bytes: &[u8]) -> Vec<ImuSample> {
        let (packets, _) = decode_all(bytes);
        let mut src = Um7ImuSource::default();
        packets.iter().filter_map(|p| src.push(p)).collect()
    }

    #[test]
    fn broadcasts_at_the_register_rate_and_reads_back_in_rig_axes() {
        let mut e = Um7Emulator::new(Um7EmulatorConfig {
            gyro_bias_dps: [1.5, -2.25, 3.0],
            ..Default::default()
        });
        e.advance(1.0);
        let s = samples(&e.take_output());
        assert_eq!(s.len(), 100);
        assert_eq!(s[0].gyro_dps, [1.5, -2.25, 3.0]);
        assert!((s[0].accel_mps2[2] - 9.81).abs() < 1e-5);
        assert!((s[0].mag_ut[0] - 26.84).abs() < 1e-4);
        // A new rate, answered with COMMAND_COMPLETE at register 4.
        e.receive(1.0, &command::set_all_processed_rate(20));
        let (replies, _) = decode_all(&e.take_output());
        assert_eq!(
            command::reply_to(&replies[0], command::REG_COM_RATES4),
            Some(command::Reply::Complete)
        );
        e.advance(2.0);
        assert_eq!(samples(&e.take_output()).len(), 20);
        // The individual processed streams make samples too (gyro completes each).
        e.receive(2.0, &command::set_all_processed_rate(0));
        e.receive(2.0, &command::set_processed_rates(10, 10, 10));
        e.take_output();
        e.advance(3.0);
        assert_eq!(samples(&e.take_output()).len(), 10);
    }

    #[test]
    fn zero_gyros_answers_after_averaging_and_removes_the_bias() {
        let mut e = Um7Emulator::new(Um7EmulatorConfig {
            gyro_bias_dps: [1.5, -2.25, 3.0],
            ..Default::default()
        });
        e.receive(0.0, &command::zero_gyros());
        e.advance(0.3);
        let (p, _) = decode_all(&e.take_output());
        assert!(p
            .iter()
            .all(|p| command::reply_to(p, command::CMD_ZERO_GYROS).is_none()));
        e.advance(0.6);
        let out = e.take_output();
        let (p, _) = decode_all(&out);
        assert!(p.iter().any(
            |p| command::reply_to(p, command::CMD_ZERO_GYROS) == Some(command::Reply::Complete)
        ));
        e.advance(1.0);
        let s = samples(&e.take_output());
        assert!(s.iter().all(|s| s.gyro_dps.iter().all(|g| g.abs() < 1e-6)));
    }

    #[test]
    fn failing_and_silent_modes_and_bad_packets() {
        let mut e = Um7Emulator::new(Um7EmulatorConfig {
            replies: CommandReplies::Fail,
            ..Default::default()
        });
        e.receive(0.0, &command::set_all_processed_rate(20));
        let (p, _) = decode_all(&e.take_output());
        assert_eq!(
            command::reply_to(&p[0], command::REG_COM_RATES4),
            Some(command::Reply::Failed)
        );
        assert_eq!(e.all_processed_rate_hz(), 100, "nothing changed");
        let mut e = Um7Emulator::new(Um7EmulatorConfig::default());
        let mut bad = command::zero_gyros();
        bad[6] ^= 1;
        e.receive(0.0, &bad);
        let (p, _) = decode_all(&e.take_output());
        assert_eq!(p[0].address, command::ADDR_BAD_CHECKSUM);
        e.set_silent(true);
        e.advance(1.0);
        assert!(e.take_output().is_empty());
    }
}
