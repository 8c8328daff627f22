//! The record of one control tick: what both loops (simulation and rig) emit, what the app
//! plots, the recording writes (its CSV form is `sim::telemetry`) and a replay reads back.
//!
//! Must not: hold anything that is not a plain value (records are copied freely).

use crate::estimation::Estimate;
use crate::model::RigState;
use crate::propulsion::{MotorDuties, PerMotor};
use crate::sensors::{EncoderReading, ImuSample};
use crate::trajectory::Reference;

/// Everything that happened in one control tick.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct LoopRecord {
    /// Time [s].
    pub t_s: f64,
    /// Reference.
    pub reference: Reference,
    /// True state (simulation; on hardware the encoder-derived state).
    pub truth: RigState,
    /// True angular accelerations [rad/s²].
    pub truth_accel_rad_s2: [f64; 2],
    /// Latest raw IMU sample.
    pub imu: ImuSample,
    /// Whether `imu` arrived in this tick.
    pub imu_fresh: bool,
    /// Encoder counts.
    pub encoders: EncoderReading,
    /// Estimate.
    pub estimate: Estimate,
    /// Duties applied from this tick on [%].
    pub duties: MotorDuties,
    /// Thrusts [N].
    pub thrust_n: PerMotor<f64>,
    /// Motor speeds [rpm].
    pub motor_rpm: PerMotor<f64>,
    /// Motor currents [A].
    pub current_a: PerMotor<f64>,
    /// Motors armed.
    pub armed: bool,
}
