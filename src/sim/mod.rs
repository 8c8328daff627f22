//! Deterministic multi-rate closed loop: plant (RK4) at its rate, IMU at its rate, estimator
//! and controller at the control rate, one [`LoopRecord`] per control tick.
//!
//! ```text
//! every control tick k (t = k / f_c):
//!   sensors (encoders now, IMU sample if one fell since the last tick)
//!   → estimator.step → controller.update → duty ceiling / arming → record
//!   → plant steps (RK4) until tick k+1, sampling the IMU at its own times
//! ```
//!
//! Same scenario and seed ⇒ bit-identical records. Must not: read wall-clock time, spawn
//! threads inside a step, iterate unsorted maps.

pub mod plant;
pub mod replay;
pub mod run_log;
pub mod telemetry;

pub use plant::PlantSim;
pub use run_log::{RunLog, RunReplay};

pub use telemetry::{LoopRecord, TelemetryWriter, CSV_COLUMNS};

use crate::control::{ControlError, ControllerKind, ControllerSection};
use crate::estimation::{EstimationError, EstimatorKind, EstimatorSection, Measurement};
use crate::model::{Model, RigState};
use crate::propulsion::MotorDuties;
use crate::scenario::Scenario;
use crate::sensors::ImuSample;
use crate::stage::{LoopStage, PlantReadout, Valid};
use crate::trajectory::{Axis, Chirp, Trajectory};

