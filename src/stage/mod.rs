//! The one loop stage: this tick's measurement → estimator → reference → controller, and the
//! record of the tick. The simulation runner ([`crate::sim::Simulation`]) and the hardware
//! loop ([`crate::hardware::HardwareLoop`]) both run exactly this; they differ only in where
//! the measurement comes from and where the duties go.
//!
//! ```text
//! Measurement ─▶ estimator.step ─▶ Estimate ─┐
//! t_ref ─▶ scenario trajectory ─▶ Reference ─┴▶ controller.update ─▶ command (duties)
//! ```
//!
//! A scenario's chirp (`[chirp]`, issue 14 item 2) enters here, so the simulation and the
//! rig run it alike: added to the reference, or to one motor's duty after the controller and
//! clamped again to the duty ceiling; the runner's supervisor (arming, E-stop) gates it as it
//! gates every command. A *live* chirp (the Frequency tab's "Run live", [`LoopStage::
//! set_live_chirp`]) enters the same way but is timed on the loop's own clock (the
//! measurement's `t_s`, the records' time), not on the reference clock: on the rig the
//! reference runs from arming, and whoever measures the sweep reads it against the records. It
//! is not part of the scenario (a transient excitation, like a push) and ends by itself.
//!
//! The stage owns the running scenario: every live setting it accepts is written into it, so
//! what it publishes ([`LoopStage::scenario`]) is what runs. Must not: touch a plant or a
//! port, read clocks, gate duties for safety (the runner's supervisor does), or allocate.

pub mod record;
pub mod valid;

pub use record::LoopRecord;
pub use valid::{axis_name, Valid};

use crate::control::{self, Controller, ControllerKind, ControllerSection};
use crate::estimation::{self, Estimate, Estimator, EstimatorKind, EstimatorSection, Measurement};
use crate::model::{Model, RigState};
use crate::propulsion::{MotorDuties, PerMotor};
use crate::scenario::Scenario;
use crate::sensors::{EncoderReading, ImuSample};
use crate::sim::SimError;
use crate::trajectory::{Axis, Chirp, Injection, Reference, Trajectory};

/// What one pass of the stage produced.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StageOutput {
    /// The estimator's estimate.
    pub estimate: Estimate,
    /// The reference at the tick's reference time.
    pub reference: Reference,
    /// The controller's duties (allocator-clamped; before the runner's safety gate).
    pub command: MotorDuties,
}

/// The plant side of one tick's record: what the sensors read and what the motors do.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PlantReadout {
    /// True state (simulation) or the encoder-derived state (rig).
    pub truth: RigState,
    /// True angular accelerations [rad/s²] (0 on the rig).
    pub truth_accel_rad_s2: [f64; 2],
    /// The latest IMU sample (the last one, or zero, when none arrived this tick).
    pub imu: ImuSample,
    /// Whether `imu` arrived this tick.
    pub imu_fresh: bool,
    /// Encoder counts.
    pub encoders: EncoderReading,
    /// Duties applied from this tick on [%] (after the safety gate).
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

impl PlantReadout {
    /// The motor side as the model's steady state at `duties` (the rig reports no speeds).
    pub fn steady(
        model: &Model,
        duties: &MotorDuties,
    ) -> (PerMotor<f64>, PerMotor<f64>, PerMotor<f64>) {
        let p = &model.propulsion;
        let w = p.steady_speeds_rad_s(duties);
        (
            p.command(duties).thrusts_n(&w),
            w.map(crate::units::rad_s_to_rpm),
            p.currents_a(&w),
        )
    }
}

/// Add a reference chirp's value and rate at `t_s` to its axis of `r` (an output chirp adds
/// nothing here).
fn add_reference_chirp(r: &mut Reference, c: &Chirp, t_s: f64) {
    if c.inject != Injection::Reference {
        return;
    }
    let (v, rate) = c.eval(t_s);
    match c.axis {
        Axis::Pitch => {
            r.theta_rad += v;
            r.theta_rate_rad_s += rate;
        }
        Axis::Yaw => {
            r.psi_rad += v;
            r.psi_rate_rad_s += rate;
        }
    }
}

/// The shared loop stage (see the module doc).
pub struct LoopStage {
    scenario: Scenario,
    model: Model,
    estimator: Box<dyn Estimator>,
    controller: Box<dyn Controller>,
    /// The live chirp, timed on the loop clock (module doc).
    live_chirp: Option<Chirp>,
    /// Bumped on every accepted setting (whoever shows the scenario copies it on a change).
    revision: u64,
}

