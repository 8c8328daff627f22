//! Gravity compensation Γ(θ) (thesis §3.8, used by eq. 4.3 and 4.8): the duties of the two
//! pitch motors that hold the beam still at θ with no feedback.
//!
//! Two sources:
//! - `model` (default): refitted from the program's own identified model, exactly: the static
//!   balance l_m U + M_g(θ) + M_cable,θ(θ) = 0 gives the net thrust U(θ)
//!   ([`Model::hover_thrust_n`]); a positive U goes to the down motor through the inverse of
//!   its thrust curve, a negative one to the up motor, and the other motor idles at its
//!   dead-zone edge (zero thrust, so any duty added on top becomes thrust at once).
//! - `thesis`: the printed polynomials eq. 3.34 (up motor) and eq. 3.35 (down motor), θ in
//!   degrees. Eq. 3.35 is printed with two θ³ terms; the second is read as θ² (−0.002 θ²),
//!   which is what reproduces Table 3.4 (52 % ↔ 19°).
//!
//! Must not: hold memory, see the true state.

use super::allocator::Allocator;
use crate::model::Model;
use serde::{Deserialize, Serialize};

/// Where Γ(θ) comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum GravityCompSource {
    /// Exact inversion of the identified static balance (see module doc).
    #[default]
    Model,
    /// Thesis polynomials eq. 3.34 / 3.35.
    Thesis,
    /// No compensation: both motors idle at their dead-zone edges.
    Off,
}

/// Γ(θ) for both pitch motors.
#[derive(Debug, Clone, PartialEq)]
pub struct GravityComp {
    source: GravityCompSource,
    model: Model,
    allocator: Allocator,
}

/// Duties of the two pitch motors [%].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PitchDuties {
    /// Down motor [%].
    pub down_pct: f64,
    /// Up motor [%].
    pub up_pct: f64,
}

/// Thesis eq. 3.34: up-motor throttle [%] holding θ [deg].
pub fn thesis_up_pct(theta_deg: f64) -> f64 {
    let t = theta_deg;
    -0.00002 * t * t * t - 0.0038 * t * t - 0.2634 * t + 49.475
}

/// Thesis eq. 3.35 (second θ³ read as θ²): down-motor throttle [%] holding θ [deg].
pub fn thesis_down_pct(theta_deg: f64) -> f64 {
    let t = theta_deg;
    0.00001 * t * t * t - 0.002 * t * t + 0.1502 * t + 49.797
}

impl GravityComp {
    /// Build for a model (the allocator's inverse curves come from the same model).
    pub fn new(source: GravityCompSource, model: &Model) -> Self {
        Self {
            source,
            model: model.clone(),
            allocator: Allocator::new(&model.propulsion),
        }
    }

    /// The configured source.
    pub fn source(&self) -> GravityCompSource {
        self.source
    }

    /// Γ(θ) for the down and up motors, θ [rad]. Non-finite θ ⇒ both 0 (stopped).
    pub fn pitch_duties(&self, theta_rad: f64) -> PitchDuties {
        if !theta_rad.is_finite() {
            return PitchDuties {
                down_pct: 0.0,
                up_pct: 0.0,
            };
        }
        let inv = &self.allocator.inverse;
        match self.source {
            GravityCompSource::Model => {
                let u = self.model.hover_thrust_n(theta_rad);
                let d = self.allocator.net_thrust_to_duties(u, 0.0);
                PitchDuties {
                    down_pct: d.down,
                    up_pct: d.up,
                }
            }
            GravityCompSource::Thesis => {
                let deg = theta_rad.to_degrees();
                PitchDuties {
                    down_pct: thesis_down_pct(deg),
                    up_pct: thesis_up_pct(deg),
                }
            }
            GravityCompSource::Off => PitchDuties {
                down_pct: inv.down.idle_pct(),
                up_pct: inv.up.idle_pct(),
            },
        }
    }

    /// The model Γ(θ) was built from.
    pub fn model(&self) -> &Model {
        &self.model
    }

    /// The allocator built from the same model.
    pub fn allocator(&self) -> &Allocator {
        &self.allocator
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn model() -> Model {
        Model::from_params(&crate::control::test_params(), false)
    }

    #[test]
    fn model_compensation_holds_the_beam_still() {
        let m = model();
        let g = GravityComp::new(GravityCompSource::Model, &m);
        for deg in [-60.0, -20.0, -2.0, 0.0, 5.0, 20.0, 45.0] {
            let th = f64::to_radians(deg);
            let d = g.pitch_duties(th);
            let c = &m.propulsion.curves;
            let u = c.down.steady_thrust_n(d.down_pct) - c.up.steady_thrust_n(d.up_pct);
            let net = m.l_m * u + m.gravity_moment_nm(th) + m.cable_pitch_nm(th);
            assert!(net.abs() < 1e-9, "{deg}°: residual {net} N·m");
        }
    }

    #[test]
    fn thesis_polynomials_reproduce_table_3_4_points() {
        // Table 3.4: down 52 % holds 19.1°, up 54 % holds −25.2° (fit error of a few %).
        assert!((thesis_down_pct(19.145) - 52.0).abs() < 0.3);
        assert!((thesis_up_pct(-25.18) - 54.0).abs() < 0.3);
    }

    #[test]
    fn nan_angle_gives_stopped_motors() {
        let g = GravityComp::new(GravityCompSource::Model, &model());
        assert_eq!(g.pitch_duties(f64::NAN).down_pct, 0.0);
    }
}
