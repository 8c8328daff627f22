//! Recording tab: record the current run (simulated or on the rig) into a session folder, and
//! open a recorded session for replay: scrub it (plots and the 3D view follow the cursor),
//! re-run another estimator over its raw sensor data and overlay the result.
//!
//! The menu bar's "Record" / "Stop" button ([`record_button_ui`]) does the same as this
//! tab's start and stop. (Labels are plain words: the bundled fonts have no ● or ■ glyph.) Must not: write files or run an estimator itself (the session and
//! the core do).

use crate::app::fields::{number_ui, ERROR_COLOR};
use crate::app::file_dialog::{browse_button, FileKind, FilePicker, Mode};
use crate::app::panel::Panel;
use crate::app::panels::estimator::ESTIMATOR_KINDS;
use crate::app::session::Session;
use crate::estimation::EstimatorKind;
use egui::{Color32, RichText};
use std::path::PathBuf;

/// Colour of the recording indicator.
const REC_COLOR: Color32 = Color32::from_rgb(0xe0, 0x3c, 0x3c);

/// What the tab's folder dialog picks.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Pick {
    /// The folder the next recording goes to.
    RecordDir,
    /// A recorded session to replay.
    Replay,
}

/// The Recording tab's state.
#[derive(Debug)]
pub struct RecordingPanel {
    replay_dir: String,
    kind: EstimatorKind,
    files: FilePicker<Pick>,
}

impl Default for RecordingPanel {
    fn default() -> Self {
        Self {
            replay_dir: String::new(),
            kind: EstimatorKind::Ukf,
            files: FilePicker::default(),
        }
    }
}

/// Paint the recording dot (red while recording, grey otherwise).
fn rec_dot(ui: &mut egui::Ui, on: bool) {
    let (rect, _) = ui.allocate_exact_size(egui::vec2(12.0, 12.0), egui::Sense::hover());
    let color = if on { REC_COLOR } else { Color32::GRAY };
    ui.painter().circle_filled(rect.center(), 5.0, color);
}

/// The menu bar's record button: "Record" into the Recording tab's folder, "Stop" while
/// recording, with the rows written so far.
pub fn record_button_ui(ui: &mut egui::Ui, session: &mut Session) {
    rec_dot(ui, session.recording.is_some());
    match &session.recording {
        Some(r) => {
            let st = r.writer.status();
            if ui
                .button(RichText::new("Stop").color(REC_COLOR))
                .on_hover_text(format!("Stop recording to {}", r.writer.dir().display()))
                .clicked()
            {
                session.stop_recording();
            }
            ui.colored_label(
                REC_COLOR,
                format!(
                    "REC {} rows, t = {:.1} s",
                    st.rows,
                    st.last_t_s.unwrap_or(0.0)
                ),
            );
        }
        None => {
            if ui
                .button("Record")
                .on_hover_text(format!(
                    "Record this run into {} (folder set in the Recording tab)",
                    session.record_dir
                ))
                .clicked()
            {
                let dir = PathBuf::from(session.record_dir.trim());
                if let Err(e) = session.start_recording(&dir) {
                    session.error(e);
                }
            }
        }
    }
}

/// The rerun toggle: whether the next recording also logs to rerun, and where.
#[cfg(feature = "rerun")]
fn rerun_ui(ui: &mut egui::Ui, session: &mut Session) {
    use crate::app::session::RerunChoice;
    let idle = session.recording.is_none();
    ui.add_enabled_ui(idle, |ui| {
        ui.horizontal(|ui| {
            let mut on = session.rerun != RerunChoice::Off;
            if ui
                .checkbox(&mut on, "also log to rerun")
                .on_hover_text(
                    "Every row and event of the recording also goes to rerun (docs/rerun.md)",
                )
                .changed()
            {
                session.rerun = if on {
                    RerunChoice::SessionFile
                } else {
                    RerunChoice::Off
                };
            }
            if on {
                let label = |c: &RerunChoice| match c {
                    RerunChoice::Off => "off",
                    RerunChoice::SessionFile => "session.rrd in the folder",
                    RerunChoice::Spawn => "spawn a viewer",
                    RerunChoice::Connect(_) => "connect to a viewer",
                };
                egui::ComboBox::from_id_salt("rerun target")
                    .selected_text(label(&session.rerun))
                    .show_ui(ui, |ui| {
                        for c in [
                            RerunChoice::SessionFile,
                            RerunChoice::Spawn,
                            RerunChoice::Connect(String::new()),
                        ] {
                            let selected = std::mem::discriminant(&c)
                                == std::mem::discriminant(&session.rerun);
                            if ui.selectable_label(selected, label(&c)).clicked() && !selected {
                                session.rerun = c;
                            }
                        }
                    });
            }
        });
        if let RerunChoice::Connect(addr) = &mut session.rerun {
            ui.horizontal(|ui| {
                ui.label("address");
                ui.add(
                    egui::TextEdit::singleline(addr)
                        .hint_text(crate::rerun_log::DEFAULT_CONNECT_ADDR)
                        .desired_width(260.0),
                );
            });
        }
    });
}

