//! Metrics panel: the step metrics (SPEC §8, `dtras::metrics`) of the latest reference step
//! on each axis, for the true state and for the estimate, from the GUI's history.
//!
//! Must not: define a metric (the metrics module does).

use crate::app::panel::Panel;
use crate::app::session::Session;
use crate::metrics::{step_metrics, StepMetrics};
use crate::sim::LoopRecord;
use crate::trajectory::{Axis, Trajectory};

/// Recompute at most this often [s of UI time].
const REFRESH_S: f64 = 0.5;

/// Latest-step metrics.
#[derive(Debug, Default)]
pub struct MetricsPanel {
    /// [pitch true, pitch estimate, yaw true, yaw estimate].
    latest: [Option<StepMetrics>; 4],
    computed_revision: u64,
    computed_at: f64,
}

/// Metrics of the last step of `tr` that the records cover, on the true state or estimate.
pub fn latest_step_metrics(
    recs: &[LoopRecord],
    tr: &Trajectory,
    axis: Axis,
    estimate: bool,
    band_pct: f64,
    min_band_rad: f64,
) -> Option<StepMetrics> {
    let end = recs.last()?.t_s;
    let ts = *tr.step_times(end).iter().rev().find(|t| **t <= end)?;
    let i0 = recs.partition_point(|r| r.t_s < ts - 1e-12);
    let window = recs.get(i0..)?;
    let value = |r: &LoopRecord| {
        let x = if estimate { r.estimate.state } else { r.truth };
        match axis {
            Axis::Pitch => (x.theta_rad, r.reference.theta_rad),
            Axis::Yaw => (x.psi_rad, r.reference.psi_rad),
        }
    };
    let t: Vec<f64> = window.iter().map(|r| r.t_s).collect();
    let (y, rr): (Vec<f64>, Vec<f64>) = window.iter().map(value).unzip();
    let r_before = match i0.checked_sub(1).and_then(|i| recs.get(i)) {
        Some(r) => value(r).1,
        None => tr.eval(ts - 1e-9).0,
    };
    step_metrics(&t, &y, &rr, r_before, band_pct, min_band_rad)
}

fn opt_s(v: Option<f64>) -> String {
    v.map_or("—".into(), |x| format!("{x:.3}"))
}

impl Panel for MetricsPanel {
    fn name(&self) -> &'static str {
        "Metrics"
    }

    fn ui(&mut self, ui: &mut egui::Ui, session: &mut Session) {
        let now = ui.input(|i| i.time);
        let rev = session.history.revision();
        if rev != self.computed_revision && now - self.computed_at >= REFRESH_S
            || self.computed_revision == 0
        {
            let f = &session.scenario.file;
            let enc = &f.sensors.encoders;
            let band = f.metrics.settle_band_pct;
            let recs = session.history.records();
            let mut i = 0;
            for (axis, tr, min_band) in [
                (Axis::Pitch, &f.trajectory.pitch, enc.pitch_rad_per_count()),
                (Axis::Yaw, &f.trajectory.yaw, enc.yaw_rad_per_count()),
            ] {
                for est in [false, true] {
                    self.latest[i] = latest_step_metrics(recs, tr, axis, est, band, min_band);
                    i += 1;
                }
            }
            self.computed_revision = rev;
            self.computed_at = now;
        }
        if self.latest.iter().all(Option::is_none) {
            ui.weak("No reference step yet on either axis (metrics appear after a step).");
        }
        type Row = (&'static str, fn(&StepMetrics) -> String);
        let rows: [Row; 10] = [
            ("step at [s]", |m| format!("{:.2}", m.step_time_s)),
            ("step size [°]", |m| format!("{:.2}", m.step_deg)),
            ("overshoot [%]", |m| format!("{:.2}", m.overshoot_pct)),
            ("peak time [s]", |m| format!("{:.3}", m.peak_time_s)),
            ("settling time, about r [s]", |m| opt_s(m.settling_time_s)),
            ("settling time, about final [s]", |m| {
                opt_s(m.settling_time_final_s)
            }),
            ("rise time [s]", |m| opt_s(m.rise_time_s)),
            ("steady-state error [°]", |m| {
                format!("{:.3}", m.steady_state_error_deg)
            }),
            ("ISE [rad²·s]", |m| format!("{:.4}", m.ise)),
            ("IAE [rad·s]", |m| format!("{:.4}", m.iae)),
        ];
        egui::Grid::new("metrics_grid")
            .num_columns(5)
            .striped(true)
            .show(ui, |ui| {
                ui.label("");
                for h in ["pitch true", "pitch est.", "yaw true", "yaw est."] {
                    ui.strong(h);
                }
                ui.end_row();
                for (name, f) in rows {
                    ui.label(name);
                    for m in &self.latest {
                        ui.label(m.as_ref().map_or("—".into(), f));
                    }
                    ui.end_row();
                }
            });
        ui.label(
            egui::RichText::new(format!(
                "Settling band {} % of the step (never below one encoder count); computed on \
                 what the GUI received.",
                session.scenario.file.metrics.settle_band_pct
            ))
            .small()
            .weak(),
        );
    }
}
