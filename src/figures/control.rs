//! Chapter-5 control figures (Fig. 5.1–5.18): the controllers side by side on the shipped
//! scenarios, the EKF in the loop.
//!
//! Must not: draw.

use super::{
    axis_panels, deg, panel, per_controller, series, with_ekf, Assets, FigureError, Panel, Style,
    CONTROLLERS,
};
use crate::sim::{run_scenario, LoopRecord};

/// Figures 5.1–5.4: every controller's step response (EKF in the loop), and Fig. 5.3's error
/// panel: r − y of every controller on both axes.
pub(super) fn steps(assets: &Assets) -> Result<Vec<Panel>, FigureError> {
    let mut runs = Vec::new();
    for k in CONTROLLERS {
        let sc = with_ekf(assets.scenario(&format!("step_{}.toml", k.as_str()))?);
        runs.push((k, run_scenario(&sc)?));
    }
    let mut panels = axis_panels("Step response", &runs);
    for (axis, unit, f) in [
        (
            "pitch",
            "θ_r − θ [deg]",
            (|r: &LoopRecord| deg(r.reference.theta_rad - r.truth.theta_rad))
                as fn(&LoopRecord) -> f64,
        ),
        ("yaw", "ψ_r − ψ [deg]", |r: &LoopRecord| {
            deg(r.reference.psi_rad - r.truth.psi_rad)
        }),
    ] {
        // The reference's error (zero) first, so each controller keeps its colour.
        let mut s: Vec<_> = runs
            .first()
            .map(|(_, recs)| series("reference", recs, |_| 0.0, Style::Dashed))
            .into_iter()
            .collect();
        s.extend(
            runs.iter()
                .map(|(k, recs)| series(k.as_str(), recs, f, Style::Line)),
        );
        panels.push(panel(
            &format!("Step error (Fig. 5.3): {axis}"),
            "time [s]",
            unit,
            s,
        ));
    }
    Ok(panels)
}

/// Figures 5.5–5.6: every controller against a push.
pub(super) fn push(assets: &Assets) -> Result<Vec<Panel>, FigureError> {
    Ok(axis_panels(
        "Push",
        &per_controller(&assets.scenario("push.toml")?)?,
    ))
}

/// Figure 5.7: every controller after the beam is held and released.
pub(super) fn hold_release(assets: &Assets) -> Result<Vec<Panel>, FigureError> {
    Ok(axis_panels(
        "Hold and release",
        &per_controller(&assets.scenario("hold_release.toml")?)?,
    ))
}

/// Figures 5.8–5.9: CFSF with its position gain K_P ×1, ×2, ×4 (only K_P, as the thesis
/// did: "effect of high position gain").
pub(super) fn high_gain(assets: &Assets) -> Result<Vec<Panel>, FigureError> {
    let base = with_ekf(assets.scenario("step_cfsf.toml")?);
    let mut runs = Vec::new();
    for scale in [1.0, 2.0, 4.0] {
        let mut sc = base.clone();
        let g = &mut sc.file.controller.cfsf;
        for m in [&mut g.pitch_down, &mut g.pitch_up, &mut g.yaw] {
            m.k_p_per_s *= scale;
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
            s.push(series(&format!("CFSF K_P ×{k}"), r, f, Style::Line));
        }
        panels.push(panel(
            &format!(
                "High position gain: {}",
                axis.split(' ').next().unwrap_or(axis)
            ),
            "time [s]",
            axis,
            s,
        ));
    }
    Ok(panels)
}

/// Figures 5.10–5.12: every controller on variable steps.
pub(super) fn variable_steps(assets: &Assets) -> Result<Vec<Panel>, FigureError> {
    Ok(axis_panels(
        "Variable steps",
        &per_controller(&assets.scenario("variable_step.toml")?)?,
    ))
}

/// Figure 5.13: tracking error and control effort of every controller.
pub(super) fn error_effort(assets: &Assets) -> Result<Vec<Panel>, FigureError> {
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
    Ok(vec![
        panel("Pitch error", "time [s]", "θ_r − θ [deg]", err),
        panel(
            "Control effort",
            "time [s]",
            "Σ max(duty − 50, 0) [%]",
            effort,
        ),
    ])
}

/// Figures 5.14–5.16: every controller tracking sines at 2π/5 and π/4 rad/s.
pub(super) fn sine_tracking(assets: &Assets) -> Result<Vec<Panel>, FigureError> {
    let mut panels = axis_panels(
        "Sine 2π/5 rad/s",
        &per_controller(&assets.scenario("sine_2pi_5.toml")?)?,
    );
    panels.extend(axis_panels(
        "Sine π/4 rad/s",
        &per_controller(&assets.scenario("sine_pi_4.toml")?)?,
    ));
    Ok(panels)
}

/// Figures 5.17–5.18: every controller on a 2-D step and a 2-D sine.
pub(super) fn two_d(assets: &Assets) -> Result<Vec<Panel>, FigureError> {
    let mut panels = axis_panels(
        "2-D step",
        &per_controller(&assets.scenario("step_2d.toml")?)?,
    );
    panels.extend(axis_panels(
        "2-D sine",
        &per_controller(&assets.scenario("sine_2d.toml")?)?,
    ));
    Ok(panels)
}
