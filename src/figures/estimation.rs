//! Chapter-3 estimation figures (Fig. 3.19–3.23): estimators against each other, the
//! encoder and the true state.
//!
//! Must not: draw.

use super::{deg, panel, series, Assets, FigureError, Panel, Series, Style};
use crate::estimation::EstimatorKind;
use crate::sim::{run_scenario, LoopRecord};
use rayon::prelude::*;

/// Figures 3.19–3.20: the complementary filter, KF and EKF on the sine scenario.
pub(super) fn estimators(assets: &Assets) -> Result<Vec<Panel>, FigureError> {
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
    Ok(vec![
        panel("Pitch estimates", "time [s]", "pitch θ [deg]", angle),
        panel(
            "Estimation error",
            "time [s]",
            "estimate − true θ [deg]",
            err,
        ),
    ])
}

/// Figures 3.21–3.22: EKF angle and rate against the encoder and the truth.
pub(super) fn ekf_vs_encoder(assets: &Assets) -> Result<Vec<Panel>, FigureError> {
    let mut sc = assets.scenario("ekf_vs_encoder.toml")?;
    sc.file.estimator.kind = EstimatorKind::Ekf;
    let r = run_scenario(&sc)?;
    let enc = sc.file.sensors.encoders.clone();
    let enc_deg = move |r: &LoopRecord| deg(enc.angles_rad(&r.encoders).0);
    Ok(vec![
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
            "dθ/dt [deg/s]",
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
    ])
}

/// Figure 3.23: raw differentiated acceleration against the IIR low-pass.
pub(super) fn acceleration_iir(assets: &Assets) -> Result<Vec<Panel>, FigureError> {
    let mut sc = assets.scenario("ekf_vs_encoder.toml")?;
    sc.file.estimator.kind = EstimatorKind::Ekf;
    let r = run_scenario(&sc)?;
    let raw: Vec<[f64; 2]> =
        r.windows(2)
            .map(|w| {
                [
                    w[1].t_s,
                    deg((w[1].estimate.state.theta_rate_rad_s
                        - w[0].estimate.state.theta_rate_rad_s)
                        / (w[1].t_s - w[0].t_s)),
                ]
            })
            .collect();
    Ok(vec![panel(
        "Pitch acceleration",
        "time [s]",
        "d²θ/dt² [deg/s²]",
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
    )])
}
