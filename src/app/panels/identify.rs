//! Identify tab (issue 14 item 3, the panel): the dynamic fit of `dtras identify --dynamic`
//! (`experiments::identify::fit`) in the app. The user lists recorded session folders (typed,
//! picked in the folder dialog, or the app's last recording / opened replay), ticks the
//! parameters to fit (the library's default set for the axes the sessions move, plus the cable
//! springs, rest angle and ESC offsets of those axes, and any other fittable name), and presses
//! Fit. The fit starts from the session's parameter set and runs on a worker thread, showing
//! its evaluations and best Σ r² as it goes, with a Cancel that stops it before the next
//! evaluation; the result
//! is a table of start → fitted ± σ, the parameters these sessions cannot identify with the
//! reason, the residual RMS per session and axis before and after, the library's warnings, and
//! per session and axis the recorded angle over the simulated one with the start and with the
//! fitted parameters. "Save parameter file…" writes the fitted set (its provenance names the
//! sessions, as the command writes it); "Use in session" hands it to
//! [`Session::apply_params`], which validates it and restarts the run.
//!
//! Must not: fit, simulate or read a session folder on the GUI thread, define what is fitted
//! or how (the library does), or change the session's parameters without the user's click.

use crate::app::fields::{name_widget, ERROR_COLOR};
use crate::app::file_dialog::{browse_button, FileKind, FilePicker, Mode};
use crate::app::panel::Panel;
use crate::app::session::Session;
use crate::experiments::identify::fit_param::{default_names, esc_name, known_names};
use crate::experiments::identify::{
    self, DynamicFit, DynamicFitSpec, FitProgress, Recording, RecordingSource, EXCITED_COUNTS,
};
use crate::model::ParamSet;
use crate::record::fit_input;
use egui::{Color32, RichText};
use egui_plot::{Line, LineStyle, Plot};
use std::path::{Component, Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{self, Receiver, TryRecvError};
use std::sync::{Arc, Mutex};
use std::time::Instant;

/// Most points drawn per overlay line (a long session is thinned; the fit used every row).
const OVERLAY_POINTS: usize = 1500;

/// Axis names as the library's residual summaries spell them, and their plot titles.
const AXES: [(&str, &str); 2] = [("pitch", "θ"), ("yaw", "ψ")];

/// What the panel's file dialog picks.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Pick {
    /// A session folder to add.
    Session,
    /// Where to write the fitted parameter file.
    Save,
}

/// A session folder read for the fit.
#[derive(Debug, Clone)]
struct Listed {
    dir: PathBuf,
    rec: Recording,
}

/// A finished fit, with what it started from.
#[derive(Debug, Clone)]
pub struct Finished {
    /// The library's result.
    pub fit: DynamicFit,
    /// The parameter set it started from (the session's at the press of Fit).
    pub start: ParamSet,
    /// The session folders fitted, in order.
    pub dirs: Vec<PathBuf>,
    /// The text `dtras identify --dynamic` prints for it.
    pub report: String,
}

/// A fit running on the worker thread.
struct Job {
    rx: Receiver<Result<Finished, String>>,
    started: Instant,
    what: String,
    cancel: Arc<AtomicBool>,
    /// The newest report (one slot: the fit evaluates faster than the GUI draws).
    progress: Arc<Mutex<Option<FitProgress>>>,
}

/// The Identify tab's state.
#[derive(Default)]
pub struct IdentifyPanel {
    typed: String,
    sessions: Vec<Listed>,
    /// Folders being read on worker threads.
    loading: Vec<(PathBuf, Receiver<Result<Recording, String>>)>,
    /// Parameters offered, in fit order, and whether each is ticked.
    params: Vec<(String, bool)>,
    /// Names the user added from the full list (kept when the sessions change).
    added: Vec<String>,
    /// The axes the offered list was built for.
    offered_for: Option<[bool; 2]>,
    job: Option<Job>,
    finished: Option<Finished>,
    error: Option<String>,
    files: FilePicker<Pick>,
}

