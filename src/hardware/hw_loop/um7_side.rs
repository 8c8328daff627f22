//! The hardware loop's UM7 side: the IMU from a UM7 on its own serial port (the thesis wiring:
//! UM7 on RS-232 to the PC) while the rig link carries duties and encoders.
//!
//! Every tick the loop reads the UM7 port without waiting (as it reads the link), feeds the
//! bytes to the push decoder (`crate::um7`) and the newest complete sample becomes the tick's
//! IMU measurement, exactly where a link IMU sample would go; the IMU in the rig's telemetry
//! is then ignored. Non-finite values are refused by [`Um7ImuSource`] (counted, not fed).
//!
//! Staleness: no sample for [`UM7_STALE_S`] marks the UM7 stale in [`Um7Status`] (and the
//! recording, `um7_silent` / `um7_back`). The loop then runs on: the estimator predicts without
//! IMU updates (encoders still update the filters that use them) and the motors are not
//! stopped, as with a rig whose telemetry reports its IMU timed out (fault bit 3). A lost UM7
//! port is reopened every [`super::HwLoopConfig::reconnect_interval_s`].
//!
//! Commands ([`Um7Command`]): the broadcast rate (register 0x03 individual processed rates
//! off, then 0x04 the all-processed batch rate) and ZERO_GYROS, one at a time, each step
//! waiting for the UM7's reply; the outcome is a [`Um7CommandReport`].
//!
//! Must not: touch the supervisor or the rig link: a UM7 problem never arms, disarms or faults.

use super::HardwareLoop;
use crate::hardware::transport::Transport;
use crate::sensors::ImuSample;
use crate::um7::command::{self, Reply};
use crate::um7::{Decoder, Um7ImuSource};
use serde_json::json;
use std::collections::VecDeque;
use std::time::Duration;

/// No UM7 sample for this long marks it stale [s] (the link's telemetry timeout).
pub const UM7_STALE_S: f64 = 0.200;
/// How long a register write waits for the UM7's reply [s].
pub const UM7_REGISTER_REPLY_TIMEOUT_S: f64 = 0.5;
/// How long ZERO_GYROS waits for the UM7's reply [s] (the sensor averages its gyros first).
pub const UM7_ZERO_GYROS_REPLY_TIMEOUT_S: f64 = 3.0;

/// Where the hardware loop takes its IMU samples from.
#[derive(Debug, Clone, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
pub enum ImuSourceChoice {
    /// The IMU fields of the rig's telemetry (the UM7 wired to the MCU).
    #[default]
    RigLink,
    /// A UM7 on its own serial port.
    Um7Port {
        /// Port path (e.g. /dev/ttyUSB1).
        path: String,
        /// Baud rate (the UM7's default is 115 200).
        baud_bd: u32,
    },
}

impl ImuSourceChoice {
    /// Open the UM7's port (`None` for the rig link).
    #[cfg(feature = "hardware")]
    pub fn open(
        &self,
    ) -> Result<Option<Box<dyn Transport>>, crate::hardware::transport::TransportError> {
        match self {
            ImuSourceChoice::RigLink => Ok(None),
            ImuSourceChoice::Um7Port { path, baud_bd } => Ok(Some(Box::new(
                crate::hardware::transport::open_port(path, *baud_bd)?,
            ))),
        }
    }
}

/// A command for the UM7 on its own port.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Um7Command {
    /// Broadcast the processed gyro, accel and mag as one batch at this rate [Hz] (1–255,
    /// checked by [`command::valid_rate`]); the individual processed broadcasts go off.
    SetBroadcastRate {
        /// Rate [Hz].
        rate_hz: u8,
    },
    /// ZERO_GYROS: the UM7 averages its gyros and trims the bias away (keep the rig still).
    ZeroGyros,
}

impl std::fmt::Display for Um7Command {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Um7Command::SetBroadcastRate { rate_hz } => {
                write!(f, "set broadcast rate {rate_hz} Hz")
            }
            Um7Command::ZeroGyros => write!(f, "zero gyros"),
        }
    }
}

