//! Controller panel: type selector and every setting of the running controller, applied
//! live; snapshot/restore of the whole set, undo, reset to the scenario's values.
//!
//! The settings are edited in place through their typed fields ([`settings_ui`] over
//! [`crate::settings::Fields`]), so a gain added to a controller's configuration struct (and
//! its line in `settings::catalog`) shows up here with its label, tooltip and unit without
//! panel code; data loaded from files (the duty schedule) stays in the edited copy. Must
//! not: build or step a controller itself.

use crate::app::fields::{settings_ui, ERROR_COLOR};
use crate::app::panel::Panel;
use crate::app::session::Session;
use crate::control::{ControllerKind, ControllerSection};

/// Every controller kind, in menu order.
pub const CONTROLLER_KINDS: [ControllerKind; 5] = [
    ControllerKind::OpenLoop,
    ControllerKind::Cfsf,
    ControllerKind::Pid,
    ControllerKind::Fuzzy,
    ControllerKind::Lqr,
];

/// Undo steps kept.
const UNDO_MAX: usize = 100;
/// Edits closer together than this [s] (one drag) make one undo step.
const UNDO_MERGE_S: f64 = 0.75;

/// Controller settings.
#[derive(Debug, Default)]
pub struct ControllerPanel {
    undo: Vec<ControllerSection>,
    last_edit_time: f64,
    snapshots: Vec<(String, ControllerSection)>,
    error: Option<String>,
}

impl ControllerPanel {
    fn apply(&mut self, ui: &egui::Ui, session: &mut Session, next: ControllerSection) {
        let before = session.scenario.file.controller.clone();
        match session.apply_controller(next) {
            Ok(()) => {
                let now = ui.input(|i| i.time);
                if self.undo.is_empty() || now - self.last_edit_time > UNDO_MERGE_S {
                    self.undo.push(before);
                    if self.undo.len() > UNDO_MAX {
                        self.undo.remove(0);
                    }
                }
                self.last_edit_time = now;
                self.error = None;
            }
            Err(e) => self.error = Some(e),
        }
    }
}

impl Panel for ControllerPanel {
    fn name(&self) -> &'static str {
        "Controller"
    }

    fn ui(&mut self, ui: &mut egui::Ui, session: &mut Session) {
        let current = session.scenario.file.controller.clone();
        let mut kind = current.kind;
        egui::ComboBox::from_label("type")
            .selected_text(kind.as_str())
            .show_ui(ui, |ui| {
                for k in CONTROLLER_KINDS {
                    ui.selectable_value(&mut kind, k, k.as_str());
                }
            });
        if kind != current.kind {
            let mut next = current.clone();
            next.kind = kind;
            self.apply(ui, session, next);
        }
        ui.horizontal(|ui| {
            if ui
                .add_enabled(!self.undo.is_empty(), egui::Button::new("Undo"))
                .clicked()
            {
                if let Some(prev) = self.undo.pop() {
                    match session.apply_controller(prev) {
                        Ok(()) => self.error = None,
                        Err(e) => self.error = Some(e),
                    }
                }
            }
            if ui.button("Snapshot").clicked() {
                let t = session.handle.shared().sim_time_s();
                let name = format!("#{} at t = {t:.1} s", self.snapshots.len() + 1);
                self.snapshots.push((name, current.clone()));
            }
            if ui
                .button("Reset to defaults")
                .on_hover_text("The controller settings of the loaded scenario file")
                .clicked()
            {
                let defaults = session.loaded.file.controller.clone();
                self.apply(ui, session, defaults);
            }
        });
        if !self.snapshots.is_empty() {
            let mut restore = None;
            let mut remove = None;
            egui::CollapsingHeader::new(format!("Snapshots ({})", self.snapshots.len()))
                .default_open(true)
                .show(ui, |ui| {
                    for (i, (name, _)) in self.snapshots.iter().enumerate() {
                        ui.horizontal(|ui| {
                            ui.label(name);
                            if ui.small_button("Restore").clicked() {
                                restore = Some(i);
                            }
                            if ui.small_button("Remove").on_hover_text("Forget").clicked() {
                                remove = Some(i);
                            }
                        });
                    }
                });
            if let Some(i) = restore {
                if let Some((_, s)) = self.snapshots.get(i) {
                    let s = s.clone();
                    self.apply(ui, session, s);
                }
            }
            if let Some(i) = remove {
                self.snapshots.remove(i);
            }
        }
        ui.separator();

        // Edited on a copy of the section as it runs now (a kind chosen above included),
        // validated once when applied.
        let mut next = session.scenario.file.controller.clone();
        let changed = settings_ui(ui, "controller", &mut next);
        if changed {
            self.apply(ui, session, next);
        }
        if let Some(e) = &self.error {
            ui.colored_label(ERROR_COLOR, e);
        }
    }
}