impl std::fmt::Debug for IdentifyPanel {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("IdentifyPanel")
            .field("sessions", &self.sessions.len())
            .field("running", &self.job.is_some())
            .finish()
    }
}

/// How a fitted or start value is shown in the table (the precision of the command's report).
pub fn value_text(v: f64) -> String {
    format!("{v:.6e}")
}

/// The name the fit records as its start set: the session's parameter file, or the set's
/// name when it was edited or opened in the app since the scenario loaded.
pub fn start_name(session: &Session) -> String {
    if session.params_edited {
        return format!("{} (the app's parameter set)", session.scenario.params.name);
    }
    let p = &session.scenario.file.params;
    let full = match session.scenario.path.as_ref().and_then(|s| s.parent()) {
        Some(dir) if p.is_relative() => dir.join(p),
        _ => p.clone(),
    };
    // `assets/scenarios/../params/default.toml` reads better as `assets/params/default.toml`.
    let mut tidy = PathBuf::new();
    for c in full.components() {
        match c {
            Component::ParentDir
                if matches!(tidy.components().next_back(), Some(Component::Normal(_))) =>
            {
                tidy.pop();
            }
            Component::CurDir => {}
            c => tidy.push(c),
        }
    }
    tidy.display().to_string()
}

/// Besides the default set, what the panel offers for an axis (unticked): the cable spring,
/// for pitch the cable's rest angle, and the ESC offsets of the axis's motors.
fn extra_names(excited: [bool; 2]) -> Vec<String> {
    let mut v = Vec::new();
    if excited[0] {
        v.extend(["k_c_theta".to_string(), "theta_c0".to_string()]);
        v.extend(["down", "up"].map(esc_name));
    }
    if excited[1] {
        v.push("k_c_psi".to_string());
        v.extend(["left", "right"].map(esc_name));
    }
    v
}

/// Errors shown in the panel are one line.
fn one_line(s: &str) -> String {
    s.lines()
        .map(str::trim)
        .filter(|l| !l.is_empty())
        .collect::<Vec<_>>()
        .join("; ")
}

/// The fit on the worker thread: the library's, in a pool that leaves one core to the live
/// loop and the GUI.
fn run_fit(
    recs: &[Recording],
    start: &ParamSet,
    spec: &DynamicFitSpec,
    cancel: &AtomicBool,
    slot: &Mutex<Option<FitProgress>>,
) -> Result<DynamicFit, String> {
    let pool = super::background_pool()?;
    let progress = |p: &FitProgress| {
        if let Ok(mut s) = slot.lock() {
            *s = Some(p.clone());
        }
    };
    pool.install(|| identify::fit_with_progress(recs, start, spec, &progress, cancel))
        .map_err(|e| match e {
            identify::IdentifyError::Cancelled => identify::CANCELLED.to_string(),
            e => format!("fit failed: {}", one_line(&e.to_string())),
        })
}

impl IdentifyPanel {
    /// Whether a fit is running.
    pub fn running(&self) -> bool {
        self.job.is_some()
    }

    /// The last finished fit.
    pub fn finished(&self) -> Option<&Finished> {
        self.finished.as_ref()
    }

    /// Read the session folder `dir` on a worker thread and list it when it is one.
    pub fn add_session(&mut self, dir: &Path) {
        if dir.as_os_str().is_empty() {
            self.error = Some("not added: type or pick a session folder first".into());
            return;
        }
        if self.sessions.iter().any(|s| s.dir == dir) || self.loading.iter().any(|l| l.0 == dir) {
            self.error = Some(format!("{} is already in the list", dir.display()));
            return;
        }
        let (tx, rx) = mpsc::channel();
        let d = dir.to_path_buf();
        let spawned = std::thread::Builder::new()
            .name("identify-read".into())
            .spawn(move || {
                let _ = tx.send(fit_input::recording(&d).map_err(|e| e.to_string()));
            });
        match spawned {
            Ok(_) => {
                self.loading.push((dir.to_path_buf(), rx));
                self.error = None;
            }
            Err(e) => self.error = Some(format!("not added: cannot start a reader: {e}")),
        }
    }

