//! The hardware control loop: telemetry in → the same estimator and controller as the
//! simulation → supervisor gate → duties out, at a fixed rate on its own thread. Emits the
//! same [`LoopRecord`] as the simulation (the "true" state is the encoder state).
//!
//! The link: `Hello` repeats every 200 ms until answered; every frame sent is stamped for the
//! round-trip latency (closed by the telemetry's echo of its `seq`). When the port fails (read
//! or write error, end of file, device gone) the loop faults at once — motors commanded zero,
//! disarmed — sends nothing more, and tries [`Transport::reopen`] every
//! [`HwLoopConfig::reconnect_interval_s`]; once reopened it zeroes and disarms the rig, shakes
//! hands again and waits for telemetry: it comes back disarmed and never re-arms by itself.
//!
//! Recording hook: with a [`RecordSink`] set ([`HardwareLoop::set_recording`] or
//! [`HwCommand::StartRecording`]) every tick's record and every command, supervisor change
//! and motor stop goes to the recorder's writer thread, without waiting.

use super::supervisor::{ArmError, FaultReason, Supervisor, SupervisorState};
use super::transport::{Transport, TransportError};
use crate::control::{self, Controller, ControllerSection};
use crate::estimation::{
    self, Estimate, Estimator, EstimatorContext, EstimatorSection, Measurement,
};
use crate::link::{
    self, encode_frame, status, FrameDecoder, LinkStats, Message, RttTracker, Telemetry, MAX_FRAME,
};
use crate::model::{Model, RigState};
use crate::propulsion::MotorDuties;
use crate::record::{events::change_detail, Begin, RecordSink, SessionMeta, SinkHandoff, Source};
use crate::scenario::Scenario;
use crate::sensors::{EncoderReading, ImuSample};
use crate::sim::{LoopRecord, SimError};
use crate::trajectory::Reference;
use serde_json::json;
use std::sync::mpsc::{Receiver, SyncSender, TrySendError};
use std::time::{Duration, Instant};

/// Hardware-loop settings.
#[derive(Debug, Clone, PartialEq)]
pub struct HwLoopConfig {
    /// Loop rate [Hz] (default: the telemetry rate, 500).
    pub rate_hz: f64,
    /// PC-side duty ceiling [%].
    pub duty_ceiling_pct: f64,
    /// Busy-wait the whole period instead of sleeping most of it: costs a core, but keeps the
    /// period on machines whose sleeps wake late (virtual machines have been seen oversleeping
    /// a 2 ms sleep by 100 ms, enough to trip the rig's 100 ms watchdog).
    pub spin_wait: bool,
    /// After the port is lost, try to reopen it this often [s] (at least 0.05 s; 0.5 s if not
    /// finite).
    pub reconnect_interval_s: f64,
}

impl Default for HwLoopConfig {
    fn default() -> Self {
        Self {
            rate_hz: 500.0,
            duty_ceiling_pct: 74.0,
            spin_wait: false,
            reconnect_interval_s: 0.5,
        }
    }
}

/// `Hello` is repeated this often until the rig answers [s] (docs/link-protocol.md).
pub const HELLO_RETRY_S: f64 = 0.200;

/// Commands from the app to the loop.
#[derive(Debug, Clone, PartialEq)]
pub enum HwCommand {
    /// Arm, with the acknowledged risk statement.
    Arm(String),
    /// Disarm.
    Disarm,
    /// Emergency stop.
    EmergencyStop,
    /// Clear a fault.
    ClearFault,
    /// New controller settings (applied only while disarmed unless live apply is on).
    SetController(Box<ControllerSection>),
    /// New estimator settings.
    SetEstimator(Box<EstimatorSection>),
    /// Allow gain changes while armed.
    SetLiveApply(bool),
    /// Record from the next tick on into the sink's writer (see the module doc).
    StartRecording(SinkHandoff),
    /// End the recording.
    StopRecording,
    /// End the loop.
    Stop,
}

