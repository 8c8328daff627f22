//! Live plots (central area): pitch and yaw (reference, true, estimate, measurement), rates,
//! accelerations, the four duties and the tracking errors, on one linked time axis.
//!
//! The view follows the newest data ("live") with a window of 5–60 s, or is free: drag or
//! zoom a plot, or use the scroll bar, to look back over the whole run. Each line is drawn
//! min/max-decimated to about two points per pixel column; the history keeps every record.
//! Click a legend entry to hide or show its line; hover for a readout. On the rig the "true"
//! lines are the encoders' and are named so ([`RigName`]).
//!
//! With a recording open for replay the plots show it instead of the live run, with a
//! vertical cursor line at the replay time (the view follows the cursor while "Live" is on)
//! and each re-estimation's lines beside the recorded estimate.

use crate::app::history::{decimate_min_max, History};
use crate::app::replay::OverlayLine;
use crate::app::session::Session;
use crate::sim::LoopRecord;
use egui::Color32;
use egui_plot::{Corner, Legend, Line, LineStyle, Plot, VLine};

/// Shortest and longest time window [s].
pub const WINDOW_RANGE_S: std::ops::RangeInclusive<f64> = 5.0..=60.0;

/// What a series needs besides the record (conversion constants of the scenario).
#[derive(Debug, Clone, Copy)]
pub struct SeriesContext {
    /// Pitch encoder resolution [rad/count].
    pub pitch_rad_per_count: f64,
    /// Yaw encoder resolution [rad/count].
    pub yaw_rad_per_count: f64,
}

/// What a series is called when the data come from the rig, where the "true" state is the
/// encoders' (angles quantised, rates differentiated and low-passed in the hardware loop) and
/// there is no true acceleration.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RigName {
    /// The same name as in the simulation.
    Same,
    /// Another name (what the line is on the rig).
    Named(&'static str),
    /// Not drawn: the rig has no such signal.
    Hidden,
}

/// One line of a plot.
pub struct Series {
    /// Legend name (simulation).
    pub name: &'static str,
    /// Legend name on the rig.
    pub rig: RigName,
    /// Colour.
    pub color: Color32,
    /// Dashed (references).
    pub dashed: bool,
    /// The value drawn (display units).
    pub value: fn(&LoopRecord, &SeriesContext) -> f64,
}

/// One plot.
pub struct PlotDef {
    /// Stable id (plot memory: hidden lines, bounds).
    pub id: &'static str,
    /// Title and y-axis label with unit.
    pub title: &'static str,
    /// Unit for the hover readout.
    pub unit: &'static str,
    /// Lines.
    pub series: &'static [Series],
}

const REF: Color32 = Color32::from_rgb(0xd0, 0xd0, 0xd0);
const TRUE: Color32 = Color32::from_rgb(0x4f, 0x9d, 0xff);
const EST: Color32 = Color32::from_rgb(0xff, 0x9f, 0x1c);
const MEAS: Color32 = Color32::from_rgb(0x5c, 0xd6, 0x5c);
const PITCH2: Color32 = Color32::from_rgb(0x9b, 0x6b, 0xff);
const YAW2: Color32 = Color32::from_rgb(0xff, 0x5c, 0x8a);
/// Colours of re-estimation overlays, in overlay order.
const OVERLAY: [Color32; 4] = [
    Color32::from_rgb(0xff, 0xe0, 0x4f),
    Color32::from_rgb(0x3f, 0xe0, 0xd0),
    Color32::from_rgb(0xff, 0x7f, 0xff),
    Color32::from_rgb(0xb0, 0xff, 0x6f),
];
const CURSOR: Color32 = Color32::from_rgb(0xf0, 0xf0, 0xf0);

/// A line colour for the theme: the palette is made for the dark background; on the light
/// one the near-white reference and cursor and the yellow overlay would vanish, so they
/// get dark shades there.
pub fn themed(c: Color32, dark: bool) -> Color32 {
    if dark {
        return c;
    }
    match c {
        REF => Color32::from_gray(0x55),
        CURSOR => Color32::from_gray(0x20),
        c if c == OVERLAY[0] => Color32::from_rgb(0xb0, 0x8a, 0x00),
        c if c == OVERLAY[3] => Color32::from_rgb(0x4a, 0x9a, 0x10),
        c => c,
    }
}

