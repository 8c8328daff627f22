//! Source panel: where the loop's data come from — the simulation, or the real rig over a
//! serial port (or the emulated rig behind a pseudo-terminal) — with the link statistics
//! (round-trip latency included), the port's loss and reconnection, arming (with a stated risk
//! to acknowledge), disarm and the emergency stop. The emulated rig can be unplugged and
//! plugged back in, to see the fault and the reconnection without a rig.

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
            if ui
                .add_enabled(baud.is_some(), egui::Button::new("Connect"))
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
                if let Some((v, ceil, hz)) = snap.hello_ack {
                    ui.label("rig");
                    ui.label(format!(
                        "protocol v{v}, ceiling {:.2} %, {hz} Hz",
                        ceil as f64 / 100.0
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
                    let res = session.hardware.as_mut().map(|hw| hw.plug_emulator());
                    match res {
                        Some(Err(e)) => session.error(format!("plugging the emulated rig in failed: {e:#}")),
                        _ => session.info("emulated rig plugged in"),
                    }
                }
            });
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

/// "last · mean · p99 · max" of the round trips [ms], or a dash before the first one.
#[cfg(feature = "hardware")]
fn rtt_text(r: &crate::link::RttSummary) -> String {
    if r.window == 0 {
        return "—".into();
    }
    let ms = |us: u32| us as f64 / 1000.0;
    format!(
        "last {:.2} · mean {:.2} · p99 {:.2} · max {:.2}",
        ms(r.last_us),
        ms(r.mean_us),
        ms(r.p99_us),
        ms(r.max_us)
    )
}
