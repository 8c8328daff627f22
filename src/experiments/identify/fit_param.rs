//! The parameters a dynamic fit may move, by the names the parameter file uses (`k_p`,
//! `tau_m`, `inertia_scale_theta`, `motors.down.esc_zero_duty_pct`, …), and the scaling
//! the optimiser sees them in: ln(p / p₀) for a parameter that must stay positive, (p − p₀)/s
//! for one that may change sign (s its start magnitude or a typical size), so one unit of the
//! search is a comparable change for every parameter and a step never leaves the physical
//! range of a positive one.
//!
//! Must not: simulate, or read files.

use super::IdentifyError;
use crate::model::ParamSet;
use crate::propulsion::MOTOR_NAMES;

/// What a fitted name addresses in the parameter set.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Target {
    /// A scalar parameter (`ParamSet::scalar_mut`).
    Scalar(&'static str),
    /// The ESC zero-throttle duty of a motor (index in down, up, left, right).
    EscZero(usize),
}

/// How the optimiser's coordinate x maps to the parameter's value p.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Scaling {
    /// p = p₀ eˣ (positive parameters).
    Log,
    /// p = p₀ + s x.
    Linear(f64),
}

/// One fitted parameter: its name, where it lives, its start value and scaling.
#[derive(Debug, Clone, PartialEq)]
pub struct FitParam {
    /// The name as `--fit` takes it and reports show it.
    pub name: String,
    /// Value in the start parameter set [unit].
    pub start: f64,
    /// Its unit (as in the parameter file).
    pub unit: String,
    target: Target,
    scaling: Scaling,
}

/// Scalars that may change sign (the rest must be ≥ 0 or > 0, `ParamSet::validate`).
const SIGNED: [&str; 4] = ["theta_c0", "yaw_reaction", "k_c_theta", "k_c_psi"];

/// Scalars that only a dynamic fit adds to a parameter file (absent = 1).
pub const INERTIA_SCALES: [&str; 2] = ["inertia_scale_theta", "inertia_scale_psi"];

/// The default set for the axes a recording excites: per axis its viscous friction and
/// inertia scale, and the motor time constant (SPEC §11: "motor time constant, friction and
/// inertia come from dynamic data"). Cable springs and ESC offsets are fitted statically
/// (`dtras identify`); name them with `--fit` to refit them.
pub fn default_names(excited: [bool; 2]) -> Vec<String> {
    let mut v = Vec::new();
    if excited[0] {
        v.extend(["k_p", "inertia_scale_theta"]);
    }
    if excited[1] {
        v.extend(["k_y", "inertia_scale_psi"]);
    }
    if excited[0] || excited[1] {
        v.push("tau_m");
    }
    v.into_iter().map(str::to_string).collect()
}

/// The path of a motor's ESC zero-throttle duty, as `--fit` takes it.
pub fn esc_name(motor: &str) -> String {
    format!("motors.{motor}.esc_zero_duty_pct")
}

/// Every name a fit accepts on `base`.
pub fn known_names(base: &ParamSet) -> Vec<String> {
    let mut v: Vec<String> = base
        .scalars()
        .iter()
        .map(|(n, _)| (*n).to_string())
        .collect();
    for s in INERTIA_SCALES {
        if !v.iter().any(|n| n == s) {
            v.push(s.to_string());
        }
    }
    v.extend(MOTOR_NAMES.iter().map(|m| esc_name(m)));
    v
}

impl FitParam {
    /// The parameter `name` of `base`, or why it cannot be fitted.
    pub fn parse(name: &str, base: &ParamSet) -> Result<Self, IdentifyError> {
        let name = name.trim();
        let unknown = || IdentifyError::UnknownParameter {
            name: name.to_string(),
            known: known_names(base).join(", "),
        };
        let (target, start, unit) =
            if let Some(i) = MOTOR_NAMES.iter().position(|m| esc_name(m) == name) {
                let mut probe = base.clone();
                let d0 = motor_mut(&mut probe, i).esc_zero_duty_pct;
                (Target::EscZero(i), d0, "%".to_string())
            } else {
                let stat = static_name(name).ok_or_else(unknown)?;
                // An inertia scale the file lacks starts at its default, 1.
                let mut probe = base.clone();
                let p = probe.scalar_mut(stat).ok_or_else(unknown)?;
                (Target::Scalar(stat), p.value, p.unit.clone())
            };
        let scaling = match target {
            Target::EscZero(_) => Scaling::Linear(1.0),
            Target::Scalar(n) if !SIGNED.contains(&n) && start > 0.0 => Scaling::Log,
            Target::Scalar(_) if start.abs() > 0.0 => Scaling::Linear(start.abs()),
            // A signed value at zero: steps of a typical size (1 mrad, 1e-3 N·m/rad).
            Target::Scalar(_) => Scaling::Linear(1e-3),
        };
        Ok(Self {
            name: name.to_string(),
            start,
            unit,
            target,
            scaling,
        })
    }

