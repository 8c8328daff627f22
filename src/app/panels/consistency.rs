//! Consistency tab (issue 14 item 5, the app part; docs/consistency.md): whether the running
//! Kalman filter's Q and R fit what it sees. For the live source (the simulated rig, or the
//! rig while connected) the innovations y_i of θ, dθ/dt, ψ, dψ/dt with their ±2σ bands
//! (2√S_ii), the NIS yᵀ S⁻¹ y against its χ²(4) bounds and its trailing-window mean against
//! that mean's bounds, and the verdict overall and per channel with its numbers and a hint
//! (raise or lower R or Q). For a recording opened for replay (Recording tab), the same over
//! the whole recording, for the filter as recorded and for every re-estimation.
//!
//! Live: each record the history receives goes once through a
//! [`ConsistencyMonitor`]; the statistics cover the last [`LIVE_UPDATES`] updates (or fewer,
//! since the last change of the estimator's settings or a restart of the statistics) and are
//! recomputed only when updates arrived, the plot lines min/max-decimated to [`COLUMNS`]
//! columns, so a frame costs a few hundred points per plot whatever the window. A
//! recording is judged with [`consistency::analyse`] once, on a worker thread.
//!
//! Must not: run an estimator or read a running loop's internals (only the telemetry in the
//! history and the opened recording), change the session (the Estimator tab does), or define
//! a statistic of its own (`estimation::consistency` does).

use crate::app::history::decimate_min_max;
use crate::app::panel::Panel;
use crate::app::session::Session;
use crate::estimation::consistency::{
    self, channel_consistency, mean_nis_bounds, ChannelConsistency, ChiSquareBounds,
    ConsistencyConfig, ConsistencyError, ConsistencyMonitor, ConsistencyReport, UpdatePoint,
    Verdict, MEASUREMENT_DIM,
};
use crate::estimation::covariance::UpdateReport;
use crate::estimation::{EstimatorKind, EstimatorSection};
use egui::{Color32, RichText};
use egui_plot::{FilledArea, HLine, Line, LineStyle, Plot};
use std::sync::mpsc::{self, Receiver, TryRecvError};

/// Updates the live statistics and plots cover (≈ 9 s at the simulation's 110 Hz IMU).
pub const LIVE_UPDATES: usize = 1000;
/// Extra live points kept before the oldest are dropped in one go (amortises the move).
const LIVE_SLACK: usize = 250;
/// Columns the plot lines are decimated to (min and max of each: at most twice as many points).
pub const COLUMNS: usize = 200;
/// Lag-1 autocorrelation above which a channel's innovations count as clearly not white.
pub const LAG1_NOT_WHITE: f64 = 0.5;
/// A ±2σ share this many times the Gaussian 4.55 %, with the variance consistent: heavy tails.
const HEAVY_TAIL_FACTOR: f64 = 2.5;

/// Channel names as the Estimator tab labels its Q and R rows.
pub const CHANNEL_NAMES: [&str; MEASUREMENT_DIM] = ["θ", "dθ/dt", "ψ", "dψ/dt"];
/// Display unit of each channel's innovation.
pub const CHANNEL_UNITS: [&str; MEASUREMENT_DIM] = ["°", "°/s", "°", "°/s"];

const GREEN_DARK: Color32 = Color32::from_rgb(0x7c, 0xe0, 0x7c);
const AMBER_DARK: Color32 = Color32::from_rgb(0xff, 0xc8, 0x50);
const GREEN_LIGHT: Color32 = Color32::from_rgb(0x1e, 0x8a, 0x1e);
const AMBER_LIGHT: Color32 = Color32::from_rgb(0xb0, 0x6a, 0x00);
const NIS_COLOR: Color32 = Color32::from_rgb(0x4f, 0x9d, 0xff);
const MEAN_COLOR: Color32 = Color32::from_rgb(0xff, 0x9f, 0x1c);
const BOUND_COLOR: Color32 = Color32::from_rgb(0xb0, 0xb0, 0xb0);

/// The colour of a verdict: green when consistent, amber otherwise (readable in either theme).
fn verdict_color(ui: &egui::Ui, v: Verdict) -> Color32 {
    let dark = ui.visuals().dark_mode;
    match (v, dark) {
        (Verdict::Consistent, true) => GREEN_DARK,
        (Verdict::Consistent, false) => GREEN_LIGHT,
        (_, true) => AMBER_DARK,
        (_, false) => AMBER_LIGHT,
    }
}

