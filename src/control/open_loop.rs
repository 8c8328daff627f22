//! Open-loop controller: constant duties, or a piecewise-constant duty schedule from a CSV
//! (`t_s,down_pct,up_pct,left_pct,right_pct`). Makes the plant testable alone.

use super::{allocator, ControlError, Controller, ControllerKind, ControllerSection};
use crate::error::{FileError, SettingError};
use crate::estimation::Estimate;
use crate::files::Table;
use crate::propulsion::MotorDuties;
use crate::trajectory::Reference;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// Open-loop settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct OpenLoopConfig {
    /// Constant duties [%] (used when no CSV is given).
    pub duties_pct: MotorDuties,
    /// Optional duty schedule CSV (relative to the scenario file).
    pub csv: Option<PathBuf>,
    /// Loaded schedule: (time [s], duties).
    #[serde(skip)]
    pub schedule: Vec<(f64, MotorDuties)>,
}

impl Default for OpenLoopConfig {
    fn default() -> Self {
        Self {
            duties_pct: MotorDuties::zero(),
            csv: None,
            schedule: Vec::new(),
        }
    }
}

impl OpenLoopConfig {
    /// Check the duties; the error's field is relative to this value.
    pub fn validate(&self) -> Result<(), SettingError> {
        for (n, v) in crate::propulsion::MOTOR_NAMES
            .iter()
            .zip(self.duties_pct.to_array())
        {
            if !(v.is_finite() && (0.0..=100.0).contains(&v)) {
                return Err(SettingError::new(
                    format!("duties_pct.{n}"),
                    format!("must be a duty in [0, 100] %, got {v}"),
                ));
            }
        }
        Ok(())
    }

    /// Load the CSV schedule, if any (relative to `base`); errors name the CSV's line and
    /// column.
    pub fn load_files(&mut self, base: &Path) -> Result<(), FileError> {
        let Some(rel) = &self.csv else { return Ok(()) };
        let path = base.join(rel);
        let cols = ["t_s", "down_pct", "up_pct", "left_pct", "right_pct"];
        let t = Table::read(&path, &cols)?;
        let idx: Vec<usize> = cols.iter().map(|c| t.col(c)).collect();
        let mut sched = Vec::with_capacity(t.rows.len());
        for (r, line) in t.rows.iter().zip(&t.lines) {
            let d = MotorDuties {
                down: r[idx[1]],
                up: r[idx[2]],
                left: r[idx[3]],
                right: r[idx[4]],
            };
            for (n, v) in cols[1..].iter().zip(d.to_array()) {
                if !(0.0..=100.0).contains(&v) {
                    return Err(FileError::at(
                        &path,
                        *line,
                        Some(n),
                        format!("duty must be in [0, 100] %, got {v}"),
                    ));
                }
            }
            if let Some((pt, _)) = sched.last() {
                if r[idx[0]] <= *pt {
                    return Err(FileError::at(
                        &path,
                        *line,
                        Some("t_s"),
                        "times must be strictly increasing",
                    ));
                }
            }
            sched.push((r[idx[0]], d));
        }
        self.schedule = sched;
        Ok(())
    }
}

/// The open-loop controller.
#[derive(Debug, Clone)]
pub struct OpenLoopController {
    cfg: OpenLoopConfig,
    ceiling_pct: f64,
}

impl OpenLoopController {
    /// New controller.
    pub fn new(cfg: OpenLoopConfig, ceiling_pct: f64) -> Self {
        Self { cfg, ceiling_pct }
    }
}

impl Controller for OpenLoopController {
    fn kind(&self) -> super::ControllerKind {
        super::ControllerKind::OpenLoop
    }

    fn update(&mut self, t_s: f64, _r: &Reference, _e: &Estimate, _dt_s: f64) -> MotorDuties {
        let d = if self.cfg.schedule.is_empty() {
            self.cfg.duties_pct
        } else {
            let mut d = MotorDuties::zero();
            for (t, row) in &self.cfg.schedule {
                if t_s >= *t {
                    d = *row;
                } else {
                    break;
                }
            }
            d
        };
        allocator::clamp_duties(d, self.ceiling_pct)
    }

    fn reset(&mut self) {}

    fn set_config(&mut self, cfg: &ControllerSection) -> Result<(), ControlError> {
        if cfg.kind != ControllerKind::OpenLoop {
            return Err(SettingError::new("kind", "not an open-loop configuration").into());
        }
        cfg.open_loop.validate()?;
        self.cfg = cfg.open_loop.clone();
        self.ceiling_pct = cfg.duty_ceiling_pct;
        Ok(())
    }
}
