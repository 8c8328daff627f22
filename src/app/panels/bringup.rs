//! Bring-up panel: what a new rig owner does before the controller runs — probe the ports
//! for a rig (handshake only), test the motors one at a time behind an interlock, check the
//! signs of encoders, gyro and motors, and calibrate (gyro bias, six-position accelerometer,
//! ESC zero throttle) into the scenario's `[calibration]` section. Order and reasons:
//! docs/hardware.md, *Bring-up*.
//!
//! Must not: block the frame (probes run on their own thread and are polled), or change the
//! loop other than through the session's validating methods.

use crate::app::fields::ERROR_COLOR;
use crate::app::panel::Panel;
use crate::app::session::Session;
use crate::hardware::signs::{SignCheckRun, Verdict, SIGN_CHECKS};
use crate::propulsion::MOTOR_NAMES;
use crate::sensors::calibration::{
    accel_position_mean, gyro_bias_from_rest, six_position_solve, SixPosition, ESC_ZERO_RANGE_PCT,
    NOMINAL_ZERO_THROTTLE_PCT,
};
use crate::sensors::{ImuSample, RigCalibration};
use egui::{Color32, RichText};

/// How long the gyro bias is averaged [s of loop time].
pub const GYRO_CAPTURE_S: f64 = 3.0;
/// How long each accelerometer position is averaged [s of loop time].
pub const ACCEL_CAPTURE_S: f64 = 1.0;

const PASS: Color32 = Color32::from_rgb(0x7c, 0xe0, 0x7c);
const WARN: Color32 = Color32::from_rgb(0xff, 0xc8, 0x50);

/// What a capture is for.
#[derive(Debug, Clone, Copy, PartialEq)]
enum CaptureKind {
    Gyro,
    Accel(SixPosition),
}

/// Raw IMU samples being collected from the live telemetry.
#[derive(Debug, Clone)]
struct Capture {
    kind: CaptureKind,
    /// Loop time of the first sample [s] (`None` until one came).
    from_s: Option<f64>,
    samples: Vec<ImuSample>,
}

#[cfg(feature = "hardware")]
#[derive(Debug)]
enum Probe {
    Running(crate::hardware::probe::ProbeJob),
    Done(Result<crate::hardware::probe::ProbeReport, String>),
}

/// The Bring-up tab.
#[derive(Debug)]
pub struct BringupPanel {
    /// Ports found by the last scan (`None` before the first).
    ports: Option<Vec<String>>,
    /// A path typed by hand (e.g. the `/dev/pts/N` that `dtras emulate` printed).
    typed_port: String,
    /// Probes by port, in the order started.
    #[cfg(feature = "hardware")]
    probes: Vec<(String, Probe)>,
    /// The interlock checkbox.
    interlock: bool,
    /// Slider positions [%].
    sliders: [f64; 4],
    /// Which slider was being dragged last frame.
    dragging: [bool; 4],
    /// One run per sign check (None: not started).
    checks: Vec<Option<SignCheckRun>>,
    /// Loop time of the newest record already fed to checks and captures (with its run).
    fed_to: Option<(u64, f64)>,
    /// The calibration being edited (None: take the session's).
    draft: Option<RigCalibration>,
    capture: Option<Capture>,
    accel_means: [Option<[f64; 3]>; 6],
    /// Result of the last calibration step (error or not).
    message: Option<(bool, String)>,
}

impl Default for BringupPanel {
    fn default() -> Self {
        Self {
            ports: None,
            typed_port: String::new(),
            #[cfg(feature = "hardware")]
            probes: Vec::new(),
            interlock: false,
            sliders: [NOMINAL_ZERO_THROTTLE_PCT; 4],
            dragging: [false; 4],
            checks: vec![None; SIGN_CHECKS.len()],
            fed_to: None,
            draft: None,
            capture: None,
            accel_means: [None; 6],
            message: None,
        }
    }
}

