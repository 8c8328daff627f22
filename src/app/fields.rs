//! Input fields that refuse bad values with an inline message, and the generic editor of a
//! controller's or estimator's settings ([`settings_ui`]): it draws whatever the
//! configuration reports through [`crate::settings::Fields`], so a gain added to a
//! configuration struct (with its line in `settings::catalog`) appears in the panel without
//! UI code, with its label, tooltip and unit.
//!
//! Units and ranges come from the field name's suffix (SPEC §1 naming: `_pct`, `_deg`, `_s`,
//! …, in `settings::units`); the configuration's own `validate` has the last word. Must not:
//! apply anything, or hold label and tooltip text of its own (that is the catalog's).

use crate::settings::{join, unit_and_range, FieldMeta, FieldMut, FieldVisitorMut, Fields, Scale};
use egui::{Color32, DragValue, RichText};
use std::cell::RefCell;
use std::ops::RangeInclusive;

/// Colour of inline error messages.
pub const ERROR_COLOR: Color32 = Color32::from_rgb(0xff, 0x6b, 0x6b);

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

/// A label with its unit from the suffix: `K_P — position gain [1/s]` (no brackets without a
/// unit).
pub fn label_with_unit(label: &str, unit: &str) -> String {
    if unit.is_empty() {
        label.to_string()
    } else {
        format!("{label} [{unit}]")
    }
}

/// Edit every field `fields` reports, in place: leaves in a two-column grid (label with unit
/// and tooltip, then the value), groups below them (the top level as headed sections, deeper
/// ones collapsible). `table` is the scenario table the fields belong to (`controller`), named
/// in each tooltip with the field's dotted path; that path (`cfsf.pitch_down.k_p_per_s`,
/// `ekf.r_diag_deg2[1]`) is also each value widget's accessible name. Returns whether any
/// value changed this frame.
pub fn settings_ui(ui: &mut egui::Ui, table: &str, fields: &mut dyn Fields) -> bool {
    block_ui(ui, table, "", "", fields, 0, &mut false)
}

/// One table: its leaves, then its groups. Returns whether anything changed.
fn block_ui(
    ui: &mut egui::Ui,
    table: &str,
    path: &str,
    parent_key: &str,
    fields: &mut dyn Fields,
    depth: usize,
    after_section: &mut bool,
) -> bool {
    let mut changed = false;
    if has_leaves(fields) {
        egui::Grid::new(ui.scope_id().with(("settings_grid", path)))
            .num_columns(2)
            .striped(true)
            .show(ui, |ui| {
                let mut rows = Rows {
                    ui,
                    table,
                    path,
                    parent_key,
                    changed: false,
                };
                fields.visit_mut(&mut rows);
                changed |= rows.changed;
            });
    }
    let mut groups = Groups {
        ui,
        table,
        path,
        parent_key,
        depth,
        changed: false,
        after_section,
    };
    fields.visit_mut(&mut groups);
    changed | groups.changed
}

fn has_leaves(fields: &mut dyn Fields) -> bool {
    struct Any(bool);
    impl FieldVisitorMut for Any {
        fn field(&mut self, _: &FieldMeta, value: FieldMut<'_>) {
            self.0 |= !matches!(value, FieldMut::Group(_));
        }
    }
    let mut any = Any(false);
    fields.visit_mut(&mut any);
    any.0
}

/// Tooltip: the catalog's meaning and equation, then where the value lives in a scenario.
fn tooltip(meta: &FieldMeta, table: &str, full: &str) -> String {
    format!("{}\n\nScenario: {}", meta.help, join(table, full))
}

/// Draws the leaf fields of one table as grid rows (groups are left to [`Groups`]).
struct Rows<'a, 'u> {
    ui: &'u mut egui::Ui,
    table: &'a str,
    path: &'a str,
    parent_key: &'a str,
    changed: bool,
}

