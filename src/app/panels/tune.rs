//! Tune tab (issue 14 item 4, the panel): the auto-tuner of `experiments::tune` on the
//! session's scenario, run on a worker thread so the live loop and the GUI keep going. It
//! shows progress (evaluations, the best cost so far and its gains), then the result: the
//! gains before and after, the share of fresh parameter draws on which the tuned gains cost
//! less, and the before/after step responses on the nominal model. "Apply" sends the tuned
//! gains to the running controller (on a connected rig only after a confirmation), and the
//! gains in force before stay one click away ("Restore").
//!
//! Must not: tune or simulate on the GUI thread, or change gains without the user's click.

use crate::app::panel::Panel;
use crate::app::session::Session;
use crate::control::{ControllerKind, ControllerSection};
use crate::experiments::tune::{self, TuneProgress, TuneResult, TuneSpec};
use crate::scenario::Scenario;
use egui_plot::{Legend, Line, LineStyle, Plot};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{self, Receiver};
use std::sync::Arc;

/// Controllers with gains to tune, in menu order.
const KINDS: [ControllerKind; 4] = [
    ControllerKind::Cfsf,
    ControllerKind::Pid,
    ControllerKind::Lqr,
    ControllerKind::Fuzzy,
];

/// Step responses of the nominal model: (pitch θ [°], yaw ψ [°]) against t [s].
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Responses {
    /// Pitch.
    pub pitch: Vec<[f64; 2]>,
    /// Yaw.
    pub yaw: Vec<[f64; 2]>,
}

/// A finished search.
#[derive(Debug, Clone)]
pub struct Finished {
    /// What the tuner found.
    pub result: TuneResult,
    /// The controller section with the tuned gains.
    pub tuned: ControllerSection,
    /// Responses with the scenario's gains.
    pub before: Responses,
    /// Responses with the tuned gains.
    pub after: Responses,
}

enum Msg {
    Progress(TuneProgress),
    Done(Box<Result<Finished, String>>),
}

struct Job {
    rx: Receiver<Msg>,
    cancel: Arc<AtomicBool>,
    progress: Option<TuneProgress>,
}

/// The Tune tab's state.
pub struct TunePanel {
    /// Controller to tune.
    pub kind: ControllerKind,
    /// Monte-Carlo draws per evaluation.
    pub draws: usize,
    /// Parameter spread of the draws [± %].
    pub spread_pct: f64,
    /// Most Nelder–Mead iterations.
    pub max_iters: u64,
    job: Option<Job>,
    finished: Option<Finished>,
    /// The controller settings in force before the last Apply.
    previous: Option<ControllerSection>,
    /// Apply on the rig waits for this confirmation.
    confirm_rig: bool,
    error: Option<String>,
}

impl Default for TunePanel {
    fn default() -> Self {
        Self {
            kind: ControllerKind::Cfsf,
            draws: 20,
            spread_pct: 10.0,
            max_iters: 60,
            job: None,
            finished: None,
            previous: None,
            confirm_rig: false,
            error: None,
        }
    }
}

impl std::fmt::Debug for TunePanel {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("TunePanel")
            .field("kind", &self.kind)
            .field("running", &self.job.is_some())
            .finish()
    }
}

fn responses(sc: &Scenario) -> Result<Responses, String> {
    let recs = crate::experiments::run(sc, || sc.file.name.clone()).map_err(|e| e.to_string())?;
    // Every 10th record is plenty for a panel plot.
    let pick = |f: fn(&crate::sim::LoopRecord) -> f64| {
        recs.iter()
            .step_by(10)
            .map(|r| [r.t_s, f(r).to_degrees()])
            .collect()
    };
    Ok(Responses {
        pitch: pick(|r| r.truth.theta_rad),
        yaw: pick(|r| r.truth.psi_rad),
    })
}

/// The search and the before/after runs, on the worker thread.
fn run_job(
    base: Scenario,
    spec: TuneSpec,
    cancel: &AtomicBool,
    tx: &mpsc::Sender<Msg>,
) -> Result<Finished, String> {
    let progress = |p: &TuneProgress| {
        let _ = tx.send(Msg::Progress(p.clone()));
    };
    let pool = super::background_pool()?;
    let result = pool
        .install(|| tune::tune_with_progress(&base, &spec, &progress, cancel))
        .map_err(|e| e.to_string())?;
    let mut before = base.clone();
    before.file.controller.kind = spec.controller;
    let after =
        tune::with_gains(&before, &result.paths, &result.tuned).map_err(|e| e.to_string())?;
    Ok(Finished {
        tuned: after.file.controller.clone(),
        before: responses(&before)?,
        after: responses(&after)?,
        result,
    })
}

