//! Changing one setting of a loaded scenario by its dotted path (`rates.control_hz`,
//! `controller.cfsf.pitch_down.k_p_per_s`, `params.k_p`), as sweeps, the app and tests do.
//!
//! The path is checked against the scenario's own schema (the scenario written out with
//! every default): a path that names no field is an error that lists the fields there, before
//! anything runs. The changed scenario is validated as a loaded one is.
//!
//! Must not: read the scenario file again (only the files it names, which are not kept in
//! its serialised form), run physics.

use super::{Scenario, ScenarioFile};
use crate::error::SettingError;
use crate::model::ParamSet;
use std::fmt;

/// A value to set at a dotted path.
#[derive(Debug, Clone, PartialEq)]
pub enum OverrideValue {
    /// A floating-point number.
    Float(f64),
    /// An integer (written as a float where the field is a float, e.g. gains).
    Int(i64),
    /// `true` or `false`.
    Bool(bool),
    /// Anything else (kinds, file names).
    Str(String),
}

impl OverrideValue {
    /// Read a value as written on a command line: integer, float, `true`/`false`, else a
    /// string (surrounding quotes removed).
    pub fn parse(s: &str) -> Self {
        let s = s.trim();
        if let Ok(i) = s.parse::<i64>() {
            Self::Int(i)
        } else if let Ok(f) = s.parse::<f64>() {
            Self::Float(f)
        } else if s == "true" || s == "false" {
            Self::Bool(s == "true")
        } else {
            Self::Str(s.trim_matches('"').to_string())
        }
    }

    /// The value as a number, if it is one.
    pub fn as_f64(&self) -> Option<f64> {
        match self {
            Self::Float(f) => Some(*f),
            Self::Int(i) => Some(*i as f64),
            _ => None,
        }
    }

    /// The TOML value to write where `existing` is (an integer stays a float in a float field).
    fn to_toml(&self, existing: Option<&toml::Value>) -> toml::Value {
        match self {
            Self::Int(i) if matches!(existing, Some(toml::Value::Float(_)) | None) => {
                toml::Value::Float(*i as f64)
            }
            Self::Int(i) => toml::Value::Integer(*i),
            Self::Float(f) => toml::Value::Float(*f),
            Self::Bool(b) => toml::Value::Boolean(*b),
            Self::Str(s) => toml::Value::String(s.clone()),
        }
    }
}

impl fmt::Display for OverrideValue {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Float(v) => write!(f, "{v}"),
            Self::Int(i) => write!(f, "{i}"),
            Self::Bool(b) => write!(f, "{b}"),
            Self::Str(s) => write!(f, "{s}"),
        }
    }
}

/// How a reason about a path that names no field starts.
const UNKNOWN: &str = "unknown setting";
/// The reason for a path with an empty segment (`a..b`).
const EMPTY_SEGMENT: &str = "empty path segment";

/// The sorted keys of a table, for "known fields" lists.
fn keys(t: &toml::Table) -> String {
    let mut k: Vec<&str> = t.keys().map(String::as_str).collect();
    k.sort_unstable();
    k.join(", ")
}

