//! The logarithmic (exponential) chirp excitation of a frequency-response measurement (issue
//! 14 item 2): a sine whose frequency rises exponentially from f0 to f1 over the duration,
//! added either to one axis's reference or to one motor's duty after the controller.
//!
//! With τ = t − t_start ∈ [0, T) and k = ln(f1/f0)/T:
//!
//! ```text
//! f(τ) = f0 e^{kτ}                      instantaneous frequency [Hz]
//! φ(τ) = 2π f0 (e^{kτ} − 1) / k          phase [rad], φ' = 2π f(τ)
//! c(τ) = A sin φ(τ),   ċ(τ) = A 2π f(τ) cos φ(τ)
//! ```
//!
//! Zero outside [t_start, t_start + T). A reference chirp adds c to the reference angle and
//! ċ to its rate (as any trajectory gives value and rate); an output chirp adds c [% duty] to
//! the chosen motor's duty, and the duty clamp ([0, ceiling]) is applied again after it
//! (`stage`). Scenario files give the reference amplitude in degrees (`amplitude_deg`), the
//! output amplitude in duty points (`amplitude_pct`); exactly one of the two, matching
//! `inject`.
//!
//! Must not: feed back on the plant state, or be evaluated with unvalidated settings.

use super::Axis;
use crate::error::SettingError;
use crate::units::deg_to_rad;
use serde::{Deserialize, Serialize};

/// Largest reference amplitude a chirp may have [deg].
pub const MAX_REFERENCE_AMPLITUDE_DEG: f64 = 30.0;
/// Largest output amplitude a chirp may have [% duty].
pub const MAX_OUTPUT_AMPLITUDE_PCT: f64 = 25.0;

/// Where the chirp enters the loop.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum Injection {
    /// Added to the axis's reference (value and rate).
    #[default]
    Reference,
    /// Added to one motor's duty after the controller (before the clamp).
    Output,
}

impl Injection {
    /// Name as in scenario files and on the command line.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Reference => "reference",
            Self::Output => "output",
        }
    }
}

/// One motor, named as SPEC §1 names them.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Motor {
    /// Pitch down motor (+θ torque).
    Down,
    /// Pitch up motor (−θ torque).
    Up,
    /// Yaw left motor (+ψ torque).
    Left,
    /// Yaw right motor (−ψ torque).
    Right,
}

impl Motor {
    /// Index in the fixed order down, up, left, right ([`crate::propulsion::PerMotor::to_array`]).
    pub fn index(self) -> usize {
        match self {
            Self::Down => 0,
            Self::Up => 1,
            Self::Left => 2,
            Self::Right => 3,
        }
    }
    /// The axis the motor drives.
    pub fn axis(self) -> Axis {
        match self {
            Self::Down | Self::Up => Axis::Pitch,
            Self::Left | Self::Right => Axis::Yaw,
        }
    }
    /// The motor of an axis that makes positive torque (down, left).
    pub fn positive(axis: Axis) -> Self {
        match axis {
            Axis::Pitch => Self::Down,
            Axis::Yaw => Self::Left,
        }
    }
    /// The motor of an axis that makes negative torque (up, right).
    pub fn negative(axis: Axis) -> Self {
        match axis {
            Axis::Pitch => Self::Up,
            Axis::Yaw => Self::Right,
        }
    }
    /// Name as in scenario files.
    pub fn as_str(self) -> &'static str {
        crate::propulsion::MOTOR_NAMES[self.index()]
    }
}

/// A logarithmic chirp (see the module doc), as a scenario's `[chirp]` table.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Chirp {
    /// The axis excited (and measured).
    pub axis: Axis,
    /// Where the chirp enters (default: the reference).
    #[serde(default)]
    pub inject: Injection,
    /// Output injection: the motor whose duty gets the chirp (default: the axis's positive
    /// motor, down / left). Not allowed with reference injection.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub motor: Option<Motor>,
    /// Start frequency f0 [Hz].
    pub f0_hz: f64,
    /// End frequency f1 [Hz] (> f0, below the control rate's Nyquist frequency).
    pub f1_hz: f64,
    /// Reference injection: amplitude A [deg].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub amplitude_deg: Option<f64>,
    /// Output injection: amplitude A [% duty].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub amplitude_pct: Option<f64>,
    /// Sweep duration T [s].
    pub duration_s: f64,
    /// Start time of the sweep [s] (default 0), on the scenario's clock.
    #[serde(default)]
    pub start_s: f64,
}