impl Panel for BringupPanel {
    fn name(&self) -> &'static str {
        "Bring-up"
    }

    fn ui(&mut self, ui: &mut egui::Ui, session: &mut Session) {
        self.feed(session);
        ui.label(
            RichText::new(
                "In order: find the rig, test each motor, check the signs, calibrate. \
                 docs/hardware.md, Bring-up, says why.",
            )
            .small(),
        );
        ui.add_space(4.0);
        egui::CollapsingHeader::new(RichText::new("1 · Ports").strong())
            .default_open(true)
            .show(ui, |ui| self.ports_ui(ui, session));
        egui::CollapsingHeader::new(RichText::new("2 · Motor test").strong())
            .default_open(true)
            .show(ui, |ui| self.motor_test_ui(ui, session));
        egui::CollapsingHeader::new(RichText::new("3 · Sign checks").strong())
            .default_open(true)
            .show(ui, |ui| self.signs_ui(ui));
        egui::CollapsingHeader::new(RichText::new("4 · Calibration").strong())
            .default_open(true)
            .show(ui, |ui| self.calibration_ui(ui, session));
    }
}

impl BringupPanel {
    /// Feed the records that arrived since the last frame to the running checks and capture.
    fn feed(&mut self, session: &Session) {
        let recs = session.history.records();
        let run = session.history.run_id();
        let after = match self.fed_to {
            Some((r, t)) if r == run => t,
            _ => f64::NEG_INFINITY,
        };
        let start = recs.partition_point(|r| r.t_s <= after);
        // Samples come corrected by the calibration the loop runs with; captures need them raw.
        let cal = &session.scenario.file.calibration;
        for r in &recs[start..] {
            for c in self.checks.iter_mut().flatten() {
                c.feed(r);
            }
            if let Some(cap) = &mut self.capture {
                if r.imu_fresh {
                    cap.from_s.get_or_insert(r.t_s);
                    cap.samples.push(cal.uncorrect(&r.imu));
                }
            }
        }
        if let Some(last) = recs.last() {
            self.fed_to = Some((run, last.t_s));
        }
        let end_s = recs.last().map_or(0.0, |r| r.t_s);
        self.finish_capture(end_s, cal);
    }

    fn finish_capture(&mut self, now_s: f64, session_cal: &RigCalibration) {
        let Some(cap) = &self.capture else { return };
        let need_s = match cap.kind {
            CaptureKind::Gyro => GYRO_CAPTURE_S,
            CaptureKind::Accel(_) => ACCEL_CAPTURE_S,
        };
        if cap.from_s.is_none_or(|t0| now_s - t0 < need_s) {
            return;
        }
        let Some(cap) = self.capture.take() else {
            return;
        };
        let mut draft = self.draft.clone().unwrap_or_else(|| session_cal.clone());
        let g = crate::units::STANDARD_GRAVITY;
        self.message = Some(match cap.kind {
            CaptureKind::Gyro => match gyro_bias_from_rest(&cap.samples) {
                Ok(b) => {
                    draft.gyro_bias_deg_per_s = b;
                    self.draft = Some(draft);
                    (
                        false,
                        format!(
                            "gyro bias from {} samples: {}",
                            cap.samples.len(),
                            fmt3(&b, "°/s")
                        ),
                    )
                }
                Err(e) => (true, e.to_string()),
            },
            CaptureKind::Accel(p) => match accel_position_mean(p, &cap.samples, g) {
                Ok(m) => {
                    self.accel_means[p.index()] = Some(m);
                    (false, format!("{p}: mean {}", fmt3(&m, "m/s²")))
                }
                Err(e) => (true, e.to_string()),
            },
        });
    }

