//! Input fields that refuse bad values with an inline message, and a generic editor for the
//! numeric settings of a controller or estimator (edited through their serde form, so gains
//! added to a configuration struct appear in the panel without UI code).
//!
//! Units and ranges come from the field name's suffix (SPEC §1 naming: `_pct`, `_deg`, `_s`,
//! …); the configuration's own `validate` has the last word. Must not: apply anything.

use egui::{Color32, DragValue, RichText};
use std::cell::RefCell;
use std::ops::RangeInclusive;

/// Colour of inline error messages.
pub const ERROR_COLOR: Color32 = Color32::from_rgb(0xff, 0x6b, 0x6b);

const UNIT_TABLE: &[(&str, &str, f64, f64)] = &[
    ("_pct", "%", 0.0, 100.0),
    ("_dps2", "°/s²", -1.0e5, 1.0e5),
    ("_dps", "°/s", -1.0e4, 1.0e4),
    ("_deg2", "°²", 0.0, 1.0e6),
    ("_deg", "°", -360.0, 360.0),
    ("_hz", "Hz", 0.0, 1.0e5),
    ("_rad_s", "rad/s", -1.0e4, 1.0e4),
    ("_rad", "rad", -10.0, 10.0),
    ("_nm", "N·m", -100.0, 100.0),
    ("_n", "N", -100.0, 100.0),
    ("_ms", "ms", 0.0, 1.0e6),
    ("_s", "s", 0.0, 1.0e6),
    ("_m", "m", 0.0, 100.0),
    ("_kg", "kg", 0.0, 100.0),
];

fn suffix_unit(key: &str) -> Option<(&'static str, f64, f64)> {
    UNIT_TABLE
        .iter()
        .find(|(suffix, ..)| key.ends_with(suffix))
        .map(|(_, unit, lo, hi)| (*unit, *lo, *hi))
}

/// Unit shown and range allowed for a setting, from its name's suffix. A gain named
/// `<quantity>_per_<quantity>` (`k_a_pct_per_dps2`, `k_p_per_s`) gets the quotient unit
/// (`%/(°/s²)`, `1/s`) and a symmetric range.
pub fn unit_and_range(key: &str) -> (String, RangeInclusive<f64>) {
    if let Some(i) = key.rfind("_per_") {
        let (num, den) = (&key[..i], &key[i + 4..]);
        if let Some((den_unit, ..)) = suffix_unit(den) {
            let num_unit = suffix_unit(num).map_or("1", |(u, ..)| u);
            let den_unit = if den_unit.contains('/') {
                format!("({den_unit})")
            } else {
                den_unit.to_string()
            };
            return (format!("{num_unit}/{den_unit}"), -1.0e4..=1.0e4);
        }
    }
    match suffix_unit(key) {
        Some((unit, lo, hi)) => (unit.to_string(), lo..=hi),
        None => (String::new(), -1.0e6..=1.0e6),
    }
}

fn fmt_bound(v: f64) -> String {
    if v.abs() >= 1.0e4 {
        format!("{v:e}")
    } else {
        format!("{v}")
    }
}

/// A number field (drag or click and type). A typed value that is not a finite number in
/// `range` is refused: the value stays and a message appears beside the field until the next
/// accepted change. `name` is the field's accessible name. Returns true when the value changed.
pub fn number_ui(
    ui: &mut egui::Ui,
    name: &str,
    value: &mut f64,
    range: RangeInclusive<f64>,
    unit: &str,
) -> bool {
    let id = ui.scope_id().with(("number_field", name));
    let (lo, hi) = (*range.start(), *range.end());
    let refused: RefCell<Option<String>> = RefCell::new(None);
    let unit_owned = unit.to_string();
    let parser = |text: &str| -> Option<f64> {
        let t = text.trim().trim_end_matches(unit_owned.as_str()).trim();
        let reason = match t.parse::<f64>() {
            Err(_) => format!("`{t}` is not a number"),
            Ok(v) if !v.is_finite() => "must be a finite number".to_string(),
            Ok(v) if v < lo || v > hi => format!(
                "must be in [{}, {}]{}",
                fmt_bound(lo),
                fmt_bound(hi),
                if unit_owned.is_empty() {
                    String::new()
                } else {
                    format!(" {unit_owned}")
                }
            ),
            Ok(v) => return Some(v),
        };
        *refused.borrow_mut() = Some(reason);
        None
    };
    let span = (hi - lo).abs();
    let speed = if span.is_finite() && span <= 1.0e3 {
        span / 1000.0
    } else {
        (value.abs() * 0.01).max(0.001)
    };
    let suffix = if unit.is_empty() {
        String::new()
    } else {
        format!(" {unit}")
    };
    let response = ui.add(
        DragValue::new(value)
            .range(range.clone())
            .speed(speed)
            .max_decimals(6)
            .suffix(suffix)
            .custom_parser(parser),
    );
    name_widget(ui, &response, name);
    let changed = response.changed();
    let new_refusal = refused.into_inner();
    let message = ui.data_mut(|d| {
        if let Some(m) = new_refusal {
            d.insert_temp(id, m);
        } else if changed {
            d.remove_temp::<String>(id);
        }
        d.get_temp::<String>(id)
    });
    if let Some(m) = message {
        ui.label(RichText::new(m).color(ERROR_COLOR).small());
    }
    changed
}