/// What to change, in the words of docs/consistency.md.
pub fn overall_hint(v: Verdict) -> &'static str {
    match v {
        Verdict::TooTight => {
            "S is smaller than the innovations show: the filter trusts its model (Q) or its \
             sensor (R) too much. Raise R (or Q)."
        }
        Verdict::TooLoose => {
            "S is larger than the innovations: the filter is more uncertain than it needs to \
             be, and slower. Lower R (or Q)."
        }
        Verdict::Consistent => "S matches the innovations: Q and R fit what the filter sees.",
    }
}

/// The hint for channel `i`, when there is something to say.
pub fn channel_hint(i: usize, c: &ChannelConsistency) -> Option<String> {
    let name = CHANNEL_NAMES[i];
    let not_white = c.lag1_autocorrelation > LAG1_NOT_WHITE;
    let heavy = c.outside_two_sigma > HEAVY_TAIL_FACTOR * consistency::expected_outside_two_sigma()
        && c.verdict == Verdict::Consistent;
    let lag = format!(
        "lag-1 {:+.2}: the innovations are not white (Q {name} too small, the model lags the \
         measurement, or a colored sensor error)",
        c.lag1_autocorrelation
    );
    match c.verdict {
        Verdict::TooTight if not_white => Some(format!("{name}: too tight; raise Q {name}; {lag}")),
        Verdict::TooTight => Some(format!("{name}: too tight; raise R {name} (or Q {name})")),
        Verdict::TooLoose => Some(format!("{name}: too loose; lower R {name} (or Q {name})")),
        Verdict::Consistent if not_white => Some(format!("{name}: {lag}")),
        Verdict::Consistent if heavy => Some(format!(
            "{name}: {:.1} % outside ±2σ with a consistent variance: heavy tails (outliers, \
             vibration bursts), not a wrong R",
            100.0 * c.outside_two_sigma
        )),
        Verdict::Consistent => None,
    }
}

/// The numbers the tab shows for one source (a live window or a whole recording).
#[derive(Debug, Clone, PartialEq)]
pub struct Summary {
    /// Updates judged.
    pub updates: usize,
    /// Time of the first and the last judged update [s].
    pub span_s: (f64, f64),
    /// Judged updates the gate refused.
    pub refused: usize,
    /// Mean NIS.
    pub mean_nis: f64,
    /// N the mean is judged as: min(updates, window).
    pub judged_over: usize,
    /// Bounds of an N-update mean NIS.
    pub mean_bounds: ChiSquareBounds,
    /// Bounds of one update's NIS (χ²(4)).
    pub nis_bounds: ChiSquareBounds,
    /// Share of updates whose NIS is outside [`Self::nis_bounds`].
    pub outside_fraction: f64,
    /// The overall verdict.
    pub verdict: Verdict,
    /// θ, dθ/dt, ψ, dψ/dt.
    pub channels: [ChannelConsistency; MEASUREMENT_DIM],
    /// The textbook bounds of the mean over all updates (recordings only).
    pub strict_bounds: Option<ChiSquareBounds>,
    /// Two-sided confidence of every bound.
    pub confidence: f64,
}

impl Summary {
    /// The numbers of a library report.
    pub fn from_report(r: &ConsistencyReport) -> Self {
        Self {
            updates: r.updates,
            span_s: span(&r.points),
            refused: r.refused,
            mean_nis: r.mean_nis,
            judged_over: r.judged_over,
            mean_bounds: r.mean_bounds,
            nis_bounds: r.nis_bounds,
            outside_fraction: r.outside_fraction,
            verdict: r.verdict,
            channels: r.channels,
            strict_bounds: Some(r.strict_mean_bounds),
            confidence: r.config.confidence,
        }
    }
}

fn span(points: &[UpdatePoint]) -> (f64, f64) {
    match (points.first(), points.last()) {
        (Some(a), Some(b)) => (a.t_s, b.t_s),
        _ => (0.0, 0.0),
    }
}

/// Decimated plot lines of one source.
#[derive(Debug, Clone, Default)]
struct Lines {
    nis: Vec<[f64; 2]>,
    mean: Vec<[f64; 2]>,
    mean_lo: Vec<[f64; 2]>,
    mean_hi: Vec<[f64; 2]>,
    innovation: [Vec<[f64; 2]>; MEASUREMENT_DIM],
    /// The 2√S_ii half-width of each channel's band: times and values [° or °/s].
    band_t: [Vec<f64>; MEASUREMENT_DIM],
    band: [Vec<f64>; MEASUREMENT_DIM],
}