    fn ports_ui(&mut self, ui: &mut egui::Ui, session: &mut Session) {
        #[cfg(not(feature = "hardware"))]
        {
            let _ = (&session, &self.ports);
            ui.label("This build has no serial support (feature `hardware`).");
        }
        #[cfg(feature = "hardware")]
        {
            use crate::hardware::probe::{candidate_ports, ProbeJob, PROBE_TIMEOUT_S};
            let connected = session.hardware.as_ref().map(|h| h.port.clone());
            ui.horizontal(|ui| {
                if ui
                    .button("Scan ports")
                    .on_hover_text(
                        "Serial ports the system lists, and emulated rigs' published paths",
                    )
                    .clicked()
                {
                    self.ports = Some(candidate_ports());
                }
                ui.label("or a path:");
                ui.name_inputs("port to probe", |ui| {
                    ui.add(egui::TextEdit::singleline(&mut self.typed_port).desired_width(150.0))
                });
            });
            let mut rows: Vec<String> = self.ports.clone().unwrap_or_default();
            let typed = self.typed_port.trim().to_string();
            if !typed.is_empty() && !rows.contains(&typed) {
                rows.push(typed);
            }
            match &self.ports {
                None => {
                    ui.weak("Scan to list the ports.");
                }
                Some(p) if p.is_empty() => {
                    ui.weak(
                        "No serial ports found (pseudo-terminals are not listed: type the path).",
                    );
                }
                Some(_) => {}
            }
            // Advance finished probes.
            for (_, p) in &mut self.probes {
                if let Probe::Running(job) = p {
                    if let Some(r) = job.poll() {
                        *p = Probe::Done(r);
                    }
                }
            }
            let mut start = None;
            egui::Grid::new("bringup_ports")
                .num_columns(2)
                .show(ui, |ui| {
                    for port in &rows {
                        // The connected port belongs to the loop: a probe would read its bytes.
                        let in_use = connected
                            .as_deref()
                            .is_some_and(|c| c.starts_with(port.as_str()));
                        let state = self.probes.iter().find(|(p, _)| p == port).map(|(_, s)| s);
                        let running = matches!(state, Some(Probe::Running(_)));
                        ui.vertical(|ui| {
                            ui.monospace(port);
                            let r = ui.add_enabled(!running && !in_use, egui::Button::new("Probe"));
                            let r = if in_use {
                                r.on_disabled_hover_text("connected: the loop owns this port")
                            } else {
                                r.on_hover_text(
                                    "Open, send Hello, show the answer, close (never arms)",
                                )
                            };
                            if r.clicked() {
                                start = Some(port.clone());
                            }
                        });
                        match state {
                            None => ui.weak("not probed"),
                            Some(Probe::Running(_)) => ui.label("probing…"),
                            Some(Probe::Done(Ok(rep))) => ui.colored_label(PASS, rep.summary()),
                            Some(Probe::Done(Err(e))) => ui.colored_label(ERROR_COLOR, e),
                        };
                        ui.end_row();
                    }
                });
            if let Some(port) = start {
                let baud = 500_000;
                let job = ProbeJob::start(
                    &port,
                    baud,
                    std::time::Duration::from_secs_f64(PROBE_TIMEOUT_S),
                );
                self.probes.retain(|(p, _)| *p != port);
                self.probes.push((port, Probe::Running(job)));
            }
            if self
                .probes
                .iter()
                .any(|(_, p)| matches!(p, Probe::Running(_)))
            {
                ui.ctx().request_repaint();
            }
            ui.label(
                RichText::new(format!(
                    "Probes at 500000 baud, waiting up to {PROBE_TIMEOUT_S} s (a Mega resets when its port opens). The protocol reports no board name; the watchdog is protocol v2's fixed 100 ms."
                ))
                .small(),
            );
        }
    }

