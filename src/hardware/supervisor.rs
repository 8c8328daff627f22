//! PC-side safety supervisor: arming, emergency stop, telemetry watchdog, duty ceiling,
//! and whether gain changes may be applied.
//!
//! ```text
//!  Disconnected ──telemetry──► Disarmed ──arm(confirmed, rig idle)──► Armed
//!        ▲                       ▲  ▲                                  │
//!        │                       │  └──────────── disarm ──────────────┤
//!        │                       └── clear_fault ── Fault(reason) ◄────┘ E-stop, telemetry lost
//!        └──────── port reopened ───────────────────────┘              200 ms, port lost
//! ```
//!
//! A lost port is a fault from any state; when the port is reopened the state goes back to
//! Disconnected, so the rig comes back disarmed and must be armed again by the user. An
//! emergency stop stays latched through a reconnect (it needs clearing).

use crate::link::TELEMETRY_TIMEOUT_S;
use crate::propulsion::MotorDuties;

/// The statement a user must acknowledge to arm (shown in the confirmation dialog).
pub const ARM_RISK_STATEMENT: &str =
    "I understand that arming spins four propellers that can cut fingers; the rig is clear, clamped, and I can reach the emergency stop (Esc).";

/// Why the supervisor is in a fault.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum FaultReason {
    /// The user pressed the emergency stop.
    EmergencyStop,
    /// No telemetry for longer than the timeout.
    TelemetryLost,
    /// The port went away.
    Disconnected(String),
    /// The rig reported that its watchdog cut the motors.
    RigWatchdog,
    /// The rig speaks another protocol version (the PC refuses to go on).
    VersionMismatch {
        /// The PC's version.
        pc: u8,
        /// The rig's version.
        rig: u8,
    },
}

impl std::fmt::Display for FaultReason {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            FaultReason::EmergencyStop => write!(f, "emergency stop"),
            FaultReason::TelemetryLost => write!(
                f,
                "telemetry lost (none for {:.0} ms)",
                TELEMETRY_TIMEOUT_S * 1000.0
            ),
            FaultReason::Disconnected(why) => write!(f, "port lost ({why})"),
            FaultReason::RigWatchdog => write!(f, "the rig's watchdog cut the motors"),
            FaultReason::VersionMismatch { pc, rig } => {
                write!(f, "protocol version mismatch: PC v{pc}, rig v{rig}")
            }
        }
    }
}

/// Supervisor state.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum SupervisorState {
    /// No telemetry yet.
    Disconnected,
    /// Connected, motors off.
    Disarmed,
    /// Connected, controller output goes to the motors.
    Armed,
    /// Stopped by a fault; motors off until cleared.
    Fault(FaultReason),
}

/// Why an arm request was refused.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum ArmError {
    /// The confirmation did not acknowledge the risk statement.
    #[error("arming needs the risk statement acknowledged")]
    NotConfirmed,
    /// The rig is moving or the motors are commanded.
    #[error("the rig is not idle (moving or motors commanded)")]
    RigNotIdle,
    /// Not connected or in a fault.
    #[error("cannot arm in state {0:?}")]
    WrongState(SupervisorState),
}

/// The supervisor.
#[derive(Debug, Clone)]
pub struct Supervisor {
    state: SupervisorState,
    ceiling_pct: f64,
    last_telemetry_s: Option<f64>,
    /// Apply gain changes while armed.
    pub live_apply: bool,
}

