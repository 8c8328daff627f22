//! Parameters panel: every physical parameter with its unit and provenance, editable, and
//! re-identification from static-test CSV files (SPEC §2). A changed set restarts the run
//! (the model cannot change between ticks).
//!
//! Must not: fit anything itself (`model::identification` does).

use crate::app::fields::{number_ui, ERROR_COLOR};
use crate::app::file_dialog::{browse_button, FileKind, FilePicker, Mode};
use crate::app::panel::Panel;
use crate::app::session::Session;
use crate::model::identification;
use crate::model::params::Provenance;
use crate::model::ParamSet;
use std::path::{Path, PathBuf};

/// What the panel's file dialog picks.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Pick {
    /// A parameter file to load into the draft.
    Open,
    /// Where to write the draft.
    Save,
    /// The thrust table.
    Thrust,
    /// The static pitch table.
    Static,
}

/// Parameters.
#[derive(Debug)]
pub struct ParametersPanel {
    /// The set being edited.
    draft: Option<ParamSet>,
    /// The session's set the draft started from (a different one resets the draft).
    base: Option<ParamSet>,
    thrust_csv: String,
    static_csv: String,
    report: Option<String>,
    error: Option<String>,
    files: FilePicker<Pick>,
}

impl Default for ParametersPanel {
    fn default() -> Self {
        // The thesis tables of the source tree, relative to the working directory when they
        // are under it (shorter to read, and the same in every checkout).
        let mut data = Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/data");
        if let Some(rel) = std::env::current_dir()
            .ok()
            .and_then(|cwd| data.strip_prefix(cwd).ok().map(Path::to_path_buf))
        {
            data = rel;
        }
        Self {
            draft: None,
            base: None,
            thrust_csv: data
                .join("table_3_2_static_thrust.csv")
                .display()
                .to_string(),
            static_csv: data
                .join("table_3_4_pitch_vs_pwm.csv")
                .display()
                .to_string(),
            report: None,
            error: None,
            files: FilePicker::default(),
        }
    }
}

fn provenance_text(p: Provenance) -> &'static str {
    match p {
        Provenance::Measured => "measured",
        Provenance::Fitted => "fitted",
        Provenance::Assumed => "assumed",
    }
}