    /// The value at optimiser coordinate `x` (x = 0 is the start).
    pub fn value_at(&self, x: f64) -> f64 {
        match self.scaling {
            Scaling::Log => self.start * x.exp(),
            Scaling::Linear(s) => self.start + s * x,
        }
    }

    /// dp/dx at `x` (turns the covariance of x into that of p).
    pub fn slope_at(&self, x: f64) -> f64 {
        match self.scaling {
            Scaling::Log => self.start * x.exp(),
            Scaling::Linear(s) => s,
        }
    }

    /// Whether the search moves this parameter by ratios (ln p).
    pub fn is_log(&self) -> bool {
        matches!(self.scaling, Scaling::Log)
    }

    /// Set this parameter in `set` to `value`.
    pub fn apply(&self, set: &mut ParamSet, value: f64) {
        match self.target {
            Target::EscZero(i) => motor_mut(set, i).esc_zero_duty_pct = value,
            Target::Scalar(n) => {
                if let Some(p) = set.scalar_mut(n) {
                    p.value = value;
                }
            }
        }
    }

    /// Record the fit in `set`: value, provenance fitted, its σ and where it came from.
    pub fn record(&self, set: &mut ParamSet, value: f64, std: Option<f64>, source: &str) {
        self.apply(set, value);
        match self.target {
            Target::EscZero(i) => {
                let m = motor_mut(set, i);
                m.esc_zero_duty_std_pct = std;
                m.provenance = crate::model::Provenance::Fitted;
                m.source = format!("{}; ESC zero throttle: {source}", m.source);
            }
            Target::Scalar(n) => {
                if let Some(p) = set.scalar_mut(n) {
                    p.std = std;
                    p.provenance = crate::model::Provenance::Fitted;
                    p.source = source.to_string();
                }
            }
        }
    }
}

/// `name` as the `&'static str` `scalar_mut` matches (the known scalar names are static).
fn static_name(name: &str) -> Option<&'static str> {
    const SCALARS: [&str; 24] = [
        "l_m",
        "l_t",
        "l_c",
        "m_mb",
        "m_tb",
        "m_cb",
        "m_mm",
        "m_tm",
        "m_ms",
        "m_ts",
        "m_cm",
        "g",
        "k_p",
        "k_y",
        "k_c_theta",
        "theta_c0",
        "k_c_psi",
        "theta_max",
        "tau_m",
        "yaw_reaction",
        "rho",
        "prop_radius",
        "inertia_scale_theta",
        "inertia_scale_psi",
    ];
    SCALARS.iter().copied().find(|s| *s == name)
}

fn motor_mut(set: &mut ParamSet, i: usize) -> &mut crate::model::params::MotorParams {
    let m = &mut set.motors;
    match i {
        0 => &mut m.down,
        1 => &mut m.up,
        2 => &mut m.left,
        _ => &mut m.right,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::Path;

    fn base() -> ParamSet {
        ParamSet::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/params/default.toml"))
            .expect("default params")
    }

    #[test]
    fn positive_parameters_move_by_ratios_and_signed_ones_linearly() {
        let b = base();
        let k = FitParam::parse("k_p", &b).expect("k_p");
        assert!(k.is_log());
        assert!((k.value_at(0.0) - b.k_p.value).abs() < 1e-15);
        assert!((k.value_at(2f64.ln()) - 2.0 * b.k_p.value).abs() < 1e-15);
        let s = FitParam::parse("inertia_scale_psi", &b).expect("scale");
        assert_eq!(s.start, 1.0);
        let c = FitParam::parse("k_c_theta", &b).expect("cable");
        assert!(!c.is_log());
        assert!((c.value_at(1.0) - 2.0 * b.k_c_theta.value).abs() < 1e-15);
        // Every known name parses.
        for n in known_names(&b) {
            FitParam::parse(&n, &b).expect(&n);
        }
        let e = FitParam::parse("motors.up.esc_zero_duty_pct", &b).expect("esc");
        assert!((e.value_at(0.5) - b.motors.up.esc_zero_duty_pct - 0.5).abs() < 1e-12);
        let mut set = b.clone();
        e.apply(&mut set, 50.75);
        assert_eq!(set.motors.up.esc_zero_duty_pct, 50.75);
    }

    #[test]
    fn an_unknown_name_is_one_error_listing_the_known_ones() {
        let e = FitParam::parse("k_pp", &base()).expect_err("unknown");
        let msg = e.to_string();
        assert!(
            msg.starts_with("unknown parameter `k_pp` in --fit"),
            "{msg}"
        );
        assert!(msg.contains("motors.left.esc_zero_duty_pct"), "{msg}");
        assert!(!msg.contains('\n'));
    }
}
