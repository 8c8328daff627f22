//! What a running loop derives from its scenario: the model, the initial state and the
//! estimator's context. One function each, used by the simulation, the hardware loop, the
//! replay and the app alike, so the IMU rate (`rates.imu_hz`, its one home) and the model
//! form (`thesis_exact`) cannot differ between them.
//!
//! Must not: run physics or build estimators.

use super::Scenario;
use crate::estimation::{EstimatorContext, FusedNoise};
use crate::model::{Model, RigState};
use crate::units::deg_to_rad;

impl Scenario {
    /// The plant model of this scenario (SPEC §2, or the thesis's exact form).
    pub fn model(&self) -> Model {
        Model::from_params(&self.params, self.file.thesis_exact)
    }

    /// The state the run starts from (`[initial]`, converted to SI).
    pub fn initial_state(&self) -> RigState {
        let i = &self.file.initial;
        RigState {
            theta_rad: deg_to_rad(i.theta_deg),
            theta_rate_rad_s: deg_to_rad(i.theta_rate_dps),
            psi_rad: deg_to_rad(i.psi_deg),
            psi_rate_rad_s: deg_to_rad(i.psi_rate_dps),
        }
    }

    /// The context an estimator of this scenario is built with, starting at `x0`: the model,
    /// the IMU settings with the scenario's IMU rate, and the encoders.
    pub fn estimator_context(&self, x0: RigState) -> EstimatorContext {
        self.estimator_context_with(self.model(), x0)
    }

    /// As [`Scenario::estimator_context`], with a model already built (saves rebuilding it).
    pub fn estimator_context_with(&self, model: Model, x0: RigState) -> EstimatorContext {
        EstimatorContext {
            model,
            imu: self.file.sensors.imu.clone(),
            imu_rate_hz: self.file.rates.imu_hz,
            encoders: self.file.sensors.encoders.clone(),
            x0,
            fused_noise: FusedNoise {
                r_diag_deg2: self.file.sensors.fused_noise_r_diag_deg2,
                seed: self.file.seed,
            },
        }
    }
}