/// A strictly positive number edited on a log scale (dragging changes the exponent), e.g. a
/// covariance diagonal. Typed values must be finite and in `range` (both bounds > 0).
pub fn log_number_ui(
    ui: &mut egui::Ui,
    name: &str,
    value: &mut f64,
    range: RangeInclusive<f64>,
) -> bool {
    let id = ui.scope_id().with(("log_field", name));
    let (lo, hi) = (range.start().max(f64::MIN_POSITIVE), *range.end());
    let refused: RefCell<Option<String>> = RefCell::new(None);
    let mut exponent = value.clamp(lo, hi).log10();
    // A typed value is kept exactly (10^log10(v) can differ from v in the last bit).
    let accepted: std::cell::Cell<Option<f64>> = std::cell::Cell::new(None);
    let parser = |text: &str| -> Option<f64> {
        let reason = match text.trim().parse::<f64>() {
            Err(_) => format!("`{}` is not a number", text.trim()),
            Ok(v) if !v.is_finite() => "must be a finite number".to_string(),
            Ok(v) if v < lo || v > hi => format!("must be in [{lo:e}, {hi:e}]"),
            Ok(v) => {
                accepted.set(Some(v));
                return Some(v.log10());
            }
        };
        *refused.borrow_mut() = Some(reason);
        None
    };
    let response = ui.add(
        DragValue::new(&mut exponent)
            .range(lo.log10()..=hi.log10())
            .speed(0.01)
            .custom_formatter(|e, _| format!("{:.3e}", 10f64.powf(e)))
            .custom_parser(parser),
    );
    name_widget(ui, &response, name);
    let changed = response.changed();
    if changed {
        *value = accepted.get().unwrap_or_else(|| 10f64.powf(exponent));
    }
    let new_refusal = refused.into_inner();
    let message = ui.data_mut(|d| {
        if let Some(m) = new_refusal {
            d.insert_temp(id, m);
        } else if changed {
            d.remove_temp::<String>(id);
        }
        d.get_temp::<String>(id)
    });
    if let Some(m) = message {
        ui.label(RichText::new(m).color(ERROR_COLOR).small());
    }
    changed
}

/// Give a widget its accessible name (a drag value's own label is its changing value text,
/// and in edit mode it is a text field with the same id).
pub fn name_widget(ui: &egui::Ui, response: &egui::Response, name: &str) {
    ui.ctx()
        .accesskit_node_builder(response.id, |node| node.set_label(name));
}

/// Whether a setting is a covariance entry edited on a log scale (Q and R diagonals).
pub fn is_covariance_key(key: &str) -> bool {
    let k = key.to_ascii_lowercase();
    k == "q" || k == "r" || k.starts_with("q_") || k.starts_with("r_")
}

/// Edit every number, boolean and numeric array inside a serde value, recursively. `path`
/// is the dotted path of `value` (also the accessible-name prefix of each field); `log_scale`
/// decides which keys are edited on a log scale. Returns true when anything changed.
pub fn value_fields_ui(
    ui: &mut egui::Ui,
    path: &str,
    value: &mut serde_json::Value,
    log_scale: &dyn Fn(&str) -> bool,
) -> bool {
    fields_ui(ui, path, "", value, log_scale)
}

