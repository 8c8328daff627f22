//! Rig emulator: the simulated plant behind the link protocol, behaving as the rig's MCU
//! does (docs/link-protocol.md): disarmed at start, arming with magic and an idle rig,
//! 100 ms command watchdog, duty ceiling, fault bits, telemetry at a fixed rate from the first
//! `Hello` on (echoing the `seq` of the last frame received), and optional injected faults
//! (dropped and corrupted frames, latency, disconnect).
//!
//! The logic is driven by an explicit clock (`now_s`), so tests run it without threads; `run`
//! wraps it in a real-time loop on a [`Transport`].

use super::transport::{Transport, TransportError};
use crate::link::{
    self, encode_frame, faults, status, FrameDecoder, Message, Telemetry, MAX_FRAME,
};
use crate::propulsion::MotorDuties;
use crate::scenario::Scenario;
use crate::sim::PlantSim;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::collections::VecDeque;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

/// Faults to inject (all off by default).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct FaultInjection {
    /// Probability that a telemetry frame is not sent.
    pub drop: f64,
    /// Probability that a telemetry frame has one byte altered.
    pub corrupt: f64,
    /// Extra latency of every outgoing frame [ms].
    pub latency_ms: f64,
    /// Go silent (and close the port) after this time [s].
    pub disconnect_after_s: Option<f64>,
}

impl std::str::FromStr for FaultInjection {
    type Err = String;
    /// Parse `drop=0.05,corrupt=0.01,latency_ms=2,disconnect_after_s=10`.
    fn from_str(s: &str) -> Result<Self, String> {
        let mut f = FaultInjection::default();
        for part in s.split(',').map(str::trim).filter(|p| !p.is_empty()) {
            let (k, v) = part
                .split_once('=')
                .ok_or_else(|| format!("`{part}`: expected key=value"))?;
            let x: f64 = v
                .trim()
                .parse()
                .map_err(|_| format!("`{k}`: `{v}` is not a number"))?;
            if !x.is_finite() || x < 0.0 {
                return Err(format!("`{k}`: must be a finite number ≥ 0, got {v}"));
            }
            match k.trim() {
                "drop" | "corrupt" if x > 1.0 => {
                    return Err(format!("`{k}`: a probability must be ≤ 1, got {v}"))
                }
                "drop" => f.drop = x,
                "corrupt" => f.corrupt = x,
                "latency_ms" => f.latency_ms = x,
                "disconnect_after_s" => f.disconnect_after_s = Some(x),
                other => {
                    return Err(format!(
                        "unknown fault `{other}` (drop, corrupt, latency_ms, disconnect_after_s)"
                    ))
                }
            }
        }
        Ok(f)
    }
}

/// Emulator settings.
#[derive(Debug, Clone, PartialEq)]
pub struct EmulatorConfig {
    /// Telemetry rate [Hz].
    pub telemetry_hz: f64,
    /// MCU duty ceiling [%].
    pub duty_ceiling_pct: f64,
    /// Injected faults.
    pub faults: FaultInjection,
    /// Seed of the fault injector.
    pub seed: u64,
    /// Poll the port without sleeping (an MCU never oversleeps; a virtual machine's sleeps can
    /// wake 100 ms late). Costs a core.
    pub spin_wait: bool,
}

impl Default for EmulatorConfig {
    fn default() -> Self {
        Self {
            telemetry_hz: 500.0,
            duty_ceiling_pct: 74.0,
            faults: FaultInjection::default(),
            seed: 1,
            spin_wait: false,
        }
    }
}

/// What the emulator did.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct EmulatorStats {
    /// Telemetry frames put on the wire (corrupted ones included).
    pub telemetry_sent: u64,
    /// Telemetry frames deliberately not sent.
    pub dropped_injected: u64,
    /// Telemetry frames deliberately corrupted.
    pub corrupted_injected: u64,
    /// Valid commands received.
    pub commands_ok: u64,
    /// Times the watchdog cut the motors.
    pub watchdog_trips: u64,
    /// Bytes lost because nobody read the port.
    pub tx_overflow_bytes: u64,
}

