//! Chapter-3 identification figures: thrust curves (Fig. 3.7, 3.12–3.13) and the static pitch
//! angle against PWM (Fig. 3.14), from the thesis tables and the default parameters.
//!
//! Must not: draw.

use super::{deg, panel, Assets, FigureError, Panel, Series, Style};
use crate::files::Table;
use crate::model::identification;
use crate::model::{Model, ParamSet};
use crate::units::rpm_to_rad_s;

/// Table 3.2's measured rows split into the up sweep (force < 0, down motor idle) and the
/// down sweep, with the default parameters and the column indices (duty up, duty down,
/// force, rpm).
struct ThrustRows {
    params: ParamSet,
    up_rows: Vec<Vec<f64>>,
    down_rows: Vec<Vec<f64>>,
    cols: [usize; 4],
}

fn thrust_rows(assets: &Assets) -> Result<ThrustRows, FigureError> {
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
    let up_rows = t
        .rows
        .iter()
        .filter(|r| r[cf] < 0.0 && r[cd] < 50.0)
        .cloned()
        .collect();
    let down_rows = t
        .rows
        .iter()
        .filter(|r| r[cf] > 0.0 && r[cd] >= 50.0)
        .cloned()
        .collect();
    Ok(ThrustRows {
        params,
        up_rows,
        down_rows,
        cols: [cu, cd, cf, cr],
    })
}

/// Figure 3.7: measured thrust against ρA(ωR)² with the fitted C_T line per motor.
pub(super) fn thrust_vs_rho_a_omega_r2(assets: &Assets) -> Result<Vec<Panel>, FigureError> {
    let ThrustRows {
        params,
        up_rows,
        down_rows,
        cols: [_, _, cf, cr],
    } = thrust_rows(assets)?;
    let rho_a_r2 = |rpm: f64| {
        let r = params.prop_radius.value;
        params.rho.value * std::f64::consts::PI * r * r * (rpm_to_rad_s(rpm) * r).powi(2)
    };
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
    Ok(vec![panel(
        "Thrust coefficient fit",
        "ρA(ωR)² [N]",
        "thrust [N]",
        s,
    )])
}

/// Figures 3.12–3.13: measured thrust and speed against duty beside the model curves.
pub(super) fn thrust_speed_vs_throttle(assets: &Assets) -> Result<Vec<Panel>, FigureError> {
    let ThrustRows {
        params,
        up_rows,
        down_rows,
        cols: [cu, cd, cf, cr],
    } = thrust_rows(assets)?;
    // The thrust stand's curves (Table 3.2), without the rig's ESC offsets (SPEC §11).
    let (up_curve, down_curve) = (
        params.motors.up.bench_curve(),
        params.motors.down.bench_curve(),
    );
    let mut thrust = Vec::new();
    let mut speed = Vec::new();
    for (name, rows, col, curve) in [
        ("up", &up_rows, cu, &up_curve),
        ("down", &down_rows, cd, &down_curve),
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
        let duties: Vec<f64> = (0..=300).map(|i| 45.0 + f64::from(i) * 0.1).collect();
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
    Ok(vec![
        panel("Motor thrust vs throttle", "duty [%]", "thrust [N]", thrust),
        panel("Motor speed vs throttle", "duty [%]", "speed [rpm]", speed),
    ])
}

/// Figure 3.14: Table 3.4's pitch angles against PWM beside the identified model's equilibria.
pub(super) fn pitch_vs_pwm(assets: &Assets) -> Result<Vec<Panel>, FigureError> {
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
        .map(|i| 51.5 + f64::from(i) * 0.1)
        .map(|d| [d, balance(d, 48.0)])
        .collect();
    let down_model: Vec<[f64; 2]> = (0..=70)
        .map(|i| 48.0 + f64::from(i) * 0.1)
        .map(|d| [d, balance(51.5, d)])
        .collect();
    Ok(vec![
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
    ])
}
