//! The thesis figures of SPEC §9 as data: each [`Figure`] is a title and panels of named
//! series with labelled axes, computed by running the program's own scenarios, identification
//! and tables. The render layer draws them with the app's plot widgets (`dtras figures`).
//!
//! Must not: draw.

use crate::control::ControllerKind;
use crate::error::FileError;
use crate::estimation::EstimatorKind;
use crate::files::Table;
use crate::model::identification;
use crate::model::{Model, ParamSet};
use crate::scenario::Scenario;
use crate::sim::{run_scenario, LoopRecord};
use crate::units::rpm_to_rad_s;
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
    /// No figure has this id.
    #[error("unknown figure `{id}` (known: {})", FIGURE_IDS.join(", "))]
    Unknown {
        /// The id asked for.
        id: String,
    },
}

/// Every figure id, in thesis order.
pub const FIGURE_IDS: &[&str] = &[
    "fig_3_07_thrust_vs_rho_a_omega_r2",
    "fig_3_12_13_thrust_speed_vs_throttle",
    "fig_3_14_pitch_vs_pwm",
    "fig_3_19_20_estimators",
    "fig_3_21_22_ekf_vs_encoder",
    "fig_3_23_acceleration_iir",
    "fig_5_01_04_steps",
    "fig_5_05_06_push",
    "fig_5_07_hold_release",
    "fig_5_08_09_high_gain",
    "fig_5_10_12_variable_steps",
    "fig_5_13_error_effort",
    "fig_5_14_16_sine_tracking",
    "fig_5_17_18_2d",
];

/// Controllers shown side by side in chapter-5 figures.
pub const CONTROLLERS: [ControllerKind; 4] = [
    ControllerKind::Cfsf,
    ControllerKind::Pid,
    ControllerKind::Fuzzy,
    ControllerKind::Lqr,
];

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
    }
}

fn with_controller(mut sc: Scenario, kind: ControllerKind) -> Scenario {
    sc.file.controller.kind = kind;
    sc.file.name = format!("{} ({})", sc.file.name, kind.as_str());
    sc
}

fn with_ekf(mut sc: Scenario) -> Scenario {
    sc.file.estimator.kind = EstimatorKind::Ekf;
    sc
}

