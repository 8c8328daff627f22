//! Propulsion: duty → throttle → steady motor speed → first-order lag → thrust and current
//! (SPEC §3). Per-motor and data-driven: every curve comes from a static-test table.
//!
//! Must not: know about body dynamics or control.

mod curve;

pub use curve::{CurveError, MotorCurve};

use serde::{Deserialize, Serialize};

/// One value per motor, named as SPEC §1 names them.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PerMotor<T> {
    /// Pitch "down" motor: blows downward, raises the main-beam end (+θ torque).
    pub down: T,
    /// Pitch "up" motor: pushes the main-beam end down (−θ torque).
    pub up: T,
    /// Yaw "left" motor: produces +ψ torque.
    pub left: T,
    /// Yaw "right" motor: produces −ψ torque.
    pub right: T,
}

impl<T: Copy> PerMotor<T> {
    /// The same value on all four motors.
    pub fn splat(v: T) -> Self {
        Self {
            down: v,
            up: v,
            left: v,
            right: v,
        }
    }
    /// Apply `f` to every motor.
    pub fn map<U>(self, mut f: impl FnMut(T) -> U) -> PerMotor<U> {
        PerMotor {
            down: f(self.down),
            up: f(self.up),
            left: f(self.left),
            right: f(self.right),
        }
    }
    /// Combine two per-motor values motor by motor.
    pub fn zip_with<U: Copy, V>(self, o: PerMotor<U>, mut f: impl FnMut(T, U) -> V) -> PerMotor<V> {
        PerMotor {
            down: f(self.down, o.down),
            up: f(self.up, o.up),
            left: f(self.left, o.left),
            right: f(self.right, o.right),
        }
    }
    /// Values in the fixed order down, up, left, right (for CSV columns and loops).
    pub fn to_array(self) -> [T; 4] {
        [self.down, self.up, self.left, self.right]
    }
    /// Build from the fixed order down, up, left, right.
    pub fn from_array(a: [T; 4]) -> Self {
        Self {
            down: a[0],
            up: a[1],
            left: a[2],
            right: a[3],
        }
    }
}

/// Motor names in the fixed column order.
pub const MOTOR_NAMES: [&str; 4] = ["down", "up", "left", "right"];

/// ESC duty cycles [%], 50 % = zero throttle, 100 % = full throttle.
pub type MotorDuties = PerMotor<f64>;

impl MotorDuties {
    /// All four motors at 0 % duty (no pulse: motors stopped).
    pub fn zero() -> Self {
        Self::splat(0.0)
    }
    /// True when all four duties are finite numbers.
    pub fn is_finite(&self) -> bool {
        self.to_array().iter().all(|d| d.is_finite())
    }
    /// Clamp every duty to [0, min(ceiling, 100)] %; non-finite duties become 0 (motor off).
    pub fn clamped(self, ceiling_pct: f64) -> Self {
        let hi = ceiling_pct.clamp(0.0, 100.0);
        self.map(|d| if d.is_finite() { d.clamp(0.0, hi) } else { 0.0 })
    }
}

/// ESC throttle from duty, SPEC §3: τ = clamp((d − 50)/50, 0, 1).
#[inline]
pub fn throttle_from_duty(duty_pct: f64) -> f64 {
    ((duty_pct - 50.0) / 50.0).clamp(0.0, 1.0)
}

/// The four motor curves plus the shared motor time constant.
#[derive(Debug, Clone, PartialEq)]
pub struct Propulsion {
    /// Per-motor static curves.
    pub curves: PerMotor<MotorCurve>,
    /// First-order lag time constant of motor speed τ_m [s].
    pub tau_m_s: f64,
}

impl Propulsion {
    /// Steady-state motor speeds [rad/s] for the commanded duties (table lookup; called once
    /// per control tick, never inside the integrator).
    pub fn steady_speeds_rad_s(&self, duties: &MotorDuties) -> PerMotor<f64> {
        PerMotor {
            down: self.curves.down.steady_speed_rad_s(duties.down),
            up: self.curves.up.steady_speed_rad_s(duties.up),
            left: self.curves.left.steady_speed_rad_s(duties.left),
            right: self.curves.right.steady_speed_rad_s(duties.right),
        }
    }
    /// The ESC targets for a duty command: steady speeds [rad/s] and local thrust coefficients
    /// (one table lookup per control tick, never inside the integrator).
    pub fn command(&self, duties: &MotorDuties) -> MotorCommand {
        let c = &self.curves;
        let target = PerMotor {
            down: c.down.target(duties.down),
            up: c.up.target(duties.up),
            left: c.left.target(duties.left),
            right: c.right.target(duties.right),
        };
        MotorCommand {
            w_ss_rad_s: target.map(|t| t.0),
            k_thrust: target.map(|t| t.1),
        }
    }
}

/// What the ESCs drive towards during one control tick.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct MotorCommand {
    /// Steady motor speeds [rad/s].
    pub w_ss_rad_s: PerMotor<f64>,
    /// Thrust coefficients T = k ω² in force for this tick [N/(rad/s)²] (eq. 3.26).
    pub k_thrust: PerMotor<f64>,
}

impl MotorCommand {
    /// Thrusts [N] at motor speeds `w`, eq. 3.26: T = C_T ρ A (ωR)² = k ω².
    #[inline]
    pub fn thrusts_n(&self, w: &PerMotor<f64>) -> PerMotor<f64> {
        let k = &self.k_thrust;
        PerMotor {
            down: k.down * w.down * w.down,
            up: k.up * w.up * w.up,
            left: k.left * w.left * w.left,
            right: k.right * w.right * w.right,
        }
    }
}

impl Propulsion {
    /// Current draw [A] at 12 V of each motor at the given speeds (Table 3.2 current column).
    pub fn currents_a(&self, w: &PerMotor<f64>) -> PerMotor<f64> {
        PerMotor {
            down: self.curves.down.current_at_speed_a(w.down),
            up: self.curves.up.current_at_speed_a(w.up),
            left: self.curves.left.current_at_speed_a(w.left),
            right: self.curves.right.current_at_speed_a(w.right),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn clamp_keeps_duties_inside_ceiling_and_zeroes_nan() {
        let d = MotorDuties {
            down: 80.0,
            up: -3.0,
            left: f64::NAN,
            right: 60.0,
        }
        .clamped(74.0);
        assert_eq!(
            d,
            MotorDuties {
                down: 74.0,
                up: 0.0,
                left: 0.0,
                right: 60.0
            }
        );
    }

    #[test]
    fn throttle_maps_50_to_0_and_100_to_1() {
        assert_eq!(throttle_from_duty(50.0), 0.0);
        assert_eq!(throttle_from_duty(40.0), 0.0);
        assert_eq!(throttle_from_duty(75.0), 0.5);
        assert_eq!(throttle_from_duty(120.0), 1.0);
    }
}
