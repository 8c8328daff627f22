//! Source panel: where the loop's data come from (Simulation now; Hardware arrives with the
//! hardware issue and is shown disabled), and what the session runs.

use crate::app::panel::Panel;
use crate::app::session::Session;

/// The data source.
#[derive(Debug, Default)]
pub struct SourcePanel;

impl Panel for SourcePanel {
    fn name(&self) -> &'static str {
        "Source"
    }

    fn ui(&mut self, ui: &mut egui::Ui, session: &mut Session) {
        ui.horizontal(|ui| {
            let _ = ui.selectable_label(true, "Simulation");
            ui.add_enabled(false, egui::Button::selectable(false, "Hardware"))
                .on_disabled_hover_text("The hardware link comes with its own issue.");
        });
        ui.separator();
        let f = &session.scenario.file;
        egui::Grid::new("source_grid")
            .num_columns(2)
            .striped(true)
            .show(ui, |ui| {
                ui.label("scenario");
                ui.label(&f.name);
                ui.end_row();
                ui.label("file");
                ui.label(
                    session
                        .scenario
                        .path
                        .as_ref()
                        .map_or("(built in)".to_string(), |p| p.display().to_string()),
                );
                ui.end_row();
                ui.label("rates [Hz]");
                ui.label(format!(
                    "plant {} · IMU {} · control {}",
                    f.rates.plant_hz, f.rates.imu_hz, f.rates.control_hz
                ));
                ui.end_row();
                ui.label("seed");
                ui.label(f.seed.to_string());
                ui.end_row();
                ui.label("controller");
                ui.label(f.controller.kind.as_str());
                ui.end_row();
                ui.label("estimator");
                ui.label(f.estimator.kind.as_str());
                ui.end_row();
                ui.label("parameters");
                ui.label(if session.params_edited {
                    format!("{} (edited)", session.scenario.params.name)
                } else {
                    session.scenario.params.name.clone()
                });
                ui.end_row();
            });
        if !f.description.is_empty() {
            ui.separator();
            ui.label(egui::RichText::new(&f.description).italics());
        }
    }
}
