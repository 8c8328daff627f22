//! DTRAS Studio, the desktop app (feature `app`): the live simulated rig with tuning panels
//! and live plots.
//!
//! ```text
//!  ┌ menu: File · run controls (pause, step, reset, speed) · theme · Help · E-STOP ┐
//!  │ side bar (tabs, fixed width): │ plots (linked time axis, 2 × 3 grid) │ 3D rig │
//!  │ Source Controller Estimator   │                                      │ (whole │
//!  │ Trajectory Disturbances       │                                      │ height)│
//!  │ Parameters Metrics            │                                      │        │
//!  └ status: the active source's time, run/link and arm state, records, messages ──┘
//! ```
//!
//! The simulation runs on its own thread ([`loop_handle`]); the GUI drains telemetry every
//! frame and sends settings back as messages. Keys ([`SHORTCUTS`], the Help overlay): Esc
//! emergency stop (read from the frame's raw input, so it works whatever has keyboard
//! focus), Space pause/resume, R reset, F1 or ? help. Layout choices (tab, side-bar width,
//! theme, window length, recent files) persist through eframe's storage.
//!
//! Files: `keys.rs` (shortcuts, Help overlay), `status.rs` (the status bar), `panels/` (the
//! side-bar tabs and the plots), `session/` (what the GUI writes to the loops).
//!
//! Must not: do physics or block on the loop.

pub mod chirp_capture;
pub mod fields;
mod file_actions;
pub mod file_dialog;
#[cfg(feature = "hardware")]
pub mod hardware_link;
pub mod history;
mod keys;
pub mod loop_handle;
pub mod panel;
pub mod panels;
pub mod replay;
pub mod session;
mod status;
pub mod step_capture;

use anyhow::Context as _;
use egui::{Color32, RichText};
use loop_handle::{Clock, LoopCommand, SPEED_RANGE};
use panel::Panel;
use panels::plots::{PlotSettings, PlotsPanel};
use session::Session;
use std::path::PathBuf;

pub use file_actions::PendingDiscard;
pub use keys::{estop_key_pressed, SHORTCUTS};
pub use session::{default_scenario, embedded_default_scenario};
#[cfg(feature = "hardware")]
pub use status::rig_status;
pub use status::{SourceStatus, StatusLevel};

/// How to start the app.
#[derive(Debug, Clone)]
pub struct AppOptions {
    /// Scenario to open (None: the default scenario).
    pub scenario: Option<PathBuf>,
    /// Real-time thread, or a manual clock for tests and benches.
    pub clock: Clock,
    /// Start paused.
    pub start_paused: bool,
    /// Read and write remembered UI state (off for tests).
    pub persist: bool,
}

impl Default for AppOptions {
    fn default() -> Self {
        Self {
            scenario: None,
            clock: Clock::RealTime,
            start_paused: false,
            persist: true,
        }
    }
}

/// Side-bar width before anything is remembered [points]: the widest tab (Source's file
/// names, the Fuzzy rule table) fits without scrolling.
pub const SIDE_WIDTH_DEFAULT: f32 = 540.0;
/// Side-bar widths the user can drag to [points].
pub const SIDE_WIDTH_RANGE: std::ops::RangeInclusive<f32> = 320.0..=800.0;

/// What is remembered between runs.
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
#[serde(default)]
struct UiState {
    tab: String,
    plots: PlotSettings,
    /// Recent scenarios of versions before `recent_files` (read once, then folded in).
    recent: Vec<PathBuf>,
    /// Recent files of each kind.
    recent_files: file_dialog::RecentFiles,
    speed: f64,
    /// Side-bar width [points] (the same for every tab).
    side_width: f32,
    /// Dark theme (else light).
    dark: bool,
    /// The Source panel's IMU choice (rig link or UM7 port, baud, rate).
    imu_source: session::ImuSourceSettings,
}

impl Default for UiState {
    fn default() -> Self {
        Self {
            tab: "Controller".into(),
            plots: PlotSettings::default(),
            recent: Vec::new(),
            recent_files: file_dialog::RecentFiles::default(),
            speed: 1.0,
            side_width: SIDE_WIDTH_DEFAULT,
            dark: true,
            imu_source: session::ImuSourceSettings::default(),
        }
    }
}

