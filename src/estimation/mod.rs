//! State estimation behind the [`Estimator`] trait (SPEC §5). The runner (simulation or
//! hardware loop) calls `step` once per control tick with what the sensors delivered.
//!
//! Must not: see the true state (except the `truth` oracle, which exists only in simulation),
//! control code, or allocate inside a step.

pub mod accel_iir;
pub mod attitude;
pub mod calibration;
pub mod complementary;
pub mod consistency;
pub mod covariance;
pub mod disturbance;
pub mod ekf;
pub mod fusion;
pub mod kalman;
pub mod kf;
pub mod process;
pub mod state;
pub mod truth;
pub mod ukf;

use crate::error::SettingError;
use crate::model::{Model, RigState};
use crate::propulsion::MotorDuties;
use crate::sensors::{EncoderConfig, EncoderReading, ImuConfig, ImuSample};
use serde::{Deserialize, Serialize};

pub use accel_iir::{snr_db, AccelFilter, AccelFilterConfig, AccelSource};
pub use complementary::ComplementaryEstimator;
pub use covariance::{KalmanConfig, UpdateReport};
pub use fusion::{FusedMeasurement, FusionConfig, FusionMethod, ImuFusion};
pub use kalman::KalmanEstimator;
pub use truth::{TruthConfig, TruthEstimator};

/// What the sensors delivered this control tick.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Measurement {
    /// Time of this tick [s].
    pub t_s: f64,
    /// A new IMU sample, if one arrived since the last tick.
    pub imu: Option<ImuSample>,
    /// Encoder counts (always present on the rig and in simulation).
    pub encoders: Option<EncoderReading>,
    /// The true state: the loop stage ([`crate::stage::LoopStage::step`]) fills it for the
    /// `truth` oracle only (a filter always gets `None`), and only in simulation.
    pub truth: Option<RigState>,
}

impl Measurement {
    /// This measurement as an estimator of `kind` may see it: the true state `truth` only for
    /// the `truth` oracle, never for a filter (the one rule; the loop stage and the log replay
    /// both go through it).
    #[must_use]
    pub fn seen_by(mut self, kind: EstimatorKind, truth: Option<RigState>) -> Self {
        self.truth = if kind == EstimatorKind::Truth {
            truth
        } else {
            None
        };
        self
    }
}

/// An estimate of the rig state.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Estimate {
    /// x̂ = [θ, θ̇, ψ, ψ̇] (SI).
    pub state: RigState,
    /// Standard deviation of each state component (SI; 0 when the estimator has none).
    pub std_dev: [f64; 4],
    /// Angular acceleration estimate [θ̈, ψ̈] [rad/s²].
    pub accel_rad_s2: [f64; 2],
    /// The fused IMU measurement z = [θ, θ̇, ψ, ψ̇] of this tick, when a fresh sample passed the
    /// IMU pipeline (SI); an update the filter then refused shows in `rejected_count`.
    pub fused_measurement: Option<[f64; 4]>,
    /// Measurements refused so far (non-finite or out of range).
    pub rejected_count: u64,
    /// This tick's measurement update, when one was attempted (Kalman filters): innovation
    /// y = z − H x̂⁻, the diagonal of its covariance S, the largest normalised innovation
    /// (what the gate compares), whether the update was applied, and the NIS yᵀ S⁻¹ y and
    /// √det S from the full S (`consistency.rs`).
    pub update: Option<UpdateReport>,
}

/// Errors from estimator configuration.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum EstimationError {
    /// A setting is invalid (its field relative to the `[estimator]` table).
    #[error(transparent)]
    InvalidSetting(#[from] SettingError),
    /// The configuration is for another estimator kind.
    #[error("configuration is for `{got}`, estimator is `{expected}`")]
    WrongKind {
        /// This estimator.
        expected: &'static str,
        /// The configuration's kind.
        got: &'static str,
    },
}

/// A state estimator (SPEC §5).
pub trait Estimator: Send {
    /// Which estimator this is (its scenario name is `kind().as_str()`).
    fn kind(&self) -> EstimatorKind;
    /// Advance by `dt_s` with this tick's measurement and the duties last applied.
    fn step(&mut self, dt_s: f64, meas: &Measurement, duties: &MotorDuties) -> Estimate;
    /// Restart from a known state (clears covariance, integrators and counters).
    fn reset(&mut self, x0: &RigState);
    /// Change settings (e.g. Q and R) without resetting the filter state.
    fn set_config(&mut self, cfg: &EstimatorSection) -> Result<(), EstimationError>;
}

/// Which estimator a scenario runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum EstimatorKind {
    /// The true state (simulation only), optionally through the encoders.
    #[default]
    Truth,
    /// Complementary filter on the IMU pipeline.
    Complementary,
    /// Linear Kalman filter, Jacobian at the equilibrium (thesis).
    Kf,
    /// Extended Kalman filter, Jacobian at the current estimate.
    Ekf,
    /// Unscented Kalman filter.
    Ukf,
}

