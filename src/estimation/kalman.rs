//! The model-based estimators `kf`, `ekf` and `ukf`: one loop, three predict steps. Every
//! control tick: predict with the duties last applied (Q scaled to the tick length); when a
//! fresh IMU sample is present, run the IMU pipeline (`fusion.rs`) and update with
//! z = [θ, θ̇, ψ, ψ̇], H = I (SPEC §5.6); then differentiate and low-pass the rate estimate
//! (`accel_iir.rs`). A refused measurement (non-finite, out of range, gated, or one that would
//! make P indefinite) leaves x̂ and P untouched and is counted.
//!
//! Must not: use the encoders or the true state, or allocate inside `step`.

use super::accel_iir::{AccelFilter, AccelSource};
use super::covariance::{joseph_update_identity, CovarianceFault, KalmanConfig, UpdateReport};
use super::disturbance::{self, Augmented, AugmentedMatrix, AugmentedUkfWeights};
use super::ekf::ekf_predict;
use super::fusion::{FusedMeasurement, ImuFusion};
use super::kf::{kf_predict, Linearization};
use super::process::{ProcessModel, ThrustInput};
use super::state::{state_from_vector, StateAndCovariance, StateMatrix, StateVector};
use super::ukf::{ukf_predict, UkfWeights};
use super::FusedNoise;
use super::{
    Estimate, EstimationError, Estimator, EstimatorContext, EstimatorKind, EstimatorSection,
    Measurement,
};
use crate::model::RigState;
use crate::propulsion::MotorDuties;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;

/// Largest |angle| a fused measurement may report [rad] (beyond the ±85° stop by a margin).
const MAX_ANGLE_RAD: f64 = 1.6;
/// Largest |yaw| [rad]: yaw is continuous (the simulator lets the rig spin; the real cable
/// allows about ±180°), so this is only a sanity bound (≈ 1600 turns).
const MAX_YAW_RAD: f64 = 1e4;
/// Largest |rate| [rad/s] (the gyro range, ±2000 °/s).
const MAX_RATE_RAD_S: f64 = 2000.0 * std::f64::consts::PI / 180.0;
/// Longest prediction step accepted [s] (a longer gap is a fault, not a step).
const MAX_DT_S: f64 = 1.0;

/// Which predict step the filter uses.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum KalmanVariant {
    /// Linear KF, Jacobian at the equilibrium.
    Linear(Linearization),
    /// EKF, Jacobian at the current estimate.
    Extended,
    /// UKF with these weights.
    Unscented(UkfWeights),
}

/// What the last step did (the fusion report of STYLE's estimator rule).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct StepReport {
    /// The fused measurement, when a fresh IMU sample was fused.
    pub fused: Option<FusedMeasurement>,
    /// The update report, when an update was attempted.
    pub update: Option<UpdateReport>,
    /// Whether a measurement was refused this step.
    pub refused: bool,
    /// Whether the prediction was skipped (bad dt, or a non-finite or indefinite result).
    pub predict_skipped: bool,
}

/// A model-based estimator (see module doc).
#[derive(Debug, Clone)]
pub struct KalmanEstimator {
    kind: EstimatorKind,
    variant: KalmanVariant,
    process: ProcessModel,
    fusion: ImuFusion,
    accel: AccelFilter,
    cfg: KalmanConfig,
    q_per_imu: StateMatrix,
    r: StateVector,
    imu_rate_hz: f64,
    sc: StateAndCovariance,
    rejected: u64,
    report: StepReport,
    /// Table 5.2's noise on the fused measurement (`FusedNoise`), with its stream.
    noise: FusedNoise,
    noise_rng: ChaCha8Rng,
    /// Last fused rates [θ̇, ψ̇] [rad/s] (the accelerometer source `measured_rate`).
    measured_rate: [f64; 2],
    /// The 6-state estimate when the disturbance states are on (`sc` is then its marginal).
    aug: Option<Augmented>,
    /// Q of the 6-state filter per IMU period (SI).
    q6_per_imu: AugmentedMatrix,
    /// Sigma-point weights of the 6-state UKF.
    w6: AugmentedUkfWeights,
}