/// The loop (see module doc).
pub struct HardwareLoop<T: Transport> {
    port: T,
    decoder: FrameDecoder,
    seq: u8,
    sup: Supervisor,
    scenario: Scenario,
    model: Model,
    estimator: Box<dyn Estimator>,
    controller: Box<dyn Controller>,
    cfg: HwLoopConfig,
    latest: Option<Telemetry>,
    fresh_imu: Option<ImuSample>,
    prev_enc: Option<(f64, RigState)>,
    enc_state: RigState,
    last_duties: MotorDuties,
    pending_gains: Option<Box<ControllerSection>>,
    tick: u64,
    armed_at_s: Option<f64>,
    rtt: RttTracker,
    /// Real-time origin when run by [`HardwareLoop::run`] (send and receive stamps read the
    /// clock at the moment); `None` when ticked on an explicit clock (tests).
    clock: Option<Instant>,
    /// Time of the current tick or command [s].
    now_s: f64,
    last_hello_s: Option<f64>,
    /// Since when the port is lost [s]; `None` while it works.
    lost_since_s: Option<f64>,
    last_reopen_try_s: f64,
    reconnects: u64,
    /// Re-initialise the estimator on the first telemetry of a new connection.
    reset_estimator: bool,
    recording: Option<RecordSink>,
    /// Supervisor state at the end of the last tick (changes are recorded as events).
    last_state: SupervisorState,
    /// The error that lost the port, while it is lost.
    pub port_error: Option<String>,
    /// Why the last reopen attempt failed, while the port is lost.
    pub reopen_error: Option<String>,
    /// The error that lost the port the last time, after it was reopened.
    pub last_disconnect: Option<String>,
    /// Handshake answer (MCU version, ceiling, telemetry rate) of the current connection.
    pub hello_ack: Option<(u8, u16, u16)>,
}

impl<T: Transport> HardwareLoop<T> {
    /// A loop for a scenario's estimator and controller on a port.
    pub fn new(port: T, scenario: &Scenario, cfg: HwLoopConfig) -> Result<Self, SimError> {
        let model = Model::from_params(&scenario.params, scenario.file.thesis_exact);
        let mut imu = scenario.file.sensors.imu.clone();
        imu.rate_hz = scenario.file.rates.imu_hz;
        let ctx = EstimatorContext {
            model: model.clone(),
            imu,
            encoders: scenario.file.sensors.encoders.clone(),
            x0: RigState::default(),
        };
        let estimator = estimation::build(&scenario.file.estimator, &ctx)?;
        let controller = control::build(&scenario.file.controller, &scenario.params)?;
        Ok(Self {
            port,
            decoder: FrameDecoder::new(),
            seq: 0,
            sup: Supervisor::new(cfg.duty_ceiling_pct),
            scenario: scenario.clone(),
            model,
            estimator,
            controller,
            cfg,
            latest: None,
            fresh_imu: None,
            prev_enc: None,
            enc_state: RigState::default(),
            last_duties: MotorDuties::zero(),
            pending_gains: None,
            tick: 0,
            armed_at_s: None,
            rtt: RttTracker::new(),
            clock: None,
            now_s: 0.0,
            last_hello_s: None,
            lost_since_s: None,
            last_reopen_try_s: 0.0,
            reconnects: 0,
            reset_estimator: false,
            recording: None,
            last_state: SupervisorState::Disarmed,
            port_error: None,
            reopen_error: None,
            last_disconnect: None,
            hello_ack: None,
        })
    }

    /// Supervisor state.
    pub fn state(&self) -> &SupervisorState {
        self.sup.state()
    }
    /// Telemetry-direction link counters (cumulative over reconnections) with the round-trip
    /// latency (sorts a 512-entry window: fine at display rate).
    pub fn link_stats(&self) -> LinkStats {
        LinkStats {
            rtt: self.rtt.summary(),
            ..self.decoder.stats()
        }
    }
    /// Whether the port is lost (the loop is trying to reopen it).
    pub fn port_lost(&self) -> bool {
        self.lost_since_s.is_some()
    }
    /// Times the port was lost and reopened.
    pub fn reconnects(&self) -> u64 {
        self.reconnects
    }
    /// The model (for the app's displays).
    pub fn model(&self) -> &Model {
        &self.model
    }

    /// Now [s]: the clock when running in real time (a stamp taken at the moment of a send or
    /// a read), else the explicit time of the current tick.
    fn stamp(&self) -> f64 {
        self.clock.map_or(self.now_s, |c| c.elapsed().as_secs_f64())
    }

    fn send(&mut self, m: &Message) {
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
    fn on_port_error(&mut self, e: &TransportError) {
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
    fn try_reopen(&mut self, now_s: f64) {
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
                self.prev_enc = None;
                self.reset_estimator = true;
                // A rig that stayed powered cut its motors 100 ms into our silence (watchdog);
                // say it anyway before anything else: zero, disarm, then the handshake.
                self.stop_motors();
                self.hello();
            }
            Err(e) => self.reopen_error = Some(e.to_string()),
        }
    }

