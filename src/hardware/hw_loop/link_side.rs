//! The hardware loop's port side: stamped sends, reading and decoding telemetry, the
//! handshake, and the fault-and-reopen path of a lost port (see the parent module's doc).
//!
//! Must not: apply settings or arm (the commands side does).

use super::HardwareLoop;
use crate::hardware::supervisor::FaultReason;
use crate::hardware::transport::{Transport, TransportError};
use crate::link::{self, encode_frame, status, Message, Telemetry, MAX_FRAME};
use crate::model::RigState;
use crate::propulsion::MotorDuties;
use crate::sensors::EncoderReading;
use serde_json::json;
use std::time::Duration;

impl<T: Transport> HardwareLoop<T> {
    /// Now [s]: the clock when running in real time (a stamp taken at the moment of a send or
    /// a read), else the explicit time of the current tick.
    pub(super) fn stamp(&self) -> f64 {
        self.clock.map_or(self.now_s, |c| c.elapsed().as_secs_f64())
    }

    pub(super) fn send(&mut self, m: &Message) {
        // Nothing reaches a lost port; reopening it sends the stop and the handshake again.
        if self.lost_since_s.is_some() {
            return;
        }
        let mut f = [0u8; MAX_FRAME];
        let n = encode_frame(m, self.seq, &mut f);
        let seq = self.seq;
        self.seq = self.seq.wrapping_add(1);
        // Stamped before the write: the rig cannot have the frame earlier, so a measured round
        // trip is never shorter than the true one.
        let t = self.stamp();
        match self.port.write_all(&f[..n]) {
            Ok(()) => self.rtt.on_sent(seq, t),
            Err(e) => self.on_port_error(&e),
        }
    }

    /// The port failed: fault now (motors zero, disarmed) and start reopening it.
    pub(super) fn on_port_error(&mut self, e: &TransportError) {
        if self.lost_since_s.is_some() {
            return;
        }
        let why = e.to_string();
        self.log(
            self.now_s,
            "port_lost",
            json!({"error": why, "duties_zeroed": true}),
        );
        self.lost_since_s = Some(self.now_s);
        self.last_reopen_try_s = self.now_s;
        self.sup.port_lost(why.clone());
        self.port_error = Some(why);
        self.reopen_error = None;
        self.last_duties = MotorDuties::zero();
        self.latest = None;
        self.fresh_imu = None;
        self.hello_ack = None;
    }

    /// While the port is lost, try to reopen it every `reconnect_interval_s`.
    pub(super) fn try_reopen(&mut self, now_s: f64) {
        // A bad setting (NaN, negative, tiny) must not turn into an open() every tick.
        let every = self.cfg.reconnect_interval_s;
        let every = if every.is_finite() {
            every.max(0.05)
        } else {
            0.5
        };
        if self.lost_since_s.is_none() || now_s - self.last_reopen_try_s < every {
            return;
        }
        self.last_reopen_try_s = now_s;
        match self.port.reopen() {
            Ok(()) => {
                self.lost_since_s = None;
                self.reopen_error = None;
                self.reconnects += 1;
                self.log(
                    now_s,
                    "port_reopened",
                    json!({"reconnects": self.reconnects}),
                );
                self.last_disconnect = self.port_error.take();
                self.decoder.resync();
                self.rtt.new_connection();
                self.sup.port_reopened();
                self.enc_rate.reset();
                self.reset_estimator = true;
                // A rig that stayed powered cut its motors 100 ms into our silence (watchdog);
                // say it anyway before anything else: zero, disarm, then the handshake.
                self.stop_motors();
                self.hello();
            }
            Err(e) => self.reopen_error = Some(e.to_string()),
        }
    }

    /// Send `Hello` (the MCU answers with `HelloAck` and starts telemetry).
    pub fn hello(&mut self) {
        self.last_hello_s = Some(self.now_s);
        self.send(&Message::Hello {
            version: link::PROTOCOL_VERSION,
        });
    }

    pub(super) fn version_mismatch(&self) -> bool {
        self.hello_ack
            .is_some_and(|(v, _, _)| v != link::PROTOCOL_VERSION)
    }