fn deg(v: f64) -> f64 {
    v.to_degrees()
}

/// Measured pitch: the filter's fused measurement when it reports one, else the encoder.
fn meas_theta(r: &LoopRecord, c: &SeriesContext) -> f64 {
    match r.estimate.fused_measurement {
        Some(z) => deg(z[0]),
        None => deg(r.encoders.pitch_counts as f64 * c.pitch_rad_per_count),
    }
}

fn meas_psi(r: &LoopRecord, c: &SeriesContext) -> f64 {
    match r.estimate.fused_measurement {
        Some(z) => deg(z[2]),
        None => deg(r.encoders.yaw_counts as f64 * c.yaw_rad_per_count),
    }
}

/// The six plots, in grid order (two per row).
pub const PLOTS: &[PlotDef] = &[
    PlotDef {
        id: "plot_pitch",
        title: "pitch θ [°]",
        unit: "°",
        series: &[
            Series {
                name: "θ measured",
                rig: RigName::Same,
                color: MEAS,
                dashed: false,
                value: meas_theta,
            },
            Series {
                name: "θ estimate",
                rig: RigName::Same,
                color: EST,
                dashed: false,
                value: |r, _| deg(r.estimate.state.theta_rad),
            },
            Series {
                name: "θ true",
                rig: RigName::Named("θ encoder"),
                color: TRUE,
                dashed: false,
                value: |r, _| deg(r.truth.theta_rad),
            },
            Series {
                name: "θ_r reference",
                rig: RigName::Same,
                color: REF,
                dashed: true,
                value: |r, _| deg(r.reference.theta_rad),
            },
        ],
    },
    PlotDef {
        id: "plot_yaw",
        title: "yaw ψ [°]",
        unit: "°",
        series: &[
            Series {
                name: "ψ measured",
                rig: RigName::Same,
                color: MEAS,
                dashed: false,
                value: meas_psi,
            },
            Series {
                name: "ψ estimate",
                rig: RigName::Same,
                color: EST,
                dashed: false,
                value: |r, _| deg(r.estimate.state.psi_rad),
            },
            Series {
                name: "ψ true",
                rig: RigName::Named("ψ encoder"),
                color: TRUE,
                dashed: false,
                value: |r, _| deg(r.truth.psi_rad),
            },
            Series {
                name: "ψ_r reference",
                rig: RigName::Same,
                color: REF,
                dashed: true,
                value: |r, _| deg(r.reference.psi_rad),
            },
        ],
    },
    PlotDef {
        id: "plot_rates",
        title: "rates [°/s]",
        unit: "°/s",
        series: &[
            Series {
                name: "dθ/dt true",
                rig: RigName::Named("θ̇ encoder (filtered)"),
                color: TRUE,
                dashed: false,
                value: |r, _| deg(r.truth.theta_rate_rad_s),
            },
            Series {
                name: "dθ/dt estimate",
                rig: RigName::Same,
                color: EST,
                dashed: false,
                value: |r, _| deg(r.estimate.state.theta_rate_rad_s),
            },
            Series {
                name: "dψ/dt true",
                rig: RigName::Named("ψ̇ encoder (filtered)"),
                color: PITCH2,
                dashed: false,
                value: |r, _| deg(r.truth.psi_rate_rad_s),
            },
            Series {
                name: "dψ/dt estimate",
                rig: RigName::Same,
                color: YAW2,
                dashed: false,
                value: |r, _| deg(r.estimate.state.psi_rate_rad_s),
            },
        ],
    },
    PlotDef {
        id: "plot_accel",
        title: "acceleration [°/s²]",
        unit: "°/s²",
        series: &[
            Series {
                name: "d²θ/dt² true",
                rig: RigName::Hidden,
                color: TRUE,
                dashed: false,
                value: |r, _| deg(r.truth_accel_rad_s2[0]),
            },
            Series {
                name: "d²θ/dt² estimate",
                rig: RigName::Same,
                color: EST,
                dashed: false,
                value: |r, _| deg(r.estimate.accel_rad_s2[0]),
            },
            Series {
                name: "d²ψ/dt² true",
                rig: RigName::Hidden,
                color: PITCH2,
                dashed: false,
                value: |r, _| deg(r.truth_accel_rad_s2[1]),
            },
            Series {
                name: "d²ψ/dt² estimate",
                rig: RigName::Same,
                color: YAW2,
                dashed: false,
                value: |r, _| deg(r.estimate.accel_rad_s2[1]),
            },
        ],
    },
    PlotDef {
        id: "plot_duties",
        title: "duties [%]",
        unit: "%",
        series: &[
            Series {
                name: "down",
                rig: RigName::Same,
                color: TRUE,
                dashed: false,
                value: |r, _| r.duties.down,
            },
            Series {
                name: "up",
                rig: RigName::Same,
                color: EST,
                dashed: false,
                value: |r, _| r.duties.up,
            },
            Series {
                name: "left",
                rig: RigName::Same,
                color: MEAS,
                dashed: false,
                value: |r, _| r.duties.left,
            },
            Series {
                name: "right",
                rig: RigName::Same,
                color: YAW2,
                dashed: false,
                value: |r, _| r.duties.right,
            },
        ],
    },
    PlotDef {
        id: "plot_errors",
        title: "errors [°]",
        unit: "°",
        series: &[
            Series {
                name: "θ_r − θ (tracking)",
                rig: RigName::Named("θ_r − θ encoder (tracking)"),
                color: TRUE,
                dashed: false,
                value: |r, _| deg(r.reference.theta_rad - r.truth.theta_rad),
            },
            Series {
                name: "ψ_r − ψ (tracking)",
                rig: RigName::Named("ψ_r − ψ encoder (tracking)"),
                color: PITCH2,
                dashed: false,
                value: |r, _| deg(r.reference.psi_rad - r.truth.psi_rad),
            },
            Series {
                name: "θ estimate − θ",
                rig: RigName::Named("θ estimate − θ encoder"),
                color: EST,
                dashed: false,
                value: |r, _| deg(r.estimate.state.theta_rad - r.truth.theta_rad),
            },
            Series {
                name: "ψ estimate − ψ",
                rig: RigName::Named("ψ estimate − ψ encoder"),
                color: YAW2,
                dashed: false,
                value: |r, _| deg(r.estimate.state.psi_rad - r.truth.psi_rad),
            },
        ],
    },
];

