//! Cascade full-state feedback with control allocator (thesis §4.1, eq. 4.1–4.14; SPEC §6).
//!
//! Per axis, u_c = [((r − y) K_P − ẏ) K_V − ÿ] K_A (eq. 4.1) drives the motor whose torque
//! matches the error's sign (active); the mirror motor gets the reactive term
//! ((r − y) K_P − ẏ) K_V (eq. 4.2) only while the beam moves towards the reference, as a
//! brake. The split is [`allocator::cfsf_pair`]. Pitch adds Γ(θ) (eq. 4.3, 4.8); yaw starts
//! from the motors' dead-zone edges (eq. 4.9, 4.10: no gravity on yaw). Gains are in the
//! thesis's degree units; separate gain sets for the pitch down motor, the pitch up motor
//! and yaw (both yaw motors share one set, as in the thesis).
//!
//! Must not: see the true state; allocate in `update`.

use super::allocator::{self, CfsfMotorGains};
use super::gravity_comp::{GravityComp, GravityCompSource};
use super::signals::degree_signals;
use super::{ControlError, Controller, ControllerKind, ControllerSection};
use crate::error::SettingError;
use crate::estimation::Estimate;
use crate::model::Model;
use crate::propulsion::{MotorDuties, PerMotor};
use crate::trajectory::Reference;
use serde::{Deserialize, Serialize};

/// Whether the yaw motors balance the yaw cable (the yaw analogue of Γ(θ)).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum YawCableComp {
    /// The model's static balance at the reference, U_ψ = k_cψ ψ_r / (l_t cos θ̂), as the LQR
    /// trim ([`Model::yaw_cable_thrust_n`]): without it the cable leaves a steady offset that
    /// only the proportional gain works against.
    #[default]
    Model,
    /// Thesis eq. 4.9/4.10: both yaw motors start from their dead-zone edges.
    Off,
}

/// CFSF settings: three gain sets, the gravity and yaw-cable compensation and the reactive
/// form.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CfsfGains {
    /// Pitch down motor (active for θ_r > θ).
    pub pitch_down: CfsfMotorGains,
    /// Pitch up motor (active for θ_r < θ).
    pub pitch_up: CfsfMotorGains,
    /// Both yaw motors.
    pub yaw: CfsfMotorGains,
    /// Γ(θ) source (model refit or thesis eq. 3.34/3.35).
    pub gravity: GravityCompSource,
    /// Yaw cable compensation (not in the thesis; docs/control.md).
    pub yaw_cable: YawCableComp,
    /// Use eq. 4.7/4.12 as printed ((+e K_P + ẏ) on the up/right reactive term) instead of
    /// the mirror image of eq. 4.5.
    pub printed_reactive: bool,
}

impl Default for CfsfGains {
    fn default() -> Self {
        // Tuned on the default model (docs/control.md).
        Self {
            pitch_down: CfsfMotorGains {
                k_p_per_s: 4.0,
                k_v_per_s: 8.0,
                k_a_pct_per_dps2: 0.02,
                k_r_pct_per_dps2: 0.03,
            },
            pitch_up: CfsfMotorGains {
                k_p_per_s: 2.5,
                k_v_per_s: 16.0,
                k_a_pct_per_dps2: 0.015,
                k_r_pct_per_dps2: 0.001,
            },
            yaw: CfsfMotorGains {
                k_p_per_s: 2.0,
                k_v_per_s: 14.0,
                k_a_pct_per_dps2: 0.04,
                k_r_pct_per_dps2: 0.02,
            },
            gravity: GravityCompSource::Model,
            yaw_cable: YawCableComp::Model,
            printed_reactive: false,
        }
    }
}

impl CfsfMotorGains {
    /// Check that every gain is finite and ≥ 0; the error's field is relative to this value.
    pub fn validate(&self) -> Result<(), SettingError> {
        for (n, v) in [
            ("k_p_per_s", self.k_p_per_s),
            ("k_v_per_s", self.k_v_per_s),
            ("k_a_pct_per_dps2", self.k_a_pct_per_dps2),
            ("k_r_pct_per_dps2", self.k_r_pct_per_dps2),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(SettingError::new(
                    n,
                    format!("must be a finite gain ≥ 0, got {v}"),
                ));
            }
        }
        Ok(())
    }
}

