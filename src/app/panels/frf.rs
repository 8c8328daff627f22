//! Frequency-response tab (issue 14 item 2, the panel): a logarithmic chirp (axis, injection
//! point, band, amplitude, duration editable) measured off-line on the simulated rig with the
//! session's scenario and its live edits, on the *live* loop ("Run live": the running
//! simulation, or the connected rig while armed; inside the duty ceiling; Abort, the E-stop
//! or a disarm stops it; `app::chirp_capture`), or from a recorded session that ran a chirp —
//! all by `experiments::frf`, as `dtras frf` measures. Shows the Bode plot (measured points by
//! coherence, the linearised model as a line), the coherence, the margins of both loops, the
//! plant's poles and zeros and the closed-loop poles; saves the CSV and the Bode figure.
//!
//! Must not: simulate or estimate on the GUI thread, or compute what `experiments::frf`
//! computes.

use crate::app::file_dialog::{browse_button, FileKind, FilePicker, Mode};
use crate::app::panel::Panel;
use crate::app::session::Session;
use crate::experiments::frf::{self, FrfResult, COHERENCE_THRESHOLD};
use crate::figures::bode::{self, log10_tick};
use crate::linear::state_space::natural_frequency_and_damping;
use crate::scenario::Scenario;
use crate::trajectory::{Axis, Chirp, Injection};
use egui_plot::{Line, LineStyle, Plot, PlotPoints, Points};
use nalgebra::Complex;
use std::path::{Path, PathBuf};
use std::sync::mpsc::{self, Receiver};

/// What a file dialog of this tab is for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Pick {
    Recording,
    SaveCsv,
    SaveFigure,
}

/// Where the measured records come from.
#[derive(Debug, Clone, PartialEq)]
enum Source {
    Simulated,
    Recording(PathBuf),
    /// The live loop: the rig (true) or the running simulation.
    Live(bool),
}

/// The Frequency-response tab's state.
pub struct FrfPanel {
    /// Axis excited and measured.
    pub axis: Axis,
    /// Where the chirp enters.
    pub inject: Injection,
    /// Start frequency [Hz].
    pub f0_hz: f64,
    /// End frequency [Hz].
    pub f1_hz: f64,
    /// Amplitude: [deg] at the reference, [% duty] at the output.
    pub amplitude: f64,
    /// Sweep duration [s].
    pub duration_s: f64,
    /// Sweep start [s] (the run settles before it).
    pub start_s: f64,
    /// A recorded session folder to measure.
    pub recording: String,
    job: Option<Receiver<Result<FrfResult, String>>>,
    /// Where the running measurement's records come from.
    pending_source: Option<Source>,
    result: Option<(Source, FrfResult)>,
    error: Option<String>,
    files: FilePicker<Pick>,
    /// The scenario whose `[chirp]` the settings were taken from (once per scenario).
    seeded_for: Option<String>,
    /// Whether the session's completed live sweep was taken for measuring.
    live_taken: bool,
}

impl Default for FrfPanel {
    fn default() -> Self {
        Self {
            axis: Axis::Pitch,
            inject: Injection::Reference,
            f0_hz: 0.1,
            f1_hz: 10.0,
            amplitude: 0.5,
            duration_s: 60.0,
            start_s: 2.0,
            recording: String::new(),
            job: None,
            pending_source: None,
            result: None,
            error: None,
            files: FilePicker::default(),
            seeded_for: None,
            live_taken: true,
        }
    }
}

impl std::fmt::Debug for FrfPanel {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("FrfPanel")
            .field("axis", &self.axis)
            .field("running", &self.job.is_some())
            .finish()
    }
}

impl FrfPanel {
    /// The last measurement (what the tab shows).
    pub fn result(&self) -> Option<&FrfResult> {
        self.result.as_ref().map(|(_, r)| r)
    }

    /// The measurement's error line, if the last one failed.
    pub fn error(&self) -> Option<&str> {
        self.error.as_deref()
    }

    /// Whether a measurement is running.
    pub fn running(&self) -> bool {
        self.job.is_some()
    }

    /// The chirp the settings describe.
    pub fn chirp(&self) -> Chirp {
        let (deg, pct) = match self.inject {
            Injection::Reference => (Some(self.amplitude), None),
            Injection::Output => (None, Some(self.amplitude)),
        };
        Chirp {
            axis: self.axis,
            inject: self.inject,
            motor: None,
            f0_hz: self.f0_hz,
            f1_hz: self.f1_hz,
            amplitude_deg: deg,
            amplitude_pct: pct,
            duration_s: self.duration_s,
            start_s: self.start_s,
        }
    }