impl Chirp {
    /// Check every number; the error's field is relative to the `[chirp]` table.
    pub fn validate(&self) -> Result<(), SettingError> {
        let positive = |n: &str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(SettingError::new(
                    n,
                    format!("must be a finite number > 0, got {v}"),
                ))
            }
        };
        positive("f0_hz", self.f0_hz)?;
        positive("f1_hz", self.f1_hz)?;
        if self.f1_hz <= self.f0_hz {
            return Err(SettingError::new(
                "f1_hz",
                format!(
                    "must be above f0_hz ({} Hz), got {} Hz",
                    self.f0_hz, self.f1_hz
                ),
            ));
        }
        positive("duration_s", self.duration_s)?;
        if !(self.start_s.is_finite() && self.start_s >= 0.0) {
            return Err(SettingError::new(
                "start_s",
                format!("must be a finite time ≥ 0 s, got {}", self.start_s),
            ));
        }
        match self.inject {
            Injection::Reference => {
                if self.amplitude_pct.is_some() {
                    return Err(SettingError::new(
                        "amplitude_pct",
                        "is the output chirp's amplitude; a reference chirp takes amplitude_deg",
                    ));
                }
                if self.motor.is_some() {
                    return Err(SettingError::new(
                        "motor",
                        "only an output chirp (inject = \"output\") names a motor",
                    ));
                }
                let a = self.amplitude_deg.ok_or_else(|| {
                    SettingError::new("amplitude_deg", "is required with inject = \"reference\"")
                })?;
                bounded("amplitude_deg", a, MAX_REFERENCE_AMPLITUDE_DEG, "°")
            }
            Injection::Output => {
                if self.amplitude_deg.is_some() {
                    return Err(SettingError::new(
                        "amplitude_deg",
                        "is the reference chirp's amplitude; an output chirp takes amplitude_pct",
                    ));
                }
                if let Some(m) = self.motor {
                    if m.axis() != self.axis {
                        return Err(SettingError::new(
                            "motor",
                            format!(
                                "motor `{}` does not drive the {} axis",
                                m.as_str(),
                                match self.axis {
                                    Axis::Pitch => "pitch",
                                    Axis::Yaw => "yaw",
                                }
                            ),
                        ));
                    }
                }
                let a = self.amplitude_pct.ok_or_else(|| {
                    SettingError::new("amplitude_pct", "is required with inject = \"output\"")
                })?;
                bounded("amplitude_pct", a, MAX_OUTPUT_AMPLITUDE_PCT, " %")
            }
        }
    }

    /// [`Self::validate`], and the sweep's end below the Nyquist frequency of a loop running
    /// at `control_hz` (the chirp is sampled at the control rate).
    pub fn validate_for_rate(&self, control_hz: f64) -> Result<(), SettingError> {
        self.validate()?;
        let nyquist_hz = 0.5 * control_hz;
        if self.f1_hz >= nyquist_hz {
            return Err(SettingError::new(
                "f1_hz",
                format!(
                    "must be below the control rate's Nyquist frequency ({nyquist_hz} Hz), got {} Hz",
                    self.f1_hz
                ),
            ));
        }
        Ok(())
    }

    /// The amplitude in loop units: [rad] for a reference chirp, [% duty] for an output one.
    pub fn amplitude(&self) -> f64 {
        match self.inject {
            Injection::Reference => deg_to_rad(self.amplitude_deg.unwrap_or(0.0)),
            Injection::Output => self.amplitude_pct.unwrap_or(0.0),
        }
    }

    /// The motor an output chirp drives (the axis's positive motor unless one is named).
    pub fn motor(&self) -> Motor {
        self.motor.unwrap_or(Motor::positive(self.axis))
    }

    /// End of the sweep [s].
    pub fn end_s(&self) -> f64 {
        self.start_s + self.duration_s
    }

    /// Whether the sweep runs at `t_s` (start ≤ t < end).
    pub fn active(&self, t_s: f64) -> bool {
        t_s >= self.start_s && t_s < self.end_s()
    }

    /// Instantaneous frequency f(τ) [Hz] at `t_s` (0 outside the sweep).
    pub fn frequency_hz(&self, t_s: f64) -> f64 {
        if !self.active(t_s) {
            return 0.0;
        }
        let k = (self.f1_hz / self.f0_hz).ln() / self.duration_s;
        self.f0_hz * (k * (t_s - self.start_s)).exp()
    }

    /// Value c and rate ċ at `t_s` in loop units (rad and rad/s, or % and %/s); zero outside
    /// the sweep (module doc).
    pub fn eval(&self, t_s: f64) -> (f64, f64) {
        if !self.active(t_s) {
            return (0.0, 0.0);
        }
        let tau = t_s - self.start_s;
        let k = (self.f1_hz / self.f0_hz).ln() / self.duration_s;
        let growth = (k * tau).exp();
        let phase = std::f64::consts::TAU * self.f0_hz * (growth - 1.0) / k;
        let (s, c) = phase.sin_cos();
        let a = self.amplitude();
        (a * s, a * std::f64::consts::TAU * self.f0_hz * growth * c)
    }
}