/// The app.
pub struct DtrasApp {
    session: Session,
    panels: Vec<Box<dyn Panel>>,
    tab: String,
    plots: PlotsPanel,
    paused: bool,
    speed: f64,
    /// The open file dialog, if any.
    files: file_actions::AppFiles,
    /// The unsaved-changes question, while it waits for an answer.
    pending_discard: Option<PendingDiscard>,
    /// The user agreed to close with unsaved changes.
    close_confirmed: bool,
    /// Close the window on the next frame.
    close_now: bool,
    persist: bool,
    /// The 3D rig view's camera and options.
    rig: crate::render::RigViewState,
    /// Show the 3D rig beside the plots.
    show_rig: bool,
    /// Where the last frame put each part of the window.
    regions: AppRegions,
    /// Side-bar width [points]: kept whatever the tab shows (content scrolls instead).
    side_width: f32,
    /// Dark theme (else light).
    dark: bool,
    /// The theme last handed to egui (set again only when it changes).
    applied_dark: Option<bool>,
    /// The Help overlay (keyboard shortcuts) is open.
    show_help: bool,
}

/// Where the last frame drew each part of the window (points), e.g. to crop a screenshot.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AppRegions {
    /// The side bar with the tool tabs.
    pub side: egui::Rect,
    /// The plot area.
    pub plots: egui::Rect,
    /// The 3D rig panel (None while hidden).
    pub rig: Option<egui::Rect>,
}

impl Default for AppRegions {
    /// Nothing drawn yet.
    fn default() -> Self {
        Self {
            side: egui::Rect::NOTHING,
            plots: egui::Rect::NOTHING,
            rig: None,
        }
    }
}

/// egui's fonts plus its emoji and icon fonts as fallbacks: the file dialogs' icons (📂, 🗋,
/// ⬆, …) are not in Ubuntu Light, and a missing glyph must not draw as tofu (or panic).
pub fn install_fonts(ctx: &egui::Context) {
    let mut fonts = egui::FontDefinitions::default();
    for (name, bytes) in [
        (
            "NotoEmoji-Regular",
            epaint_default_fonts::NOTO_EMOJI_REGULAR,
        ),
        ("emoji-icon-font", epaint_default_fonts::EMOJI_ICON),
    ] {
        fonts.font_data.insert(
            name.to_owned(),
            std::sync::Arc::new(egui::FontData::from_static(bytes)),
        );
        for family in [egui::FontFamily::Proportional, egui::FontFamily::Monospace] {
            fonts
                .families
                .entry(family)
                .or_default()
                .push(name.to_owned());
        }
    }
    ctx.set_fonts(fonts);
}

impl DtrasApp {
    /// Build the app (starts the loop).
    pub fn new(cc: &eframe::CreationContext<'_>, options: AppOptions) -> anyhow::Result<Self> {
        install_fonts(&cc.egui_ctx);
        let state: UiState = if options.persist {
            cc.storage
                .and_then(|s| eframe::get_value(s, eframe::APP_KEY))
                .unwrap_or_default()
        } else {
            UiState::default()
        };
        // The 3D rig view's GPU resources, once (without wgpu the view shows a notice).
        if let Some(rs) = cc.wgpu_render_state.as_ref() {
            crate::render::register(rs);
        }
        Self::with_state(state, options)
    }

    /// Build the app without eframe (nothing remembered is read), to draw it with
    /// [`Self::frame_ui`] into any egui context, e.g. [`crate::render::OffscreenRenderer`]
    /// (whose device has the 3D view's resources registered already).
    pub fn headless(options: AppOptions) -> anyhow::Result<Self> {
        Self::with_state(UiState::default(), options)
    }