/// Errors building a simulation.
#[derive(Debug, thiserror::Error)]
pub enum SimError {
    /// The estimator could not be built.
    #[error("estimator: {0}")]
    Estimator(#[from] EstimationError),
    /// The controller could not be built.
    #[error("controller: {0}")]
    Controller(#[from] ControlError),
    /// A live command carried an invalid value (nothing was changed).
    #[error("{field}: {reason}")]
    InvalidCommand {
        /// Which setting.
        field: String,
        /// Why.
        reason: String,
    },
}

/// A live change applied between control ticks (from the app or a script). Settings come
/// checked ([`Valid`]): the loop applies them without parsing again.
#[derive(Debug, Clone, PartialEq)]
pub enum SimCommand {
    /// New controller settings (same kind keeps memory; another kind rebuilds it).
    SetController(Box<Valid<ControllerSection>>),
    /// New estimator settings (same kind keeps the filter state; another kind rebuilds it).
    SetEstimator(Box<Valid<EstimatorSection>>),
    /// Reset the estimator to the current true state.
    ResetEstimator,
    /// Apply a push (torque [N·m] on an axis for a duration [s]) from now.
    Push {
        /// Axis.
        axis: Axis,
        /// Torque [N·m].
        torque_nm: f64,
        /// Duration [s].
        duration_s: f64,
    },
    /// Hold the axis at an angle until released.
    Hold {
        /// Axis.
        axis: Axis,
        /// Angle [rad].
        angle_rad: f64,
    },
    /// Release a hold.
    Release,
    /// Scale all IMU noise sources.
    SetNoiseScale(f64),
    /// Emergency stop: zero duties and disarm.
    EmergencyStop,
    /// Arm again after an emergency stop.
    Arm,
    /// Replace one axis's reference trajectory (angles in degrees as in files).
    SetTrajectory {
        /// Axis.
        axis: Axis,
        /// The new trajectory.
        trajectory: Box<Valid<Trajectory>>,
    },
    /// Start a live chirp (its `start_s` on the simulation clock; refused while the motors
    /// are stopped), or abort one (`None`). See [`crate::stage`].
    SetLiveChirp(Option<Box<Valid<Chirp>>>),
}

/// How long a pre-roll holds the beam before letting it go [s].
pub const PRE_ROLL_HOLD_S: f64 = 1.0;

/// What the first half of a control tick leaves for its record and for the plant.
struct Tick {
    out: crate::stage::StageOutput,
    truth: RigState,
    enc: crate::sensors::EncoderReading,
    imu: Option<ImuSample>,
    duties: MotorDuties,
}

/// The running simulation: the plant and sensors around the shared [`LoopStage`].
pub struct Simulation {
    stage: LoopStage,
    plant: PlantSim,
    control_ticks: u64,
    steps_per_tick: u64,
    control_hz: f64,
    last_imu: ImuSample,
    armed: bool,
}

impl Simulation {
    /// Build from a loaded scenario (and run its pre-roll, `[initial] settle_s`).
    pub fn new(scenario: &Scenario) -> Result<Self, SimError> {
        let f = &scenario.file;
        let plant = PlantSim::new(scenario);
        let stage = LoopStage::new(scenario, plant.state())?;
        let steps_per_tick = (f.rates.plant_hz / f.rates.control_hz).round() as u64;
        let mut sim = Self {
            stage,
            plant,
            control_ticks: 0,
            steps_per_tick: steps_per_tick.max(1),
            control_hz: f.rates.control_hz,
            last_imu: ImuSample::default(),
            armed: true,
        };
        sim.pre_roll(f.initial.settle_s);
        Ok(sim)
    }

    /// The pre-roll (SPEC §11): held for [`PRE_ROLL_HOLD_S`], then free, with the reference at
    /// its t = 0 value; nothing is recorded and the clocks start at 0 afterwards.
    fn pre_roll(&mut self, settle_s: f64) {
        let ticks = (settle_s * self.control_hz).round() as u64;
        if ticks == 0 {
            return;
        }
        let held = (PRE_ROLL_HOLD_S * self.control_hz).round() as u64;
        self.plant.begin_pre_roll();
        for k in 0..ticks {
            if k == held {
                self.plant.release_pre_roll();
            }
            let tick = self.control(None);
            self.advance(tick.imu);
        }
        self.plant.end_pre_roll();
    }

    /// The estimator as it stands now (after `new`: where the pre-roll left it).
    pub fn into_estimator(self) -> Box<dyn crate::estimation::Estimator> {
        self.stage.into_estimator()
    }

    /// The scenario being run (with live changes applied).
    pub fn scenario(&self) -> &Scenario {
        self.stage.scenario()
    }
    /// The model being integrated.
    pub fn model(&self) -> &Model {
        self.plant.model()
    }
    /// The plant (read-only).
    pub fn plant(&self) -> &PlantSim {
        &self.plant
    }
    /// Current simulation time [s] (time of the next control tick).
    pub fn time_s(&self) -> f64 {
        self.control_ticks as f64 / self.control_hz
    }
    /// True state now.
    pub fn true_state(&self) -> RigState {
        self.plant.state()
    }
    /// Whether the motors are armed (false after an emergency stop).
    pub fn armed(&self) -> bool {
        self.armed
    }
    /// The live chirp, while one runs (timed on the simulation clock).
    pub fn live_chirp(&self) -> Option<&Chirp> {
        self.stage.live_chirp()
    }
    /// The running controller's kind.
    pub fn controller_kind(&self) -> ControllerKind {
        self.stage.controller_kind()
    }
    /// The running estimator's kind.
    pub fn estimator_kind(&self) -> EstimatorKind {
        self.stage.estimator_kind()
    }
    /// Whether the scenario's duration has been simulated.
    pub fn finished(&self) -> bool {
        self.time_s() > self.scenario().file.duration_s + 1e-12
    }

    /// Apply a live change (between ticks). On error nothing changed.
    pub fn apply(&mut self, cmd: SimCommand) -> Result<(), SimError> {
        match cmd {
            SimCommand::SetController(c) => self.stage.set_controller(*c)?,
            SimCommand::SetEstimator(e) => self.stage.set_estimator(*e, &self.plant.state())?,
            SimCommand::ResetEstimator => self.stage.reset_estimator(&self.plant.state()),
            SimCommand::Push {
                axis,
                torque_nm,
                duration_s,
            } => self.plant.push(axis, torque_nm, duration_s),
            SimCommand::Hold { axis, angle_rad } => self.plant.hold(axis, angle_rad),
            SimCommand::Release => self.plant.release(),
            SimCommand::SetNoiseScale(k) => {
                self.plant.set_noise_scale(k);
                // Kept in the scenario too, so it shows the live value like every other edit.
                self.stage
                    .note_noise_scale(self.plant.imu_config().noise_scale);
            }
            SimCommand::EmergencyStop => {
                self.armed = false;
                self.plant.set_duties(&MotorDuties::zero());
                // An E-stop ends a live chirp: it does not resume on arming again.
                self.stage.set_live_chirp(None);
            }
            SimCommand::Arm => self.armed = true,
            SimCommand::SetTrajectory { axis, trajectory } => {
                self.stage.set_trajectory(axis, *trajectory);
            }
            SimCommand::SetLiveChirp(Some(_)) if !self.armed => {
                return Err(SimError::InvalidCommand {
                    field: "chirp".into(),
                    reason: "the motors are stopped (E-stop): arm before a chirp".into(),
                });
            }
            SimCommand::SetLiveChirp(c) => self.stage.set_live_chirp(c.map(|c| *c)),
        }
        Ok(())
    }

    /// Run one control tick: sense, estimate, control, record, then integrate to the next tick.
    pub fn step(&mut self) -> LoopRecord {
        let t = self.control_ticks as f64 / self.control_hz;
        let tick = self.control(Some(t));
        let rec = self.record(t, &tick);
        self.advance(tick.imu);
        self.control_ticks += 1;
        rec
    }

    /// The first half of a control tick at time `t`, or (`None`) of a pre-roll tick toward
    /// the t = 0 reference at rest: sense, run the stage, command the motors.
    fn control(&mut self, at: Option<f64>) -> Tick {
        let t = at.unwrap_or(0.0);
        let dt_c = 1.0 / self.control_hz;
        self.plant.apply_hold();
        let enc = self.plant.encoders();
        let imu = self.plant.take_imu();
        let truth = self.plant.state();
        let meas = Measurement {
            t_s: t,
            imu,
            encoders: Some(enc),
            truth: None,
        };
        let out = match at {
            Some(t) => self
                .stage
                .step(&meas, Some(truth), &self.plant.duties(), t, dt_c),
            None => self
                .stage
                .step_at_rest(&meas, Some(truth), &self.plant.duties(), dt_c),
        };
        let ceiling = self.scenario().file.controller.duty_ceiling_pct;
        // Supervisor: clamp again before a motor sees the command; disarmed ⇒ zero.
        let duties = if self.armed {
            out.command.clamped(ceiling)
        } else {
            MotorDuties::zero()
        };
        self.plant.set_duties(&duties);
        Tick {
            out,
            truth,
            enc,
            imu,
            duties,
        }
    }

    /// The record of a tick, read from the plant after its duties were set (a pre-roll tick
    /// has none: nothing of it is kept, so its motor and acceleration read-outs are not made).
    fn record(&self, t: f64, tick: &Tick) -> LoopRecord {
        let w = self.plant.motor_rad_s();
        let readout = PlantReadout {
            truth: tick.truth,
            truth_accel_rad_s2: self.plant.accel_rad_s2(),
            // A tick without a fresh sample records the last one (flagged not fresh).
            imu: tick.imu.unwrap_or(self.last_imu),
            imu_fresh: tick.imu.is_some(),
            encoders: tick.enc,
            duties: tick.duties,
            thrust_n: self.plant.thrusts_n(),
            motor_rpm: w.map(crate::units::rad_s_to_rpm),
            current_a: self.plant.currents_a(),
            armed: self.armed,
        };
        LoopStage::record(t, &tick.out, &readout)
    }

    /// The second half of a tick: keep its IMU sample (if one came) as the last one, and
    /// integrate the plant to the next control tick.
    fn advance(&mut self, imu: Option<ImuSample>) {
        if let Some(s) = imu {
            self.last_imu = s;
        }
        for _ in 0..self.steps_per_tick {
            self.plant.step();
        }
    }

    /// Run to the scenario's end, handing every record to `sink`.
    pub fn run(&mut self, mut sink: impl FnMut(&LoopRecord)) {
        while !self.finished() {
            let r = self.step();
            sink(&r);
        }
    }

    /// Run to the end and collect every record.
    pub fn run_collect(&mut self) -> Vec<LoopRecord> {
        let f = &self.scenario().file;
        let n = (f.duration_s * f.rates.control_hz).ceil() as usize + 1;
        let mut v = Vec::with_capacity(n);
        self.run(|r| v.push(*r));
        v
    }
}

/// Run a scenario start to end (convenience for CLI, tests and sweeps).
pub fn run_scenario(s: &Scenario) -> Result<Vec<LoopRecord>, SimError> {
    Ok(Simulation::new(s)?.run_collect())
}