    /// The axes any listed session moves by at least [`EXCITED_COUNTS`].
    fn excited(&self) -> [bool; 2] {
        let any = |a: usize| {
            self.sessions
                .iter()
                .any(|s| s.rec.range_counts(a) >= EXCITED_COUNTS)
        };
        [any(0), any(1)]
    }

    /// Take in finished reads and the finished fit.
    fn poll(&mut self, session: &mut Session) {
        let mut i = 0;
        while i < self.loading.len() {
            let got = match self.loading[i].1.try_recv() {
                Ok(r) => r,
                Err(TryRecvError::Empty) => {
                    i += 1;
                    continue;
                }
                Err(TryRecvError::Disconnected) => Err("the reader stopped unexpectedly".into()),
            };
            let (dir, _) = self.loading.remove(i);
            match got {
                // The fit names sessions by folder name: two of one name would mix up their
                // residuals and provenance.
                Ok(rec) if self.sessions.iter().any(|s| s.rec.name == rec.name) => {
                    self.error = Some(format!(
                        "not added: a session named `{}` is already listed (the fit tells sessions apart by folder name)",
                        rec.name
                    ));
                }
                Ok(rec) => {
                    // The field is free for the next folder once this one is listed.
                    if Path::new(self.typed.trim()) == dir {
                        self.typed.clear();
                    }
                    session.recent.push(FileKind::Recording, &dir);
                    self.sessions.push(Listed { dir, rec });
                }
                Err(e) => self.error = Some(format!("not added: {}", one_line(&e))),
            }
        }
        if let Some(job) = &self.job {
            let got = match job.rx.try_recv() {
                Ok(r) => Some(r),
                Err(TryRecvError::Empty) => None,
                Err(TryRecvError::Disconnected) => {
                    Some(Err("the fit stopped unexpectedly".to_string()))
                }
            };
            if let Some(r) = got {
                self.job = None;
                match r {
                    Ok(f) => {
                        self.finished = Some(f);
                        self.error = None;
                    }
                    Err(e) => self.error = Some(e),
                }
            }
        }
    }

    /// Rebuild the offered parameters when the excited axes change, keeping the user's ticks.
    fn offer(&mut self) {
        let excited = self.excited();
        if self.offered_for == Some(excited) {
            return;
        }
        self.offered_for = Some(excited);
        let defaults = default_names(excited);
        let mut names = defaults.clone();
        for n in extra_names(excited).into_iter().chain(self.added.clone()) {
            if !names.contains(&n) {
                names.push(n);
            }
        }
        let old = std::mem::take(&mut self.params);
        self.params = names
            .into_iter()
            .map(|n| {
                let on = old
                    .iter()
                    .find(|(o, _)| *o == n)
                    .map_or_else(|| defaults.contains(&n) || self.added.contains(&n), |o| o.1);
                (n, on)
            })
            .collect();
    }

    fn start(&mut self, session: &Session) {
        let spec = DynamicFitSpec {
            fit: self
                .params
                .iter()
                .filter(|(_, on)| *on)
                .map(|(n, _)| n.clone())
                .collect(),
            start_name: start_name(session),
            ..DynamicFitSpec::default()
        };
        let recs: Vec<Recording> = self.sessions.iter().map(|s| s.rec.clone()).collect();
        let dirs: Vec<PathBuf> = self.sessions.iter().map(|s| s.dir.clone()).collect();
        let start = session.scenario.params.clone();
        let what = format!(
            "fitting {} parameter(s) to {} session(s)",
            spec.fit.len(),
            recs.len()
        );
        let (tx, rx) = mpsc::channel();
        let cancel = Arc::new(AtomicBool::new(false));
        let progress = Arc::new(Mutex::new(None));
        let (c, slot) = (cancel.clone(), progress.clone());
        let spawned = std::thread::Builder::new()
            .name("identify-fit".into())
            .spawn(move || {
                let r = run_fit(&recs, &start, &spec, &c, &slot).map(|fit| Finished {
                    report: identify::outcome::report(&fit),
                    fit,
                    start,
                    dirs,
                });
                let _ = tx.send(r);
            });
        match spawned {
            Ok(_) => {
                self.job = Some(Job {
                    rx,
                    started: Instant::now(),
                    what,
                    cancel,
                    progress,
                });
                self.error = None;
            }
            Err(e) => self.error = Some(format!("fit not started: {e}")),
        }
    }