/// What is remembered of the plot area between runs.
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
#[serde(default)]
pub struct PlotSettings {
    /// Window length [s].
    pub window_s: f64,
    /// Follow the newest data.
    pub follow: bool,
}

impl Default for PlotSettings {
    fn default() -> Self {
        Self {
            window_s: 20.0,
            follow: true,
        }
    }
}

/// Every plotted value of the records the history holds, one column per series (f32 is
/// plenty for drawing), kept in step with the history's tiers so a frame reads compact
/// arrays instead of records: the full-rate tier slides with the history's (what it drops
/// is dropped here), the decimated long tier is rebuilt when it changes (≤ `LONG_CAP` rows).
#[derive(Debug, Default)]
struct SeriesColumns {
    run_id: u64,
    /// Run index of `t[0]`.
    first: u64,
    ctx_bits: (u64, u64),
    t: Vec<f64>,
    cols: Vec<Vec<f32>>,
    /// What the long tier was built from: (length, time of its last record).
    long_key: (usize, u64),
    long_t: Vec<f64>,
    long_cols: Vec<Vec<f32>>,
}

fn fill_columns(recs: &[LoopRecord], ctx: &SeriesContext, t: &mut Vec<f64>, cols: &mut [Vec<f32>]) {
    t.extend(recs.iter().map(|r| r.t_s));
    let mut k = 0;
    for def in PLOTS {
        for s in def.series {
            if let Some(col) = cols.get_mut(k) {
                col.extend(recs.iter().map(|r| (s.value)(r, ctx) as f32));
            }
            k += 1;
        }
    }
}