impl Lines {
    /// Min/max-decimate `points` to [`COLUMNS`] columns (innovations in degrees).
    fn from_points(points: &[UpdatePoint]) -> Self {
        let t: Vec<f64> = points.iter().map(|p| p.t_s).collect();
        let mut out = Vec::new();
        // A slowly varying line (a bound, a band) collapses to a few points: half a pixel of
        // a ~100 px plot is 0.5 % of its span.
        let mut dec = |v: Vec<f32>, smooth: bool| -> Vec<[f64; 2]> {
            let eps = if smooth {
                0.005 * v.iter().fold(0.0f32, |m, x| m.max(x.abs()))
            } else {
                0.0
            };
            decimate_min_max(&t, &v, COLUMNS, eps, &mut out);
            out.clone()
        };
        let col = |f: &dyn Fn(&UpdatePoint) -> f64| -> Vec<f32> {
            points.iter().map(|p| f(p) as f32).collect()
        };
        let nis = dec(col(&|p| p.nis), false);
        let mean = dec(col(&|p| p.window_mean_nis), false);
        let mean_lo = dec(col(&|p| p.window_bounds.lo), true);
        let mean_hi = dec(col(&|p| p.window_bounds.hi), true);
        let innovation =
            std::array::from_fn(|i| dec(col(&|p| p.innovation[i].to_degrees()), false));
        let bands: [Vec<[f64; 2]>; MEASUREMENT_DIM] =
            std::array::from_fn(|i| dec(col(&|p| 2.0 * p.innovation_std[i].to_degrees()), true));
        Self {
            nis,
            mean,
            mean_lo,
            mean_hi,
            innovation,
            band_t: std::array::from_fn(|i| bands[i].iter().map(|p| p[0]).collect()),
            band: std::array::from_fn(|i| bands[i].iter().map(|p| p[1]).collect()),
        }
    }
}

/// One source's statistics and lines, ready to draw.
#[derive(Debug, Clone)]
struct View {
    summary: Summary,
    lines: Lines,
}

/// The live statistics: a monitor fed each received record once, its last points.
#[derive(Debug)]
struct Live {
    cfg: ConsistencyConfig,
    /// Run of the history these points belong to.
    run_id: u64,
    /// Time of the last record taken [s].
    last_t: f64,
    /// The estimator settings the points were produced with.
    estimator: Option<EstimatorSection>,
    /// When the statistics last restarted inside the run [s], and why.
    since_s: Option<(f64, &'static str)>,
    monitor: ConsistencyMonitor,
    points: Vec<UpdatePoint>,
    /// Points taken since the statistics restarted (drives the cache).
    taken: u64,
    /// `taken` when `view` was computed.
    view_at: Option<u64>,
    view: Option<View>,
    /// N and the mean NIS and per-channel bounds of an N-update mean.
    bounds: Option<(usize, ChiSquareBounds, ChiSquareBounds)>,
    /// A record the monitor refused (a non-finite value), shown until the next restart.
    error: Option<String>,
}

impl Live {
    fn new(cfg: ConsistencyConfig) -> Result<Self, ConsistencyError> {
        Ok(Self {
            monitor: ConsistencyMonitor::new(cfg)?,
            cfg,
            run_id: u64::MAX - 1,
            last_t: f64::NEG_INFINITY,
            estimator: None,
            since_s: None,
            points: Vec::new(),
            taken: 0,
            view_at: None,
            view: None,
            bounds: None,
            error: None,
        })
    }

