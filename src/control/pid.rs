//! Two opposing PIDs per axis (thesis §4.2, eq. 4.16/4.17; SPEC §6), no gravity compensation,
//! with output clamping and integrator anti-windup (beyond the thesis).
//!
//! The positive motor (down / left) runs on e = r − y, ė = ṙ − ẏ; the negative motor (up /
//! right) runs the same law on −e, −ė (eq. 4.17). Each output is in duty points above the
//! motor's dead-zone edge ("idle", where thrust starts), so a zero output means zero thrust.
//! Eq. 4.16 prints the derivative term as "+θ̇ dt"; we read it as K_D ė.
//!
//! Anti-windup (conditional integration + bound): a motor's integrator stops while its output
//! is saturated (above the ceiling or below idle) and the error would drive it further, and
//! while |e| is outside `integral_band_deg` (integral separation); it is also bounded to
//! ±`integral_limit_pct`.
//!
//! Must not: see the true state; allocate in `update`.

use super::allocator;
use super::signals::degree_signals;
use super::{ControlError, Controller, ControllerKind, ControllerSection};
use crate::error::SettingError;
use crate::estimation::Estimate;
use crate::model::Model;
use crate::propulsion::{MotorDuties, PerMotor};
use crate::trajectory::Reference;
use serde::{Deserialize, Serialize};

/// Gains of one motor's PID, degree units (SPEC §1).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PidMotorGains {
    /// K_P [% duty per deg].
    pub k_p_pct_per_deg: f64,
    /// K_I [% duty per deg·s].
    pub k_i_pct_per_deg_s: f64,
    /// K_D [% duty per deg/s].
    pub k_d_pct_per_dps: f64,
    /// Bound on the integral term [% duty].
    pub integral_limit_pct: f64,
    /// Integrate only while |e| ≤ this band [deg] (integral separation, part of the
    /// anti-windup: a large error is the P term's job).
    pub integral_band_deg: f64,
}

