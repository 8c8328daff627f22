//! The File menu and what its dialogs do: open and save scenarios, open parameter files and
//! recordings, export the run; the recent files of each kind; and the unsaved-changes
//! question before a scenario is replaced or the window closes.
//!
//! Must not: read or write files itself (the session does) or draw the dialogs' insides
//! (egui_file does, through [`FilePicker`]).

use super::file_dialog::{FileKind, FilePicker, Mode};
use super::DtrasApp;
use std::path::PathBuf;

/// What a file dialog's path is for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum FileAction {
    OpenScenario,
    SaveScenario,
    ExportRunCsv,
    OpenParams,
    OpenRecording,
}

/// What waits for the answer to "discard unsaved changes?".
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum PendingDiscard {
    /// Open this scenario instead.
    Open(PathBuf),
    /// Pick a scenario to open instead.
    PickScenario,
    /// Close the window.
    Quit,
}

impl DtrasApp {
    /// The File menu's entries.
    pub(super) fn file_menu_ui(&mut self, ui: &mut egui::Ui) {
        let recent = |app: &Self, kind| app.session.recent.of(kind).first().cloned();
        if ui.button("Open scenario…").clicked() {
            self.ask_discard_then(PendingDiscard::PickScenario);
        }
        let current = self.session.scenario.path.clone();
        if ui
            .add_enabled(current.is_some(), egui::Button::new("Save scenario"))
            .on_hover_text("Write the live settings back to the scenario's file (Ctrl+S)")
            .clicked()
        {
            self.save_scenario_here();
        }
        if ui.button("Save scenario as…").clicked() {
            let start = current.or_else(|| recent(self, FileKind::Scenario));
            self.files.open(
                FileAction::SaveScenario,
                FileKind::Scenario,
                Mode::Save,
                "Save scenario as",
                start.as_deref(),
            );
        }
        ui.separator();
        if ui
            .button("Open parameter file…")
            .on_hover_text("Run with another model parameter file (the run restarts)")
            .clicked()
        {
            let start = recent(self, FileKind::Params);
            self.files.open(
                FileAction::OpenParams,
                FileKind::Params,
                Mode::Open,
                "Open parameter file",
                start.as_deref(),
            );
        }
        if ui
            .button("Open recording…")
            .on_hover_text("Replay a recorded session folder (Recording tab)")
            .clicked()
        {
            let start = recent(self, FileKind::Recording);
            self.files.open(
                FileAction::OpenRecording,
                FileKind::Recording,
                Mode::Open,
                "Open recording",
                start.as_deref(),
            );
        }
        if ui.button("Export run CSV…").clicked() {
            let start =
                recent(self, FileKind::ExportCsv).or_else(|| Some(PathBuf::from("run.csv")));
            self.files.open(
                FileAction::ExportRunCsv,
                FileKind::ExportCsv,
                Mode::Save,
                "Export run CSV",
                start.as_deref(),
            );
        }
        ui.separator();
        ui.menu_button("Recent", |ui| self.recent_ui(ui));
    }

    fn recent_ui(&mut self, ui: &mut egui::Ui) {
        let kinds = [
            FileKind::Scenario,
            FileKind::Params,
            FileKind::Recording,
            FileKind::TrajectoryCsv,
        ];
        let mut any = false;
        let mut chosen = None;
        for kind in kinds {
            let list = self.session.recent.of(kind);
            if list.is_empty() {
                continue;
            }
            any = true;
            ui.label(egui::RichText::new(kind.plural()).weak());
            for p in list {
                if ui.button(p.display().to_string()).clicked() {
                    chosen = Some((kind, p.clone()));
                }
            }
        }
        if !any {
            ui.weak("none yet");
        }
        match chosen {
            Some((FileKind::Scenario, p)) => self.ask_discard_then(PendingDiscard::Open(p)),
            Some((FileKind::Params, p)) => {
                self.session.open_params(&p);
            }
            Some((FileKind::Recording, p)) => {
                self.session.recent.push(FileKind::Recording, &p);
                self.session.open_replay(&p);
            }
            Some((FileKind::TrajectoryCsv, p)) => {
                self.session.info(format!(
                    "{}: load it as a pitch or yaw reference in the Trajectory tab",
                    p.display()
                ));
                self.tab = "Trajectory".into();
            }
            _ => {}
        }
    }

    /// Save to the scenario's own file (Ctrl+S); without one, ask for a path.
    pub(super) fn save_scenario_here(&mut self) {
        match self.session.scenario.path.clone() {
            Some(p) => {
                if let Err(e) = self.session.save_scenario(&p) {
                    self.session.error(format!("{e:#}"));
                }
            }
            None => self.files.open(
                FileAction::SaveScenario,
                FileKind::Scenario,
                Mode::Save,
                "Save scenario as",
                Some(std::path::Path::new("scenario.toml")),
            ),
        }
    }

