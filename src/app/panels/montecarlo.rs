//! Monte-Carlo tab (issue 14 item 6, the panel): the session's scenario run over random draws
//! of its model parameters (`experiments::montecarlo`, the same draws as `dtras montecarlo`),
//! on a worker thread, with progress; then a histogram of every step metric
//! (`figures::histogram`) and its median, and the share of failed runs.
//!
//! Must not: simulate on the GUI thread, or define a metric.

use crate::app::panel::Panel;
use crate::app::session::Session;
use crate::experiments::montecarlo::{self, MonteCarloSpec, DEFAULT_PARAMS};
use crate::experiments::sweep;
use crate::figures::{histogram::histograms, Figure};
use egui_plot::{Line, LineStyle, Plot};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::mpsc::{self, Receiver};
use std::sync::Arc;

/// Bins per histogram.
const BINS: usize = 20;

/// A finished batch.
#[derive(Debug, Clone)]
pub struct Batch {
    /// Draws run.
    pub draws: usize,
    /// Draws whose run failed.
    pub failed: usize,
    /// One histogram per metric with at least two finite values.
    pub figure: Figure,
}

struct Job {
    rx: Receiver<Result<Batch, String>>,
    done: Arc<AtomicUsize>,
    total: usize,
    cancel: Arc<AtomicBool>,
}

/// The Monte-Carlo tab's state.
pub struct MonteCarloPanel {
    /// Draws.
    pub draws: usize,
    /// Spread of each drawn parameter [± %].
    pub spread_pct: f64,
    /// Which parameters are drawn.
    pub params: Vec<(String, bool)>,
    job: Option<Job>,
    batch: Option<Batch>,
    error: Option<String>,
}

impl Default for MonteCarloPanel {
    fn default() -> Self {
        Self {
            draws: 200,
            spread_pct: 10.0,
            params: DEFAULT_PARAMS
                .iter()
                .map(|p| ((*p).to_string(), true))
                .collect(),
            job: None,
            batch: None,
            error: None,
        }
    }
}

impl std::fmt::Debug for MonteCarloPanel {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("MonteCarloPanel")
            .field("draws", &self.draws)
            .field("running", &self.job.is_some())
            .finish()
    }
}

/// Run the batch (worker thread): every draw, its metrics, the histograms.
fn run_batch(
    base: &crate::scenario::Scenario,
    spec: &MonteCarloSpec,
    done: &AtomicUsize,
    cancel: &AtomicBool,
) -> Result<Batch, String> {
    let plan = montecarlo::plan(base, spec).map_err(|e| e.to_string())?;
    let scenarios = sweep::variants(base, &plan);
    let pool = super::background_pool()?;
    // As `sweep::run_all`, but a cancelled batch skips the runs it has not started.
    let rows: Vec<sweep::SweepRow> = pool.install(|| {
        use rayon::prelude::*;
        scenarios
            .par_iter()
            .map(|sc| {
                if cancel.load(Ordering::Relaxed) {
                    return Err("cancelled".to_string());
                }
                let r = match sc {
                    Ok(sc) => sweep::metrics_row(sc).map_err(|e| e.to_string()),
                    Err(e) => Err(e.clone()),
                };
                done.fetch_add(1, Ordering::Relaxed);
                r
            })
            .collect()
    });
    if cancel.load(Ordering::Relaxed) {
        return Err("cancelled".into());
    }
    let failed = rows.iter().filter(|r| r.is_err()).count();
    let columns = sweep::metric_columns(&rows);
    let figure = histograms(
        "montecarlo",
        &format!(
            "{} draws of {} ± {} %",
            rows.len(),
            spec.params.join(", "),
            spec.spread_pct
        ),
        &columns,
        BINS,
    );
    Ok(Batch {
        draws: rows.len(),
        failed,
        figure,
    })
}

impl MonteCarloPanel {
    /// The last finished batch.
    pub fn batch(&self) -> Option<&Batch> {
        self.batch.as_ref()
    }