/// The emulated rig.
pub struct RigEmulator {
    plant: PlantSim,
    cfg: EmulatorConfig,
    decoder: FrameDecoder,
    armed: bool,
    commanded: MotorDuties,
    last_cmd_s: f64,
    fault_bits: u8,
    clamped: bool,
    seq: u8,
    rng: ChaCha8Rng,
    outbox: VecDeque<(f64, Vec<u8>)>,
    telem_ticks: u64,
    imu_fresh: bool,
    last_imu: crate::sensors::ImuSample,
    /// Plant records of telemetry ticks not yet taken (only when observing, for logging).
    plant_records: Option<Vec<crate::sim::LoopRecord>>,
    stats: EmulatorStats,
    /// Plant time at which the watchdog last cut the motors [s].
    pub last_watchdog_cut_s: Option<f64>,
    silent: bool,
    /// Telemetry streams once a `Hello` has arrived.
    streaming: bool,
    /// `seq` of the last valid frame from the PC (echoed in telemetry).
    last_rx_seq: u8,
    /// Encoder reading at power-up: incremental encoders count from where the beam was when
    /// the MCU started, so telemetry reports counts relative to this.
    enc_at_power_up: crate::sensors::EncoderReading,
    /// Plant time of the last IMU sample [s] (for fault bit 3).
    last_imu_s: f64,
}

/// No IMU sample for this long sets fault bit 3 [s] (docs/link-protocol.md).
pub const IMU_TIMEOUT_S: f64 = 0.100;

impl RigEmulator {
    /// A disarmed rig running the scenario's plant.
    pub fn new(scenario: &Scenario, cfg: EmulatorConfig) -> Self {
        let rng = ChaCha8Rng::seed_from_u64(cfg.seed ^ 0x4641_554c);
        let plant = PlantSim::new(scenario);
        let enc_at_power_up = plant.encoders();
        Self {
            plant,
            cfg,
            decoder: FrameDecoder::new(),
            armed: false,
            commanded: MotorDuties::zero(),
            last_cmd_s: 0.0,
            fault_bits: 0,
            clamped: false,
            seq: 0,
            rng,
            outbox: VecDeque::new(),
            telem_ticks: 0,
            imu_fresh: false,
            last_imu: Default::default(),
            plant_records: None,
            stats: EmulatorStats::default(),
            last_watchdog_cut_s: None,
            silent: false,
            streaming: false,
            last_rx_seq: 0,
            enc_at_power_up,
            last_imu_s: 0.0,
        }
    }

    /// Counters.
    pub fn stats(&self) -> EmulatorStats {
        self.stats
    }
    /// Link counters of the command direction.
    pub fn link_stats(&self) -> link::LinkStats {
        self.decoder.stats()
    }
    /// Whether the motors are armed.
    pub fn armed(&self) -> bool {
        self.armed
    }
    /// The plant (true state for tests).
    pub fn plant(&self) -> &PlantSim {
        &self.plant
    }
    /// When the last valid command arrived [s] (the watchdog's reference).
    pub fn last_command_s(&self) -> f64 {
        self.last_cmd_s
    }
    /// Whether the emulator has gone silent (injected disconnect).
    pub fn disconnected(&self) -> bool {
        self.silent
    }

    fn queue(&mut self, now_s: f64, msg: &Message) {
        let mut f = [0u8; MAX_FRAME];
        let n = encode_frame(msg, self.seq, &mut f);
        self.seq = self.seq.wrapping_add(1);
        self.outbox
            .push_back((now_s + self.cfg.faults.latency_ms / 1000.0, f[..n].to_vec()));
    }

    fn status_bits(&self) -> u8 {
        let mut s = 0;
        if self.armed {
            s |= status::ARMED;
        }
        if self.clamped {
            s |= status::CEILING_CLAMPED;
        }
        s
    }

    fn apply_outputs(&mut self) {
        let out = if self.armed {
            let c = self.commanded.clamped(self.cfg.duty_ceiling_pct);
            self.clamped = c != self.commanded.clamped(100.0);
            c
        } else {
            // Disarmed, nothing is clamped (status bit 2 is "armed and a duty above the
            // ceiling", docs/link-protocol.md).
            self.clamped = false;
            MotorDuties::zero()
        };
        self.plant.set_duties(&out);
    }