impl Supervisor {
    /// Disconnected, with a duty ceiling [%].
    pub fn new(ceiling_pct: f64) -> Self {
        Self {
            state: SupervisorState::Disconnected,
            ceiling_pct,
            last_telemetry_s: None,
            live_apply: false,
        }
    }
    /// Current state.
    pub fn state(&self) -> &SupervisorState {
        &self.state
    }
    /// Whether the motors are armed.
    pub fn armed(&self) -> bool {
        self.state == SupervisorState::Armed
    }
    /// Telemetry arrived at `now_s`.
    pub fn on_telemetry(&mut self, now_s: f64) {
        self.last_telemetry_s = Some(now_s);
        if self.state == SupervisorState::Disconnected {
            self.state = SupervisorState::Disarmed;
        }
    }
    /// Check the telemetry watchdog; true when it tripped now.
    pub fn check_timeout(&mut self, now_s: f64) -> bool {
        let Some(last) = self.last_telemetry_s else {
            return false;
        };
        let live = matches!(
            self.state,
            SupervisorState::Armed | SupervisorState::Disarmed
        );
        if live && now_s - last > TELEMETRY_TIMEOUT_S {
            self.state = SupervisorState::Fault(FaultReason::TelemetryLost);
            return true;
        }
        false
    }
    /// Arm, if confirmed and the rig is idle.
    pub fn request_arm(&mut self, acknowledged: &str, rig_idle: bool) -> Result<(), ArmError> {
        if acknowledged != ARM_RISK_STATEMENT {
            return Err(ArmError::NotConfirmed);
        }
        if self.state != SupervisorState::Disarmed {
            return Err(ArmError::WrongState(self.state.clone()));
        }
        if !rig_idle {
            return Err(ArmError::RigNotIdle);
        }
        self.state = SupervisorState::Armed;
        Ok(())
    }
    /// Disarm (no fault).
    pub fn disarm(&mut self) {
        if self.state == SupervisorState::Armed {
            self.state = SupervisorState::Disarmed;
        }
    }
    /// Emergency stop: always works, from any state.
    pub fn emergency_stop(&mut self) {
        self.state = SupervisorState::Fault(FaultReason::EmergencyStop);
    }
    /// Enter a fault.
    pub fn fault(&mut self, reason: FaultReason) {
        self.state = SupervisorState::Fault(reason);
    }
    /// The port went away: a fault from any state (a latched emergency stop stays as it is).
    pub fn port_lost(&mut self, why: String) {
        if self.state != SupervisorState::Fault(FaultReason::EmergencyStop) {
            self.state = SupervisorState::Fault(FaultReason::Disconnected(why));
        }
        self.last_telemetry_s = None;
    }
    /// The port was reopened: a port-lost fault becomes Disconnected (waiting for telemetry,
    /// then Disarmed; never Armed); any other fault stays until cleared.
    pub fn port_reopened(&mut self) {
        self.last_telemetry_s = None;
        if matches!(
            self.state,
            SupervisorState::Fault(FaultReason::Disconnected(_))
        ) {
            self.state = SupervisorState::Disconnected;
        }
    }
    /// Clear a fault (back to disarmed if telemetry is fresh, else disconnected).
    pub fn clear_fault(&mut self, now_s: f64) {
        if matches!(self.state, SupervisorState::Fault(_)) {
            let fresh = self
                .last_telemetry_s
                .is_some_and(|t| now_s - t <= TELEMETRY_TIMEOUT_S);
            self.state = if fresh {
                SupervisorState::Disarmed
            } else {
                SupervisorState::Disconnected
            };
        }
    }
    /// What the motors may receive: the command clamped to the ceiling when armed, else zero.
    pub fn gate(&self, cmd: &MotorDuties) -> MotorDuties {
        if self.armed() {
            cmd.clamped(self.ceiling_pct)
        } else {
            MotorDuties::zero()
        }
    }
    /// Whether gain changes may be applied now.
    pub fn may_apply_gains(&self) -> bool {
        !self.armed() || self.live_apply
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn connected() -> Supervisor {
        let mut s = Supervisor::new(74.0);
        s.on_telemetry(0.0);
        s
    }

    #[test]
    fn arming_needs_the_statement_an_idle_rig_and_a_connection() {
        let mut s = Supervisor::new(74.0);
        assert!(matches!(
            s.request_arm(ARM_RISK_STATEMENT, true),
            Err(ArmError::WrongState(_))
        ));
        s.on_telemetry(0.0);
        assert_eq!(s.request_arm("yes", true), Err(ArmError::NotConfirmed));
        assert_eq!(
            s.request_arm(ARM_RISK_STATEMENT, false),
            Err(ArmError::RigNotIdle)
        );
        assert!(!s.armed());
        assert_eq!(s.request_arm(ARM_RISK_STATEMENT, true), Ok(()));
        assert!(s.armed());
    }

    #[test]
    fn gate_zeroes_unless_armed_and_clamps_to_the_ceiling() {
        let mut s = connected();
        let cmd = MotorDuties {
            down: 90.0,
            up: 60.0,
            left: f64::NAN,
            right: -5.0,
        };
        assert_eq!(s.gate(&cmd), MotorDuties::zero());
        s.request_arm(ARM_RISK_STATEMENT, true).expect("arm");
        assert_eq!(
            s.gate(&cmd),
            MotorDuties {
                down: 74.0,
                up: 60.0,
                left: 0.0,
                right: 0.0
            }
        );
    }

    #[test]
    fn emergency_stop_always_works_and_needs_clearing() {
        let mut s = connected();
        s.request_arm(ARM_RISK_STATEMENT, true).expect("arm");
        s.emergency_stop();
        assert_eq!(s.gate(&MotorDuties::splat(60.0)), MotorDuties::zero());
        assert!(s.request_arm(ARM_RISK_STATEMENT, true).is_err());
        s.clear_fault(0.1);
        assert_eq!(*s.state(), SupervisorState::Disarmed);
    }

    #[test]
    fn a_lost_port_faults_even_when_armed_and_a_reopened_one_comes_back_disarmed() {
        let mut s = connected();
        s.request_arm(ARM_RISK_STATEMENT, true).expect("arm");
        s.port_lost("gone".into());
        assert_eq!(
            *s.state(),
            SupervisorState::Fault(FaultReason::Disconnected("gone".into()))
        );
        assert_eq!(s.gate(&MotorDuties::splat(60.0)), MotorDuties::zero());
        // Stale telemetry time must not trip (or satisfy) anything after the reopen.
        assert!(!s.check_timeout(10.0));
        s.port_reopened();
        assert_eq!(*s.state(), SupervisorState::Disconnected);
        assert!(s.request_arm(ARM_RISK_STATEMENT, true).is_err());
        s.on_telemetry(11.0);
        assert_eq!(*s.state(), SupervisorState::Disarmed, "disarmed, not armed");
    }

    #[test]
    fn an_emergency_stop_stays_latched_through_a_reconnect() {
        let mut s = connected();
        s.emergency_stop();
        s.port_lost("gone".into());
        s.port_reopened();
        s.on_telemetry(1.0);
        assert_eq!(
            *s.state(),
            SupervisorState::Fault(FaultReason::EmergencyStop)
        );
        s.clear_fault(1.0);
        assert_eq!(*s.state(), SupervisorState::Disarmed);
    }

    #[test]
    fn fault_reasons_read_as_sentences() {
        assert_eq!(
            FaultReason::Disconnected("disconnected: /dev/ttyUSB0".into()).to_string(),
            "port lost (disconnected: /dev/ttyUSB0)"
        );
        assert_eq!(
            FaultReason::VersionMismatch { pc: 2, rig: 1 }.to_string(),
            "protocol version mismatch: PC v2, rig v1"
        );
        assert_eq!(
            FaultReason::TelemetryLost.to_string(),
            "telemetry lost (none for 200 ms)"
        );
    }

    #[test]
    fn telemetry_silence_over_200_ms_faults_and_gains_wait_for_disarm() {
        let mut s = connected();
        s.request_arm(ARM_RISK_STATEMENT, true).expect("arm");
        assert!(!s.may_apply_gains());
        s.live_apply = true;
        assert!(s.may_apply_gains());
        assert!(!s.check_timeout(0.2));
        assert!(s.check_timeout(0.2001));
        assert_eq!(
            *s.state(),
            SupervisorState::Fault(FaultReason::TelemetryLost)
        );
        assert_eq!(s.gate(&MotorDuties::splat(60.0)), MotorDuties::zero());
    }
}
