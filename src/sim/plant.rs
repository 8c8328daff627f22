//! The simulated plant with its sensors: rigid body + motors (RK4 at the plant rate), IMU at
//! its own rate, encoders, disturbances. The closed-loop runner and the rig emulator both
//! drive it, so the same physics sits behind the simulation and behind the serial port.
//!
//! Must not: estimate, control, or read wall-clock time.

use crate::model::dynamics::Torques;
use crate::model::{Model, PlantState, RigState};
use crate::propulsion::{MotorCommand, MotorDuties, PerMotor};
use crate::scenario::Scenario;
use crate::sensors::{EncoderConfig, EncoderReading, ImuModel, ImuSample};
use crate::trajectory::{Axis, Disturbance};
use crate::units::deg_to_rad;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// Seed of the IMU noise stream (separate streams keep one source's draws from shifting
/// another's when a feature is added).
const IMU_STREAM: u64 = 0x494d_5530;

/// Plant + sensors (see module doc).
#[derive(Debug, Clone)]
pub struct PlantSim {
    model: Model,
    state: PlantState,
    motor_cmd: MotorCommand,
    duties: MotorDuties,
    imu: ImuModel,
    rng_imu: ChaCha8Rng,
    enc: EncoderConfig,
    plant_hz: f64,
    imu_hz: f64,
    steps: u64,
    pending_imu: Option<ImuSample>,
    disturbances: Vec<Disturbance>,
    live_push: Option<(Axis, f64, f64)>,
    live_hold: Option<(Axis, f64)>,
    pre_roll: Option<PreRoll>,
    g: f64,
}

/// The plant during a pre-roll (`[initial] settle_s`): the scenario's disturbances are off.
#[derive(Debug, Clone, Copy, PartialEq)]
enum PreRoll {
    /// Both axes held at these angles (rates zero).
    Held(RigState),
    /// Free under the controller.
    Free,
}

impl PlantSim {
    /// The plant of a scenario, at its initial state with motors stopped.
    pub fn new(scenario: &Scenario) -> Self {
        let f = &scenario.file;
        let model = Model::from_params(&scenario.params, f.thesis_exact);
        let x0 = RigState {
            theta_rad: deg_to_rad(f.initial.theta_deg),
            theta_rate_rad_s: deg_to_rad(f.initial.theta_rate_dps),
            psi_rad: deg_to_rad(f.initial.psi_deg),
            psi_rate_rad_s: deg_to_rad(f.initial.psi_rate_dps),
        };
        Self {
            model,
            state: PlantState {
                body: x0,
                motor_rad_s: PerMotor::splat(0.0),
            },
            motor_cmd: MotorCommand::default(),
            duties: MotorDuties::zero(),
            imu: ImuModel::new(f.sensors.imu.clone(), f.rates.imu_hz),
            rng_imu: ChaCha8Rng::seed_from_u64(f.seed ^ IMU_STREAM),
            enc: f.sensors.encoders.clone(),
            plant_hz: f.rates.plant_hz,
            imu_hz: f.rates.imu_hz,
            steps: 0,
            pending_imu: None,
            disturbances: f.disturbance.clone(),
            live_push: None,
            live_hold: None,
            pre_roll: None,
            g: scenario.params.g.value,
        }
    }

    /// Put the plant in `state` (body and motor speeds) at its clock's start, motors still
    /// commanded as before: where a replay of recorded duties begins (dynamic identification).
    pub fn start_from(&mut self, state: PlantState) {
        self.state = state;
        self.steps = 0;
    }

    /// The model integrated.
    pub fn model(&self) -> &Model {
        &self.model
    }
    /// Plant time [s] (plant steps / plant rate).
    pub fn time_s(&self) -> f64 {
        self.steps as f64 / self.plant_hz
    }
    /// Plant rate [Hz].
    pub fn plant_hz(&self) -> f64 {
        self.plant_hz
    }
    /// True rigid-body state.
    pub fn state(&self) -> RigState {
        self.state.body
    }
    /// Motor speeds [rad/s].
    pub fn motor_rad_s(&self) -> PerMotor<f64> {
        self.state.motor_rad_s
    }
    /// The duties the motors are driven with [%].
    pub fn duties(&self) -> MotorDuties {
        self.duties
    }
    /// Thrusts now [N].
    pub fn thrusts_n(&self) -> PerMotor<f64> {
        self.motor_cmd.thrusts_n(&self.state.motor_rad_s)
    }
    /// Currents now [A].
    pub fn currents_a(&self) -> PerMotor<f64> {
        self.model.propulsion.currents_a(&self.state.motor_rad_s)
    }
    /// The encoder configuration.
    pub fn encoder_config(&self) -> &EncoderConfig {
        &self.enc
    }
    /// The IMU configuration.
    pub fn imu_config(&self) -> &crate::sensors::ImuConfig {
        &self.imu.cfg
    }
    /// Encoder counts now.
    pub fn encoders(&self) -> EncoderReading {
        self.enc.read(&self.state.body)
    }
    /// The IMU sample taken since the last call, if any.
    pub fn take_imu(&mut self) -> Option<ImuSample> {
        self.pending_imu.take()
    }
    /// Command the motors (the ESC targets change at once; speeds follow with the lag).
    pub fn set_duties(&mut self, duties: &MotorDuties) {
        self.duties = *duties;
        self.motor_cmd = self.model.propulsion.command(duties);
    }
    /// Scale all IMU noise sources (non-finite or negative values are ignored).
    pub fn set_noise_scale(&mut self, k: f64) {
        if k.is_finite() && k >= 0.0 {
            self.imu.cfg.noise_scale = k;
        }
    }
    /// Push: `torque_nm` on `axis` from now for `duration_s`.
    pub fn push(&mut self, axis: Axis, torque_nm: f64, duration_s: f64) {
        if torque_nm.is_finite() && duration_s.is_finite() && duration_s > 0.0 {
            self.live_push = Some((axis, torque_nm, self.time_s() + duration_s));
        }
    }
    /// Hold an axis at an angle (rate 0) until [`PlantSim::release`].
    pub fn hold(&mut self, axis: Axis, angle_rad: f64) {
        if angle_rad.is_finite() {
            self.live_hold = Some((axis, angle_rad));
        }
    }
    /// Release a live hold.
    pub fn release(&mut self) {
        self.live_hold = None;
    }

