//! Scenario files (TOML) → validated [`Scenario`]; the only user-file parser besides the
//! parameter and table readers. Errors name the file, the line and the field.
//!
//! Must not: run physics.

use crate::control::ControllerSection;
use crate::estimation::EstimatorSection;
use crate::model::ParamSet;
use crate::sensors::{EncoderConfig, ImuConfig};
use crate::trajectory::{Disturbance, Trajectory};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

mod context;

/// Errors loading a scenario.
#[derive(Debug, thiserror::Error)]
pub enum ScenarioError {
    /// The file could not be read.
    #[error("cannot read scenario {path}: {source}")]
    Io {
        /// File.
        path: PathBuf,
        /// OS error.
        source: std::io::Error,
    },
    /// A field is unknown, missing, of the wrong type or out of range.
    #[error("{path}:{line}: field `{field}`: {reason}")]
    Invalid {
        /// File.
        path: PathBuf,
        /// 1-based line (0 when unknown).
        line: usize,
        /// Dotted field path.
        field: String,
        /// What is wrong.
        reason: String,
    },
    /// The parameter file it names is missing or invalid.
    #[error("{path}:{line}: field `params`: {source}")]
    Params {
        /// Scenario file.
        path: PathBuf,
        /// Line of the `params` key.
        line: usize,
        /// The parameter-file error.
        source: crate::model::ParamError,
    },
}

/// Loop rates.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Rates {
    /// Plant (RK4) rate [Hz] (default 1000).
    pub plant_hz: f64,
    /// IMU sample rate [Hz] (default 110).
    pub imu_hz: f64,
    /// Estimator + controller rate [Hz] (default 200; must divide the plant rate).
    pub control_hz: f64,
}

impl Default for Rates {
    fn default() -> Self {
        Self {
            plant_hz: 1000.0,
            imu_hz: 110.0,
            control_hz: 200.0,
        }
    }
}

/// Initial state (degrees, as the thesis states them).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct Initial {
    /// θ(0) [deg].
    pub theta_deg: f64,
    /// θ̇(0) [deg/s].
    pub theta_rate_dps: f64,
    /// ψ(0) [deg].
    pub psi_deg: f64,
    /// ψ̇(0) [deg/s].
    pub psi_rate_dps: f64,
}

/// Per-axis trajectories.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct Trajectories {
    /// Pitch reference.
    pub pitch: Trajectory,
    /// Yaw reference.
    pub yaw: Trajectory,
}

/// Sensor settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct Sensors {
    /// IMU model (its rate comes from `[rates] imu_hz`).
    pub imu: ImuConfig,
    /// Encoders.
    pub encoders: EncoderConfig,
}

/// Metric settings (SPEC §8).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MetricsSection {
    /// Settling band as a percentage of the step size (default 2 %).
    pub settle_band_pct: f64,
}

impl Default for MetricsSection {
    fn default() -> Self {
        Self {
            settle_band_pct: 2.0,
        }
    }
}

/// A scenario as written in the file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScenarioFile {
    /// Name shown in the UI and in reports.
    pub name: String,
    /// What the experiment shows.
    #[serde(default)]
    pub description: String,
    /// Parameter file, relative to the scenario file.
    pub params: PathBuf,
    /// Use the thesis's printed equations (SPEC §2).
    #[serde(default)]
    pub thesis_exact: bool,
    /// Simulated duration [s].
    pub duration_s: f64,
    /// Seed of every random source.
    #[serde(default)]
    pub seed: u64,
    /// Loop rates.
    #[serde(default)]
    pub rates: Rates,
    /// Initial state.
    #[serde(default)]
    pub initial: Initial,
    /// References.
    #[serde(default)]
    pub trajectory: Trajectories,
    /// Disturbances.
    #[serde(default)]
    pub disturbance: Vec<Disturbance>,
    /// Sensors.
    #[serde(default)]
    pub sensors: Sensors,
    /// Controller and its settings.
    #[serde(default)]
    pub controller: ControllerSection,
    /// Estimator and its settings.
    #[serde(default)]
    pub estimator: EstimatorSection,
    /// Metric settings.
    #[serde(default)]
    pub metrics: MetricsSection,
}

/// A loaded, validated scenario with its parameter set.
#[derive(Debug, Clone, PartialEq)]
pub struct Scenario {
    /// The file's content (validated, files loaded).
    pub file: ScenarioFile,
    /// The parameter set it names.
    pub params: ParamSet,
    /// Where it was loaded from (None when built in code).
    pub path: Option<PathBuf>,
}

