//! Source panel: where the loop's data come from — the simulation, or the real rig over a
//! serial port (or the emulated rig behind a pseudo-terminal) — with the link statistics
//! (round-trip latency included), the port's loss and reconnection, arming (with a stated risk
//! to acknowledge), disarm and the emergency stop. The emulated rig can be unplugged and
//! plugged back in, to see the fault and the reconnection without a rig. The IMU comes from
//! the rig link or from a UM7 on its own port (real or emulated), whose broadcast rate and
//! gyro zeroing are set here, with the UM7's answer shown.

use crate::app::panel::Panel;
use crate::app::session::Session;

/// The data source.
#[derive(Debug)]
pub struct SourcePanel {
    /// Selected port.
    pub port: String,
    /// Baud rate text.
    pub baud: String,
    /// The user ticked the risk statement.
    pub risk_acknowledged: bool,
    /// Apply gain changes while armed.
    pub live_apply: bool,
    /// Show the hardware controls (else the simulation).
    pub hardware_selected: bool,
    /// Inline error of the baud field.
    pub baud_error: Option<String>,
    /// The UM7 fields as typed (port, baud, rate), loaded once from the session.
    #[cfg(feature = "hardware")]
    um7_fields: Option<Um7Fields>,
    /// Why the UM7 fields as typed cannot be used (the session keeps its last good ones).
    pub um7_field_error: Option<String>,
    /// Why the last UM7 command was refused here (nothing was sent).
    pub um7_command_error: Option<String>,
}

/// The UM7 settings as typed in the Source panel.
#[cfg(feature = "hardware")]
#[derive(Debug, Clone)]
struct Um7Fields {
    use_um7: bool,
    port: String,
    baud: String,
    rate_hz: String,
}

impl Default for SourcePanel {
    fn default() -> Self {
        Self {
            port: String::new(),
            baud: "500000".into(),
            risk_acknowledged: false,
            live_apply: false,
            hardware_selected: false,
            baud_error: None,
            #[cfg(feature = "hardware")]
            um7_fields: None,
            um7_field_error: None,
            um7_command_error: None,
        }
    }
}

impl Panel for SourcePanel {
    fn name(&self) -> &'static str {
        "Source"
    }

    fn ui(&mut self, ui: &mut egui::Ui, session: &mut Session) {
        ui.horizontal(|ui| {
            if ui
                .selectable_label(!self.hardware_selected, "Simulation")
                .clicked()
            {
                self.hardware_selected = false;
            }
            #[cfg(feature = "hardware")]
            if ui
                .selectable_label(self.hardware_selected, "Hardware")
                .clicked()
            {
                self.hardware_selected = true;
            }
            #[cfg(not(feature = "hardware"))]
            ui.add_enabled(false, egui::Button::selectable(false, "Hardware"))
                .on_disabled_hover_text("This build has no serial support (feature `hardware`).");
        });
        ui.separator();
        #[cfg(feature = "hardware")]
        if self.hardware_selected {
            self.hardware_ui(ui, session);
            ui.separator();
        }
        let f = &session.scenario.file;
        egui::Grid::new("source_grid")
            .num_columns(2)
            .striped(true)
            .show(ui, |ui| {
                ui.label("scenario");
                ui.label(&f.name);
                ui.end_row();
                ui.label("file");
                ui.label(
                    session
                        .scenario
                        .path
                        .as_ref()
                        .map_or("(built in)".to_string(), |p| p.display().to_string()),
                );
                ui.end_row();
                ui.label("rates [Hz]");
                ui.label(format!(
                    "plant {} · IMU {} · control {}",
                    f.rates.plant_hz, f.rates.imu_hz, f.rates.control_hz
                ));
                ui.end_row();
                ui.label("seed");
                ui.label(f.seed.to_string());
                ui.end_row();
                ui.label("controller");
                ui.label(f.controller.kind.as_str());
                ui.end_row();
                ui.label("estimator");
                ui.label(f.estimator.kind.as_str());
                ui.end_row();
                ui.label("parameters");
                ui.label(if session.params_edited {
                    format!("{} (edited)", session.scenario.params.name)
                } else {
                    session.scenario.params.name.clone()
                });
                ui.end_row();
            });
        if !f.description.is_empty() {
            ui.separator();
            ui.label(egui::RichText::new(&f.description).italics());
        }
    }
}

