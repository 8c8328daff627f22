//! Every completed reference step of the session, captured as it happens (issue 14 item 1):
//! its metrics (SPEC §8, `metrics::step_metrics`) on the true state (the encoders on the
//! rig), its normalised response and the gains in force when it began. The session updates
//! it with each batch of records, whatever tab is open; the Steps tab draws it.
//!
//! A step is one of the reference's step times (step, square wave, variable steps, or one
//! made by "Step now"); it is complete at the next step of its axis, or `window_s` after it
//! began.
//!
//! Must not: define a metric (the metrics module does), draw, or change a setting.

use crate::app::history::History;
use crate::control::ControllerSection;
use crate::metrics::{step_metrics, StepMetrics};
use crate::scenario::ScenarioFile;
use crate::settings::{join, FieldMeta, FieldRef, FieldVisitor, Fields};
use crate::sim::LoopRecord;
use crate::trajectory::Axis;
use std::collections::VecDeque;

/// Captured steps kept (memory stays bounded however long the session runs).
pub const CAPTURED_MAX: usize = 50;

/// One captured step.
#[derive(Debug, Clone, PartialEq)]
pub struct CapturedStep {
    /// Axis.
    pub axis: Axis,
    /// Step time [s].
    pub t_s: f64,
    /// The controller and its gains for this axis when the step began
    /// ("cfsf: pitch_down.k_p 4 · …").
    pub gains: String,
    /// Its metrics on the true state (the encoders on the rig).
    pub metrics: StepMetrics,
    /// (t − t_step [s], (y − y₀)/Δr) of the response.
    pub normalised: Vec<[f64; 2]>,
}

/// A step seen but not complete yet.
#[derive(Debug, Clone, PartialEq)]
struct Pending {
    axis: Axis,
    t_s: f64,
    gains: String,
}

/// The captured steps and the ones still running.
#[derive(Debug, Clone)]
pub struct StepCapture {
    /// How long after its start a step is measured at most [s].
    pub window_s: f64,
    captured: VecDeque<CapturedStep>,
    pending: Vec<Pending>,
    run_id: u64,
}

impl Default for StepCapture {
    fn default() -> Self {
        Self {
            window_s: 4.0,
            captured: VecDeque::new(),
            pending: Vec::new(),
            run_id: u64::MAX,
        }
    }
}

/// The controller's numeric settings for `axis` ("cfsf: pitch_down.k_p 4 · …"): every
/// numeric field of the active controller whose path names the axis, unit suffixes dropped.
pub fn gains_label(ctrl: &ControllerSection, axis: Axis) -> String {
    struct Collect {
        prefix: String,
        axis: &'static str,
        out: Vec<String>,
    }
    impl FieldVisitor for Collect {
        fn field(&mut self, meta: &FieldMeta, value: FieldRef<'_>) {
            let path = join(&self.prefix, meta.key);
            match value {
                FieldRef::Group(g) => {
                    let mut inner = Collect {
                        prefix: path,
                        axis: self.axis,
                        out: Vec::new(),
                    };
                    g.visit(&mut inner);
                    self.out.append(&mut inner.out);
                }
                FieldRef::Number(v) if path.contains(self.axis) => {
                    // Without the controller's own key (`cfsf.`), which the label starts with.
                    let short = path.split('.').skip(1).collect::<Vec<_>>().join(".");
                    self.out
                        .push(format!("{} {}", strip_unit(&short), trim_number(v)));
                }
                _ => {}
            }
        }
    }
    let mut c = Collect {
        prefix: String::new(),
        axis: match axis {
            Axis::Pitch => "pitch",
            Axis::Yaw => "yaw",
        },
        out: Vec::new(),
    };
    ctrl.visit(&mut c);
    format!("{}: {}", ctrl.kind.as_str(), c.out.join(" · "))
}

/// `k_p_per_s` → `k_p`: the unit suffixes of the field names (settings/units.rs).
fn strip_unit(key: &str) -> String {
    const SUFFIXES: [&str; 8] = [
        "_per_s", "_per_deg", "_s", "_pct", "_deg", "_rad", "_dps", "_hz",
    ];
    for s in SUFFIXES {
        if let Some(stripped) = key.strip_suffix(s) {
            return stripped.to_string();
        }
    }
    key.to_string()
}

fn trim_number(v: f64) -> String {
    let s = format!("{v:.4}");
    s.trim_end_matches('0').trim_end_matches('.').to_string()
}

