//! References (value and rate) and disturbances as functions of time (SPEC §7).
//!
//! Scenario files give angles in degrees (the thesis's units); everything here returns SI.
//! Must not: feed back on the plant state (except hold-and-release, which the runner applies).

pub mod chirp;

pub use chirp::{Chirp, Injection, Motor};

use crate::error::{FileError, SettingError};
use crate::files::Table;
use crate::units::deg_to_rad;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// Reference for both axes at one instant (SI).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Reference {
    /// θ_r [rad].
    pub theta_rad: f64,
    /// θ̇_r [rad/s].
    pub theta_rate_rad_s: f64,
    /// ψ_r [rad].
    pub psi_rad: f64,
    /// ψ̇_r [rad/s].
    pub psi_rate_rad_s: f64,
}

/// Shortest square-wave period [s] (a step every 50 ms at most).
pub const MIN_SQUARE_PERIOD_S: f64 = 0.1;
/// Most steps of a square wave the metrics look at.
const MAX_SQUARE_STEPS: usize = 100_000;

/// One axis's trajectory (angles in degrees, times in seconds).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "type", rename_all = "snake_case", deny_unknown_fields)]
pub enum Trajectory {
    /// Constant value.
    Constant {
        /// Value [deg].
        value_deg: f64,
    },
    /// A step from `initial_deg` to `final_deg` at `at_s`.
    Step {
        /// Value before the step [deg].
        #[serde(default)]
        initial_deg: f64,
        /// Value after the step [deg].
        final_deg: f64,
        /// Step time [s].
        #[serde(default)]
        at_s: f64,
    },
    /// Variable step sequence: from each `times_s[i]` on, the value is `values_deg[i]`
    /// (before the first time: `initial_deg`).
    VariableStep {
        /// Value before the first step [deg].
        #[serde(default)]
        initial_deg: f64,
        /// Step times [s], increasing.
        times_s: Vec<f64>,
        /// Values [deg], one per time.
        values_deg: Vec<f64>,
    },
    /// offset + amplitude · sin(ω t + phase).
    Sine {
        /// Amplitude [deg].
        amplitude_deg: f64,
        /// Angular frequency ω [rad/s] (thesis: 2π/5 and π/4).
        omega_rad_s: f64,
        /// Offset [deg].
        #[serde(default)]
        offset_deg: f64,
        /// Phase [rad].
        #[serde(default)]
        phase_rad: f64,
    },
    /// offset + amplitude · cos(ω t + phase).
    Cosine {
        /// Amplitude [deg].
        amplitude_deg: f64,
        /// Angular frequency ω [rad/s].
        omega_rad_s: f64,
        /// Offset [deg].
        #[serde(default)]
        offset_deg: f64,
        /// Phase [rad].
        #[serde(default)]
        phase_rad: f64,
    },
    /// A repeating step (square wave, the step-tuning loop of issue 14): `offset_deg` before
    /// `start_s`, then offset + amplitude for the first half of every period and
    /// offset − amplitude for the second, so each half period is a step of 2 · amplitude.
    Square {
        /// Half the peak-to-peak swing [deg].
        amplitude_deg: f64,
        /// Period [s] (a step every half period).
        period_s: f64,
        /// Centre [deg].
        #[serde(default)]
        offset_deg: f64,
        /// First step [s].
        #[serde(default)]
        start_s: f64,
    },
    /// Piecewise-linear trajectory from a CSV with columns `t_s,value_deg` (loaded by the
    /// scenario loader into `times_s`/`values_deg`).
    Csv {
        /// CSV path, relative to the scenario file.
        file: PathBuf,
        /// Loaded times [s].
        #[serde(default, skip_serializing)]
        times_s: Vec<f64>,
        /// Loaded values [deg].
        #[serde(default, skip_serializing)]
        values_deg: Vec<f64>,
    },
}

impl Default for Trajectory {
    fn default() -> Self {
        Trajectory::Constant { value_deg: 0.0 }
    }
}

