//! Live plots (central area): pitch and yaw (reference, true, estimate, measurement), rates,
//! accelerations, the four duties and the tracking errors, on one linked time axis.
//!
//! The view follows the newest data ("live") with a window of 0.5–60 s, or is free: drag or
//! zoom a plot, or use the scroll bar, to look back over the whole run (pausing with Space
//! keeps the view where it is). Each line is drawn min/max-decimated to about two points per
//! pixel column; once zoomed in to single samples the quantised measurement is a step line.
//! While following, the y range is the visible data without rare spikes, never narrower
//! than the plot's smallest span ([`y_range`]). Each plot's legend sits above it, so it never
//! covers data: click an entry to hide or show its line; hover for a readout. Click a plot
//! for cursor A, Shift+click for cursor B: Δt in the controls row, each line's Δy beside its
//! legend entry ([`cursors`]). The visible range exports as CSV or as a PNG/SVG figure
//! ([`export`]). On the rig the "true" lines are the encoders' and are named so
//! ([`RigName`]).
//!
//! With a recording open for replay the plots show it instead of the live run, with a
//! vertical cursor line at the replay time (the view follows the cursor while "Live" is on)
//! and each re-estimation's lines beside the recorded estimate.

mod columns;
pub mod cursors;
pub mod export;
mod series;
pub mod spectrum;
pub mod y_range;

pub use series::{themed, PlotDef, RigName, Series, SeriesContext, PLOTS, WINDOW_RANGE_S};

use crate::app::file_dialog::{FileKind, FilePicker, Mode};
use crate::app::history::decimate_min_max;
use crate::app::replay::OverlayLine;
use crate::app::session::Session;
use columns::SeriesColumns;
use cursors::{Cursors, Which};
use egui::{Color32, RichText};
use egui_plot::{Line, LineStyle, Plot, PlotPoint, Text, VLine};
use series::{CURSOR, OVERLAY};
use std::collections::BTreeMap;
use std::path::Path;

/// Colour of cursor A (dark theme; [`themed`] darkens nothing here, both read on either).
const CURSOR_A: Color32 = Color32::from_rgb(0xe0, 0x4c, 0xe0);
/// Colour of cursor B.
const CURSOR_B: Color32 = Color32::from_rgb(0x20, 0xb8, 0x98);

/// What is remembered of the plot area between runs.
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
#[serde(default)]
pub struct PlotSettings {
    /// Window length [s].
    pub window_s: f64,
    /// Follow the newest data.
    pub follow: bool,
    /// Lines hidden from their legend entry (simulation names).
    pub hidden: Vec<String>,
}

impl Default for PlotSettings {
    fn default() -> Self {
        Self {
            window_s: 20.0,
            follow: true,
            hidden: Vec::new(),
        }
    }
}

/// What an export dialog's path is for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Export {
    Csv,
    Image,
}

/// The plot area's state.
#[derive(Default)]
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
    /// The two time cursors.
    pub cursors: Cursors,
    /// Each following plot's y range last frame (kept steady, see [`y_range::steady`]).
    y_ranges: BTreeMap<&'static str, (f64, f64)>,
    /// The time range the plots showed last frame [s].
    shown: Option<(f64, f64)>,
    /// The export dialog.
    files: FilePicker<Export>,
    /// The last export's outcome (text, is an error).
    message: Option<(String, bool)>,
    /// The spectrum window.
    pub spectrum: spectrum::SpectrumView,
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

/// One line ready to draw in a plot.
struct Drawn {
    name: String,
    /// A replay overlay (drawn dense-dashed).
    overlay: bool,
    color: Color32,
    dashed: bool,
    points: Vec<[f64; 2]>,
}

/// A step line through `points`: each value held until the next sample.
fn stairs(points: &[[f64; 2]]) -> Vec<[f64; 2]> {
    let mut out = Vec::with_capacity(points.len() * 2);
    for (i, p) in points.iter().enumerate() {
        if let Some(next) = points.get(i + 1) {
            out.push(*p);
            out.push([next[0], p[1]]);
        } else {
            out.push(*p);
        }
    }
    out
}