    fn with_state(state: UiState, options: AppOptions) -> anyhow::Result<Self> {
        let scenario = match &options.scenario {
            Some(p) => crate::scenario::Scenario::load(p)
                .with_context(|| format!("loading scenario {}", p.display()))?,
            None => default_scenario()?,
        };
        let mut session = Session::start(scenario, options.clock, options.start_paused)?;
        session.recent = state.recent_files.clone();
        for p in state.recent.iter().rev() {
            session.recent.push(file_dialog::FileKind::Scenario, p);
        }
        // Remembered settings that no longer pass (hand-edited storage) fall back to defaults.
        let _ = session.set_imu_source(state.imu_source.clone());
        if let Some(p) = &options.scenario {
            session.recent.push(file_dialog::FileKind::Scenario, p);
        }
        let speed = state.speed.clamp(*SPEED_RANGE.start(), *SPEED_RANGE.end());
        session.send(LoopCommand::SetSpeed(speed));
        Ok(Self {
            rig: crate::render::RigViewState::default(),
            show_rig: true,
            session,
            panels: panels::all(),
            tab: state.tab,
            plots: PlotsPanel::new(state.plots),
            paused: options.start_paused,
            speed,
            files: Default::default(),
            pending_discard: None,
            close_confirmed: false,
            close_now: false,
            persist: options.persist,
            regions: AppRegions::default(),
            side_width: if state.side_width.is_finite() {
                state
                    .side_width
                    .clamp(*SIDE_WIDTH_RANGE.start(), *SIDE_WIDTH_RANGE.end())
            } else {
                SIDE_WIDTH_DEFAULT
            },
            dark: state.dark,
            applied_dark: None,
            show_help: false,
        })
    }

    /// Whether the dark theme is on (else light).
    pub fn dark(&self) -> bool {
        self.dark
    }

    /// Switch between the dark and the light theme (remembered with the layout).
    pub fn set_dark(&mut self, dark: bool) {
        self.dark = dark;
    }

    /// Whether the Help overlay is open.
    pub fn help_open(&self) -> bool {
        self.show_help
    }

    /// Open or close the Help overlay.
    pub fn set_help_open(&mut self, open: bool) {
        self.show_help = open;
    }

    /// Where the last frame drew the side bar, the plots and the 3D rig.
    pub fn regions(&self) -> AppRegions {
        self.regions
    }

    /// The selected side-bar tab.
    pub fn tab(&self) -> &str {
        &self.tab
    }

    /// Select a side-bar tab by its label; an unknown label is an error listing the tabs.
    pub fn select_tab(&mut self, name: &str) -> anyhow::Result<()> {
        if self.panels.iter().any(|p| p.name() == name) {
            self.tab = name.to_string();
            Ok(())
        } else {
            let names: Vec<&str> = self.panels.iter().map(|p| p.name()).collect();
            anyhow::bail!("no tab `{name}`; the tabs are {}", names.join(", "))
        }
    }

    /// The session (tests and benches drive the loop through it).
    pub fn session(&self) -> &Session {
        &self.session
    }

    /// The session, mutably.
    pub fn session_mut(&mut self) -> &mut Session {
        &mut self.session
    }

    /// The captured steps as (axis, step time [s], gains, step size [deg]), oldest first.
    pub fn steps_captured(&self) -> Vec<(&'static str, f64, String, f64)> {
        self.session
            .steps
            .captured()
            .map(|c| {
                let axis = match c.axis {
                    crate::trajectory::Axis::Pitch => "pitch",
                    crate::trajectory::Axis::Yaw => "yaw",
                };
                (axis, c.t_s, c.gains.clone(), c.metrics.step_deg)
            })
            .collect()
    }

    /// The plot area (window length, follow mode).
    pub fn plots_mut(&mut self) -> &mut PlotsPanel {
        &mut self.plots
    }

    /// Whether the GUI has the loop paused.
    pub fn paused(&self) -> bool {
        self.paused
    }

    /// Pause or resume.
    pub fn set_paused(&mut self, paused: bool) {
        self.paused = paused;
        self.session.send(LoopCommand::SetPaused(paused));
        self.session.info(if paused { "paused" } else { "running" });
    }

    /// Emergency stop: zero duties and disarm.
    pub fn emergency_stop(&mut self) {
        #[cfg(feature = "hardware")]
        if let Some(hw) = &self.session.hardware {
            hw.emergency_stop();
        }
        self.session
            .send(LoopCommand::Sim(crate::sim::SimCommand::EmergencyStop));
        self.session
            .error("EMERGENCY STOP: duties zeroed, motors disarmed (Arm to continue)");
    }