    /// Start (Some) or end (None) recording at loop time `now_s`: the scenario as run, how
    /// the estimator is stepped, then every record and event from the next tick on.
    pub fn set_recording(&mut self, sink: Option<RecordSink>, now_s: f64) {
        self.log(now_s, "recording_stopped", json!({}));
        self.recording = None;
        let Some(mut sink) = sink else { return };
        sink.begin(Begin {
            scenario: self.scenario.clone(),
            meta: SessionMeta {
                format: crate::record::SESSION_FORMAT,
                source: Source::Hardware,
                control_hz: self.cfg.rate_hz,
                // `new` builds the estimator at the zero state and never resets it.
                estimator_x0_si: RigState::default().to_array(),
                from_run_start: self.tick == 0,
                feeds_truth: false,
            },
            events: Vec::new(),
            backlog: None,
        });
        sink.log(now_s, "recording_started", json!({"source": "hardware"}));
        self.recording = Some(sink);
    }

    /// Record an event (when recording).
    fn log(&mut self, t_s: f64, kind: &str, detail: serde_json::Value) {
        if let Some(s) = &mut self.recording {
            s.log(t_s, kind, detail);
        }
    }

    /// Send `Hello` (the MCU answers with `HelloAck` and starts telemetry).
    pub fn hello(&mut self) {
        self.last_hello_s = Some(self.now_s);
        self.send(&Message::Hello {
            version: link::PROTOCOL_VERSION,
        });
    }

    fn version_mismatch(&self) -> bool {
        self.hello_ack
            .is_some_and(|(v, _, _)| v != link::PROTOCOL_VERSION)
    }

    /// Apply an app command (between ticks).
    pub fn handle(&mut self, cmd: HwCommand, now_s: f64) -> Result<(), ArmError> {
        self.now_s = now_s;
        match cmd {
            HwCommand::Arm(ack) => {
                let still = self.enc_state.theta_rate_rad_s.abs() < 0.05
                    && self.enc_state.psi_rate_rad_s.abs() < 0.05;
                let idle = still && self.last_duties.to_array().iter().all(|d| *d <= 50.0);
                if let Err(e) = self.sup.request_arm(&ack, idle) {
                    self.log(now_s, "arm_refused", json!({"reason": e.to_string()}));
                    return Err(e);
                }
                self.log(now_s, "arm", json!({}));
                self.controller.reset();
                self.armed_at_s = Some(now_s);
                self.send(&Message::Arm {
                    magic: link::ARM_MAGIC,
                });
            }
            HwCommand::Disarm => {
                self.log(now_s, "disarm", json!({"duties_zeroed": true}));
                self.sup.disarm();
                self.stop_motors();
            }
            HwCommand::EmergencyStop => {
                self.log(now_s, "emergency_stop", json!({"duties_zeroed": true}));
                self.emergency_stop();
            }
            // A lost port or a rig of another protocol version is not cleared by asking.
            HwCommand::ClearFault if self.port_lost() || self.version_mismatch() => {
                self.log(now_s, "clear_fault_refused", json!({}));
            }
            HwCommand::ClearFault => {
                self.log(now_s, "clear_fault", json!({}));
                self.sup.clear_fault(now_s);
            }
            HwCommand::SetController(c) => {
                if self.sup.may_apply_gains() {
                    self.apply_gains(&c, now_s);
                } else {
                    self.pending_gains = Some(c);
                }
            }
            HwCommand::SetEstimator(e) => {
                let mut applied = self.estimator.set_config(&e).is_ok();
                if !applied {
                    let ctx = EstimatorContext {
                        model: self.model.clone(),
                        imu: self.scenario.file.sensors.imu.clone(),
                        encoders: self.scenario.file.sensors.encoders.clone(),
                        x0: self.enc_state,
                    };
                    if let Ok(mut est) = estimation::build(&e, &ctx) {
                        est.reset(&self.enc_state);
                        self.estimator = est;
                        applied = true;
                    }
                }
                if applied {
                    if let Some(d) = change_detail("estimator", &self.scenario.file.estimator, &*e)
                    {
                        self.log(now_s, "set_estimator", d);
                    }
                    // Kept so a recording started later writes the estimator as it runs.
                    self.scenario.file.estimator = *e;
                }
            }
            HwCommand::SetLiveApply(on) => {
                self.log(now_s, "set_live_apply", json!({ "on": on }));
                self.sup.live_apply = on;
            }
            HwCommand::StartRecording(h) => {
                if let Some(sink) = h.take() {
                    self.set_recording(Some(sink), now_s);
                }
            }
            HwCommand::StopRecording => self.set_recording(None, now_s),
            HwCommand::Stop => {
                self.log(now_s, "stop", json!({"duties_zeroed": true}));
                self.sup.disarm();
                self.stop_motors();
            }
        }
        Ok(())
    }

