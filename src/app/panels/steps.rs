//! Steps tab, the step-tuning loop (issue 14 item 1): "Step now" on either axis; the steps
//! the session captured ([`crate::app::step_capture`]: every completed reference step with
//! its metrics and the gains in force) as an overlay of the last N responses, normalised by
//! their step size and labelled with their gains, so before and after a gain change show at
//! once; and a per-step table.
//!
//! Must not: measure a step itself (the capture does) or change a gain.

use crate::app::panel::Panel;
use crate::app::session::Session;
use crate::app::step_capture::CapturedStep;
use crate::trajectory::{Axis, Trajectory};
use egui_plot::{HLine, Legend, Line, Plot};

/// Colours of the overlaid responses, newest first.
const COLORS: [egui::Color32; 6] = [
    egui::Color32::from_rgb(0xff, 0x9f, 0x1c),
    egui::Color32::from_rgb(0x4f, 0x9d, 0xff),
    egui::Color32::from_rgb(0x5c, 0xd6, 0x5c),
    egui::Color32::from_rgb(0xe0, 0x4c, 0xe0),
    egui::Color32::from_rgb(0x20, 0xb8, 0x98),
    egui::Color32::from_rgb(0xb0, 0xb0, 0xb0),
];

/// The Steps tab's state.
#[derive(Debug)]
pub struct StepsPanel {
    /// Axis of "Step now" and of the overlay.
    pub axis: Axis,
    /// Size of "Step now" [deg].
    pub amplitude_deg: f64,
    /// Responses overlaid.
    pub overlay_n: usize,
    error: Option<String>,
}

impl Default for StepsPanel {
    fn default() -> Self {
        Self {
            axis: Axis::Pitch,
            amplitude_deg: 10.0,
            overlay_n: 4,
            error: None,
        }
    }
}

impl StepsPanel {
    fn step_now(&mut self, session: &mut Session, sign: f64) {
        let Some(now) = session.display_record().map(|r| r.t_s) else {
            return;
        };
        let tr = match self.axis {
            Axis::Pitch => &session.scenario.file.trajectory.pitch,
            Axis::Yaw => &session.scenario.file.trajectory.yaw,
        };
        let current = tr.eval(now).0.to_degrees();
        // A little ahead, so the step lands on a tick the loop has not run yet.
        let step = Trajectory::Step {
            initial_deg: current,
            final_deg: current + sign * self.amplitude_deg,
            at_s: now + 0.05,
        };
        match session.apply_trajectory(self.axis, step) {
            Ok(()) => self.error = None,
            Err(e) => self.error = Some(e),
        }
    }
}

impl Panel for StepsPanel {
    fn name(&self) -> &'static str {
        "Steps"
    }

    fn ui(&mut self, ui: &mut egui::Ui, session: &mut Session) {
        ui.horizontal(|ui| {
            ui.label("axis");
            ui.selectable_value(&mut self.axis, Axis::Pitch, "pitch");
            ui.selectable_value(&mut self.axis, Axis::Yaw, "yaw");
            ui.label("step");
            ui.add(
                egui::DragValue::new(&mut self.amplitude_deg)
                    .range(0.5..=60.0)
                    .speed(0.5)
                    .suffix(" °"),
            );
            if ui
                .button("Step now +")
                .on_hover_text("Step this axis's reference up by the step size from where it is")
                .clicked()
            {
                self.step_now(session, 1.0);
            }
            if ui.button("Step now −").clicked() {
                self.step_now(session, -1.0);
            }
        });
        ui.horizontal(|ui| {
            ui.label("measure up to");
            ui.add(
                egui::DragValue::new(&mut session.steps.window_s)
                    .range(0.5..=60.0)
                    .speed(0.1)
                    .suffix(" s"),
            );
            ui.label("overlay last");
            ui.add(egui::DragValue::new(&mut self.overlay_n).range(1..=COLORS.len()));
            if ui.button("Clear").clicked() {
                session.steps.clear();
            }
        });
        if let Some(e) = &self.error {
            ui.colored_label(crate::app::fields::ERROR_COLOR, e);
        }
        ui.label(
            egui::RichText::new(
                "A square-wave reference (Trajectory tab) repeats the step by itself; change a \
                 gain between steps and compare.",
            )
            .small()
            .weak(),
        );
        let axis = self.axis;
        let shown: Vec<&CapturedStep> = session
            .steps
            .captured()
            .rev()
            .filter(|c| c.axis == axis)
            .take(self.overlay_n)
            .collect();
        let name = match axis {
            Axis::Pitch => "(θ − θ₀) / Δθ_r",
            Axis::Yaw => "(ψ − ψ₀) / Δψ_r",
        };
        Plot::new("steps_overlay")
            .height(240.0)
            .legend(Legend::default().position(egui_plot::Corner::RightBottom))
            .x_axis_label("t − t_step [s]")
            .y_axis_label(name)
            .show(ui, |p| {
                p.hline(HLine::new("", 1.0).color(egui::Color32::GRAY).width(1.0));
                for (k, c) in shown.iter().enumerate() {
                    let label = format!("t = {:.1} s · {}", c.t_s, c.gains);
                    p.line(
                        Line::new(label, c.normalised.clone())
                            .color(COLORS[k % COLORS.len()])
                            .width(if k == 0 { 2.0 } else { 1.2 }),
                    );
                }
            });
        if shown.is_empty() {
            ui.weak("No completed step on this axis yet.");
        }
        ui.separator();
        egui::Grid::new("steps_table")
            .striped(true)
            .num_columns(8)
            .show(ui, |ui| {
                for h in [
                    "t [s]",
                    "axis",
                    "Δr [°]",
                    "OS [%]",
                    "t_peak [s]",
                    "t_s [s]",
                    "e_ss [°]",
                    "gains",
                ] {
                    ui.strong(h);
                }
                ui.end_row();
                for c in session.steps.captured().rev() {
                    let m = &c.metrics;
                    ui.label(format!("{:.2}", c.t_s));
                    ui.label(match c.axis {
                        Axis::Pitch => "pitch",
                        Axis::Yaw => "yaw",
                    });
                    ui.label(format!("{:+.1}", m.step_deg));
                    ui.label(format!("{:.1}", m.overshoot_pct));
                    ui.label(format!("{:.3}", m.peak_time_s));
                    ui.label(
                        m.settling_time_s
                            .map_or("—".to_string(), |v| format!("{v:.3}")),
                    );
                    ui.label(format!("{:.3}", m.steady_state_error_deg));
                    ui.label(egui::RichText::new(&c.gains).small());
                    ui.end_row();
                }
            });
    }
}