    fn menu_ui(&mut self, ui: &mut egui::Ui) {
        egui::MenuBar::new().ui(ui, |ui| {
            ui.menu_button("File", |ui| self.file_menu_ui(ui));
            ui.separator();
            let label = if self.paused { "Run" } else { "Pause" };
            if ui.button(label).on_hover_text("Space").clicked() {
                self.set_paused(!self.paused);
            }
            if ui
                .add_enabled(self.paused, egui::Button::new("Step"))
                .on_hover_text("One control tick")
                .clicked()
            {
                self.session.send(LoopCommand::StepOnce);
            }
            if ui
                .button("Reset")
                .on_hover_text("Restart from t = 0 with the current settings (R)")
                .clicked()
            {
                self.session.restart();
            }
            ui.label("speed");
            let r = ui.name_inputs("speed", |ui| {
                ui.add(
                    egui::Slider::new(&mut self.speed, SPEED_RANGE)
                        .logarithmic(true)
                        .suffix("×")
                        .max_decimals(2),
                )
            });
            if r.changed() {
                self.session.send(LoopCommand::SetSpeed(self.speed));
            }
            ui.separator();
            panels::recording::record_button_ui(ui, &mut self.session);
            ui.separator();
            ui.checkbox(&mut self.show_rig, "3D rig");
            ui.separator();
            let (label, tip) = if self.dark {
                ("Light", "Switch to the light theme (remembered)")
            } else {
                ("Dark", "Switch to the dark theme (remembered)")
            };
            if ui.button(label).on_hover_text(tip).clicked() {
                self.dark = !self.dark;
            }
            if ui
                .selectable_label(self.show_help, "Help")
                .on_hover_text("Keyboard shortcuts (F1 or ?)")
                .clicked()
            {
                self.show_help = !self.show_help;
            }
            ui.separator();
            let estop = egui::Button::new(RichText::new("E-STOP").strong().color(Color32::WHITE))
                .fill(Color32::from_rgb(0xb0, 0x1c, 0x1c));
            if ui
                .add(estop)
                .on_hover_text("Esc: zero duties, disarm")
                .clicked()
            {
                self.emergency_stop();
            }
            // On the rig, arming needs the risk statement acknowledged in the Source tab.
            if !self.rig_connected()
                && !self.session.handle.shared().armed()
                && ui.button("Arm").clicked()
            {
                self.session
                    .send(LoopCommand::Sim(crate::sim::SimCommand::Arm));
                self.session.info("armed");
            }
        });
    }

    /// Whether the rig (real or emulated) is the active source.
    pub fn rig_connected(&self) -> bool {
        #[cfg(feature = "hardware")]
        {
            self.session.hardware.is_some()
        }
        #[cfg(not(feature = "hardware"))]
        {
            false
        }
    }

    fn side_ui(&mut self, ui: &mut egui::Ui) {
        ui.horizontal_wrapped(|ui| {
            for p in &self.panels {
                let name = p.name();
                if ui.selectable_label(self.tab == name, name).clicked() {
                    self.tab = name.to_string();
                }
            }
        });
        ui.separator();
        // Both directions: a tab wider than the side bar scrolls instead of widening it, so
        // the bar keeps its width whatever the tab.
        egui::ScrollArea::both()
            .auto_shrink([false, false])
            .show(ui, |ui| {
                let session = &mut self.session;
                if let Some(p) = self.panels.iter_mut().find(|p| p.name() == self.tab) {
                    p.ui(ui, session);
                } else if let Some(p) = self.panels.first_mut() {
                    p.ui(ui, session);
                }
            });
    }

    fn windows_ui(&mut self, ctx: &egui::Context) {
        if let Some(err) = self.session.scenario_error.clone() {
            let mut open = true;
            egui::Window::new("Scenario not loaded")
                .collapsible(false)
                .resizable(true)
                .default_width(520.0)
                .open(&mut open)
                .show(ctx, |ui| {
                    ui.colored_label(fields::ERROR_COLOR, &err);
                    ui.label("The running session is unchanged.");
                    if ui.button("Dismiss").clicked() {
                        self.session.scenario_error = None;
                    }
                });
            if !open {
                self.session.scenario_error = None;
            }
        }
        self.file_windows_ui(ctx);
    }
}

