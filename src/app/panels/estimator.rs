//! Estimator panel: type, every setting of the running estimator (Q and R diagonals on a log
//! scale), reset of the filter to the current true state.
//!
//! Settings are edited through their serde form, like the controller's. Must not: run a
//! filter itself.

use crate::app::fields::{is_covariance_key, value_fields_ui, ERROR_COLOR};
use crate::app::loop_handle::LoopCommand;
use crate::app::panel::Panel;
use crate::app::session::Session;
use crate::estimation::{EstimatorKind, EstimatorSection};
use crate::sim::SimCommand;

/// Every estimator kind, in menu order.
pub const ESTIMATOR_KINDS: [EstimatorKind; 5] = [
    EstimatorKind::Truth,
    EstimatorKind::Complementary,
    EstimatorKind::Kf,
    EstimatorKind::Ekf,
    EstimatorKind::Ukf,
];

/// Estimator settings.
#[derive(Debug, Default)]
pub struct EstimatorPanel {
    error: Option<String>,
}

impl EstimatorPanel {
    fn apply(&mut self, session: &mut Session, next: EstimatorSection) {
        self.error = session.apply_estimator(next).err();
    }
}

impl Panel for EstimatorPanel {
    fn name(&self) -> &'static str {
        "Estimator"
    }

    fn ui(&mut self, ui: &mut egui::Ui, session: &mut Session) {
        let current = session.scenario.file.estimator.clone();
        let mut kind = current.kind;
        ui.horizontal(|ui| {
            egui::ComboBox::from_label("type")
                .selected_text(kind.as_str())
                .show_ui(ui, |ui| {
                    for k in ESTIMATOR_KINDS {
                        ui.selectable_value(&mut kind, k, k.as_str());
                    }
                });
            if ui
                .button("Reset filter")
                .on_hover_text("Restart the estimate from the current true state")
                .clicked()
            {
                session.send(LoopCommand::Sim(SimCommand::ResetEstimator));
                session.info("estimator reset to the true state");
            }
        });
        if kind != current.kind {
            let mut next = current.clone();
            next.kind = kind;
            self.apply(session, next);
        }
        ui.separator();
        let key = kind.as_str();
        match serde_json::to_value(&current) {
            Ok(mut value) => {
                let mut changed = false;
                if let Some(sub) = value.get_mut(key) {
                    ui.label(egui::RichText::new(format!("{key} settings")).strong());
                    if sub.as_object().is_some_and(|m| m.is_empty()) {
                        ui.weak("no settings");
                    }
                    changed |= value_fields_ui(ui, key, sub, &is_covariance_key);
                } else {
                    ui.weak(format!(
                        "`{key}` has no settings in this build (it arrives with its estimator)."
                    ));
                }
                // Settings shared by several kinds (IMU pipeline, acceleration filter, …):
                // every table of the section that is not named after a kind.
                let kinds: Vec<&str> = ESTIMATOR_KINDS.iter().map(|k| k.as_str()).collect();
                let shared: Vec<String> = value
                    .as_object()
                    .map(|m| {
                        m.iter()
                            .filter(|(k, v)| {
                                v.is_object() && !kinds.contains(&k.as_str()) && *k != "kind"
                            })
                            .map(|(k, _)| k.clone())
                            .collect()
                    })
                    .unwrap_or_default();
                if kind != EstimatorKind::Truth {
                    for k in shared {
                        if let Some(sub) = value.get_mut(&k) {
                            ui.separator();
                            ui.label(egui::RichText::new(format!("{k} (shared)")).strong());
                            changed |= value_fields_ui(ui, &k, sub, &is_covariance_key);
                        }
                    }
                }
                if changed {
                    match serde_json::from_value::<EstimatorSection>(value) {
                        Ok(next) => self.apply(session, next),
                        Err(e) => self.error = Some(e.to_string()),
                    }
                }
            }
            Err(e) => self.error = Some(e.to_string()),
        }
        ui.label(
            egui::RichText::new("Q and R entries drag on a log scale; type a value to set it.")
                .small()
                .weak(),
        );
        if let Some(e) = &self.error {
            ui.colored_label(ERROR_COLOR, e);
        }
    }
}