#[cfg(feature = "hardware")]
impl SourcePanel {
    fn hardware_ui(&mut self, ui: &mut egui::Ui, session: &mut Session) {
        use crate::app::hardware_link::{available_ports, EMULATED_PORT};
        use crate::hardware::supervisor::{FaultReason, SupervisorState, ARM_RISK_STATEMENT};
        use crate::hardware::{HwCommand, HwLoopConfig};
        use egui::{Color32, RichText};
        if session.hardware.is_none() {
            if self.port.is_empty() {
                self.port = EMULATED_PORT.to_string();
            }
            egui::ComboBox::from_label("port")
                .selected_text(self.port.clone())
                .show_ui(ui, |ui| {
                    for p in available_ports() {
                        ui.selectable_value(&mut self.port, p.clone(), p);
                    }
                });
            ui.horizontal(|ui| {
                ui.label("baud");
                ui.add(egui::TextEdit::singleline(&mut self.baud).desired_width(80.0));
            });
            let baud = self
                .baud
                .trim()
                .parse::<u32>()
                .ok()
                .filter(|b| (300..=4_000_000).contains(b));
            self.baud_error = baud
                .is_none()
                .then(|| format!("`{}` is not a baud rate (300–4000000)", self.baud.trim()));
            if let Some(e) = &self.baud_error {
                ui.colored_label(Color32::LIGHT_RED, e);
            }
            let imu_ok = self.imu_source_ui(ui, session);
            if ui
                .add_enabled(baud.is_some() && imu_ok, egui::Button::new("Connect"))
                .clicked()
            {
                if let Some(b) = baud {
                    if let Err(e) = session.connect_hardware(&self.port, b) {
                        session.error(format!("connect failed: {e}"));
                    }
                }
            }
            ui.label(RichText::new("The controller and estimator of the current scenario run on the rig. It starts disarmed.").small());
            return;
        }
        let Some(hw) = &session.hardware else { return };
        let snap = hw.snapshot();
        let emulated = hw.is_emulated();
        let plugged = hw.emulator_plugged();
        let armed = matches!(snap.state, Some(SupervisorState::Armed));
        egui::Grid::new("link_stats")
            .num_columns(2)
            .striped(true)
            .show(ui, |ui| {
                ui.label("port");
                ui.label(&hw.port);
                ui.end_row();
                ui.label("state");
                let (text, color) = match &snap.state {
                    None | Some(SupervisorState::Disconnected) => {
                        ("waiting for telemetry".to_string(), Color32::YELLOW)
                    }
                    Some(SupervisorState::Disarmed) => ("disarmed".into(), Color32::LIGHT_GREEN),
                    Some(SupervisorState::Armed) => {
                        ("ARMED".into(), Color32::from_rgb(255, 120, 60))
                    }
                    // The port row and the port error row say which port and why: the
                    // state stays short (the panel grows to its widest line).
                    Some(SupervisorState::Fault(FaultReason::Disconnected(_))) => {
                        ("FAULT: port lost".into(), Color32::LIGHT_RED)
                    }
                    Some(SupervisorState::Fault(r)) => (format!("FAULT: {r}"), Color32::LIGHT_RED),
                };
                ui.colored_label(color, text);
                ui.end_row();
                if snap.port_lost {
                    ui.label("reconnecting");
                    let every = HwLoopConfig::default().reconnect_interval_s;
                    let r = ui.colored_label(Color32::YELLOW, format!("retrying every {every} s"));
                    if let Some(e) = &snap.reopen_error {
                        r.on_hover_text(format!("last try: {e}"));
                    }
                    ui.end_row();
                }
                if snap.reconnects > 0 {
                    ui.label("reconnections");
                    let r = ui.label(snap.reconnects.to_string());
                    if let Some(e) = &snap.last_disconnect {
                        r.on_hover_text(format!("last lost: {e}"));
                    }
                    ui.end_row();
                }
                ui.label("telemetry [Hz]");
                ui.label(format!("{:.0}", snap.rx_rate_hz));
                ui.end_row();
                ui.label("frames ok");
                ui.label(snap.stats.frames_ok.to_string());
                ui.end_row();
                ui.label("CRC errors · malformed · drops");
                ui.label(format!(
                    "{} · {} · {}",
                    snap.stats.crc_errors, snap.stats.malformed, snap.stats.dropped
                ));
                ui.end_row();
                ui.label("round trip [ms]")
                    .on_hover_text("PC sends a frame → the rig's next telemetry echoes it, over the last 512 round trips; includes up to one telemetry period of waiting for the rig's next slot.");
                ui.label(rtt_text(&snap.stats.rtt));
                ui.end_row();
                um7_rows(ui, hw.um7_port.as_deref(), snap.um7.as_ref());
                if let Some((v, ceil, hz)) = snap.hello_ack {
                    ui.label("rig");
                    ui.label(format!(
                        "protocol v{v}, ceiling {:.2} %, {hz} Hz",
                        f64::from(ceil) / 100.0
                    ));
                    ui.end_row();
                }
                if let Some(e) = &snap.port_error {
                    ui.label("port error");
                    ui.colored_label(Color32::LIGHT_RED, e);
                    ui.end_row();
                }
            });
        if emulated {
            // Pulling the cable of the emulated rig tries the loop's safety and reconnection
            // path without a rig.
            ui.horizontal(|ui| {
                if plugged {
                    if ui
                        .button("Unplug emulated rig")
                        .on_hover_text("Close the emulator's end of the port, as pulling the cable does.")
                        .clicked()
                    {
                        if let Some(hw) = session.hardware.as_mut() {
                            hw.unplug_emulator();
                        }
                        session.info("emulated rig unplugged");
                    }
                } else if ui
                    .button("Plug emulated rig in")
                    .on_hover_text("A freshly powered-up rig at the same path; the link reopens it and comes back disarmed.")
                    .clicked()
                {
                    let res = session.hardware.as_mut().map(super::super::hardware_link::HardwareLink::plug_emulator);
                    match res {
                        Some(Err(e)) => session.error(format!("plugging the emulated rig in failed: {e:#}")),
                        _ => session.info("emulated rig plugged in"),
                    }
                }
            });
        }
        if let Some(u) = &snap.um7 {
            self.um7_controls_ui(ui, session, u);
        }
        let Some(hw) = &session.hardware else { return };
        let estop = egui::Button::new(
            RichText::new("EMERGENCY STOP")
                .strong()
                .size(20.0)
                .color(Color32::WHITE),
        )
        .fill(Color32::from_rgb(200, 30, 30))
        .min_size(egui::vec2(ui.available_width(), 44.0));
        if ui.add(estop).clicked() {
            hw.emergency_stop();
            session.error("EMERGENCY STOP sent to the rig: duties zero, disarmed");
            return;
        }
        if armed {
            if ui.button("Disarm").clicked() {
                hw.send(HwCommand::Disarm);
            }
        } else {
            ui.checkbox(&mut self.risk_acknowledged, ARM_RISK_STATEMENT);
            let can_arm =
                self.risk_acknowledged && matches!(snap.state, Some(SupervisorState::Disarmed));
            if ui
                .add_enabled(can_arm, egui::Button::new("Arm"))
                .on_disabled_hover_text(
                    "Acknowledge the risk; the rig must be connected, idle and without a fault.",
                )
                .clicked()
            {
                hw.send(HwCommand::Arm(ARM_RISK_STATEMENT.to_string()));
                self.risk_acknowledged = false;
            }
            // A lost port clears itself when reopened (the loop ignores a clear meanwhile).
            if matches!(snap.state, Some(SupervisorState::Fault(_)))
                && !snap.port_lost
                && ui.button("Clear fault").clicked()
            {
                hw.send(HwCommand::ClearFault);
            }
        }
        if ui
            .checkbox(&mut self.live_apply, "apply gain changes while armed")
            .changed()
        {
            hw.send(HwCommand::SetLiveApply(self.live_apply));
        }
        if ui.button("Disconnect").clicked() {
            session.disconnect_hardware();
        }
    }
}

