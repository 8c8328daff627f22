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
pub mod telemetry;

pub use plant::PlantSim;

pub use telemetry::{LoopRecord, TelemetryWriter, CSV_COLUMNS};

use crate::control::{self, ControlError, Controller, ControllerSection};
use crate::estimation::{
    self, EstimationError, Estimator, EstimatorContext, EstimatorSection, Measurement,
};
use crate::model::{Model, RigState};
use crate::propulsion::MotorDuties;
use crate::scenario::Scenario;
use crate::sensors::ImuSample;
use crate::trajectory::{Axis, Reference, Trajectory};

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

/// A live change applied between control ticks (from the app or a script).
#[derive(Debug, Clone, PartialEq)]
pub enum SimCommand {
    /// New controller settings (same kind keeps memory; another kind rebuilds it).
    SetController(Box<ControllerSection>),
    /// New estimator settings (same kind keeps the filter state; another kind rebuilds it).
    SetEstimator(Box<EstimatorSection>),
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
    /// Replace one axis's reference trajectory (validated; angles in degrees as in files).
    SetTrajectory {
        /// Axis.
        axis: Axis,
        /// The new trajectory.
        trajectory: Box<Trajectory>,
    },
}

/// The running simulation.
pub struct Simulation {
    scenario: Scenario,
    plant: PlantSim,
    estimator: Box<dyn Estimator>,
    controller: Box<dyn Controller>,
    control_ticks: u64,
    steps_per_tick: u64,
    last_imu: ImuSample,
    armed: bool,
}

impl Simulation {
    /// Build from a loaded scenario.
    pub fn new(scenario: &Scenario) -> Result<Self, SimError> {
        let f = &scenario.file;
        let plant = PlantSim::new(scenario);
        let x0 = plant.state();
        let ctx = EstimatorContext {
            model: plant.model().clone(),
            imu: plant.imu_config().clone(),
            encoders: f.sensors.encoders.clone(),
            x0,
        };
        let mut estimator = estimation::build(&f.estimator, &ctx)?;
        estimator.reset(&x0);
        let controller = control::build(&f.controller, &scenario.params)?;
        let steps_per_tick = (f.rates.plant_hz / f.rates.control_hz).round() as u64;
        Ok(Self {
            scenario: scenario.clone(),
            plant,
            estimator,
            controller,
            control_ticks: 0,
            steps_per_tick: steps_per_tick.max(1),
            last_imu: ImuSample::default(),
            armed: true,
        })
    }

    /// The scenario being run (with live changes applied).
    pub fn scenario(&self) -> &Scenario {
        &self.scenario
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
        self.control_ticks as f64 / self.scenario.file.rates.control_hz
    }
    /// True state now.
    pub fn true_state(&self) -> RigState {
        self.plant.state()
    }
    /// Whether the motors are armed (false after an emergency stop).
    pub fn armed(&self) -> bool {
        self.armed
    }
    /// The running controller's name.
    pub fn controller_name(&self) -> &'static str {
        self.controller.name()
    }
    /// The running estimator's name.
    pub fn estimator_name(&self) -> &'static str {
        self.estimator.name()
    }
    /// Whether the scenario's duration has been simulated.
    pub fn finished(&self) -> bool {
        self.time_s() > self.scenario.file.duration_s + 1e-12
    }

    /// Apply a live change (between ticks).
    pub fn apply(&mut self, cmd: SimCommand) -> Result<(), SimError> {
        match cmd {
            SimCommand::SetController(c) => {
                if c.kind.as_str() == self.controller.name() {
                    self.controller.set_config(&c)?;
                } else {
                    self.controller = control::build(&c, &self.scenario.params)?;
                }
                self.scenario.file.controller = *c;
            }
            SimCommand::SetEstimator(e) => {
                if e.kind.as_str() == self.estimator.name() {
                    self.estimator.set_config(&e)?;
                } else {
                    let ctx = EstimatorContext {
                        model: self.plant.model().clone(),
                        imu: self.plant.imu_config().clone(),
                        encoders: self.plant.encoder_config().clone(),
                        x0: self.plant.state(),
                    };
                    self.estimator = estimation::build(&e, &ctx)?;
                    self.estimator.reset(&self.plant.state());
                }
                self.scenario.file.estimator = *e;
            }
            SimCommand::ResetEstimator => self.estimator.reset(&self.plant.state()),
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
                self.scenario.file.sensors.imu.noise_scale = k;
            }
            SimCommand::EmergencyStop => {
                self.armed = false;
                self.plant.set_duties(&MotorDuties::zero());
            }
            SimCommand::Arm => self.armed = true,
            SimCommand::SetTrajectory { axis, trajectory } => {
                let name = match axis {
                    Axis::Pitch => "pitch",
                    Axis::Yaw => "yaw",
                };
                trajectory.validate().map_err(|e| {
                    let e = e.within(&format!("trajectory.{name}"));
                    SimError::InvalidCommand {
                        field: e.field,
                        reason: e.reason,
                    }
                })?;
                let slot = match axis {
                    Axis::Pitch => &mut self.scenario.file.trajectory.pitch,
                    Axis::Yaw => &mut self.scenario.file.trajectory.yaw,
                };
                *slot = *trajectory;
            }
        }
        Ok(())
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

    /// Run one control tick: sense, estimate, control, record, then integrate to the next tick.
    pub fn step(&mut self) -> LoopRecord {
        let fc = self.scenario.file.rates.control_hz;
        let t = self.control_ticks as f64 / fc;
        let dt_c = 1.0 / fc;
        self.plant.apply_hold();
        let enc = self.plant.encoders();
        let imu = self.plant.take_imu();
        let truth = self.plant.state();
        let meas = Measurement {
            t_s: t,
            imu,
            encoders: Some(enc),
            truth: Some(truth),
        };
        let estimate = self.estimator.step(dt_c, &meas, &self.plant.duties());
        let reference = self.reference_at(t);
        let ceiling = self.scenario.file.controller.duty_ceiling_pct;
        let cmd = self.controller.update(t, &reference, &estimate, dt_c);
        // Supervisor: clamp again before a motor sees the command; disarmed ⇒ zero.
        let duties = if self.armed {
            cmd.clamped(ceiling)
        } else {
            MotorDuties::zero()
        };
        self.plant.set_duties(&duties);
        let w = self.plant.motor_rad_s();
        let rec = LoopRecord {
            t_s: t,
            reference,
            truth,
            truth_accel_rad_s2: self.plant.accel_rad_s2(),
            imu: imu.unwrap_or(self.last_imu),
            imu_fresh: imu.is_some(),
            encoders: enc,
            estimate,
            duties,
            thrust_n: self.plant.thrusts_n(),
            motor_rpm: w.map(crate::units::rad_s_to_rpm),
            current_a: self.plant.currents_a(),
            armed: self.armed,
        };
        if let Some(s) = imu {
            self.last_imu = s;
        }
        for _ in 0..self.steps_per_tick {
            self.plant.step();
        }
        self.control_ticks += 1;
        rec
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
        let n = (self.scenario.file.duration_s * self.scenario.file.rates.control_hz).ceil()
            as usize
            + 1;
        let mut v = Vec::with_capacity(n);
        self.run(|r| v.push(*r));
        v
    }
}

/// Run a scenario start to end (convenience for CLI, tests and sweeps).
pub fn run_scenario(s: &Scenario) -> Result<Vec<LoopRecord>, SimError> {
    Ok(Simulation::new(s)?.run_collect())
}
