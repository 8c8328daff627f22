//! Trajectory panel: the reference of each axis (type and parameters), a table editor for
//! variable steps (add, remove, edit rows), loading a CSV, and a preview plot. Valid edits
//! apply live; an invalid table stays a draft here with its message until it is fixed.
//!
//! Must not: evaluate references for the loop (the simulation does).

use crate::app::fields::{number_ui, ERROR_COLOR};
use crate::app::file_dialog::{browse_button, FileKind, FilePicker, Mode};
use crate::app::panel::Panel;
use crate::app::session::Session;
use crate::trajectory::{Axis, Trajectory};
use crate::units::rad_to_deg;
use std::path::PathBuf;

/// Names of the trajectory types, as in scenario files.
const TYPES: [&str; 7] = [
    "constant",
    "step",
    "variable_step",
    "square",
    "sine",
    "cosine",
    "csv",
];

fn type_name(t: &Trajectory) -> &'static str {
    match t {
        Trajectory::Constant { .. } => "constant",
        Trajectory::Step { .. } => "step",
        Trajectory::VariableStep { .. } => "variable_step",
        Trajectory::Sine { .. } => "sine",
        Trajectory::Cosine { .. } => "cosine",
        Trajectory::Square { .. } => "square",
        Trajectory::Csv { .. } => "csv",
    }
}

/// A starting point for a newly chosen type (keeps the current level where it can).
fn switch_type(t: &Trajectory, name: &str) -> Option<Trajectory> {
    let level = rad_to_deg(t.eval(0.0).0);
    Some(match name {
        "constant" => Trajectory::Constant { value_deg: level },
        "step" => Trajectory::Step {
            initial_deg: level,
            final_deg: level + 10.0,
            at_s: 1.0,
        },
        "variable_step" => Trajectory::VariableStep {
            initial_deg: level,
            times_s: vec![2.0, 6.0],
            values_deg: vec![level + 10.0, level - 10.0],
        },
        "square" => Trajectory::Square {
            amplitude_deg: 10.0,
            period_s: 8.0,
            offset_deg: level,
            start_s: 1.0,
        },
        "sine" => Trajectory::Sine {
            amplitude_deg: 10.0,
            omega_rad_s: std::f64::consts::TAU / 5.0,
            offset_deg: level,
            phase_rad: 0.0,
        },
        "cosine" => Trajectory::Cosine {
            amplitude_deg: 10.0,
            omega_rad_s: std::f64::consts::TAU / 5.0,
            offset_deg: level,
            phase_rad: 0.0,
        },
        _ => return None,
    })
}

/// One axis's editing state.
#[derive(Debug, Default)]
struct AxisEditor {
    /// An edit that did not validate, with the session value it was made from.
    draft: Option<(Trajectory, Trajectory)>,
    error: Option<String>,
    csv_path: String,
    /// Load `csv_path` on the next frame (picked in the file dialog).
    load_requested: bool,
}

/// Reference trajectories.
#[derive(Debug, Default)]
pub struct TrajectoryPanel {
    axes: [AxisEditor; 2],
    files: FilePicker<Axis>,
}

fn axis_name(axis: Axis) -> &'static str {
    match axis {
        Axis::Pitch => "pitch",
        Axis::Yaw => "yaw",
    }
}

fn session_trajectory(session: &Session, axis: Axis) -> &Trajectory {
    match axis {
        Axis::Pitch => &session.scenario.file.trajectory.pitch,
        Axis::Yaw => &session.scenario.file.trajectory.yaw,
    }
}

