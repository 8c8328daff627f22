//! The Bode figure of a frequency-response measurement (issue 14 item 2): magnitude, phase and
//! coherence over a logarithmic frequency axis, the measurement as points (those at
//! γ² ≤ 0.9 apart, as they say little) and the linearised model as a line, from one
//! [`FrfResult`] (`dtras frf --figures`, the app's Frequency-response tab).
//!
//! Must not: draw, or measure (the result is given).

use super::{Figure, Panel, Series, Style};
use crate::experiments::frf::{FrfResult, FrfRow, COHERENCE_THRESHOLD};
use crate::trajectory::{Axis, Injection};

/// The measurement's axis, injection point and unit of |H|, for titles.
pub fn describe(r: &FrfResult) -> (String, &'static str) {
    let axis = match r.chirp.axis {
        Axis::Pitch => "pitch θ",
        Axis::Yaw => "yaw ψ",
    };
    match r.chirp.inject {
        Injection::Reference => (format!("reference to {axis}"), "rad/rad"),
        Injection::Output => (
            format!("{} motor duty to {axis}", r.motor.as_str()),
            "rad/%",
        ),
    }
}

/// A tick label of a log₁₀ axis at `v`: 10^v to two significant digits (0.1, 0.32, 1, 3.2, 10).
pub fn log10_tick(v: f64) -> String {
    let x = 10f64.powf(v);
    if !x.is_finite() || x <= 0.0 {
        return String::new();
    }
    let decimals = (1.0 - x.log10().floor()).clamp(0.0, 6.0) as usize;
    let s = format!("{x:.decimals$}");
    if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        s
    }
}

fn lg(f: f64) -> f64 {
    f.log10()
}

/// Points of `rows` passing `keep`, at (log₁₀ f, `y`).
fn points(
    rows: &[FrfRow],
    keep: impl Fn(&FrfRow) -> bool,
    y: impl Fn(&FrfRow) -> f64,
) -> Vec<[f64; 2]> {
    rows.iter()
        .filter(|r| keep(r))
        .map(|r| [lg(r.freq_hz), y(r)])
        .collect()
}

/// The measured phase unwrapped along frequency and the model's unwrapped beside it, each
/// continuous, the model shifted by whole turns to start within ±180° of the measurement (so
/// both lines sit on the same branch, as a Bode plot shows them).
pub fn unwrapped(rows: &[FrfRow]) -> (Vec<f64>, Vec<f64>) {
    let unwrap = |v: Vec<f64>| {
        let mut out: Vec<f64> = Vec::with_capacity(v.len());
        let mut offset = 0.0f64;
        for (i, x) in v.iter().enumerate() {
            if i > 0 {
                let d = x + offset - out[i - 1];
                offset -= 360.0 * (d / 360.0).round();
            }
            out.push(x + offset);
        }
        out
    };
    let meas = unwrap(rows.iter().map(|r| r.phase_deg).collect());
    let mut model = unwrap(rows.iter().map(|r| r.model_phase_deg).collect());
    if let (Some(m0), Some(p0)) = (meas.first(), model.first().copied()) {
        let shift = 360.0 * ((m0 - p0) / 360.0).round();
        for v in &mut model {
            *v += shift;
        }
    }
    (meas, model)
}

