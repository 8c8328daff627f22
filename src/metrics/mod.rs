//! Metrics, defined once (SPEC §8) and used by the CLI, the app, compare and sweeps.
//!
//! Definitions, for a step of size Δ = r_after − r_before at time t₀, analysed over the window
//! [t₀, t₁) up to the next step or the end of the run:
//! - final value y_f: mean of y over the last 10 % of the window;
//! - overshoot M_p = max(0, sgn(Δ)(y_peak − y_f)/|Δ|) · 100 %, y_peak the extreme of y in the
//!   step direction; peak time t_p = time of that extreme − t₀;
//! - settling time t_s = (last time |y − r| is outside the band) − t₀, where the band is
//!   `band_pct` % of |Δ| (default 2 %) and never narrower than `min_band` (the encoder
//!   resolution); `None` if y is still outside the band at the end of the window;
//! - settling time about the final value (SPEC §11, the thesis's convention): the same with
//!   |y − y_f| in place of |y − r|, so a steady-state error does not make a step "not settled";
//! - rise time: from the first crossing of y₀ + 10 % Δ to the first of y₀ + 90 % Δ;
//! - steady-state error: mean |r − y| over the last 10 % of the window;
//! - ISE = ∫ e² dt with e in radians; IAE = ∫ |e| dt [rad·s];
//! - control effort = ∫ Σ (duty − 50)₊² dt [%²·s]; energy = ∫ 12 V · Σ I dt [J].
//!
//! Every result says whether it was computed on the true state or on the estimate.

use crate::sim::LoopRecord;
use crate::trajectory::{Axis, Trajectory};
use serde::Serialize;

/// Supply voltage for the energy metric [V].
pub const SUPPLY_V: f64 = 12.0;

/// Which signal a metric was computed on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Signal {
    /// The true state (simulation) or encoder (hardware).
    True,
    /// The estimator's output.
    Estimate,
}

/// Step-response metrics of one step.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct StepMetrics {
    /// Step time [s].
    pub step_time_s: f64,
    /// Step size Δ [deg].
    pub step_deg: f64,
    /// Overshoot [%].
    pub overshoot_pct: f64,
    /// Peak time after the step [s].
    pub peak_time_s: f64,
    /// Settling time after the step, band about the reference r [s] (SPEC §8; None: not
    /// settled in the window).
    pub settling_time_s: Option<f64>,
    /// Settling time after the step, band about the final value y_f [s] (SPEC §11, the
    /// thesis's convention for Table 5.1; None: not settled in the window).
    pub settling_time_final_s: Option<f64>,
    /// 10–90 % rise time [s] (None: never reached 90 %).
    pub rise_time_s: Option<f64>,
    /// Mean |r − y| over the last 10 % of the window [deg].
    pub steady_state_error_deg: f64,
    /// ∫ e² dt over the window [rad²·s].
    pub ise: f64,
    /// ∫ |e| dt over the window [rad·s].
    pub iae: f64,
}