    fn sessions_ui(&mut self, ui: &mut egui::Ui, session: &mut Session) {
        ui.label(RichText::new("Sessions").strong());
        let mut remove = None;
        if self.sessions.is_empty() && self.loading.is_empty() {
            ui.weak("none yet: add recorded session folders (step, chirp or free oscillation)");
        }
        for (i, s) in self.sessions.iter().enumerate() {
            let r = &s.rec;
            let span = match (r.t_s.first(), r.t_s.last()) {
                (Some(a), Some(b)) => format!("{a:.2}–{b:.2} s"),
                _ => String::new(),
            };
            let moves: Vec<String> = AXES
                .iter()
                .enumerate()
                .map(|(a, (name, _))| {
                    let c = r.range_counts(a);
                    if c >= EXCITED_COUNTS {
                        format!("{name} {c:.0} counts")
                    } else {
                        format!("{name} not excited")
                    }
                })
                .collect();
            let source = match r.source {
                RecordingSource::Simulation => "simulated",
                RecordingSource::Hardware => "rig",
            };
            ui.horizontal(|ui| {
                if ui
                    .small_button("Remove")
                    .on_hover_text(format!("Take {} out of the fit", s.dir.display()))
                    .clicked()
                {
                    remove = Some(i);
                }
                ui.label(RichText::new(&r.name).strong())
                    .on_hover_text(s.dir.display().to_string());
                ui.label(format!(
                    "{source}, {} rows, {span}; {}",
                    r.len(),
                    moves.join(", ")
                ));
            });
        }
        if let Some(i) = remove {
            self.sessions.remove(i);
        }
        for (d, _) in &self.loading {
            ui.horizontal(|ui| {
                ui.spinner();
                ui.label(format!("reading {}…", d.display()));
            });
            ui.ctx().request_repaint();
        }
        ui.horizontal(|ui| {
            ui.label("folder");
            let r = ui.name_inputs("identify session folder", |ui| {
                ui.add(egui::TextEdit::singleline(&mut self.typed).desired_width(230.0))
            });
            let enter = r.lost_focus() && ui.input(|i| i.key_pressed(egui::Key::Enter));
            browse_button(
                ui,
                &mut self.files,
                Pick::Session,
                FileKind::Recording,
                Mode::Open,
                "Session folder to fit",
                &self.typed,
                &session.recent,
            );
            if ui.button("Add session").clicked() || enter {
                let d = PathBuf::from(self.typed.trim());
                self.add_session(&d);
            }
        });
        // The app's own sessions, one click away.
        let listed = |d: &Path, me: &Self| {
            me.sessions.iter().any(|s| s.dir == d) || me.loading.iter().any(|l| l.0 == d)
        };
        let last = session
            .last_recording
            .as_ref()
            .filter(|r| r.error.is_none())
            .map(|r| r.dir.clone())
            .filter(|d| !listed(d, self));
        let replay = session
            .replay
            .as_ref()
            .map(|r| r.session.dir.clone())
            .filter(|d| !listed(d, self) && Some(d) != last.as_ref());
        if last.is_some() || replay.is_some() {
            ui.horizontal(|ui| {
                if let Some(d) = last {
                    if ui
                        .button("Add the last recording")
                        .on_hover_text(d.display().to_string())
                        .clicked()
                    {
                        self.add_session(&d);
                    }
                }
                if let Some(d) = replay {
                    if ui
                        .button("Add the opened replay")
                        .on_hover_text(d.display().to_string())
                        .clicked()
                    {
                        self.add_session(&d);
                    }
                }
            });
        }
        if session.recording.is_some() {
            ui.weak("a recording is in progress: stop it to add it here");
        }
    }