impl Panel for ParametersPanel {
    fn name(&self) -> &'static str {
        "Parameters"
    }

    fn ui(&mut self, ui: &mut egui::Ui, session: &mut Session) {
        if self.base.as_ref() != Some(&session.scenario.params) {
            self.base = Some(session.scenario.params.clone());
            self.draft = None;
        }
        let draft = self
            .draft
            .get_or_insert_with(|| session.scenario.params.clone());
        let loaded = &session.loaded.params;
        ui.label(format!("set: {}", draft.name));
        let names: Vec<&'static str> = draft.scalars().iter().map(|(n, _)| *n).collect();
        egui::Grid::new("param_grid")
            .num_columns(4)
            .striped(true)
            .show(ui, |ui| {
                ui.strong("name");
                ui.strong("value");
                ui.strong("unit");
                ui.strong("provenance");
                ui.end_row();
                for name in names {
                    let original = loaded
                        .scalars()
                        .into_iter()
                        .find(|(n, _)| *n == name)
                        .map(|(_, p)| p.value);
                    let Some(p) = draft.scalar_mut(name) else {
                        continue;
                    };
                    ui.label(name).on_hover_text(&p.source);
                    ui.horizontal(|ui| {
                        number_ui(
                            ui,
                            &format!("param {name}"),
                            &mut p.value,
                            -1.0e6..=1.0e6,
                            "",
                        );
                    });
                    ui.label(&p.unit);
                    let edited = original.is_some_and(|v| v != p.value);
                    let prov = provenance_text(p.provenance);
                    if edited {
                        ui.label(format!("{prov}, edited"))
                    } else {
                        ui.label(prov)
                    }
                    .on_hover_text(&p.source);
                    ui.end_row();
                }
            });
        ui.label(
            egui::RichText::new(
                "Hover a name for where its value comes from. Motor curves are kept as loaded.",
            )
            .small()
            .weak(),
        );
        let dirty = *draft != session.scenario.params;
        ui.horizontal(|ui| {
            if ui
                .add_enabled(dirty, egui::Button::new("Apply (restarts the run)"))
                .clicked()
            {
                match session.apply_params(draft.clone()) {
                    Ok(()) => self.error = None,
                    Err(e) => self.error = Some(format!("not applied: {e}")),
                }
            }
            if ui.add_enabled(dirty, egui::Button::new("Revert")).clicked() {
                *draft = session.scenario.params.clone();
                self.error = None;
            }
            if ui.button("Loaded values").clicked() {
                *draft = session.loaded.params.clone();
            }
        });
        ui.horizontal(|ui| {
            if ui
                .button("Open file…")
                .on_hover_text("Load a parameter file into the fields (review, then Apply)")
                .clicked()
            {
                let start = session.recent.of(FileKind::Params).first().cloned();
                self.files.open(
                    Pick::Open,
                    FileKind::Params,
                    Mode::Open,
                    "Open parameter file",
                    start.as_deref(),
                );
            }
            if ui
                .button("Save file…")
                .on_hover_text("Write the fields as a parameter file")
                .clicked()
            {
                let start = session
                    .recent
                    .of(FileKind::Params)
                    .first()
                    .cloned()
                    .unwrap_or_else(|| PathBuf::from("params.toml"));
                self.files.open(
                    Pick::Save,
                    FileKind::Params,
                    Mode::Save,
                    "Save parameter file",
                    Some(&start),
                );
            }
        });
        ui.separator();
        ui.label(egui::RichText::new("Re-identify from static tests").strong());
        egui::Grid::new("identify_grid")
            .num_columns(2)
            .show(ui, |ui| {
                ui.label("thrust CSV");
                ui.horizontal(|ui| {
                    ui.add(egui::TextEdit::singleline(&mut self.thrust_csv).desired_width(220.0));
                    browse_button(
                        ui,
                        &mut self.files,
                        Pick::Thrust,
                        FileKind::TableCsv,
                        Mode::Open,
                        "Thrust table (Table 3.2 layout)",
                        &self.thrust_csv,
                        &session.recent,
                    );
                });
                ui.end_row();
                ui.label("static pitch CSV");
                ui.horizontal(|ui| {
                    ui.add(egui::TextEdit::singleline(&mut self.static_csv).desired_width(220.0));
                    browse_button(
                        ui,
                        &mut self.files,
                        Pick::Static,
                        FileKind::TableCsv,
                        Mode::Open,
                        "Static pitch table (Table 3.4 layout)",
                        &self.static_csv,
                        &session.recent,
                    );
                });
                ui.end_row();
            });
        if ui
            .button("Re-identify")
            .on_hover_text("Fit thrust curves and gravity/cable terms; review, then Apply")
            .clicked()
        {
            let (a, b) = (
                PathBuf::from(self.thrust_csv.trim()),
                PathBuf::from(self.static_csv.trim()),
            );
            match identification::identify(&a, &b) {
                Ok(id) => {
                    self.report = Some(identification::report(&id));
                    *draft = id.params;
                    self.error = None;
                }
                Err(e) => self.error = Some(format!("identification failed: {e}")),
            }
        }
        if let Some(r) = &self.report {
            egui::CollapsingHeader::new("Identification report")
                .default_open(false)
                .show(ui, |ui| {
                    ui.label(egui::RichText::new(r).monospace().small());
                });
        }
        if let Some(e) = &self.error {
            ui.colored_label(ERROR_COLOR, e);
        }
        if let Some((pick, path)) = self.files.show(ui.ctx()) {
            match pick {
                Pick::Open => match ParamSet::load(&path) {
                    Ok(p) => {
                        *draft = p;
                        self.error = None;
                        session.recent.push(FileKind::Params, &path);
                        session.info(format!(
                            "{} loaded into the fields: review, then Apply",
                            path.display()
                        ));
                    }
                    Err(e) => self.error = Some(format!("not loaded: {e}")),
                },
                Pick::Save => match session.save_params(draft, &path) {
                    Ok(()) => self.error = None,
                    Err(e) => self.error = Some(format!("{e:#}")),
                },
                Pick::Thrust => self.thrust_csv = path.display().to_string(),
                Pick::Static => self.static_csv = path.display().to_string(),
            }
        }
    }
}