    /// Start measuring the session's scenario with the chirp on the simulated rig; an invalid
    /// chirp is refused here with its reason.
    pub fn start_simulated(&mut self, scenario: &Scenario) {
        let sc = match frf::with_chirp(scenario, self.chirp()) {
            Ok(sc) => sc,
            Err(e) => {
                self.error = Some(format!("chirp: {e}"));
                return;
            }
        };
        self.spawn(Source::Simulated, move || {
            frf::run(&sc, None, frf::DEFAULT_OVERLAP).map_err(|e| e.to_string())
        });
    }

    /// Start measuring the recorded session `dir`.
    pub fn start_recording(&mut self, dir: PathBuf) {
        let d = dir.clone();
        self.spawn(Source::Recording(dir), move || {
            frf::measure_session(&d, None, frf::DEFAULT_OVERLAP).map_err(|e| e.to_string())
        });
    }

    fn spawn(
        &mut self,
        source: Source,
        work: impl FnOnce() -> Result<FrfResult, String> + Send + 'static,
    ) {
        let (tx, rx) = mpsc::channel();
        std::thread::spawn(move || {
            let _ = tx.send(work());
        });
        self.job = Some(rx);
        self.error = None;
        // The source travels with the result; keep it until then.
        self.pending_source = Some(source);
    }

    /// Take a finished measurement (called every frame; also by tests).
    pub fn poll(&mut self) {
        let Some(rx) = &self.job else { return };
        match rx.try_recv() {
            Ok(r) => {
                self.job = None;
                let source = self.pending_source.take().unwrap_or(Source::Simulated);
                match r {
                    Ok(res) => self.result = Some((source, res)),
                    Err(e) => self.error = Some(e),
                }
            }
            Err(mpsc::TryRecvError::Empty) => {}
            Err(mpsc::TryRecvError::Disconnected) => {
                self.job = None;
                self.error = Some("the measurement stopped without a result".into());
            }
        }
    }

    /// Take the settings from `scenario`'s `[chirp]`, once per scenario (a scenario written for
    /// a measurement carries the amplitude and band that suit it).
    fn seed_from(&mut self, scenario: &Scenario) {
        if self.seeded_for.as_deref() == Some(scenario.file.name.as_str()) {
            return;
        }
        self.seeded_for = Some(scenario.file.name.clone());
        let Some(c) = &scenario.file.chirp else {
            return;
        };
        self.axis = c.axis;
        self.inject = c.inject;
        self.f0_hz = c.f0_hz;
        self.f1_hz = c.f1_hz;
        self.duration_s = c.duration_s;
        self.start_s = c.start_s;
        if let Some(a) = c.amplitude_deg.or(c.amplitude_pct) {
            self.amplitude = a;
        }
    }

    fn settings_ui(&mut self, ui: &mut egui::Ui) {
        egui::Grid::new("frf_settings")
            .num_columns(4)
            .spacing([8.0, 4.0])
            .show(ui, |ui| {
                ui.label("axis");
                egui::ComboBox::from_id_salt("frf_axis")
                    .selected_text(axis_name(self.axis))
                    .show_ui(ui, |ui| {
                        ui.selectable_value(&mut self.axis, Axis::Pitch, "pitch");
                        ui.selectable_value(&mut self.axis, Axis::Yaw, "yaw");
                    });
                ui.label("inject at");
                let before = self.inject;
                egui::ComboBox::from_id_salt("frf_inject")
                    .selected_text(inject_name(self.inject))
                    .show_ui(ui, |ui| {
                        ui.selectable_value(&mut self.inject, Injection::Reference, "reference");
                        ui.selectable_value(&mut self.inject, Injection::Output, "motor duty");
                    })
                    .response
                    .on_hover_text(
                        "reference: the chirp is added to the axis reference (closed loop from \
                         reference to angle); motor duty: added to the working motor's duty \
                         after the controller (from duty to angle)",
                    );
                if self.inject != before {
                    // The other injection point's amplitude has other units.
                    self.amplitude = 0.5;
                }
                ui.end_row();
                ui.label("band [Hz]");
                ui.horizontal(|ui| {
                    ui.name_inputs("frf start frequency", |ui| {
                        ui.add(
                            egui::DragValue::new(&mut self.f0_hz)
                                .range(0.01..=100.0)
                                .speed(0.01),
                        )
                    });
                    ui.label("to");
                    ui.name_inputs("frf end frequency", |ui| {
                        ui.add(
                            egui::DragValue::new(&mut self.f1_hz)
                                .range(0.02..=100.0)
                                .speed(0.1),
                        )
                    });
                });
                ui.label(match self.inject {
                    Injection::Reference => "amplitude [°]",
                    Injection::Output => "amplitude [% duty]",
                });
                ui.name_inputs("frf amplitude", |ui| {
                    ui.add(
                        egui::DragValue::new(&mut self.amplitude)
                            .range(0.01..=20.0)
                            .speed(0.05),
                    )
                });
                ui.end_row();
                ui.label("duration [s]");
                ui.name_inputs("frf duration", |ui| {
                    ui.add(
                        egui::DragValue::new(&mut self.duration_s)
                            .range(5.0..=600.0)
                            .speed(1.0),
                    )
                });
                ui.label("off-line start [s]");
                ui.name_inputs("frf start", |ui| {
                    ui.add(
                        egui::DragValue::new(&mut self.start_s)
                            .range(0.0..=600.0)
                            .speed(0.5),
                    )
                })
                .on_hover_text(format!(
                    "off-line: when the sweep starts on the scenario's clock (the loop settles \
                     at the operating point before it); Run live starts {} s from now",
                    Session::LIVE_CHIRP_LEAD_S
                ));
                ui.end_row();
            });
    }