impl PidMotorGains {
    /// Check that every gain is finite and ≥ 0; the error's field is relative to this value.
    pub fn validate(&self) -> Result<(), SettingError> {
        for (n, v) in [
            ("k_p_pct_per_deg", self.k_p_pct_per_deg),
            ("k_i_pct_per_deg_s", self.k_i_pct_per_deg_s),
            ("k_d_pct_per_dps", self.k_d_pct_per_dps),
            ("integral_limit_pct", self.integral_limit_pct),
            ("integral_band_deg", self.integral_band_deg),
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

/// PID settings: gain sets for the pitch down motor, the pitch up motor and yaw.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PidGains {
    /// Pitch down motor (eq. 4.16).
    pub pitch_down: PidMotorGains,
    /// Pitch up motor (eq. 4.17).
    pub pitch_up: PidMotorGains,
    /// Both yaw motors.
    pub yaw: PidMotorGains,
    /// Integrator anti-windup on (default); off only to show what it prevents.
    pub anti_windup: bool,
}

impl Default for PidGains {
    fn default() -> Self {
        // Tuned on the default model (docs/control.md).
        Self {
            pitch_down: PidMotorGains {
                k_p_pct_per_deg: 0.19,
                k_i_pct_per_deg_s: 0.55,
                k_d_pct_per_dps: 0.075,
                integral_limit_pct: 15.0,
                integral_band_deg: 12.0,
            },
            pitch_up: PidMotorGains {
                k_p_pct_per_deg: 0.085,
                k_i_pct_per_deg_s: 0.45,
                k_d_pct_per_dps: 0.105,
                integral_limit_pct: 15.0,
                integral_band_deg: 8.0,
            },
            yaw: PidMotorGains {
                k_p_pct_per_deg: 0.35,
                k_i_pct_per_deg_s: 0.19,
                k_d_pct_per_dps: 0.23,
                integral_limit_pct: 10.0,
                integral_band_deg: 13.0,
            },
            anti_windup: true,
        }
    }
}

impl PidGains {
    /// Validate all gain sets; the error's field is relative to this value.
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

/// One motor's PID step: returns the output [% above idle] and updates the integral [%].
/// `span_pct` is the useful output range (ceiling − idle).
fn pid_step(
    g: &PidMotorGains,
    integral_pct: &mut f64,
    e_deg: f64,
    edot_dps: f64,
    dt_s: f64,
    span_pct: f64,
    anti_windup: bool,
) -> f64 {
    let pd = g.k_p_pct_per_deg * e_deg + g.k_d_pct_per_dps * edot_dps;
    let out = pd + *integral_pct;
    let di = g.k_i_pct_per_deg_s * e_deg * dt_s;
    let saturated_same_way = (out >= span_pct && di > 0.0) || (out <= 0.0 && di < 0.0);
    let outside_band = e_deg.abs() > g.integral_band_deg;
    if !(anti_windup && (saturated_same_way || outside_band)) {
        *integral_pct += di;
    }
    if anti_windup {
        let lim = g.integral_limit_pct;
        *integral_pct = integral_pct.clamp(-lim, lim);
    }
    pd + *integral_pct
}

/// The two-sided PID controller.
#[derive(Debug, Clone)]
pub struct PidController {
    gains: PidGains,
    idle: MotorDuties,
    ceiling_pct: f64,
    integral_pct: PerMotor<f64>,
}

impl PidController {
    /// New controller for a model.
    pub fn new(gains: PidGains, model: &Model, ceiling_pct: f64) -> Self {
        Self {
            gains,
            idle: allocator::Allocator::new(&model.propulsion).idle_pct(),
            ceiling_pct,
            integral_pct: PerMotor::splat(0.0),
        }
    }

    /// Integral terms [% duty] of the four PIDs.
    pub fn integrals_pct(&self) -> PerMotor<f64> {
        self.integral_pct
    }
}

impl Controller for PidController {
    fn kind(&self) -> super::ControllerKind {
        super::ControllerKind::Pid
    }

    fn update(&mut self, _t_s: f64, r: &Reference, e: &Estimate, dt_s: f64) -> MotorDuties {
        let Some(s) = degree_signals(r, e) else {
            return MotorDuties::zero();
        };
        if !(dt_s.is_finite() && dt_s >= 0.0) {
            return MotorDuties::zero();
        }
        let g = &self.gains;
        let aw = g.anti_windup;
        let c = self.ceiling_pct.min(100.0);
        let i = &mut self.integral_pct;
        let (ep, edp) = (s.pitch.e_deg, -s.pitch.v_dps);
        let (ey, edy) = (s.yaw.e_deg, -s.yaw.v_dps);
        let idle = self.idle;
        let d = PerMotor {
            // eq. 4.16
            down: idle.down
                + pid_step(&g.pitch_down, &mut i.down, ep, edp, dt_s, c - idle.down, aw),
            // eq. 4.17
            up: idle.up + pid_step(&g.pitch_up, &mut i.up, -ep, -edp, dt_s, c - idle.up, aw),
            left: idle.left + pid_step(&g.yaw, &mut i.left, ey, edy, dt_s, c - idle.left, aw),
            right: idle.right + pid_step(&g.yaw, &mut i.right, -ey, -edy, dt_s, c - idle.right, aw),
        };
        allocator::finish(d, self.ceiling_pct)
    }

    fn reset(&mut self) {
        self.integral_pct = PerMotor::splat(0.0);
    }

    fn set_config(&mut self, cfg: &ControllerSection) -> Result<(), ControlError> {
        if cfg.kind != ControllerKind::Pid {
            return Err(SettingError::new("kind", "not a pid configuration").into());
        }
        cfg.validate()?;
        self.gains = cfg.pid.clone();
        self.ceiling_pct = cfg.duty_ceiling_pct;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn integrator_stops_while_saturated_in_the_error_direction() {
        let g = PidMotorGains {
            k_p_pct_per_deg: 1.0,
            k_i_pct_per_deg_s: 1.0,
            k_d_pct_per_dps: 0.0,
            integral_limit_pct: 100.0,
            integral_band_deg: 1000.0,
        };
        let mut i = 0.0;
        for _ in 0..1000 {
            pid_step(&g, &mut i, 40.0, 0.0, 0.01, 20.0, true);
        }
        assert_eq!(i, 0.0, "P alone saturates: the integral must not grow");
        let mut i = 0.0;
        for _ in 0..1000 {
            pid_step(&g, &mut i, 40.0, 0.0, 0.01, 20.0, false);
        }
        assert!(i > 300.0, "without anti-windup it winds up ({i})");
    }
}