impl TunePanel {
    /// Whether a search is running.
    pub fn running(&self) -> bool {
        self.job.is_some()
    }

    /// The last finished search.
    pub fn finished(&self) -> Option<&Finished> {
        self.finished.as_ref()
    }

    fn start(&mut self, session: &Session) {
        let spec = TuneSpec {
            controller: self.kind,
            draws: self.draws.max(1),
            spread_pct: self.spread_pct,
            seed: session.scenario.file.seed,
            max_iters: self.max_iters.max(1),
            fresh_draws: self.draws.max(1) * 2,
        };
        let base = session.scenario.clone();
        let (tx, rx) = mpsc::channel();
        let cancel = Arc::new(AtomicBool::new(false));
        let c = cancel.clone();
        std::thread::spawn(move || {
            let r = run_job(base, spec, &c, &tx);
            let _ = tx.send(Msg::Done(Box::new(r)));
        });
        self.job = Some(Job {
            rx,
            cancel,
            progress: None,
        });
        self.finished = None;
        self.error = None;
    }

    fn poll(&mut self) {
        let Some(job) = &mut self.job else { return };
        let mut done = None;
        while let Ok(m) = job.rx.try_recv() {
            match m {
                Msg::Progress(p) => job.progress = Some(p),
                Msg::Done(r) => done = Some(*r),
            }
        }
        if let Some(r) = done {
            self.job = None;
            match r {
                Ok(f) => self.finished = Some(f),
                Err(e) => self.error = Some(e),
            }
        }
    }

    fn apply(&mut self, session: &mut Session, next: ControllerSection) {
        let before = session.scenario.file.controller.clone();
        match session.apply_controller(next) {
            Ok(()) => {
                self.previous = Some(before);
                self.error = None;
                session.info("tuned gains applied (Restore brings the previous ones back)");
            }
            Err(e) => self.error = Some(format!("not applied: {e}")),
        }
    }

    fn settings_ui(&mut self, ui: &mut egui::Ui, running: bool) {
        ui.add_enabled_ui(!running, |ui| {
            egui::Grid::new("tune_settings")
                .num_columns(2)
                .show(ui, |ui| {
                    ui.label("controller");
                    egui::ComboBox::from_id_salt("tune_kind")
                        .selected_text(self.kind.as_str())
                        .show_ui(ui, |ui| {
                            for k in KINDS {
                                ui.selectable_value(&mut self.kind, k, k.as_str());
                            }
                        });
                    ui.end_row();
                    ui.label("draws per evaluation");
                    ui.name_inputs("tune draws", |ui| {
                        ui.add(egui::DragValue::new(&mut self.draws).range(1..=200))
                    })
                    .on_hover_text("Monte-Carlo parameter draws each gain set is run on");
                    ui.end_row();
                    ui.label("parameter spread [± %]");
                    ui.name_inputs("tune spread", |ui| {
                        ui.add(
                            egui::DragValue::new(&mut self.spread_pct)
                                .range(0.0..=50.0)
                                .speed(0.5),
                        )
                    });
                    ui.end_row();
                    ui.label("iterations (most)");
                    ui.name_inputs("tune iterations", |ui| {
                        ui.add(egui::DragValue::new(&mut self.max_iters).range(1..=1000))
                    });
                    ui.end_row();
                });
        });
    }
}

fn gains_grid(ui: &mut egui::Ui, r: &TuneResult, best: Option<&[f64]>) {
    egui::Grid::new("tune_gains")
        .striped(true)
        .num_columns(3)
        .show(ui, |ui| {
            ui.strong("gain");
            ui.strong("scenario");
            ui.strong(if best.is_some() {
                "best so far"
            } else {
                "tuned"
            });
            ui.end_row();
            let tuned = best.unwrap_or(&r.tuned);
            for ((p, a), b) in r.paths.iter().zip(&r.initial).zip(tuned) {
                ui.label(p.strip_prefix("controller.").unwrap_or(p));
                ui.label(format!("{a:.4}"));
                ui.label(format!("{b:.4}"));
                ui.end_row();
            }
        });
}

