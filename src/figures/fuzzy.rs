//! Fuzzy-set figures (Fig. 4.8–4.10): the nine input partitions of the error and the error
//! rate and the six output sets of the duty cycle, drawn from the controller's own membership
//! functions (SPEC §6).
//!
//! Must not: draw.

use super::{panel, Assets, FigureError, Panel, Series, Style};
use crate::control::fuzzy::{input_memberships, INPUT_SETS, OUTPUT_SETS, OUTPUT_STEP};

/// Sample spacing of the membership curves [universe units]: every breakpoint (multiples of
/// 22.5 and 20) falls on a sample.
const STEP: f64 = 0.5;

/// μ of input set `j` at x (the controller's function; shoulders beyond ±90).
fn input_mu(j: usize, x: f64) -> f64 {
    let (i, [a, b]) = input_memberships(x);
    if j == i {
        a
    } else if j == i + 1 {
        b
    } else {
        0.0
    }
}

/// μ of output set `k` at DC y (triangles centred 20k, half-width 20).
fn output_mu(k: usize, y: f64) -> f64 {
    (1.0 - (y - OUTPUT_STEP * k as f64).abs() / OUTPUT_STEP).max(0.0)
}

fn curve(name: &str, lo: f64, hi: f64, f: impl Fn(f64) -> f64) -> Series {
    let n = ((hi - lo) / STEP).round() as usize;
    Series {
        name: name.into(),
        points: (0..=n)
            .map(|i| {
                let x = lo + STEP * i as f64;
                [x, f(x)]
            })
            .collect(),
        style: Style::Line,
    }
}

/// Figures 4.8–4.10: input partitions of e and ė (one universe, input scale 1) and the
/// output partition of the duty cycle.
pub(super) fn membership(_assets: &Assets) -> Result<Vec<Panel>, FigureError> {
    let inputs = |_: &str| -> Vec<Series> {
        INPUT_SETS
            .iter()
            .enumerate()
            .map(|(j, n)| curve(n, -112.5, 112.5, |x| input_mu(j, x)))
            .collect()
    };
    let outputs = OUTPUT_SETS
        .iter()
        .enumerate()
        .map(|(k, n)| curve(n, 0.0, 100.0, |y| output_mu(k, y)))
        .collect();
    Ok(vec![
        panel(
            "Fig. 4.8: input partition of the position error",
            "e · k_e [universe; deg at k_e = 1]",
            "membership μ",
            inputs("e"),
        ),
        panel(
            "Fig. 4.9: input partition of the error rate",
            "ė · k_ė [universe; deg/s at k_ė = 1]",
            "membership μ",
            inputs("ė"),
        ),
        panel(
            "Fig. 4.10: output partition of the duty cycle",
            "DC [0, 100]",
            "membership μ",
            outputs,
        ),
    ])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_partitions_sum_to_one_and_peak_at_their_centres() {
        let p = membership(&Assets::shipped()).expect("panels");
        assert_eq!(p.len(), 3);
        assert_eq!(p[0].series.len(), 9);
        assert_eq!(p[2].series.len(), 6);
        // Neighbouring triangles cross at 0.5, so every point's memberships sum to 1.
        for panel in &p {
            let n = panel.series[0].points.len();
            for i in 0..n {
                let sum: f64 = panel.series.iter().map(|s| s.points[i][1]).sum();
                assert!((sum - 1.0).abs() < 1e-12, "{}: {sum}", panel.title);
            }
        }
        // ZE peaks at 0, VPL holds at 1 beyond 90 (shoulder), M peaks at DC 60.
        assert_eq!(input_mu(4, 0.0), 1.0);
        assert_eq!(input_mu(8, 100.0), 1.0);
        assert_eq!(output_mu(3, 60.0), 1.0);
        assert_eq!(output_mu(3, 40.0), 0.0);
    }
}