/// Why a UM7 command did not succeed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum Um7CommandError {
    /// The IMU comes from the rig link: there is no UM7 port to send to.
    #[error("UM7 {command}: the IMU comes from the rig link (no UM7 port)")]
    NoUm7Port {
        /// The command.
        command: Um7Command,
    },
    /// Another command is still waiting for its reply.
    #[error("UM7 {command}: still waiting for the reply to {pending}")]
    Busy {
        /// The command refused.
        command: Um7Command,
        /// The one in progress.
        pending: Um7Command,
    },
    /// No reply in time.
    #[error("UM7 {command}: no reply at register 0x{register:02X} within {waited_s:.1} s")]
    Timeout {
        /// The command.
        command: Um7Command,
        /// The register or command address written.
        register: u8,
        /// How long it waited [s].
        waited_s: f64,
    },
    /// The UM7 answered with a failure.
    #[error("UM7 {command}: the UM7 answered {reply} at register 0x{register:02X}")]
    Refused {
        /// The command.
        command: Um7Command,
        /// The register or command address written.
        register: u8,
        /// What it answered.
        reply: Reply,
    },
    /// The port failed (write error or lost).
    #[error("UM7 {command}: port {port}: {error}")]
    Port {
        /// The command.
        command: Um7Command,
        /// The UM7's port.
        port: String,
        /// The port error.
        error: String,
    },
}

/// A finished UM7 command.
#[derive(Debug, Clone, PartialEq)]
pub struct Um7CommandReport {
    /// Increases with every command (the UI shows a new result once).
    pub id: u64,
    /// The command.
    pub command: Um7Command,
    /// How long it took [s], or why it failed.
    pub result: Result<f64, Um7CommandError>,
}

/// What the loop knows about the UM7 on its own port.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Um7Status {
    /// The UM7's port.
    pub port: String,
    /// Packets with a valid checksum.
    pub packets_ok: u64,
    /// Candidate packets rejected (checksum mismatch).
    pub bad_packets: u64,
    /// Bytes skipped while searching for a packet header.
    pub junk_bytes: u64,
    /// Samples given to the estimator (at most one a tick, as from the rig link).
    pub samples_fed: u64,
    /// Samples replaced by a newer one that arrived in the same tick (the loop was late).
    pub samples_superseded: u64,
    /// Samples refused because a value was not finite.
    pub non_finite_refused: u64,
    /// Time since the last sample [s] (`None` before the first).
    pub last_sample_age_s: Option<f64>,
    /// No sample for [`UM7_STALE_S`]: the estimator predicts without IMU updates.
    pub stale: bool,
    /// Samples per second over the last whole second.
    pub sample_rate_hz: f64,
    /// Whether the port is lost (the loop is reopening it).
    pub port_lost: bool,
    /// The error that lost the port, while it is lost.
    pub port_error: Option<String>,
    /// The command waiting for its reply.
    pub pending: Option<Um7Command>,
    /// The last finished command.
    pub last_command: Option<Um7CommandReport>,
}

/// A command in progress: the writes still to send, and the one waiting for its reply.
#[derive(Debug)]
struct Pending {
    command: Um7Command,
    steps: VecDeque<(u8, Vec<u8>)>,
    register: u8,
    started_s: f64,
    sent_s: f64,
    timeout_s: f64,
}

/// The UM7 port's state inside the loop (see module doc).
pub(super) struct Um7Side {
    port: Box<dyn Transport>,
    decoder: Decoder,
    source: Um7ImuSource,
    samples: u64,
    superseded: u64,
    started_s: Option<f64>,
    last_sample_s: Option<f64>,
    stale: bool,
    window: (f64, u64),
    rate_hz: f64,
    lost: bool,
    last_reopen_try_s: f64,
    port_error: Option<String>,
    pending: Option<Pending>,
    last_report: Option<Um7CommandReport>,
    next_id: u64,
}