    fn results_ui(&mut self, ui: &mut egui::Ui) {
        let Some((source, r)) = &self.result else {
            return;
        };
        let (what, unit) = bode::describe(r);
        let from = match source {
            Source::Simulated => "simulated rig".to_string(),
            Source::Recording(d) => format!("recording {}", d.display()),
            Source::Live(true) => "live, on the rig".to_string(),
            Source::Live(false) => "live, on the running simulation".to_string(),
        };
        ui.label(egui::RichText::new(format!("{what} ({from})")).strong());
        ui.label(summary(r));
        for n in &r.notes {
            ui.label(egui::RichText::new(n).small().weak());
        }
        let link = egui::Id::unique("frf_bode_x");
        let w = ui.available_width();
        let fmt_x =
            |m: egui_plot::GridMark, _r: &std::ops::RangeInclusive<f64>| log10_tick(m.value);
        let lg = |f: f64| f.log10();
        let split = |y: &dyn Fn(usize) -> f64| {
            let (mut hi, mut lo) = (Vec::new(), Vec::new());
            for (i, row) in r.rows.iter().enumerate() {
                let p = [lg(row.freq_hz), y(i)];
                if row.coherence > COHERENCE_THRESHOLD {
                    hi.push(p);
                } else {
                    lo.push(p);
                }
            }
            (hi, lo)
        };
        // The phases unwrapped onto one branch, as the Bode figure draws them.
        let (phase, model_phase) = bode::unwrapped(&r.rows);
        let all = |y: &dyn Fn(usize) -> f64| -> Vec<[f64; 2]> {
            (0..r.rows.len())
                .map(|i| [lg(r.rows[i].freq_hz), y(i)])
                .collect()
        };
        let (phase_hi, phase_lo) = split(&|i| phase[i]);
        let (lo_f, hi_f) = (
            r.rows.first().map_or(0.0, |row| lg(row.freq_hz)),
            r.rows.last().map_or(1.0, |row| lg(row.freq_hz)),
        );
        let (mag_hi, mag_lo) = split(&|i| r.rows[i].mag_db);
        let measured_color = egui::Color32::from_rgb(90, 170, 250);
        let poor_color = egui::Color32::from_gray(130);
        let model_color = egui::Color32::from_rgb(250, 160, 60);
        let bode_plot = |ui: &mut egui::Ui,
                         id: &str,
                         y_label: String,
                         model: Vec<[f64; 2]>,
                         hi: Vec<[f64; 2]>,
                         lo: Vec<[f64; 2]>,
                         h: f32| {
            Plot::new(id)
                .width(w)
                .height(h)
                .link_axis(link, [true, false])
                .x_axis_formatter(fmt_x)
                .x_grid_spacer(decades)
                .x_axis_label("frequency [Hz]")
                .y_axis_label(y_label)
                .show(ui, |pl| {
                    pl.line(
                        Line::new("linearised model", PlotPoints::from(model))
                            .color(model_color)
                            .width(1.5),
                    );
                    pl.points(
                        Points::new(format!("γ² > {COHERENCE_THRESHOLD}"), PlotPoints::from(hi))
                            .color(measured_color)
                            .radius(2.0),
                    );
                    pl.points(
                        Points::new(format!("γ² ≤ {COHERENCE_THRESHOLD}"), PlotPoints::from(lo))
                            .color(poor_color)
                            .radius(1.5),
                    );
                });
        };
        // The legend as a row above the plots: inside them it would cover points.
        ui.horizontal_wrapped(|ui| {
            ui.colored_label(model_color, "— linearised model");
            ui.colored_label(
                measured_color,
                format!("• measured, γ² > {COHERENCE_THRESHOLD}"),
            );
            ui.colored_label(poor_color, format!("• γ² ≤ {COHERENCE_THRESHOLD}"));
            ui.label(
                egui::RichText::new(format!("|H| in dB re 1 {unit}"))
                    .small()
                    .weak(),
            );
        });
        bode_plot(
            ui,
            "frf_mag",
            "|H| [dB]".to_string(),
            all(&|i| r.rows[i].model_mag_db),
            mag_hi,
            mag_lo,
            150.0,
        );
        bode_plot(
            ui,
            "frf_phase",
            "phase [deg]".into(),
            all(&|i| model_phase[i]),
            phase_hi,
            phase_lo,
            130.0,
        );
        Plot::new("frf_coherence")
            .width(w)
            .height(80.0)
            .link_axis(link, [true, false])
            .x_axis_formatter(fmt_x)
            .x_grid_spacer(decades)
            .y_axis_label("γ²")
            .include_y(0.0)
            .include_y(1.0)
            .show(ui, |pl| {
                pl.line(
                    Line::new("γ²", PlotPoints::from(all(&|i| r.rows[i].coherence)))
                        .color(measured_color)
                        .width(1.2),
                );
                pl.line(
                    Line::new(
                        "threshold",
                        PlotPoints::from(vec![
                            [lo_f, COHERENCE_THRESHOLD],
                            [hi_f, COHERENCE_THRESHOLD],
                        ]),
                    )
                    .color(poor_color)
                    .style(LineStyle::dashed_loose()),
                );
            });
        ui.add_space(4.0);
        ui.label(egui::RichText::new("Margins of each loop (model, broken at the motor)").strong());
        egui::Grid::new("frf_margins")
            .num_columns(3)
            .striped(true)
            .show(ui, |ui| {
                ui.label("loop");
                ui.label("gain margin");
                ui.label("phase margin");
                ui.end_row();
                for m in &r.margins {
                    ui.label(format!(
                        "{} ({} motor)",
                        axis_name(m.axis),
                        m.motor.as_str()
                    ));
                    ui.label(
                        match (m.margins.gain_margin_db, m.margins.phase_crossover_hz) {
                            (Some(g), Some(f)) => format!("{g:.1} dB at {f:.2} Hz"),
                            _ => "∞ (no phase crossover)".into(),
                        },
                    );
                    ui.label(
                        match (m.margins.phase_margin_deg, m.margins.gain_crossover_hz) {
                            (Some(p), Some(f)) => format!("{p:.1}° at {f:.2} Hz"),
                            _ => "— (no gain crossover)".into(),
                        },
                    );
                    ui.end_row();
                }
            });
        egui::CollapsingHeader::new("Poles and zeros")
            .id_salt("frf_roots")
            .show(ui, |ui| {
                roots_ui(ui, "plant poles (motor to angle)", &r.plant_poles);
                roots_ui(ui, "plant zeros", &r.plant_zeros);
                roots_ui(ui, "closed-loop poles", &r.closed_loop_poles);
            });
    }
}