    /// Do `next` now if nothing is unsaved, else ask first.
    pub fn ask_discard_then(&mut self, next: PendingDiscard) {
        if self.session.unsaved_changes() {
            self.pending_discard = Some(next);
        } else {
            self.proceed(next);
        }
    }

    /// The question waiting for an answer, if any.
    pub fn pending_discard(&self) -> Option<&PendingDiscard> {
        self.pending_discard.as_ref()
    }

    fn proceed(&mut self, next: PendingDiscard) {
        match next {
            PendingDiscard::Open(p) => {
                self.session.open_scenario(&p);
            }
            PendingDiscard::PickScenario => {
                // The most recent scenario's folder (usually the open one's), else the open one's.
                let start = self
                    .session
                    .recent
                    .of(FileKind::Scenario)
                    .first()
                    .cloned()
                    .or_else(|| self.session.scenario.path.clone());
                self.files.open(
                    FileAction::OpenScenario,
                    FileKind::Scenario,
                    Mode::Open,
                    "Open scenario",
                    start.as_deref(),
                );
            }
            PendingDiscard::Quit => {
                self.close_confirmed = true;
                self.close_now = true;
            }
        }
    }

    /// The dialogs and the unsaved-changes question (called once per frame).
    pub(super) fn file_windows_ui(&mut self, ctx: &egui::Context) {
        // The window's close button: ask first when something is unsaved.
        if ctx.input(|i| i.viewport().close_requested())
            && !self.close_confirmed
            && self.session.unsaved_changes()
        {
            ctx.send_viewport_cmd(egui::ViewportCommand::CancelClose);
            self.pending_discard = Some(PendingDiscard::Quit);
        }
        if std::mem::take(&mut self.close_now) {
            ctx.send_viewport_cmd(egui::ViewportCommand::Close);
        }
        if let Some((action, path)) = self.files.show(ctx) {
            self.file_picked(action, path);
        }
        let Some(next) = self.pending_discard.clone() else {
            return;
        };
        let sections = self.session.unsaved_sections();
        let mut answer = None;
        egui::Modal::new(egui::Id::unique("dtras_unsaved")).show(ctx, |ui| {
            ui.set_width(460.0);
            ui.heading("Unsaved changes");
            let what = match &next {
                PendingDiscard::Quit => "Closing the window",
                _ => "Opening another scenario",
            };
            ui.label(format!(
                "{what} discards the live changes to this scenario ({}).",
                sections.join(", ")
            ));
            ui.add_space(6.0);
            ui.horizontal(|ui| {
                let save_label = if self.session.scenario.path.is_some() {
                    "Save"
                } else {
                    "Save as…"
                };
                if ui.button(save_label).clicked() {
                    answer = Some(Answer::Save);
                }
                if ui.button("Discard changes").clicked() {
                    answer = Some(Answer::Discard);
                }
                if ui.button("Cancel").clicked() {
                    answer = Some(Answer::Cancel);
                }
            });
        });
        match answer {
            Some(Answer::Save) => {
                self.pending_discard = None;
                match self.session.scenario.path.clone() {
                    Some(p) => match self.session.save_scenario(&p) {
                        Ok(()) => self.proceed(next),
                        Err(e) => self.session.error(format!("{e:#}")),
                    },
                    // Saved through the dialog; the user then repeats what they asked for.
                    None => self.save_scenario_here(),
                }
            }
            Some(Answer::Discard) => {
                self.pending_discard = None;
                self.proceed(next);
            }
            Some(Answer::Cancel) => self.pending_discard = None,
            None => {}
        }
    }

    fn file_picked(&mut self, action: FileAction, path: PathBuf) {
        match action {
            FileAction::OpenScenario => {
                self.session.open_scenario(&path);
            }
            FileAction::SaveScenario => {
                if let Err(e) = self.session.save_scenario(&path) {
                    self.session.error(format!("{e:#}"));
                }
            }
            FileAction::ExportRunCsv => match self.session.export_csv(&path) {
                Ok(_) => self.session.recent.push(FileKind::ExportCsv, &path),
                Err(e) => self.session.error(format!("{e:#}")),
            },
            FileAction::OpenParams => {
                self.session.open_params(&path);
            }
            FileAction::OpenRecording => {
                self.session.recent.push(FileKind::Recording, &path);
                self.session.open_replay(&path);
                self.tab = "Recording".into();
            }
        }
    }

    /// Whether the window is closing (asked and confirmed, or nothing was unsaved).
    pub fn closing(&self) -> bool {
        self.close_confirmed
    }

    /// Whether a file dialog is open.
    pub fn file_dialog_open(&self) -> bool {
        self.files.is_open()
    }
}

/// The answers to "discard unsaved changes?".
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Answer {
    Save,
    Discard,
    Cancel,
}

/// A file picker for the app's own actions.
pub(super) type AppFiles = FilePicker<FileAction>;