    fn params_ui(&mut self, ui: &mut egui::Ui, session: &Session) {
        ui.label(RichText::new("Parameters to fit").strong());
        if self.params.is_empty() {
            if self.sessions.is_empty() {
                ui.weak("the list follows the axes the sessions move");
            } else {
                ui.colored_label(
                    ERROR_COLOR,
                    format!(
                        "nothing to fit: no listed session moves either axis by {EXCITED_COUNTS} encoder counts or more"
                    ),
                );
            }
            return;
        }
        ui.horizontal_wrapped(|ui| {
            for (n, on) in &mut self.params {
                ui.checkbox(on, n.as_str());
            }
        });
        let others: Vec<String> = known_names(&session.scenario.params)
            .into_iter()
            .filter(|n| !self.params.iter().any(|(p, _)| p == n))
            .collect();
        let mut chosen = None;
        let combo = egui::ComboBox::from_id_salt("identify_add_param")
            .selected_text("add another parameter…")
            // Every fittable name at once (about 30): a scrolled list hides most of them.
            .height(640.0)
            .show_ui(ui, |ui| {
                for n in &others {
                    if ui.selectable_label(false, n.as_str()).clicked() {
                        chosen = Some(n.clone());
                    }
                }
            });
        name_widget(ui, &combo.response, "add a parameter to fit");
        if let Some(n) = chosen {
            self.added.push(n.clone());
            self.params.push((n, true));
        }
    }