    /// Forget the points; records up to `last_t` are not taken again.
    fn restart(&mut self, last_t: f64, since_s: Option<(f64, &'static str)>) {
        self.monitor.clear();
        self.points.clear();
        self.last_t = last_t;
        self.since_s = since_s;
        self.taken = 0;
        self.view_at = None;
        self.view = None;
        self.error = None;
    }

    /// Take the records the history received since the last call.
    fn update(&mut self, session: &Session) {
        let h = &session.history;
        if h.run_id() != self.run_id {
            self.run_id = h.run_id();
            self.restart(f64::NEG_INFINITY, None);
        }
        let est = &session.scenario.file.estimator;
        if self.estimator.as_ref() != Some(est) {
            // Judge the new settings alone; at first sight take what the history holds.
            let first = self.estimator.is_none();
            self.estimator = Some(est.clone());
            if !first {
                self.restart(h.end_s(), Some((h.end_s(), "estimator settings changed")));
            }
        }
        let recs = h.records();
        let from = recs.partition_point(|r| r.t_s <= self.last_t);
        for r in &recs[from..] {
            let Some(u) = &r.estimate.update else {
                continue;
            };
            match self.monitor.push(r.t_s, u) {
                Ok(Some(p)) => {
                    self.points.push(p);
                    self.taken += 1;
                }
                Ok(None) => {}
                Err(e) => self.error = Some(e.to_string()),
            }
        }
        if let Some(last) = recs.last() {
            self.last_t = self.last_t.max(last.t_s);
        }
        if self.points.len() > LIVE_UPDATES + LIVE_SLACK {
            self.points.drain(..self.points.len() - LIVE_UPDATES);
        }
        if self.view_at != Some(self.taken) {
            self.view_at = Some(self.taken);
            self.view = self.compute();
        }
    }

    /// The judged points: the last [`LIVE_UPDATES`].
    fn window(&self) -> &[UpdatePoint] {
        &self.points[self.points.len().saturating_sub(LIVE_UPDATES)..]
    }

    /// The statistics of [`Self::window`], as [`consistency::analyse`] computes them for the
    /// same updates; the χ² bounds of an N-update mean are computed once per N.
    fn compute(&mut self) -> Option<View> {
        let n = self.window().len();
        if n == 0 {
            return None;
        }
        let judged_over = n.min(self.cfg.window);
        let (mean_b, chan_b) = match self.bounds {
            Some((k, m, c)) if k == judged_over => (m, c),
            _ => {
                let conf = self.cfg.confidence;
                let m = mean_nis_bounds(MEASUREMENT_DIM, judged_over, conf);
                let c = mean_nis_bounds(1, judged_over, conf);
                match (m, c) {
                    (Ok(m), Ok(c)) => {
                        self.bounds = Some((judged_over, m, c));
                        (m, c)
                    }
                    (Err(e), _) | (_, Err(e)) => {
                        self.error = Some(e.to_string());
                        return None;
                    }
                }
            }
        };
        let pts = self.window();
        let nf = n as f64;
        let nis_b = self.monitor.nis_bounds();
        let mean_nis = pts.iter().map(|p| p.nis).sum::<f64>() / nf;
        let share =
            |f: &dyn Fn(&UpdatePoint) -> bool| pts.iter().filter(|p| f(p)).count() as f64 / nf;
        let above = share(&|p| p.nis > nis_b.hi);
        let below = share(&|p| p.nis < nis_b.lo);
        let summary = Summary {
            updates: n,
            span_s: span(pts),
            refused: pts.iter().filter(|p| !p.accepted).count(),
            mean_nis,
            judged_over,
            mean_bounds: mean_b,
            nis_bounds: nis_b,
            outside_fraction: above + below,
            verdict: mean_b.judge(mean_nis),
            channels: std::array::from_fn(|i| channel_consistency(pts, i, chan_b)),
            strict_bounds: None,
            confidence: self.cfg.confidence,
        };
        Some(View {
            summary,
            lines: Lines::from_points(pts),
        })
    }
}

/// Which estimator a recording source ran.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum RecSource {
    /// The filter as it ran when recorded (the file's innovation and NIS columns).
    Recorded(EstimatorKind),
    /// A re-estimation over the recording's raw sensors (Recording tab).
    Reestimated(EstimatorKind),
}

impl RecSource {
    fn label(&self) -> String {
        match self {
            Self::Recorded(k) => format!("recorded ({})", k.as_str()),
            Self::Reestimated(k) => format!("re-estimated ({})", k.as_str()),
        }
    }
}

/// Time and report of each update of a source, in order (what a job judges).
type Updates = Vec<(f64, UpdateReport)>;

/// One recording source, judged on a worker thread.
struct RecView {
    source: RecSource,
    /// Updates handed to the job (what identifies a re-estimation's result).
    len: usize,
    rx: Option<Receiver<Result<View, String>>>,
    result: Option<Result<View, String>>,
}

/// Judge `updates` of `source` (worker thread): the report, its numbers and its lines.
fn judge(
    source: RecSource,
    updates: &[(f64, UpdateReport)],
    cfg: &ConsistencyConfig,
) -> Result<View, String> {
    let kind = match source {
        RecSource::Recorded(k) | RecSource::Reestimated(k) => k,
    };
    if matches!(kind, EstimatorKind::Truth | EstimatorKind::Complementary) {
        return Err(no_updates_line(kind));
    }
    match consistency::analyse(updates.iter().map(|(t, u)| (*t, u)), cfg) {
        Ok(r) => Ok(View {
            summary: Summary::from_report(&r),
            lines: Lines::from_points(&r.points),
        }),
        Err(ConsistencyError::NoUpdates { skipped }) if skipped > 0 => Err(format!(
            "{skipped} updates without a NIS: the file predates the `est_nis_sigma2` column; \
             re-estimate it in the Recording tab to judge a filter"
        )),
        Err(ConsistencyError::NoUpdates { .. }) => Err(
            "no measurement update in the recording (no fresh IMU sample): nothing to judge".into(),
        ),
        Err(e) => Err(e.to_string()),
    }
}

/// The one line for an estimator without measurement updates.
fn no_updates_line(kind: EstimatorKind) -> String {
    format!(
        "`{}` makes no measurement updates: nothing to judge (kf, ekf and ukf have \
         innovations).",
        kind.as_str()
    )
}

/// The opened recording's sources.
struct Recorded {
    /// Run id of the replay's history (new for every opened recording).
    run_id: u64,
    views: Vec<RecView>,
}

impl Recorded {
    /// Start a job for every source not judged yet (a new re-estimation replaces its kind's).
    fn update(&mut self, session: &Session, cfg: ConsistencyConfig) {
        let Some(rp) = &session.replay else { return };
        let mut wanted: Vec<(RecSource, usize, Updates)> = Vec::new();
        let recorded = RecSource::Recorded(rp.session.scenario.file.estimator.kind);
        if !self.views.iter().any(|v| v.source == recorded) {
            let recs = rp.history.records();
            let ups = recs
                .iter()
                .filter_map(|r| r.estimate.update.map(|u| (r.t_s, u)))
                .collect();
            wanted.push((recorded, recs.len(), ups));
        }
        for o in &rp.overlays {
            let src = RecSource::Reestimated(o.kind);
            let len = o.output.estimates.len();
            if !self.views.iter().any(|v| v.source == src && v.len == len) {
                let ups = o.output.updates().map(|(t, u)| (t, *u)).collect();
                wanted.push((src, len, ups));
            }
        }
        for (source, len, ups) in wanted {
            let (tx, rx) = mpsc::channel();
            let spawned = std::thread::Builder::new()
                .name("dtras-consistency".into())
                .spawn(move || {
                    // The tab may have gone meanwhile; then nobody wants the result.
                    let _ = tx.send(judge(source, &ups, &cfg));
                });
            let (rx, result) = match spawned {
                Ok(_) => (Some(rx), None),
                Err(e) => (None, Some(Err(format!("cannot start the statistics: {e}")))),
            };
            let view = RecView {
                source,
                len,
                rx,
                result,
            };
            // A new re-estimation of a kind replaces the old in its place.
            match self.views.iter_mut().find(|v| v.source == source) {
                Some(v) => *v = view,
                None => self.views.push(view),
            }
        }
        for v in &mut self.views {
            if let Some(rx) = &v.rx {
                match rx.try_recv() {
                    Ok(r) => {
                        v.result = Some(r);
                        v.rx = None;
                    }
                    Err(TryRecvError::Empty) => {}
                    Err(TryRecvError::Disconnected) => {
                        v.result = Some(Err("the statistics thread failed".into()));
                        v.rx = None;
                    }
                }
            }
        }
    }