/// Fields of an object; a key without a unit suffix takes its unit from `parent_key`
/// (`duties_pct.down` is in %).
fn fields_ui(
    ui: &mut egui::Ui,
    path: &str,
    parent_key: &str,
    value: &mut serde_json::Value,
    log_scale: &dyn Fn(&str) -> bool,
) -> bool {
    let mut changed = false;
    let serde_json::Value::Object(map) = value else {
        return leaf_ui(ui, path, parent_key, value, log_scale(parent_key));
    };
    let nested: Vec<String> = map
        .iter()
        .filter(|(_, v)| v.is_object())
        .map(|(k, _)| k.clone())
        .collect();
    egui::Grid::new(ui.scope_id().with(("grid", path)))
        .num_columns(2)
        .striped(true)
        .show(ui, |ui| {
            for (key, v) in map.iter_mut() {
                if v.is_object() {
                    continue;
                }
                let full = join(path, key);
                let unit_key = unit_key(key, parent_key);
                let (unit, _) = unit_and_range(unit_key);
                let unit = unit.as_str();
                let label = if unit.is_empty() {
                    key.clone()
                } else {
                    format!("{key} [{unit}]")
                };
                ui.label(label);
                ui.horizontal_wrapped(|ui| {
                    changed |= leaf_ui(ui, &full, unit_key, v, log_scale(key));
                });
                ui.end_row();
            }
        });
    for key in nested {
        if let Some(v) = map.get_mut(&key) {
            let full = join(path, &key);
            egui::CollapsingHeader::new(key.clone())
                .id_salt(("nested", &full))
                .default_open(true)
                .show(ui, |ui| {
                    changed |= fields_ui(ui, &full, unit_key(&key, parent_key), v, log_scale);
                });
        }
    }
    changed
}

fn unit_key<'k>(key: &'k str, parent_key: &'k str) -> &'k str {
    if unit_and_range(key).0.is_empty() {
        parent_key
    } else {
        key
    }
}

fn join(path: &str, key: &str) -> String {
    if path.is_empty() {
        key.to_string()
    } else {
        format!("{path}.{key}")
    }
}

/// One non-object value: number, bool, array, or something shown read-only.
fn leaf_ui(ui: &mut egui::Ui, full: &str, key: &str, v: &mut serde_json::Value, log: bool) -> bool {
    match v {
        serde_json::Value::Number(n) => {
            if let (Some(i), false) = (n.as_i64(), n.is_f64()) {
                let mut x = i;
                let r = ui.add(DragValue::new(&mut x));
                name_widget(ui, &r, full);
                if r.changed() {
                    *v = serde_json::Value::from(x);
                    return true;
                }
                return false;
            }
            let mut x = n.as_f64().unwrap_or(0.0);
            let (unit, range) = unit_and_range(key);
            let unit = unit.as_str();
            let changed = if log {
                log_number_ui(ui, full, &mut x, 1.0e-12..=1.0e6)
            } else {
                number_ui(ui, full, &mut x, range, unit)
            };
            if changed {
                if let Some(num) = serde_json::Number::from_f64(x) {
                    *v = serde_json::Value::Number(num);
                    return true;
                }
            }
            false
        }
        serde_json::Value::Bool(b) => ui.name_inputs(full, |ui| ui.checkbox(b, "")).changed(),
        serde_json::Value::Array(items) => {
            let mut changed = false;
            let rows = items.iter().any(|x| x.is_array());
            if rows {
                ui.vertical(|ui| {
                    for (i, item) in items.iter_mut().enumerate() {
                        ui.horizontal(|ui| {
                            changed |= leaf_ui(ui, &format!("{full}[{i}]"), key, item, log);
                        });
                    }
                });
            } else {
                for (i, item) in items.iter_mut().enumerate() {
                    changed |= leaf_ui(ui, &format!("{full}[{i}]"), key, item, log);
                }
            }
            changed
        }
        serde_json::Value::Null => {
            ui.weak("none");
            false
        }
        serde_json::Value::String(s) => {
            ui.label(s.as_str());
            false
        }
        serde_json::Value::Object(_) => fields_ui(ui, full, key, v, &|_| log),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn units_come_from_name_suffixes_and_quotients() {
        assert_eq!(unit_and_range("duty_ceiling_pct").0, "%");
        assert_eq!(unit_and_range("k_a_pct_per_dps2").0, "%/(°/s²)");
        assert_eq!(unit_and_range("k_p_per_s").0, "1/s");
        assert_eq!(unit_and_range("kp").0, "");
        assert!(
            is_covariance_key("q_diag") && is_covariance_key("R") && !is_covariance_key("rate")
        );
    }
}