impl LoopStage {
    /// The stage of a scenario, its estimator started at `x0`.
    pub fn new(scenario: &Scenario, x0: RigState) -> Result<Self, SimError> {
        let model = scenario.model();
        let ctx = scenario.estimator_context_with(model.clone(), x0);
        let mut estimator = estimation::build(&scenario.file.estimator, &ctx)?;
        estimator.reset(&x0);
        let controller = control::build(&scenario.file.controller, &scenario.params)?;
        Ok(Self {
            scenario: scenario.clone(),
            model,
            estimator,
            controller,
            live_chirp: None,
            revision: 0,
        })
    }

    /// The estimator, as it stands (a replay continues from a simulation's pre-roll).
    pub fn into_estimator(self) -> Box<dyn Estimator> {
        self.estimator
    }

    /// The scenario as it runs (every accepted live setting applied).
    pub fn scenario(&self) -> &Scenario {
        &self.scenario
    }
    /// Changes whenever an accepted setting changed the scenario.
    pub fn revision(&self) -> u64 {
        self.revision
    }
    /// The scenario's model.
    pub fn model(&self) -> &Model {
        &self.model
    }
    /// The running controller's kind.
    pub fn controller_kind(&self) -> ControllerKind {
        self.controller.kind()
    }
    /// The running estimator's kind.
    pub fn estimator_kind(&self) -> EstimatorKind {
        self.estimator.kind()
    }

    /// The reference of both axes at reference time `t_s`: the trajectories, plus the
    /// scenario's chirp when it is injected at the reference (value and rate).
    pub fn reference_at(&self, t_s: f64) -> Reference {
        let mut r = self.trajectory_at(t_s);
        if let Some(c) = &self.scenario.file.chirp {
            add_reference_chirp(&mut r, c, t_s);
        }
        r
    }

    /// The live chirp, while it has not ended (timed on the loop clock).
    pub fn live_chirp(&self) -> Option<&Chirp> {
        self.live_chirp.as_ref()
    }

    /// Start (Some) or abort (None) a live chirp, timed on the loop clock: its `start_s` is a
    /// measurement time `t_s`. The runner decides whether it may run (armed); the duty
    /// ceiling bounds it as it bounds every command.
    pub fn set_live_chirp(&mut self, c: Option<Valid<Chirp>>) {
        self.live_chirp = c.map(Valid::into_inner);
    }

    /// The trajectories alone at `t_s` (no chirp).
    fn trajectory_at(&self, t_s: f64) -> Reference {
        let tr = &self.scenario.file.trajectory;
        let (theta_rad, theta_rate_rad_s) = tr.pitch.eval(t_s);
        let (psi_rad, psi_rate_rad_s) = tr.yaw.eval(t_s);
        Reference {
            theta_rad,
            theta_rate_rad_s,
            psi_rad,
            psi_rate_rad_s,
        }
    }

    /// The controller's duties with the scenario's output chirp added to its motor at `t_s`,
    /// clamped again to [0, ceiling] (the allocator's clamp, SPEC §6), so the chirp never
    /// lifts a duty past the ceiling. Zero-throttle output (a controller fault) stays zero.
    fn with_output_chirp(&self, command: MotorDuties, c: &Chirp, t_s: f64) -> MotorDuties {
        if c.inject != Injection::Output || !c.active(t_s) || command == MotorDuties::zero() {
            return command;
        }
        let mut d = command.to_array();
        d[c.motor().index()] += c.eval(t_s).0;
        control::allocator::finish(
            MotorDuties::from_array(d),
            self.scenario.file.controller.duty_ceiling_pct,
        )
    }

    /// One pass: estimate from `meas` (with the duties applied since the last tick), look up
    /// the reference at `t_ref_s`, and compute the controller's command, all over `dt_s`.
    /// `truth` (the simulation's true state) reaches only the `truth` oracle: a filter never
    /// sees it, whatever the runner has.
    pub fn step(
        &mut self,
        meas: &Measurement,
        truth: Option<RigState>,
        applied: &MotorDuties,
        t_ref_s: f64,
        dt_s: f64,
    ) -> StageOutput {
        let reference = self.reference_at(t_ref_s);
        self.step_with(meas, truth, applied, t_ref_s, reference, dt_s)
    }

    /// [`Self::step`] toward the t = 0 reference at rest (its rates zero): the pre-roll of a
    /// simulation (`[initial] settle_s`, SPEC §11).
    pub fn step_at_rest(
        &mut self,
        meas: &Measurement,
        truth: Option<RigState>,
        applied: &MotorDuties,
        dt_s: f64,
    ) -> StageOutput {
        let reference = Reference {
            theta_rate_rad_s: 0.0,
            psi_rate_rad_s: 0.0,
            ..self.trajectory_at(0.0)
        };
        let seen = meas.seen_by(self.estimator.kind(), truth);
        let estimate = self.estimator.step(dt_s, &seen, applied);
        // No chirp during the pre-roll: it settles on the trajectory alone.
        let command = self.controller.update(0.0, &reference, &estimate, dt_s);
        StageOutput {
            estimate,
            reference,
            command,
        }
    }

