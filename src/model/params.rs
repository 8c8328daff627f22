//! Parameter files: every physical value with its unit and provenance (measured, fitted,
//! assumed). The TOML layout is what `dtras identify` writes and `assets/params/default.toml`
//! holds.

use crate::error::{FileError, SettingError};
use crate::files;
use crate::propulsion::{MotorCurve, PerMotor, Propulsion};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// Where a parameter value comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Provenance {
    /// Measured on the rig (a thesis table).
    Measured,
    /// Fitted by `dtras identify` from measured data.
    Fitted,
    /// Chosen by us: not measured, not identifiable from the data we have.
    Assumed,
}

/// One scalar parameter.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Param {
    /// Value in `unit`.
    pub value: f64,
    /// SI unit of `value`.
    pub unit: String,
    /// Measured, fitted or assumed.
    pub provenance: Provenance,
    /// Where it comes from (table, equation, reasoning).
    pub source: String,
    /// Standard deviation of `value` in `unit` (1σ), where a fit estimated it (`dtras identify
    /// --dynamic`); absent otherwise. `dtras montecarlo` draws a parameter that has one from a
    /// normal distribution with it (docs/identification.md).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub std: Option<f64>,
}

impl Param {
    /// A new parameter.
    pub fn new(value: f64, unit: &str, provenance: Provenance, source: &str) -> Self {
        Self {
            value,
            unit: unit.into(),
            provenance,
            source: source.into(),
            std: None,
        }
    }
}

/// Default of an inertia scale: 1 (no correction), assumed.
pub fn unit_inertia_scale(axis: &str) -> Param {
    Param::new(
        1.0,
        "1",
        Provenance::Assumed,
        &format!("no correction of the {axis} inertia computed from the masses"),
    )
}

/// The static curve of one motor with its provenance.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MotorParams {
    /// Measured, fitted or assumed.
    pub provenance: Provenance,
    /// Where it comes from.
    pub source: String,
    /// The ESC's zero-throttle duty d0 [%] on the rig (SPEC §11: τ = clamp((d − d0)/50, 0, 1);
    /// nominal 50). The curve below was measured on the thrust stand; on the rig it is shifted
    /// by d0 − 50 (`curve`), `bench_curve` is the stand's.
    #[serde(default = "nominal_zero_throttle_pct")]
    pub esc_zero_duty_pct: f64,
    /// Standard deviation of `esc_zero_duty_pct` [%] (1σ), where a dynamic fit estimated it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub esc_zero_duty_std_pct: Option<f64>,
    /// Duty points [%] on the thrust stand; the first is the dead-zone edge (speed 0).
    pub duty_pct: Vec<f64>,
    /// Steady speed [rpm] at each duty point.
    pub speed_rpm: Vec<f64>,
    /// Current draw at 12 V [A] at each duty point.
    pub current_a: Vec<f64>,
    /// Measured steady thrust [N] at each duty point.
    pub thrust_n: Vec<f64>,
    /// Thrust coefficient k_T = C_T ρ A R² [N/(rad/s)²] (eq. 3.26), fitted.
    pub k_thrust_n_s2: f64,
    /// The dimensionless C_T of eq. 3.26 for ρ = 1.225 kg/m³ and R = 2.5" (informational).
    pub c_t: f64,
}

/// Nominal ESC zero-throttle duty [%] (link protocol: 50 % = zero throttle).
fn nominal_zero_throttle_pct() -> f64 {
    50.0
}

impl MotorParams {
    /// The curve on the rig, used by the propulsion model: the stand's curve with its duties
    /// shifted by the ESC offset d0 − 50 (SPEC §11).
    pub fn curve(&self) -> MotorCurve {
        let shift = self.esc_zero_duty_pct - nominal_zero_throttle_pct();
        MotorCurve {
            duty_pct: self.duty_pct.iter().map(|d| d + shift).collect(),
            ..self.bench_curve()
        }
    }

    /// The curve as measured on the thrust stand (Table 3.2), without the ESC offset.
    pub fn bench_curve(&self) -> MotorCurve {
        MotorCurve {
            duty_pct: self.duty_pct.clone(),
            speed_rpm: self.speed_rpm.clone(),
            current_a: self.current_a.clone(),
            thrust_n: self.thrust_n.clone(),
            k_thrust_n_s2: self.k_thrust_n_s2,
        }
    }
}