impl RecordingPanel {
    fn record_ui(&mut self, ui: &mut egui::Ui, session: &mut Session) {
        ui.label(RichText::new("Record the run").strong());
        let mut dir = session.record_dir.clone();
        ui.horizontal(|ui| {
            ui.label("folder");
            let r = ui.name_inputs("recording folder", |ui| {
                ui.add(egui::TextEdit::singleline(&mut dir).desired_width(260.0))
            });
            if r.changed() {
                session.set_record_dir(dir.clone());
            }
            browse_button(
                ui,
                &mut self.files,
                Pick::RecordDir,
                FileKind::Recording,
                Mode::Save,
                "Folder for the next recording",
                &dir,
                &session.recent,
            );
        });
        #[cfg(feature = "rerun")]
        rerun_ui(ui, session);
        match &session.recording {
            Some(r) => {
                let st = r.writer.status();
                ui.colored_label(
                    REC_COLOR,
                    format!(
                        "recording the {} run to {}: {} rows, {} events, t = {:.2} s",
                        r.source.as_str(),
                        r.writer.dir().display(),
                        st.rows,
                        st.events,
                        st.last_t_s.unwrap_or(0.0)
                    ),
                );
                let label = if r.stopping {
                    "finishing…"
                } else {
                    "Stop recording"
                };
                let stopping = r.stopping;
                if ui
                    .add_enabled(!stopping, egui::Button::new(label))
                    .clicked()
                {
                    session.stop_recording();
                }
            }
            None => {
                if ui
                    .button("Start recording")
                    .on_hover_text(
                        "Simulation: the whole current run from t = 0, live changes as events. \
                         Rig: from now on.",
                    )
                    .clicked()
                {
                    let d = PathBuf::from(session.record_dir.trim());
                    if let Err(e) = session.start_recording(&d) {
                        session.error(e.clone());
                    }
                }
            }
        }
        if let Some(rep) = &session.last_recording {
            match &rep.error {
                Some(e) => {
                    ui.colored_label(ERROR_COLOR, format!("last recording failed: {e}"));
                }
                None => {
                    ui.weak(format!(
                        "last: {} rows, {} events, to t = {:.2} s in {}",
                        rep.rows,
                        rep.events,
                        rep.last_t_s.unwrap_or(0.0),
                        rep.dir.display()
                    ));
                }
            }
            let open_last = rep.dir.clone();
            if ui.small_button("Replay the last recording").clicked() {
                self.replay_dir = open_last.display().to_string();
                session.open_replay(&open_last);
            }
        }
    }