/// Edit the parameters of one trajectory; true when something changed.
fn params_ui(ui: &mut egui::Ui, prefix: &str, t: &mut Trajectory) -> bool {
    let mut changed = false;
    let angle = -360.0..=360.0;
    let mut row = |ui: &mut egui::Ui, label: &str, key: &str, v: &mut f64, r, unit| {
        ui.label(label);
        ui.horizontal(|ui| changed |= number_ui(ui, &format!("{prefix}.{key}"), v, r, unit));
        ui.end_row();
    };
    egui::Grid::new(("trajectory_params", prefix))
        .num_columns(2)
        .show(ui, |ui| match t {
            Trajectory::Constant { value_deg } => {
                row(ui, "value", "value_deg", value_deg, angle.clone(), "°");
            }
            Trajectory::Step {
                initial_deg,
                final_deg,
                at_s,
            } => {
                row(
                    ui,
                    "initial",
                    "initial_deg",
                    initial_deg,
                    angle.clone(),
                    "°",
                );
                row(ui, "final", "final_deg", final_deg, angle.clone(), "°");
                row(ui, "at", "at_s", at_s, 0.0..=1.0e5, "s");
            }
            Trajectory::VariableStep { initial_deg, .. } => {
                row(
                    ui,
                    "initial",
                    "initial_deg",
                    initial_deg,
                    angle.clone(),
                    "°",
                );
            }
            Trajectory::Sine {
                amplitude_deg,
                omega_rad_s,
                offset_deg,
                phase_rad,
            }
            | Trajectory::Cosine {
                amplitude_deg,
                omega_rad_s,
                offset_deg,
                phase_rad,
            } => {
                row(
                    ui,
                    "amplitude",
                    "amplitude_deg",
                    amplitude_deg,
                    angle.clone(),
                    "°",
                );
                row(ui, "ω", "omega_rad_s", omega_rad_s, 0.0..=100.0, "rad/s");
                row(ui, "offset", "offset_deg", offset_deg, angle.clone(), "°");
                row(ui, "phase", "phase_rad", phase_rad, -10.0..=10.0, "rad");
            }
            Trajectory::Square {
                amplitude_deg,
                period_s,
                offset_deg,
                start_s,
            } => {
                row(
                    ui,
                    "amplitude",
                    "amplitude_deg",
                    amplitude_deg,
                    angle.clone(),
                    "°",
                );
                row(ui, "period", "period_s", period_s, 0.1..=1.0e4, "s");
                row(ui, "offset", "offset_deg", offset_deg, angle.clone(), "°");
                row(ui, "first step", "start_s", start_s, 0.0..=1.0e5, "s");
            }
            Trajectory::Csv { file, times_s, .. } => {
                ui.label("file");
                ui.label(file.display().to_string());
                ui.end_row();
                ui.label("points");
                ui.label(times_s.len().to_string());
                ui.end_row();
            }
        });
    changed
}

/// The variable-step table: one row per step (time, value), add and remove.
fn step_table_ui(
    ui: &mut egui::Ui,
    prefix: &str,
    times: &mut Vec<f64>,
    values: &mut Vec<f64>,
) -> bool {
    let mut changed = false;
    let mut remove = None;
    egui::Grid::new(("step_table", prefix))
        .num_columns(4)
        .striped(true)
        .show(ui, |ui| {
            ui.strong("#");
            ui.strong("from time [s]");
            ui.strong("value [°]");
            ui.label("");
            ui.end_row();
            for i in 0..times.len().min(values.len()) {
                ui.label((i + 1).to_string());
                ui.horizontal(|ui| {
                    changed |= number_ui(
                        ui,
                        &format!("{prefix}.times_s[{i}]"),
                        &mut times[i],
                        0.0..=1.0e5,
                        "s",
                    );
                });
                ui.horizontal(|ui| {
                    changed |= number_ui(
                        ui,
                        &format!("{prefix}.values_deg[{i}]"),
                        &mut values[i],
                        -360.0..=360.0,
                        "°",
                    );
                });
                if ui
                    .small_button("Remove")
                    .on_hover_text("Remove this row")
                    .clicked()
                {
                    remove = Some(i);
                }
                ui.end_row();
            }
        });
    if let Some(i) = remove {
        times.remove(i);
        values.remove(i);
        changed = true;
    }
    if ui
        .button("Add row")
        .on_hover_text("A new step 5 s after the last one")
        .clicked()
    {
        let t = times.last().map_or(1.0, |t| t + 5.0);
        let v = values.last().copied().unwrap_or(0.0);
        times.push(t);
        values.push(v);
        changed = true;
    }
    changed
}