/// The tab's one-line verdict on a measurement: coherent bins and the worst deviation from
/// the model there.
pub fn summary(r: &FrfResult) -> String {
    format!(
        "{} of {} bins with γ² > {COHERENCE_THRESHOLD}; worst |measured − model| there: {:.2} dB, {:.1}°",
        r.coherent,
        r.rows.len(),
        r.worst_mag_db,
        r.worst_phase_deg
    )
}

/// Grid marks of a log₁₀ frequency axis: decades strong, 2× and 5× between them light (a
/// linear spacer would put lines at 10^0.1 steps and label one of them).
fn decades(input: egui_plot::GridInput) -> Vec<egui_plot::GridMark> {
    let (lo, hi) = input.bounds;
    let mut marks = Vec::new();
    if !(lo.is_finite() && hi.is_finite()) || hi - lo > 12.0 {
        return marks;
    }
    for k in (lo.floor() as i32 - 1)..=(hi.ceil() as i32) {
        for (d, step) in [(1.0f64, 1.0), (2.0, 0.301), (5.0, 0.301)] {
            let v = (d * 10f64.powi(k)).log10();
            if v >= lo && v <= hi {
                marks.push(egui_plot::GridMark {
                    value: v,
                    step_size: step,
                });
            }
        }
    }
    marks
}

