//! Fuzzy panel: the 9×9 rule table of the chosen axis as an editor (thesis Tables 4.3/4.4;
//! an edit goes to the running fuzzy controller at once) and both motors' control surfaces over
//! (e, ė), rebuilt on every edit, with the live operating point (thesis Fig. 4.11/4.12).

use crate::app::panel::Panel;
use crate::app::session::Session;
use crate::control::fuzzy::{RuleTable, OUTPUT_SETS};
use crate::render::{surface_view_ui, FuzzySurface, OperatingPoint, SurfaceViewState};

const INPUT_SETS: [&str; 9] = ["VNL", "NL", "NM", "NS", "ZE", "PS", "PM", "PL", "VPL"];
/// Grid of the displayed surface (41 × 41 points over [−90, 90]²).
const GRID: usize = 41;

/// The fuzzy rule editor and surface view.
#[derive(Default)]
pub struct FuzzyRulesPanel {
    yaw: bool,
    view: SurfaceViewState,
    surface: Option<(bool, RuleTable, FuzzySurface)>,
}

impl FuzzyRulesPanel {
    /// The surface of the shown table, recomputed only when the axis or the table changed.
    fn surface(&mut self, table: &RuleTable) -> FuzzySurface {
        let yaw = self.yaw;

        match &self.surface {
            Some((y, t, s)) if *y == yaw && t == table => s.clone(),
            _ => {
                let (title, pos, neg) = if yaw {
                    ("Yaw FLC", "right motor", "left motor")
                } else {
                    ("Pitch FLC", "down motor", "up motor")
                };
                let s = FuzzySurface::from_rule_table(title, pos, neg, table, GRID);
                self.surface = Some((yaw, *table, s.clone()));
                s
            }
        }
    }
}

impl Panel for FuzzyRulesPanel {
    fn name(&self) -> &'static str {
        "Fuzzy"
    }

    fn ui(&mut self, ui: &mut egui::Ui, session: &mut Session) {
        ui.horizontal(|ui| {
            ui.selectable_value(&mut self.yaw, false, "pitch (Table 4.3)");
            ui.selectable_value(&mut self.yaw, true, "yaw (Table 4.4)");
        });
        let mut c = session.scenario.file.controller.clone();
        let table = if self.yaw {
            &mut c.fuzzy.yaw_rules
        } else {
            &mut c.fuzzy.pitch_rules
        };
        let mut changed = false;
        ui.label("rows: e = r − y, columns: ė; cells: output set of the down/right motor's FLC");
        egui::Grid::new(("fuzzy_rules", self.yaw))
            .spacing([2.0, 2.0])
            .show(ui, |ui| {
                ui.label("e \\ ė");
                for name in INPUT_SETS {
                    ui.label(egui::RichText::new(name).small());
                }
                ui.end_row();
                for (i, row_name) in INPUT_SETS.iter().enumerate() {
                    ui.label(egui::RichText::new(*row_name).small());
                    for j in 0..9 {
                        let cur = table.rules[i][j] as usize;
                        let label = OUTPUT_SETS.get(cur).copied().unwrap_or("?");
                        egui::ComboBox::from_id_salt(("rule", self.yaw, i, j))
                            .width(34.0)
                            .selected_text(label)
                            .show_ui(ui, |ui| {
                                for (k, set) in OUTPUT_SETS.iter().enumerate() {
                                    if ui.selectable_label(k == cur, *set).clicked() && k != cur {
                                        table.rules[i][j] = k as u8;
                                        changed = true;
                                    }
                                }
                            });
                    }
                    ui.end_row();
                }
            });
        let table = *table;
        if changed {
            match session.apply_controller(c) {
                Ok(()) => session.info("rule table applied to the running controller"),
                Err(e) => session.error(format!("rule table refused: {e}")),
            }
        }
        ui.separator();
        let op = session.history.records().last().map(|r| {
            let (e, ed) = if self.yaw {
                (
                    r.reference.psi_rad - r.estimate.state.psi_rad,
                    r.estimate.state.psi_rate_rad_s - r.reference.psi_rate_rad_s,
                )
            } else {
                (
                    r.reference.theta_rad - r.estimate.state.theta_rad,
                    r.estimate.state.theta_rate_rad_s - r.reference.theta_rate_rad_s,
                )
            };
            OperatingPoint {
                e_deg: e.to_degrees(),
                edot_deg_s: ed.to_degrees(),
            }
        });
        let surface = self.surface(&table);
        surface_view_ui(ui, &surface, op, &mut self.view);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn editing_a_rule_rebuilds_the_surface_at_once() {
        let mut p = FuzzyRulesPanel::default();
        let mut table = crate::control::ControllerSection::default()
            .fuzzy
            .pitch_rules;
        let before = p.surface(&table);
        // Centre of the grid is e = ė = 0 (ZE/ZE, thesis: QT → DC 20/3 on the down motor).
        let mid = before.positive_dc.len() / 2;
        assert!(
            (before.positive_dc[mid] - 20.0 / 3.0).abs() < 0.05,
            "{}",
            before.positive_dc[mid]
        );
        table.rules[4][4] = 5; // ZE/ZE → VF
        let after = p.surface(&table);
        assert!(after.positive_dc[mid] > 80.0, "{}", after.positive_dc[mid]);
        // Cached while nothing changes.
        assert_eq!(p.surface(&table), after);
    }
}
