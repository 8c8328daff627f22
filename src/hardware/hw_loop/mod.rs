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
//!
//! Files: this one holds the loop and its tick; `link_side.rs` the port (sending, reading,
//! the handshake, reconnecting); `commands.rs` what the app asks (arming, settings,
//! recording); `um7_side.rs` the IMU from a UM7 on its own port ([`ImuSourceChoice`]);
//! `motor_test.rs` the bring-up motor test that replaces the controller's duties.

use super::supervisor::{ArmError, Supervisor, SupervisorState};
use super::transport::{Transport, TransportError};
use crate::control::ControllerSection;
use crate::estimation::{EstimatorSection, Measurement};
use crate::link::{self, FrameDecoder, LinkStats, Message, RttTracker, Telemetry};
use crate::model::{Model, RigState};
use crate::propulsion::MotorDuties;
use crate::record::{RecordSink, SinkHandoff};
use crate::scenario::Scenario;
use crate::sensors::{EncoderRate, EncoderReading, ImuSample};
use crate::sim::{LoopRecord, SimError};
use crate::stage::{LoopStage, PlantReadout, Valid};
use serde_json::json;
use std::sync::mpsc::{Receiver, SyncSender, TrySendError};

mod commands;
mod link_side;
mod motor_test;
pub use motor_test::{
    MotorTestCommand, MotorTestError, MotorTestStatus, MOTOR_TEST_AUTO_STOP_S, MOTOR_TEST_INTERLOCK,
};
mod um7_side;
use std::time::{Duration, Instant};
pub use um7_side::{
    ImuSourceChoice, Um7Command, Um7CommandError, Um7CommandReport, Um7Status,
    UM7_REGISTER_REPLY_TIMEOUT_S, UM7_STALE_S, UM7_ZERO_GYROS_REPLY_TIMEOUT_S,
};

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
    SetController(Box<Valid<ControllerSection>>),
    /// New estimator settings.
    SetEstimator(Box<Valid<EstimatorSection>>),
    /// A new reference trajectory for one axis (applied from the next tick, armed or not:
    /// the duty ceiling and the supervisor still bound what it asks of the motors).
    SetTrajectory {
        /// The axis.
        axis: crate::trajectory::Axis,
        /// Its new reference.
        trajectory: Box<Valid<crate::trajectory::Trajectory>>,
    },
    /// Start a live chirp (its `start_s` on the loop clock, the records' `t_s`) — refused
    /// unless armed — or abort one (`None`). Disarming, an E-stop or a fault ends it.
    SetLiveChirp(Option<Box<Valid<crate::trajectory::Chirp>>>),
    /// Allow gain changes while armed.
    SetLiveApply(bool),
    /// Record from the next tick on into the sink's writer (see the module doc).
    StartRecording(SinkHandoff),
    /// End the recording.
    StopRecording,
    /// A bring-up motor-test command (see `motor_test.rs`).
    MotorTest(MotorTestCommand),
    /// New rig calibration (IMU correction from the next sample on).
    SetCalibration(Box<Valid<crate::sensors::RigCalibration>>),
    /// A command for the UM7 on its own port (its outcome: [`HardwareLoop::um7_status`]).
    Um7(Um7Command),
    /// End the loop.
    Stop,
}

/// The loop (see module doc).
pub struct HardwareLoop<T: Transport> {
    port: T,
    decoder: FrameDecoder,
    seq: u8,
    sup: Supervisor,
    stage: LoopStage,
    cfg: HwLoopConfig,
    latest: Option<Telemetry>,
    fresh_imu: Option<ImuSample>,
    /// The encoder rates of `enc_state`, low-passed (see [`EncoderRate`]).
    enc_rate: EncoderRate,
    enc_state: RigState,
    last_duties: MotorDuties,
    pending_gains: Option<Box<Valid<ControllerSection>>>,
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
    motor_test: motor_test::MotorTest,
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
    /// Why the last live setting was refused (nothing changed then); `None` after an accepted one.
    pub setting_error: Option<String>,
    /// The UM7 on its own port, when the IMU comes from there ([`HardwareLoop::use_um7`]).
    um7: Option<um7_side::Um7Side>,
    /// Why the last arm request was refused; `None` after an accepted one (a headless run has
    /// no dialog to show the refusal in, so it reads it here).
    pub arm_error: Option<ArmError>,
}