    fn result_ui(&mut self, ui: &mut egui::Ui, session: &mut Session) {
        let Some(f) = &self.finished else { return };
        let fit = &f.fit;
        ui.separator();
        let names: Vec<&str> = fit.overlay.iter().map(|o| o.session.as_str()).collect();
        ui.label(format!(
            "Fitted to {} from {}: {} residuals, residual σ {:.3} encoder counts; Nelder–Mead {}, Gauss–Newton {} iterations",
            names.join(", "),
            fit.start_name,
            fit.samples,
            fit.sigma_counts,
            fit.iterations[0],
            fit.iterations[1]
        ));
        egui::Grid::new("identify_values")
            .striped(true)
            .num_columns(5)
            .show(ui, |ui| {
                for h in ["parameter", "start", "fitted", "± σ (1σ)", "unit"] {
                    ui.strong(h);
                }
                ui.end_row();
                for v in &fit.fitted {
                    ui.label(&v.name);
                    ui.label(value_text(v.start));
                    ui.label(value_text(v.value));
                    match v.std {
                        Some(sd) if v.value != 0.0 => {
                            ui.label(format!("± {sd:.2e} ({:.2} %)", 100.0 * sd / v.value.abs()))
                        }
                        Some(sd) => ui.label(format!("± {sd:.2e}")),
                        None => ui.label("σ unknown"),
                    }
                    .on_hover_text(match v.std_white {
                        Some(w) => format!(
                            "corrected for residuals correlated in time; the textbook σ, which takes them as independent: ± {w:.2e}"
                        ),
                        None => "the covariance could not be formed".into(),
                    });
                    ui.label(&v.unit);
                    ui.end_row();
                }
            });
        let warn = ui.visuals().warn_fg_color;
        for (name, why) in &fit.not_identifiable {
            ui.colored_label(
                warn,
                format!(
                    "{name}: not identifiable from these sessions ({why}); kept at its start value"
                ),
            );
        }
        ui.label(RichText::new("Residual RMS (simulated − encoder angle)").strong());
        egui::Grid::new("identify_residuals")
            .striped(true)
            .num_columns(5)
            .show(ui, |ui| {
                for h in ["session", "axis", "samples", "start [°]", "fitted [°]"] {
                    ui.strong(h);
                }
                ui.end_row();
                for o in &fit.overlay {
                    for (a, (axis, _)) in AXES.iter().enumerate() {
                        ui.label(&o.session);
                        ui.label(*axis);
                        match fit
                            .residuals
                            .iter()
                            .find(|r| r.session == o.session && r.axis == *axis)
                        {
                            Some(r) => {
                                ui.label(r.samples.to_string());
                                ui.label(format!("{:.4}", r.start_rms_deg));
                                ui.label(format!("{:.4}", r.rms_deg));
                            }
                            None if !o.axes[a] => {
                                ui.weak("not excited");
                                ui.weak("left out");
                                ui.label("");
                            }
                            None => {
                                ui.label("");
                                ui.label("");
                                ui.label("");
                            }
                        }
                        ui.end_row();
                    }
                }
            });
        for w in &fit.warnings {
            ui.colored_label(warn, format!("warning: {w}"));
        }
        egui::CollapsingHeader::new("Report with correlations")
            .default_open(false)
            .show(ui, |ui| {
                ui.label(RichText::new(&f.report).monospace().small());
            });
        let in_use = session.scenario.params == fit.params;
        ui.horizontal(|ui| {
            if ui
                .button("Save parameter file…")
                .on_hover_text(
                    "The start set with the fitted values, their σ and a [dynamic_identification] section naming the sessions",
                )
                .clicked()
            {
                let folder = session
                    .recent
                    .of(FileKind::Params)
                    .first()
                    .and_then(|p| p.parent().map(Path::to_path_buf))
                    .unwrap_or_default();
                self.files.open(
                    Pick::Save,
                    FileKind::Params,
                    Mode::Save,
                    "Save fitted parameter file",
                    Some(&folder.join("fitted.toml")),
                );
            }
            if ui
                .add_enabled(!in_use, egui::Button::new("Use in session"))
                .on_hover_text("Run the simulation with the fitted set (the run restarts)")
                .clicked()
            {
                match session.apply_params(fit.params.clone()) {
                    Ok(()) => {
                        self.error = None;
                        session.info("fitted parameters in use: run restarted");
                    }
                    Err(e) => self.error = Some(format!("not applied: {}", one_line(&e))),
                }
            }
            if in_use {
                ui.weak("the session runs with this fit");
            }
        });
        if !in_use && session.scenario.params != f.start {
            ui.weak(
                "the session's parameters changed since this fit started: Use in session puts the fit's start set with the fitted values in their place",
            );
        }
        overlays_ui(ui, fit);
    }
}

/// Colour of the simulated response with the start parameters (dashed).
const START_COLOR: Color32 = Color32::from_rgb(0xe0, 0x9a, 0x3c);
/// Colour of the simulated response with the fitted parameters.
const FITTED_COLOR: Color32 = Color32::from_rgb(0x4a, 0xa8, 0xe8);