    fn replay_ui(&mut self, ui: &mut egui::Ui, session: &mut Session) {
        ui.label(RichText::new("Replay").strong());
        ui.horizontal(|ui| {
            ui.label("session");
            let r = ui.name_inputs("session folder", |ui| {
                ui.add(egui::TextEdit::singleline(&mut self.replay_dir).desired_width(220.0))
            });
            let enter = r.lost_focus() && ui.input(|i| i.key_pressed(egui::Key::Enter));
            browse_button(
                ui,
                &mut self.files,
                Pick::Replay,
                FileKind::Recording,
                Mode::Open,
                "Open recording",
                &self.replay_dir,
                &session.recent,
            );
            if ui.button("Open session").clicked() || enter {
                let dir = PathBuf::from(self.replay_dir.trim());
                session.recent.push(FileKind::Recording, &dir);
                session.open_replay(&dir);
            }
        });
        if let Some((pick, path)) = self.files.show(ui.ctx()) {
            match pick {
                Pick::RecordDir => session.set_record_dir(path.display().to_string()),
                Pick::Replay => {
                    self.replay_dir = path.display().to_string();
                    session.recent.push(FileKind::Recording, &path);
                    session.open_replay(&path);
                }
            }
        }
        if let Some(p) = session.replay_loading() {
            ui.horizontal(|ui| {
                ui.spinner();
                ui.label(format!("reading {}…", p.display()));
            });
        }
        let mut close = false;
        if let Some(rp) = &mut session.replay {
            let s = &rp.session;
            ui.label(format!(
                "{}: {} ({}), {} rows, t = {:.2} to {:.2} s, {} events",
                s.dir.display(),
                s.scenario.file.name,
                s.meta.source.as_str(),
                rp.history.records().len(),
                rp.start_s(),
                rp.end_s(),
                s.events.len()
            ));
            for n in &rp.notes {
                ui.colored_label(Color32::YELLOW, n);
            }
            let (lo, hi) = (rp.start_s(), rp.end_s().max(rp.start_s() + 1e-3));
            let mut t = rp.cursor_s;
            let w = ui.available_width();
            ui.spacing_mut().slider_width = (w - 80.0).max(120.0);
            let r = ui.name_inputs("replay timeline", |ui| {
                ui.add(
                    egui::Slider::new(&mut t, lo..=hi)
                        .suffix(" s")
                        .max_decimals(3),
                )
            });
            if r.changed() {
                rp.playing = false;
                rp.set_cursor(t);
            }
            ui.horizontal(|ui| {
                ui.label("time");
                let mut typed = rp.cursor_s;
                if number_ui(ui, "replay_time_s", &mut typed, lo..=hi, "s") {
                    rp.playing = false;
                    rp.set_cursor(typed);
                }
                let label = if rp.playing {
                    "Pause replay"
                } else {
                    "Play replay"
                };
                if ui.button(label).clicked() {
                    if !rp.playing && rp.cursor_s >= rp.end_s() {
                        rp.set_cursor(lo);
                    }
                    rp.playing = !rp.playing;
                }
            });
            if rp.playing {
                let dt = f64::from(ui.input(|i| i.stable_dt)).min(0.1);
                rp.set_cursor(rp.cursor_s + dt);
                if rp.cursor_s >= rp.end_s() {
                    rp.playing = false;
                }
                ui.ctx().request_repaint();
            }
            ui.separator();
            ui.horizontal(|ui| {
                egui::ComboBox::from_label("replay estimator")
                    .selected_text(self.kind.as_str())
                    .show_ui(ui, |ui| {
                        for k in ESTIMATOR_KINDS {
                            ui.selectable_value(&mut self.kind, k, k.as_str());
                        }
                    });
                let busy = rp.busy();
                if ui
                    .add_enabled(!busy, egui::Button::new("Re-estimate"))
                    .on_hover_text(
                        "Run this estimator over the recorded raw sensor data, with the \
                         recording's scenario settings, and overlay it",
                    )
                    .clicked()
                {
                    rp.reestimate(self.kind);
                }
                if busy {
                    ui.spinner();
                }
            });
            if let Some(e) = &rp.error {
                ui.colored_label(ERROR_COLOR, e);
            }
            let mut remove = None;
            for (i, o) in rp.overlays.iter().enumerate() {
                ui.horizontal(|ui| {
                    let rms = match o.output.rms_vs_truth {
                        Some(r) => format!("RMS vs true θ {:.3}°, ψ {:.3}°", r[0], r[2]),
                        None => format!(
                            "RMS vs encoder θ {:.3}°, ψ {:.3}°",
                            o.output.rms_vs_encoder_deg[0], o.output.rms_vs_encoder_deg[1]
                        ),
                    };
                    ui.label(format!("replay ({}): {rms}", o.kind.as_str()));
                    if ui.small_button("Remove").clicked() {
                        remove = Some(i);
                    }
                });
            }
            if let Some(i) = remove {
                rp.overlays.remove(i);
            }
            let mut jump = None;
            egui::CollapsingHeader::new(format!("Events ({})", rp.session.events.len()))
                .default_open(false)
                .show(ui, |ui| {
                    for e in &rp.session.events {
                        ui.horizontal(|ui| {
                            if ui.small_button(format!("{:.3} s", e.t_s)).clicked() {
                                jump = Some(e.t_s);
                            }
                            ui.label(event_text(e));
                        });
                    }
                });
            if let Some(t) = jump {
                rp.set_cursor(t);
            }
            if ui.button("Back to live").clicked() {
                close = true;
            }
        }
        if close {
            session.close_replay();
        }
    }
}

/// One line for an event: its kind, then `field old → new` for each change, else its detail.
pub fn event_text(e: &crate::record::Event) -> String {
    let mut s = e.kind.clone();
    match e.detail.get("changes").and_then(|c| c.as_array()) {
        Some(changes) => {
            for c in changes {
                s.push_str(&format!(
                    "  {} {} -> {}",
                    c["field"].as_str().unwrap_or("?"),
                    c["old"],
                    c["new"]
                ));
            }
        }
        None => {
            if e.detail.as_object().is_some_and(|m| !m.is_empty()) {
                s.push_str(&format!("  {}", e.detail));
            }
        }
    }
    s
}

impl Panel for RecordingPanel {
    fn name(&self) -> &'static str {
        "Recording"
    }

    fn ui(&mut self, ui: &mut egui::Ui, session: &mut Session) {
        self.record_ui(ui, session);
        ui.separator();
        self.replay_ui(ui, session);
    }
}