/// Q of the 6-state filter: the rig states' Q and the disturbances' on the diagonal (SI).
fn augmented_q(kc: &KalmanConfig) -> AugmentedMatrix {
    let q4 = kc.q_si();
    let qd = kc.disturbance_q_si();
    let mut q = AugmentedMatrix::zeros();
    q.fixed_view_mut::<4, 4>(0, 0).copy_from(&q4);
    q[(disturbance::D_THETA, disturbance::D_THETA)] = qd[0];
    q[(disturbance::D_PSI, disturbance::D_PSI)] = qd[1];
    q
}

/// Stream tag of the fused-measurement noise (apart from the plant's streams).
const FUSED_NOISE_STREAM: u64 = 0x5eed_f05e_d000_0052;

fn invalid(field: &str, reason: &str) -> EstimationError {
    EstimationError::InvalidSetting(crate::error::SettingError::new(field, reason))
}

impl KalmanEstimator {
    /// Build the `kf`, `ekf` or `ukf` estimator from the scenario section and the rig context.
    pub fn new(cfg: &EstimatorSection, ctx: &EstimatorContext) -> Result<Self, EstimationError> {
        cfg.validate()?;
        let kc = Self::config_of(cfg)
            .ok_or_else(|| invalid("kind", "not a Kalman filter"))?
            .clone();
        let process = ProcessModel::with_thrust_input(
            ctx.model.clone(),
            if kc.motor_lag {
                ThrustInput::MotorLag
            } else {
                ThrustInput::SteadyState
            },
        );
        let variant = match cfg.kind {
            EstimatorKind::Kf => KalmanVariant::Linear(Linearization::at_theta(
                &process,
                kc.equilibrium_theta_deg.to_radians(),
            )),
            EstimatorKind::Ukf => KalmanVariant::Unscented(UkfWeights::default()),
            _ => KalmanVariant::Extended,
        };
        let fusion = ImuFusion::new(
            cfg.fusion.clone(),
            cfg.fusion.method,
            &ctx.imu.calibration,
            ctx.imu_rate_hz,
            &ctx.x0,
        )
        .ok_or_else(|| {
            invalid(
                "sensors.imu.calibration",
                "singular calibration or invalid IMU rate",
            )
        })?;
        let mut e = Self {
            kind: cfg.kind,
            variant,
            process,
            fusion,
            accel: AccelFilter::new(&cfg.accel, [0.0; 2]),
            q_per_imu: kc.q_si(),
            q6_per_imu: augmented_q(&kc),
            w6: AugmentedUkfWeights::default(),
            aug: None,
            r: kc.r_si().diagonal(),
            imu_rate_hz: ctx.imu_rate_hz,
            cfg: kc,
            sc: StateAndCovariance::new(&ctx.x0, [0.0; 4]),
            rejected: 0,
            report: StepReport::default(),
            noise: ctx.fused_noise,
            noise_rng: ChaCha8Rng::seed_from_u64(ctx.fused_noise.seed ^ FUSED_NOISE_STREAM),
            measured_rate: [0.0; 2],
        };
        e.reset(&ctx.x0);
        Ok(e)
    }

    fn config_of(cfg: &EstimatorSection) -> Option<&KalmanConfig> {
        match cfg.kind {
            EstimatorKind::Kf => Some(&cfg.kf),
            EstimatorKind::Ekf => Some(&cfg.ekf),
            EstimatorKind::Ukf => Some(&cfg.ukf),
            _ => None,
        }
    }

    /// x̂ and P now.
    pub fn state_and_covariance(&self) -> StateAndCovariance {
        self.sc
    }

    /// Continue from a given x̂ and P (replay, tests). Refused unless P is positive definite.
    pub fn set_state_and_covariance(
        &mut self,
        sc: StateAndCovariance,
    ) -> Result<(), EstimationError> {
        if !sc.is_finite() || !super::covariance::is_positive_definite(&sc.p) {
            return Err(invalid(
                "state_and_covariance",
                "x̂ must be finite and P symmetric positive definite",
            ));
        }
        self.sc = sc;
        if let Some(a) = &self.aug {
            // The disturbance estimate carries over, uncorrelated with the new state.
            let d = disturbance::disturbance(a);
            let d_var = [
                a.p[(disturbance::D_THETA, disturbance::D_THETA)],
                a.p[(disturbance::D_PSI, disturbance::D_PSI)],
            ];
            self.aug = Some(disturbance::augment(&sc, d, d_var));
        }
        Ok(())
    }