#[cfg(feature = "hardware")]
impl SourcePanel {
    /// "IMU: rig link | UM7 on port [path] [baud]" before connecting; false while the UM7
    /// fields are not usable (the error is shown).
    fn imu_source_ui(&mut self, ui: &mut egui::Ui, session: &mut Session) -> bool {
        use crate::app::hardware_link::{available_ports, EMULATED_PORT, EMULATED_UM7_PORT};
        use egui::Color32;
        let f = self.um7_fields.get_or_insert_with(|| {
            let s = &session.imu_source;
            Um7Fields {
                use_um7: s.use_um7,
                port: s.um7_port.clone(),
                baud: s.um7_baud_bd.to_string(),
                rate_hz: s.um7_rate_hz.to_string(),
            }
        });
        let mut changed = false;
        ui.horizontal(|ui| {
            ui.label("IMU");
            changed |= ui.radio_value(&mut f.use_um7, false, "rig link").changed();
            changed |= ui
                .radio_value(&mut f.use_um7, true, "UM7 on port")
                .changed();
        });
        if f.use_um7 {
            ui.horizontal(|ui| {
                changed |= ui
                    .add(
                        egui::TextEdit::singleline(&mut f.port)
                            .desired_width(170.0)
                            .hint_text("/dev/ttyUSB1"),
                    )
                    .on_hover_text("The UM7's serial port (its RS-232 through a USB adapter).")
                    .changed();
                egui::ComboBox::from_label("UM7 port")
                    .selected_text("pick")
                    .show_ui(ui, |ui| {
                        for p in std::iter::once(EMULATED_UM7_PORT.to_string())
                            .chain(available_ports().into_iter().filter(|p| p != EMULATED_PORT))
                        {
                            if ui.selectable_label(f.port == p, &p).clicked() {
                                f.port = p;
                                changed = true;
                            }
                        }
                    });
                ui.label("baud");
                changed |= ui
                    .add(egui::TextEdit::singleline(&mut f.baud).desired_width(70.0))
                    .changed();
            });
        }
        if changed {
            let mut next = session.imu_source.clone();
            next.use_um7 = f.use_um7;
            next.um7_port = f.port.trim().to_string();
            let res = match f.baud.trim().parse::<u32>() {
                Ok(b) => {
                    next.um7_baud_bd = b;
                    session.set_imu_source(next)
                }
                // The rig link needs no UM7 baud: the last good one is kept.
                Err(_) if !f.use_um7 => session.set_imu_source(next),
                Err(_) => Err(format!("UM7 baud `{}` is not a baud rate", f.baud.trim())),
            };
            self.um7_field_error = res.err();
        }
        match &self.um7_field_error {
            Some(e) if f.use_um7 => {
                ui.colored_label(Color32::LIGHT_RED, e);
                false
            }
            _ => true,
        }
    }