/// One line per root with Im ≥ 0 (a conjugate pair once), sorted by |s|.
fn roots_ui(ui: &mut egui::Ui, title: &str, roots: &[Complex<f64>]) {
    let mut rs: Vec<_> = roots.iter().filter(|s| s.im >= -1e-9).copied().collect();
    rs.sort_by(|a, b| a.norm().total_cmp(&b.norm()));
    ui.label(
        egui::RichText::new(format!("{title} [rad/s]"))
            .small()
            .strong(),
    );
    if rs.is_empty() {
        ui.small("none");
    }
    for s in rs {
        let (f, z) = natural_frequency_and_damping(s);
        ui.small(if s.im.abs() < 1e-9 {
            format!("{:.3} (real, {f:.3} Hz)", s.re)
        } else {
            format!("{:.3} ± {:.3}j ({f:.3} Hz, ζ {z:.3})", s.re, s.im.abs())
        });
    }
}

fn axis_name(a: Axis) -> &'static str {
    match a {
        Axis::Pitch => "pitch",
        Axis::Yaw => "yaw",
    }
}

fn inject_name(i: Injection) -> &'static str {
    match i {
        Injection::Reference => "reference",
        Injection::Output => "motor duty",
    }
}

impl Panel for FrfPanel {
    fn name(&self) -> &'static str {
        "Frequency"
    }

    fn ui(&mut self, ui: &mut egui::Ui, session: &mut Session) {
        self.poll();
        self.seed_from(&session.scenario);
        self.take_live(session);
        let live = session
            .live_chirp
            .as_ref()
            .is_some_and(crate::app::chirp_capture::LiveChirp::running);
        let running = self.job.is_some() || live;
        ui.label(
            egui::RichText::new(
                "A logarithmic chirp, measured by Welch's H1 with its coherence, beside the \
                 loop linearised at the operating point (as `dtras frf`).",
            )
            .small()
            .weak(),
        );
        ui.add_enabled_ui(!running, |ui| self.settings_ui(ui));
        ui.horizontal(|ui| {
            if ui
                .add_enabled(!running, egui::Button::new("Measure on the simulated rig"))
                .on_hover_text("runs the scenario (with its live edits) and the chirp off-line")
                .clicked()
            {
                let sc = session.scenario.clone();
                self.start_simulated(&sc);
            }
            #[cfg(feature = "hardware")]
            let on_rig = session.hardware.is_some();
            #[cfg(not(feature = "hardware"))]
            let on_rig = false;
            if ui
                .add_enabled(!running, egui::Button::new("Run live"))
                .on_hover_text(if on_rig {
                    "adds the chirp to the connected rig's loop (armed only; inside the duty \
                     ceiling; Abort, Esc or a disarm stops it), then measures it"
                } else {
                    "adds the chirp to the running simulation now, then measures it"
                })
                .clicked()
            {
                self.start_live(session);
            }
            // A live sweep has its progress bar below; a job its spinner.
            if self.job.is_some() {
                ui.spinner();
            }
            if running {
                ui.ctx().request_repaint();
            }
        });
        if let Some(c) = session.live_chirp.as_ref().filter(|c| c.running()) {
            let p = c.progress();
            let f = c
                .chirp
                .frequency_hz(c.chirp.start_s + p * c.chirp.duration_s);
            let text = if p == 0.0 {
                "chirp: waiting for the sweep".to_string()
            } else {
                format!("chirp {:.0} % ({f:.2} Hz)", 100.0 * p)
            };
            let mut abort = false;
            ui.horizontal(|ui| {
                ui.add(
                    egui::ProgressBar::new(p as f32)
                        .text(text)
                        .desired_width(260.0),
                );
                abort = ui.button("Abort").clicked();
            });
            if abort {
                session.abort_live_chirp();
            }
        }
        if self.recording.is_empty() {
            if let Some(last) = &session.last_recording {
                self.recording = last.dir.display().to_string();
            }
        }
        ui.horizontal(|ui| {
            ui.label("recording");
            ui.add(egui::TextEdit::singleline(&mut self.recording).desired_width(180.0));
            browse_button(
                ui,
                &mut self.files,
                Pick::Recording,
                FileKind::Recording,
                Mode::Open,
                "Recorded session that ran a [chirp]",
                &self.recording,
                &session.recent,
            );
            if ui
                .add_enabled(
                    !running && !self.recording.trim().is_empty(),
                    egui::Button::new("Measure recording"),
                )
                .on_hover_text(
                    "a session recorded with a [chirp] in its scenario (on the rig: armed, the \
                     chirp inside the duty ceiling; the E-stop aborts it)",
                )
                .clicked()
            {
                self.start_recording(PathBuf::from(self.recording.trim()));
            }
        });
        if let Some(e) = &self.error {
            ui.colored_label(crate::app::fields::ERROR_COLOR, e);
        }
        if self.result.is_some() {
            ui.horizontal(|ui| {
                if ui.button("Save CSV…").clicked() {
                    self.files.open(
                        Pick::SaveCsv,
                        FileKind::ExportCsv,
                        Mode::Save,
                        "Save the frequency response (CSV)",
                        Some(Path::new("frf.csv")),
                    );
                }
                if ui.button("Save figure…").clicked() {
                    self.files.open(
                        Pick::SaveFigure,
                        FileKind::ExportImage,
                        Mode::Save,
                        "Save the Bode figure (PNG or SVG)",
                        Some(Path::new("frf.svg")),
                    );
                }
            });
        }
        self.results_ui(ui);
        if let Some((pick, path)) = self.files.show(ui.ctx()) {
            match pick {
                Pick::Recording => {
                    session.recent.push(FileKind::Recording, &path);
                    self.recording = path.display().to_string();
                }
                Pick::SaveCsv | Pick::SaveFigure => match self.save(pick == Pick::SaveCsv, &path) {
                    Ok(msg) => session.info(msg),
                    Err(e) => session.error(format!("{e:#}")),
                },
            }
        }
    }
}