    /// Bytes from the PC.
    pub fn receive(&mut self, now_s: f64, bytes: &[u8]) {
        if self.silent {
            return;
        }
        let mut msgs: Vec<Message> = Vec::new();
        let before = self.decoder.stats();
        let mut last_seq = None;
        self.decoder.feed(bytes, |seq, m| {
            last_seq = Some(seq);
            msgs.push(m);
        });
        if let Some(seq) = last_seq {
            self.last_rx_seq = seq;
        }
        let after = self.decoder.stats();
        if after.crc_errors + after.malformed > before.crc_errors + before.malformed {
            self.fault_bits |= faults::BAD_FRAME;
        }
        for m in msgs {
            match m {
                Message::Hello { .. } => {
                    self.streaming = true;
                    let ack = Message::HelloAck {
                        version: link::PROTOCOL_VERSION,
                        duty_ceiling: link::duty_to_wire(self.cfg.duty_ceiling_pct),
                        telemetry_hz: self.cfg.telemetry_hz.round() as u16,
                    };
                    self.queue(now_s, &ack);
                }
                Message::SetDuties { duties } => {
                    self.stats.commands_ok += 1;
                    self.last_cmd_s = now_s;
                    self.commanded = MotorDuties::from_array(duties.map(link::duty_from_wire));
                }
                Message::Heartbeat { .. } => {
                    self.stats.commands_ok += 1;
                    self.last_cmd_s = now_s;
                }
                Message::Arm { magic } => {
                    self.last_cmd_s = now_s;
                    let idle = self.commanded.to_array().iter().all(|d| *d <= 50.0);
                    if magic == link::ARM_MAGIC && idle {
                        self.armed = true;
                        self.fault_bits &= !(faults::WATCHDOG | faults::ARM_REFUSED);
                    } else {
                        self.fault_bits |= faults::ARM_REFUSED;
                    }
                    // Status reports the outputs as they are after this message.
                    self.apply_outputs();
                    let st = Message::Status {
                        status: self.status_bits(),
                        faults: self.fault_bits,
                        echo_type: 0x03,
                    };
                    self.queue(now_s, &st);
                }
                Message::Disarm => {
                    self.armed = false;
                    self.apply_outputs();
                    let st = Message::Status {
                        status: self.status_bits(),
                        faults: self.fault_bits,
                        echo_type: 0x04,
                    };
                    self.queue(now_s, &st);
                }
                // MCU→PC messages arriving at the MCU are ignored.
                Message::HelloAck { .. } | Message::Telemetry(_) | Message::Status { .. } => {}
            }
        }
        self.apply_outputs();
    }

    /// Advance the plant to `now_s`, running the watchdog at every plant step and queueing
    /// telemetry frames as they fall due.
    pub fn advance(&mut self, now_s: f64) {
        if self.silent {
            return;
        }
        let dt = 1.0 / self.plant.plant_hz();
        while self.plant.time_s() + dt <= now_s + 1e-12 {
            let t_end = self.plant.time_s() + dt;
            // Watchdog: cut before a step that would end past the deadline.
            if self.armed && t_end - self.last_cmd_s >= link::WATCHDOG_S {
                self.armed = false;
                self.fault_bits |= faults::WATCHDOG;
                self.stats.watchdog_trips += 1;
                self.last_watchdog_cut_s = Some(self.plant.time_s());
                self.apply_outputs();
            }
            self.plant.step();
            if let Some(s) = self.plant.take_imu() {
                self.last_imu = s;
                self.imu_fresh = true;
                self.last_imu_s = self.plant.time_s();
                self.fault_bits &= !faults::IMU_TIMEOUT;
            } else if self.plant.time_s() - self.last_imu_s > IMU_TIMEOUT_S {
                // Level, not latched: set while no sample for 100 ms (docs/link-protocol.md).
                self.fault_bits |= faults::IMU_TIMEOUT;
            }
            let due = (self.plant.time_s() * self.cfg.telemetry_hz + 1e-9).floor() as u64;
            if due > self.telem_ticks {
                self.telem_ticks = due;
                // Logged whether or not a client listens: the plant runs either way.
                self.push_plant_record();
                if self.streaming {
                    self.emit_telemetry(now_s);
                }
            }
            if let Some(d) = self.cfg.faults.disconnect_after_s {
                if self.plant.time_s() >= d {
                    self.silent = true;
                    self.outbox.clear();
                    return;
                }
            }
        }
    }

    /// Telemetry of the plant's present state, put on the wire at `now_s`: a frame of a step
    /// that catches up on late wall time still leaves now, carrying the latest echo, so an
    /// injected latency is never undercut.
    /// Keep a plant record (true state, sensors, duties, motors; no reference or estimate:
    /// the MCU has none) of every telemetry tick for [`RigEmulator::take_plant_records`].
    pub fn observe_plant(&mut self) {
        self.plant_records.get_or_insert_with(Vec::new);
    }

    /// The plant records of the telemetry ticks since the last call (empty unless
    /// [`RigEmulator::observe_plant`] was called). Taken before fault injection, and whether or
    /// not a client listens: what the rig did, not what reached the PC.
    pub fn take_plant_records(&mut self) -> Vec<crate::sim::LoopRecord> {
        self.plant_records
            .as_mut()
            .map(std::mem::take)
            .unwrap_or_default()
    }