impl SeriesColumns {
    fn update(&mut self, h: &History, ctx: &SeriesContext) {
        let recs = h.records();
        let bits = (
            ctx.pitch_rad_per_count.to_bits(),
            ctx.yaw_rad_per_count.to_bits(),
        );
        let n_series: usize = PLOTS.iter().map(|p| p.series.len()).sum();
        let held_end = h.first_index() + recs.len() as u64;
        if h.run_id() != self.run_id
            || held_end < self.first + self.t.len() as u64
            || bits != self.ctx_bits
            || self.cols.len() != n_series
        {
            self.run_id = h.run_id();
            self.first = h.first_index();
            self.ctx_bits = bits;
            self.t.clear();
            self.cols = vec![Vec::new(); n_series];
            self.long_key = (usize::MAX, 0);
        }
        // Drop what the history dropped.
        if h.first_index() > self.first {
            let n = ((h.first_index() - self.first) as usize).min(self.t.len());
            self.t.drain(..n);
            for c in &mut self.cols {
                c.drain(..n.min(c.len()));
            }
            self.first = h.first_index();
        }
        let have = self.first + self.t.len() as u64;
        let from = (have - h.first_index()) as usize;
        if let Some(new) = recs.get(from..).filter(|n| !n.is_empty()) {
            fill_columns(new, ctx, &mut self.t, &mut self.cols);
        }
        let long = h.long();
        let key = (long.len(), long.last().map_or(0, |r| r.t_s.to_bits()));
        if key != self.long_key {
            self.long_key = key;
            self.long_t.clear();
            self.long_cols = vec![Vec::new(); n_series];
            fill_columns(long, ctx, &mut self.long_t, &mut self.long_cols);
        }
    }

    /// Index range of the samples with t in [t0, t1], one more on each side.
    fn window(&self, t0: f64, t1: f64) -> std::ops::Range<usize> {
        let a = self.t.partition_point(|t| *t < t0).saturating_sub(1);
        let b = (self.t.partition_point(|t| *t <= t1) + 1).min(self.t.len());
        a..b.max(a)
    }

    /// The long tier's points of series `k` in [t0, t1] that lie before the full-rate
    /// tier (a view reaching back past what is held at full rate).
    fn older_points(&self, k: usize, t0: f64, t1: f64) -> Vec<[f64; 2]> {
        let end_t = self.t.first().copied().unwrap_or(f64::INFINITY).min(t1);
        let Some(col) = self.long_cols.get(k) else {
            return Vec::new();
        };
        self.long_t
            .iter()
            .zip(col)
            .filter(|(t, v)| **t >= t0 && **t < end_t && v.is_finite())
            .map(|(t, v)| [*t, f64::from(*v)])
            .collect()
    }
}

/// The plot area's state.
#[derive(Debug, Default)]
pub struct PlotsPanel {
    /// Remembered settings.
    pub settings: PlotSettings,
    /// End of the view when not following [s].
    pub view_end_s: f64,
    /// Set the bounds from `view_end_s` on the next frame (after a scroll-bar or window change).
    pub force_bounds: bool,
    columns: SeriesColumns,
    /// Data units per pixel of each plot's y axis in the last frame (decimation tolerance).
    y_per_px: std::collections::BTreeMap<&'static str, f32>,
    /// Last decimation of each series and what it was computed from (reused while the data,
    /// the view and the size stay the same, e.g. when paused).
    decimated: Vec<(DecimationKey, Vec<[f64; 2]>)>,
}

/// What a decimated series depends on.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
struct DecimationKey {
    run_id: u64,
    first: u64,
    samples: usize,
    start: usize,
    end: usize,
    columns: usize,
    y_eps_bits: u32,
}

impl PlotsPanel {
    /// A plot area with remembered settings.
    pub fn new(settings: PlotSettings) -> Self {
        Self {
            settings,
            ..Default::default()
        }
    }