    fn torques_at(&self, t: f64) -> Torques {
        let mut tq = Torques::default();
        if self.pre_roll.is_some() {
            return tq;
        }
        for d in &self.disturbances {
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
        if self.pre_roll.is_some() {
            return None;
        }
        if let Some(h) = self.live_hold {
            return Some(h);
        }
        self.disturbances.iter().find_map(|d| match d {
            Disturbance::HoldRelease {
                axis,
                angle_deg,
                release_s,
            } if t < *release_s => Some((*axis, deg_to_rad(*angle_deg))),
            _ => None,
        })
    }

    /// Start a pre-roll: hold both axes where they are, disturbances off.
    pub fn begin_pre_roll(&mut self) {
        self.pre_roll = Some(PreRoll::Held(self.state.body));
    }

    /// Let the beam go during the pre-roll (disturbances still off).
    pub fn release_pre_roll(&mut self) {
        self.pre_roll = Some(PreRoll::Free);
    }

    /// End the pre-roll: the plant's clock (and with it the IMU's and the disturbances')
    /// starts again at 0 from the state reached.
    pub fn end_pre_roll(&mut self) {
        self.pre_roll = None;
        self.steps = 0;
    }

    /// Apply a hold in force at the current time (the hand on the beam).
    pub fn apply_hold(&mut self) {
        if let Some(PreRoll::Held(x)) = self.pre_roll {
            self.state.body = RigState {
                theta_rate_rad_s: 0.0,
                psi_rate_rad_s: 0.0,
                ..x
            };
            return;
        }
        if let Some((axis, angle)) = self.hold_at(self.time_s()) {
            let b = &mut self.state.body;
            match axis {
                Axis::Pitch => {
                    b.theta_rad = angle;
                    b.theta_rate_rad_s = 0.0;
                }
                Axis::Yaw => {
                    b.psi_rad = angle;
                    b.psi_rate_rad_s = 0.0;
                }
            }
        }
    }

    /// True angular accelerations [θ̈, ψ̈] now. A held axis does not accelerate: the hand
    /// supplies whatever torque holds it (so the IMU's accelerometer sees no tangential
    /// acceleration there either).
    pub fn accel_rad_s2(&self) -> [f64; 2] {
        let (ut, up) = self
            .model
            .net_thrusts_n(&self.motor_cmd, &self.state.motor_rad_s);
        let mut a =
            self.model
                .accelerations(&self.state.body, ut, up, &self.torques_at(self.time_s()));
        if matches!(self.pre_roll, Some(PreRoll::Held(_))) {
            return [0.0; 2];
        }
        match self.hold_at(self.time_s()) {
            Some((Axis::Pitch, _)) => a[0] = 0.0,
            Some((Axis::Yaw, _)) => a[1] = 0.0,
            None => {}
        }
        a
    }

    /// One RK4 plant step; then holds, and an IMU sample if the IMU clock ticked.
    pub fn step(&mut self) {
        let tq = self.torques_at(self.time_s());
        self.state = self
            .model
            .rk4_step(&self.state, &self.motor_cmd, &tq, 1.0 / self.plant_hz);
        self.steps += 1;
        self.apply_hold();
        // IMU sample when its clock crosses an integer between the two plant steps. The
        // clock is ≥ 0, so truncation is its floor (`floor` is a libm call on the baseline
        // x86-64 target, a conversion is one instruction).
        let before = ((self.steps - 1) as f64 * self.imu_hz / self.plant_hz) as u64;
        let after = (self.steps as f64 * self.imu_hz / self.plant_hz) as u64;
        if after > before {
            let acc = self.accel_rad_s2();
            let s = self.imu.sample(
                &self.state.body,
                acc,
                &self.state.motor_rad_s,
                self.g,
                &mut self.rng_imu,
            );
            self.pending_imu = Some(s);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The IMU samples at its own rate on the plant clock: exactly ⌊t f_imu⌋ samples by t,
    /// whether or not the plant rate is a multiple of it.
    #[test]
    fn the_imu_samples_at_its_rate_on_the_plant_clock() {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("assets/scenarios/step_cfsf.toml");
        for (plant_hz, imu_hz) in [(1000.0, 110.0), (1000.0, 333.0), (700.0, 100.0)] {
            let mut sc = Scenario::load(&path).expect("step_cfsf.toml loads");
            sc.file.rates.plant_hz = plant_hz;
            sc.file.rates.imu_hz = imu_hz;
            let mut p = PlantSim::new(&sc);
            let steps = 3 * plant_hz as u64;
            let mut samples = 0u64;
            let mut first = None;
            for k in 1..=steps {
                p.step();
                if p.take_imu().is_some() {
                    samples += 1;
                    first.get_or_insert(k);
                }
            }
            assert_eq!(
                samples,
                3 * imu_hz as u64,
                "{plant_hz} Hz plant, {imu_hz} Hz IMU"
            );
            // The first sample falls on the first plant step at or past 1/f_imu.
            let want = (plant_hz / imu_hz).ceil() as u64;
            assert_eq!(first, Some(want), "{plant_hz} Hz plant, {imu_hz} Hz IMU");
        }
    }
}
