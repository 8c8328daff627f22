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

/// Where x falls in a table's abscissae: what [`interp`] needs to evaluate any ordinate
/// column at x (found once, used for several columns over the same abscissae).
#[derive(Debug, Clone, Copy, PartialEq)]
enum Segment {
    /// The table is empty.
    Empty,
    /// At or before the first point (the curve is flat there).
    First,
    /// At or past the last point (flat).
    Last,
    /// Inside segment `i − 1 … i`, at fraction `f` of it.
    Inside(usize, f64),
}

/// The [`Segment`] of x in `xs` (strictly increasing).
#[inline]
fn locate(xs: &[f64], x: f64) -> Segment {
    // Tables are short: a linear scan is fine and it is only called per control tick.
    let n = xs.len();
    if n == 0 {
        return Segment::Empty;
    }
    if x <= xs[0] {
        return Segment::First;
    }
    if x >= xs[n - 1] {
        return Segment::Last;
    }
    for i in 1..n {
        if x <= xs[i] {
            return Segment::Inside(i, (x - xs[i - 1]) / (xs[i] - xs[i - 1]));
        }
    }
    Segment::Last
}

/// The ordinates `ys` at a located x (linear inside the table, flat outside).
#[inline]
fn at(seg: Segment, ys: &[f64]) -> f64 {
    match seg {
        Segment::Empty => 0.0,
        Segment::First => ys[0],
        Segment::Last => ys[ys.len() - 1],
        Segment::Inside(i, f) => ys[i - 1] + f * (ys[i] - ys[i - 1]),
    }
}

fn interp(xs: &[f64], ys: &[f64], x: f64) -> f64 {
    at(locate(xs, x), ys)
}

/// Slope of [`interp`] at x: that of the segment `interp` uses there (x = xs[i] belongs to
/// the segment ending at xs[i]), 0 outside the table where the curve is flat.
fn interp_slope(xs: &[f64], ys: &[f64], x: f64) -> f64 {
    let n = xs.len();
    if n < 2 || !(x > xs[0] && x < xs[n - 1]) {
        return 0.0;
    }
    for i in 1..n {
        if x <= xs[i] {
            return (ys[i] - ys[i - 1]) / (xs[i] - xs[i - 1]);
        }
    }
    0.0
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

    /// d(steady speed)/d(duty) at a duty [rad/s per %]: the slope of the table segment the
    /// duty falls in (0 in the dead zone and past saturation, where the curve is flat).
    pub fn steady_speed_slope_rad_s_per_pct(&self, duty_pct: f64) -> f64 {
        if !duty_pct.is_finite() {
            return 0.0;
        }
        rpm_to_rad_s(interp_slope(&self.duty_pct, &self.speed_rpm, duty_pct))
    }

    /// d(steady thrust)/d(duty) at a duty [N per %] (segment slope, as for the speed).
    pub fn steady_thrust_slope_n_per_pct(&self, duty_pct: f64) -> f64 {
        if !duty_pct.is_finite() || interp(&self.duty_pct, &self.thrust_n, duty_pct) <= 0.0 {
            return 0.0;
        }
        interp_slope(&self.duty_pct, &self.thrust_n, duty_pct)
    }

    /// d/d(duty) of [`MotorCurve::local_k_thrust`] [N/(rad/s)² per %]: with k = T/ω²,
    /// k' = T'/ω² − 2 T ω'/ω³ (0 on the fallback branch, where k is constant).
    pub fn local_k_thrust_slope(&self, duty_pct: f64) -> f64 {
        let w = self.steady_speed_rad_s(duty_pct);
        if w > 1.0 {
            let t = self.steady_thrust_n(duty_pct);
            let dt = self.steady_thrust_slope_n_per_pct(duty_pct);
            let dw = self.steady_speed_slope_rad_s_per_pct(duty_pct);
            dt / (w * w) - 2.0 * t * dw / (w * w * w)
        } else {
            0.0
        }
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
        self.target(duty_pct).1
    }

    /// The ESC target at a duty: (steady speed [rad/s], local thrust coefficient
    /// [N/(rad/s)²]), exactly [`MotorCurve::steady_speed_rad_s`] and
    /// [`MotorCurve::local_k_thrust`] with the table searched once (the control tick's lookup).
    pub fn target(&self, duty_pct: f64) -> (f64, f64) {
        if !duty_pct.is_finite() {
            return (0.0, self.k_below_table());
        }
        let seg = locate(&self.duty_pct, duty_pct);
        let w = rpm_to_rad_s(at(seg, &self.speed_rpm));
        if w > 1.0 {
            (w, at(seg, &self.thrust_n).max(0.0) / (w * w))
        } else {
            (w, self.k_below_table())
        }
    }

    /// The thrust coefficient below the first measured point, where the table has no thrust.
    fn k_below_table(&self) -> f64 {
        // T = k_T ω² with k from the first point that has a thrust.
        let w1 = rpm_to_rad_s(self.speed_rpm.get(1).copied().unwrap_or(0.0));
        let t1 = self.thrust_n.get(1).copied().unwrap_or(0.0);
        if w1 > 1.0 {
            t1 / (w1 * w1)
        } else {
            self.k_thrust_n_s2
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
    fn the_tick_lookup_gives_the_steady_speed_and_thrust_coefficient_bit_for_bit() {
        let c = curve();
        let w1 = rpm_to_rad_s(9000.0);
        for d in [
            f64::NAN,
            -5.0,
            40.0,
            51.0,
            51.5,
            55.0,
            60.0,
            64.2,
            70.0,
            85.0,
        ] {
            let (w, k) = c.target(d);
            assert_eq!(
                w.to_bits(),
                c.steady_speed_rad_s(d).to_bits(),
                "speed at {d}"
            );
            let want = if w > 1.0 {
                c.steady_thrust_n(d) / (w * w)
            } else {
                1.2 / (w1 * w1)
            };
            assert_eq!(k.to_bits(), want.to_bits(), "k at {d}");
        }
    }

    #[test]
    fn curve_slopes_match_central_differences_inside_a_segment() {
        let c = curve();
        for d in [53.0, 58.5, 61.0, 66.6] {
            let h = 1e-6;
            let fd = |f: &dyn Fn(f64) -> f64| (f(d + h) - f(d - h)) / (2.0 * h);
            let ds = fd(&|x| c.steady_speed_rad_s(x));
            let dt = fd(&|x| c.steady_thrust_n(x));
            let dk = fd(&|x| c.local_k_thrust(x));
            assert!((c.steady_speed_slope_rad_s_per_pct(d) - ds).abs() < 1e-5 * ds.abs());
            assert!((c.steady_thrust_slope_n_per_pct(d) - dt).abs() < 1e-6 * dt.abs());
            assert!((c.local_k_thrust_slope(d) - dk).abs() < 1e-5 * dk.abs().max(1e-12));
        }
        assert_eq!(c.steady_speed_slope_rad_s_per_pct(40.0), 0.0, "dead zone");
        assert_eq!(c.steady_speed_slope_rad_s_per_pct(51.0), 0.0, "its edge");
        assert_eq!(c.steady_thrust_slope_n_per_pct(80.0), 0.0, "saturation");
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