    /// The controls row (window, live/scroll) and the plot grid.
    pub fn ui(&mut self, ui: &mut egui::Ui, session: &Session) {
        // The live run, or the opened recording with its cursor and overlays.
        let (history, encoders, cursor_s, overlays): (_, _, _, Vec<&OverlayLine>) =
            match &session.replay {
                Some(r) => (
                    &r.history,
                    &r.session.scenario.file.sensors.encoders,
                    Some(r.cursor_s),
                    r.overlay_lines().collect(),
                ),
                None => (
                    &session.history,
                    &session.scenario.file.sensors.encoders,
                    None,
                    Vec::new(),
                ),
            };
        // On the rig the "true" lines are the encoders': named so (and no true acceleration).
        let on_rig = match &session.replay {
            Some(r) => r.session.meta.source == crate::record::Source::Hardware,
            None => history.run_id() == crate::app::session::HARDWARE_RUN_ID,
        };
        let dark = ui.visuals().dark_mode;
        let end = history.end_s();
        self.controls_ui(ui, end);
        if let Some(r) = &session.replay {
            ui.colored_label(
                themed(CURSOR, dark),
                format!(
                    "REPLAY {} at t = {:.3} s (Recording tab: scrub, re-estimate, back to live)",
                    r.session.dir.display(),
                    r.cursor_s
                ),
            );
        }
        let ctx = SeriesContext {
            pitch_rad_per_count: encoders.pitch_rad_per_count(),
            yaw_rad_per_count: encoders.yaw_rad_per_count(),
        };
        self.columns.update(history, &ctx);
        let window_s = self.settings.window_s;
        let (t0, t1) = if let (true, Some(c)) = (self.settings.follow, cursor_s) {
            // Replay: the cursor in the middle of the window.
            let t1 = (c + window_s / 2.0).max(window_s);
            (t1 - window_s, t1)
        } else if self.settings.follow {
            let t1 = end.max(window_s);
            (t1 - window_s, t1)
        } else {
            (self.view_end_s - window_s, self.view_end_s)
        };
        let set_bounds = self.settings.follow || self.force_bounds;
        self.force_bounds = false;

        let gap = ui.spacing().item_spacing;
        let avail = ui.available_size();
        let rows = PLOTS.len().div_ceil(2);
        let w = ((avail.x - gap.x) / 2.0).max(120.0);
        let h = ((avail.y - gap.y * (rows as f32 - 1.0)) / rows as f32).max(80.0);
        let link = egui::Id::unique("dtras_time_axis");
        let mut user_moved = false;
        let mut seen_range: Option<(f64, f64)> = None;
        // Decimate a little wider than the view so panning is smooth.
        let range = self.columns.window(t0 - window_s * 0.1, t1);
        let cols = &self.columns;
        let decimated = &mut self.decimated;
        let times = cols.t.get(range.clone()).unwrap_or(&[]);
        // One column per pixel of the data area (the plot less its y axis).
        let columns = ((w - 60.0).max(60.0) * ui.ctx().pixels_per_point()) as usize;
        let mut series_index = 0;
        let mut y_per_px_now: Vec<(&'static str, f32)> = Vec::new();
        for row in PLOTS.chunks(2) {
            ui.horizontal(|ui| {
                for def in row {
                    let first = series_index;
                    // Half a pixel at last frame's scale; 0 (no merging) before the first.
                    let y_eps = self.y_per_px.get(def.id).copied().unwrap_or(0.0) * 0.5;
                    series_index += def.series.len();
                    let unit = def.unit;
                    let resp = Plot::new(def.id)
                        .width(w)
                        .height(h)
                        .legend(
                            Legend::default()
                                .position(Corner::LeftTop)
                                .background_alpha(0.6)
                                .follow_insertion_order(true),
                        )
                        .link_axis(link, [true, false])
                        .link_cursor(link, [true, false])
                        .y_axis_label(def.title)
                        .y_axis_min_width(36.0)
                        .x_axis_formatter(|m, _| {
                            let decimals = usize::from(m.step_size < 1.0);
                            format!("{:.*} s", decimals, m.value)
                        })
                        .label_formatter(move |hover| match hover {
                            egui_plot::HoverPosition::NearDataPoint {
                                plot_name,
                                position,
                                ..
                            } => Some(format!(
                                "{plot_name}\nt = {:.3} s\n{:.3} {unit}",
                                position.x, position.y
                            )),
                            egui_plot::HoverPosition::Elsewhere { position } => {
                                Some(format!("t = {:.3} s\n{:.3} {unit}", position.x, position.y))
                            }
                        })
                        .show(ui, |p| {
                            if set_bounds {
                                p.set_plot_bounds_x(t0..=t1);
                                p.set_auto_bounds([false, true]);
                            }
                            for (k, s) in def.series.iter().enumerate() {
                                let name = match (on_rig, s.rig) {
                                    (true, RigName::Hidden) => continue,
                                    (true, RigName::Named(n)) => n,
                                    _ => s.name,
                                };
                                let values = cols
                                    .cols
                                    .get(first + k)
                                    .and_then(|c| c.get(range.clone()))
                                    .unwrap_or(&[]);
                                let key = DecimationKey {
                                    run_id: cols.run_id,
                                    first: cols.first,
                                    samples: cols.t.len(),
                                    start: range.start,
                                    end: range.end,
                                    columns,
                                    y_eps_bits: y_eps.to_bits(),
                                };
                                let slot = first + k;
                                if decimated.len() <= slot {
                                    decimated.resize_with(slot + 1, Default::default);
                                }
                                let (cached_key, cached) = &mut decimated[slot];
                                if *cached_key != key || cached.is_empty() {
                                    decimate_min_max(times, values, columns, y_eps, cached);
                                    *cached_key = key;
                                }
                                // Older than the full-rate tier: the decimated long tier.
                                let mut points = cols.older_points(slot, t0 - window_s * 0.1, t1);
                                points.extend_from_slice(cached);
                                let mut line = Line::new(name, points)
                                    .color(themed(s.color, dark))
                                    .width(1.5);
                                if s.dashed {
                                    line = line.style(LineStyle::dashed_loose());
                                }
                                p.line(line);
                            }
                            let overlay_lines = overlays.iter().filter(|o| o.plot_id == def.id);
                            for (k, o) in overlay_lines.enumerate() {
                                let a = o.t.partition_point(|t| *t < t0 - window_s * 0.1);
                                let b = (o.t.partition_point(|t| *t <= t1) + 1).min(o.t.len());
                                let (a, b) = (a.saturating_sub(1), b.max(a));
                                let mut pts = Vec::new();
                                decimate_min_max(&o.t[a..b], &o.v[a..b], columns, y_eps, &mut pts);
                                let color = themed(OVERLAY[k % OVERLAY.len()], dark);
                                let line = Line::new(o.name.clone(), pts)
                                    .color(color)
                                    .width(1.5)
                                    .style(LineStyle::dashed_dense());
                                p.line(line);
                            }
                            if let Some(c) = cursor_s {
                                // No name: the cursor stays out of the legend.
                                p.vline(VLine::new("", c).color(themed(CURSOR, dark)).width(1.0));
                            }
                        });
                    let r = &resp.response;
                    if r.dragged()
                        || (r.hovered() && ui.input(|i| i.smooth_scroll_delta != egui::Vec2::ZERO))
                    {
                        user_moved = true;
                    }
                    let b = resp.transform.bounds();
                    seen_range.get_or_insert((b.min()[0], b.max()[0]));
                    let px = resp.transform.frame().height() * ui.ctx().pixels_per_point();
                    if px > 0.0 {
                        let per_px = ((b.max()[1] - b.min()[1]) / f64::from(px)) as f32;
                        y_per_px_now.push((def.id, per_px));
                    }
                }
            });
        }
        for (id, v) in y_per_px_now {
            if v.is_finite() && v >= 0.0 {
                self.y_per_px.insert(id, v);
            }
        }
        if user_moved && self.settings.follow {
            self.settings.follow = false;
        }
        if !self.settings.follow && !set_bounds {
            if let Some((lo, hi)) = seen_range {
                self.view_end_s = hi;
                self.settings.window_s =
                    (hi - lo).clamp(*WINDOW_RANGE_S.start(), *WINDOW_RANGE_S.end());
            }
        }
    }

    fn controls_ui(&mut self, ui: &mut egui::Ui, end: f64) {
        ui.horizontal(|ui| {
            ui.label("window");
            let r = ui.name_inputs("plot window", |ui| {
                ui.add(
                    egui::Slider::new(&mut self.settings.window_s, WINDOW_RANGE_S)
                        .suffix(" s")
                        .step_by(1.0),
                )
            });
            if r.changed() {
                self.force_bounds = true;
            }
            if ui
                .selectable_label(self.settings.follow, "Live")
                .on_hover_text("Follow the newest data (drag or zoom a plot to look back)")
                .clicked()
            {
                self.settings.follow = !self.settings.follow;
                if !self.settings.follow {
                    self.view_end_s = end.max(self.settings.window_s);
                    self.force_bounds = true;
                }
            }
            if !self.settings.follow {
                let lo = self.settings.window_s.min(end);
                let hi = end.max(self.settings.window_s);
                let mut v = self.view_end_s.clamp(lo, hi);
                let r = ui.name_inputs("scroll back", |ui| {
                    ui.add(
                        egui::Slider::new(&mut v, lo..=hi)
                            .suffix(" s")
                            .text("view end"),
                    )
                });
                if r.changed() {
                    self.view_end_s = v;
                    self.force_bounds = true;
                }
            }
            ui.weak(format!("{:.1} s recorded", end));
        });
    }
}