impl Trajectory {
    /// Value [rad] and rate [rad/s] at time `t_s`.
    pub fn eval(&self, t_s: f64) -> (f64, f64) {
        match self {
            Trajectory::Constant { value_deg } => (deg_to_rad(*value_deg), 0.0),
            Trajectory::Step {
                initial_deg,
                final_deg,
                at_s,
            } => (
                deg_to_rad(if t_s >= *at_s {
                    *final_deg
                } else {
                    *initial_deg
                }),
                0.0,
            ),
            Trajectory::VariableStep {
                initial_deg,
                times_s,
                values_deg,
            } => {
                let mut v = *initial_deg;
                for (t, val) in times_s.iter().zip(values_deg) {
                    if t_s >= *t {
                        v = *val;
                    } else {
                        break;
                    }
                }
                (deg_to_rad(v), 0.0)
            }
            Trajectory::Sine {
                amplitude_deg,
                omega_rad_s,
                offset_deg,
                phase_rad,
            } => {
                let a = omega_rad_s * t_s + phase_rad;
                (
                    deg_to_rad(offset_deg + amplitude_deg * a.sin()),
                    deg_to_rad(amplitude_deg * omega_rad_s * a.cos()),
                )
            }
            Trajectory::Cosine {
                amplitude_deg,
                omega_rad_s,
                offset_deg,
                phase_rad,
            } => {
                let a = omega_rad_s * t_s + phase_rad;
                (
                    deg_to_rad(offset_deg + amplitude_deg * a.cos()),
                    -deg_to_rad(amplitude_deg * omega_rad_s * a.sin()),
                )
            }
            Trajectory::Square {
                amplitude_deg,
                period_s,
                offset_deg,
                start_s,
            } => {
                let v = if t_s < *start_s {
                    *offset_deg
                } else if ((t_s - start_s) / period_s).fract() < 0.5 {
                    offset_deg + amplitude_deg
                } else {
                    offset_deg - amplitude_deg
                };
                (deg_to_rad(v), 0.0)
            }
            Trajectory::Csv {
                times_s,
                values_deg,
                ..
            } => {
                if times_s.is_empty() {
                    return (0.0, 0.0);
                }
                if t_s <= times_s[0] {
                    return (deg_to_rad(values_deg[0]), 0.0);
                }
                for i in 1..times_s.len() {
                    if t_s < times_s[i] {
                        let slope =
                            (values_deg[i] - values_deg[i - 1]) / (times_s[i] - times_s[i - 1]);
                        let v = values_deg[i - 1] + slope * (t_s - times_s[i - 1]);
                        return (deg_to_rad(v), deg_to_rad(slope));
                    }
                }
                (deg_to_rad(values_deg[values_deg.len() - 1]), 0.0)
            }
        }
    }

    /// Check numbers and shapes; the error's field is relative to this value.
    pub fn validate(&self) -> Result<(), SettingError> {
        let fin = |n: &str, v: f64| {
            if v.is_finite() {
                Ok(())
            } else {
                Err(SettingError::new(
                    n.to_string(),
                    format!("must be a finite number, got {v}"),
                ))
            }
        };
        match self {
            Trajectory::Constant { value_deg } => fin("value_deg", *value_deg),
            Trajectory::Step {
                initial_deg,
                final_deg,
                at_s,
            } => {
                fin("initial_deg", *initial_deg)?;
                fin("final_deg", *final_deg)?;
                fin("at_s", *at_s)?;
                if *at_s < 0.0 {
                    return Err(SettingError::new("at_s", "must be ≥ 0"));
                }
                Ok(())
            }
            Trajectory::VariableStep {
                initial_deg,
                times_s,
                values_deg,
            } => {
                fin("initial_deg", *initial_deg)?;
                check_series(times_s, values_deg)
            }
            Trajectory::Sine {
                amplitude_deg,
                omega_rad_s,
                offset_deg,
                phase_rad,
            }
            | Trajectory::Cosine {
                amplitude_deg,
                omega_rad_s,
                offset_deg,
                phase_rad,
            } => {
                fin("amplitude_deg", *amplitude_deg)?;
                fin("omega_rad_s", *omega_rad_s)?;
                fin("offset_deg", *offset_deg)?;
                fin("phase_rad", *phase_rad)
            }
            Trajectory::Square {
                amplitude_deg,
                period_s,
                offset_deg,
                start_s,
            } => {
                fin("amplitude_deg", *amplitude_deg)?;
                fin("offset_deg", *offset_deg)?;
                fin("start_s", *start_s)?;
                if !(period_s.is_finite() && *period_s >= MIN_SQUARE_PERIOD_S) {
                    return Err(SettingError::new(
                        "period_s",
                        format!("must be a period ≥ {MIN_SQUARE_PERIOD_S} s, got {period_s}"),
                    ));
                }
                if *start_s < 0.0 {
                    return Err(SettingError::new("start_s", "must be ≥ 0"));
                }
                Ok(())
            }
            Trajectory::Csv {
                times_s,
                values_deg,
                ..
            } => check_series(times_s, values_deg),
        }
    }