/// Compute step metrics on samples (t [s], y [rad], r [rad]) over one window starting at the
/// step. `r_before` is the reference just before the step [rad].
pub fn step_metrics(
    t: &[f64],
    y: &[f64],
    r: &[f64],
    r_before: f64,
    band_pct: f64,
    min_band: f64,
) -> Option<StepMetrics> {
    let n = t.len();
    if n < 3 || y.len() != n || r.len() != n {
        return None;
    }
    let t0 = t[0];
    let r_after = r[0];
    let delta = r_after - r_before;
    if delta == 0.0 {
        return None;
    }
    let dir = delta.signum();
    let tail = (n / 10).max(1);
    let y_f = y[n - tail..].iter().sum::<f64>() / tail as f64;
    let sse = y[n - tail..]
        .iter()
        .zip(&r[n - tail..])
        .map(|(a, b)| (b - a).abs())
        .sum::<f64>()
        / tail as f64;
    let (mut peak_i, mut peak_v) = (0, f64::NEG_INFINITY);
    for (i, v) in y.iter().enumerate() {
        if dir * v > peak_v {
            peak_v = dir * v;
            peak_i = i;
        }
    }
    let overshoot = ((peak_v - dir * y_f) / delta.abs()).max(0.0) * 100.0;
    let band = (band_pct / 100.0 * delta.abs()).max(min_band);
    let settling = settling_time(t, |i| (y[i] - r[i]).abs() > band);
    let settling_final = settling_time(t, |i| (y[i] - y_f).abs() > band);
    let y0 = y[0];
    let lvl = |f: f64| y0 + f * (r_after - y0);
    let cross = |f: f64| (0..n).find(|&i| dir * (y[i] - lvl(f)) >= 0.0);
    let rise = match (cross(0.1), cross(0.9)) {
        (Some(a), Some(b)) => Some(t[b] - t[a]),
        _ => None,
    };
    let (mut ise, mut iae) = (0.0, 0.0);
    for i in 1..n {
        let dt = t[i] - t[i - 1];
        let e = r[i - 1] - y[i - 1];
        ise += e * e * dt;
        iae += e.abs() * dt;
    }
    Some(StepMetrics {
        step_time_s: t0,
        step_deg: delta.to_degrees(),
        overshoot_pct: overshoot,
        peak_time_s: t[peak_i] - t0,
        settling_time_s: settling,
        settling_time_final_s: settling_final,
        rise_time_s: rise,
        steady_state_error_deg: sse.to_degrees(),
        ise,
        iae,
    })
}

/// Time after `t[0]` from which `outside(i)` stays false to the end of the window; `None`
/// when the last sample is still outside (not settled).
fn settling_time(t: &[f64], outside: impl Fn(usize) -> bool) -> Option<f64> {
    match (0..t.len()).rev().find(|&i| outside(i)) {
        None => Some(0.0),
        Some(i) if i + 1 < t.len() => Some(t[i + 1] - t[0]),
        Some(_) => None,
    }
}

/// Metrics of one axis of a run.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct AxisMetrics {
    /// Axis.
    pub axis: Axis,
    /// Signal.
    pub signal: Signal,
    /// One entry per reference step.
    pub steps: Vec<StepMetrics>,
    /// ISE over the whole run [rad²·s].
    pub ise: f64,
    /// IAE over the whole run [rad·s].
    pub iae: f64,
    /// RMS tracking error over the whole run [deg].
    pub rms_error_deg: f64,
}

/// Metrics of a whole run.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RunMetrics {
    /// Per axis and signal.
    pub axes: Vec<AxisMetrics>,
    /// ∫ Σ (duty − 50)₊² dt [%²·s].
    pub control_effort: f64,
    /// Electrical energy ∫ 12 V Σ I dt [J].
    pub energy_j: f64,
    /// RMS estimation error against the true state [θ deg, θ̇ deg/s, ψ deg, ψ̇ deg/s].
    pub estimator_rms_error: [f64; 4],
}

fn axis_values(r: &LoopRecord, axis: Axis, sig: Signal) -> (f64, f64) {
    let x = match sig {
        Signal::True => r.truth,
        Signal::Estimate => r.estimate.state,
    };
    match axis {
        Axis::Pitch => (x.theta_rad, r.reference.theta_rad),
        Axis::Yaw => (x.psi_rad, r.reference.psi_rad),
    }
}