impl DtrasApp {
    /// The 3D rig at the latest record (true attitude, reference ghost, motor speeds, thrusts).
    fn rig_ui(&mut self, ui: &mut egui::Ui) {
        ui.horizontal(|ui| {
            ui.strong("3D rig");
            crate::render::rig_view_options_ui(ui, &mut self.rig);
        });
        // The live run's newest record, or the replay's at its cursor. The view takes the
        // panel's whole height (a tall view widens its field of view, see render::rig_view).
        match self.session.display_record() {
            Some(r) => {
                let pose = crate::render::RigPose::from_record(r);
                crate::render::rig_view_ui(ui, &pose, &mut self.rig);
            }
            None => {
                ui.label("waiting for the first record…");
            }
        }
    }
}

impl DtrasApp {
    /// One frame of the whole window into the root `ui` (what `eframe::App::ui` does; the
    /// seam for drawing the app without eframe, e.g. off-screen).
    pub fn frame_ui(&mut self, ui: &mut egui::Ui) {
        #[cfg(feature = "hardware")]
        let had_hardware = self.session.hardware.is_some();
        self.session.poll();
        let ctx = ui.ctx().clone();
        self.keys(&ctx);
        if self.applied_dark != Some(self.dark) {
            self.applied_dark = Some(self.dark);
            ctx.set_theme(if self.dark {
                egui::Theme::Dark
            } else {
                egui::Theme::Light
            });
        }
        egui::Panel::top("dtras_menu").show(ui, |ui| self.menu_ui(ui));
        egui::Panel::bottom("dtras_status").show(ui, |ui| self.status_ui(ui));
        self.regions.side = egui::Panel::left("dtras_tools")
            .resizable(true)
            .default_size(self.side_width)
            .size_range(SIDE_WIDTH_RANGE)
            .show(ui, |ui| self.side_ui(ui))
            .response
            .rect;
        // What the user dragged it to (remembered); the content never changes it.
        self.side_width = self.regions.side.width();
        // Connecting the rig pauses the simulation; once the rig is gone (Disconnect in the
        // Source tab) the simulation goes back to the GUI's own Pause/Run state.
        #[cfg(feature = "hardware")]
        if had_hardware && self.session.hardware.is_none() {
            self.session.send(LoopCommand::SetPaused(self.paused));
        }
        self.regions.rig = self.show_rig.then(|| {
            egui::Panel::right("dtras_rig")
                .resizable(true)
                .default_size(480.0)
                .size_range(240.0..=1000.0)
                .show(ui, |ui| self.rig_ui(ui))
                .response
                .rect
        });
        self.regions.plots = egui::CentralPanel::default()
            .show(ui, |ui| self.plots.ui(ui, &self.session))
            .response
            .rect;
        self.windows_ui(&ctx);
        self.help_ui(&ctx);
        if !self.paused {
            ctx.request_repaint();
        }
    }

    /// One frame of the plot area alone, filling `ui` (takes the loop's new records first).
    pub fn plots_ui(&mut self, ui: &mut egui::Ui) {
        self.session.poll();
        self.plots.ui(ui, &self.session);
    }
}

impl eframe::App for DtrasApp {
    fn ui(&mut self, ui: &mut egui::Ui, _frame: &mut eframe::Frame) {
        self.frame_ui(ui);
    }

    fn save(&mut self, storage: &mut dyn eframe::Storage) {
        if !self.persist {
            return;
        }
        let state = UiState {
            tab: self.tab.clone(),
            plots: self.plots.settings.clone(),
            recent: Vec::new(),
            recent_files: self.session.recent.clone(),
            speed: self.speed,
            side_width: self.side_width,
            dark: self.dark,
            imu_source: self.session.imu_source.clone(),
        };
        eframe::set_value(storage, eframe::APP_KEY, &state);
    }
}

/// Open the DTRAS Studio window (blocks until it is closed).
pub fn run(options: AppOptions) -> anyhow::Result<()> {
    let native = eframe::NativeOptions {
        viewport: egui::ViewportBuilder::default()
            .with_title("DTRAS Studio")
            .with_inner_size([1600.0, 1000.0])
            .with_min_inner_size([900.0, 600.0]),
        ..Default::default()
    };
    eframe::run_native(
        "DTRAS Studio",
        native,
        Box::new(move |cc| {
            DtrasApp::new(cc, options)
                .map(|a| Box::new(a) as Box<dyn eframe::App>)
                .map_err(|e| format!("{e:#}").into())
        }),
    )
    .map_err(|e| anyhow::anyhow!("running the window: {e}"))
}
