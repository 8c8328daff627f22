//! Live settings checked once. A [`Valid`] can only be made by its `new`, which runs the
//! section's validation; whoever holds one (the loop applying it, the panel showing it) does
//! not check again.
//!
//! Must not: build controllers or estimators (a check is not a construction).

use crate::control::ControllerSection;
use crate::error::SettingError;
use crate::estimation::EstimatorSection;
use crate::trajectory::{Axis, Trajectory};

/// A setting that passed its validation (see the module doc).
#[derive(Debug, Clone, PartialEq)]
pub struct Valid<T>(T);

impl<T> Valid<T> {
    /// The checked value.
    pub fn get(&self) -> &T {
        &self.0
    }
    /// Take the checked value out.
    pub fn into_inner(self) -> T {
        self.0
    }
}

impl Valid<ControllerSection> {
    /// Check controller settings (error: `controller.<field>` and why).
    pub fn new(c: ControllerSection) -> Result<Self, SettingError> {
        c.validate().map_err(|e| e.within("controller"))?;
        Ok(Self(c))
    }
}

impl Valid<EstimatorSection> {
    /// Check estimator settings (error: `estimator.<field>` and why).
    pub fn new(e: EstimatorSection) -> Result<Self, SettingError> {
        e.validate().map_err(|e| e.within("estimator"))?;
        Ok(Self(e))
    }
}

impl Valid<Trajectory> {
    /// Check one axis's trajectory (error: `trajectory.<axis>.<field>` and why).
    pub fn new(axis: Axis, t: Trajectory) -> Result<Self, SettingError> {
        t.validate()
            .map_err(|e| e.within(&format!("trajectory.{}", axis_name(axis))))?;
        Ok(Self(t))
    }
}

impl Valid<crate::trajectory::Chirp> {
    /// Check a chirp for a loop at `control_hz` (error: `chirp.<field>` and why).
    pub fn new(c: crate::trajectory::Chirp, control_hz: f64) -> Result<Self, SettingError> {
        c.validate_for_rate(control_hz)
            .map_err(|e| e.within("chirp"))?;
        Ok(Self(c))
    }
}

impl Valid<crate::sensors::RigCalibration> {
    /// Check a rig calibration (error: `calibration.<field>` and why).
    pub fn new(c: crate::sensors::RigCalibration) -> Result<Self, SettingError> {
        c.validate().map_err(|e| e.within("calibration"))?;
        Ok(Self(c))
    }
}

/// Scenario name of an axis (`pitch`, `yaw`).
pub fn axis_name(axis: Axis) -> &'static str {
    match axis {
        Axis::Pitch => "pitch",
        Axis::Yaw => "yaw",
    }
}
