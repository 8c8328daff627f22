//! Controllers behind the [`Controller`] trait (SPEC §6). Every controller's output passes
//! the one clamp in [`allocator`] (to [0, 100] % and the duty ceiling).
//!
//! Must not: see the true state or raw sensors.

pub mod allocator;
pub mod open_loop;

use crate::estimation::Estimate;
use crate::model::ParamSet;
use crate::propulsion::MotorDuties;
use crate::trajectory::Reference;
use serde::{Deserialize, Serialize};
use std::path::Path;

pub use open_loop::{OpenLoopConfig, OpenLoopController};

/// Default duty ceiling [%] (SPEC §6: the thrust saturation point).
pub const DEFAULT_DUTY_CEILING_PCT: f64 = 74.0;

/// Errors from controller configuration.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ControlError {
    /// A gain or setting is invalid.
    #[error("controller setting `{field}`: {reason}")]
    InvalidSetting {
        /// Which setting.
        field: String,
        /// Why.
        reason: String,
    },
}

/// A feedback (or open-loop) controller.
pub trait Controller: Send {
    /// Short name (`cfsf`, `pid`, …).
    fn name(&self) -> &'static str;
    /// Compute the four duties for this tick (already clamped by the allocator).
    fn update(
        &mut self,
        t_s: f64,
        reference: &Reference,
        estimate: &Estimate,
        dt_s: f64,
    ) -> MotorDuties;
    /// Clear internal memory (integrators, last error).
    fn reset(&mut self);
    /// Change gains/settings (validated); keeps internal memory.
    fn set_config(&mut self, cfg: &ControllerSection) -> Result<(), ControlError>;
}

/// Which controller a scenario runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum ControllerKind {
    /// Constant duties or a duty CSV.
    #[default]
    OpenLoop,
    /// Cascade full-state feedback with control allocator (thesis §4.1).
    Cfsf,
    /// Two opposing PIDs per axis (thesis §4.2).
    Pid,
    /// Mamdani fuzzy (thesis §4.3).
    Fuzzy,
    /// Discrete LQR with integral action.
    Lqr,
}

impl ControllerKind {
    /// Scenario name.
    pub fn as_str(&self) -> &'static str {
        match self {
            Self::OpenLoop => "open_loop",
            Self::Cfsf => "cfsf",
            Self::Pid => "pid",
            Self::Fuzzy => "fuzzy",
            Self::Lqr => "lqr",
        }
    }
}

/// The `[controller]` table: kind, duty ceiling, and every controller's settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ControllerSection {
    /// Which controller runs.
    pub kind: ControllerKind,
    /// Safe maximum duty [%] (SPEC §6, default 74).
    pub duty_ceiling_pct: f64,
    /// Open-loop settings.
    pub open_loop: OpenLoopConfig,
}

impl Default for ControllerSection {
    fn default() -> Self {
        Self {
            kind: ControllerKind::OpenLoop,
            duty_ceiling_pct: DEFAULT_DUTY_CEILING_PCT,
            open_loop: OpenLoopConfig::default(),
        }
    }
}

impl ControllerSection {
    /// Validate every setting (returns field, reason).
    pub fn validate(&self) -> Result<(), (String, String)> {
        if !(self.duty_ceiling_pct.is_finite() && (0.0..=100.0).contains(&self.duty_ceiling_pct)) {
            return Err((
                "duty_ceiling_pct".into(),
                format!("must be in [0, 100] %, got {}", self.duty_ceiling_pct),
            ));
        }
        self.open_loop
            .validate()
            .map_err(|(f, r)| (format!("open_loop.{f}"), r))?;
        Ok(())
    }

    /// Resolve relative file paths (duty CSVs) against the scenario's folder and load them.
    pub fn load_files(&mut self, base: &Path) -> Result<(), (usize, String, String)> {
        self.open_loop.load_files(base)
    }
}

/// Build the configured controller for a parameter set.
pub fn build(
    cfg: &ControllerSection,
    _params: &ParamSet,
) -> Result<Box<dyn Controller>, ControlError> {
    match cfg.kind {
        ControllerKind::OpenLoop => Ok(Box::new(OpenLoopController::new(
            cfg.open_loop.clone(),
            cfg.duty_ceiling_pct,
        ))),
        other => Err(ControlError::InvalidSetting {
            field: "kind".into(),
            reason: format!(
                "controller `{}` is not available in this build",
                other.as_str()
            ),
        }),
    }
}
