//! Motor test, the bring-up mode of the hardware loop: per-motor test duties replace the
//! controller's output so a rig owner can spin one motor at a time.
//!
//! Safety rules (each tested on the emulator, tests/bringup.rs):
//! - The mode starts only with the interlock statement ([`MOTOR_TEST_INTERLOCK`]) confirmed,
//!   and a test duty is accepted only while the rig is armed.
//! - Every duty is limited to [zero throttle, ceiling], the ceiling being the lower of the PC's
//!   and the one the rig reported in its handshake; what was asked above it is reported capped.
//! - Releasing a motor sends zero throttle (50 %, docs/link-protocol.md) for it; 3 s after the
//!   last change ([`MOTOR_TEST_AUTO_STOP_S`], on the loop's own clock) all four go to zero
//!   throttle by themselves.
//! - Disarming resets every test duty to zero throttle (arming again never resumes a spin);
//!   a fault (E-stop, link lost, port lost) ends the mode, so the interlock must be confirmed
//!   again; leaving the mode disarms (zero duties, `Disarm`), so the controller never takes
//!   over a rig that was being tested.
//!
//! Must not: send frames itself (the tick sends what this returns) or read the port.

use super::HardwareLoop;
use crate::hardware::supervisor::SupervisorState;
use crate::hardware::transport::Transport;
use crate::propulsion::{MotorDuties, MOTOR_NAMES};
use crate::sensors::calibration::NOMINAL_ZERO_THROTTLE_PCT;
use serde_json::json;

/// The statement the user confirms to start the motor test.
pub const MOTOR_TEST_INTERLOCK: &str =
    "The propellers are off, or the rig is clamped and clear of people and objects.";

/// Test duties fall back to zero throttle this long after the last change [s].
pub const MOTOR_TEST_AUTO_STOP_S: f64 = 3.0;

/// What the app asks of the motor test.
#[derive(Debug, Clone, PartialEq)]
pub enum MotorTestCommand {
    /// Start the mode; the text must be [`MOTOR_TEST_INTERLOCK`].
    Enter {
        /// The statement the user confirmed.
        interlock: String,
    },
    /// Set one motor's test duty [%] (index in the order down, up, left, right).
    Set {
        /// Motor index (0 down, 1 up, 2 left, 3 right).
        motor: usize,
        /// Requested duty [%].
        duty_pct: f64,
    },
    /// The slider was let go: that motor to zero throttle.
    Release {
        /// Motor index.
        motor: usize,
    },
    /// All four to zero throttle (the panel's Stop), staying in the mode.
    StopAll,
    /// Leave the mode (disarms: see the module doc).
    Leave,
}

/// Why a motor-test command was refused (nothing changed then).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MotorTestError {
    /// The interlock statement was not confirmed.
    #[error("motor test needs the interlock confirmed: \"{MOTOR_TEST_INTERLOCK}\"")]
    NotConfirmed,
    /// A duty was sent while the mode is off.
    #[error("motor test is off (confirm the interlock to start it)")]
    NotActive,
    /// A duty was sent while the rig is not armed.
    #[error("motor test duties are taken only while armed (state {0:?})")]
    NotArmed(SupervisorState),
    /// No such motor.
    #[error("no motor {0} (0 down, 1 up, 2 left, 3 right)")]
    NoSuchMotor(usize),
    /// A duty that is not a number.
    #[error("the {motor} duty must be a finite number, got {duty_pct}")]
    NotFinite {
        /// Motor name.
        motor: &'static str,
        /// What was sent.
        duty_pct: f64,
    },
}

/// The motor test as the app sees it.
#[derive(Debug, Clone, PartialEq)]
pub struct MotorTestStatus {
    /// Whether the mode is on.
    pub active: bool,
    /// Test duties commanded now [%] (down, up, left, right), after the ceiling; zero throttle
    /// when released.
    pub duties_pct: [f64; 4],
    /// Which motors were asked for more than the ceiling (and got the ceiling).
    pub capped: [bool; 4],
    /// The ceiling the duties are limited to [%].
    pub ceiling_pct: f64,
    /// Seconds left before the automatic stop (`None` while nothing spins).
    pub auto_stop_in_s: Option<f64>,
    /// Why the last automatic end happened (auto stop, fault), if one did since the last change.
    pub stopped_because: Option<String>,
    /// Why the last command was refused; `None` after an accepted one.
    pub refused: Option<MotorTestError>,
}

/// The loop's motor-test state.
#[derive(Debug, Clone)]
pub(super) struct MotorTest {
    active: bool,
    duties_pct: [f64; 4],
    capped: [bool; 4],
    last_change_s: f64,
    stopped_because: Option<String>,
    refused: Option<MotorTestError>,
}

impl Default for MotorTest {
    fn default() -> Self {
        Self {
            active: false,
            duties_pct: [NOMINAL_ZERO_THROTTLE_PCT; 4],
            capped: [false; 4],
            last_change_s: 0.0,
            stopped_because: None,
            refused: None,
        }
    }
}

impl MotorTest {
    fn spinning(&self) -> bool {
        self.duties_pct
            .iter()
            .any(|d| *d > NOMINAL_ZERO_THROTTLE_PCT)
    }
    fn zero_all(&mut self) {
        self.duties_pct = [NOMINAL_ZERO_THROTTLE_PCT; 4];
        self.capped = [false; 4];
    }
}

impl<T: Transport> HardwareLoop<T> {
    /// The ceiling test duties are limited to [%]: the PC's, or the rig's from its handshake
    /// when lower.
    pub fn motor_test_ceiling_pct(&self) -> f64 {
        let pc = self.cfg.duty_ceiling_pct;
        match self.hello_ack {
            Some((_, rig, _)) => pc.min(f64::from(rig) / 100.0),
            None => pc,
        }
    }