    fn motor_test_ui(&mut self, ui: &mut egui::Ui, session: &mut Session) {
        #[cfg(not(feature = "hardware"))]
        {
            let _ = (&session, &self.sliders);
            ui.label("This build has no serial support (feature `hardware`).");
        }
        #[cfg(feature = "hardware")]
        {
            use crate::hardware::hw_loop::{MOTOR_TEST_AUTO_STOP_S, MOTOR_TEST_INTERLOCK};
            use crate::hardware::supervisor::SupervisorState;
            use crate::hardware::MotorTestCommand as C;
            let snap = session
                .hardware
                .as_ref()
                .map(super::super::hardware_link::HardwareLink::snapshot);
            let Some(snap) = snap else {
                self.interlock = false;
                ui.weak("Connect the rig (or the emulated rig) in the Source tab first.");
                return;
            };
            let status = snap.motor_test.clone();
            let active = status.as_ref().is_some_and(|s| s.active);
            // The loop ends the mode by itself on a fault: the checkbox follows it.
            if self.interlock
                && !active
                && status.as_ref().is_some_and(|s| s.stopped_because.is_some())
            {
                self.interlock = false;
            }
            let armed = matches!(snap.state, Some(SupervisorState::Armed));
            if ui
                .checkbox(&mut self.interlock, MOTOR_TEST_INTERLOCK)
                .on_hover_text("Starts the motor test: the controller's duties are replaced by the sliders'. Unticking leaves it and disarms.")
                .changed()
            {
                let cmd = if self.interlock {
                    C::Enter {
                        interlock: MOTOR_TEST_INTERLOCK.into(),
                    }
                } else {
                    C::Leave
                };
                if let Err(e) = session.motor_test(cmd) {
                    session.error(e);
                }
            }
            ui.label(match (active, armed) {
                (false, _) => RichText::new("motor test off").weak(),
                (true, false) => {
                    RichText::new("motor test on — arm in the Source tab to spin").color(WARN)
                }
                (true, true) => RichText::new("MOTOR TEST: ARMED")
                    .color(Color32::from_rgb(255, 120, 60))
                    .strong(),
            });
            let ceiling = status.as_ref().map_or(74.0, |s| s.ceiling_pct);
            let mut sends = Vec::new();
            for (i, name) in MOTOR_NAMES.iter().enumerate() {
                if !self.dragging[i] {
                    self.sliders[i] = status
                        .as_ref()
                        .map_or(NOMINAL_ZERO_THROTTLE_PCT, |s| s.duties_pct[i]);
                }
                ui.horizontal(|ui| {
                    ui.label(format!("{name:>5}"));
                    let r = ui.name_inputs(format!("motor_test.{name}"), |ui| {
                        ui.add_enabled(
                            active && armed,
                            egui::Slider::new(&mut self.sliders[i], NOMINAL_ZERO_THROTTLE_PCT..=ceiling)
                                .suffix(" %")
                                .max_decimals(1),
                        )
                    });
                    self.dragging[i] = r.dragged();
                    if r.drag_stopped() {
                        sends.push(C::Release { motor: i });
                        self.sliders[i] = NOMINAL_ZERO_THROTTLE_PCT;
                    } else if r.changed() {
                        sends.push(C::Set {
                            motor: i,
                            duty_pct: self.sliders[i],
                        });
                    }
                    if status.as_ref().is_some_and(|s| s.capped[i]) {
                        ui.colored_label(WARN, "capped");
                    }
                    if ui
                        .add_enabled(active && armed, egui::Button::new("mark zero"))
                        .on_hover_text("This duty is where the motor starts to turn: its ESC zero-throttle duty (Calibration)")
                        .clicked()
                    {
                        let d = self.draft.get_or_insert_with(|| session.scenario.file.calibration.clone());
                        d.esc_zero_duty_pct[i] = self.sliders[i];
                        self.message = Some((false, format!("{name} ESC zero throttle marked at {:.1} %", self.sliders[i])));
                    }
                });
            }
            let stop = egui::Button::new(
                RichText::new("STOP MOTORS")
                    .strong()
                    .size(18.0)
                    .color(Color32::WHITE),
            )
            .fill(Color32::from_rgb(200, 30, 30))
            .min_size(egui::vec2(ui.available_width(), 36.0));
            if ui
                .add(stop)
                .on_hover_text("All four to zero throttle (50 %)")
                .clicked()
            {
                sends.push(C::StopAll);
                self.dragging = [false; 4];
            }
            for c in sends {
                if let Err(e) = session.motor_test(c) {
                    session.error(e);
                }
            }
            if let Some(s) = &status {
                let mut line =
                    format!("ceiling {ceiling:.2} % (rig's handshake and the PC's, the lower)");
                if let Some(left) = s.auto_stop_in_s {
                    line.push_str(&format!(" · automatic stop in {left:.1} s"));
                }
                ui.label(RichText::new(line).small());
                if let Some(w) = &s.stopped_because {
                    ui.colored_label(WARN, w);
                }
                if let Some(e) = &s.refused {
                    ui.colored_label(ERROR_COLOR, e.to_string());
                }
            }
            ui.label(RichText::new(format!("Letting go of a slider sends zero throttle; after {MOTOR_TEST_AUTO_STOP_S} s without a change all four stop. Esc or E-STOP ends the test.")).small());
            if active {
                ui.ctx().request_repaint();
            }
        }
    }

