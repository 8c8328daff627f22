//! The status bar: what the active source (the simulation, or the rig's loop while it is
//! connected) is doing — its time, run or link state and arm state, coloured by level.
//!
//! Must not: read a running loop's internals (only its published snapshot and records).

use super::{fields, DtrasApp};
use egui::Color32;

/// How a status-bar item is coloured.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StatusLevel {
    /// Plain text.
    Normal,
    /// Green: all is as it should be (the simulation armed).
    Good,
    /// Yellow/orange: worth a look (the rig armed, waiting for telemetry, past the end).
    Warn,
    /// Red: stopped or failed (disarmed simulation, a fault).
    Danger,
}

impl StatusLevel {
    /// The colour in the dark or the light theme (None: the theme's text colour). The light
    /// theme gets darker shades: light green or yellow on white cannot be read.
    pub fn color(self, dark: bool) -> Option<Color32> {
        match (self, dark) {
            (Self::Normal, _) => None,
            (Self::Good, true) => Some(Color32::LIGHT_GREEN),
            (Self::Good, false) => Some(Color32::from_rgb(0x1a, 0x7f, 0x37)),
            (Self::Warn, true) => Some(Color32::from_rgb(0xff, 0xb0, 0x3c)),
            (Self::Warn, false) => Some(Color32::from_rgb(0xa0, 0x5a, 0x00)),
            (Self::Danger, true) => Some(Color32::from_rgb(0xff, 0x5c, 0x5c)),
            (Self::Danger, false) => Some(Color32::from_rgb(0xb0, 0x1c, 0x1c)),
        }
    }
}

/// What the status bar says about the source that feeds the plots and the 3D view.
#[derive(Debug, Clone, PartialEq)]
pub struct SourceStatus {
    /// Time of the source [s]: simulated time, or the rig loop's time of its newest record.
    pub t_s: f64,
    /// Run or link state: "running 1.00×", "paused", "rig link 500 Hz", "rig port lost: …".
    pub run: String,
    /// Colour of `run`.
    pub run_level: StatusLevel,
    /// Arm state: "armed" / "DISARMED" (simulation), "rig disarmed", "rig ARMED",
    /// "rig FAULT: emergency stop", …
    pub arm: String,
    /// Colour of `arm`.
    pub arm_level: StatusLevel,
}

/// The status of the rig loop from its snapshot, the newest record at `t_s`.
#[cfg(feature = "hardware")]
pub fn rig_status(snap: &super::hardware_link::LinkSnapshot, t_s: f64) -> SourceStatus {
    use crate::hardware::supervisor::{FaultReason, SupervisorState};
    let (run, run_level) = if snap.port_lost {
        (
            "rig port lost: reconnecting".to_string(),
            StatusLevel::Danger,
        )
    } else if !snap.running {
        ("rig loop stopped".to_string(), StatusLevel::Danger)
    } else {
        (
            format!("rig link {:.0} Hz", snap.rx_rate_hz),
            StatusLevel::Normal,
        )
    };
    let (arm, arm_level) = match &snap.state {
        None | Some(SupervisorState::Disconnected) => {
            ("rig waiting for telemetry".to_string(), StatusLevel::Warn)
        }
        Some(SupervisorState::Disarmed) => ("rig disarmed".to_string(), StatusLevel::Normal),
        Some(SupervisorState::Armed) => ("rig ARMED".to_string(), StatusLevel::Warn),
        Some(SupervisorState::Fault(FaultReason::Disconnected(_))) => {
            ("rig FAULT: port lost".to_string(), StatusLevel::Danger)
        }
        Some(SupervisorState::Fault(r)) => (format!("rig FAULT: {r}"), StatusLevel::Danger),
    };
    SourceStatus {
        t_s,
        run,
        run_level,
        arm,
        arm_level,
    }
}

impl DtrasApp {
    /// What the status bar says about the active source: the rig's loop while it is
    /// connected (its time, link and supervisor state), else the simulation's.
    pub fn source_status(&self) -> SourceStatus {
        #[cfg(feature = "hardware")]
        if let Some(hw) = &self.session.hardware {
            let t_s = self.session.history.records().last().map_or(0.0, |r| r.t_s);
            return rig_status(&hw.snapshot(), t_s);
        }
        let sh = self.session.handle.shared();
        let (arm, arm_level) = if sh.armed() {
            ("armed".to_string(), StatusLevel::Good)
        } else {
            ("DISARMED".to_string(), StatusLevel::Danger)
        };
        SourceStatus {
            t_s: sh.sim_time_s(),
            run: if self.paused {
                "paused".to_string()
            } else {
                format!("running {:.2}×", sh.speed())
            },
            run_level: StatusLevel::Normal,
            arm,
            arm_level,
        }
    }

    /// Draw the status bar.
    pub(super) fn status_ui(&mut self, ui: &mut egui::Ui) {
        let src = self.source_status();
        let rig = self.rig_connected();
        let sh = self.session.handle.shared();
        let dark = ui.visuals().dark_mode;
        let show = |ui: &mut egui::Ui, text: &str, level: StatusLevel| match level.color(dark) {
            Some(c) => ui.colored_label(c, text),
            None => ui.label(text),
        };
        ui.horizontal(|ui| {
            ui.monospace(format!("t = {:.2} s", src.t_s));
            // A live run does not stop at the scenario's duration: say so once past it.
            let duration_s = self.session.scenario.file.duration_s;
            if !rig && sh.sim_time_s() > duration_s + 1e-9 {
                show(
                    ui,
                    &format!("past the scenario's end ({duration_s} s): running on"),
                    StatusLevel::Warn,
                )
                .on_hover_text(
                    "The live loop keeps running after duration_s (Pause stops it); \
                     the GUI keeps the latest 25 s (at 200 Hz) at full rate and the whole run decimated",
                );
            }
            ui.separator();
            show(ui, &src.run, src.run_level);
            ui.separator();
            show(ui, &src.arm, src.arm_level);
            ui.separator();
            ui.label(format!("records {}", self.session.history.records().len()))
                .on_hover_text(
                    "Full-rate records the GUI holds of this run (bounded; the export and a \
                     recording have every record)",
                );
            // The simulation's channel counters mean nothing while the rig feeds the plots.
            if !rig {
                let skipped = sh.skipped();
                let level = if skipped > 0 {
                    StatusLevel::Warn
                } else {
                    StatusLevel::Normal
                };
                show(ui, &format!("skipped {skipped}"), level).on_hover_text(
                    "Records the GUI fell behind on (the recorded run still has them)",
                );
                if sh.lag_events() > 0 {
                    show(ui, &format!("lagged {}", sh.lag_events()), StatusLevel::Warn)
                        .on_hover_text("Times the loop could not keep real time");
                }
            }
            ui.separator();
            if let Some(s) = &self.session.status {
                if s.is_error {
                    ui.colored_label(fields::ERROR_COLOR, &s.text);
                } else {
                    ui.label(&s.text);
                }
            }
        });
    }
}