impl PlotsPanel {
    /// A plot area with remembered settings.
    pub fn new(settings: PlotSettings) -> Self {
        Self {
            settings,
            ..Default::default()
        }
    }

    /// Whether the line named `name` (its simulation name) is hidden.
    pub fn is_hidden(&self, name: &str) -> bool {
        self.settings.hidden.iter().any(|h| h == name)
    }

    fn toggle_hidden(&mut self, name: &str) {
        if self.is_hidden(name) {
            self.settings.hidden.retain(|h| h != name);
        } else {
            self.settings.hidden.push(name.to_string());
        }
    }

    /// The time range the plots showed in the last frame [s].
    pub fn shown_range(&self) -> Option<(f64, f64)> {
        self.shown
    }

    /// The y range each plot showed in the last frame while following (by plot id).
    pub fn y_range(&self, plot_id: &str) -> Option<(f64, f64)> {
        self.y_ranges.get(plot_id).copied()
    }

    /// The controls row (window, live/scroll, cursors, export) and the plot grid.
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
        let ctx = SeriesContext {
            pitch_rad_per_count: encoders.pitch_rad_per_count(),
            yaw_rad_per_count: encoders.yaw_rad_per_count(),
        };
        self.columns.update(history, &ctx);
        self.controls_ui(ui, end, session);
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
        let follow = self.settings.follow;
        self.force_bounds = false;

