//! Mamdani fuzzy control (thesis §4.3; SPEC §6 exactly): two FLCs per axis.
//!
//! - Inputs e = r − y [deg] and ė = ẏ − ṙ [deg/s] (SPEC §11: the thesis's "error rate
//!   negatively high (moving downward)"; the only sign with which Table 4.3 damps), times the
//!   input scaling gains (default 1; negative allowed),
//!   nine triangular sets VNL … VPL centred at −90, −67.5, …, 90 with half-width 22.5
//!   (neighbours cross at 0.5); VNL and VPL are shoulders that stay at 1 beyond ±90.
//! - Output universe [0, 100] with six triangular sets QT, VS, S, M, F, VF centred at 0, 20,
//!   …, 100, half-width 20.
//! - AND = min, implication = min, aggregation = max, and the exact continuous centroid of the
//!   aggregated set (computed piecewise-linearly, no sampling; see [`centroid`]).
//! - Rule tables: Table 4.3 (pitch) and 4.4 (yaw), loaded from the CSV copies in
//!   `assets/data/` (or a CSV named in the scenario). Pitch: the down motor reads Table 4.3
//!   with (e, ė), the up motor with (−e, −ė) (e = NL, ė = PL, above the reference and rising,
//!   gives the up motor F and the down motor S). Yaw: the right (−ψ) motor reads Table 4.4
//!   with (e, ė), the left with (−e, −ė): the assignment with which the yaw loop damps
//!   (SPEC §11; docs/control.md). Optional velocity demand λ: the rate input is ė − λe.
//! - Duty = Γ(θ) + k_out · DC / 100 (k_out default 24 duty points); yaw starts from the
//!   motors' dead-zone edges. With the centroid, ZE/ZE (QT) gives DC = 20/3 on both motors of
//!   an axis, whose thrusts then cancel (kept, as SPEC §6 says).
//!
//! Files: `membership.rs` (the sets), `rules.rs` (rule tables and their CSV),
//! `inference.rs` (min/max inference, centroid, surfaces), this file (settings, controller).
//!
//! Must not: see the true state; allocate in `update`.

mod inference;
mod membership;
mod rules;

pub use inference::{
    centroid, check_surface_grid, firing, infer, infer_pair, surface, SurfacePoint,
    MAX_SURFACE_GRID,
};
pub use membership::{input_memberships, INPUT_SETS, INPUT_STEP, OUTPUT_SETS, OUTPUT_STEP};
pub use rules::{RuleTable, PITCH_RULES_CSV, PITCH_RULES_FILE, YAW_RULES_CSV, YAW_RULES_FILE};

use super::allocator;
use super::gravity_comp::{GravityComp, GravityCompSource};
use super::signals::degree_signals;
use super::{ControlError, Controller, ControllerKind, ControllerSection};
use crate::error::{FileError, SettingError};
use crate::estimation::Estimate;
use crate::model::Model;
use crate::propulsion::{MotorDuties, PerMotor};
use crate::trajectory::Reference;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// Scaling of one axis's FLCs.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FuzzyAxisConfig {
    /// Input scaling of e [universe units per deg] (default 1; negative allowed: it mirrors
    /// the table's position action).
    pub e_scale_per_deg: f64,
    /// Input scaling of ė = ẏ − ṙ [universe units per deg/s] (SPEC default 1; negative
    /// allowed, as for e).
    pub edot_scale_per_dps: f64,
    /// Output gain k_out [duty points at DC = 100] (default 24).
    pub k_out_pct: f64,
    /// λ [1/s]: the rate input becomes ė − λ e = ẏ − (ṙ + λ e), the rate error against the
    /// velocity demand ṙ + λ e (as CFSF's K_P, eq. 4.1; an option beyond the thesis, SPEC §11).
    /// 0 is the thesis's controller, whose tables have no position action at rest (the ZE
    /// column is symmetric, docs/control.md).
    pub rate_demand_per_s: f64,
}

impl FuzzyAxisConfig {
    fn validate(&self) -> Result<(), SettingError> {
        for (n, v) in [
            ("e_scale_per_deg", self.e_scale_per_deg),
            ("edot_scale_per_dps", self.edot_scale_per_dps),
            ("k_out_pct", self.k_out_pct),
            ("rate_demand_per_s", self.rate_demand_per_s),
        ] {
            // Negative input scales mirror the table (SPEC §11); gains are ≥ 0.
            let may_be_negative = matches!(n, "e_scale_per_deg" | "edot_scale_per_dps");
            if !v.is_finite() || (v < 0.0 && !may_be_negative) {
                return Err(SettingError::new(
                    n,
                    format!("must be a finite number ≥ 0, got {v}"),
                ));
            }
        }
        Ok(())
    }
}

/// Fuzzy settings: rule tables (inline or from a CSV), scaling per axis, Γ source.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FuzzyConfig {
    /// Pitch scaling.
    pub pitch: FuzzyAxisConfig,
    /// Yaw scaling.
    pub yaw: FuzzyAxisConfig,
    /// Pitch rule table (default Table 4.3); replaced by `pitch_rules_csv` when given.
    pub pitch_rules: RuleTable,
    /// Yaw rule table (default Table 4.4); replaced by `yaw_rules_csv` when given.
    pub yaw_rules: RuleTable,
    /// Optional pitch rule CSV (relative to the scenario file).
    pub pitch_rules_csv: Option<PathBuf>,
    /// Optional yaw rule CSV (relative to the scenario file).
    pub yaw_rules_csv: Option<PathBuf>,
    /// Γ(θ) source.
    pub gravity: GravityCompSource,
    /// Evaluate Γ at the reference θ_r instead of the estimate θ (a position feed-forward:
    /// the beam's own gravity/cable stiffness then pulls it to θ_r; docs/control.md).
    pub gravity_at_reference: bool,
}