    fn busy(&self) -> bool {
        self.views.iter().any(|v| v.rx.is_some())
    }
}

/// What the tab shows.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Shown {
    Live,
    /// One of the recording's sources.
    Recording(RecSource),
}

/// The Consistency tab's state.
pub struct ConsistencyPanel {
    cfg: ConsistencyConfig,
    live: Result<Live, String>,
    recorded: Option<Recorded>,
    shown: Shown,
}

impl Default for ConsistencyPanel {
    fn default() -> Self {
        let cfg = ConsistencyConfig::default();
        Self {
            cfg,
            live: Live::new(cfg).map_err(|e| e.to_string()),
            recorded: None,
            shown: Shown::Live,
        }
    }
}

impl std::fmt::Debug for ConsistencyPanel {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ConsistencyPanel")
            .field("shown", &self.shown)
            .field("recording", &self.recorded.as_ref().map(|r| r.run_id))
            .finish_non_exhaustive()
    }
}

impl ConsistencyPanel {
    /// Follow the opened recording: a new one is judged and shown.
    fn update_recording(&mut self, session: &Session) {
        let Some(rp) = &session.replay else {
            self.recorded = None;
            self.shown = Shown::Live;
            return;
        };
        let run_id = rp.history.run_id();
        if self.recorded.as_ref().map(|r| r.run_id) != Some(run_id) {
            self.recorded = Some(Recorded {
                run_id,
                views: Vec::new(),
            });
            // The plots show the recording now; so does this tab.
            self.shown =
                Shown::Recording(RecSource::Recorded(rp.session.scenario.file.estimator.kind));
        }
        if let Some(r) = &mut self.recorded {
            r.update(session, self.cfg);
        }
    }