impl FieldVisitorMut for Rows<'_, '_> {
    fn field(&mut self, meta: &FieldMeta, value: FieldMut<'_>) {
        let full = join(self.path, meta.key);
        let unit_key = meta.unit_key(self.parent_key);
        let unit = unit_and_range(unit_key).0;
        let range = meta.allowed_range(unit_key);
        let tip = tooltip(meta, self.table, &full);
        let ui = &mut *self.ui;
        match value {
            FieldMut::Group(_) => return,
            FieldMut::Numbers(xs) if !meta.elements.is_empty() => {
                // One row per entry, each with its own unit (angles °², rates (°/s)²).
                ui.label(RichText::new(meta.label).strong())
                    .on_hover_text(tip.as_str());
                ui.end_row();
                for (i, x) in xs.iter_mut().enumerate() {
                    let (label, unit) = meta.elements.get(i).map_or_else(
                        || (format!("{} [{i}]", meta.label), unit.clone()),
                        |e| (e.label.to_string(), meta.element_unit(i, self.parent_key)),
                    );
                    ui.label(format!("  {}", label_with_unit(&label, &unit)))
                        .on_hover_text(tip.as_str());
                    let name = format!("{full}[{i}]");
                    ui.horizontal(|ui| {
                        self.changed |=
                            number_field(ui, &name, x, meta.scale, range.clone(), &unit);
                    });
                    ui.end_row();
                }
                return;
            }
            FieldMut::Number(x) => {
                ui.label(label_with_unit(meta.label, &unit))
                    .on_hover_text(tip.as_str());
                ui.horizontal_wrapped(|ui| {
                    self.changed |= number_field(ui, &full, x, meta.scale, range, &unit);
                });
            }
            FieldMut::Numbers(xs) => {
                ui.label(label_with_unit(meta.label, &unit))
                    .on_hover_text(tip.as_str());
                ui.horizontal_wrapped(|ui| {
                    for (i, x) in xs.iter_mut().enumerate() {
                        let name = format!("{full}[{i}]");
                        self.changed |=
                            number_field(ui, &name, x, meta.scale, range.clone(), &unit);
                    }
                });
            }
            FieldMut::Flag(b) => {
                ui.label(meta.label).on_hover_text(tip.as_str());
                self.changed |= ui.name_inputs(&full, |ui| ui.checkbox(b, "")).changed();
            }
            FieldMut::Choice(c) => {
                ui.label(meta.label).on_hover_text(tip.as_str());
                let options = c.options();
                let mut index = c.index();
                let selected = options.get(index).copied().unwrap_or("?");
                let response = egui::ComboBox::from_id_salt(("settings_choice", full.as_str()))
                    .selected_text(selected)
                    .show_ui(ui, |ui| {
                        for (i, name) in options.iter().enumerate() {
                            ui.selectable_value(&mut index, i, *name);
                        }
                    })
                    .response;
                name_widget(ui, &response, &full);
                if index != c.index() {
                    self.changed |= c.set_index(index);
                }
            }
            FieldMut::Text(text) => {
                ui.label(meta.label).on_hover_text(tip.as_str());
                if text == "none" {
                    ui.weak(text);
                } else {
                    ui.label(text);
                }
            }
        }
        ui.end_row();
    }
}

/// A number on the field's scale: log-scale entries drag the exponent.
fn number_field(
    ui: &mut egui::Ui,
    name: &str,
    x: &mut f64,
    scale: Scale,
    range: RangeInclusive<f64>,
    unit: &str,
) -> bool {
    match scale {
        Scale::Log => log_number_ui(ui, name, x, range),
        Scale::Linear => number_ui(ui, name, x, range, unit),
    }
}

/// Draws the groups of one table (after its grid of leaves).
struct Groups<'a, 'u> {
    ui: &'u mut egui::Ui,
    table: &'a str,
    path: &'a str,
    parent_key: &'a str,
    depth: usize,
    changed: bool,
    /// Whether a top-level section was drawn before (a separator goes between them).
    after_section: &'u mut bool,
}

impl FieldVisitorMut for Groups<'_, '_> {
    fn field(&mut self, meta: &FieldMeta, value: FieldMut<'_>) {
        let FieldMut::Group(group) = value else {
            return;
        };
        let full = join(self.path, meta.key);
        let unit_key = meta.unit_key(self.parent_key).to_string();
        let tip = tooltip(meta, self.table, &full);
        let (table, depth) = (self.table, self.depth);
        if depth == 0 {
            // A kind's table or a shared one: a headed section, separated from the previous.
            if *self.after_section {
                self.ui.separator();
            }
            *self.after_section = true;
            self.ui
                .label(RichText::new(meta.label).strong())
                .on_hover_text(tip.as_str());
            self.changed |= block_ui(self.ui, table, &full, &unit_key, group, 1, &mut false);
        } else {
            let mut changed = false;
            let response = egui::CollapsingHeader::new(meta.label)
                .id_salt(("settings_group", full.as_str()))
                .default_open(true)
                .show(self.ui, |ui| {
                    changed = block_ui(ui, table, &full, &unit_key, group, depth + 1, &mut false);
                });
            response.header_response.on_hover_text(tip.as_str());
            self.changed |= changed;
        }
    }
}