    fn signs_ui(&mut self, ui: &mut egui::Ui) {
        ui.label(
            RichText::new("Start a check, then do what it says; it decides on the first change beyond its threshold.")
                .small(),
        );
        egui::Grid::new("bringup_signs")
            .num_columns(3)
            .striped(true)
            .show(ui, |ui| {
                for (i, check) in SIGN_CHECKS.iter().enumerate() {
                    ui.label(check.instruction);
                    let label = if self.checks[i].is_some() {
                        "again"
                    } else {
                        "start"
                    };
                    if ui.button(label).clicked() {
                        self.checks[i] = Some(SignCheckRun::new(*check));
                    }
                    match &self.checks[i] {
                        None => {
                            ui.weak("—");
                        }
                        Some(run) => {
                            let unit = check.quantity.label();
                            match run.verdict {
                                Verdict::Waiting => {
                                    ui.label(format!("{unit} Δ {:+.1} …", run.change))
                                }
                                Verdict::Pass { change } => {
                                    ui.colored_label(PASS, format!("PASS ({change:+.1})"))
                                }
                                Verdict::Fail { change } => ui
                                    .colored_label(ERROR_COLOR, format!("FAIL ({change:+.1})"))
                                    .on_hover_text(check.if_wrong),
                            };
                        }
                    }
                    ui.end_row();
                }
            });
    }