    fn apply_gains(&mut self, c: &ControllerSection, now_s: f64) {
        if let Some(d) = change_detail("controller", &self.scenario.file.controller, c) {
            self.log(now_s, "set_controller", d);
        }
        let ok = c.kind.as_str() == self.controller.name() && self.controller.set_config(c).is_ok();
        if !ok {
            if let Ok(new) = control::build(c, &self.scenario.params) {
                self.controller = new;
            }
        }
        self.scenario.file.controller = c.clone();
    }

    /// Emergency stop: zero duties and disarm, sent at once (within this tick).
    pub fn emergency_stop(&mut self) {
        self.sup.emergency_stop();
        self.stop_motors();
    }

    fn stop_motors(&mut self) {
        self.last_duties = MotorDuties::zero();
        self.send(&Message::SetDuties { duties: [0; 4] });
        self.send(&Message::Disarm);
    }

    fn poll_port(&mut self, now_s: f64) {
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
    fn on_message(&mut self, m: Message, t_rx: f64, now_s: f64) {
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

    fn on_telemetry(&mut self, t: &Telemetry) {
        let enc = EncoderReading {
            pitch_counts: t.enc_pitch as i64,
            yaw_counts: t.enc_yaw as i64,
        };
        let (th, ps) = self.scenario.file.sensors.encoders.angles_rad(&enc);
        let ts = t.mcu_time_us as f64 * 1e-6;
        let mut x = RigState {
            theta_rad: th,
            psi_rad: ps,
            ..self.enc_state
        };
        if let Some((t0, prev)) = self.prev_enc {
            let dt = ts - t0;
            if dt > 0.0 {
                x.theta_rate_rad_s = (th - prev.theta_rad) / dt;
                x.psi_rate_rad_s = (ps - prev.psi_rad) / dt;
            }
        }
        self.prev_enc = Some((ts, x));
        self.enc_state = x;
        if std::mem::take(&mut self.reset_estimator) {
            // A new connection: the rig may have been power-cycled (encoders zero again), and
            // the estimator only predicted while the port was gone.
            self.log(
                self.now_s,
                "reset_estimator",
                json!({"reason": "new connection", "state_si": x.to_array()}),
            );
            self.estimator.reset(&x);
        }
        if t.status & status::IMU_FRESH != 0 {
            self.fresh_imu = Some(ImuSample {
                gyro_dps: t.gyro.map(|v| v as f64 / 16.0),
                accel_mps2: t.accel.map(|v| v as f64 / 100.0),
                mag_ut: t.mag.map(|v| v as f64 / 10.0),
            });
        }
        if t.faults & link::faults::WATCHDOG != 0 && self.sup.armed() {
            self.sup.fault(FaultReason::RigWatchdog);
        }
        self.latest = Some(*t);
    }

    fn reference_at(&self, t: f64) -> Reference {
        let (th, thd) = self.scenario.file.trajectory.pitch.eval(t);
        let (ps, psd) = self.scenario.file.trajectory.yaw.eval(t);
        Reference {
            theta_rad: th,
            theta_rate_rad_s: thd,
            psi_rad: ps,
            psi_rate_rad_s: psd,
        }
    }

    /// One loop tick at time `now_s` since start: read telemetry, estimate, control, gate,
    /// send. The reference time is the time since arming.
    pub fn tick(&mut self, now_s: f64) -> LoopRecord {
        let dt = 1.0 / self.cfg.rate_hz;
        self.now_s = now_s;
        self.try_reopen(now_s);
        self.poll_port(now_s);
        if self.hello_ack.is_none() && self.last_hello_s.is_none_or(|t| now_s - t >= HELLO_RETRY_S)
        {
            self.hello();
        }
        if self.sup.check_timeout(now_s) {
            self.log(
                now_s,
                "motors_stopped",
                json!({"reason": "telemetry lost", "duties_zeroed": true}),
            );
            self.stop_motors();
        }
        if self.sup.may_apply_gains() {
            if let Some(g) = self.pending_gains.take() {
                self.apply_gains(&g, now_s);
            }
        }
        let imu = self.fresh_imu.take();
        let enc = self.latest.map(|t| EncoderReading {
            pitch_counts: t.enc_pitch as i64,
            yaw_counts: t.enc_yaw as i64,
        });
        let meas = Measurement {
            t_s: now_s,
            imu,
            encoders: enc,
            truth: None,
        };
        let estimate: Estimate = self.estimator.step(dt, &meas, &self.last_duties);
        // Trajectories run from the moment of arming; disarmed, the reference rests at t = 0.
        let t_ref = match self.armed_at_s {
            Some(t0) if self.sup.armed() => now_s - t0,
            _ => 0.0,
        };
        let reference = self.reference_at(t_ref);
        let cmd = self.controller.update(t_ref, &reference, &estimate, dt);
        let duties = self.sup.gate(&cmd);
        if self.sup.armed() {
            self.send(&Message::SetDuties {
                duties: duties.to_array().map(link::duty_to_wire),
            });
        } else {
            self.send(&Message::Heartbeat {
                pc_time_ms: (now_s * 1000.0) as u64 as u16,
            });
        }
        self.last_duties = duties;
        self.tick += 1;
        let rec = LoopRecord {
            t_s: now_s,
            reference,
            truth: self.enc_state,
            truth_accel_rad_s2: [0.0; 2],
            imu: imu.unwrap_or_default(),
            imu_fresh: imu.is_some(),
            encoders: enc.unwrap_or_default(),
            estimate,
            duties,
            thrust_n: self
                .model
                .propulsion
                .command(&duties)
                .thrusts_n(&self.model.propulsion.steady_speeds_rad_s(&duties)),
            motor_rpm: self
                .model
                .propulsion
                .steady_speeds_rad_s(&duties)
                .map(crate::units::rad_s_to_rpm),
            current_a: self
                .model
                .propulsion
                .currents_a(&self.model.propulsion.steady_speeds_rad_s(&duties)),
            armed: self.sup.armed(),
        };
        if self.recording.is_some() {
            let state = self.sup.state().clone();
            if state != self.last_state {
                let old = format!("{:?}", self.last_state);
                self.log(
                    now_s,
                    "supervisor",
                    json!({"old": old, "new": format!("{state:?}")}),
                );
            }
            if let Some(s) = &mut self.recording {
                s.row(&rec);
                if s.broken() {
                    // The writer stopped on a file error (its status says which).
                    self.recording = None;
                }
            }
        }
        self.last_state = self.sup.state().clone();
        rec
    }

    /// Run at the fixed rate until `Stop` or the command channel closes. Records go to
    /// `records` without blocking (a full channel counts a skip); `on_tick` sees every record.
    pub fn run(
        mut self,
        commands: Receiver<HwCommand>,
        records: SyncSender<LoopRecord>,
        mut on_tick: impl FnMut(&LoopRecord, &Self),
    ) -> Result<u64, TransportError> {
        let start = Instant::now();
        self.clock = Some(start);
        let period = Duration::from_secs_f64(1.0 / self.cfg.rate_hz);
        let mut next = start + period;
        let mut skipped = 0u64;
        self.hello();
        loop {
            let now_s = start.elapsed().as_secs_f64();
            while let Ok(c) = commands.try_recv() {
                if c == HwCommand::Stop {
                    let _ = self.handle(HwCommand::Stop, now_s);
                    return Ok(skipped);
                }
                let _ = self.handle(c, now_s);
            }
            let rec = self.tick(now_s);
            on_tick(&rec, &self);
            if let Err(TrySendError::Full(_)) = records.try_send(rec) {
                skipped += 1;
            }
            // Sleep most of the period, spin the last 200 µs for a low-jitter period.
            loop {
                let now = Instant::now();
                if now >= next {
                    break;
                }
                let left = next - now;
                if !self.cfg.spin_wait && left > Duration::from_micros(300) {
                    std::thread::sleep(left - Duration::from_micros(200));
                } else {
                    std::hint::spin_loop();
                }
            }
            next += period;
            if Instant::now() > next + period * 10 {
                next = Instant::now() + period; // fell far behind: do not burst
            }
        }
    }
}
