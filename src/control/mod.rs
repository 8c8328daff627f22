//! Controllers behind the [`Controller`] trait (SPEC §6). Every controller's output passes
//! the one clamp in [`allocator`] (to [0, 100] % and the duty ceiling).
//!
//! Must not: see the true state or raw sensors.

pub mod allocator;
pub mod cfsf;
pub mod fuzzy;
pub mod gravity_comp;
pub mod lqr;
pub mod open_loop;
pub mod pid;
mod signals;

use crate::error::{FileError, SettingError};
use crate::estimation::Estimate;
use crate::model::{Model, ParamSet};
use crate::propulsion::MotorDuties;
use crate::trajectory::Reference;
use serde::{Deserialize, Serialize};
use std::path::Path;

pub use cfsf::{CfsfController, CfsfGains, YawCableComp};
pub use fuzzy::{FuzzyConfig, FuzzyController};
pub use gravity_comp::{GravityComp, GravityCompSource};
pub use lqr::{LqrConfig, LqrController};
pub use open_loop::{OpenLoopConfig, OpenLoopController};
pub use pid::{PidController, PidGains};

/// Default duty ceiling [%] (SPEC §6: the thrust saturation point).
pub const DEFAULT_DUTY_CEILING_PCT: f64 = 74.0;

/// Errors from controller configuration.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ControlError {
    /// A gain or setting is invalid (its field relative to the `[controller]` table).
    #[error(transparent)]
    InvalidSetting(#[from] SettingError),
}

/// A feedback (or open-loop) controller.
pub trait Controller: Send {
    /// Which controller this is (its scenario name is `kind().as_str()`).
    fn kind(&self) -> ControllerKind;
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
    /// CFSF gains (thesis §4.1).
    pub cfsf: CfsfGains,
    /// PID gains (thesis §4.2).
    pub pid: PidGains,
    /// Fuzzy settings (thesis §4.3).
    pub fuzzy: FuzzyConfig,
    /// LQR settings.
    pub lqr: LqrConfig,
}

impl Default for ControllerSection {
    fn default() -> Self {
        Self {
            kind: ControllerKind::OpenLoop,
            duty_ceiling_pct: DEFAULT_DUTY_CEILING_PCT,
            open_loop: OpenLoopConfig::default(),
            cfsf: CfsfGains::default(),
            pid: PidGains::default(),
            fuzzy: FuzzyConfig::default(),
            lqr: LqrConfig::default(),
        }
    }
}

impl ControllerSection {
    /// Validate every setting (fields relative to the `[controller]` table).
    pub fn validate(&self) -> Result<(), SettingError> {
        if !(self.duty_ceiling_pct.is_finite() && (0.0..=100.0).contains(&self.duty_ceiling_pct)) {
            return Err(SettingError::new(
                "duty_ceiling_pct",
                format!("must be in [0, 100] %, got {}", self.duty_ceiling_pct),
            ));
        }
        self.open_loop
            .validate()
            .map_err(|e| e.within("open_loop"))?;
        self.cfsf.validate().map_err(|e| e.within("cfsf"))?;
        self.pid.validate().map_err(|e| e.within("pid"))?;
        self.fuzzy.validate().map_err(|e| e.within("fuzzy"))?;
        self.lqr.validate().map_err(|e| e.within("lqr"))?;
        Ok(())
    }

    /// Resolve relative file paths (duty CSVs, fuzzy rule CSVs) against the scenario's
    /// folder and load them. Errors: the key that named the file (relative to this table)
    /// and the file's own error (its path, line and column).
    pub fn load_files(&mut self, base: &Path) -> Result<(), (String, FileError)> {
        self.open_loop
            .load_files(base)
            .map_err(|e| ("open_loop.csv".to_string(), e))?;
        self.fuzzy
            .load_files(base)
            .map_err(|(key, e)| (format!("fuzzy.{key}"), e))
    }
}

/// Build the configured controller for a parameter set.
pub fn build(
    cfg: &ControllerSection,
    params: &ParamSet,
) -> Result<Box<dyn Controller>, ControlError> {
    cfg.validate()?;
    let ceiling = cfg.duty_ceiling_pct;
    // The controllers' internal model is always the SPEC §2 form.
    let model = Model::from_params(params, false);
    Ok(match cfg.kind {
        ControllerKind::OpenLoop => {
            Box::new(OpenLoopController::new(cfg.open_loop.clone(), ceiling))
        }
        ControllerKind::Cfsf => Box::new(CfsfController::new(cfg.cfsf.clone(), &model, ceiling)),
        ControllerKind::Pid => Box::new(PidController::new(cfg.pid.clone(), &model, ceiling)),
        ControllerKind::Fuzzy => Box::new(FuzzyController::new(cfg.fuzzy.clone(), &model, ceiling)),
        ControllerKind::Lqr => Box::new(LqrController::new(cfg.lqr.clone(), &model, ceiling)),
    })
}

/// Every closed-loop controller kind, in the order of the thesis tables (then LQR).
pub const FEEDBACK_KINDS: [ControllerKind; 4] = [
    ControllerKind::Cfsf,
    ControllerKind::Pid,
    ControllerKind::Fuzzy,
    ControllerKind::Lqr,
];

/// The default parameter set, for unit tests.
#[cfg(test)]
pub(crate) fn test_params() -> ParamSet {
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/params/default.toml");
    ParamSet::load(&p).expect("assets/params/default.toml loads")
}