/// Summary of the identification that produced this set (informational, written by identify).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct IdentificationReport {
    /// Thrust table the curves were fitted from.
    pub thrust_table: String,
    /// Static pitch table the gravity/cable terms were fitted from.
    pub static_table: String,
    /// Fitted cos θ coefficient of the static moment g(A l_t − B l_m) [N·m].
    pub gravity_cos_nm: f64,
    /// Fitted sin θ coefficient −g C l_c [N·m].
    pub gravity_sin_nm: f64,
    /// Fitted linear cable term −k_cθ [N·m/rad].
    pub cable_linear_nm_per_rad: f64,
    /// RMS of the angle residual over the rows used [deg].
    pub angle_residual_rms_deg: f64,
    /// Worst absolute angle residual [deg].
    pub angle_residual_worst_deg: f64,
    /// Data row (1-based, header not counted) of the worst residual.
    pub angle_residual_worst_row: usize,
    /// Per-row angle residual, model − measured [deg], in file order; excluded rows are NaN-free: they are listed in `excluded_rows` and hold 0.
    pub angle_residual_deg: Vec<f64>,
    /// Rows (1-based) left out of the fit, with the reason in `excluded_reason`.
    pub excluded_rows: Vec<usize>,
    /// Why each excluded row was left out.
    pub excluded_reason: Vec<String>,
    /// Rows (1-based) the chosen reading reads with another up-motor duty.
    #[serde(default)]
    pub reread_rows: Vec<usize>,
    /// The up-motor duty [%] each of `reread_rows` is read with.
    #[serde(default)]
    pub reread_pwm_up_pct: Vec<f64>,
    /// The reading of the doubtful rows used (the one with the smaller RMS residual).
    #[serde(default)]
    pub reading: String,
    /// Every reading tried (SPEC §11), beside `readings_rms_deg` and `readings_worst_deg`.
    #[serde(default)]
    pub readings: Vec<String>,
    /// RMS angle residual of each reading tried [deg].
    #[serde(default)]
    pub readings_rms_deg: Vec<f64>,
    /// Worst angle residual of each reading tried [deg].
    #[serde(default)]
    pub readings_worst_deg: Vec<f64>,
    /// Fitted zero-throttle duty of the up ESC [%] (also in `motors.up`).
    #[serde(default = "nominal_zero_throttle_pct")]
    pub esc_zero_duty_up_pct: f64,
    /// Fitted zero-throttle duty of the down ESC [%] (also in `motors.down`).
    #[serde(default = "nominal_zero_throttle_pct")]
    pub esc_zero_duty_down_pct: f64,
}

/// One residual line of a dynamic fit: a session's axis.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ResidualSummary {
    /// Session (folder name).
    pub session: String,
    /// `pitch` or `yaw`.
    pub axis: String,
    /// Samples of this axis in the fit.
    pub samples: usize,
    /// RMS of simulated − recorded angle at the fitted values [deg].
    pub rms_deg: f64,
    /// The same at the start values [deg].
    pub start_rms_deg: f64,
}

/// How `dtras identify --dynamic` fitted the dynamic parameters to recorded sessions
/// (docs/identification.md). `fitted`, `value`, `std` and the rows and columns of
/// `correlation` are in the same order.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DynamicIdentificationReport {
    /// The sessions fitted (folders as given).
    pub sessions: Vec<String>,
    /// The parameter file the fit started from (every parameter not fitted keeps its value).
    pub start_params: String,
    /// How a candidate was simulated.
    pub simulation: String,
    /// Fitted parameters, named as `--fit` names them (`k_p`, `motors.down.esc_zero_duty_pct`).
    pub fitted: Vec<String>,
    /// Their start values, each in its parameter's unit.
    pub start: Vec<f64>,
    /// Their fitted values.
    pub value: Vec<f64>,
    /// Their standard deviations (1σ) at the optimum, corrected for residuals correlated in
    /// time: the sandwich (JᵀJ)⁻¹ S (JᵀJ)⁻¹ (docs/identification.md).
    pub std: Vec<f64>,
    /// The textbook σ (JᵀJ)⁻¹ ones, σ² = SSR/(N − p), which take the residuals as independent.
    #[serde(default)]
    pub std_white: Vec<f64>,
    /// Correlation matrix of the fitted values (row-major, `fitted` order).
    pub correlation: Vec<Vec<f64>>,
    /// Parameters asked for but not identifiable from these sessions (kept at the start value).
    #[serde(default)]
    pub not_identifiable: Vec<String>,
    /// Residual standard deviation σ = √(SSR/(N − p)) [encoder counts].
    pub residual_sigma_counts: f64,
    /// Samples N (both axes) and parameters p of the fit.
    pub samples: usize,
    /// Optimiser iterations (Nelder–Mead, then Gauss–Newton).
    pub iterations: Vec<u64>,
    /// Residuals per session and axis.
    pub residual: Vec<ResidualSummary>,
}