    /// The UM7's rate field, "Set rate", "Zero gyros" and the UM7's answer.
    fn um7_controls_ui(
        &mut self,
        ui: &mut egui::Ui,
        session: &mut Session,
        u: &crate::hardware::Um7Status,
    ) {
        use egui::Color32;
        let f = self.um7_fields.get_or_insert_with(|| Um7Fields {
            use_um7: true,
            port: session.imu_source.um7_port.clone(),
            baud: session.imu_source.um7_baud_bd.to_string(),
            rate_hz: session.imu_source.um7_rate_hz.to_string(),
        });
        let mut sent = None;
        ui.horizontal(|ui| {
            ui.label("UM7 rate [Hz]");
            ui.add(egui::TextEdit::singleline(&mut f.rate_hz).desired_width(50.0));
            if ui
                .button("Set rate")
                .on_hover_text("Broadcast the processed gyro, accel and mag as one packet at this rate (1–255 Hz, within what the baud carries).")
                .clicked()
            {
                sent = Some(match f.rate_hz.trim().parse::<f64>() {
                    Ok(r) => session.um7_set_rate(r),
                    Err(_) => Err(format!("UM7 rate `{}` is not a number", f.rate_hz.trim())),
                });
            }
            if ui
                .add_enabled(u.pending.is_none(), egui::Button::new("Zero gyros"))
                .on_hover_text("The UM7 averages its gyros and trims the bias away: keep the rig still (disarmed).")
                .clicked()
            {
                sent = Some(session.um7_zero_gyros());
            }
        });
        if let Some(r) = sent {
            self.um7_command_error = r.err();
        }
        let (text, color) = if let Some(e) = &self.um7_command_error {
            (e.clone(), Color32::LIGHT_RED)
        } else if let Some(c) = u.pending {
            (format!("UM7 {c}: waiting for the UM7…"), Color32::YELLOW)
        } else {
            match &u.last_command {
                Some(r) => match &r.result {
                    Ok(took_s) => (
                        format!("UM7 {}: done in {took_s:.2} s", r.command),
                        Color32::LIGHT_GREEN,
                    ),
                    Err(e) => (e.to_string(), Color32::LIGHT_RED),
                },
                None => return,
            }
        };
        ui.colored_label(color, text);
    }
}