impl Scenario {
    /// This scenario with one setting changed. `path` is a dotted key of the scenario file
    /// (`sensors.imu.noise_scale`), `params.NAME` for a scalar parameter's value (SI, as in
    /// the parameter file) or `params` for another parameter file (relative to the scenario).
    /// A path that names no field, a value of the wrong type and a value out of range are
    /// errors naming the path.
    pub fn with_override(
        &self,
        path: &str,
        value: &OverrideValue,
    ) -> Result<Scenario, SettingError> {
        let parts: Vec<&str> = path.split('.').map(str::trim).collect();
        if parts.iter().any(|p| p.is_empty()) {
            return Err(SettingError::new(path, EMPTY_SEGMENT));
        }
        let mut next = self.clone();
        match parts.as_slice() {
            ["params"] => {
                let OverrideValue::Str(file) = value else {
                    return Err(SettingError::new(path, "must be a parameter file path"));
                };
                next.file.params = file.into();
                next.params = ParamSet::load(&self.base_dir().join(file))
                    .map_err(|e| SettingError::new(path, e.to_string()))?;
            }
            ["params", name] => {
                let v = value.as_f64().ok_or_else(|| {
                    SettingError::new(path, format!("must be a number, got `{value}`"))
                })?;
                let known = self
                    .params
                    .scalars()
                    .iter()
                    .map(|(n, _)| *n)
                    .collect::<Vec<_>>()
                    .join(", ");
                let p = next.params.scalar_mut(name).ok_or_else(|| {
                    SettingError::new(
                        path,
                        format!("{UNKNOWN}: no scalar parameter `{name}` (known: {known})"),
                    )
                })?;
                p.value = v;
                next.params.validate().map_err(|e| e.within("params"))?;
            }
            _ => {
                next.file = self.file_with(&parts, path, value)?;
                next.file
                    .load_files(&self.base_dir())
                    .map_err(|(key, e)| SettingError::new(key, e.to_string()))?;
                next.file.validate()?;
            }
        }
        Ok(next)
    }

    /// Check only that `path` names a setting of this scenario (with `sample`, a value of
    /// the kind the caller will set, for settings the file may leave out); a value out of
    /// range is not an error here.
    pub fn check_override_path(
        &self,
        path: &str,
        sample: &OverrideValue,
    ) -> Result<(), SettingError> {
        match self.with_override(path, sample) {
            Err(e) if e.reason.starts_with(UNKNOWN) || e.reason == EMPTY_SEGMENT => Err(e),
            _ => Ok(()),
        }
    }

    /// The scenario file with `parts` set to `value`, checked against the serialised schema.
    fn file_with(
        &self,
        parts: &[&str],
        path: &str,
        value: &OverrideValue,
    ) -> Result<ScenarioFile, SettingError> {
        let internal = |what: String| SettingError::new(path, what);
        let mut root = match toml::Value::try_from(&self.file) {
            Ok(toml::Value::Table(t)) => t,
            Ok(_) => return Err(internal("the scenario is not a table".into())),
            Err(e) => return Err(internal(format!("cannot write the scenario out: {e}"))),
        };
        let (last, init) = parts
            .split_last()
            .ok_or_else(|| internal("empty path".into()))?;
        let mut t = &mut root;
        let mut here = String::new();
        for p in init {
            let known = keys(t);
            let inside = if here.is_empty() {
                "the scenario".to_string()
            } else {
                format!("`{here}`")
            };
            t = match t.get_mut(*p) {
                Some(toml::Value::Table(sub)) => sub,
                Some(_) => {
                    return Err(internal(format!(
                        "`{p}` in {inside} is a value, not a section"
                    )))
                }
                None => {
                    return Err(internal(format!(
                        "{UNKNOWN}: {inside} has no `{p}` (it has: {known})"
                    )))
                }
            };
            here = if here.is_empty() {
                (*p).to_string()
            } else {
                format!("{here}.{p}")
            };
        }
        let existed = t.contains_key(*last);
        let known = keys(t);
        let new = value.to_toml(t.get(*last));
        t.insert((*last).to_string(), new);
        let inside = if here.is_empty() {
            "the scenario".to_string()
        } else {
            format!("`{here}`")
        };
        let unknown = || {
            internal(format!(
                "{UNKNOWN}: {inside} has no `{last}` (it has: {known})"
            ))
        };
        let file = toml::Value::Table(root)
            .try_into::<ScenarioFile>()
            .map_err(|e: toml::de::Error| {
                if existed {
                    internal(e.message().trim().to_string())
                } else {
                    unknown()
                }
            })?;
        // A key the schema does not know but a section without `deny_unknown_fields` would
        // ignore: it is not in the file written out again.
        if !existed && !has_path(&file, parts) {
            return Err(unknown());
        }
        Ok(file)
    }
}