impl Scenario {
    /// Load and validate a scenario file and its parameter file.
    pub fn load(path: &Path) -> Result<Self, ScenarioError> {
        let text = std::fs::read_to_string(path).map_err(|source| ScenarioError::Io {
            path: path.into(),
            source,
        })?;
        Self::from_toml_str(&text, path)
    }

    /// Parse and validate TOML text; relative paths resolve against `path`'s folder.
    pub fn from_toml_str(text: &str, path: &Path) -> Result<Self, ScenarioError> {
        let mut file: ScenarioFile = toml::from_str(text).map_err(|e| {
            let (line, field) = locate_toml_error(text, &e);
            ScenarioError::Invalid {
                path: path.into(),
                line,
                field,
                reason: e.message().to_string(),
            }
        })?;
        let invalid = |field: String, reason: String| ScenarioError::Invalid {
            path: path.into(),
            line: line_of_key(text, &field),
            field,
            reason,
        };
        file.validate().map_err(|(f, r)| invalid(f, r))?;
        let base = path.parent().unwrap_or(Path::new("."));
        for (axis, tr) in [
            ("pitch", &mut file.trajectory.pitch),
            ("yaw", &mut file.trajectory.yaw),
        ] {
            if let Trajectory::Csv {
                file: f,
                times_s,
                values_deg,
            } = tr
            {
                let p = base.join(&*f);
                let (t, v) = Trajectory::load_csv(&p).map_err(|(line, col, reason)| {
                    ScenarioError::Invalid {
                        path: p.clone(),
                        line,
                        field: col,
                        reason: format!("{reason} (trajectory.{axis}.file of {})", path.display()),
                    }
                })?;
                *times_s = t;
                *values_deg = v;
            }
        }
        file.controller
            .load_files(base)
            .map_err(|(line, col, reason)| ScenarioError::Invalid {
                path: path.into(),
                line,
                field: format!("controller.open_loop.csv ({col})"),
                reason,
            })?;
        let ppath = base.join(&file.params);
        let params = ParamSet::load(&ppath).map_err(|source| ScenarioError::Params {
            path: path.into(),
            line: line_of_key(text, "params"),
            source,
        })?;
        Ok(Self {
            file,
            params,
            path: Some(path.into()),
        })
    }

    /// Serialise the scenario back to TOML (what the app saves).
    pub fn to_toml_string(&self) -> String {
        toml::to_string(&self.file).unwrap_or_else(|e| format!("# serialisation failed: {e}\n"))
    }

    /// The folder relative paths resolve against.
    pub fn base_dir(&self) -> PathBuf {
        self.path
            .as_ref()
            .and_then(|p| p.parent().map(Path::to_path_buf))
            .unwrap_or_else(|| PathBuf::from("."))
    }
}

impl ScenarioFile {
    /// Validate numbers and ranges (returns dotted field, reason).
    pub fn validate(&self) -> Result<(), (String, String)> {
        let r = &self.rates;
        for (n, v) in [
            ("rates.plant_hz", r.plant_hz),
            ("rates.imu_hz", r.imu_hz),
            ("rates.control_hz", r.control_hz),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err((n.into(), format!("must be a rate > 0 Hz, got {v}")));
            }
        }
        if r.control_hz > r.plant_hz || r.imu_hz > r.plant_hz {
            return Err((
                "rates.control_hz".into(),
                "control and IMU rates must not exceed the plant rate".into(),
            ));
        }
        let ratio = r.plant_hz / r.control_hz;
        if (ratio - ratio.round()).abs() > 1e-9 {
            return Err((
                "rates.control_hz".into(),
                format!(
                    "must divide the plant rate ({} / {} is not an integer)",
                    r.plant_hz, r.control_hz
                ),
            ));
        }
        if !(self.duration_s.is_finite() && self.duration_s > 0.0) {
            return Err((
                "duration_s".into(),
                format!("must be a duration > 0 s, got {}", self.duration_s),
            ));
        }
        let i = &self.initial;
        for (n, v) in [
            ("initial.theta_deg", i.theta_deg),
            ("initial.theta_rate_dps", i.theta_rate_dps),
            ("initial.psi_deg", i.psi_deg),
            ("initial.psi_rate_dps", i.psi_rate_dps),
        ] {
            if !v.is_finite() {
                return Err((n.into(), format!("must be a finite number, got {v}")));
            }
        }
        self.trajectory
            .pitch
            .validate()
            .map_err(|(f, r)| (format!("trajectory.pitch.{f}"), r))?;
        self.trajectory
            .yaw
            .validate()
            .map_err(|(f, r)| (format!("trajectory.yaw.{f}"), r))?;
        for d in &self.disturbance {
            d.validate()
                .map_err(|(f, r)| (format!("disturbance.{f}"), r))?;
        }
        self.sensors
            .imu
            .validate()
            .map_err(|(f, r)| (format!("sensors.imu.{f}"), r))?;
        if !(1.0..=255.0).contains(&r.imu_hz) {
            return Err((
                "rates.imu_hz".into(),
                format!("must be in [1, 255] Hz (UM7), got {}", r.imu_hz),
            ));
        }
        if self.sensors.encoders.pitch_lines == 0 || self.sensors.encoders.yaw_lines == 0 {
            return Err((
                "sensors.encoders.pitch_lines".into(),
                "encoder lines must be > 0".into(),
            ));
        }
        self.controller
            .validate()
            .map_err(|(f, r)| (format!("controller.{f}"), r))?;
        self.estimator
            .validate()
            .map_err(|(f, r)| (format!("estimator.{f}"), r))?;
        let b = self.metrics.settle_band_pct;
        if !(b.is_finite() && b > 0.0 && b < 100.0) {
            return Err((
                "metrics.settle_band_pct".into(),
                format!("must be in (0, 100) %, got {b}"),
            ));
        }
        Ok(())
    }
}