    pub(super) fn stop_motors(&mut self) {
        self.last_duties = MotorDuties::zero();
        self.send(&Message::SetDuties { duties: [0; 4] });
        self.send(&Message::Disarm);
    }

    pub(super) fn poll_port(&mut self, now_s: f64) {
        let mut buf = [0u8; 2048];
        while self.lost_since_s.is_none() {
            match self.port.read(&mut buf, Duration::ZERO) {
                Ok(0) => break,
                Ok(n) => {
                    let t_rx = self.stamp();
                    // The decoder is taken out for the feed, so that every message is handled
                    // as it is decoded, without a buffer (or a limit) in between.
                    let mut dec = std::mem::take(&mut self.decoder);
                    dec.feed(&buf[..n], |_, m| self.on_message(m, t_rx, now_s));
                    self.decoder = dec;
                }
                Err(e) => {
                    self.on_port_error(&e);
                    break;
                }
            }
        }
    }

    /// A message from the rig, read at `t_rx` (the round-trip stamp) during the tick `now_s`.
    pub(super) fn on_message(&mut self, m: Message, t_rx: f64, now_s: f64) {
        match m {
            Message::Telemetry(t) => {
                self.rtt.on_echo(t.cmd_echo, t_rx);
                self.on_telemetry(&t);
                self.sup.on_telemetry(now_s);
            }
            Message::HelloAck {
                version,
                duty_ceiling,
                telemetry_hz,
            } => {
                self.hello_ack = Some((version, duty_ceiling, telemetry_hz));
                if version != link::PROTOCOL_VERSION {
                    self.log(
                        now_s,
                        "version_mismatch",
                        json!({"pc": link::PROTOCOL_VERSION, "rig": version, "duties_zeroed": true}),
                    );
                    self.sup.fault(FaultReason::VersionMismatch {
                        pc: link::PROTOCOL_VERSION,
                        rig: version,
                    });
                    self.stop_motors();
                }
            }
            // Status answers and PC→MCU types (a looped-back port) change nothing here.
            _ => {}
        }
    }

    pub(super) fn on_telemetry(&mut self, t: &Telemetry) {
        let enc = EncoderReading {
            pitch_counts: i64::from(t.enc_pitch),
            yaw_counts: i64::from(t.enc_yaw),
        };
        // The rig's encoders count from where the beam rested at power-up
        // (docs/link-protocol.md): that pose is the scenario's `[initial]` angles.
        let sc = self.stage.scenario();
        let (th, ps) = sc.file.sensors.encoders.angles_rad(&enc);
        let x0 = sc.initial_state();
        let (th, ps) = (th + x0.theta_rad, ps + x0.psi_rad);
        let ts = f64::from(t.mcu_time_us) * 1e-6;
        // Rates over a short window, not sample to sample: one count in 2 ms reads 176 °/s.
        let (theta_rate_rad_s, psi_rate_rad_s) = self.enc_rate.update(ts, th, ps);
        let x = RigState {
            theta_rad: th,
            psi_rad: ps,
            theta_rate_rad_s,
            psi_rate_rad_s,
        };
        self.enc_state = x;
        if std::mem::take(&mut self.reset_estimator) {
            // A new connection: the rig may have been power-cycled (encoders zero again), and
            // the estimator only predicted while the port was gone.
            self.log(
                self.now_s,
                "reset_estimator",
                json!({"reason": "new connection", "state_si": x.to_array()}),
            );
            self.stage.reset_estimator(&x);
        }
        // With a UM7 on its own port the IMU comes from there (`um7_side.rs`).
        if t.status & status::IMU_FRESH != 0 && self.um7.is_none() {
            let wire = link::ImuWire {
                gyro: t.gyro,
                accel: t.accel,
                mag: t.mag,
            };
            self.fresh_imu = Some(wire.to_sample());
        }
        if t.faults & link::faults::WATCHDOG != 0 && self.sup.armed() {
            self.sup.fault(FaultReason::RigWatchdog);
        }
        self.latest = Some(*t);
    }
}