/// Whether the written-out scenario has a value at `parts`.
fn has_path(file: &ScenarioFile, parts: &[&str]) -> bool {
    let Ok(mut v) = toml::Value::try_from(file) else {
        return false;
    };
    for p in parts {
        match v {
            toml::Value::Table(mut t) => match t.remove(*p) {
                Some(next) => v = next,
                None => return false,
            },
            _ => return false,
        }
    }
    true
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::Path;

    fn base() -> Scenario {
        Scenario::load(
            &Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/scenarios/step_cfsf.toml"),
        )
        .expect("shipped scenario loads")
    }

    #[test]
    fn override_sets_a_nested_gain_and_keeps_its_neighbours() {
        let b = base();
        let s = b
            .with_override(
                "controller.cfsf.pitch_down.k_p_per_s",
                &OverrideValue::Int(3),
            )
            .expect("known path");
        assert_eq!(s.file.controller.cfsf.pitch_down.k_p_per_s, 3.0);
        assert_eq!(
            s.file.controller.cfsf.pitch_down.k_v_per_s,
            b.file.controller.cfsf.pitch_down.k_v_per_s
        );
        let s = b
            .with_override("params.k_p", &OverrideValue::Float(0.01))
            .expect("param");
        assert_eq!(s.params.k_p.value, 0.01);
        let s = b
            .with_override("seed", &OverrideValue::Int(7))
            .expect("seed");
        assert_eq!(s.file.seed, 7);
    }

    #[test]
    fn unknown_path_is_an_error_naming_the_section_and_its_fields() {
        let b = base();
        let e = b
            .with_override("controller.cfsf.pitch_down.bogus", &OverrideValue::Int(1))
            .expect_err("no such gain");
        assert_eq!(e.field, "controller.cfsf.pitch_down.bogus");
        assert!(
            e.reason.starts_with(
                "unknown setting: `controller.cfsf.pitch_down` has no `bogus` (it has: "
            ),
            "{e}"
        );
        let e = b
            .with_override("nosuch.key", &OverrideValue::Int(1))
            .expect_err("no such section");
        assert!(e.reason.contains("the scenario has no `nosuch`"), "{e}");
        let e = b
            .with_override("params.nope", &OverrideValue::Int(1))
            .expect_err("no such parameter");
        assert!(e.reason.contains("no scalar parameter `nope`"), "{e}");
    }

    #[test]
    fn an_unset_optional_file_key_is_known_and_its_file_is_loaded() {
        let b = base();
        assert_eq!(b.file.controller.fuzzy.pitch_rules_csv, None);
        let rules = "../data/table_4_4_fuzzy_rules_yaw.csv";
        let s = b
            .with_override(
                "controller.fuzzy.pitch_rules_csv",
                &OverrideValue::Str(rules.into()),
            )
            .expect("optional key");
        assert_eq!(
            s.file.controller.fuzzy.pitch_rules,
            crate::control::fuzzy::RuleTable::thesis_yaw()
        );
        let e = b
            .with_override(
                "controller.fuzzy.pitch_rules_csv",
                &OverrideValue::Str("nope.csv".into()),
            )
            .expect_err("missing file");
        assert_eq!(e.field, "controller.fuzzy.pitch_rules_csv");
        assert!(e.reason.contains("nope.csv: cannot read"), "{e}");
    }

    #[test]
    fn out_of_range_and_wrong_type_are_errors_naming_the_field() {
        let b = base();
        let e = b
            .with_override("rates.plant_hz", &OverrideValue::Int(-5))
            .expect_err("negative rate");
        assert_eq!(e.field, "rates.plant_hz");
        let e = b
            .with_override("rates.plant_hz", &OverrideValue::Str("fast".into()))
            .expect_err("string rate");
        assert_eq!(e.field, "rates.plant_hz");
    }
}