impl DynamicIdentificationReport {
    /// Check that the lists agree in length and every number is finite (σ ≥ 0).
    pub fn validate(&self) -> Result<(), SettingError> {
        let p = self.fitted.len();
        for (field, n) in [
            ("start", self.start.len()),
            ("value", self.value.len()),
            ("std", self.std.len()),
            ("correlation", self.correlation.len()),
        ] {
            if n != p {
                return Err(SettingError::new(
                    field,
                    format!("has {n} entries, `fitted` has {p}"),
                ));
            }
        }
        for (i, row) in self.correlation.iter().enumerate() {
            if row.len() != p {
                return Err(SettingError::new(
                    format!("correlation[{i}]"),
                    format!("has {} entries, `fitted` has {p}", row.len()),
                ));
            }
            if let Some(v) = row
                .iter()
                .find(|v| !(v.is_finite() && v.abs() <= 1.0 + 1e-9))
            {
                return Err(SettingError::new(
                    format!("correlation[{i}]"),
                    format!("must hold finite numbers in [-1, 1], got {v}"),
                ));
            }
        }
        for (field, list) in [("start", &self.start), ("value", &self.value)] {
            if let Some(v) = list.iter().find(|v| !v.is_finite()) {
                return Err(SettingError::new(
                    field,
                    format!("must be finite numbers, got {v}"),
                ));
            }
        }
        if !(self.std_white.is_empty() || self.std_white.len() == p) {
            return Err(SettingError::new(
                "std_white",
                format!("has {} entries, `fitted` has {p}", self.std_white.len()),
            ));
        }
        if let Some(v) = self
            .std
            .iter()
            .chain(&self.std_white)
            .find(|v| !(v.is_finite() && **v >= 0.0))
        {
            return Err(SettingError::new(
                "std",
                format!("must be finite numbers ≥ 0, got {v}"),
            ));
        }
        Ok(())
    }
}

/// A full parameter set (SPEC §2 table + propulsion §3).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ParamSet {
    /// Human-readable name.
    pub name: String,
    /// Main beam length l_m [m].
    pub l_m: Param,
    /// Tail beam length l_t [m].
    pub l_t: Param,
    /// Counterweight beam length l_c [m].
    pub l_c: Param,
    /// Main beam mass m_mb [kg].
    pub m_mb: Param,
    /// Tail beam mass m_tb [kg].
    pub m_tb: Param,
    /// Counterweight beam mass m_cb [kg].
    pub m_cb: Param,
    /// Pitch motor unit mass (two motors + props) m_mm [kg].
    pub m_mm: Param,
    /// Yaw motor unit mass m_tm [kg].
    pub m_tm: Param,
    /// Pitch unit holder mass m_ms [kg].
    pub m_ms: Param,
    /// Yaw unit holder mass m_ts [kg].
    pub m_ts: Param,
    /// Counterweight mass m_cm [kg].
    pub m_cm: Param,
    /// Gravitational acceleration g [m/s²].
    pub g: Param,
    /// Pitch viscous friction k_p [N·m·s/rad].
    pub k_p: Param,
    /// Yaw viscous friction k_y [N·m·s/rad].
    pub k_y: Param,
    /// Pitch cable stiffness k_cθ [N·m/rad].
    pub k_c_theta: Param,
    /// Pitch cable rest angle θ_c0 [rad].
    pub theta_c0: Param,
    /// Yaw cable stiffness k_cψ [N·m/rad].
    pub k_c_psi: Param,
    /// Pitch mechanical stop |θ| ≤ θ_max [rad].
    pub theta_max: Param,
    /// Motor speed time constant τ_m [s].
    pub tau_m: Param,
    /// Rotor reaction torque of the pitch motors on yaw per newton of net pitch thrust [N·m/N] (0 = off).
    pub yaw_reaction: Param,
    /// Air density ρ [kg/m³].
    pub rho: Param,
    /// Propeller radius R [m].
    pub prop_radius: Param,
    /// Pitch inertia scale s_θ: J_θ = s_θ (E l_t² + F l_m² + G l_c²) (dimensionless). Absent
    /// means 1; `dtras identify --dynamic` fits it (masses alone also move gravity).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub inertia_scale_theta: Option<Param>,
    /// Yaw inertia scale s_ψ: J_ψ(θ) = s_ψ (K1 cos²θ + K2 sin²θ) (dimensionless; absent = 1).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub inertia_scale_psi: Option<Param>,
    /// Motor curves.
    pub motors: PerMotor<MotorParams>,
    /// How the fitted values were obtained.
    pub identification: Option<IdentificationReport>,
    /// How the dynamic parameters were fitted to recordings, if they were.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub dynamic_identification: Option<DynamicIdentificationReport>,
}