    /// Times at which the reference steps (for step metrics), within [0, end].
    pub fn step_times(&self, end_s: f64) -> Vec<f64> {
        match self {
            Trajectory::Step {
                initial_deg,
                final_deg,
                at_s,
            } if initial_deg != final_deg && *at_s <= end_s => vec![*at_s],
            Trajectory::VariableStep { times_s, .. } => {
                times_s.iter().copied().filter(|t| *t <= end_s).collect()
            }
            Trajectory::Square {
                amplitude_deg,
                period_s,
                start_s,
                ..
            } if *amplitude_deg != 0.0 && *period_s > 0.0 => (0..)
                .map(|k| start_s + 0.5 * period_s * f64::from(k))
                .take_while(|t| *t <= end_s)
                .take(MAX_SQUARE_STEPS)
                .collect(),
            _ => Vec::new(),
        }
    }

    /// Read a `t_s,value_deg` CSV trajectory; errors name file, line and column.
    pub fn load_csv(path: &Path) -> Result<(Vec<f64>, Vec<f64>), FileError> {
        let t = Table::read(path, &["t_s", "value_deg"])?;
        let (ct, cv) = (t.col("t_s"), t.col("value_deg"));
        let times: Vec<f64> = t.rows.iter().map(|r| r[ct]).collect();
        let vals: Vec<f64> = t.rows.iter().map(|r| r[cv]).collect();
        if let Some(i) = (1..times.len()).find(|&i| times[i] <= times[i - 1]) {
            return Err(FileError::at(
                path,
                t.lines[i],
                Some("t_s"),
                "times must be strictly increasing",
            ));
        }
        Ok((times, vals))
    }
}

fn check_series(times: &[f64], values: &[f64]) -> Result<(), SettingError> {
    if times.len() != values.len() {
        return Err(SettingError::new(
            "values_deg",
            format!(
                "needs one value per time ({} times, {} values)",
                times.len(),
                values.len()
            ),
        ));
    }
    if let Some(i) = times.iter().position(|v| !v.is_finite()) {
        return Err(SettingError::new(format!("times_s[{i}]"), "must be finite"));
    }
    if let Some(i) = values.iter().position(|v| !v.is_finite()) {
        return Err(SettingError::new(
            format!("values_deg[{i}]"),
            "must be finite",
        ));
    }
    if let Some(i) = (1..times.len()).find(|&i| times[i] <= times[i - 1]) {
        return Err(SettingError::new(
            format!("times_s[{i}]"),
            "times must be strictly increasing",
        ));
    }
    Ok(())
}

/// A disturbance (SPEC §7).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "type", rename_all = "snake_case", deny_unknown_fields)]
pub enum Disturbance {
    /// Torque impulse: `torque_nm` on `axis` during [start_s, start_s + duration_s).
    Push {
        /// Axis.
        axis: Axis,
        /// Start [s].
        start_s: f64,
        /// Duration [s].
        duration_s: f64,
        /// Torque [N·m] (+ raises the main beam / turns +ψ).
        torque_nm: f64,
    },
    /// The rig is held at `angle_deg` on `axis` (rate 0) until `release_s`, then let go.
    HoldRelease {
        /// Axis.
        axis: Axis,
        /// Held angle [deg].
        angle_deg: f64,
        /// Release time [s].
        release_s: f64,
    },
}

/// Rig axis.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Axis {
    /// θ.
    Pitch,
    /// ψ.
    Yaw,
}

impl Disturbance {
    /// Check numbers; the error's field is relative to this value.
    pub fn validate(&self) -> Result<(), SettingError> {
        let vals: Vec<(&str, f64)> = match self {
            Disturbance::Push {
                start_s,
                duration_s,
                torque_nm,
                ..
            } => {
                vec![
                    ("start_s", *start_s),
                    ("duration_s", *duration_s),
                    ("torque_nm", *torque_nm),
                ]
            }
            Disturbance::HoldRelease {
                angle_deg,
                release_s,
                ..
            } => vec![("angle_deg", *angle_deg), ("release_s", *release_s)],
        };
        for (n, v) in vals {
            if !v.is_finite() {
                return Err(SettingError::new(
                    n,
                    format!("must be a finite number, got {v}"),
                ));
            }
        }
        match self {
            Disturbance::Push {
                start_s,
                duration_s,
                ..
            } if *start_s < 0.0 || *duration_s <= 0.0 => Err(SettingError::new(
                "duration_s",
                "start must be ≥ 0 and duration > 0",
            )),
            Disturbance::HoldRelease { release_s, .. } if *release_s < 0.0 => {
                Err(SettingError::new("release_s", "must be ≥ 0"))
            }
            _ => Ok(()),
        }
    }

