//! Gain and phase margins of a loop transfer L (negative feedback: the loop is 1 + L), read
//! from its frequency response on a logarithmic grid and refined by bisection:
//!
//! - gain crossover f_c: |L(f_c)| = 1; phase margin PM = 180° + ∠L(f_c), ∠ wrapped to
//!   (−180°, 180°]; the smallest over all crossovers is reported;
//! - phase crossover f_180: ∠L = −180° (Im L = 0 with Re L < 0); gain margin
//!   GM = −20 log₁₀|L(f_180)| dB, the one closest to 0 dB is reported.
//!
//! None where a crossover does not occur in the band (e.g. a loop whose gain never reaches
//! 1: infinite phase margin).
//!
//! Must not: extrapolate outside the band it is given.

use super::state_space::StateSpace;
use nalgebra::Complex;

/// Margins of one loop (module doc).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Margins {
    /// Gain margin [dB] (None: no phase crossover in the band).
    pub gain_margin_db: Option<f64>,
    /// Where ∠L = −180° [Hz].
    pub phase_crossover_hz: Option<f64>,
    /// Phase margin [deg] (None: no gain crossover in the band).
    pub phase_margin_deg: Option<f64>,
    /// Where |L| = 1 [Hz].
    pub gain_crossover_hz: Option<f64>,
}

fn bisect(l: &StateSpace, mut a: f64, mut b: f64, f: &dyn Fn(Complex<f64>) -> f64) -> f64 {
    let val = |x: f64| l.siso_response(x).map(f).unwrap_or(f64::NAN);
    let mut fa = val(a);
    for _ in 0..60 {
        let m = (a * b).sqrt();
        let fm = val(m);
        if !fm.is_finite() {
            break;
        }
        if (fm > 0.0) == (fa > 0.0) {
            a = m;
            fa = fm;
        } else {
            b = m;
        }
    }
    (a * b).sqrt()
}

/// Margins of the SISO loop `l` between `f_min_hz` and `f_max_hz` on `points` log-spaced
/// frequencies (at least 16).
pub fn margins(l: &StateSpace, f_min_hz: f64, f_max_hz: f64, points: usize) -> Margins {
    let mut out = Margins::default();
    if !(f_min_hz > 0.0 && f_max_hz > f_min_hz) {
        return out;
    }
    let n = points.max(16);
    let ratio = (f_max_hz / f_min_hz).ln();
    let freqs: Vec<f64> = (0..n)
        .map(|i| f_min_hz * (ratio * i as f64 / (n - 1) as f64).exp())
        .collect();
    let resp: Vec<Option<Complex<f64>>> = freqs.iter().map(|f| l.siso_response(*f).ok()).collect();
    let mag = |h: Complex<f64>| h.norm().ln();
    let imag = |h: Complex<f64>| h.im;
    for i in 1..n {
        let (Some(a), Some(b)) = (resp[i - 1], resp[i]) else {
            continue;
        };
        if (mag(a) > 0.0) != (mag(b) > 0.0) {
            let fc = bisect(l, freqs[i - 1], freqs[i], &mag);
            if let Ok(h) = l.siso_response(fc) {
                let pm = 180.0 + h.arg().to_degrees();
                let pm = if pm > 180.0 { pm - 360.0 } else { pm };
                if out.phase_margin_deg.is_none_or(|p| pm < p) {
                    out.phase_margin_deg = Some(pm);
                    out.gain_crossover_hz = Some(fc);
                }
            }
        }
        if (a.im > 0.0) != (b.im > 0.0) && (a.re < 0.0 || b.re < 0.0) {
            let fp = bisect(l, freqs[i - 1], freqs[i], &imag);
            if let Ok(h) = l.siso_response(fp) {
                if h.re < 0.0 {
                    let gm = -20.0 * h.norm().log10();
                    if out.gain_margin_db.is_none_or(|g| gm.abs() < g.abs()) {
                        out.gain_margin_db = Some(gm);
                        out.phase_crossover_hz = Some(fp);
                    }
                }
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::linear::state_space::Domain;
    use nalgebra::DMatrix;

    #[test]
    fn margins_of_a_known_loop() {
        // L(s) = k / (s (s + 1)(s + 2)) = k / (s³ + 3s² + 2s): phase crossover at ω = √2,
        // where |L| = k/6, so GM = 20 log(6/k).
        let k = 2.0;
        let a = DMatrix::from_row_slice(3, 3, &[0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0, -2.0, -3.0]);
        let b = DMatrix::from_row_slice(3, 1, &[0.0, 0.0, 1.0]);
        let c = DMatrix::from_row_slice(1, 3, &[k, 0.0, 0.0]);
        let l = StateSpace::new(a, b, c, DMatrix::zeros(1, 1), Domain::Continuous).expect("L");
        let m = margins(&l, 0.001, 10.0, 400);
        let gm = m.gain_margin_db.expect("gm");
        assert!((gm - 20.0 * (6.0f64 / k).log10()).abs() < 1e-6, "{gm}");
        let fp = m.phase_crossover_hz.expect("fp");
        assert!((fp - 2f64.sqrt() / std::f64::consts::TAU).abs() < 1e-6);
        // Phase margin: |L(jω)| = 1 → ω⁶ + 5ω⁴ + 4ω² = k², solved numerically here.
        let fc = m.gain_crossover_hz.expect("fc");
        let h = l.siso_response(fc).expect("h");
        assert!((h.norm() - 1.0).abs() < 1e-9);
        let pm = m.phase_margin_deg.expect("pm");
        assert!((pm - (180.0 + h.arg().to_degrees())).abs() < 1e-9 && pm > 0.0);
    }
}