/// Compute all metrics of a run. `band_pct`: settling band; `min_band_rad` per axis: the
/// encoder resolution.
pub fn run_metrics(
    recs: &[LoopRecord],
    trajectories: [&Trajectory; 2],
    band_pct: f64,
    min_band_rad: [f64; 2],
) -> RunMetrics {
    let mut axes = Vec::new();
    let end = recs.last().map(|r| r.t_s).unwrap_or(0.0);
    for (ai, axis) in [Axis::Pitch, Axis::Yaw].into_iter().enumerate() {
        let times = trajectories[ai].step_times(end);
        for sig in [Signal::True, Signal::Estimate] {
            let t: Vec<f64> = recs.iter().map(|r| r.t_s).collect();
            let (y, rr): (Vec<f64>, Vec<f64>) =
                recs.iter().map(|r| axis_values(r, axis, sig)).unzip();
            let mut steps = Vec::new();
            for (k, ts) in times.iter().enumerate() {
                let i0 = t.iter().position(|v| *v >= *ts - 1e-12);
                let Some(i0) = i0 else { continue };
                let i1 = times
                    .get(k + 1)
                    .and_then(|tn| t.iter().position(|v| *v >= *tn - 1e-12))
                    .unwrap_or(t.len());
                let r_before = if i0 > 0 {
                    rr[i0 - 1]
                } else {
                    trajectories[ai].eval(ts - 1e-9).0
                };
                if let Some(m) = step_metrics(
                    &t[i0..i1],
                    &y[i0..i1],
                    &rr[i0..i1],
                    r_before,
                    band_pct,
                    min_band_rad[ai],
                ) {
                    steps.push(m);
                }
            }
            let (mut ise, mut iae, mut sq) = (0.0, 0.0, 0.0);
            for i in 1..t.len() {
                let dt = t[i] - t[i - 1];
                let e = rr[i - 1] - y[i - 1];
                ise += e * e * dt;
                iae += e.abs() * dt;
            }
            for i in 0..t.len() {
                sq += (rr[i] - y[i]).powi(2);
            }
            let rms = if t.is_empty() {
                0.0
            } else {
                (sq / t.len() as f64).sqrt().to_degrees()
            };
            axes.push(AxisMetrics {
                axis,
                signal: sig,
                steps,
                ise,
                iae,
                rms_error_deg: rms,
            });
        }
    }
    let (mut effort, mut energy) = (0.0, 0.0);
    for w in recs.windows(2) {
        let dt = w[1].t_s - w[0].t_s;
        effort += w[0]
            .duties
            .to_array()
            .iter()
            .map(|d| (d - 50.0).max(0.0).powi(2))
            .sum::<f64>()
            * dt;
        energy += SUPPLY_V * w[0].current_a.to_array().iter().sum::<f64>() * dt;
    }
    RunMetrics {
        axes,
        control_effort: effort,
        energy_j: energy,
        estimator_rms_error: estimator_rms_error(recs),
    }
}

