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

pub mod replay;
pub mod telemetry;

pub use telemetry::{LoopRecord, TelemetryWriter, CSV_COLUMNS};

use crate::control::{self, ControlError, Controller, ControllerSection};
use crate::estimation::{
    self, Estimate, EstimationError, Estimator, EstimatorContext, EstimatorSection, Measurement,
};
use crate::model::dynamics::Torques;
use crate::model::{Model, PlantState, RigState};
use crate::propulsion::{MotorCommand, MotorDuties, PerMotor};
use crate::scenario::Scenario;
use crate::sensors::{EncoderConfig, ImuModel, ImuSample};
use crate::trajectory::{Axis, Disturbance, Reference};
use crate::units::deg_to_rad;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// Errors building a simulation.
#[derive(Debug, thiserror::Error)]
pub enum SimError {
    /// The estimator could not be built.
    #[error("estimator: {0}")]
    Estimator(#[from] EstimationError),
    /// The controller could not be built.
    #[error("controller: {0}")]
    Controller(#[from] ControlError),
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
}

/// The running simulation.
pub struct Simulation {
    scenario: Scenario,
    model: Model,
    plant: PlantState,
    imu: ImuModel,
    rng_imu: ChaCha8Rng,
    enc: EncoderConfig,
    estimator: Box<dyn Estimator>,
    controller: Box<dyn Controller>,
    duties: MotorDuties,
    motor_cmd: MotorCommand,
    plant_steps: u64,
    control_ticks: u64,
    steps_per_tick: u64,
    pending_imu: Option<ImuSample>,
    last_imu: ImuSample,
    last_estimate: Estimate,
    live_push: Option<(Axis, f64, f64)>,
    live_hold: Option<(Axis, f64)>,
    armed: bool,
    g: f64,
}

/// Seed of the IMU noise stream (separate streams keep one source's draws from shifting
/// another's when a feature is added).
const IMU_STREAM: u64 = 0x494d_5530;

impl Simulation {
    /// Build from a loaded scenario.
    pub fn new(scenario: &Scenario) -> Result<Self, SimError> {
        let f = &scenario.file;
        let model = Model::from_params(&scenario.params, f.thesis_exact);
        let mut imu_cfg = f.sensors.imu.clone();
        imu_cfg.rate_hz = f.rates.imu_hz;
        let x0 = RigState {
            theta_rad: deg_to_rad(f.initial.theta_deg),
            theta_rate_rad_s: deg_to_rad(f.initial.theta_rate_dps),
            psi_rad: deg_to_rad(f.initial.psi_deg),
            psi_rate_rad_s: deg_to_rad(f.initial.psi_rate_dps),
        };
        let ctx = EstimatorContext {
            model: model.clone(),
            imu: imu_cfg.clone(),
            encoders: f.sensors.encoders.clone(),
            x0,
        };
        let mut estimator = estimation::build(&f.estimator, &ctx)?;
        estimator.reset(&x0);
        let controller = control::build(&f.controller, &scenario.params)?;
        let steps_per_tick = (f.rates.plant_hz / f.rates.control_hz).round() as u64;
        Ok(Self {
            scenario: scenario.clone(),
            model,
            plant: PlantState {
                body: x0,
                motor_rad_s: PerMotor::splat(0.0),
            },
            imu: ImuModel::new(imu_cfg),
            rng_imu: ChaCha8Rng::seed_from_u64(f.seed ^ IMU_STREAM),
            enc: f.sensors.encoders.clone(),
            estimator,
            controller,
            duties: MotorDuties::zero(),
            motor_cmd: MotorCommand::default(),
            plant_steps: 0,
            control_ticks: 0,
            steps_per_tick: steps_per_tick.max(1),
            pending_imu: None,
            last_imu: ImuSample::default(),
            last_estimate: Estimate {
                state: x0,
                ..Default::default()
            },
            live_push: None,
            live_hold: None,
            armed: true,
            g: scenario.params.g.value,
        })
    }

    /// The scenario being run.
    pub fn scenario(&self) -> &Scenario {
        &self.scenario
    }
    /// The model being integrated.
    pub fn model(&self) -> &Model {
        &self.model
    }
    /// Current simulation time [s] (time of the next control tick).
    pub fn time_s(&self) -> f64 {
        self.control_ticks as f64 / self.scenario.file.rates.control_hz
    }
    /// True state now.
    pub fn true_state(&self) -> RigState {
        self.plant.body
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
                        model: self.model.clone(),
                        imu: self.imu.cfg.clone(),
                        encoders: self.enc.clone(),
                        x0: self.plant.body,
                    };
                    self.estimator = estimation::build(&e, &ctx)?;
                    self.estimator.reset(&self.plant.body);
                }
                self.scenario.file.estimator = *e;
            }
            SimCommand::ResetEstimator => self.estimator.reset(&self.plant.body),
            SimCommand::Push {
                axis,
                torque_nm,
                duration_s,
            } => {
                self.live_push = Some((axis, torque_nm, self.time_s() + duration_s));
            }
            SimCommand::Hold { axis, angle_rad } => self.live_hold = Some((axis, angle_rad)),
            SimCommand::Release => self.live_hold = None,
            SimCommand::SetNoiseScale(k) => {
                if k.is_finite() && k >= 0.0 {
                    self.imu.cfg.noise_scale = k;
                }
            }
            SimCommand::EmergencyStop => {
                self.armed = false;
                self.duties = MotorDuties::zero();
                self.motor_cmd = self.model.propulsion.command(&self.duties);
            }
            SimCommand::Arm => self.armed = true,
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

