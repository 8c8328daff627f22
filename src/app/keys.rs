//! Keyboard shortcuts and the Help overlay that lists them. The emergency stop (Esc) is read
//! from the frame's raw input before any widget runs, so it works whatever has focus.
//!
//! Must not: act on a key while a text field takes it (except Esc).

use super::DtrasApp;
use egui::Key;

/// The keyboard shortcuts, as the Help overlay lists them (key, what it does).
pub const SHORTCUTS: &[(&str, &str)] = &[
    (
        "Esc",
        "Emergency stop: duties zero, motors disarmed (Arm to continue). Works whatever has \
         keyboard focus, a text field included.",
    ),
    (
        "any key",
        "On the rig while it is armed: emergency stop (SPEC §10).",
    ),
    (
        "Space",
        "Pause / resume the simulation (not while typing in a field).",
    ),
    (
        "R",
        "Restart the run from t = 0 with the current settings (not while typing).",
    ),
    ("F1 or ?", "Show / hide this help (? not while typing)."),
    (
        "Ctrl+S",
        "Save the scenario (live settings included) to its file; asks for a path when it has none.",
    ),
    ("Enter", "Apply the value typed in a field."),
];

/// Whether `events` (a frame's raw input) hold a press of the emergency-stop key, Esc, with
/// any modifiers (a stop must not depend on Shift or Ctrl being up).
pub fn estop_key_pressed(events: &[egui::Event]) -> bool {
    events.iter().any(|e| {
        matches!(
            e,
            egui::Event::Key {
                key: Key::Escape,
                pressed: true,
                ..
            }
        )
    })
}

impl DtrasApp {
    /// Act on this frame's keys (Esc first, from the raw input).
    pub(super) fn keys(&mut self, ctx: &egui::Context) {
        // Esc stops the motors whatever has focus: read from the raw input of the frame, which
        // no widget, popup or modal can consume (they take keys out of `InputState::events`).
        if ctx.input(|i| estop_key_pressed(&i.raw.events)) {
            self.emergency_stop();
        }
        // On the real rig, any key while armed stops it (SPEC §10: an E-stop that always works).
        #[cfg(feature = "hardware")]
        if self
            .session
            .hardware
            .as_ref()
            .is_some_and(super::hardware_link::HardwareLink::armed)
            && ctx.input(|i| {
                i.events
                    .iter()
                    .any(|e| matches!(e, egui::Event::Key { pressed: true, .. }))
            })
        {
            self.emergency_stop();
            return;
        }
        // F1 types nothing, so it opens the help even from a text field.
        if ctx.input_mut(|i| i.consume_key(egui::Modifiers::NONE, Key::F1)) {
            self.show_help = !self.show_help;
        }
        if ctx.input_mut(|i| i.consume_key(egui::Modifiers::COMMAND, Key::S)) {
            self.save_scenario_here();
        }
        if ctx.egui_wants_keyboard_input() {
            return;
        }
        if ctx.input_mut(|i| i.consume_key(egui::Modifiers::NONE, Key::Questionmark)) {
            self.show_help = !self.show_help;
        }
        if ctx.input_mut(|i| i.consume_key(egui::Modifiers::NONE, Key::Space)) {
            self.set_paused(!self.paused);
        }
        if ctx.input_mut(|i| i.consume_key(egui::Modifiers::NONE, Key::R)) {
            self.session.restart();
        }
    }

    /// The Help overlay: every keyboard shortcut ([`SHORTCUTS`]) and the mouse in the views.
    /// A plain window, not a modal: the E-STOP button stays clickable behind it, and Esc
    /// stays the emergency stop (it does not close the overlay).
    pub(super) fn help_ui(&mut self, ctx: &egui::Context) {
        if !self.show_help {
            return;
        }
        let mut open = true;
        egui::Window::new("Keyboard shortcuts")
            .collapsible(false)
            .resizable(false)
            .default_width(560.0)
            .anchor(egui::Align2::CENTER_CENTER, egui::Vec2::ZERO)
            .open(&mut open)
            .show(ctx, |ui| {
                egui::Grid::new("help_shortcuts")
                    .num_columns(2)
                    .spacing([16.0, 6.0])
                    .striped(true)
                    .show(ui, |ui| {
                        for (key, what) in SHORTCUTS {
                            ui.strong(*key);
                            ui.add(egui::Label::new(*what).wrap());
                            ui.end_row();
                        }
                    });
                ui.separator();
                ui.strong("Mouse");
                ui.label(
                    "Plots: drag to pan, scroll to zoom (leaves Live), click a legend entry \
                     (above each plot) to hide its line, hover for a readout; click a plot to \
                     put cursor A there, Shift+click for cursor B (Δt and each line's Δy \
                     appear). 3D rig and fuzzy surface: drag to \
                     orbit, right-drag to pan, scroll to zoom, double-click to reset.",
                );
                ui.separator();
                ui.horizontal(|ui| {
                    ui.weak("F1, ? or Help closes this.");
                    if ui.button("Close").clicked() {
                        self.show_help = false;
                    }
                });
            });
        if !open {
            self.show_help = false;
        }
    }
}