/// The Bode figure of `r` with file id `id`.
pub fn figure(id: &str, r: &FrfResult) -> Figure {
    let (what, unit) = describe(r);
    let good = |row: &FrfRow| row.coherence > COHERENCE_THRESHOLD;
    let poor = |row: &FrfRow| {
        !matches!(
            row.coherence.partial_cmp(&COHERENCE_THRESHOLD),
            Some(std::cmp::Ordering::Greater)
        )
    };
    let x_label = "frequency [Hz]".to_string();
    let series = |name: &str, points: Vec<[f64; 2]>, style: Style| Series {
        name: name.into(),
        points,
        style,
    };
    let (phase, model_phase) = unwrapped(&r.rows);
    let at = |v: &[f64], keep: &dyn Fn(&FrfRow) -> bool| -> Vec<[f64; 2]> {
        r.rows
            .iter()
            .zip(v)
            .filter(|(row, _)| keep(row))
            .map(|(row, y)| [lg(row.freq_hz), *y])
            .collect()
    };
    let measured = format!("measured (γ² > {COHERENCE_THRESHOLD})");
    let measured_poor = format!("measured (γ² ≤ {COHERENCE_THRESHOLD})");
    let magnitude = Panel {
        title: format!("|H|, {what}"),
        x_label: x_label.clone(),
        y_label: format!("|H| [dB re 1 {unit}]"),
        series: vec![
            series(
                "linearised model",
                points(&r.rows, |_| true, |row| row.model_mag_db),
                Style::Line,
            ),
            series(
                &measured,
                points(&r.rows, good, |row| row.mag_db),
                Style::Points,
            ),
            series(
                &measured_poor,
                points(&r.rows, poor, |row| row.mag_db),
                Style::Points,
            ),
        ],
        x_log10: true,
    };
    let phase_panel = Panel {
        title: format!("phase of H, {what}"),
        x_label: x_label.clone(),
        y_label: "phase [deg]".into(),
        series: vec![
            series("linearised model", at(&model_phase, &|_| true), Style::Line),
            series(&measured, at(&phase, &good), Style::Points),
            series(&measured_poor, at(&phase, &poor), Style::Points),
        ],
        x_log10: true,
    };
    let (lo, hi) = (
        r.rows.first().map_or(0.0, |row| lg(row.freq_hz)),
        r.rows.last().map_or(1.0, |row| lg(row.freq_hz)),
    );
    let coherence = Panel {
        title: "coherence γ²".into(),
        x_label,
        y_label: "γ² [1]".into(),
        series: vec![
            series(
                "γ²",
                points(&r.rows, |_| true, |row| row.coherence),
                Style::Line,
            ),
            series(
                &format!("threshold {COHERENCE_THRESHOLD}"),
                vec![[lo, COHERENCE_THRESHOLD], [hi, COHERENCE_THRESHOLD]],
                Style::Dashed,
            ),
        ],
        x_log10: true,
    };
    // A series with no point (no bin below the threshold, say) would be a legend entry for
    // nothing.
    let mut panels = vec![magnitude, phase_panel, coherence];
    for p in &mut panels {
        p.series.retain(|s| !s.points.is_empty());
    }
    Figure {
        id: id.into(),
        title: format!(
            "Frequency response, {what} (chirp {}-{} Hz, {} s)",
            r.chirp.f0_hz, r.chirp.f1_hz, r.chirp.duration_s
        ),
        panels,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(f: f64, phase: f64, model: f64, coherence: f64) -> FrfRow {
        FrfRow {
            freq_hz: f,
            mag_db: 0.0,
            phase_deg: phase,
            coherence,
            model_mag_db: 0.0,
            model_phase_deg: model,
        }
    }

    #[test]
    fn log_ticks_read_as_frequencies() {
        assert_eq!(log10_tick(-1.0), "0.1");
        assert_eq!(log10_tick(-0.5), "0.32");
        assert_eq!(log10_tick(0.0), "1");
        assert_eq!(log10_tick(0.5), "3.2");
        assert_eq!(log10_tick(1.5), "32");
        assert_eq!(log10_tick(2.0), "100");
    }

    #[test]
    fn phases_unwrap_onto_one_branch() {
        // The measurement wraps from −170° to +170° (really −190°); the model is given a
        // turn away (+190° → −170° …).
        let rows = [
            row(1.0, -150.0, 210.0, 1.0),
            row(2.0, -170.0, 190.0, 1.0),
            row(3.0, 170.0, 170.0, 1.0),
            row(4.0, 150.0, 150.0, 1.0),
        ];
        let (m, p) = unwrapped(&rows);
        assert_eq!(m, vec![-150.0, -170.0, -190.0, -210.0]);
        assert_eq!(p, vec![-150.0, -170.0, -190.0, -210.0]);
    }
}