impl ParamSet {
    /// Load and validate a parameter file.
    pub fn load(path: &Path) -> Result<Self, FileError> {
        Self::from_toml_str(&files::read_text(path)?, path)
    }

    /// Parse and validate TOML text (`path` is used in error messages).
    pub fn from_toml_str(text: &str, path: &Path) -> Result<Self, FileError> {
        let p: ParamSet = files::parse_toml(text, path)?;
        p.validate()
            .map_err(|e| FileError::setting(path, files::line_of_key(text, &e.field), e))?;
        Ok(p)
    }

    /// Serialise to TOML (the format identify writes).
    pub fn to_toml_string(&self) -> String {
        toml::to_string(self).unwrap_or_else(|e| format!("# serialisation failed: {e}\n"))
    }

    /// The scalar parameters by name, in file order (an inertia scale only when the file has
    /// it).
    pub fn scalars(&self) -> Vec<(&'static str, &Param)> {
        let mut v = vec![
            ("l_m", &self.l_m),
            ("l_t", &self.l_t),
            ("l_c", &self.l_c),
            ("m_mb", &self.m_mb),
            ("m_tb", &self.m_tb),
            ("m_cb", &self.m_cb),
            ("m_mm", &self.m_mm),
            ("m_tm", &self.m_tm),
            ("m_ms", &self.m_ms),
            ("m_ts", &self.m_ts),
            ("m_cm", &self.m_cm),
            ("g", &self.g),
            ("k_p", &self.k_p),
            ("k_y", &self.k_y),
            ("k_c_theta", &self.k_c_theta),
            ("theta_c0", &self.theta_c0),
            ("k_c_psi", &self.k_c_psi),
            ("theta_max", &self.theta_max),
            ("tau_m", &self.tau_m),
            ("yaw_reaction", &self.yaw_reaction),
            ("rho", &self.rho),
            ("prop_radius", &self.prop_radius),
        ];
        if let Some(p) = &self.inertia_scale_theta {
            v.push(("inertia_scale_theta", p));
        }
        if let Some(p) = &self.inertia_scale_psi {
            v.push(("inertia_scale_psi", p));
        }
        v
    }

    /// The pitch inertia scale s_θ (1 when the file has none).
    pub fn inertia_scale_theta_value(&self) -> f64 {
        self.inertia_scale_theta.as_ref().map_or(1.0, |p| p.value)
    }

    /// The yaw inertia scale s_ψ (1 when the file has none).
    pub fn inertia_scale_psi_value(&self) -> f64 {
        self.inertia_scale_psi.as_ref().map_or(1.0, |p| p.value)
    }

