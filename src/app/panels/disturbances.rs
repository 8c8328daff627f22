//! Disturbances panel: a push (torque for a duration) on a button, hold-and-release at an
//! angle, and the sensor noise scale.

use crate::app::fields::{number_ui, ERROR_COLOR};
use crate::app::loop_handle::LoopCommand;
use crate::app::panel::Panel;
use crate::app::session::Session;
use crate::sim::SimCommand;
use crate::trajectory::Axis;
use crate::units::deg_to_rad;

/// Disturbance controls.
#[derive(Debug)]
pub struct DisturbancesPanel {
    push_torque_nm: f64,
    push_duration_s: f64,
    hold_axis: Axis,
    hold_angle_deg: f64,
    holding: bool,
    error: Option<String>,
}

impl Default for DisturbancesPanel {
    fn default() -> Self {
        Self {
            push_torque_nm: 0.05,
            push_duration_s: 0.2,
            hold_axis: Axis::Pitch,
            hold_angle_deg: 20.0,
            holding: false,
            error: None,
        }
    }
}

impl Panel for DisturbancesPanel {
    fn name(&self) -> &'static str {
        "Disturbances"
    }

    fn ui(&mut self, ui: &mut egui::Ui, session: &mut Session) {
        ui.label(egui::RichText::new("Push").strong());
        egui::Grid::new("push_grid").num_columns(2).show(ui, |ui| {
            ui.label("torque");
            ui.horizontal(|ui| {
                number_ui(
                    ui,
                    "push torque_nm",
                    &mut self.push_torque_nm,
                    -2.0..=2.0,
                    "N·m",
                )
            });
            ui.end_row();
            ui.label("duration");
            ui.horizontal(|ui| {
                number_ui(
                    ui,
                    "push duration_s",
                    &mut self.push_duration_s,
                    0.001..=10.0,
                    "s",
                )
            });
            ui.end_row();
        });
        ui.horizontal(|ui| {
            for (label, axis) in [("Push pitch", Axis::Pitch), ("Push yaw", Axis::Yaw)] {
                if ui.button(label).clicked() {
                    session.send(LoopCommand::Sim(SimCommand::Push {
                        axis,
                        torque_nm: self.push_torque_nm,
                        duration_s: self.push_duration_s,
                    }));
                    session.info(format!(
                        "push {:.3} N·m for {:.2} s",
                        self.push_torque_nm, self.push_duration_s
                    ));
                }
            }
        });
        ui.separator();
        ui.label(egui::RichText::new("Hold and release").strong());
        ui.horizontal(|ui| {
            ui.radio_value(&mut self.hold_axis, Axis::Pitch, "pitch");
            ui.radio_value(&mut self.hold_axis, Axis::Yaw, "yaw");
            ui.label("angle");
            number_ui(
                ui,
                "hold angle_deg",
                &mut self.hold_angle_deg,
                -85.0..=85.0,
                "°",
            );
        });
        ui.horizontal(|ui| {
            if ui
                .button(if self.holding { "Hold again" } else { "Hold" })
                .clicked()
            {
                session.send(LoopCommand::Sim(SimCommand::Hold {
                    axis: self.hold_axis,
                    angle_rad: deg_to_rad(self.hold_angle_deg),
                }));
                self.holding = true;
            }
            if ui
                .add_enabled(self.holding, egui::Button::new("Release"))
                .clicked()
            {
                session.send(LoopCommand::Sim(SimCommand::Release));
                self.holding = false;
            }
            if self.holding {
                ui.colored_label(egui::Color32::YELLOW, "holding");
            }
        });
        ui.separator();
        ui.label(egui::RichText::new("Sensor noise").strong());
        let mut k = session.scenario.file.sensors.imu.noise_scale;
        let changed = ui
            .horizontal(|ui| {
                ui.label("scale");
                let a = ui
                    .name_inputs("noise scale slider", |ui| {
                        ui.add(egui::Slider::new(&mut k, 0.0..=10.0).logarithmic(false))
                    })
                    .changed();
                a
            })
            .inner;
        if changed {
            self.error = session.apply_noise_scale(k).err();
        }
        ui.label(
            egui::RichText::new("0 = noiseless IMU, 1 = the thesis's measured noise.")
                .small()
                .weak(),
        );
        if let Some(e) = &self.error {
            ui.colored_label(ERROR_COLOR, e);
        }
    }
}