/// An event for the recording: kind and detail.
type Um7Event = (&'static str, serde_json::Value);

impl Um7Side {
    pub(super) fn new(port: Box<dyn Transport>) -> Self {
        Self {
            port,
            decoder: Decoder::new(),
            source: Um7ImuSource::default(),
            samples: 0,
            superseded: 0,
            started_s: None,
            last_sample_s: None,
            stale: false,
            window: (0.0, 0),
            rate_hz: 0.0,
            lost: false,
            last_reopen_try_s: 0.0,
            port_error: None,
            pending: None,
            last_report: None,
            next_id: 0,
        }
    }

    pub(super) fn status(&self, now_s: f64) -> Um7Status {
        let st = self.decoder.stats();
        Um7Status {
            port: self.port.name(),
            packets_ok: st.valid_packets,
            bad_packets: st.rejected_packets,
            junk_bytes: st.junk_bytes,
            samples_fed: self.samples,
            samples_superseded: self.superseded,
            non_finite_refused: self.source.rejected,
            last_sample_age_s: self.last_sample_s.map(|t| (now_s - t).max(0.0)),
            stale: self.stale,
            sample_rate_hz: self.rate_hz,
            port_lost: self.lost,
            port_error: self.port_error.clone(),
            pending: self.pending.as_ref().map(|p| p.command),
            last_command: self.last_report.clone(),
        }
    }

    fn finish(&mut self, command: Um7Command, result: Result<f64, Um7CommandError>) -> Um7Event {
        self.pending = None;
        self.next_id += 1;
        let detail = match &result {
            Ok(took_s) => json!({"command": command.to_string(), "ok": true, "took_s": took_s}),
            Err(e) => json!({"command": command.to_string(), "ok": false, "error": e.to_string()}),
        };
        self.last_report = Some(Um7CommandReport {
            id: self.next_id,
            command,
            result,
        });
        ("um7_command", detail)
    }

    fn port_err(&self, command: Um7Command, error: String) -> Um7CommandError {
        Um7CommandError::Port {
            command,
            port: self.port.name(),
            error,
        }
    }

    /// Start a command (its first write goes out now).
    fn start(&mut self, command: Um7Command, now_s: f64) -> Vec<Um7Event> {
        if let Some(p) = &self.pending {
            let e = Um7CommandError::Busy {
                command,
                pending: p.command,
            };
            // The one in progress keeps going; the refusal is reported without ending it.
            self.next_id += 1;
            let ev = (
                "um7_command",
                json!({"command": command.to_string(), "ok": false, "error": e.to_string()}),
            );
            self.last_report = Some(Um7CommandReport {
                id: self.next_id,
                command,
                result: Err(e),
            });
            return vec![ev];
        }
        if self.lost {
            let why = self.port_error.clone().unwrap_or_else(|| "lost".into());
            let e = self.port_err(command, why);
            return vec![self.finish(command, Err(e))];
        }
        let (steps, timeout_s): (VecDeque<(u8, Vec<u8>)>, f64) = match command {
            Um7Command::SetBroadcastRate { rate_hz } => (
                // Individual processed broadcasts off first: with both on, every sample would
                // come twice.
                [
                    (
                        command::REG_COM_RATES3,
                        command::set_processed_rates(0, 0, 0),
                    ),
                    (
                        command::REG_COM_RATES4,
                        command::set_all_processed_rate(rate_hz),
                    ),
                ]
                .into(),
                UM7_REGISTER_REPLY_TIMEOUT_S,
            ),
            Um7Command::ZeroGyros => (
                [(command::CMD_ZERO_GYROS, command::zero_gyros())].into(),
                UM7_ZERO_GYROS_REPLY_TIMEOUT_S,
            ),
        };
        self.pending = Some(Pending {
            command,
            steps,
            register: 0,
            started_s: now_s,
            sent_s: now_s,
            timeout_s,
        });
        self.send_next(now_s).into_iter().collect()
    }

    /// Send the pending command's next write; `Some` when that ended the command.
    fn send_next(&mut self, now_s: f64) -> Option<Um7Event> {
        let p = self.pending.as_mut()?;
        let command = p.command;
        let Some((register, bytes)) = p.steps.pop_front() else {
            let took = now_s - p.started_s;
            return Some(self.finish(command, Ok(took)));
        };
        p.register = register;
        p.sent_s = now_s;
        match self.port.write_all(&bytes) {
            Ok(()) => None,
            Err(e) => {
                let e = self.port_err(command, e.to_string());
                Some(self.finish(command, Err(e)))
            }
        }
    }

    /// Read what arrived (never waits): the newest sample, and events for the recording.
    fn poll(&mut self, now_s: f64, reopen_every_s: f64) -> (Option<ImuSample>, Vec<Um7Event>) {
        let mut events = Vec::new();
        let t0 = *self.started_s.get_or_insert(now_s);
        if self.lost && now_s - self.last_reopen_try_s >= reopen_every_s {
            self.last_reopen_try_s = now_s;
            if self.port.reopen().is_ok() {
                self.lost = false;
                self.port_error = None;
                self.decoder = Decoder::new();
                events.push(("um7_port_reopened", json!({"port": self.port.name()})));
            }
        }
        let mut latest = None;
        let mut decoded = 0u64;
        let mut reply = None;
        let mut buf = [0u8; 1024];
        while !self.lost {
            match self.port.read(&mut buf, Duration::ZERO) {
                Ok(0) => break,
                Ok(n) => {
                    // Taken out for the feed, so that each packet is handled as it is decoded.
                    let mut dec = std::mem::take(&mut self.decoder);
                    let register = self.pending.as_ref().map(|p| p.register);
                    dec.feed(&buf[..n], |p| {
                        if let Some(r) = register.and_then(|a| command::reply_to(&p, a)) {
                            reply.get_or_insert(r);
                        }
                        if let Some(s) = self.source.push(&p) {
                            latest = Some(s);
                            decoded += 1;
                            self.last_sample_s = Some(now_s);
                        }
                    });
                    self.decoder = dec;
                }
                Err(e) => {
                    let why = e.to_string();
                    events.push(("um7_port_lost", json!({"error": why})));
                    self.lost = true;
                    self.last_reopen_try_s = now_s;
                    self.port_error = Some(why.clone());
                    if let Some(p) = &self.pending {
                        let c = p.command;
                        let e = self.port_err(c, why);
                        events.push(self.finish(c, Err(e)));
                    }
                }
            }
        }
        if decoded > 0 {
            self.samples += 1;
            self.superseded += decoded - 1;
        }
        if let Some(p) = &self.pending {
            let (command, register) = (p.command, p.register);
            match reply {
                Some(Reply::Complete) => events.extend(self.send_next(now_s)),
                Some(r) => {
                    let e = Um7CommandError::Refused {
                        command,
                        register,
                        reply: r,
                    };
                    events.push(self.finish(command, Err(e)));
                }
                None if now_s - p.sent_s > p.timeout_s => {
                    let e = Um7CommandError::Timeout {
                        command,
                        register,
                        waited_s: now_s - p.sent_s,
                    };
                    events.push(self.finish(command, Err(e)));
                }
                None => {}
            }
        }
        let age = now_s - self.last_sample_s.unwrap_or(t0);
        let stale = age > UM7_STALE_S;
        if stale != self.stale {
            self.stale = stale;
            events.push(if stale {
                ("um7_silent", json!({"no_sample_for_s": age}))
            } else {
                ("um7_back", json!({}))
            });
        }
        let (w0, n0) = self.window;
        if now_s - w0 >= 1.0 {
            self.rate_hz = (self.samples - n0) as f64 / (now_s - w0);
            self.window = (now_s, self.samples);
        }
        (latest, events)
    }
}

impl<T: Transport> HardwareLoop<T> {
    /// Take the IMU from a UM7 on `port` from now on (the rig telemetry's IMU is ignored).
    pub fn use_um7(&mut self, port: Box<dyn Transport>) {
        self.um7 = Some(Um7Side::new(port));
    }

    /// The UM7 on its own port (`None` when the IMU comes from the rig link).
    pub fn um7_status(&self) -> Option<Um7Status> {
        self.um7.as_ref().map(|s| s.status(self.now_s))
    }

    /// Read the UM7 port (every tick, never waiting): its newest sample is this tick's IMU.
    pub(super) fn poll_um7(&mut self, now_s: f64) {
        let every = self.cfg.reconnect_interval_s;
        let every = if every.is_finite() {
            every.max(0.05)
        } else {
            0.5
        };
        let Some(side) = self.um7.as_mut() else {
            return;
        };
        let (sample, events) = side.poll(now_s, every);
        if sample.is_some() {
            self.fresh_imu = sample;
        }
        for (kind, detail) in events {
            self.log(now_s, kind, detail);
        }
    }

    /// Start a UM7 command; its outcome shows in [`HardwareLoop::um7_status`] (or, without a
    /// UM7 port, in `setting_error`).
    pub(super) fn um7_command(&mut self, c: Um7Command, now_s: f64) {
        let Some(side) = self.um7.as_mut() else {
            let e = Um7CommandError::NoUm7Port { command: c };
            self.log(
                now_s,
                "um7_command",
                json!({"command": c.to_string(), "ok": false, "error": e.to_string()}),
            );
            self.setting_error = Some(e.to_string());
            return;
        };
        let events = side.start(c, now_s);
        for (kind, detail) in events {
            self.log(now_s, kind, detail);
        }
    }
}