    fn live_ui(&mut self, ui: &mut egui::Ui, session: &mut Session) {
        let live = match &mut self.live {
            Ok(l) => l,
            Err(e) => {
                ui.colored_label(crate::app::fields::ERROR_COLOR, e.as_str());
                return;
            }
        };
        let kind = session.scenario.file.estimator.kind;
        #[cfg(feature = "hardware")]
        let source = if session.hardware.is_some() {
            "connected rig"
        } else {
            "simulated rig"
        };
        #[cfg(not(feature = "hardware"))]
        let source = "simulated rig";
        if matches!(kind, EstimatorKind::Truth | EstimatorKind::Complementary) {
            ui.label(format!("Live ({source}): {}", no_updates_line(kind)));
            return;
        }
        live.update(session);
        ui.horizontal_wrapped(|ui| {
            let span = live.view.as_ref().map_or("no update".to_string(), |v| {
                let (a, b) = v.summary.span_s;
                format!("{} updates over {:.1} s", v.summary.updates, b - a)
            });
            let since = live.since_s.map_or(String::new(), |(t, why)| {
                format!(", since t = {t:.1} s ({why})")
            });
            ui.label(format!(
                "Live ({source}, {}): {span}, the last {LIVE_UPDATES} at most{since}.",
                kind.as_str()
            ));
            if ui
                .small_button("Restart statistics")
                .on_hover_text("Judge only the updates from now on (e.g. after Reset filter)")
                .clicked()
            {
                let end = session.history.end_s();
                live.restart(end, Some((end, "statistics restarted")));
            }
        });
        if let Some(e) = &live.error {
            ui.colored_label(crate::app::fields::ERROR_COLOR, e.as_str());
        }
        match &live.view {
            Some(v) => view_ui(ui, "live", v),
            None => {
                ui.weak("No measurement update received yet.");
            }
        }
    }
}

impl Panel for ConsistencyPanel {
    fn name(&self) -> &'static str {
        "Consistency"
    }

    fn ui(&mut self, ui: &mut egui::Ui, session: &mut Session) {
        self.update_recording(session);
        ui.label(
            RichText::new(
                "Innovations y (measurement − prediction) against their predicted ±2σ = ±2√S_ii, \
                 and NIS = y' S^-1 y (normalised innovation squared) against its χ²(4) bounds: \
                 too high, Q/R too tight; too low, too loose (docs/consistency.md).",
            )
            .small()
            .weak(),
        );
        if let Some(rec) = &self.recorded {
            ui.horizontal_wrapped(|ui| {
                ui.label("show");
                ui.selectable_value(&mut self.shown, Shown::Live, "live");
                for v in &rec.views {
                    let text = match &v.result {
                        Some(Ok(view)) => format!(
                            "{}: {}",
                            v.source.label(),
                            view.summary.verdict.as_str().replace('_', " ")
                        ),
                        Some(Err(_)) => format!("{}: —", v.source.label()),
                        None => format!("{}: …", v.source.label()),
                    };
                    ui.selectable_value(&mut self.shown, Shown::Recording(v.source), text);
                }
            });
            if rec.busy() {
                ui.ctx().request_repaint();
            }
        }
        ui.separator();
        match self.shown {
            Shown::Live => self.live_ui(ui, session),
            Shown::Recording(src) => {
                let Some((k, v)) = self
                    .recorded
                    .as_ref()
                    .and_then(|r| r.views.iter().enumerate().find(|(_, v)| v.source == src))
                else {
                    self.shown = Shown::Live;
                    return;
                };
                let dir = session
                    .replay
                    .as_ref()
                    .map_or(String::new(), |r| r.session.dir.display().to_string());
                ui.label(format!(
                    "Recording {dir}, {}: every update of the recording.",
                    v.source.label()
                ));
                match &v.result {
                    None => {
                        ui.horizontal(|ui| {
                            ui.spinner();
                            ui.label("judging the recording…");
                        });
                    }
                    Some(Err(e)) => {
                        ui.label(e.as_str());
                    }
                    Some(Ok(view)) => view_ui(ui, &format!("rec{k}"), view),
                }
            }
        }
    }
}

