//! Bring-up through the session: motor-test commands and the rig calibration are checked
//! here before they go to the hardware loop, and the calibration is saved into the scenario
//! file (its `[calibration]` section only; comments and the rest of the file stay).
//!
//! Must not: draw, or reach the loop other than by its commands.

use super::Session;
use crate::sensors::RigCalibration;
use crate::stage::Valid;
use anyhow::Context;
use std::path::PathBuf;

impl Session {
    /// Send a motor-test command to the connected rig. Err: why (nothing sent).
    #[cfg(feature = "hardware")]
    pub fn motor_test(&mut self, cmd: crate::hardware::MotorTestCommand) -> Result<(), String> {
        use crate::hardware::MotorTestCommand as C;
        let Some(hw) = &self.hardware else {
            return Err("connect the rig first (Source, Hardware)".into());
        };
        match &cmd {
            C::Set { motor, .. } | C::Release { motor } if *motor >= 4 => {
                return Err(format!("no motor {motor} (0 down, 1 up, 2 left, 3 right)"))
            }
            C::Set { duty_pct, .. } if !duty_pct.is_finite() => {
                return Err(format!("a duty must be a finite number, got {duty_pct}"))
            }
            _ => {}
        }
        hw.send(crate::hardware::HwCommand::MotorTest(cmd));
        Ok(())
    }

    /// Validate a rig calibration and make it the session's (and the connected rig's, from its
    /// next IMU sample on). Err: why (nothing changed).
    pub fn apply_calibration(&mut self, c: RigCalibration) -> Result<(), String> {
        let c = Valid::<RigCalibration>::new(c).map_err(|e| e.to_string())?;
        self.scenario.file.calibration = c.get().clone();
        #[cfg(feature = "hardware")]
        if let Some(hw) = &self.hardware {
            hw.send(crate::hardware::HwCommand::SetCalibration(Box::new(c)));
        }
        Ok(())
    }

    /// Write the session's calibration into the scenario file it was loaded from (see the
    /// module doc). Returns the file.
    pub fn save_calibration(&mut self) -> anyhow::Result<PathBuf> {
        let path = self
            .scenario
            .path
            .clone()
            .context("the scenario has no file yet: save it first (File, Save scenario as…)")?;
        let c = &self.scenario.file.calibration;
        let sc = crate::scenario::calibration_section::save_calibration(&path, c)
            .with_context(|| format!("saving the calibration into {}", path.display()))?;
        self.saved_file.calibration = sc.file.calibration.clone();
        self.loaded.file.calibration = sc.file.calibration;
        self.info(format!("calibration saved in {}", path.display()));
        Ok(path)
    }
}
