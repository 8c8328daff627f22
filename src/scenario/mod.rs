//! Scenario files (TOML) → validated [`Scenario`], and changes to a loaded scenario by
//! dotted path ([`Scenario::with_override`], checked against the scenario's own fields).
//! Reading and locating errors is [`crate::files`]'s; errors name the file, the line and the
//! field.
//!
//! Must not: run physics.

pub mod calibration_section;
mod overrides;

pub use overrides::OverrideValue;

use crate::control::ControllerSection;
use crate::error::{FileError, SettingError};
use crate::estimation::EstimatorSection;
use crate::files;
use crate::model::ParamSet;
use crate::sensors::{EncoderConfig, ImuConfig, RigCalibration};
use crate::trajectory::{Chirp, Disturbance, Trajectory};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

mod context;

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

/// Longest pre-roll a scenario may ask for [s].
pub const MAX_SETTLE_S: f64 = 60.0;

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
    /// Closed-loop pre-roll before t = 0 [s] (0 = none; SPEC §11, "start runs at the
    /// equilibrium of their first reference"): the beam held at the initial angles for the
    /// first second while the motors and the filter come up, then free under the controller
    /// with the reference at its t = 0 value and no disturbances; the run (and its clock)
    /// starts after it, so a step meets a rig already at rest. For references at rest at t = 0.
    pub settle_s: f64,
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
    /// Variance of white noise added to the fused measurement z = [θ, θ̇, ψ, ψ̇] at the model
    /// filters' input [deg², (deg/s)², deg², (deg/s)²] (SPEC §11: Table 5.2's R). Zero: none.
    pub fused_noise_r_diag_deg2: [f64; 4],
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
    /// Frequency-response excitation (issue 14 item 2): a logarithmic chirp on one axis's
    /// reference or one motor's duty. None: no chirp.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub chirp: Option<Chirp>,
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
    /// What bring-up measured on the rig (IMU correction, ESC zero throttle); applied by the
    /// hardware loop only. Not written out while it is the identity.
    #[serde(default, skip_serializing_if = "RigCalibration::is_identity")]
    pub calibration: RigCalibration,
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
    pub fn load(path: &Path) -> Result<Self, FileError> {
        Self::from_toml_str(&files::read_text(path)?, path)
    }

    /// Parse and validate TOML text; relative paths resolve against `path`'s folder.
    pub fn from_toml_str(text: &str, path: &Path) -> Result<Self, FileError> {
        let mut file: ScenarioFile = files::parse_toml(text, path)?;
        file.validate()
            .map_err(|e| FileError::setting(path, files::line_of_key(text, &e.field), e))?;
        let base = path.parent().unwrap_or(Path::new("."));
        // A file the scenario names reports its own path, line and column, plus which key
        // of this scenario named it.
        let named_by = |key: &str| {
            let line = files::line_of_key(text, key);
            if line > 0 {
                format!("named by `{key}` in {}:{line}", path.display())
            } else {
                format!("named by `{key}` in {}", path.display())
            }
        };
        file.load_files(base)
            .map_err(|(key, e)| e.noting(&named_by(&key)))?;
        let params =
            ParamSet::load(&base.join(&file.params)).map_err(|e| e.noting(&named_by("params")))?;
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
    /// Load the files the scenario names (CSV trajectories, duty schedules, rule tables),
    /// relative to `base`. Errors: the scenario key that named the file, and the file's error.
    pub fn load_files(&mut self, base: &Path) -> Result<(), (String, FileError)> {
        for (axis, tr) in [
            ("pitch", &mut self.trajectory.pitch),
            ("yaw", &mut self.trajectory.yaw),
        ] {
            if let Trajectory::Csv {
                file,
                times_s,
                values_deg,
            } = tr
            {
                let (t, v) = Trajectory::load_csv(&base.join(&*file))
                    .map_err(|e| (format!("trajectory.{axis}.file"), e))?;
                *times_s = t;
                *values_deg = v;
            }
        }
        self.controller
            .load_files(base)
            .map_err(|(key, e)| (format!("controller.{key}"), e))
    }

    /// Validate numbers and ranges (fields dotted from the top of the file).
    pub fn validate(&self) -> Result<(), SettingError> {
        let r = &self.rates;
        for (n, v) in [
            ("rates.plant_hz", r.plant_hz),
            ("rates.imu_hz", r.imu_hz),
            ("rates.control_hz", r.control_hz),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(SettingError::new(
                    n,
                    format!("must be a rate > 0 Hz, got {v}"),
                ));
            }
        }
        if r.control_hz > r.plant_hz || r.imu_hz > r.plant_hz {
            return Err(SettingError::new(
                "rates.control_hz",
                "control and IMU rates must not exceed the plant rate",
            ));
        }
        let ratio = r.plant_hz / r.control_hz;
        if (ratio - ratio.round()).abs() > 1e-9 {
            return Err(SettingError::new(
                "rates.control_hz",
                format!(
                    "must divide the plant rate ({} / {} is not an integer)",
                    r.plant_hz, r.control_hz
                ),
            ));
        }
        if !(self.duration_s.is_finite() && self.duration_s > 0.0) {
            return Err(SettingError::new(
                "duration_s",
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
                return Err(SettingError::new(
                    n,
                    format!("must be a finite number, got {v}"),
                ));
            }
        }
        if !(i.settle_s.is_finite() && (0.0..=MAX_SETTLE_S).contains(&i.settle_s)) {
            return Err(SettingError::new(
                "initial.settle_s",
                format!(
                    "must be a duration in 0 ..= {MAX_SETTLE_S} s, got {}",
                    i.settle_s
                ),
            ));
        }
        self.trajectory
            .pitch
            .validate()
            .map_err(|e| e.within("trajectory.pitch"))?;
        self.trajectory
            .yaw
            .validate()
            .map_err(|e| e.within("trajectory.yaw"))?;
        for d in &self.disturbance {
            d.validate().map_err(|e| e.within("disturbance"))?;
        }
        if let Some(c) = &self.chirp {
            c.validate_for_rate(r.control_hz)
                .map_err(|e| e.within("chirp"))?;
        }
        self.sensors
            .imu
            .validate()
            .map_err(|e| e.within("sensors.imu"))?;
        if !(1.0..=255.0).contains(&r.imu_hz) {
            return Err(SettingError::new(
                "rates.imu_hz",
                format!("must be in [1, 255] Hz (UM7), got {}", r.imu_hz),
            ));
        }
        for (i, v) in self.sensors.fused_noise_r_diag_deg2.iter().enumerate() {
            if !(v.is_finite() && *v >= 0.0) {
                return Err(SettingError::new(
                    format!("sensors.fused_noise_r_diag_deg2[{i}]"),
                    format!("must be finite and ≥ 0, got {v}"),
                ));
            }
        }
        if self.sensors.encoders.pitch_lines == 0 || self.sensors.encoders.yaw_lines == 0 {
            return Err(SettingError::new(
                "sensors.encoders.pitch_lines",
                "encoder lines must be > 0",
            ));
        }
        self.controller
            .validate()
            .map_err(|e| e.within("controller"))?;
        self.estimator
            .validate()
            .map_err(|e| e.within("estimator"))?;
        let b = self.metrics.settle_band_pct;
        if !(b.is_finite() && b > 0.0 && b < 100.0) {
            return Err(SettingError::new(
                "metrics.settle_band_pct",
                format!("must be in (0, 100) %, got {b}"),
            ));
        }
        self.calibration
            .validate()
            .map_err(|e| e.within("calibration"))
    }
}