fn per_controller(sc: &Scenario) -> Result<Vec<(ControllerKind, Vec<LoopRecord>)>, FigureError> {
    CONTROLLERS
        .par_iter()
        .map(|k| {
            Ok((
                *k,
                run_scenario(&with_ekf(with_controller(sc.clone(), *k)))?,
            ))
        })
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
    let fig = |title: &str, panels: Vec<Panel>| Figure {
        id: id.to_string(),
        title: title.to_string(),
        panels,
    };
    match id {
        "fig_3_07_thrust_vs_rho_a_omega_r2" | "fig_3_12_13_thrust_speed_vs_throttle" => {
            let t = Table::read(
                &assets.data("table_3_2_static_thrust.csv"),
                &["pwm_up_pct", "pwm_down_pct", "force_n", "rpm", "current_a"],
            )?;
            let params = ParamSet::load(&assets.dir.join("params/default.toml"))?;
            let (cu, cd, cf, cr) = (
                t.col("pwm_up_pct"),
                t.col("pwm_down_pct"),
                t.col("force_n"),
                t.col("rpm"),
            );
            let rho_a_r2 = |rpm: f64| {
                let r = params.prop_radius.value;
                params.rho.value * std::f64::consts::PI * r * r * (rpm_to_rad_s(rpm) * r).powi(2)
            };
            // Measured rows: up sweep (force < 0, down idle) and down sweep.
            let up_rows: Vec<&Vec<f64>> = t
                .rows
                .iter()
                .filter(|r| r[cf] < 0.0 && r[cd] < 50.0)
                .collect();
            let down_rows: Vec<&Vec<f64>> = t
                .rows
                .iter()
                .filter(|r| r[cf] > 0.0 && r[cd] >= 50.0)
                .collect();
            if id == "fig_3_07_thrust_vs_rho_a_omega_r2" {
                let mut s = Vec::new();
                for (name, rows, m) in [
                    ("up", &up_rows, &params.motors.up),
                    ("down", &down_rows, &params.motors.down),
                ] {
                    let pts: Vec<[f64; 2]> = rows
                        .iter()
                        .map(|r| [rho_a_r2(r[cr]), r[cf].abs()])
                        .collect();
                    let xmax = pts.iter().map(|p| p[0]).fold(0.0, f64::max);
                    s.push(Series {
                        name: format!("{name} motor, Table 3.2"),
                        points: pts,
                        style: Style::Points,
                    });
                    s.push(Series {
                        name: format!("{name} motor, fit C_T = {:.4}", m.c_t),
                        points: vec![[0.0, 0.0], [xmax, m.c_t * xmax]],
                        style: Style::Line,
                    });
                }
                return Ok(fig(
                    "Figure 3.7: thrust vs ρA(ωR)² (eq. 3.26)",
                    vec![panel(
                        "Thrust coefficient fit",
                        "ρA(ωR)² [N]",
                        "thrust [N]",
                        s,
                    )],
                ));
            }
            let prop = params.propulsion();
            let mut thrust = Vec::new();
            let mut speed = Vec::new();
            for (name, rows, col, curve) in [
                ("up", &up_rows, cu, &prop.curves.up),
                ("down", &down_rows, cd, &prop.curves.down),
            ] {
                thrust.push(Series {
                    name: format!("{name}, measured"),
                    points: rows.iter().map(|r| [r[col], r[cf].abs()]).collect(),
                    style: Style::Points,
                });
                speed.push(Series {
                    name: format!("{name}, measured"),
                    points: rows.iter().map(|r| [r[col], r[cr]]).collect(),
                    style: Style::Points,
                });
                let duties: Vec<f64> = (0..=300).map(|i| 45.0 + i as f64 * 0.1).collect();
                thrust.push(Series {
                    name: format!("{name}, model"),
                    points: duties
                        .iter()
                        .map(|d| [*d, curve.steady_thrust_n(*d)])
                        .collect(),
                    style: Style::Line,
                });
                speed.push(Series {
                    name: format!("{name}, model"),
                    points: duties
                        .iter()
                        .map(|d| [*d, crate::units::rad_s_to_rpm(curve.steady_speed_rad_s(*d))])
                        .collect(),
                    style: Style::Line,
                });
            }
            Ok(fig(
                "Figures 3.12–3.13: thrust and speed vs throttle",
                vec![
                    panel("Motor thrust vs throttle", "duty [%]", "thrust [N]", thrust),
                    panel("Motor speed vs throttle", "duty [%]", "speed [rpm]", speed),
                ],
            ))
        }
        "fig_3_14_pitch_vs_pwm" => {
            let t = Table::read(
                &assets.data("table_3_4_pitch_vs_pwm.csv"),
                &["pwm_up_pct", "pwm_down_pct", "pitch_deg"],
            )?;
            let params = ParamSet::load(&assets.dir.join("params/default.toml"))?;
            let model = Model::from_params(&params, false);
            let prop = &model.propulsion;
            let (cu, cd, cp) = (
                t.col("pwm_up_pct"),
                t.col("pwm_down_pct"),
                t.col("pitch_deg"),
            );
            let stop = params.theta_max.value;
            let balance = |up: f64, down: f64| {
                let u = prop.curves.down.steady_thrust_n(down) - prop.curves.up.steady_thrust_n(up);
                deg(identification::solve_balance(
                    |th| model.l_m * u + model.gravity_moment_nm(th) + model.cable_pitch_nm(th),
                    0.0,
                    stop,
                ))
            };
            let up_meas: Vec<[f64; 2]> = t
                .rows
                .iter()
                .filter(|r| r[cd] == 48.0)
                .map(|r| [r[cu], r[cp]])
                .collect();
            let down_meas: Vec<[f64; 2]> = t
                .rows
                .iter()
                .filter(|r| r[cu] == 51.5 && r[cd] > 48.0)
                .map(|r| [r[cd], r[cp]])
                .collect();
            let up_model: Vec<[f64; 2]> = (0..=60)
                .map(|i| 51.5 + i as f64 * 0.1)
                .map(|d| [d, balance(d, 48.0)])
                .collect();
            let down_model: Vec<[f64; 2]> = (0..=70)
                .map(|i| 48.0 + i as f64 * 0.1)
                .map(|d| [d, balance(51.5, d)])
                .collect();
            Ok(fig(
                "Figure 3.14: pitch angle vs PWM, measured (Table 3.4) and identified model",
                vec![
                    panel(
                        "Up motor (down motor at 48 %)",
                        "up-motor duty [%]",
                        "pitch θ [deg]",
                        vec![
                            Series {
                                name: "Table 3.4".into(),
                                points: up_meas,
                                style: Style::Points,
                            },
                            Series {
                                name: "model equilibrium".into(),
                                points: up_model,
                                style: Style::Line,
                            },
                        ],
                    ),
                    panel(
                        "Down motor (up motor at 51.5 %)",
                        "down-motor duty [%]",
                        "pitch θ [deg]",
                        vec![
                            Series {
                                name: "Table 3.4".into(),
                                points: down_meas,
                                style: Style::Points,
                            },
                            Series {
                                name: "model equilibrium".into(),
                                points: down_model,
                                style: Style::Line,
                            },
                        ],
                    ),
                ],
            ))
        }
        "fig_3_19_20_estimators" => {
            let base = assets.scenario("estimators_sine.toml")?;
            let kinds = [
                EstimatorKind::Complementary,
                EstimatorKind::Kf,
                EstimatorKind::Ekf,
            ];
            let runs: Vec<(EstimatorKind, Vec<LoopRecord>)> = kinds
                .par_iter()
                .map(|k| {
                    let mut sc = base.clone();
                    sc.file.estimator.kind = *k;
                    Ok((*k, run_scenario(&sc)?))
                })
                .collect::<Result<_, FigureError>>()?;
            let mut angle = Vec::new();
            let mut err = Vec::new();
            if let Some((_, r)) = runs.first() {
                angle.push(series(
                    "true θ",
                    r,
                    |r| deg(r.truth.theta_rad),
                    Style::Dashed,
                ));
            }
            for (k, r) in &runs {
                angle.push(series(
                    k.as_str(),
                    r,
                    |r| deg(r.estimate.state.theta_rad),
                    Style::Line,
                ));
                err.push(series(
                    k.as_str(),
                    r,
                    |r| deg(r.estimate.state.theta_rad - r.truth.theta_rad),
                    Style::Line,
                ));
            }
            Ok(fig(
                "Figures 3.19–3.20: complementary filter vs KF vs EKF",
                vec![
                    panel("Pitch estimates", "time [s]", "pitch θ [deg]", angle),
                    panel("Estimation error", "time [s]", "θ̂ − θ [deg]", err),
                ],
            ))
        }
        "fig_3_21_22_ekf_vs_encoder" => {
            let mut sc = assets.scenario("ekf_vs_encoder.toml")?;
            sc.file.estimator.kind = EstimatorKind::Ekf;
            let r = run_scenario(&sc)?;
            let enc = sc.file.sensors.encoders.clone();
            let enc_deg = move |r: &LoopRecord| deg(enc.angles_rad(&r.encoders).0);
            Ok(fig(
                "Figures 3.21–3.22: EKF vs encoder",
                vec![
                    panel(
                        "Pitch angle",
                        "time [s]",
                        "pitch θ [deg]",
                        vec![
                            series("encoder", &r, enc_deg, Style::Dashed),
                            series("EKF", &r, |r| deg(r.estimate.state.theta_rad), Style::Line),
                        ],
                    ),
                    panel(
                        "Pitch rate",
                        "time [s]",
                        "θ̇ [deg/s]",
                        vec![
                            series("true", &r, |r| deg(r.truth.theta_rate_rad_s), Style::Dashed),
                            series(
                                "EKF",
                                &r,
                                |r| deg(r.estimate.state.theta_rate_rad_s),
                                Style::Line,
                            ),
                        ],
                    ),
                ],
            ))
        }
        "fig_3_23_acceleration_iir" => {
            let mut sc = assets.scenario("ekf_vs_encoder.toml")?;
            sc.file.estimator.kind = EstimatorKind::Ekf;
            let r = run_scenario(&sc)?;
            let raw: Vec<[f64; 2]> = r
                .windows(2)
                .map(|w| {
                    [
                        w[1].t_s,
                        deg((w[1].estimate.state.theta_rate_rad_s
                            - w[0].estimate.state.theta_rate_rad_s)
                            / (w[1].t_s - w[0].t_s)),
                    ]
                })
                .collect();
            Ok(fig(
                "Figure 3.23: angular acceleration, raw differentiation and IIR low-pass",
                vec![panel(
                    "Pitch acceleration",
                    "time [s]",
                    "θ̈ [deg/s²]",
                    vec![
                        Series {
                            name: "raw difference".into(),
                            points: raw,
                            style: Style::Line,
                        },
                        series(
                            "IIR low-pass",
                            &r,
                            |r| deg(r.estimate.accel_rad_s2[0]),
                            Style::Line,
                        ),
                        series("true", &r, |r| deg(r.truth_accel_rad_s2[0]), Style::Dashed),
                    ],
                )],
            ))
        }
        "fig_5_01_04_steps" => {
            let mut runs = Vec::new();
            for k in CONTROLLERS {
                let sc = with_ekf(assets.scenario(&format!("step_{}.toml", k.as_str()))?);
                runs.push((k, run_scenario(&sc)?));
            }
            Ok(fig(
                "Figures 5.1–5.4: step responses, EKF in the loop",
                axis_panels("Step response", &runs),
            ))
        }
        "fig_5_05_06_push" => Ok(fig(
            "Figures 5.5–5.6: push disturbance",
            axis_panels("Push", &per_controller(&assets.scenario("push.toml")?)?),
        )),
        "fig_5_07_hold_release" => Ok(fig(
            "Figure 5.7: hold and release",
            axis_panels(
                "Hold and release",
                &per_controller(&assets.scenario("hold_release.toml")?)?,
            ),
        )),
        "fig_5_08_09_high_gain" => {
            let base = with_ekf(assets.scenario("step_cfsf.toml")?);
            let mut runs = Vec::new();
            for scale in [1.0, 2.0, 4.0] {
                let mut sc = base.clone();
                let g = &mut sc.file.controller.cfsf;
                for m in [&mut g.pitch_down, &mut g.pitch_up, &mut g.yaw] {
                    m.k_p_per_s *= scale;
                    m.k_v_per_s *= scale;
                }
                runs.push((scale, run_scenario(&sc)?));
            }
            let mut panels = Vec::new();
            for (axis, f) in [
                (
                    "pitch θ [deg]",
                    (|r: &LoopRecord| deg(r.truth.theta_rad)) as fn(&LoopRecord) -> f64,
                ),
                ("yaw ψ [deg]", |r: &LoopRecord| deg(r.truth.psi_rad)),
            ] {
                let mut s = vec![series(
                    "reference",
                    &runs[0].1,
                    if axis.starts_with("pitch") {
                        |r: &LoopRecord| deg(r.reference.theta_rad)
                    } else {
                        |r: &LoopRecord| deg(r.reference.psi_rad)
                    },
                    Style::Dashed,
                )];
                for (k, r) in &runs {
                    s.push(series(&format!("CFSF gains ×{k}"), r, f, Style::Line));
                }
                panels.push(panel(
                    &format!(
                        "High-gain effect: {}",
                        axis.split(' ').next().unwrap_or(axis)
                    ),
                    "time [s]",
                    axis,
                    s,
                ));
            }
            Ok(fig("Figures 5.8–5.9: effect of high CFSF gains", panels))
        }
        "fig_5_10_12_variable_steps" => Ok(fig(
            "Figures 5.10–5.12: variable steps",
            axis_panels(
                "Variable steps",
                &per_controller(&assets.scenario("variable_step.toml")?)?,
            ),
        )),
        "fig_5_13_error_effort" => {
            let runs = per_controller(&assets.scenario("variable_step.toml")?)?;
            let mut err = Vec::new();
            let mut effort = Vec::new();
            for (k, r) in &runs {
                err.push(series(
                    k.as_str(),
                    r,
                    |r| deg(r.reference.theta_rad - r.truth.theta_rad),
                    Style::Line,
                ));
                effort.push(series(
                    k.as_str(),
                    r,
                    |r| {
                        r.duties
                            .to_array()
                            .iter()
                            .map(|d| (d - 50.0).max(0.0))
                            .sum::<f64>()
                    },
                    Style::Line,
                ));
            }
            Ok(fig(
                "Figure 5.13: tracking error and control effort",
                vec![
                    panel("Pitch error", "time [s]", "θ_r − θ [deg]", err),
                    panel("Control effort", "time [s]", "Σ (duty − 50)₊ [%]", effort),
                ],
            ))
        }
        "fig_5_14_16_sine_tracking" => {
            let mut panels = axis_panels(
                "Sine 2π/5 rad/s",
                &per_controller(&assets.scenario("sine_2pi_5.toml")?)?,
            );
            panels.extend(axis_panels(
                "Sine π/4 rad/s",
                &per_controller(&assets.scenario("sine_pi_4.toml")?)?,
            ));
            Ok(fig(
                "Figures 5.14–5.16: sine tracking at 2π/5 and π/4 rad/s",
                panels,
            ))
        }
        "fig_5_17_18_2d" => {
            let mut panels = axis_panels(
                "2-D step",
                &per_controller(&assets.scenario("step_2d.toml")?)?,
            );
            panels.extend(axis_panels(
                "2-D sine",
                &per_controller(&assets.scenario("sine_2d.toml")?)?,
            ));
            Ok(fig("Figures 5.17–5.18: 2-D step and 2-D sine", panels))
        }
        other => Err(FigureError::Unknown { id: other.into() }),
    }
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
    fn step_figure_shows_every_controller_reaching_the_reference() {
        let f = build("fig_5_01_04_steps", &Assets::shipped()).expect("figure");
        let pitch = &f.panels[0];
        assert_eq!(pitch.series.len(), 1 + CONTROLLERS.len());
        let r_final = pitch.series[0].points.last().expect("ref")[1];
        for s in &pitch.series[1..] {
            let y = s.points.last().expect("pts")[1];
            assert!((y - r_final).abs() < 2.0, "{}: {y} vs {r_final}", s.name);
        }
    }

    #[test]
    fn unknown_figure_is_an_error_naming_it() {
        let e = build("fig_9_99", &Assets::shipped()).expect_err("unknown");
        assert!(e.to_string().contains("fig_9_99"));
    }
}