impl TrajectoryPanel {
    fn axis_ui(&mut self, ui: &mut egui::Ui, session: &mut Session, axis: Axis) {
        let idx = usize::from(axis == Axis::Yaw);
        let name = axis_name(axis);
        let live = session_trajectory(session, axis).clone();
        let ed = &mut self.axes[idx];
        if ed.draft.as_ref().is_some_and(|(_, base)| *base != live) {
            ed.draft = None;
            ed.error = None;
        }
        let mut t = ed.draft.as_ref().map_or(live.clone(), |(d, _)| d.clone());
        let mut changed = false;
        let mut chosen = type_name(&t);
        egui::ComboBox::from_id_salt(("trajectory_type", name))
            .selected_text(chosen)
            .show_ui(ui, |ui| {
                for ty in TYPES {
                    if ty == "csv" {
                        continue;
                    }
                    ui.selectable_value(&mut chosen, ty, ty);
                }
            });
        if chosen != type_name(&t) {
            if let Some(n) = switch_type(&t, chosen) {
                t = n;
                changed = true;
            }
        }
        changed |= params_ui(ui, name, &mut t);
        if let Trajectory::VariableStep {
            times_s,
            values_deg,
            ..
        } = &mut t
        {
            changed |= step_table_ui(ui, name, times_s, values_deg);
        }
        ui.horizontal(|ui| {
            ui.label("CSV");
            ui.add(
                egui::TextEdit::singleline(&mut ed.csv_path)
                    .hint_text(format!("{name} reference CSV (t_s,value_deg)"))
                    .desired_width(180.0),
            );
            browse_button(
                ui,
                &mut self.files,
                axis,
                FileKind::TrajectoryCsv,
                Mode::Open,
                &format!("{name} reference CSV"),
                &ed.csv_path,
                &session.recent,
            );
            if ui.button("Load").clicked() || std::mem::take(&mut ed.load_requested) {
                let path = PathBuf::from(ed.csv_path.trim());
                match Trajectory::load_csv(&path) {
                    Ok((times_s, values_deg)) => {
                        session.recent.push(FileKind::TrajectoryCsv, &path);
                        t = Trajectory::Csv {
                            file: std::fs::canonicalize(&path).unwrap_or(path),
                            times_s,
                            values_deg,
                        };
                        changed = true;
                    }
                    Err(e) => ed.error = Some(e.to_string()),
                }
            }
        });
        if changed {
            match session.apply_trajectory(axis, t.clone()) {
                Ok(()) => {
                    ed.draft = None;
                    ed.error = None;
                }
                Err(e) => {
                    ed.draft = Some((t, live));
                    ed.error = Some(format!("not applied: {e}"));
                }
            }
        }
        if let Some(e) = &ed.error {
            ui.colored_label(ERROR_COLOR, e);
        }
    }
}

fn preview_ui(ui: &mut egui::Ui, session: &Session) {
    let tr = &session.scenario.file.trajectory;
    let mut end = session
        .scenario
        .file
        .duration_s
        .max(session.history.end_s());
    for t in [&tr.pitch, &tr.yaw] {
        if let Some(last) = t.step_times(1.0e5).last() {
            end = end.max(last + 2.0);
        }
    }
    let n = 400;
    let sample = |t: &Trajectory| -> Vec<[f64; 2]> {
        (0..=n)
            .map(|i| {
                let x = end * f64::from(i) / f64::from(n);
                [x, rad_to_deg(t.eval(x).0)]
            })
            .collect()
    };
    egui_plot::Plot::new("trajectory_preview")
        .height(150.0)
        .legend(egui_plot::Legend::default())
        .x_axis_label("t [s]")
        .y_axis_label("angle [°]")
        .allow_scroll(false)
        .show(ui, |p| {
            p.line(egui_plot::Line::new("θ_r pitch", sample(&tr.pitch)));
            p.line(egui_plot::Line::new("ψ_r yaw", sample(&tr.yaw)));
        });
}

impl Panel for TrajectoryPanel {
    fn name(&self) -> &'static str {
        "Trajectory"
    }

    fn ui(&mut self, ui: &mut egui::Ui, session: &mut Session) {
        for axis in [Axis::Pitch, Axis::Yaw] {
            let title = match axis {
                Axis::Pitch => "Pitch θ_r",
                Axis::Yaw => "Yaw ψ_r",
            };
            egui::CollapsingHeader::new(title)
                .id_salt(("trajectory_axis", axis_name(axis)))
                .default_open(true)
                .show(ui, |ui| self.axis_ui(ui, session, axis));
        }
        if let Some((axis, path)) = self.files.show(ui.ctx()) {
            let ed = &mut self.axes[usize::from(axis == Axis::Yaw)];
            ed.csv_path = path.display().to_string();
            ed.load_requested = true;
            ui.ctx().request_repaint();
        }
        ui.separator();
        ui.label("Preview");
        preview_ui(ui, session);
    }
}