impl CfsfGains {
    /// Validate all three gain sets; the error's field is relative to this value.
    pub fn validate(&self) -> Result<(), SettingError> {
        for (n, g) in [
            ("pitch_down", &self.pitch_down),
            ("pitch_up", &self.pitch_up),
            ("yaw", &self.yaw),
        ] {
            g.validate().map_err(|e| e.within(n))?;
        }
        Ok(())
    }
}

/// The CFSF controller.
#[derive(Debug, Clone)]
pub struct CfsfController {
    gains: CfsfGains,
    gravity: GravityComp,
    idle: MotorDuties,
    ceiling_pct: f64,
}

impl CfsfController {
    /// New controller for a model.
    pub fn new(gains: CfsfGains, model: &Model, ceiling_pct: f64) -> Self {
        let gravity = GravityComp::new(gains.gravity, model);
        let idle = gravity.allocator().idle_pct();
        Self {
            gains,
            gravity,
            idle,
            ceiling_pct,
        }
    }

    /// Duties before the final clamp, and the pitch/yaw active-reactive split (for tests and
    /// the UI).
    pub fn raw_duties(
        &self,
        r: &Reference,
        e: &Estimate,
    ) -> Option<(MotorDuties, allocator::PairDuty, allocator::PairDuty)> {
        let s = degree_signals(r, e)?;
        let g = &self.gains;
        let p = allocator::cfsf_pair(&s.pitch, &g.pitch_down, &g.pitch_up, g.printed_reactive);
        let y = allocator::cfsf_pair(&s.yaw, &g.yaw, &g.yaw, g.printed_reactive);
        let gc = self.gravity.pitch_duties(e.state.theta_rad);
        let yc = self.yaw_cable_duties(r, e);
        let d = PerMotor {
            down: gc.down_pct + p.positive(), // eq. 4.3
            up: gc.up_pct + p.negative(),     // eq. 4.8
            left: yc.left + y.positive(),     // eq. 4.9
            right: yc.right + y.negative(),   // eq. 4.10
        };
        Some((d, p, y))
    }
}

impl CfsfController {
    /// Duties the yaw pair starts from: the dead-zone edges (thesis), or with the yaw cable's
    /// balance at the reference on the motor that pulls against it.
    fn yaw_cable_duties(&self, r: &Reference, e: &Estimate) -> MotorDuties {
        match self.gains.yaw_cable {
            YawCableComp::Off => self.idle,
            YawCableComp::Model => {
                let u = self
                    .gravity
                    .model()
                    .yaw_cable_thrust_n(e.state.theta_rad, r.psi_rad);
                if !u.is_finite() {
                    return self.idle;
                }
                // Only the yaw half of the split: the pitch pair starts from Γ(θ).
                let (left, right) = self.gravity.allocator().yaw_pair_duties(u);
                PerMotor {
                    left,
                    right,
                    ..self.idle
                }
            }
        }
    }
}

impl Controller for CfsfController {
    fn kind(&self) -> super::ControllerKind {
        super::ControllerKind::Cfsf
    }

    fn update(&mut self, _t_s: f64, r: &Reference, e: &Estimate, _dt_s: f64) -> MotorDuties {
        match self.raw_duties(r, e) {
            Some((d, _, _)) => allocator::finish(d, self.ceiling_pct),
            None => MotorDuties::zero(),
        }
    }

    fn reset(&mut self) {}

    fn set_config(&mut self, cfg: &ControllerSection) -> Result<(), ControlError> {
        if cfg.kind != ControllerKind::Cfsf {
            return Err(SettingError::new("kind", "not a cfsf configuration").into());
        }
        cfg.validate()?;
        if cfg.cfsf.gravity != self.gravity.source() {
            self.gravity = GravityComp::new(cfg.cfsf.gravity, self.gravity.model());
        }
        self.gains = cfg.cfsf.clone();
        self.ceiling_pct = cfg.duty_ceiling_pct;
        Ok(())
    }
}