    fn calibration_ui(&mut self, ui: &mut egui::Ui, session: &mut Session) {
        let mut draft = self
            .draft
            .clone()
            .unwrap_or_else(|| session.scenario.file.calibration.clone());
        let capturing = self.capture.is_some();
        let live = session.history.records().last().is_some();
        ui.strong("Gyro bias");
        ui.horizontal(|ui| {
            if ui
                .add_enabled(
                    !capturing && live,
                    egui::Button::new(format!("Capture {GYRO_CAPTURE_S} s at rest")),
                )
                .on_hover_text(
                    "Leave the beam still, motors off: the mean gyro reading is its bias",
                )
                .clicked()
            {
                self.start_capture(CaptureKind::Gyro);
            }
            ui.monospace(fmt3(&draft.gyro_bias_deg_per_s, "°/s"));
        });
        ui.strong("Accelerometer (six positions)");
        ui.label(
            RichText::new("Rest the UM7 on each face in turn (off the beam, cable on), capture each, then solve.")
                .small(),
        );
        ui.horizontal_wrapped(|ui| {
            for p in SixPosition::ALL {
                let done = self.accel_means[p.index()].is_some();
                // Plain words: the bundled fonts have no check-mark glyph.
                let text = if done {
                    format!("{p} (done)")
                } else {
                    p.to_string()
                };
                if ui
                    .add_enabled(!capturing && live, egui::Button::new(text))
                    .clicked()
                {
                    self.start_capture(CaptureKind::Accel(p));
                }
            }
        });
        ui.horizontal(|ui| {
            let all = self.accel_means.iter().all(Option::is_some);
            if ui
                .add_enabled(all, egui::Button::new("Solve offset and scale"))
                .clicked()
            {
                match six_position_solve(&self.accel_means, crate::units::STANDARD_GRAVITY) {
                    Ok((o, s)) => {
                        draft.accel_offset_m_per_s2 = o;
                        draft.accel_scale = s;
                        self.draft = Some(draft.clone());
                        self.message = Some((false, "accelerometer solved".into()));
                    }
                    Err(e) => self.message = Some((true, e.to_string())),
                }
            }
        });
        ui.monospace(format!(
            "offset {}",
            fmt3(&draft.accel_offset_m_per_s2, "m/s²")
        ));
        ui.monospace(format!("scale  {}", fmt3(&draft.accel_scale, "")));
        ui.strong("ESC zero throttle [%]");
        ui.horizontal(|ui| {
            for (i, name) in MOTOR_NAMES.iter().enumerate() {
                ui.label(*name);
                let (lo, hi) = ESC_ZERO_RANGE_PCT;
                let r = ui.name_inputs(format!("calibration.esc_zero_duty_pct[{i}]"), |ui| {
                    ui.add(
                        egui::DragValue::new(&mut draft.esc_zero_duty_pct[i])
                            .range(lo..=hi)
                            .speed(0.05)
                            .max_decimals(2),
                    )
                });
                if r.changed() {
                    self.draft = Some(draft.clone());
                }
            }
        });
        if let Some(cap) = &self.capture {
            ui.colored_label(
                WARN,
                format!(
                    "capturing {} … {} samples",
                    capture_name(cap.kind),
                    cap.samples.len()
                ),
            );
            ui.ctx().request_repaint();
        }
        if let Some((is_err, m)) = &self.message {
            if *is_err {
                ui.colored_label(ERROR_COLOR, m);
            } else {
                ui.label(m);
            }
        }
        let edited = draft != session.scenario.file.calibration;
        ui.horizontal(|ui| {
            if ui
                .add_enabled(edited && !capturing, egui::Button::new("Apply"))
                .on_hover_text(
                    "Use it now: the rig's IMU samples are corrected with it from the next one on",
                )
                .clicked()
            {
                match session.apply_calibration(draft.clone()) {
                    Ok(()) => {
                        self.draft = None;
                        self.message = Some((false, "calibration applied".into()));
                    }
                    Err(e) => self.message = Some((true, e)),
                }
            }
            let saved = session.scenario.file.calibration == session.loaded.file.calibration;
            if ui
                .add_enabled(
                    !edited && !saved && !capturing,
                    egui::Button::new("Save to scenario file"),
                )
                .on_hover_text(
                    "Writes the [calibration] section of the scenario file; every other line stays",
                )
                .clicked()
            {
                if let Err(e) = session.save_calibration() {
                    self.message = Some((true, format!("{e:#}")));
                }
            }
            if ui
                .add_enabled(edited, egui::Button::new("Revert"))
                .clicked()
            {
                self.draft = None;
            }
        });
        ui.label(
            RichText::new(
                "Applied on the rig only: gyro − bias and (accel − offset)·scale before the estimator; the ESC zero-throttle duties are recorded for the model, not applied to the duties.",
            )
            .small(),
        );
    }

    fn start_capture(&mut self, kind: CaptureKind) {
        self.capture = Some(Capture {
            kind,
            from_s: None,
            samples: Vec::new(),
        });
        self.message = None;
    }
}

fn capture_name(k: CaptureKind) -> String {
    match k {
        CaptureKind::Gyro => "gyro bias".into(),
        CaptureKind::Accel(p) => format!("accelerometer {p}"),
    }
}

fn fmt3(v: &[f64; 3], unit: &str) -> String {
    format!("({:.3}, {:.3}, {:.3}) {unit}", v[0], v[1], v[2])
        .trim_end()
        .to_string()
}
