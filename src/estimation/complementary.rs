//! The `complementary` estimator: the IMU pipeline of `fusion.rs` with the complementary blend
//! (thesis §3.9.4, Fig. 3.19), no model. Between IMU samples the last fused measurement is
//! held; the acceleration comes from the shared IIR differentiator.
//!
//! Must not: use the encoders or the true state, or allocate inside `step`.

use super::accel_iir::AccelFilter;
use super::fusion::{FusionMethod, ImuFusion};
use super::{
    Estimate, EstimationError, Estimator, EstimatorContext, EstimatorKind, EstimatorSection,
    Measurement,
};
use crate::model::RigState;
use crate::propulsion::MotorDuties;

/// Complementary blend of a gyro-propagated angle with an absolute angle:
/// α · gyro + (1 − α) · absolute.
#[inline]
pub fn blend(gyro_angle: f64, absolute_angle: f64, alpha: f64) -> f64 {
    alpha * gyro_angle + (1.0 - alpha) * absolute_angle
}

/// Complementary-filter estimator.
#[derive(Debug, Clone)]
pub struct ComplementaryEstimator {
    fusion: ImuFusion,
    accel: AccelFilter,
    state: RigState,
    rejected: u64,
}

impl ComplementaryEstimator {
    /// Build from the scenario section and rig context.
    pub fn new(cfg: &EstimatorSection, ctx: &EstimatorContext) -> Result<Self, EstimationError> {
        cfg.validate()?;
        let fusion = ImuFusion::new(
            cfg.fusion.clone(),
            FusionMethod::Complementary,
            &ctx.imu.calibration,
            ctx.imu_rate_hz,
            &ctx.x0,
        )
        .ok_or_else(|| {
            EstimationError::InvalidSetting(crate::error::SettingError::new(
                "sensors.imu.calibration",
                "singular calibration or invalid IMU rate",
            ))
        })?;
        Ok(Self {
            fusion,
            accel: AccelFilter::new(&cfg.accel, [ctx.x0.theta_rate_rad_s, ctx.x0.psi_rate_rad_s]),
            state: ctx.x0,
            rejected: 0,
        })
    }
}

impl Estimator for ComplementaryEstimator {
    fn kind(&self) -> EstimatorKind {
        EstimatorKind::Complementary
    }

    fn step(&mut self, dt_s: f64, meas: &Measurement, _duties: &MotorDuties) -> Estimate {
        let mut fused = None;
        if let Some(raw) = &meas.imu {
            match self.fusion.process(raw) {
                Ok(fm) => {
                    self.state = RigState::from_array(fm.z);
                    fused = Some(fm.z);
                }
                Err(_) => self.rejected += 1,
            }
        }
        let accel = self.accel.update(
            [self.state.theta_rate_rad_s, self.state.psi_rate_rad_s],
            dt_s,
        );
        Estimate {
            state: self.state,
            std_dev: [0.0; 4],
            accel_rad_s2: accel,
            fused_measurement: fused,
            rejected_count: self.rejected,
            update: None,
        }
    }

    fn reset(&mut self, x0: &RigState) {
        self.state = *x0;
        self.fusion.reset(x0);
        self.accel.reset([x0.theta_rate_rad_s, x0.psi_rate_rad_s]);
        self.rejected = 0;
    }

    fn set_config(&mut self, cfg: &EstimatorSection) -> Result<(), EstimationError> {
        if cfg.kind != EstimatorKind::Complementary {
            return Err(EstimationError::WrongKind {
                expected: "complementary",
                got: cfg.kind.as_str(),
            });
        }
        cfg.validate()?;
        self.fusion.set_config(cfg.fusion.clone());
        self.accel.set_config(&cfg.accel);
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn blend_weights_the_gyro_path_by_alpha() {
        assert!((blend(1.0, 0.0, 0.98) - 0.98).abs() < 1e-15);
        assert_eq!(blend(1.0, 3.0, 0.0), 3.0);
        assert_eq!(blend(1.0, 3.0, 1.0), 1.0);
    }
}
