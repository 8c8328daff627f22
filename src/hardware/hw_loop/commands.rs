//! What the app asks of the hardware loop: arming and stopping, live settings (checked
//! once by the app, applied through the shared loop stage), and starting or ending a
//! recording.
//!
//! Must not: read the port (the link side does).

use super::{HardwareLoop, HwCommand};
use crate::control::ControllerSection;
use crate::hardware::supervisor::ArmError;
use crate::hardware::transport::Transport;
use crate::link::{self, Message};
use crate::model::RigState;
use crate::record::{
    events::{change_detail, live_chirp_detail},
    Begin, RecordSink, SessionMeta, Source,
};
use crate::sim::SimError;
use crate::stage::Valid;
use serde_json::json;

impl<T: Transport> HardwareLoop<T> {
    /// Start (Some) or end (None) recording at loop time `now_s`: the scenario as run, how
    /// the estimator is stepped, then every record and event from the next tick on.
    pub fn set_recording(&mut self, sink: Option<RecordSink>, now_s: f64) {
        self.log(now_s, "recording_stopped", json!({}));
        self.recording = None;
        let Some(mut sink) = sink else { return };
        sink.begin(Begin {
            scenario: self.stage.scenario().clone(),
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
    pub(super) fn log(&mut self, t_s: f64, kind: &str, detail: serde_json::Value) {
        if let Some(s) = &mut self.recording {
            s.log(t_s, kind, detail);
        }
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
                    self.arm_error = Some(e.clone());
                    return Err(e);
                }
                self.arm_error = None;
                self.log(now_s, "arm", json!({}));
                self.stage.reset_controller();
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
                    self.apply_gains(*c, now_s);
                } else {
                    self.pending_gains = Some(c);
                }
            }
            HwCommand::SetEstimator(e) => {
                let before = self.stage.scenario().file.estimator.clone();
                let detail = change_detail("estimator", &before, e.get());
                // Another kind is rebuilt with the scenario's context (its IMU rate), from
                // the encoder state; a refusal is kept for the app, nothing changes.
                match self.stage.set_estimator(*e, &self.enc_state) {
                    Ok(()) => {
                        self.setting_error = None;
                        if let Some(d) = detail {
                            self.log(now_s, "set_estimator", d);
                        }
                    }
                    Err(err) => self.refuse_setting(now_s, "set_estimator", &err),
                }
            }
            HwCommand::SetTrajectory { axis, trajectory } => {
                let name = match axis {
                    crate::trajectory::Axis::Pitch => "pitch",
                    crate::trajectory::Axis::Yaw => "yaw",
                };
                self.log(
                    now_s,
                    "set_trajectory",
                    json!({"axis": name, "trajectory": format!("{:?}", trajectory.get())}),
                );
                self.stage.set_trajectory(axis, *trajectory);
            }
            HwCommand::SetLiveChirp(Some(_)) if !self.sup.armed() => {
                let why = "a chirp runs only armed: arm the rig first".to_string();
                self.log(
                    now_s,
                    "setting_refused",
                    json!({"command": "live_chirp", "reason": why}),
                );
                self.setting_error = Some(format!("chirp: {why}"));
            }
            HwCommand::SetLiveChirp(c) => {
                let c = c.map(|c| *c);
                self.log(
                    now_s,
                    "live_chirp",
                    live_chirp_detail(c.as_ref().map(Valid::get)),
                );
                self.setting_error = None;
                self.stage.set_live_chirp(c);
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
            // A refusal is kept in the motor test's status (the app shows it).
            HwCommand::MotorTest(c) => {
                let _ = self.motor_test_command(c, now_s);
            }
            HwCommand::SetCalibration(c) => {
                self.log(
                    now_s,
                    "set_calibration",
                    json!({"calibration": format!("{:?}", c.get())}),
                );
                self.stage.set_calibration(*c);
                self.setting_error = None;
            }
            HwCommand::Um7(c) => self.um7_command(c, now_s),
            HwCommand::Stop => {
                self.log(now_s, "stop", json!({"duties_zeroed": true}));
                self.sup.disarm();
                self.stop_motors();
            }
        }
        Ok(())
    }

    pub(super) fn apply_gains(&mut self, c: Valid<ControllerSection>, now_s: f64) {
        let detail = change_detail(
            "controller",
            &self.stage.scenario().file.controller,
            c.get(),
        );
        match self.stage.set_controller(c) {
            Ok(()) => {
                self.setting_error = None;
                if let Some(d) = detail {
                    self.log(now_s, "set_controller", d);
                }
            }
            Err(err) => self.refuse_setting(now_s, "set_controller", &err),
        }
    }

    /// A live setting was refused: say why (kept for the app, and in the recording).
    pub(super) fn refuse_setting(&mut self, now_s: f64, kind: &str, err: &SimError) {
        let why = err.to_string();
        self.log(
            now_s,
            "setting_refused",
            json!({"command": kind, "reason": why}),
        );
        self.setting_error = Some(why);
    }

    /// Emergency stop: zero duties and disarm, sent at once (within this tick).
    pub fn emergency_stop(&mut self) {
        self.sup.emergency_stop();
        self.stop_motors();
    }
}