impl Default for FuzzyConfig {
    fn default() -> Self {
        // Chosen so Table 5.1's fuzzy rows come within 2× of the thesis (SPEC §11;
        // docs/control.md has the search).
        Self {
            pitch: FuzzyAxisConfig {
                e_scale_per_deg: 1.2,
                edot_scale_per_dps: 9.5,
                k_out_pct: 22.0,
                rate_demand_per_s: 2.8,
            },
            yaw: FuzzyAxisConfig {
                e_scale_per_deg: -0.85,
                edot_scale_per_dps: 6.4,
                k_out_pct: 8.0,
                rate_demand_per_s: 1.55,
            },
            pitch_rules: RuleTable::thesis_pitch(),
            yaw_rules: RuleTable::thesis_yaw(),
            pitch_rules_csv: None,
            yaw_rules_csv: None,
            gravity: GravityCompSource::Model,
            gravity_at_reference: false,
        }
    }
}

impl FuzzyConfig {
    /// Validate the scaling.
    pub fn validate(&self) -> Result<(), SettingError> {
        self.pitch.validate().map_err(|e| e.within("pitch"))?;
        self.yaw.validate().map_err(|e| e.within("yaw"))
    }

    /// Load the rule CSVs named in the scenario (relative to `base`). Errors: the key that
    /// named the file and the file's own error (its line and column).
    pub fn load_files(&mut self, base: &Path) -> Result<(), (String, FileError)> {
        for (key, csv, table) in [
            (
                "pitch_rules_csv",
                &self.pitch_rules_csv,
                &mut self.pitch_rules,
            ),
            ("yaw_rules_csv", &self.yaw_rules_csv, &mut self.yaw_rules),
        ] {
            if let Some(rel) = csv {
                *table = RuleTable::read(&base.join(rel)).map_err(|e| (key.to_string(), e))?;
            }
        }
        Ok(())
    }
}

/// The fuzzy controller.
#[derive(Debug, Clone)]
pub struct FuzzyController {
    cfg: FuzzyConfig,
    gravity: GravityComp,
    idle: MotorDuties,
    ceiling_pct: f64,
}

impl FuzzyController {
    /// New controller for a model.
    pub fn new(cfg: FuzzyConfig, model: &Model, ceiling_pct: f64) -> Self {
        let gravity = GravityComp::new(cfg.gravity, model);
        let idle = gravity.allocator().idle_pct();
        Self {
            cfg,
            gravity,
            idle,
            ceiling_pct,
        }
    }
}

impl Controller for FuzzyController {
    fn kind(&self) -> super::ControllerKind {
        super::ControllerKind::Fuzzy
    }

    fn update(&mut self, _t_s: f64, r: &Reference, e: &Estimate, _dt_s: f64) -> MotorDuties {
        let Some(s) = degree_signals(r, e) else {
            return MotorDuties::zero();
        };
        let (cp, cy) = (&self.cfg.pitch, &self.cfg.yaw);
        // ė = ẏ − ṙ = v (SPEC §11), less the optional velocity demand λ e.
        let (down, up) = infer_pair(
            &self.cfg.pitch_rules,
            s.pitch.e_deg * cp.e_scale_per_deg,
            (s.pitch.v_dps - cp.rate_demand_per_s * s.pitch.e_deg) * cp.edot_scale_per_dps,
        );
        let (right, left) = infer_pair(
            &self.cfg.yaw_rules,
            s.yaw.e_deg * cy.e_scale_per_deg,
            (s.yaw.v_dps - cy.rate_demand_per_s * s.yaw.e_deg) * cy.edot_scale_per_dps,
        );
        let g = self.gravity.pitch_duties(if self.cfg.gravity_at_reference {
            r.theta_rad
        } else {
            e.state.theta_rad
        });
        let d = PerMotor {
            down: g.down_pct + cp.k_out_pct * down / 100.0,
            up: g.up_pct + cp.k_out_pct * up / 100.0,
            left: self.idle.left + cy.k_out_pct * left / 100.0,
            right: self.idle.right + cy.k_out_pct * right / 100.0,
        };
        allocator::finish(d, self.ceiling_pct)
    }

    fn reset(&mut self) {}

    fn set_config(&mut self, cfg: &ControllerSection) -> Result<(), ControlError> {
        if cfg.kind != ControllerKind::Fuzzy {
            return Err(SettingError::new("kind", "not a fuzzy configuration").into());
        }
        cfg.validate()?;
        if cfg.fuzzy.gravity != self.gravity.source() {
            self.gravity = GravityComp::new(cfg.fuzzy.gravity, self.gravity.model());
        }
        self.cfg = cfg.fuzzy.clone();
        self.ceiling_pct = cfg.duty_ceiling_pct;
        Ok(())
    }
}