    /// The disturbance estimate [d_θ, d_ψ] [rad/s²] when the disturbance states are on.
    pub fn disturbance_rad_s2(&self) -> Option<[f64; 2]> {
        self.aug.as_ref().map(disturbance::disturbance)
    }

    /// What the last step did.
    pub fn last_report(&self) -> &StepReport {
        &self.report
    }

    /// The predict step in use.
    pub fn variant(&self) -> &KalmanVariant {
        &self.variant
    }

    fn predict(&mut self, dt_s: f64, duties: &MotorDuties) -> bool {
        if !(dt_s.is_finite() && dt_s > 0.0 && dt_s <= MAX_DT_S) {
            return false;
        }
        let u = self.process.input_over_step(duties, dt_s);
        // Q is given per IMU period (the thesis's EKF step); scale to this step's length.
        if let Some(a) = &self.aug {
            let q6 = self.q6_per_imu * (dt_s * self.imu_rate_hz);
            return match disturbance::predict(
                &self.variant,
                &self.w6,
                &self.process,
                a,
                &u,
                dt_s,
                &q6,
            ) {
                Some(n) if n.is_finite() => {
                    self.sc = disturbance::marginal(&n);
                    self.aug = Some(n);
                    true
                }
                _ => false,
            };
        }
        let q = self.q_per_imu * (dt_s * self.imu_rate_hz);
        let next = match &self.variant {
            KalmanVariant::Linear(lin) => {
                Some(kf_predict(&self.process, lin, &self.sc, &u, dt_s, &q))
            }
            KalmanVariant::Extended => Some(ekf_predict(&self.process, &self.sc, &u, dt_s, &q)),
            KalmanVariant::Unscented(w) => ukf_predict(&self.process, w, &self.sc, &u, dt_s, &q),
        };
        match next {
            Some(n) if n.is_finite() => {
                self.sc = n;
                true
            }
            _ => false,
        }
    }
}

impl KalmanEstimator {
    /// The measurement update with H = I (or [I 0] with the disturbance states): x̂ and P
    /// change only when it is applied.
    fn update(&mut self, z: &StateVector) -> (UpdateReport, Option<CovarianceFault>) {
        if let Some(a) = &self.aug {
            let (post, up, fault) = joseph_update_identity(a, z, &self.r, self.cfg.gate_sigma);
            if fault.is_none() {
                self.sc = disturbance::marginal(&post);
                self.aug = Some(post);
            }
            return (up, fault);
        }
        let (post, up, fault) = joseph_update_identity(&self.sc, z, &self.r, self.cfg.gate_sigma);
        if fault.is_none() {
            self.sc = post;
        }
        (up, fault)
    }
}

/// True when a fused measurement is finite and physically possible.
fn measurement_in_range(z: &[f64; 4]) -> bool {
    z.iter().all(|v| v.is_finite())
        && z[0].abs() <= MAX_ANGLE_RAD
        && z[2].abs() <= MAX_YAW_RAD
        && z[1].abs() <= MAX_RATE_RAD_S
        && z[3].abs() <= MAX_RATE_RAD_S
}

impl Estimator for KalmanEstimator {
    fn kind(&self) -> EstimatorKind {
        self.kind
    }

