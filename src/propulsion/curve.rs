//! A motor's static curve: duty → steady speed, speed → current, and the thrust coefficient.

use crate::units::rpm_to_rad_s;
use serde::{Deserialize, Serialize};

/// Why a motor curve is invalid.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CurveError {
    /// The curve's arrays differ in length or have fewer than two points.
    #[error("curve needs at least two points and equal-length arrays (duty {duty}, speed {speed}, current {current})")]
    Shape {
        /// Number of duty points.
        duty: usize,
        /// Number of speed points.
        speed: usize,
        /// Number of current points.
        current: usize,
    },
    /// A value is NaN or infinite.
    #[error("non-finite value in {field}[{index}]")]
    NonFinite {
        /// Which array.
        field: &'static str,
        /// Index in it.
        index: usize,
    },
    /// Duties or speeds are not increasing.
    #[error("{field} must be strictly increasing (index {index})")]
    NotIncreasing {
        /// Which array.
        field: &'static str,
        /// First index that breaks the order.
        index: usize,
    },
    /// Negative thrust coefficient.
    #[error("thrust coefficient must be > 0, got {0}")]
    BadThrustCoefficient(f64),
}

/// Static curve of one motor + propeller + ESC, SPEC §3.
///
/// The first point is the dead-zone edge (speed 0): below it the motor does not spin; beyond
/// the last point the speed is flat (saturation).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MotorCurve {
    /// Duty points [%], strictly increasing.
    pub duty_pct: Vec<f64>,
    /// Steady speed at each duty point [rpm], strictly increasing.
    pub speed_rpm: Vec<f64>,
    /// Current draw at 12 V at each point [A].
    pub current_a: Vec<f64>,
    /// Measured steady thrust at each point [N] (the curve is data-driven: steady thrust is
    /// interpolated from it, SPEC §3).
    pub thrust_n: Vec<f64>,
    /// Thrust coefficient k_T = C_T ρ A R² [N/(rad/s)²], eq. 3.26.
    pub k_thrust_n_s2: f64,
}

fn interp(xs: &[f64], ys: &[f64], x: f64) -> f64 {
    // Flat outside the table; linear inside (tables are short: a linear scan is fine and it is
    // only called per control tick).
    let n = xs.len();
    if n == 0 {
        return 0.0;
    }
    if x <= xs[0] {
        return ys[0];
    }
    if x >= xs[n - 1] {
        return ys[n - 1];
    }
    for i in 1..n {
        if x <= xs[i] {
            let f = (x - xs[i - 1]) / (xs[i] - xs[i - 1]);
            return ys[i - 1] + f * (ys[i] - ys[i - 1]);
        }
    }
    ys[n - 1]
}

impl MotorCurve {
    /// Check shape, finiteness and monotonicity.
    pub fn validate(&self) -> Result<(), CurveError> {
        let (a, b, c) = (
            self.duty_pct.len(),
            self.speed_rpm.len(),
            self.current_a.len(),
        );
        if a < 2 || a != b || a != c || a != self.thrust_n.len() {
            return Err(CurveError::Shape {
                duty: a,
                speed: b,
                current: c,
            });
        }
        for (field, v) in [
            ("duty_pct", &self.duty_pct),
            ("speed_rpm", &self.speed_rpm),
            ("current_a", &self.current_a),
            ("thrust_n", &self.thrust_n),
        ] {
            if let Some(i) = v.iter().position(|x| !x.is_finite()) {
                return Err(CurveError::NonFinite { field, index: i });
            }
        }
        for (field, v) in [("duty_pct", &self.duty_pct), ("speed_rpm", &self.speed_rpm)] {
            if let Some(i) = (1..v.len()).find(|&i| v[i] <= v[i - 1]) {
                return Err(CurveError::NotIncreasing { field, index: i });
            }
        }
        if !(self.k_thrust_n_s2.is_finite() && self.k_thrust_n_s2 > 0.0) {
            return Err(CurveError::BadThrustCoefficient(self.k_thrust_n_s2));
        }
        Ok(())
    }