    fn start(&mut self, session: &Session) {
        let spec = MonteCarloSpec {
            draws: self.draws.max(1),
            spread_pct: self.spread_pct,
            params: self
                .params
                .iter()
                .filter(|(_, on)| *on)
                .map(|(p, _)| p.clone())
                .collect(),
            seed: session.scenario.file.seed,
        };
        let base = session.scenario.clone();
        let (tx, rx) = mpsc::channel();
        let done = Arc::new(AtomicUsize::new(0));
        let cancel = Arc::new(AtomicBool::new(false));
        let (d, c) = (done.clone(), cancel.clone());
        std::thread::spawn(move || {
            let _ = tx.send(run_batch(&base, &spec, &d, &c));
        });
        self.job = Some(Job {
            rx,
            done,
            total: self.draws.max(1),
            cancel,
        });
        self.error = None;
    }

    fn poll(&mut self) {
        let Some(job) = &self.job else { return };
        if let Ok(r) = job.rx.try_recv() {
            self.job = None;
            match r {
                Ok(b) => self.batch = Some(b),
                Err(e) => self.error = Some(e),
            }
        }
    }
}

impl Panel for MonteCarloPanel {
    fn name(&self) -> &'static str {
        "Monte-Carlo"
    }

    fn ui(&mut self, ui: &mut egui::Ui, session: &mut Session) {
        self.poll();
        let running = self.job.is_some();
        ui.label(
            egui::RichText::new(
                "Each draw scales the chosen parameters by factors from 1 ± spread and runs the \
                 scenario with its own seed (as `dtras montecarlo`).",
            )
            .small()
            .weak(),
        );
        ui.add_enabled_ui(!running, |ui| {
            ui.horizontal(|ui| {
                ui.label("draws");
                ui.name_inputs("monte-carlo draws", |ui| {
                    ui.add(egui::DragValue::new(&mut self.draws).range(2..=100_000))
                });
                ui.label("spread [± %]");
                ui.name_inputs("monte-carlo spread", |ui| {
                    ui.add(
                        egui::DragValue::new(&mut self.spread_pct)
                            .range(0.5..=50.0)
                            .speed(0.5),
                    )
                });
            });
            ui.horizontal_wrapped(|ui| {
                ui.label("parameters");
                for (p, on) in &mut self.params {
                    ui.checkbox(on, p.as_str());
                }
            });
        });
        ui.horizontal(|ui| {
            let any = self.params.iter().any(|(_, on)| *on);
            if !running
                && ui
                    .add_enabled(any, egui::Button::new("Run draws"))
                    .clicked()
            {
                self.start(session);
            }
            if let Some(job) = &self.job {
                let n = job.done.load(Ordering::Relaxed);
                ui.add(
                    egui::ProgressBar::new(n as f32 / job.total as f32)
                        .desired_width(180.0)
                        .text(format!("{n} / {}", job.total)),
                );
                if ui.button("Cancel").clicked() {
                    job.cancel.store(true, Ordering::Relaxed);
                }
                ui.ctx().request_repaint();
            }
        });
        if let Some(e) = &self.error {
            ui.colored_label(crate::app::fields::ERROR_COLOR, e);
        }
        let Some(b) = &self.batch else { return };
        ui.label(format!(
            "{} draws, {} failed — {}",
            b.draws, b.failed, b.figure.title
        ));
        let w = ((ui.available_width() - 8.0) / 2.0).max(120.0);
        for row in b.figure.panels.chunks(2) {
            ui.horizontal(|ui| {
                for p in row {
                    ui.vertical(|ui| {
                        ui.set_width(w);
                        let median = p.series.get(1).map_or("", |s| s.name.as_str());
                        ui.small(format!("{} · {median}", p.title));
                        Plot::new(("mc_hist", p.title.as_str()))
                            .width(w)
                            .height(110.0)
                            .show_y(false)
                            .show(ui, |pl| {
                                for (k, s) in p.series.iter().enumerate() {
                                    let mut line =
                                        Line::new(s.name.clone(), s.points.clone()).width(1.5);
                                    if k > 0 {
                                        line = line.style(LineStyle::dashed_loose());
                                    }
                                    pl.line(line);
                                }
                            });
                    });
                }
            });
        }
    }
}