impl FrfPanel {
    /// Start the settings' chirp on the live loop (see [`Session::start_live_chirp`]); a
    /// refusal is the tab's error line.
    pub fn start_live(&mut self, session: &mut Session) {
        match session.start_live_chirp(self.chirp()) {
            Ok(()) => {
                self.error = None;
                self.live_taken = false;
            }
            Err(e) => self.error = Some(format!("chirp: {e}")),
        }
    }

    /// Measure the session's live sweep once it is complete (once per sweep); an aborted
    /// one is the tab's error line.
    fn take_live(&mut self, session: &Session) {
        use crate::app::chirp_capture::LiveState;
        if self.live_taken || self.job.is_some() {
            return;
        }
        let Some(c) = &session.live_chirp else { return };
        match &c.state {
            LiveState::Complete => {
                self.live_taken = true;
                let c = c.clone();
                self.spawn(Source::Live(c.on_rig), move || c.measure());
            }
            LiveState::Aborted(why) => {
                self.live_taken = true;
                self.error = Some(format!("chirp aborted: {why}"));
            }
            LiveState::Waiting | LiveState::Sweeping => {}
        }
    }

    /// Write the last measurement as CSV (`csv`) or as the Bode figure (PNG, or SVG by the
    /// extension) to `path`; the status line to show.
    pub fn save(&self, csv: bool, path: &Path) -> anyhow::Result<String> {
        use anyhow::Context as _;
        let r = self
            .result()
            .ok_or_else(|| anyhow::anyhow!("nothing to save: measure first"))?;
        if csv {
            let mut out = Vec::new();
            frf::write_csv(&mut out, &r.rows)?;
            std::fs::write(path, out).with_context(|| format!("writing {}", path.display()))?;
            return Ok(format!(
                "wrote {} ({} frequencies)",
                path.display(),
                r.rows.len()
            ));
        }
        use crate::render::publication::{self, PublicationStyle};
        let fig = bode::figure("frf", r);
        let style = PublicationStyle::default();
        if path
            .extension()
            .is_some_and(|e| e.eq_ignore_ascii_case("svg"))
        {
            std::fs::write(path, publication::svg(&fig, &style)?)
                .with_context(|| format!("writing {}", path.display()))?;
        } else {
            publication::write_png(&fig, &style, path)?;
        }
        Ok(format!("wrote {}", path.display()))
    }
}