    /// Torque [N·m] on (pitch, yaw) at time t.
    pub fn torque_at(&self, t_s: f64) -> (f64, f64) {
        match self {
            Disturbance::Push {
                axis,
                start_s,
                duration_s,
                torque_nm,
            } if t_s >= *start_s && t_s < start_s + duration_s => match axis {
                Axis::Pitch => (*torque_nm, 0.0),
                Axis::Yaw => (0.0, *torque_nm),
            },
            _ => (0.0, 0.0),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_square_wave_steps_every_half_period_about_its_offset() {
        let t = Trajectory::Square {
            amplitude_deg: 10.0,
            period_s: 4.0,
            offset_deg: 20.0,
            start_s: 1.0,
        };
        t.validate().expect("valid");
        let deg = |s: f64| t.eval(s).0.to_degrees();
        assert!((deg(0.5) - 20.0).abs() < 1e-12, "offset before the start");
        assert!((deg(1.0) - 30.0).abs() < 1e-12);
        assert!((deg(2.9) - 30.0).abs() < 1e-12);
        assert!((deg(3.0) - 10.0).abs() < 1e-12);
        assert!((deg(5.0) - 30.0).abs() < 1e-12);
        assert_eq!(t.eval(2.0).1, 0.0);
        assert_eq!(t.step_times(6.0), vec![1.0, 3.0, 5.0]);
        for (bad, field) in [
            (
                Trajectory::Square {
                    amplitude_deg: 1.0,
                    period_s: 0.0,
                    offset_deg: 0.0,
                    start_s: 0.0,
                },
                "period_s",
            ),
            (
                Trajectory::Square {
                    amplitude_deg: f64::NAN,
                    period_s: 1.0,
                    offset_deg: 0.0,
                    start_s: 0.0,
                },
                "amplitude_deg",
            ),
            (
                Trajectory::Square {
                    amplitude_deg: 1.0,
                    period_s: 1.0,
                    offset_deg: 0.0,
                    start_s: -1.0,
                },
                "start_s",
            ),
        ] {
            let e = bad.validate().expect_err(field);
            assert!(e.to_string().contains(field), "{e}");
        }
        // It reads from a scenario file as the other types do.
        let from: Trajectory =
            toml::from_str("type = \"square\"\namplitude_deg = 5.0\nperiod_s = 6.0").expect("toml");
        assert_eq!(from.step_times(10.0), vec![0.0, 3.0, 6.0, 9.0]);
    }

    #[test]
    fn sine_rate_is_the_derivative_of_the_value() {
        let tr = Trajectory::Sine {
            amplitude_deg: 20.0,
            omega_rad_s: std::f64::consts::PI / 4.0,
            offset_deg: 5.0,
            phase_rad: 0.3,
        };
        let h = 1e-6;
        for t in [0.0, 1.3, 7.7] {
            let (a, r) = tr.eval(t);
            let (b, _) = tr.eval(t + h);
            assert!(((b - a) / h - r).abs() < 1e-5);
        }
    }

    #[test]
    fn variable_step_holds_each_value_from_its_time() {
        let tr = Trajectory::VariableStep {
            initial_deg: 0.0,
            times_s: vec![1.0, 3.0],
            values_deg: vec![10.0, -5.0],
        };
        assert_eq!(tr.eval(0.5).0, 0.0);
        assert_eq!(tr.eval(1.0).0, deg_to_rad(10.0));
        assert_eq!(tr.eval(4.0).0, deg_to_rad(-5.0));
        assert_eq!(tr.step_times(10.0), vec![1.0, 3.0]);
    }

    #[test]
    fn variable_step_with_unsorted_times_is_refused() {
        let tr = Trajectory::VariableStep {
            initial_deg: 0.0,
            times_s: vec![2.0, 1.0],
            values_deg: vec![1.0, 2.0],
        };
        assert_eq!(tr.validate().unwrap_err().field, "times_s[1]");
    }
}