    /// Duty below which the motor does not spin (ESC dead zone) [%].
    pub fn dead_zone_pct(&self) -> f64 {
        self.duty_pct.first().copied().unwrap_or(50.0)
    }

    /// Steady motor speed for a duty [rad/s] (piecewise linear through the table).
    pub fn steady_speed_rad_s(&self, duty_pct: f64) -> f64 {
        if !duty_pct.is_finite() {
            return 0.0;
        }
        rpm_to_rad_s(interp(&self.duty_pct, &self.speed_rpm, duty_pct))
    }

    /// Current draw [A] at a motor speed [rad/s].
    pub fn current_at_speed_a(&self, w_rad_s: f64) -> f64 {
        let rpm = crate::units::rad_s_to_rpm(w_rad_s.max(0.0));
        interp(&self.speed_rpm, &self.current_a, rpm)
    }

    /// Steady thrust for a duty [N] (interpolated from the measured thrusts).
    pub fn steady_thrust_n(&self, duty_pct: f64) -> f64 {
        if !duty_pct.is_finite() {
            return 0.0;
        }
        interp(&self.duty_pct, &self.thrust_n, duty_pct).max(0.0)
    }

    /// Local thrust coefficient T_ss/ω_ss² for a duty [N/(rad/s)²]: used for the whole control
    /// tick so the steady thrust matches the table exactly while the motor lag shapes the
    /// transient, with no table search inside the integrator. Falls back to the fitted k_T.
    pub fn local_k_thrust(&self, duty_pct: f64) -> f64 {
        let w = self.steady_speed_rad_s(duty_pct);
        if w > 1.0 {
            self.steady_thrust_n(duty_pct) / (w * w)
        } else {
            // Below the first measured point the table has no thrust: T = k_T ω².
            let w1 = rpm_to_rad_s(self.speed_rpm.get(1).copied().unwrap_or(0.0));
            let t1 = self.thrust_n.get(1).copied().unwrap_or(0.0);
            if w1 > 1.0 {
                t1 / (w1 * w1)
            } else {
                self.k_thrust_n_s2
            }
        }
    }

    /// Thrust coefficient C_T of eq. 3.26 for air density ρ [kg/m³] and prop radius R [m].
    pub fn c_t(&self, rho: f64, radius_m: f64) -> f64 {
        let area = std::f64::consts::PI * radius_m * radius_m;
        self.k_thrust_n_s2 / (rho * area * radius_m * radius_m)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn curve() -> MotorCurve {
        MotorCurve {
            duty_pct: vec![51.0, 60.0, 70.0],
            speed_rpm: vec![0.0, 9000.0, 14000.0],
            current_a: vec![0.0, 3.0, 10.0],
            thrust_n: vec![0.0, 1.2, 3.0],
            k_thrust_n_s2: 1.4e-6,
        }
    }

    #[test]
    fn dead_zone_and_saturation_are_flat() {
        let c = curve();
        assert_eq!(c.steady_speed_rad_s(40.0), 0.0);
        assert_eq!(c.steady_speed_rad_s(51.0), 0.0);
        let top = c.steady_speed_rad_s(70.0);
        assert_eq!(c.steady_speed_rad_s(90.0), top);
        let mid = c.steady_speed_rad_s(65.0);
        assert!((crate::units::rad_s_to_rpm(mid) - 11500.0).abs() < 1e-9);
    }

    #[test]
    fn validation_rejects_non_monotone_and_nan() {
        let mut c = curve();
        c.speed_rpm[2] = 100.0;
        assert!(matches!(
            c.validate(),
            Err(CurveError::NotIncreasing {
                field: "speed_rpm",
                index: 2
            })
        ));
        let mut c = curve();
        c.current_a[1] = f64::NAN;
        assert!(matches!(
            c.validate(),
            Err(CurveError::NonFinite {
                field: "current_a",
                index: 1
            })
        ));
        assert!(curve().validate().is_ok());
    }
}