    /// A plant record of this telemetry tick, when observing.
    fn push_plant_record(&mut self) {
        let Some(buf) = &mut self.plant_records else {
            return;
        };
        buf.push(crate::sim::LoopRecord {
            t_s: self.plant.time_s(),
            reference: Default::default(),
            truth: self.plant.state(),
            truth_accel_rad_s2: self.plant.accel_rad_s2(),
            imu: self.last_imu,
            imu_fresh: self.imu_fresh,
            encoders: self.plant.encoders(),
            estimate: Default::default(),
            duties: self.plant.duties(),
            thrust_n: self.plant.thrusts_n(),
            motor_rpm: self.plant.motor_rad_s().map(crate::units::rad_s_to_rpm),
            current_a: self.plant.currents_a(),
            armed: self.armed,
        });
    }

    fn emit_telemetry(&mut self, now_s: f64) {
        let t = self.plant.time_s();
        let enc = self.plant.encoders();
        let enc0 = self.enc_at_power_up;
        let wire = link::ImuWire::from_sample(&self.last_imu);
        let echo = self.plant.duties().to_array().map(link::duty_to_wire);
        let mut st = self.status_bits();
        if self.imu_fresh {
            st |= status::IMU_FRESH;
        }
        let msg = Message::Telemetry(Telemetry {
            mcu_time_us: (t * 1e6) as u64 as u32,
            enc_pitch: (enc.pitch_counts - enc0.pitch_counts) as i32,
            enc_yaw: (enc.yaw_counts - enc0.yaw_counts) as i32,
            gyro: wire.gyro,
            accel: wire.accel,
            mag: wire.mag,
            duty_echo: echo,
            status: st,
            faults: self.fault_bits,
            cmd_echo: self.last_rx_seq,
        });
        self.imu_fresh = false;
        self.fault_bits &= !faults::BAD_FRAME;
        let f = &self.cfg.faults;
        if f.drop > 0.0 && self.rng.random::<f64>() < f.drop {
            self.seq = self.seq.wrapping_add(1);
            self.stats.dropped_injected += 1;
            return;
        }
        let corrupt = f.corrupt > 0.0 && self.rng.random::<f64>() < f.corrupt;
        self.queue(now_s, &msg);
        self.stats.telemetry_sent += 1;
        if corrupt {
            if let Some((_, frame)) = self.outbox.back_mut() {
                // Alter one byte before the delimiter, never into a delimiter.
                let n = frame.len().saturating_sub(1).max(1);
                let i = self.rng.random_range(0..n);
                // A new non-zero value different from the old one (COBS bytes are never 0).
                let old = frame[i].max(1);
                let y = self.rng.random_range(1u8..=254);
                frame[i] = if y >= old { y + 1 } else { y };
                self.stats.corrupted_injected += 1;
            }
        }
    }

    /// Frames whose (latency-delayed) send time has come.
    pub fn take_output(&mut self, now_s: f64) -> Vec<u8> {
        let mut out = Vec::new();
        while let Some((due, _)) = self.outbox.front() {
            if *due > now_s + 1e-12 {
                break;
            }
            if let Some((_, f)) = self.outbox.pop_front() {
                out.extend(f);
            }
        }
        out
    }

    /// Real-time loop on a transport until `stop` is set or an injected disconnect.
    pub fn run<T: Transport>(
        self,
        port: T,
        stop: &AtomicBool,
    ) -> Result<EmulatorStats, TransportError> {
        self.run_observed(port, stop, |_| {})
    }

    /// [`RigEmulator::run`], calling `observe` after every pass of the loop (to take plant
    /// records and watch arming for a log; it must not block: the rig's timing depends on it).
    pub fn run_observed<T: Transport>(
        mut self,
        mut port: T,
        stop: &AtomicBool,
        mut observe: impl FnMut(&mut Self),
    ) -> Result<EmulatorStats, TransportError> {
        let start = Instant::now();
        let mut buf = [0u8; 1024];
        while !stop.load(Ordering::Relaxed) {
            let wait = if self.cfg.spin_wait {
                Duration::ZERO
            } else {
                Duration::from_micros(300)
            };
            let n = port.read(&mut buf, wait)?;
            let now = start.elapsed().as_secs_f64();
            if n > 0 {
                self.receive(now, &buf[..n]);
            }
            self.advance(now);
            let out = self.take_output(now);
            if !out.is_empty() {
                match port.write_all(&out) {
                    Ok(()) => {}
                    // Nobody is reading the other end: a UART just sends; the bytes are lost.
                    Err(TransportError::Io { source, .. })
                        if matches!(
                            source.kind(),
                            std::io::ErrorKind::TimedOut | std::io::ErrorKind::WouldBlock
                        ) =>
                    {
                        self.stats.tx_overflow_bytes += out.len() as u64;
                    }
                    Err(e) => return Err(e),
                }
            }
            observe(&mut self);
            if self.silent {
                break;
            }
        }
        Ok(self.stats)
    }
}
