//! The `truth` oracle: the simulator's true state, optionally with the pitch and yaw angles
//! read through the encoders' quantisation. Simulation only: on hardware it has no truth.

use super::{Estimate, EstimationError, Estimator, EstimatorKind, EstimatorSection, Measurement};
use crate::model::RigState;
use crate::propulsion::MotorDuties;
use crate::sensors::EncoderConfig;
use serde::{Deserialize, Serialize};

/// Settings of the truth estimator.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct TruthConfig {
    /// Replace the true angles by the encoder readings.
    pub quantize_encoders: bool,
}

/// Oracle estimator (see module doc).
#[derive(Debug, Clone)]
pub struct TruthEstimator {
    cfg: TruthConfig,
    enc: EncoderConfig,
    last: RigState,
    last_rates: [f64; 2],
    rejected: u64,
}

impl TruthEstimator {
    /// New oracle.
    pub fn new(cfg: TruthConfig, enc: EncoderConfig) -> Self {
        Self {
            cfg,
            enc,
            last: RigState::default(),
            last_rates: [0.0; 2],
            rejected: 0,
        }
    }
}

impl Estimator for TruthEstimator {
    fn kind(&self) -> EstimatorKind {
        EstimatorKind::Truth
    }

    fn step(&mut self, dt_s: f64, meas: &Measurement, _duties: &MotorDuties) -> Estimate {
        let mut x = match meas.truth {
            Some(t) if t.is_finite() => t,
            _ => {
                self.rejected += 1;
                self.last
            }
        };
        if self.cfg.quantize_encoders {
            if let Some(e) = meas.encoders {
                let (th, ps) = self.enc.angles_rad(&e);
                x.theta_rad = th;
                x.psi_rad = ps;
            }
        }
        let accel = if dt_s > 0.0 {
            [
                (x.theta_rate_rad_s - self.last_rates[0]) / dt_s,
                (x.psi_rate_rad_s - self.last_rates[1]) / dt_s,
            ]
        } else {
            [0.0; 2]
        };
        self.last_rates = [x.theta_rate_rad_s, x.psi_rate_rad_s];
        self.last = x;
        Estimate {
            state: x,
            std_dev: [0.0; 4],
            accel_rad_s2: accel,
            fused_measurement: None,
            rejected_count: self.rejected,
            update: None,
        }
    }

    fn reset(&mut self, x0: &RigState) {
        self.last = *x0;
        self.last_rates = [x0.theta_rate_rad_s, x0.psi_rate_rad_s];
        self.rejected = 0;
    }

    fn set_config(&mut self, cfg: &EstimatorSection) -> Result<(), EstimationError> {
        if cfg.kind != EstimatorKind::Truth {
            return Err(EstimationError::WrongKind {
                expected: "truth",
                got: cfg.kind.as_str(),
            });
        }
        self.cfg = cfg.truth.clone();
        Ok(())
    }
}
