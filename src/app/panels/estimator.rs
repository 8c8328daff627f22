//! Estimator panel: type, every setting of the running estimator (Q and R diagonals on a log
//! scale), reset of the filter to the current true state.
//!
//! Settings are edited through their typed fields, like the controller's; each Q and R entry
//! has its own row and unit (°² for the angles, (°/s)² for the rates). Must not: run a filter
//! itself.

use crate::app::fields::{settings_ui, ERROR_COLOR};
use crate::app::loop_handle::LoopCommand;
use crate::app::panel::Panel;
use crate::app::session::Session;
use crate::estimation::{EstimatorKind, EstimatorSection};
use crate::settings::catalog::estimator_has_own_settings;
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
        // Edited on a copy of the section as it runs now, validated once when applied.
        let mut next = session.scenario.file.estimator.clone();
        if !estimator_has_own_settings(next.kind) {
            ui.weak(format!(
                "`{}` has no settings of its own; it runs the shared IMU pipeline.",
                next.kind.as_str()
            ));
        }
        if settings_ui(ui, "estimator", &mut next) {
            self.apply(session, next);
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