/// 1-based line of a byte offset.
fn line_of_offset(text: &str, off: usize) -> usize {
    text[..off.min(text.len())]
        .bytes()
        .filter(|b| *b == b'\n')
        .count()
        + 1
}

/// The table header (`[a.b]` or `[[a]]`) in force at a line, without brackets.
fn table_at(text: &str, line: usize) -> Option<String> {
    text.lines()
        .take(line)
        .filter_map(|l| {
            let t = l.trim();
            if t.starts_with('[') {
                Some(
                    t.trim_start_matches('[')
                        .split(']')
                        .next()
                        .unwrap_or("")
                        .trim()
                        .to_string(),
                )
            } else {
                None
            }
        })
        .last()
}

/// Line and dotted field of a TOML deserialisation error.
pub fn locate_toml_error(text: &str, e: &toml::de::Error) -> (usize, String) {
    let line = e.span().map(|s| line_of_offset(text, s.start)).unwrap_or(0);
    let msg = e.message();
    let quoted = msg.split('`').nth(1).map(str::to_string);
    let key_on_line = if line > 0 {
        text.lines()
            .nth(line - 1)
            .and_then(|l| l.split_once('=').map(|(k, _)| k.trim().to_string()))
    } else {
        None
    };
    let key = if msg.contains("unknown field") || msg.contains("missing field") {
        quoted.or(key_on_line)
    } else {
        key_on_line.or(quoted)
    };
    let table = if line > 0 { table_at(text, line) } else { None };
    let field = match (table, key) {
        (Some(t), Some(k)) if !t.is_empty() => format!("{t}.{k}"),
        (_, Some(k)) => k,
        (Some(t), None) => t,
        (None, None) => "(document)".into(),
    };
    (line, field)
}

/// Best-effort 1-based line of a dotted key (`rates.plant_hz`); 0 when not found.
pub fn line_of_key(text: &str, dotted: &str) -> usize {
    let parts: Vec<&str> = dotted.split('.').collect();
    let key = parts
        .last()
        .copied()
        .unwrap_or("")
        .split('[')
        .next()
        .unwrap_or("");
    let table = parts[..parts.len().saturating_sub(1)].join(".");
    let mut current = String::new();
    let mut fallback = 0;
    for (i, l) in text.lines().enumerate() {
        let t = l.trim();
        if t.starts_with('[') {
            current = t
                .trim_start_matches('[')
                .split(']')
                .next()
                .unwrap_or("")
                .trim()
                .to_string();
            continue;
        }
        if let Some((k, _)) = t.split_once('=') {
            let k = k.trim();
            let full = if current.is_empty() {
                k.to_string()
            } else {
                format!("{current}.{k}")
            };
            if full == format!("{table}.{key}")
                || (table.is_empty() && current.is_empty() && k == key)
            {
                return i + 1;
            }
            if fallback == 0 && (k == key || full.ends_with(&format!(".{key}"))) {
                fallback = i + 1;
            }
        }
    }
    fallback
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn line_of_key_finds_key_in_its_table() {
        let t = "name = \"x\"\n[rates]\nplant_hz = -1\n[controller]\nkind = \"cfsf\"\n";
        assert_eq!(line_of_key(t, "rates.plant_hz"), 3);
        assert_eq!(line_of_key(t, "controller.kind"), 5);
        assert_eq!(line_of_key(t, "name"), 1);
    }
}