impl<T: Transport> HardwareLoop<T> {
    /// A loop for a scenario's estimator and controller on a port.
    pub fn new(port: T, scenario: &Scenario, cfg: HwLoopConfig) -> Result<Self, SimError> {
        // The rig's state is unknown until the first telemetry: the estimator starts at zero.
        let stage = LoopStage::new(scenario, RigState::default())?;
        Ok(Self {
            port,
            decoder: FrameDecoder::new(),
            seq: 0,
            sup: Supervisor::new(cfg.duty_ceiling_pct),
            stage,
            cfg,
            latest: None,
            fresh_imu: None,
            enc_rate: EncoderRate::new(),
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
            motor_test: motor_test::MotorTest::default(),
            last_state: SupervisorState::Disconnected,
            port_error: None,
            reopen_error: None,
            last_disconnect: None,
            hello_ack: None,
            setting_error: None,
            um7: None,
            arm_error: None,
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
    /// The round-trip tracker (its `total` and `latest` are cheap enough for every tick;
    /// [`HardwareLoop::link_stats`] sorts).
    pub fn rtt(&self) -> &RttTracker {
        &self.rtt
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
        self.stage.model()
    }
    /// The scenario as the loop runs it (every accepted setting applied).
    pub fn scenario(&self) -> &Scenario {
        self.stage.scenario()
    }
    /// The live chirp, while one runs (timed on this loop's clock).
    pub fn live_chirp(&self) -> Option<&crate::trajectory::Chirp> {
        self.stage.live_chirp()
    }
    /// Changes whenever an accepted setting changed [`HardwareLoop::scenario`].
    pub fn scenario_revision(&self) -> u64 {
        self.stage.revision()
    }

    /// One loop tick at time `now_s` since start: read telemetry, estimate, control, gate,
    /// send. The reference time is the time since arming.
    pub fn tick(&mut self, now_s: f64) -> LoopRecord {
        let dt = 1.0 / self.cfg.rate_hz;
        self.now_s = now_s;
        self.try_reopen(now_s);
        self.poll_port(now_s);
        self.poll_um7(now_s);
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
                self.apply_gains(*g, now_s);
            }
        }
        // The rig's IMU, corrected by its bring-up calibration before the estimator sees it.
        let cal = &self.stage.scenario().file.calibration;
        let imu = self.fresh_imu.take().map(|s| cal.correct(&s));
        let enc = self.latest.map(|t| EncoderReading {
            pitch_counts: i64::from(t.enc_pitch),
            yaw_counts: i64::from(t.enc_yaw),
        });
        let meas = Measurement {
            t_s: now_s,
            imu,
            encoders: enc,
            truth: None,
        };
        // A live chirp runs only armed: whatever stopped the motors (a command, the telemetry
        // timeout, a fault the rig reported) ended it, here before the stage steps, in one
        // place; it does not resume on arming.
        if !self.sup.armed() && self.stage.live_chirp().is_some() {
            self.stage.set_live_chirp(None);
            self.log(
                now_s,
                "live_chirp",
                crate::record::events::live_chirp_detail(None),
            );
        }
        // Trajectories run from the moment of arming; disarmed, the reference rests at t = 0.
        let t_ref = match self.armed_at_s {
            Some(t0) if self.sup.armed() => now_s - t0,
            _ => 0.0,
        };
        // The rig has no true state: even the `truth` oracle gets none.
        let out = self.stage.step(&meas, None, &self.last_duties, t_ref, dt);
        let command = self.motor_test_override(out.command, now_s);
        let duties = self.sup.gate(&command);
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
        let (thrust_n, motor_rpm, current_a) = PlantReadout::steady(self.stage.model(), &duties);
        let readout = PlantReadout {
            truth: self.enc_state,
            truth_accel_rad_s2: [0.0; 2],
            imu: imu.unwrap_or_default(),
            imu_fresh: imu.is_some(),
            encoders: enc.unwrap_or_default(),
            duties,
            thrust_n,
            motor_rpm,
            current_a,
            armed: self.sup.armed(),
        };
        let rec = LoopStage::record(now_s, &out, &readout);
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
