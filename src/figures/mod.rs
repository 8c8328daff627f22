//! The thesis figures of SPEC §9 as data: each [`Figure`] is a title and panels of named
//! series with labelled axes, computed by running the program's own scenarios, identification
//! and tables. The render layer draws them with the app's plot widgets (`dtras figures`).
//!
//! [`FIGURES`] is the registry: one entry (id, title, function) per figure; the functions
//! live in `identification.rs` (chapter 3 tables), `estimation.rs` (Fig. 3.19–3.23) and
//! `control.rs` (chapter 5).
//!
//! Must not: draw.

pub mod bode;
mod control;
mod estimation;
pub mod fidelity;
mod fuzzy;
pub mod histogram;
mod identification;
mod imu;

use crate::control::ControllerKind;
use crate::error::FileError;
use crate::estimation::EstimatorKind;
use crate::experiments::thesis_tables::controller_variants;
use crate::scenario::Scenario;
use crate::sim::{run_scenario, LoopRecord};
use rayon::prelude::*;
use std::path::PathBuf;

/// How a series is drawn.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Style {
    /// Solid line.
    Line,
    /// Dashed line (references).
    Dashed,
    /// Markers only (measurements).
    Points,
}

/// One named series of (x, y) points.
#[derive(Debug, Clone, PartialEq)]
pub struct Series {
    /// Legend name.
    pub name: String,
    /// Points.
    pub points: Vec<[f64; 2]>,
    /// Drawing style.
    pub style: Style,
}

/// One plot with labelled axes.
#[derive(Debug, Clone, PartialEq)]
pub struct Panel {
    /// Panel title.
    pub title: String,
    /// x-axis label with unit.
    pub x_label: String,
    /// y-axis label with unit.
    pub y_label: String,
    /// Series.
    pub series: Vec<Series>,
    /// The x values are log₁₀ of the quantity in `x_label` (a Bode plot's frequency): the
    /// renderers label the ticks 10^x.
    pub x_log10: bool,
}

/// A figure: file id, thesis-style title, panels stacked vertically.
#[derive(Debug, Clone, PartialEq)]
pub struct Figure {
    /// File stem, e.g. `fig_5_01_pitch_steps`.
    pub id: String,
    /// Title, e.g. `Figure 5.1–5.2: pitch step responses`.
    pub title: String,
    /// Panels.
    pub panels: Vec<Panel>,
}

impl Figure {
    /// The figure's data in long CSV form: `panel,series,x,y` (for users who replot elsewhere).
    pub fn to_csv(&self) -> String {
        let mut out = String::from("panel,series,x,y\n");
        let q = |s: &str| {
            if s.contains(',') || s.contains('"') {
                format!("\"{}\"", s.replace('"', "\"\""))
            } else {
                s.to_string()
            }
        };
        for p in &self.panels {
            for s in &p.series {
                for [x, y] in &s.points {
                    out.push_str(&format!("{},{},{x},{y}\n", q(&p.title), q(&s.name)));
                }
            }
        }
        out
    }
}