/// The IMU rows of the link grid: where the IMU comes from and, for a UM7 on its own port,
/// its packets, sample rate and staleness.
#[cfg(feature = "hardware")]
fn um7_rows(ui: &mut egui::Ui, port: Option<&str>, u: Option<&crate::hardware::Um7Status>) {
    use egui::Color32;
    ui.label("IMU");
    let (Some(port), Some(u)) = (port, u) else {
        ui.label("rig link (telemetry)");
        ui.end_row();
        return;
    };
    ui.label(format!("UM7 on {port}"));
    ui.end_row();
    ui.label("UM7 samples [Hz]");
    ui.label(format!("{:.0}", u.sample_rate_hz));
    ui.end_row();
    ui.label("UM7 packets ok · bad · NaN");
    ui.label(format!(
        "{} · {} · {}",
        u.packets_ok, u.bad_packets, u.non_finite_refused
    ));
    ui.end_row();
    ui.label("UM7 last sample");
    if u.port_lost {
        let e = u.port_error.as_deref().unwrap_or("lost");
        ui.colored_label(Color32::LIGHT_RED, format!("UM7 port lost: {e}"));
    } else if u.stale {
        let age = u
            .last_sample_age_s
            .map_or("never".to_string(), |a| format!("{a:.1} s ago"));
        ui.colored_label(Color32::LIGHT_RED, format!("UM7 SILENT ({age})"))
            .on_hover_text("The estimator predicts without IMU updates until the UM7 sends again.");
    } else {
        let ms = u.last_sample_age_s.unwrap_or(0.0) * 1000.0;
        ui.label(format!("{ms:.0} ms ago"));
    }
    ui.end_row();
}

/// "last · mean · p99 · max" of the round trips [ms], or a dash before the first one.
#[cfg(feature = "hardware")]
fn rtt_text(r: &crate::link::RttSummary) -> String {
    if r.window == 0 {
        return "—".into();
    }
    let ms = |us: u32| f64::from(us) / 1000.0;
    format!(
        "last {:.2} · mean {:.2} · p99 {:.2} · max {:.2}",
        ms(r.last_us),
        ms(r.mean_us),
        ms(r.p99_us),
        ms(r.max_us)
    )
}