    fn step(&mut self, dt_s: f64, meas: &Measurement, duties: &MotorDuties) -> Estimate {
        let mut report = StepReport {
            predict_skipped: !self.predict(dt_s, duties),
            ..Default::default()
        };
        let mut fused_z = None;
        if let Some(raw) = &meas.imu {
            match self.fusion.process(raw) {
                Ok(mut fm) if measurement_in_range(&fm.z) => {
                    if self.noise.is_active() {
                        // The measurement the filter sees (SPEC §11, Table 5.2).
                        for (z, var) in fm.z.iter_mut().zip(self.noise.r_diag_deg2) {
                            let n: f64 = self.noise_rng.sample(StandardNormal);
                            *z += (var.sqrt() * n).to_radians();
                        }
                    }
                    report.fused = Some(fm);
                    fused_z = Some(fm.z);
                    self.measured_rate = [fm.z[1], fm.z[3]];
                    let z = StateVector::from(fm.z);
                    let (up, fault) = self.update(&z);
                    report.update = Some(up);
                    match fault {
                        None => {}
                        Some(
                            CovarianceFault::Gated
                            | CovarianceFault::InnovationNotPositiveDefinite
                            | CovarianceFault::ResultNotPositiveDefinite,
                        ) => {
                            report.refused = true;
                            self.rejected += 1;
                        }
                    }
                }
                Ok(fm) => {
                    report.fused = Some(fm);
                    report.refused = true;
                    self.rejected += 1;
                }
                Err(_) => {
                    report.refused = true;
                    self.rejected += 1;
                }
            }
        }
        let x = self.sc.x;
        let rates = match self.accel.source() {
            AccelSource::EstimatedRate => [x[1], x[3]],
            AccelSource::MeasuredRate => self.measured_rate,
        };
        let accel = self.accel.update(rates, dt_s);
        self.report = report;
        Estimate {
            state: state_from_vector(&x),
            std_dev: self.sc.std_dev(),
            accel_rad_s2: accel,
            fused_measurement: fused_z,
            rejected_count: self.rejected,
            update: report.update,
        }
    }

    fn reset(&mut self, x0: &RigState) {
        self.sc = StateAndCovariance::new(x0, self.cfg.p0_diag_si());
        self.aug = self
            .cfg
            .disturbance_states
            .then(|| disturbance::augment(&self.sc, [0.0; 2], self.cfg.disturbance_p0_si()));
        self.fusion.reset(x0);
        self.process
            .reset_motors(crate::propulsion::PerMotor::splat(0.0));
        self.accel.reset([x0.theta_rate_rad_s, x0.psi_rate_rad_s]);
        self.measured_rate = [x0.theta_rate_rad_s, x0.psi_rate_rad_s];
        // A reset run sees the same noise again (determinism: same scenario, same result).
        self.noise_rng = ChaCha8Rng::seed_from_u64(self.noise.seed ^ FUSED_NOISE_STREAM);
        self.rejected = 0;
        self.report = StepReport::default();
    }

    fn set_config(&mut self, cfg: &EstimatorSection) -> Result<(), EstimationError> {
        if cfg.kind != self.kind {
            return Err(EstimationError::WrongKind {
                expected: self.kind.as_str(),
                got: cfg.kind.as_str(),
            });
        }
        cfg.validate()?;
        let kc = Self::config_of(cfg)
            .ok_or_else(|| invalid("kind", "not a Kalman filter"))?
            .clone();
        if let KalmanVariant::Linear(lin) = &mut self.variant {
            if kc.equilibrium_theta_deg != self.cfg.equilibrium_theta_deg {
                *lin =
                    Linearization::at_theta(&self.process, kc.equilibrium_theta_deg.to_radians());
            }
        }
        self.process.set_thrust_input(if kc.motor_lag {
            ThrustInput::MotorLag
        } else {
            ThrustInput::SteadyState
        });
        self.q_per_imu = kc.q_si();
        self.q6_per_imu = augmented_q(&kc);
        self.r = kc.r_si().diagonal();
        // Turning the disturbance states on starts them at zero from the current estimate;
        // turning them off keeps the rig-state marginal.
        match (&self.aug, kc.disturbance_states) {
            (None, true) => {
                self.aug = Some(disturbance::augment(
                    &self.sc,
                    [0.0; 2],
                    kc.disturbance_p0_si(),
                ));
            }
            (Some(_), false) => self.aug = None,
            _ => {}
        }
        self.cfg = kc;
        self.fusion.set_config(cfg.fusion.clone());
        self.accel.set_config(&cfg.accel);
        Ok(())
    }
}