fn bounded(field: &str, v: f64, max: f64, unit: &str) -> Result<(), SettingError> {
    if v.is_finite() && v > 0.0 && v <= max {
        Ok(())
    } else {
        Err(SettingError::new(
            field,
            format!("must be a finite amplitude in (0, {max}]{unit}, got {v}"),
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn chirp() -> Chirp {
        Chirp {
            axis: Axis::Pitch,
            inject: Injection::Reference,
            motor: None,
            f0_hz: 0.2,
            f1_hz: 20.0,
            amplitude_deg: Some(2.0),
            amplitude_pct: None,
            duration_s: 30.0,
            start_s: 1.0,
        }
    }

    #[test]
    fn chirp_frequency_rises_exponentially_and_the_rate_is_the_derivative() {
        let c = chirp();
        c.validate().expect("valid");
        assert_eq!(c.eval(0.5), (0.0, 0.0));
        assert_eq!(c.eval(31.0), (0.0, 0.0));
        assert!((c.frequency_hz(1.0) - 0.2).abs() < 1e-12);
        assert!(
            (c.frequency_hz(16.0) - 2.0).abs() < 1e-9,
            "geometric middle"
        );
        let h = 1e-7;
        for t in [1.3, 9.0, 20.0, 30.5] {
            let (a, r) = c.eval(t);
            let (b, _) = c.eval(t + h);
            let (m, _) = c.eval(t - h);
            assert!(
                ((b - m) / (2.0 * h) - r).abs() < 1e-4 * r.abs().max(1.0),
                "t {t}"
            );
            assert!(a.abs() <= deg_to_rad(2.0) + 1e-15);
        }
    }

    #[test]
    fn bad_chirps_name_their_field() {
        let cases: Vec<(Chirp, &str)> = vec![
            (
                Chirp {
                    f0_hz: f64::NAN,
                    ..chirp()
                },
                "f0_hz",
            ),
            (
                Chirp {
                    f1_hz: 0.1,
                    ..chirp()
                },
                "f1_hz",
            ),
            (
                Chirp {
                    duration_s: 0.0,
                    ..chirp()
                },
                "duration_s",
            ),
            (
                Chirp {
                    start_s: -1.0,
                    ..chirp()
                },
                "start_s",
            ),
            (
                Chirp {
                    amplitude_deg: None,
                    ..chirp()
                },
                "amplitude_deg",
            ),
            (
                Chirp {
                    amplitude_deg: Some(f64::INFINITY),
                    ..chirp()
                },
                "amplitude_deg",
            ),
            (
                Chirp {
                    amplitude_pct: Some(1.0),
                    ..chirp()
                },
                "amplitude_pct",
            ),
            (
                Chirp {
                    motor: Some(Motor::Down),
                    ..chirp()
                },
                "motor",
            ),
            (
                Chirp {
                    inject: Injection::Output,
                    amplitude_deg: None,
                    amplitude_pct: Some(1.0),
                    motor: Some(Motor::Left),
                    ..chirp()
                },
                "motor",
            ),
            (
                Chirp {
                    inject: Injection::Output,
                    ..chirp()
                },
                "amplitude_deg",
            ),
        ];
        for (c, field) in cases {
            let e = c.validate().expect_err(field);
            assert_eq!(e.field, field, "{e}");
        }
    }
}