/// The verdict, its numbers and hints, the channel table and the plots of one source.
fn view_ui(ui: &mut egui::Ui, id: &str, v: &View) {
    let s = &v.summary;
    let b = |x: &ChiSquareBounds| format!("[{:.2}, {:.2}]", x.lo, x.hi);
    ui.horizontal_wrapped(|ui| {
        ui.label("Overall:");
        ui.label(
            RichText::new(s.verdict.describe())
                .strong()
                .color(verdict_color(ui, s.verdict)),
        );
    });
    ui.label(format!(
        "mean NIS {:.2} (a {}-update mean's bounds {}; consistent: 4)",
        s.mean_nis,
        s.judged_over,
        b(&s.mean_bounds),
    ));
    ui.label(format!(
        "NIS outside {} (one update's bounds): {:.1} % (expected {:.0} %)",
        b(&s.nis_bounds),
        100.0 * s.outside_fraction,
        100.0 * (1.0 - s.confidence),
    ));
    if let Some(strict) = &s.strict_bounds {
        ui.label(
            RichText::new(format!(
                "strict bounds of the mean over all {} updates {}: {}",
                s.updates,
                b(strict),
                match (strict.contains(s.mean_nis), s.verdict) {
                    (true, _) => "inside",
                    // Why the verdict uses a window's bounds (docs/consistency.md).
                    (false, Verdict::Consistent) => {
                        "outside, as usual for a real filter (its innovations are correlated in \
                         time)"
                    }
                    (false, _) => "outside",
                }
            ))
            .small(),
        );
    }
    if s.refused > 0 {
        ui.label(RichText::new(format!("{} of them refused by the gate", s.refused)).small());
    }
    ui.label(RichText::new(overall_hint(s.verdict)).color(verdict_color(ui, s.verdict)));
    ui.add_space(4.0);
    egui::Grid::new(("consistency_channels", id))
        .striped(true)
        .num_columns(6)
        .show(ui, |ui| {
            for h in [
                "channel",
                "mean (y/σ)²",
                "bounds",
                "outside ±2σ",
                "lag-1",
                "verdict",
            ] {
                ui.strong(h);
            }
            ui.end_row();
            for (i, c) in s.channels.iter().enumerate() {
                ui.label(format!("{} [{}]", CHANNEL_NAMES[i], CHANNEL_UNITS[i]));
                ui.label(format!("{:.3}", c.mean_normalised_sq));
                ui.label(b(&c.bounds));
                ui.label(format!("{:.1} %", 100.0 * c.outside_two_sigma));
                ui.label(format!("{:+.2}", c.lag1_autocorrelation));
                ui.label(
                    RichText::new(c.verdict.as_str().replace('_', " "))
                        .color(verdict_color(ui, c.verdict)),
                );
                ui.end_row();
            }
        });
    for (i, c) in s.channels.iter().enumerate() {
        if let Some(h) = channel_hint(i, c) {
            ui.label(RichText::new(h).small().color(verdict_color(ui, c.verdict)));
        }
    }
    ui.label(
        RichText::new(format!(
            "consistent: mean (y/σ)² near 1, {:.1} % outside ±2σ, lag-1 near 0",
            100.0 * consistency::expected_outside_two_sigma()
        ))
        .small()
        .weak(),
    );
    ui.add_space(4.0);
    plots_ui(ui, id, v);
}