impl Panel for TunePanel {
    fn name(&self) -> &'static str {
        "Tune"
    }

    fn ui(&mut self, ui: &mut egui::Ui, session: &mut Session) {
        self.poll();
        let running = self.job.is_some();
        ui.label(
            egui::RichText::new(
                "Nelder–Mead on the gains, cost = ISE, overshoot, settling, effort and time at \
                 the duty ceiling relative to the scenario's gains, averaged over Monte-Carlo \
                 draws of the model parameters (docs/tuning.md).",
            )
            .small()
            .weak(),
        );
        self.settings_ui(ui, running);
        ui.horizontal(|ui| {
            if !running && ui.button("Start tuning").clicked() {
                self.start(session);
            }
            if let Some(job) = &self.job {
                ui.spinner();
                if ui.button("Cancel").clicked() {
                    job.cancel.store(true, Ordering::Relaxed);
                }
                match &job.progress {
                    Some(p) => ui.label(format!(
                        "{} evaluations · best cost {:.3}",
                        p.evaluations, p.best_cost
                    )),
                    None => ui.label("measuring the scenario's gains…"),
                };
                ui.ctx().request_repaint();
            }
        });
        if let Some(e) = &self.error {
            ui.colored_label(crate::app::fields::ERROR_COLOR, e);
        }
        if let (Some(job), None) = (&self.job, &self.finished) {
            if let Some(p) = &job.progress {
                let paths = tune::gain_paths(self.kind);
                ui.label("best so far:");
                for (path, g) in paths.iter().zip(&p.best_gains) {
                    ui.monospace(format!(
                        "{} = {g:.4}",
                        path.strip_prefix("controller.").unwrap_or(path)
                    ));
                }
            }
        }
        let Some(f) = self.finished.clone() else {
            return;
        };
        let r = &f.result;
        ui.separator();
        ui.label(format!(
            "cost {:.3} with the scenario's gains, {:.3} tuned, after {} evaluations; the tuned \
             gains cost less on {:.0} % of {} fresh draws",
            r.cost_initial,
            r.cost_tuned,
            r.evaluations,
            100.0 * r.fresh_beaten_share,
            r.fresh_draws
        ));
        gains_grid(ui, r, None);
        let on_rig = {
            #[cfg(feature = "hardware")]
            {
                session.hardware.is_some()
            }
            #[cfg(not(feature = "hardware"))]
            {
                false
            }
        };
        ui.horizontal(|ui| {
            if ui
                .button("Apply tuned gains")
                .on_hover_text("Send them to the running controller (asks first on the rig)")
                .clicked()
            {
                if on_rig {
                    self.confirm_rig = true;
                } else {
                    self.apply(session, f.tuned.clone());
                }
            }
            if let Some(prev) = self.previous.clone() {
                if ui
                    .button("Restore previous gains")
                    .on_hover_text("The controller settings in force before Apply")
                    .clicked()
                {
                    match session.apply_controller(prev) {
                        Ok(()) => {
                            self.previous = None;
                            session.info("previous gains restored");
                        }
                        Err(e) => self.error = Some(e),
                    }
                }
            }
        });
        if self.confirm_rig {
            egui::Modal::new(egui::Id::unique("tune_confirm_rig")).show(ui.ctx(), |ui| {
                ui.heading("Apply tuned gains to the rig?");
                ui.label(
                    "The gains were tuned on the model. The rig applies them while disarmed, or \
                     at once when live apply is on (Source tab). The previous gains stay one \
                     click away (Restore).",
                );
                ui.horizontal(|ui| {
                    if ui.button("Apply to the rig").clicked() {
                        self.confirm_rig = false;
                        self.apply(session, f.tuned.clone());
                    }
                    if ui.button("Cancel").clicked() {
                        self.confirm_rig = false;
                    }
                });
            });
        }
        for (title, a, b) in [
            ("pitch θ [°]", &f.before.pitch, &f.after.pitch),
            ("yaw ψ [°]", &f.before.yaw, &f.after.yaw),
        ] {
            Plot::new(("tune_overlay", title))
                .height(150.0)
                .legend(Legend::default().position(egui_plot::Corner::RightBottom))
                .x_axis_label("t [s]")
                .y_axis_label(title)
                .show(ui, |p| {
                    p.line(
                        Line::new("before (scenario's gains)", a.clone())
                            .style(LineStyle::dashed_loose())
                            .width(1.2),
                    );
                    p.line(Line::new("after (tuned)", b.clone()).width(1.8));
                });
        }
    }
}