    fn torques_at(&self, t: f64) -> Torques {
        let mut tq = Torques::default();
        for d in &self.scenario.file.disturbance {
            let (p, y) = d.torque_at(t);
            tq.pitch_nm += p;
            tq.yaw_nm += y;
        }
        if let Some((axis, torque, until)) = self.live_push {
            if t < until {
                match axis {
                    Axis::Pitch => tq.pitch_nm += torque,
                    Axis::Yaw => tq.yaw_nm += torque,
                }
            }
        }
        tq
    }

    fn hold_at(&self, t: f64) -> Option<(Axis, f64)> {
        if let Some(h) = self.live_hold {
            return Some(h);
        }
        self.scenario.file.disturbance.iter().find_map(|d| match d {
            Disturbance::HoldRelease {
                axis,
                angle_deg,
                release_s,
            } if t < *release_s => Some((*axis, deg_to_rad(*angle_deg))),
            _ => None,
        })
    }

    fn apply_hold(&mut self, t: f64) {
        if let Some((axis, angle)) = self.hold_at(t) {
            match axis {
                Axis::Pitch => {
                    self.plant.body.theta_rad = angle;
                    self.plant.body.theta_rate_rad_s = 0.0;
                }
                Axis::Yaw => {
                    self.plant.body.psi_rad = angle;
                    self.plant.body.psi_rate_rad_s = 0.0;
                }
            }
        }
    }

    /// True angular accelerations [θ̈, ψ̈] at the current plant state and time.
    fn true_accel(&self, t: f64) -> [f64; 2] {
        let (ut, up) = self
            .model
            .net_thrusts_n(&self.motor_cmd, &self.plant.motor_rad_s);
        self.model
            .accelerations(&self.plant.body, ut, up, &self.torques_at(t))
    }

    /// Run one control tick: sense, estimate, control, record, then integrate to the next tick.
    pub fn step(&mut self) -> LoopRecord {
        let rates = &self.scenario.file.rates;
        let (fc, fp, fi) = (rates.control_hz, rates.plant_hz, rates.imu_hz);
        let t = self.control_ticks as f64 / fc;
        let dt_c = 1.0 / fc;
        self.apply_hold(t);
        let enc = self.enc.read(&self.plant.body);
        let imu = self.pending_imu.take();
        let truth = self.plant.body;
        let meas = Measurement {
            t_s: t,
            imu,
            encoders: Some(enc),
            truth: Some(truth),
        };
        let estimate = self.estimator.step(dt_c, &meas, &self.duties);
        let reference = self.reference_at(t);
        let ceiling = self.scenario.file.controller.duty_ceiling_pct;
        let cmd = self.controller.update(t, &reference, &estimate, dt_c);
        // Supervisor: clamp again before a motor sees the command; disarmed ⇒ zero.
        self.duties = if self.armed {
            cmd.clamped(ceiling)
        } else {
            MotorDuties::zero()
        };
        self.motor_cmd = self.model.propulsion.command(&self.duties);
        let w = self.plant.motor_rad_s;
        let rec = LoopRecord {
            t_s: t,
            reference,
            truth,
            truth_accel_rad_s2: self.true_accel(t),
            imu: imu.unwrap_or(self.last_imu),
            imu_fresh: imu.is_some(),
            encoders: enc,
            estimate,
            duties: self.duties,
            thrust_n: self.motor_cmd.thrusts_n(&w),
            motor_rpm: w.map(crate::units::rad_s_to_rpm),
            current_a: self.model.propulsion.currents_a(&w),
            armed: self.armed,
        };
        if let Some(s) = imu {
            self.last_imu = s;
        }
        self.last_estimate = estimate;
        // Integrate to the next control tick.
        let dt_p = 1.0 / fp;
        for _ in 0..self.steps_per_tick {
            let tp = self.plant_steps as f64 / fp;
            let tq = self.torques_at(tp);
            self.plant = self.model.rk4_step(&self.plant, &self.motor_cmd, &tq, dt_p);
            self.plant_steps += 1;
            let tn = self.plant_steps as f64 / fp;
            self.apply_hold(tn);
            // IMU sample when the IMU clock crosses an integer between the two plant steps.
            let before = ((self.plant_steps - 1) as f64 * fi / fp).floor();
            let after = (self.plant_steps as f64 * fi / fp).floor();
            if after > before {
                let acc = self.true_accel(tn);
                let s = self.imu.sample(
                    &self.plant.body,
                    acc,
                    &self.plant.motor_rad_s,
                    self.g,
                    &mut self.rng_imu,
                );
                self.pending_imu = Some(s);
            }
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