/// Errors building a figure.
#[derive(Debug, thiserror::Error)]
pub enum FigureError {
    /// A scenario, parameter file or table failed to load (or a table to fit).
    #[error(transparent)]
    File(#[from] FileError),
    /// A simulation failed to build.
    #[error(transparent)]
    Sim(#[from] crate::sim::SimError),
    /// A Table 5.1/5.2 experiment failed (the fidelity page).
    #[error(transparent)]
    Experiment(#[from] crate::experiments::ExperimentError),
    /// A scenario's IMU calibration has no inverse.
    #[error("scenario {scenario}: the IMU calibration is singular")]
    SingularCalibration {
        /// The scenario file.
        scenario: String,
    },
    /// No figure has this id.
    #[error("unknown figure `{id}` (known: {})", FIGURE_IDS.join(", "))]
    Unknown {
        /// The id asked for.
        id: String,
    },
}

/// One registered figure: its file id, its thesis-style title and the function that computes
/// its panels.
#[derive(Debug, Clone, Copy)]
pub struct FigureSpec {
    /// File stem, e.g. `fig_5_01_04_steps`.
    pub id: &'static str,
    /// Title, e.g. `Figures 5.1–5.4: step responses, EKF in the loop`.
    pub title: &'static str,
    /// Computes the panels.
    pub build: fn(&Assets) -> Result<Vec<Panel>, FigureError>,
}

/// Every figure, in thesis order: adding a figure is one entry here and one function.
pub const FIGURES: &[FigureSpec] = &[
    FigureSpec {
        id: "fig_3_07_thrust_vs_rho_a_omega_r2",
        title: "Figure 3.7: thrust vs ρA(ωR)² (eq. 3.26)",
        build: identification::thrust_vs_rho_a_omega_r2,
    },
    FigureSpec {
        id: "fig_3_12_13_thrust_speed_vs_throttle",
        title: "Figures 3.12–3.13: thrust and speed vs throttle",
        build: identification::thrust_speed_vs_throttle,
    },
    FigureSpec {
        id: "fig_3_14_pitch_vs_pwm",
        title: "Figure 3.14: pitch angle vs PWM, measured (Table 3.4) and identified model",
        build: identification::pitch_vs_pwm,
    },
    FigureSpec {
        id: "fig_3_15_17_imu",
        title: "Figures 3.15–3.17: IMU data at home, raw, calibrated, and with the motors running",
        build: imu::imu,
    },
    FigureSpec {
        id: "fig_3_19_20_estimators",
        title: "Figures 3.19–3.20: complementary filter vs KF vs EKF",
        build: estimation::estimators,
    },
    FigureSpec {
        id: "fig_3_21_22_ekf_vs_encoder",
        title: "Figures 3.21–3.22: EKF vs encoder",
        build: estimation::ekf_vs_encoder,
    },
    FigureSpec {
        id: "fig_3_23_acceleration_iir",
        title: "Figure 3.23: angular acceleration, raw differentiation and IIR low-pass",
        build: estimation::acceleration_iir,
    },
    FigureSpec {
        id: "fig_4_08_10_membership",
        title: "Figures 4.8–4.10: fuzzy input and output partitions",
        build: fuzzy::membership,
    },
    FigureSpec {
        id: "fig_5_01_04_steps",
        title: "Figures 5.1–5.4: step responses, EKF in the loop",
        build: control::steps,
    },
    FigureSpec {
        id: "fig_5_05_06_push",
        title: "Figures 5.5–5.6: push disturbance",
        build: control::push,
    },
    FigureSpec {
        id: "fig_5_07_hold_release",
        title: "Figure 5.7: hold and release",
        build: control::hold_release,
    },
    FigureSpec {
        id: "fig_5_08_09_high_gain",
        title: "Figures 5.8–5.9: effect of a high CFSF position gain",
        build: control::high_gain,
    },
    FigureSpec {
        id: "fig_5_10_12_variable_steps",
        title: "Figures 5.10–5.12: variable steps",
        build: control::variable_steps,
    },
    FigureSpec {
        id: "fig_5_13_error_effort",
        title: "Figure 5.13: tracking error and control effort",
        build: control::error_effort,
    },
    FigureSpec {
        id: "fig_5_14_16_sine_tracking",
        title: "Figures 5.14–5.16: sine tracking at 2π/5 and π/4 rad/s",
        build: control::sine_tracking,
    },
    FigureSpec {
        id: "fig_5_17_18_2d",
        title: "Figures 5.17–5.18: 2-D step and 2-D sine",
        build: control::two_d,
    },
];

/// Every figure id, in thesis order (the ids of [`FIGURES`]).
pub const FIGURE_IDS: &[&str] = &{
    let mut ids = [""; FIGURES.len()];
    let mut i = 0;
    while i < FIGURES.len() {
        ids[i] = FIGURES[i].id;
        i += 1;
    }
    ids
};

/// Controllers shown side by side in chapter-5 figures.
pub const CONTROLLERS: [ControllerKind; 4] = crate::experiments::CONTROLLERS;

/// Where assets live (scenarios, data, params).
#[derive(Debug, Clone)]
pub struct Assets {
    /// The `assets/` folder.
    pub dir: PathBuf,
}

impl Assets {
    /// The assets folder shipped with the program.
    pub fn shipped() -> Self {
        Self {
            dir: PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("assets"),
        }
    }
    fn scenario(&self, name: &str) -> Result<Scenario, FigureError> {
        Ok(Scenario::load(&self.dir.join("scenarios").join(name))?)
    }
    fn data(&self, name: &str) -> PathBuf {
        self.dir.join("data").join(name)
    }
}

fn deg(v: f64) -> f64 {
    v.to_degrees()
}

fn series(name: &str, recs: &[LoopRecord], f: impl Fn(&LoopRecord) -> f64, style: Style) -> Series {
    Series {
        name: name.into(),
        points: recs.iter().map(|r| [r.t_s, f(r)]).collect(),
        style,
    }
}

fn panel(title: &str, x: &str, y: &str, series: Vec<Series>) -> Panel {
    Panel {
        title: title.into(),
        x_label: x.into(),
        y_label: y.into(),
        series,
        x_log10: false,
    }
}

fn with_ekf(mut sc: Scenario) -> Scenario {
    sc.file.estimator.kind = EstimatorKind::Ekf;
    sc
}

/// Run `sc` once per controller (EKF in the loop), in parallel.
fn per_controller(sc: &Scenario) -> Result<Vec<(ControllerKind, Vec<LoopRecord>)>, FigureError> {
    controller_variants(sc)
        .par_iter()
        .map(|(k, v)| Ok((*k, run_scenario(v)?)))
        .collect()
}

fn axis_panels(title: &str, runs: &[(ControllerKind, Vec<LoopRecord>)]) -> Vec<Panel> {
    let mut out = Vec::new();
    for (axis, get, get_ref) in [
        (
            "pitch θ [deg]",
            (|r: &LoopRecord| deg(r.truth.theta_rad)) as fn(&LoopRecord) -> f64,
            (|r: &LoopRecord| deg(r.reference.theta_rad)) as fn(&LoopRecord) -> f64,
        ),
        (
            "yaw ψ [deg]",
            |r: &LoopRecord| deg(r.truth.psi_rad),
            |r: &LoopRecord| deg(r.reference.psi_rad),
        ),
    ] {
        let mut s = Vec::new();
        if let Some((_, recs)) = runs.first() {
            s.push(series("reference", recs, get_ref, Style::Dashed));
        }
        for (k, recs) in runs {
            s.push(series(k.as_str(), recs, get, Style::Line));
        }
        out.push(panel(
            &format!("{title}: {}", axis.split(' ').next().unwrap_or(axis)),
            "time [s]",
            axis,
            s,
        ));
    }
    out
}

/// Build one figure by id.
pub fn build(id: &str, assets: &Assets) -> Result<Figure, FigureError> {
    let spec = FIGURES
        .iter()
        .find(|f| f.id == id)
        .ok_or_else(|| FigureError::Unknown { id: id.into() })?;
    Ok(Figure {
        id: spec.id.to_string(),
        title: spec.title.to_string(),
        panels: (spec.build)(assets)?,
    })
}

/// Build every figure (in parallel), in thesis order.
pub fn build_all(
    assets: &Assets,
    on_done: impl Fn(&str) + Sync,
) -> Vec<Result<Figure, FigureError>> {
    FIGURE_IDS
        .par_iter()
        .map(|id| {
            let r = build(id, assets);
            on_done(id);
            r
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn identification_figures_hold_the_table_points_and_labelled_axes() {
        let a = Assets::shipped();
        let f = build("fig_3_12_13_thrust_speed_vs_throttle", &a).expect("figure");
        assert_eq!(f.panels.len(), 2);
        assert!(f
            .panels
            .iter()
            .all(|p| p.x_label.contains('[') && p.y_label.contains('[')));
        let measured = &f.panels[0].series[0];
        assert_eq!(measured.points.len(), 14, "all up-motor rows of Table 3.2");
        let f = build("fig_3_14_pitch_vs_pwm", &a).expect("figure");
        let model = &f.panels[1].series[1];
        // The model equilibrium rises with down-motor duty.
        assert!(model.points.last().expect("pts")[1] > model.points[0][1] + 30.0);
    }

    #[test]
    fn every_figure_builds_with_named_series_and_finite_points() {
        let a = Assets::shipped();
        for (id, f) in FIGURE_IDS.iter().zip(build_all(&a, |_| {})) {
            let f = f.unwrap_or_else(|e| panic!("{id}: {e}"));
            assert!(!f.panels.is_empty(), "{id}");
            for p in &f.panels {
                assert!(
                    p.series.len() >= 2,
                    "{id}/{}: one series is not a comparison",
                    p.title
                );
                for s in &p.series {
                    assert!(
                        !s.name.is_empty() && s.points.len() >= 2,
                        "{id}/{}/{}",
                        p.title,
                        s.name
                    );
                    assert!(
                        s.points
                            .iter()
                            .all(|q| q[0].is_finite() && q[1].is_finite()),
                        "{id}/{}/{}",
                        p.title,
                        s.name
                    );
                }
            }
            assert!(f.to_csv().lines().count() > 10);
        }
    }

    #[test]
    fn step_figure_shows_every_controller_reaching_the_reference_from_rest() {
        let f = build("fig_5_01_04_steps", &Assets::shipped()).expect("figure");
        let pitch = &f.panels[0];
        assert_eq!(pitch.series.len(), 1 + CONTROLLERS.len());
        let r_final = pitch.series[0].points.last().expect("ref")[1];
        for s in &pitch.series[1..] {
            let y = s.points.last().expect("pts")[1];
            // The fuzzy defaults keep Table 5.1's 2–3° steady-state error (SPEC §11).
            let bound = if s.name == "fuzzy" { 4.0 } else { 2.0 };
            assert!((y - r_final).abs() < bound, "{}: {y} vs {r_final}", s.name);
        }
        // SPEC §11: no transient before the step (the scenarios' pre-roll): every response
        // is flat until the step at 1 s.
        for p in &f.panels[..2] {
            for s in &p.series[1..] {
                let moved = fidelity::span_before(s, 1.0);
                assert!(
                    moved < 0.1,
                    "{}/{}: moves {:.3}° before the step",
                    p.title,
                    s.name,
                    moved
                );
            }
        }
        // Fig. 5.3's error panels: r − y of every controller, beside the zero reference.
        for (p, axis) in f.panels[2..].iter().zip(["pitch", "yaw"]) {
            assert!(
                p.title.contains("5.3") && p.title.contains(axis),
                "{}",
                p.title
            );
            assert_eq!(p.series.len(), 1 + CONTROLLERS.len());
        }
    }

    #[test]
    fn registry_ids_are_unique_and_in_thesis_order() {
        let mut sorted = FIGURE_IDS.to_vec();
        sorted.sort_unstable();
        sorted.dedup();
        assert_eq!(sorted.len(), FIGURES.len(), "duplicate id");
        assert_eq!(sorted, FIGURE_IDS, "ids sort in thesis order");
    }

    #[test]
    fn unknown_figure_is_an_error_naming_it() {
        let e = build("fig_9_99", &Assets::shipped()).expect_err("unknown");
        assert!(e.to_string().contains("fig_9_99"));
    }
}