fn axis_values(r: &LoopRecord, axis: Axis) -> (f64, f64) {
    match axis {
        Axis::Pitch => (r.truth.theta_rad, r.reference.theta_rad),
        Axis::Yaw => (r.truth.psi_rad, r.reference.psi_rad),
    }
}

impl StepCapture {
    /// The captured steps, oldest first.
    pub fn captured(&self) -> impl DoubleEndedIterator<Item = &CapturedStep> {
        self.captured.iter()
    }

    /// Forget the captured steps.
    pub fn clear(&mut self) {
        self.captured.clear();
    }

    /// Look for new steps in the scenario's references and complete the pending ones from
    /// the records `history` holds.
    pub fn update(&mut self, history: &History, file: &ScenarioFile) {
        if history.run_id() != self.run_id {
            self.run_id = history.run_id();
            self.pending.clear();
        }
        let recs = history.records();
        let (Some(first), Some(last)) = (recs.first(), recs.last()) else {
            return;
        };
        let (start, end) = (first.t_s, last.t_s);
        for (axis, tr) in [
            (Axis::Pitch, &file.trajectory.pitch),
            (Axis::Yaw, &file.trajectory.yaw),
        ] {
            for ts in tr.step_times(end) {
                let same = |t: f64| (t - ts).abs() < 1e-9;
                let seen = self.pending.iter().any(|p| p.axis == axis && same(p.t_s))
                    || self.captured.iter().any(|c| c.axis == axis && same(c.t_s));
                // A step older than what the history holds cannot be measured.
                if !seen && ts >= start {
                    self.pending.push(Pending {
                        axis,
                        t_s: ts,
                        gains: gains_label(&file.controller, axis),
                    });
                }
            }
        }
        self.pending.sort_by(|a, b| a.t_s.total_cmp(&b.t_s));
        let band = file.metrics.settle_band_pct;
        let enc = &file.sensors.encoders;
        let mut done = Vec::new();
        for (i, p) in self.pending.iter().enumerate() {
            let next = self.pending[i + 1..]
                .iter()
                .find(|q| q.axis == p.axis)
                .map(|q| q.t_s);
            let stop = next.map_or(p.t_s + self.window_s, |n| n.min(p.t_s + self.window_s));
            if end < stop {
                continue;
            }
            done.push(i);
            let i0 = recs.partition_point(|r| r.t_s < p.t_s - 1e-12);
            let i1 = recs.partition_point(|r| r.t_s < stop - 1e-12);
            let Some(window) = recs.get(i0..i1).filter(|w| w.len() >= 3) else {
                continue;
            };
            let t: Vec<f64> = window.iter().map(|r| r.t_s).collect();
            let (y, rr): (Vec<f64>, Vec<f64>) =
                window.iter().map(|r| axis_values(r, p.axis)).unzip();
            let r_before = i0
                .checked_sub(1)
                .and_then(|i| recs.get(i))
                .map_or(rr[0], |r| axis_values(r, p.axis).1);
            let min_band = match p.axis {
                Axis::Pitch => enc.pitch_rad_per_count(),
                Axis::Yaw => enc.yaw_rad_per_count(),
            };
            let Some(m) = step_metrics(&t, &y, &rr, r_before, band, min_band) else {
                continue;
            };
            let delta = rr[0] - r_before;
            let y0 = y[0];
            let normalised = t
                .iter()
                .zip(&y)
                .map(|(t, y)| [t - p.t_s, (y - y0) / delta])
                .collect();
            self.captured.push_back(CapturedStep {
                axis: p.axis,
                t_s: p.t_s,
                gains: p.gains.clone(),
                metrics: m,
                normalised,
            });
            while self.captured.len() > CAPTURED_MAX {
                self.captured.pop_front();
            }
        }
        for i in done.into_iter().rev() {
            self.pending.remove(i);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn unit_suffixes_are_dropped_from_gain_names() {
        assert_eq!(strip_unit("pitch_down.k_p_per_s"), "pitch_down.k_p");
        assert_eq!(strip_unit("yaw.lambda"), "yaw.lambda");
        assert_eq!(trim_number(4.0), "4");
        assert_eq!(trim_number(1.25), "1.25");
    }

    #[test]
    fn the_gains_label_names_the_controller_and_the_axis_gains_only() {
        let ctrl = ControllerSection::default();
        let pitch = gains_label(&ctrl, Axis::Pitch);
        assert!(pitch.starts_with(ctrl.kind.as_str()), "{pitch}");
        assert!(!pitch.contains("yaw"), "{pitch}");
    }
}