    /// Mutable access to a scalar parameter by name (for sweeps and the UI). An inertia scale
    /// the file lacks is added at its default (1) first.
    pub fn scalar_mut(&mut self, name: &str) -> Option<&mut Param> {
        Some(match name {
            "l_m" => &mut self.l_m,
            "l_t" => &mut self.l_t,
            "l_c" => &mut self.l_c,
            "m_mb" => &mut self.m_mb,
            "m_tb" => &mut self.m_tb,
            "m_cb" => &mut self.m_cb,
            "m_mm" => &mut self.m_mm,
            "m_tm" => &mut self.m_tm,
            "m_ms" => &mut self.m_ms,
            "m_ts" => &mut self.m_ts,
            "m_cm" => &mut self.m_cm,
            "g" => &mut self.g,
            "k_p" => &mut self.k_p,
            "k_y" => &mut self.k_y,
            "k_c_theta" => &mut self.k_c_theta,
            "theta_c0" => &mut self.theta_c0,
            "k_c_psi" => &mut self.k_c_psi,
            "theta_max" => &mut self.theta_max,
            "tau_m" => &mut self.tau_m,
            "yaw_reaction" => &mut self.yaw_reaction,
            "rho" => &mut self.rho,
            "prop_radius" => &mut self.prop_radius,
            "inertia_scale_theta" => self
                .inertia_scale_theta
                .get_or_insert_with(|| unit_inertia_scale("pitch")),
            "inertia_scale_psi" => self
                .inertia_scale_psi
                .get_or_insert_with(|| unit_inertia_scale("yaw")),
            _ => return None,
        })
    }

    /// Check every value: finite, positive where physics needs it.
    pub fn validate(&self) -> Result<(), SettingError> {
        for (name, p) in self.scalars() {
            if !p.value.is_finite() {
                return Err(SettingError::new(
                    format!("{name}.value"),
                    format!("must be a finite number, got {}", p.value),
                ));
            }
            let nonneg = !matches!(name, "theta_c0" | "yaw_reaction" | "k_c_theta" | "k_c_psi");
            if nonneg && p.value < 0.0 {
                return Err(SettingError::new(
                    format!("{name}.value"),
                    format!("must be ≥ 0, got {}", p.value),
                ));
            }
            let positive = matches!(
                name,
                "l_m"
                    | "l_t"
                    | "tau_m"
                    | "theta_max"
                    | "rho"
                    | "prop_radius"
                    | "inertia_scale_theta"
                    | "inertia_scale_psi"
            );
            if let Some(sd) = p.std {
                if !(sd.is_finite() && sd >= 0.0) {
                    return Err(SettingError::new(
                        format!("{name}.std"),
                        format!("must be a finite number ≥ 0, got {sd}"),
                    ));
                }
            }
            if positive && p.value <= 0.0 {
                return Err(SettingError::new(
                    format!("{name}.value"),
                    format!("must be > 0, got {}", p.value),
                ));
            }
        }
        if self.theta_max.value > std::f64::consts::FRAC_PI_2 {
            return Err(SettingError::new(
                "theta_max.value",
                format!("must be ≤ π/2 rad, got {}", self.theta_max.value),
            ));
        }
        if let Some(d) = &self.dynamic_identification {
            d.validate()
                .map_err(|e| e.within("dynamic_identification"))?;
        }
        for (name, m) in [
            ("down", &self.motors.down),
            ("up", &self.motors.up),
            ("left", &self.motors.left),
            ("right", &self.motors.right),
        ] {
            let d0 = m.esc_zero_duty_pct;
            // An ESC's zero throttle sits near the nominal 50 %: far off, the file is wrong.
            if !(d0.is_finite() && (40.0..=60.0).contains(&d0)) {
                return Err(SettingError::new(
                    format!("motors.{name}.esc_zero_duty_pct"),
                    format!("must be a finite duty in 40–60 %, got {d0}"),
                ));
            }
            if let Some(sd) = m.esc_zero_duty_std_pct {
                if !(sd.is_finite() && sd >= 0.0) {
                    return Err(SettingError::new(
                        format!("motors.{name}.esc_zero_duty_std_pct"),
                        format!("must be a finite number ≥ 0, got {sd}"),
                    ));
                }
            }
            m.curve()
                .validate()
                .map_err(|e| SettingError::new(format!("motors.{name}"), e.to_string()))?;
        }
        Ok(())
    }

    /// The propulsion model of this set.
    pub fn propulsion(&self) -> Propulsion {
        Propulsion {
            curves: self.motors.clone().map_ref(MotorParams::curve),
            tau_m_s: self.tau_m.value,
        }
    }
}

impl<T> crate::propulsion::PerMotor<T> {
    /// Apply `f` to a reference of every motor's value.
    pub fn map_ref<U>(&self, mut f: impl FnMut(&T) -> U) -> PerMotor<U> {
        PerMotor {
            down: f(&self.down),
            up: f(&self.up),
            left: f(&self.left),
            right: f(&self.right),
        }
    }
}