    fn step_with(
        &mut self,
        meas: &Measurement,
        truth: Option<RigState>,
        applied: &MotorDuties,
        t_ref_s: f64,
        reference: Reference,
        dt_s: f64,
    ) -> StageOutput {
        let mut reference = reference;
        // The live chirp on the loop clock; gone once it has ended (module doc).
        if self
            .live_chirp
            .as_ref()
            .is_some_and(|c| meas.t_s >= c.end_s())
        {
            self.live_chirp = None;
        }
        if let Some(c) = &self.live_chirp {
            add_reference_chirp(&mut reference, c, meas.t_s);
        }
        let seen = meas.seen_by(self.estimator.kind(), truth);
        let estimate = self.estimator.step(dt_s, &seen, applied);
        let mut command = self.controller.update(t_ref_s, &reference, &estimate, dt_s);
        if let Some(c) = &self.scenario.file.chirp {
            command = self.with_output_chirp(command, c, t_ref_s);
        }
        if let Some(c) = &self.live_chirp {
            command = self.with_output_chirp(command, c, meas.t_s);
        }
        StageOutput {
            estimate,
            reference,
            command,
        }
    }

    /// The record of a tick at `t_s`: the stage's output beside the plant's readout.
    pub fn record(t_s: f64, out: &StageOutput, plant: &PlantReadout) -> LoopRecord {
        LoopRecord {
            t_s,
            reference: out.reference,
            truth: plant.truth,
            truth_accel_rad_s2: plant.truth_accel_rad_s2,
            imu: plant.imu,
            imu_fresh: plant.imu_fresh,
            encoders: plant.encoders,
            estimate: out.estimate,
            duties: plant.duties,
            thrust_n: plant.thrust_n,
            motor_rpm: plant.motor_rpm,
            current_a: plant.current_a,
            armed: plant.armed,
        }
    }

    /// Restart the estimator from `x`.
    pub fn reset_estimator(&mut self, x: &RigState) {
        self.estimator.reset(x);
    }
    /// Clear the controller's memory (integrators, last error).
    pub fn reset_controller(&mut self) {
        self.controller.reset();
    }

    /// New controller settings: the same kind keeps its memory, another kind is built anew.
    /// On error nothing changed.
    pub fn set_controller(&mut self, c: Valid<ControllerSection>) -> Result<(), SimError> {
        let c = c.into_inner();
        if c.kind == self.controller.kind() {
            self.controller.set_config(&c)?;
        } else {
            self.controller = control::build(&c, &self.scenario.params)?;
        }
        self.scenario.file.controller = c;
        self.revision += 1;
        Ok(())
    }

    /// New estimator settings: the same kind keeps its filter state, another kind is built
    /// anew with the scenario's context (its IMU rate) and started at `x_now`. On error
    /// nothing changed.
    pub fn set_estimator(
        &mut self,
        e: Valid<EstimatorSection>,
        x_now: &RigState,
    ) -> Result<(), SimError> {
        let e = e.into_inner();
        if e.kind == self.estimator.kind() {
            self.estimator.set_config(&e)?;
        } else {
            let ctx = self
                .scenario
                .estimator_context_with(self.model.clone(), *x_now);
            let mut est = estimation::build(&e, &ctx)?;
            est.reset(x_now);
            self.estimator = est;
        }
        self.scenario.file.estimator = e;
        self.revision += 1;
        Ok(())
    }

    /// Replace one axis's reference trajectory.
    pub fn set_trajectory(&mut self, axis: Axis, t: Valid<Trajectory>) {
        let slot = match axis {
            Axis::Pitch => &mut self.scenario.file.trajectory.pitch,
            Axis::Yaw => &mut self.scenario.file.trajectory.yaw,
        };
        *slot = t.into_inner();
        self.revision += 1;
    }

    /// Replace the rig calibration (the hardware loop corrects its IMU samples with it).
    pub fn set_calibration(&mut self, c: Valid<crate::sensors::RigCalibration>) {
        self.scenario.file.calibration = c.into_inner();
        self.revision += 1;
    }

    /// Keep the IMU noise scale the plant runs with in the published scenario.
    pub fn note_noise_scale(&mut self, k: f64) {
        self.scenario.file.sensors.imu.noise_scale = k;
        self.revision += 1;
    }
}