/// Recorded against simulated (start and fitted parameters) for every session and fitted axis.
fn overlays_ui(ui: &mut egui::Ui, fit: &DynamicFit) {
    ui.label(RichText::new("Recorded and simulated responses").strong());
    // The key sits above the plots (as the main plots' legends do), so it covers no data.
    let recorded_color = ui.visuals().strong_text_color();
    ui.horizontal_wrapped(|ui| {
        ui.colored_label(recorded_color, "recorded (encoder)");
        ui.colored_label(START_COLOR, "simulated with the start set (dashed)");
        ui.colored_label(FITTED_COLOR, "simulated with the fitted set");
    });
    for (k, o) in fit.overlay.iter().enumerate() {
        let step = o.t_s.len().div_ceil(OVERLAY_POINTS).max(1);
        for (a, (axis, sym)) in AXES.iter().enumerate() {
            if !o.axes[a] {
                continue;
            }
            let line = |v: &[[f64; 2]]| -> Vec<[f64; 2]> {
                o.t_s
                    .iter()
                    .zip(v)
                    .step_by(step)
                    .map(|(t, x)| [*t, x[a].to_degrees()])
                    .collect()
            };
            ui.small(format!("{} · {axis} {sym} [°]", o.session));
            // The fitted line is wide and under the recorded one: where they agree, both show.
            Plot::new(("identify_overlay", k, a))
                .height(140.0)
                .x_axis_label("t [s]")
                .show(ui, |p| {
                    p.line(
                        Line::new("simulated, start", line(&o.start_rad))
                            .color(START_COLOR)
                            .style(LineStyle::dashed_loose())
                            .width(1.2),
                    );
                    p.line(
                        Line::new("simulated, fitted", line(&o.fitted_rad))
                            .color(FITTED_COLOR)
                            .width(3.0),
                    );
                    p.line(
                        Line::new("recorded (encoder)", line(&o.recorded_rad))
                            .color(recorded_color)
                            .width(1.0),
                    );
                });
        }
    }
}

impl Panel for IdentifyPanel {
    fn name(&self) -> &'static str {
        "Identify"
    }

    fn ui(&mut self, ui: &mut egui::Ui, session: &mut Session) {
        self.poll(session);
        self.offer();
        ui.label(
            RichText::new(
                "Fits friction, motor lag, inertia scales, cable springs or ESC offsets to recorded \
                 sessions: the recorded duties are replayed open loop through the model and the \
                 simulated angle is compared with the encoders' (as `dtras identify --dynamic`, \
                 docs/identification.md). It starts from the session's parameter set.",
            )
            .small()
            .weak(),
        );
        let running = self.job.is_some();
        ui.add_enabled_ui(!running, |ui| {
            self.sessions_ui(ui, session);
            ui.separator();
            self.params_ui(ui, session);
        });
        ui.horizontal(|ui| {
            let ready = !self.sessions.is_empty()
                && self.loading.is_empty()
                && self.params.iter().any(|(_, on)| *on);
            if !running
                && ui
                    .add_enabled(ready, egui::Button::new("Fit"))
                    .on_hover_text(format!("start: {}", start_name(session)))
                    .clicked()
            {
                self.start(session);
            }
            if let Some(job) = &self.job {
                ui.spinner();
                if ui
                    .button("Cancel")
                    .on_hover_text("stops the fit before its next evaluation")
                    .clicked()
                {
                    job.cancel.store(true, Ordering::Relaxed);
                }
                let t = job.started.elapsed().as_secs_f64();
                ui.label(if job.cancel.load(Ordering::Relaxed) {
                    format!("cancelling… {t:.0} s")
                } else {
                    format!("{}… {t:.0} s", job.what)
                });
                ui.ctx().request_repaint();
            }
        });
        // On its own line: the side panel is too narrow for it beside the button.
        if let Some(p) = self
            .job
            .as_ref()
            .and_then(|j| j.progress.lock().ok().and_then(|p| p.clone()))
        {
            ui.label(format!(
                "{} evaluations · best Σr² {:.3e} counts² · {} parameter(s) fitted",
                p.evaluations, p.best_ssr, p.parameters
            ));
        }
        if let Some(e) = &self.error {
            ui.colored_label(ERROR_COLOR, e);
        }
        self.result_ui(ui, session);
        if let Some((pick, path)) = self.files.show(ui.ctx()) {
            match pick {
                Pick::Session => {
                    self.typed = path.display().to_string();
                    self.add_session(&path);
                }
                Pick::Save => {
                    if let Some(f) = &self.finished {
                        match session.save_params(&f.fit.params, &path) {
                            Ok(()) => self.error = None,
                            Err(e) => self.error = Some(one_line(&format!("{e:#}"))),
                        }
                    }
                }
            }
        }
    }
}