        let gap = ui.spacing().item_spacing;
        let avail = ui.available_size();
        let rows = PLOTS.len().div_ceil(2);
        let w = ((avail.x - gap.x) / 2.0).max(120.0);
        let h = ((avail.y - gap.y * (rows as f32 - 1.0)) / rows as f32).max(100.0);
        let link = egui::Id::unique("dtras_time_axis");
        let mut user_moved = false;
        let mut seen_range: Option<(f64, f64)> = None;
        let mut clicked: Option<(Which, f64)> = None;
        let mut toggled: Option<String> = None;
        // Decimate a little wider than the view so panning is smooth.
        let range = self.columns.window(t0 - window_s * 0.1, t1);
        let columns = ((w - 60.0).max(60.0) * ui.ctx().pixels_per_point()) as usize;
        let mut series_index = 0;
        let mut y_per_px_now: Vec<(&'static str, f32)> = Vec::new();
        let mut y_ranges_now: Vec<(&'static str, (f64, f64))> = Vec::new();
        let cursors = self.cursors;
        for row in PLOTS.chunks(2) {
            ui.horizontal(|ui| {
                for def in row {
                    let first = series_index;
                    series_index += def.series.len();
                    // Half a pixel at last frame's scale; 0 (no merging) before the first.
                    let y_eps = self.y_per_px.get(def.id).copied().unwrap_or(0.0) * 0.5;
                    let lines =
                        self.lines_of(def, first, &range, columns, y_eps, on_rig, dark, t0, t1);
                    let overlay_lines: Vec<Drawn> = overlays
                        .iter()
                        .filter(|o| o.plot_id == def.id)
                        .enumerate()
                        .filter(|(_, o)| !self.is_hidden(&o.name))
                        .map(|(k, o)| {
                            let a = o.t.partition_point(|t| *t < t0 - window_s * 0.1);
                            let b = (o.t.partition_point(|t| *t <= t1) + 1).min(o.t.len());
                            let (a, b) = (a.saturating_sub(1), b.max(a));
                            let mut pts = Vec::new();
                            decimate_min_max(&o.t[a..b], &o.v[a..b], columns, y_eps, &mut pts);
                            Drawn {
                                name: o.name.clone(),
                                overlay: true,
                                color: themed(OVERLAY[k % OVERLAY.len()], dark),
                                dashed: true,
                                points: pts,
                            }
                        })
                        .collect();
                    let y_bounds = if set_bounds {
                        self.following_y_range(def, &lines, &overlay_lines, t0, t1)
                    } else {
                        None
                    };
                    if let Some(r) = y_bounds {
                        y_ranges_now.push((def.id, r));
                    }
                    ui.vertical(|ui| {
                        ui.set_width(w);
                        let top = ui.cursor().min.y;
                        let overlay_names: Vec<(String, Color32)> = overlays
                            .iter()
                            .filter(|o| o.plot_id == def.id)
                            .enumerate()
                            .map(|(k, o)| {
                                (o.name.clone(), themed(OVERLAY[k % OVERLAY.len()], dark))
                            })
                            .collect();
                        if let Some(name) =
                            self.legend_ui(ui, def, first, on_rig, dark, cursors, &overlay_names)
                        {
                            toggled = Some(name);
                        }
                        let used = ui.cursor().min.y - top;
                        let plot_h = (h - used).max(60.0);
                        let unit = def.unit;
                        let resp = Plot::new(def.id)
                            .width(w)
                            .height(plot_h)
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
                                egui_plot::HoverPosition::Elsewhere { position } => Some(format!(
                                    "t = {:.3} s\n{:.3} {unit}",
                                    position.x, position.y
                                )),
                            })
                            .show(ui, |p| {
                                if set_bounds {
                                    p.set_plot_bounds_x(t0..=t1);
                                    match y_bounds {
                                        Some((lo, hi)) => p.set_plot_bounds_y(lo..=hi),
                                        None => p.set_auto_bounds([false, true]),
                                    }
                                }
                                for d in lines.into_iter().chain(overlay_lines) {
                                    let mut line = Line::new(d.name.as_str(), d.points)
                                        .color(d.color)
                                        .width(1.5);
                                    if d.dashed {
                                        line = line.style(if d.overlay {
                                            LineStyle::dashed_dense()
                                        } else {
                                            LineStyle::dashed_loose()
                                        });
                                    }
                                    p.line(line);
                                }
                                let top_y = p.plot_bounds().max()[1];
                                for (t, label, color) in
                                    [(cursors.a_s, "A", CURSOR_A), (cursors.b_s, "B", CURSOR_B)]
                                {
                                    if let Some(t) = t {
                                        p.vline(VLine::new("", t).color(color).width(1.5));
                                        p.text(
                                            Text::new("", PlotPoint::new(t, top_y), label)
                                                .color(color)
                                                .anchor(egui::Align2::LEFT_TOP),
                                        );
                                    }
                                }
                                if let Some(c) = cursor_s {
                                    // No name: the cursor stays out of the hover readout.
                                    p.vline(
                                        VLine::new("", c).color(themed(CURSOR, dark)).width(1.0),
                                    );
                                }
                            });
                        let r = &resp.response;
                        if r.dragged()
                            || (r.hovered()
                                && ui.input(|i| i.smooth_scroll_delta != egui::Vec2::ZERO))
                        {
                            user_moved = true;
                        }
                        if r.clicked() {
                            if let Some(pos) = r.interact_pointer_pos() {
                                let t = resp.transform.value_from_position(pos).x;
                                let which = if ui.input(|i| i.modifiers.shift) {
                                    Which::B
                                } else {
                                    Which::A
                                };
                                clicked = Some((which, t));
                            }
                        }
                        let b = resp.transform.bounds();
                        seen_range.get_or_insert((b.min()[0], b.max()[0]));
                        let px = resp.transform.frame().height() * ui.ctx().pixels_per_point();
                        if px > 0.0 {
                            let per_px = ((b.max()[1] - b.min()[1]) / f64::from(px)) as f32;
                            y_per_px_now.push((def.id, per_px));
                        }
                    });
                }
            });
        }
        for (id, v) in y_per_px_now {
            if v.is_finite() && v >= 0.0 {
                self.y_per_px.insert(id, v);
            }
        }
        if follow {
            for (id, r) in y_ranges_now {
                self.y_ranges.insert(id, r);
            }
        }
        if let Some((which, t)) = clicked {
            self.cursors.set(which, t);
        }
        if let Some(name) = toggled {
            self.toggle_hidden(&name);
        }
        self.shown = seen_range;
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
        self.spectrum_ui(ui.ctx(), on_rig);
        if let Some((what, path)) = self.files.show(ui.ctx()) {
            self.message = Some(match self.export(what, &path, on_rig, dark) {
                Ok(text) => (text, false),
                Err(e) => (format!("{e:#}"), true),
            });
        }
    }

    /// The lines of one plot over the view (decimated; hidden ones left out).
    #[allow(clippy::too_many_arguments)]
    fn lines_of(
        &mut self,
        def: &PlotDef,
        first: usize,
        range: &std::ops::Range<usize>,
        columns: usize,
        y_eps: f32,
        on_rig: bool,
        dark: bool,
        t0: f64,
        t1: f64,
    ) -> Vec<Drawn> {
        let window_s = t1 - t0;
        let cols = &self.columns;
        let times = cols.t.get(range.clone()).unwrap_or(&[]);
        let mut out = Vec::new();
        for (k, s) in def.series.iter().enumerate() {
            let name = match (on_rig, s.rig) {
                (true, RigName::Hidden) => continue,
                (true, RigName::Named(n)) => n,
                _ => s.name,
            };
            if self.settings.hidden.iter().any(|h| h == s.name) {
                continue;
            }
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
            if self.decimated.len() <= slot {
                self.decimated.resize_with(slot + 1, Default::default);
            }
            let (cached_key, cached) = &mut self.decimated[slot];
            if *cached_key != key || cached.is_empty() {
                decimate_min_max(times, values, columns, y_eps, cached);
                *cached_key = key;
            }
            // Older than the full-rate tier: the decimated long tier.
            let mut points = cols.older_points(slot, t0 - window_s * 0.1, t1);
            let single_samples = values.len() <= 2 * columns.max(1);
            if s.step && single_samples && points.is_empty() {
                points = stairs(cached);
            } else {
                points.extend_from_slice(cached);
            }
            out.push(Drawn {
                name: name.to_string(),
                overlay: false,
                color: themed(s.color, dark),
                dashed: s.dashed,
                points,
            });
        }
        out
    }

    /// The y range of a following plot: robust over its visible lines, references wholly
    /// inside, steady from frame to frame.
    fn following_y_range(
        &self,
        def: &PlotDef,
        lines: &[Drawn],
        overlays: &[Drawn],
        t0: f64,
        t1: f64,
    ) -> Option<(f64, f64)> {
        let mut values = Vec::new();
        let mut must: Option<(f64, f64)> = None;
        for d in lines.iter().chain(overlays) {
            let inside = d.points.iter().filter(|p| p[0] >= t0 && p[0] <= t1);
            if d.dashed && !d.overlay {
                for p in inside {
                    let (lo, hi) = must.unwrap_or((p[1], p[1]));
                    must = Some((lo.min(p[1]), hi.max(p[1])));
                }
            } else {
                values.extend(inside.map(|p| p[1]));
            }
        }
        let next = y_range::robust_range(&mut values, must, def.min_span)?;
        Some(y_range::steady(self.y_ranges.get(def.id).copied(), next))
    }

    /// A plot's legend row (above the plot, so it never covers data): a colour swatch and a
    /// toggle per line (and per replay overlay), and its Δy between the cursors. Returns the
    /// line clicked.
    #[allow(clippy::too_many_arguments)]
    fn legend_ui(
        &self,
        ui: &mut egui::Ui,
        def: &PlotDef,
        first: usize,
        on_rig: bool,
        dark: bool,
        cursors: Cursors,
        overlays: &[(String, Color32)],
    ) -> Option<String> {
        let mut clicked = None;
        let scale = self.y_ranges.get(def.id).map_or(1.0, |(lo, hi)| hi - lo);
        ui.horizontal_wrapped(|ui| {
            ui.spacing_mut().item_spacing.x = 4.0;
            for (k, s) in def.series.iter().enumerate() {
                let name = match (on_rig, s.rig) {
                    (true, RigName::Hidden) => continue,
                    (true, RigName::Named(n)) => n,
                    _ => s.name,
                };
                let hidden = self.is_hidden(s.name);
                let color = themed(s.color, dark);
                let (rect, _) =
                    ui.allocate_exact_size(egui::vec2(14.0, 10.0), egui::Sense::hover());
                let swatch = if hidden {
                    color.gamma_multiply(0.3)
                } else {
                    color
                };
                let y = rect.center().y;
                if s.dashed {
                    for i in 0..2 {
                        let x = rect.left() + 1.0 + i as f32 * 7.0;
                        ui.painter().line_segment(
                            [egui::pos2(x, y), egui::pos2(x + 4.0, y)],
                            (2.0, swatch),
                        );
                    }
                } else {
                    ui.painter().line_segment(
                        [egui::pos2(rect.left(), y), egui::pos2(rect.right(), y)],
                        (2.5, swatch),
                    );
                }
                let text = RichText::new(name).small();
                let text = if hidden { text.weak() } else { text };
                let r = ui.selectable_label(!hidden, text).on_hover_text(if hidden {
                    "show this line"
                } else {
                    "hide this line"
                });
                if r.clicked() {
                    clicked = Some(s.name.to_string());
                }
                if let (Some(a), Some(b), false) = (cursors.a_s, cursors.b_s, hidden) {
                    let slot = first + k;
                    let (va, vb) = (
                        self.columns.value_at(slot, a, s.step),
                        self.columns.value_at(slot, b, s.step),
                    );
                    if let (Some(va), Some(vb)) = (va, vb) {
                        ui.label(
                            RichText::new(cursors::delta_text(va, vb, scale))
                                .small()
                                .monospace(),
                        )
                        .on_hover_text(format!(
                            "{name}: {va:.4} {u} at A, {vb:.4} {u} at B",
                            u = def.unit
                        ));
                    }
                }
                ui.add_space(6.0);
            }
            for (name, color) in overlays {
                let hidden = self.is_hidden(name);
                let swatch = if hidden {
                    color.gamma_multiply(0.3)
                } else {
                    *color
                };
                let (rect, _) =
                    ui.allocate_exact_size(egui::vec2(14.0, 10.0), egui::Sense::hover());
                let y = rect.center().y;
                for i in 0..3 {
                    let x = rect.left() + i as f32 * 5.0;
                    ui.painter()
                        .line_segment([egui::pos2(x, y), egui::pos2(x + 3.0, y)], (2.0, swatch));
                }
                let text = RichText::new(name.as_str()).small();
                let text = if hidden { text.weak() } else { text };
                if ui.selectable_label(!hidden, text).clicked() {
                    clicked = Some(name.clone());
                }
            }
        });
        clicked
    }

    fn controls_ui(&mut self, ui: &mut egui::Ui, end: f64, session: &Session) {
        ui.horizontal_wrapped(|ui| {
            ui.label("window");
            let r = ui.name_inputs("plot window", |ui| {
                ui.add(
                    egui::Slider::new(&mut self.settings.window_s, WINDOW_RANGE_S)
                        .logarithmic(true)
                        .suffix(" s")
                        .max_decimals(1),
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
            ui.separator();
            if self.cursors.any() {
                ui.monospace(self.cursors.summary());
                if ui.small_button("clear cursors").clicked() {
                    self.cursors.clear();
                }
            } else {
                ui.weak("click: cursor A · Shift+click: cursor B");
            }
            ui.separator();
            ui.label("export view");
            let recent = &session.recent;
            let start = |kind: FileKind, name: &str| {
                recent
                    .of(kind)
                    .first()
                    .cloned()
                    .unwrap_or_else(|| std::path::PathBuf::from(name))
            };
            if ui
                .button("CSV…")
                .on_hover_text("The visible time range of the visible lines, one column each")
                .clicked()
            {
                let p = start(FileKind::ExportCsv, "view.csv");
                self.files.open(
                    Export::Csv,
                    FileKind::ExportCsv,
                    Mode::Save,
                    "Export view as CSV",
                    Some(&p),
                );
            }
            if ui
                .button("PNG/SVG…")
                .on_hover_text("The visible range as a figure (.png at 150 dpi, or .svg)")
                .clicked()
            {
                let p = start(FileKind::ExportImage, "view.png");
                self.files.open(
                    Export::Image,
                    FileKind::ExportImage,
                    Mode::Save,
                    "Export view as PNG or SVG",
                    Some(&p),
                );
            }
            ui.separator();
            if ui
                .selectable_label(self.spectrum.open, "Spectrum")
                .on_hover_text("Power spectral density (Welch) of a line over the visible range")
                .clicked()
            {
                self.spectrum.open = !self.spectrum.open;
            }
            if let Some((text, is_error)) = &self.message {
                if *is_error {
                    ui.colored_label(crate::app::fields::ERROR_COLOR, text);
                } else {
                    ui.weak(text);
                }
            }
        });
    }

    /// The spectrum window over the full-rate samples of the shown range.
    fn spectrum_ui(&mut self, ctx: &egui::Context, on_rig: bool) {
        if !self.spectrum.open {
            return;
        }
        let mut names = Vec::new();
        for def in PLOTS {
            for s in def.series {
                let name = match (on_rig, s.rig) {
                    (true, RigName::Named(n)) => n,
                    _ => s.name,
                };
                names.push((format!("{} · {name}", def.title), def.unit));
            }
        }
        let (t0, t1) = self.shown.unwrap_or((0.0, 0.0));
        let cols = &self.columns;
        let a = cols.t.partition_point(|t| *t < t0);
        let b = cols.t.partition_point(|t| *t <= t1).max(a);
        let key = (cols.run_id, cols.first, a, b);
        let t = &cols.t[a..b];
        self.spectrum.window_ui(ctx, &names, key, |slot| {
            let v = cols.cols.get(slot).and_then(|c| c.get(a..b)).unwrap_or(&[]);
            (t, v)
        });
    }

    /// The visible lines over the last frame's time range, on the tier's time base.
    fn view_lines(&self, on_rig: bool) -> (&[f64], Vec<export::ViewLine<'_>>, f64, f64) {
        let (t0, t1) = self.shown.unwrap_or((0.0, 0.0));
        let (t, cols) = self.columns.tier_for(t0);
        let mut lines = Vec::new();
        let mut k = 0;
        for def in PLOTS {
            for s in def.series {
                let slot = k;
                k += 1;
                let name = match (on_rig, s.rig) {
                    (true, RigName::Hidden) => continue,
                    (true, RigName::Named(n)) => n,
                    _ => s.name,
                };
                if self.is_hidden(s.name) {
                    continue;
                }
                if let Some(values) = cols.get(slot) {
                    lines.push(export::ViewLine {
                        plot_title: def.title,
                        name,
                        unit: def.unit,
                        dashed: s.dashed,
                        values,
                    });
                }
            }
        }
        (t, lines, t0, t1)
    }

    /// Write the visible range to `path` (CSV, or PNG/SVG by its extension).
    pub fn export_view(
        &self,
        csv: bool,
        path: &Path,
        on_rig: bool,
        dark: bool,
    ) -> anyhow::Result<String> {
        use anyhow::Context as _;
        let (t, lines, t0, t1) = self.view_lines(on_rig);
        if csv {
            let (text, rows) = export::view_csv(t, &lines, t0, t1);
            std::fs::write(path, text).with_context(|| format!("writing {}", path.display()))?;
            return Ok(format!(
                "wrote {} ({rows} rows, {} lines)",
                path.display(),
                lines.len()
            ));
        }
        let fig = export::view_figure(t, &lines, t0, t1);
        if fig.panels.is_empty() {
            anyhow::bail!("nothing to export: every line is hidden");
        }
        use crate::render::publication::{self, PublicationStyle, Theme};
        let style = PublicationStyle {
            theme: if dark { Theme::Dark } else { Theme::Light },
            dpi: 150.0,
        };
        let is_svg = path
            .extension()
            .is_some_and(|e| e.eq_ignore_ascii_case("svg"));
        if is_svg {
            let text = publication::svg(&fig, &style)?;
            std::fs::write(path, text).with_context(|| format!("writing {}", path.display()))?;
        } else {
            publication::write_png(&fig, &style, path)?;
        }
        Ok(format!(
            "wrote {} ({} panels)",
            path.display(),
            fig.panels.len()
        ))
    }

    fn export(
        &self,
        what: Export,
        path: &Path,
        on_rig: bool,
        dark: bool,
    ) -> anyhow::Result<String> {
        self.export_view(what == Export::Csv, path, on_rig, dark)
    }
}