/// RMS of estimate − truth per state component [deg, deg/s, deg, deg/s].
pub fn estimator_rms_error(recs: &[LoopRecord]) -> [f64; 4] {
    let mut s = [0.0; 4];
    for r in recs {
        let a = r.estimate.state.to_array();
        let b = r.truth.to_array();
        for i in 0..4 {
            s[i] += (a[i] - b[i]).powi(2);
        }
    }
    let n = recs.len().max(1) as f64;
    s.map(|v| (v / n).sqrt().to_degrees())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Unit step response of ω_n²/(s² + 2ζω_n s + ω_n²).
    fn second_order(zeta: f64, wn: f64, t: f64) -> f64 {
        let wd = wn * (1.0 - zeta * zeta).sqrt();
        let phi = (1.0 - zeta * zeta).sqrt().atan2(zeta);
        1.0 - (-zeta * wn * t).exp() / (1.0 - zeta * zeta).sqrt() * (wd * t + phi).sin()
    }

    #[test]
    fn second_order_step_with_zeta_half_has_16_3_pct_overshoot_and_analytic_peak_time() {
        let (zeta, wn) = (0.5, 4.0);
        let t: Vec<f64> = (0..20000).map(|i| f64::from(i) * 1e-3).collect();
        let y: Vec<f64> = t.iter().map(|&t| second_order(zeta, wn, t)).collect();
        let r = vec![1.0; t.len()];
        let m = step_metrics(&t, &y, &r, 0.0, 2.0, 0.0).expect("metrics");
        let mp = (-zeta * std::f64::consts::PI / (1.0f64 - zeta * zeta).sqrt()).exp() * 100.0;
        assert!(
            (m.overshoot_pct - mp).abs() < 0.01,
            "{} vs {mp}",
            m.overshoot_pct
        );
        assert!((m.overshoot_pct - 16.3).abs() < 0.05);
        let tp = std::f64::consts::PI / (wn * (1.0f64 - zeta * zeta).sqrt());
        assert!((m.peak_time_s - tp).abs() < 1.5e-3);
        // 2 % settling: last exit of the band, computed by brute force here.
        let last_out = (0..t.len())
            .rev()
            .find(|&i| (y[i] - 1.0).abs() > 0.02)
            .expect("exits band");
        assert!((m.settling_time_s.expect("settles") - t[last_out + 1]).abs() < 1e-12);
        // The classic 4/(ζω_n) estimate is within 20 %.
        assert!((m.settling_time_s.unwrap() - 4.0 / (zeta * wn)).abs() < 0.4);
        assert!(m.steady_state_error_deg < 1e-6);
    }

    #[test]
    fn first_order_step_has_no_overshoot_and_rise_time_ln9_tau() {
        let tau = 0.5;
        let t: Vec<f64> = (0..10000).map(|i| f64::from(i) * 1e-3).collect();
        let y: Vec<f64> = t.iter().map(|&t| -2.0 * (1.0 - (-t / tau).exp())).collect();
        let r = vec![-2.0; t.len()];
        let m = step_metrics(&t, &y, &r, 0.0, 2.0, 0.0).expect("metrics");
        assert!(m.overshoot_pct < 1e-4, "{}", m.overshoot_pct);
        assert!((m.rise_time_s.unwrap() - tau * 9f64.ln()).abs() < 2e-3);
        assert!((m.settling_time_s.unwrap() - tau * 50f64.ln()).abs() < 2e-3);
        assert!((m.ise - 4.0 * tau / 2.0).abs() < 1e-2);
    }

    #[test]
    fn settling_band_is_never_narrower_than_the_encoder_resolution() {
        let t: Vec<f64> = (0..1000).map(|i| f64::from(i) * 1e-2).collect();
        // Response that sits 0.004 off the reference: outside a 2 % band of a 0.1 step
        // (0.002) but inside a 0.005 resolution band.
        let y: Vec<f64> = t
            .iter()
            .map(|&t| if t < 1.0 { 0.0 } else { 0.096 })
            .collect();
        let r = vec![0.1; t.len()];
        assert_eq!(
            step_metrics(&t, &y, &r, 0.0, 2.0, 0.0)
                .unwrap()
                .settling_time_s,
            None
        );
        assert_eq!(
            step_metrics(&t, &y, &r, 0.0, 2.0, 0.005)
                .unwrap()
                .settling_time_s,
            Some(1.0)
        );
    }

    #[test]
    fn settling_about_the_final_value_ignores_a_steady_state_error() {
        // A first-order response that ends 10 % short of the reference: never inside a 2 %
        // band about r, but settled about its own final value at τ·ln(50/0.9) (band 2 % of Δ
        // about y_f = 0.9).
        let tau = 0.4;
        let t: Vec<f64> = (0..20000).map(|i| f64::from(i) * 1e-3).collect();
        let y: Vec<f64> = t.iter().map(|&t| 0.9 * (1.0 - (-t / tau).exp())).collect();
        let r = vec![1.0; t.len()];
        let m = step_metrics(&t, &y, &r, 0.0, 2.0, 0.0).expect("metrics");
        assert_eq!(m.settling_time_s, None);
        let expect = tau * (0.9f64 / 0.02).ln();
        let got = m.settling_time_final_s.expect("settles about y_f");
        assert!((got - expect).abs() < 2e-3, "{got} vs {expect}");
        assert!((m.steady_state_error_deg - 0.1f64.to_degrees()).abs() < 1e-3);
    }
}