    /// The motor test's state for the app.
    pub fn motor_test_status(&self) -> MotorTestStatus {
        let m = &self.motor_test;
        MotorTestStatus {
            active: m.active,
            duties_pct: m.duties_pct,
            capped: m.capped,
            ceiling_pct: self.motor_test_ceiling_pct(),
            auto_stop_in_s: (m.active && m.spinning())
                .then(|| (m.last_change_s + MOTOR_TEST_AUTO_STOP_S - self.now_s).max(0.0)),
            stopped_because: m.stopped_because.clone(),
            refused: m.refused.clone(),
        }
    }

    /// Apply a motor-test command at loop time `now_s` (a refusal is kept in the status).
    pub(super) fn motor_test_command(
        &mut self,
        cmd: MotorTestCommand,
        now_s: f64,
    ) -> Result<(), MotorTestError> {
        let r = self.motor_test_apply(cmd, now_s);
        if let Err(e) = &r {
            self.log(
                now_s,
                "motor_test_refused",
                json!({"reason": e.to_string()}),
            );
        }
        self.motor_test.refused = r.clone().err();
        r
    }

    fn motor_test_apply(
        &mut self,
        cmd: MotorTestCommand,
        now_s: f64,
    ) -> Result<(), MotorTestError> {
        match cmd {
            MotorTestCommand::Enter { interlock } => {
                if interlock != MOTOR_TEST_INTERLOCK {
                    return Err(MotorTestError::NotConfirmed);
                }
                self.motor_test = MotorTest {
                    active: true,
                    last_change_s: now_s,
                    ..Default::default()
                };
                self.log(now_s, "motor_test_started", json!({}));
            }
            MotorTestCommand::Set { motor, duty_pct } => {
                if !self.motor_test.active {
                    return Err(MotorTestError::NotActive);
                }
                let name = *MOTOR_NAMES
                    .get(motor)
                    .ok_or(MotorTestError::NoSuchMotor(motor))?;
                if !duty_pct.is_finite() {
                    return Err(MotorTestError::NotFinite {
                        motor: name,
                        duty_pct,
                    });
                }
                if !self.sup.armed() {
                    return Err(MotorTestError::NotArmed(self.sup.state().clone()));
                }
                let ceiling = self.motor_test_ceiling_pct();
                let d = duty_pct.clamp(
                    NOMINAL_ZERO_THROTTLE_PCT,
                    ceiling.max(NOMINAL_ZERO_THROTTLE_PCT),
                );
                let m = &mut self.motor_test;
                m.duties_pct[motor] = d;
                m.capped[motor] = duty_pct > ceiling;
                m.last_change_s = now_s;
                m.stopped_because = None;
                self.log(
                    now_s,
                    "motor_test_duty",
                    json!({"motor": name, "asked_pct": duty_pct, "duty_pct": d}),
                );
            }
            MotorTestCommand::Release { motor } => {
                let name = *MOTOR_NAMES
                    .get(motor)
                    .ok_or(MotorTestError::NoSuchMotor(motor))?;
                let m = &mut self.motor_test;
                m.duties_pct[motor] = NOMINAL_ZERO_THROTTLE_PCT;
                m.capped[motor] = false;
                m.last_change_s = now_s;
                self.log(now_s, "motor_test_release", json!({"motor": name}));
            }
            MotorTestCommand::StopAll => {
                self.motor_test.zero_all();
                self.motor_test.last_change_s = now_s;
                self.log(
                    now_s,
                    "motor_test_stop",
                    json!({"duties_pct": NOMINAL_ZERO_THROTTLE_PCT}),
                );
            }
            MotorTestCommand::Leave => {
                let was = self.motor_test.active;
                self.motor_test = MotorTest::default();
                if was {
                    self.log(now_s, "motor_test_left", json!({"duties_zeroed": true}));
                    self.sup.disarm();
                    self.stop_motors();
                }
            }
        }
        Ok(())
    }

    /// What goes to the supervisor's gate this tick: the controller's duties, or in motor test
    /// the test duties (see the module doc for when they fall back to zero throttle).
    pub(super) fn motor_test_override(
        &mut self,
        controller: MotorDuties,
        now_s: f64,
    ) -> MotorDuties {
        if !self.motor_test.active {
            return controller;
        }
        if let SupervisorState::Fault(why) = self.sup.state() {
            let why = format!("motor test ended: {why}");
            self.log(
                now_s,
                "motor_test_left",
                json!({"reason": why, "duties_zeroed": true}),
            );
            self.motor_test = MotorTest {
                stopped_because: Some(why),
                ..Default::default()
            };
            return MotorDuties::zero();
        }
        if !self.sup.armed() {
            if self.motor_test.spinning() {
                self.motor_test.zero_all();
                self.motor_test.stopped_because = Some("disarmed".into());
            }
            return MotorDuties::splat(NOMINAL_ZERO_THROTTLE_PCT);
        }
        if self.motor_test.spinning()
            && now_s - self.motor_test.last_change_s >= MOTOR_TEST_AUTO_STOP_S
        {
            self.motor_test.zero_all();
            self.motor_test.stopped_because = Some(format!(
                "automatic stop: no change for {MOTOR_TEST_AUTO_STOP_S} s"
            ));
            self.log(
                now_s,
                "motor_test_auto_stop",
                json!({"duties_pct": NOMINAL_ZERO_THROTTLE_PCT}),
            );
        }
        MotorDuties::from_array(self.motor_test.duties_pct)
    }
}