impl EstimatorKind {
    /// Scenario name of the kind.
    pub fn as_str(&self) -> &'static str {
        match self {
            Self::Truth => "truth",
            Self::Complementary => "complementary",
            Self::Kf => "kf",
            Self::Ekf => "ekf",
            Self::Ukf => "ukf",
        }
    }
}

/// The `[estimator]` table of a scenario: the kind and the settings of every estimator.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct EstimatorSection {
    /// Which estimator runs.
    pub kind: EstimatorKind,
    /// `truth` settings.
    pub truth: TruthConfig,
    /// IMU pipeline settings (every IMU-based estimator).
    pub fusion: FusionConfig,
    /// Angular-acceleration filter settings (every IMU-based estimator).
    pub accel: AccelFilterConfig,
    /// `kf` settings (Q, R in degree units; linearisation point).
    pub kf: KalmanConfig,
    /// `ekf` settings (Q, R in degree units).
    pub ekf: KalmanConfig,
    /// `ukf` settings (Q, R in degree units).
    pub ukf: KalmanConfig,
}

impl EstimatorSection {
    /// Validate every setting; the error's field is relative to this value.
    pub fn validate(&self) -> Result<(), SettingError> {
        let pre = |p: &str, r: Result<(), SettingError>| r.map_err(|e| e.within(p));
        pre("fusion", self.fusion.validate())?;
        pre("accel", self.accel.validate())?;
        pre("kf", self.kf.validate())?;
        pre("ekf", self.ekf.validate())?;
        pre("ukf", self.ukf.validate())?;
        Ok(())
    }

    /// The Q/R settings of the selected kind (`None` for `truth` and `complementary`).
    pub fn kalman(&self) -> Option<&KalmanConfig> {
        match self.kind {
            EstimatorKind::Kf => Some(&self.kf),
            EstimatorKind::Ekf => Some(&self.ekf),
            EstimatorKind::Ukf => Some(&self.ukf),
            EstimatorKind::Truth | EstimatorKind::Complementary => None,
        }
    }

    /// The Q/R settings of the selected kind, to change (`None` for `truth` and
    /// `complementary`).
    pub fn kalman_mut(&mut self) -> Option<&mut KalmanConfig> {
        match self.kind {
            EstimatorKind::Kf => Some(&mut self.kf),
            EstimatorKind::Ekf => Some(&mut self.ekf),
            EstimatorKind::Ukf => Some(&mut self.ukf),
            EstimatorKind::Truth | EstimatorKind::Complementary => None,
        }
    }
}

impl std::str::FromStr for EstimatorKind {
    type Err = String;
    /// Parse a scenario name (`truth`, `complementary`, `kf`, `ekf`, `ukf`).
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        [
            Self::Truth,
            Self::Complementary,
            Self::Kf,
            Self::Ekf,
            Self::Ukf,
        ]
        .into_iter()
        .find(|k| k.as_str() == s)
        .ok_or_else(|| format!("unknown estimator `{s}` (truth, complementary, kf, ekf, ukf)"))
    }
}

/// What an estimator needs to know about the rig to be built.
#[derive(Debug, Clone)]
pub struct EstimatorContext {
    /// The model (for model-based filters).
    pub model: Model,
    /// IMU settings (calibration the pipeline inverts).
    pub imu: ImuConfig,
    /// IMU sample rate [Hz]: the scenario's `rates.imu_hz` (Q scaling and fusion rate).
    pub imu_rate_hz: f64,
    /// Encoder resolution.
    pub encoders: EncoderConfig,
    /// Initial state.
    pub x0: RigState,
    /// Noise added to the fused measurement before the model filters' update (Table 5.2).
    pub fused_noise: FusedNoise,
}

/// White noise on the fused measurement z at a model filter's input (SPEC §11, Table 5.2: R
/// as the variance of the measurement the EKF sees, thesis eq. 3.83's units).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct FusedNoise {
    /// Variances [deg², (deg/s)², deg², (deg/s)²]; all zero: no noise.
    pub r_diag_deg2: [f64; 4],
    /// Seed of the noise stream (the scenario's seed: same scenario, same noise).
    pub seed: u64,
}

impl FusedNoise {
    /// Whether any variance is set.
    pub fn is_active(&self) -> bool {
        self.r_diag_deg2.iter().any(|v| *v > 0.0)
    }
}

/// Build the configured estimator.
pub fn build(
    cfg: &EstimatorSection,
    ctx: &EstimatorContext,
) -> Result<Box<dyn Estimator>, EstimationError> {
    match cfg.kind {
        EstimatorKind::Truth => Ok(Box::new(TruthEstimator::new(
            cfg.truth.clone(),
            ctx.encoders.clone(),
        ))),
        EstimatorKind::Complementary => Ok(Box::new(ComplementaryEstimator::new(cfg, ctx)?)),
        EstimatorKind::Kf | EstimatorKind::Ekf | EstimatorKind::Ukf => {
            Ok(Box::new(KalmanEstimator::new(cfg, ctx)?))
        }
    }
}