/// The NIS plot and the four innovation plots, their x axes linked.
fn plots_ui(ui: &mut egui::Ui, id: &str, v: &View) {
    let l = &v.lines;
    let s = &v.summary;
    let link = egui::Id::unique(("consistency_x", id));
    let x_fmt = |m: egui_plot::GridMark, _: &std::ops::RangeInclusive<f64>| {
        let decimals = usize::from(m.step_size < 1.0);
        format!("{:.*} s", decimals, m.value)
    };
    let small_plot = |name: &str| {
        Plot::new(("consistency", id, name.to_string()))
            .link_axis(link, [true, false])
            .allow_drag(false)
            .allow_zoom(false)
            .allow_scroll(false)
            .allow_boxed_zoom(false)
            .y_axis_min_width(36.0)
            // Steps of 5^k, not 10^k: a ±0.3° band or a 6 s recording on a small plot still
            // gets labelled ticks.
            .x_grid_spacer(egui_plot::log_grid_spacer(5))
            .y_grid_spacer(egui_plot::log_grid_spacer(5))
            .x_axis_formatter(x_fmt)
    };
    ui.small("NIS per update (blue), its window mean (orange) and their 95 % bounds (grey)");
    small_plot("nis")
        .height(170.0)
        .y_axis_label("NIS")
        .include_y(0.0)
        .show(ui, |p| {
            let dash = LineStyle::dashed_loose();
            p.hline(
                HLine::new("χ²(4) bounds", s.nis_bounds.lo)
                    .color(BOUND_COLOR)
                    .style(dash),
            );
            p.hline(
                HLine::new("χ²(4) bounds", s.nis_bounds.hi)
                    .color(BOUND_COLOR)
                    .style(dash),
            );
            p.line(Line::new("NIS", l.nis.clone()).color(NIS_COLOR).width(1.0));
            p.line(
                Line::new("window mean bounds", l.mean_lo.clone())
                    .color(MEAN_COLOR)
                    .style(LineStyle::dotted_dense())
                    .width(1.0),
            );
            p.line(
                Line::new("window mean bounds", l.mean_hi.clone())
                    .color(MEAN_COLOR)
                    .style(LineStyle::dotted_dense())
                    .width(1.0),
            );
            p.line(
                Line::new("window mean NIS", l.mean.clone())
                    .color(MEAN_COLOR)
                    .width(2.0),
            );
        });
    ui.small("innovation y (blue) and its predicted ±2σ = ±2√S_ii band (grey)");
    let w = ((ui.available_width() - ui.spacing().item_spacing.x) / 2.0).max(120.0);
    for row in [[0, 1], [2, 3]] {
        ui.horizontal(|ui| {
            for i in row {
                let unit = CHANNEL_UNITS[i];
                small_plot(CHANNEL_NAMES[i])
                    .width(w)
                    .height(140.0)
                    .y_axis_label(format!("y {} [{unit}]", CHANNEL_NAMES[i]))
                    .show(ui, |p| {
                        let hi = &l.band[i];
                        let lo: Vec<f64> = hi.iter().map(|v| -v).collect();
                        if !hi.is_empty() {
                            p.add(
                                FilledArea::new("±2σ", &l.band_t[i], &lo, hi)
                                    .fill_color(BOUND_COLOR.gamma_multiply(0.15)),
                            );
                            // The fill does not count for the automatic bounds; its edges do.
                            for sign in [1.0, -1.0] {
                                let edge: Vec<[f64; 2]> = l.band_t[i]
                                    .iter()
                                    .zip(hi)
                                    .map(|(t, v)| [*t, sign * v])
                                    .collect();
                                p.line(Line::new("±2σ", edge).color(BOUND_COLOR).width(1.0));
                            }
                        }
                        p.line(
                            Line::new(format!("y {}", CHANNEL_NAMES[i]), l.innovation[i].clone())
                                .color(NIS_COLOR)
                                .width(1.0),
                        );
                    });
            }
        });
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn channel(mean_sq: f64, outside: f64, lag1: f64) -> ChannelConsistency {
        let bounds = mean_nis_bounds(1, 100, 0.95).expect("bounds");
        ChannelConsistency {
            mean_normalised_sq: mean_sq,
            bounds,
            outside_two_sigma: outside,
            rms_innovation: 0.0,
            rms_predicted_std: 0.0,
            lag1_autocorrelation: lag1,
            verdict: bounds.judge(mean_sq),
        }
    }

    #[test]
    fn each_channel_hint_names_the_entry_to_change() {
        assert_eq!(
            channel_hint(1, &channel(9.0, 0.4, 0.1)).as_deref(),
            Some("dθ/dt: too tight; raise R dθ/dt (or Q dθ/dt)")
        );
        assert_eq!(
            channel_hint(2, &channel(0.1, 0.0, 0.1)).as_deref(),
            Some("ψ: too loose; lower R ψ (or Q ψ)")
        );
        let lagging = channel_hint(0, &channel(5.0, 0.3, 0.9)).expect("a hint");
        assert!(
            lagging.starts_with("θ: too tight; raise Q θ; lag-1 +0.90"),
            "{lagging}"
        );
        let heavy = channel_hint(3, &channel(1.0, 0.2, 0.0)).expect("a hint");
        assert!(heavy.contains("heavy tails"), "{heavy}");
        assert_eq!(channel_hint(0, &channel(1.0, 0.045, 0.0)), None);
    }

    #[test]
    fn the_lines_stay_within_two_points_per_column_whatever_the_window() {
        let points: Vec<UpdatePoint> = (0..5000)
            .map(|k| {
                let t = f64::from(k) / 110.0;
                UpdatePoint {
                    t_s: t,
                    nis: (t * 7.0).sin().abs() * 8.0,
                    window_mean_nis: 4.0,
                    window_len: 100,
                    window_bounds: ChiSquareBounds { lo: 3.46, hi: 4.57 },
                    innovation: [(t * 13.0).sin() * 1e-3; MEASUREMENT_DIM],
                    innovation_std: [2e-3; MEASUREMENT_DIM],
                    accepted: true,
                }
            })
            .collect();
        let l = Lines::from_points(&points);
        assert!(l.nis.len() <= 2 * COLUMNS && l.nis.len() > COLUMNS / 2);
        assert!(l.innovation.iter().all(|v| v.len() <= 2 * COLUMNS));
        // Constant lines collapse to one point per column at most.
        assert!(l.band.iter().all(|b| b.len() <= COLUMNS));
        assert!((l.band[0][0] - 2.0 * 2e-3f64.to_degrees()).abs() < 1e-5);
        assert!(l.mean_lo.len() <= COLUMNS);
    }
}
