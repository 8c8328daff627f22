//! Uncertainty of a least-squares fit from its Jacobian at the optimum (the linearised
//! result, e.g. Seber & Wild, *Nonlinear Regression*, §2.1): with N residuals, p parameters
//! and SSR = Σ r², σ² = SSR / (N − p) and cov(x) = σ² (JᵀJ)⁻¹ for independent residuals, and
//! its sandwich form corrected for residuals correlated in time ([`uncertainty`]); a
//! parameter's covariance in its own unit is D cov(x) D with D = diag(dp/dx). Both assume a
//! response linear in x over ±σ (docs/identification.md says when that fails).
//!
//! Identifiability: JᵀJ is scaled to unit diagonal (a correlation-like matrix C) and a
//! parameter is not identifiable when its column of J is zero (it does not change the
//! response) or C has an eigenvalue below [`RCOND_MIN`] (a combination of parameters does
//! not change it); then the parameter weighing most in that eigenvector is named, and taken
//! out, until the rest is well conditioned.
//!
//! Must not: simulate, or print.

use nalgebra::{DMatrix, SymmetricEigen};
use std::ops::Range;

/// Smallest eigenvalue of the unit-diagonal JᵀJ (relative to its largest) below which the fit
/// calls a parameter not identifiable: σ would be inflated ≥ 10⁴× by correlation alone.
pub const RCOND_MIN: f64 = 1e-8;

/// Indices (into the columns of `jtj`) of parameters these data do not identify, each with
/// the reason, worst first.
pub fn unidentifiable(jtj: &DMatrix<f64>) -> Vec<(usize, String)> {
    let p = jtj.nrows();
    let dmax = (0..p).map(|i| jtj[(i, i)]).fold(0.0, f64::max);
    let mut out: Vec<(usize, String)> = (0..p)
        .filter(|&i| !(jtj[(i, i)] > dmax * 1e-20 && jtj[(i, i)] > 0.0))
        .map(|i| (i, "the recorded responses do not depend on it".to_string()))
        .collect();
    loop {
        let keep: Vec<usize> = (0..p)
            .filter(|i| !out.iter().any(|(j, _)| j == i))
            .collect();
        if keep.len() < 2 {
            return out;
        }
        let c = unit_diagonal(&sub(jtj, &keep));
        let eig = SymmetricEigen::new(c);
        let (kmin, lmin) =
            eig.eigenvalues
                .iter()
                .copied()
                .enumerate()
                .fold(
                    (0, f64::INFINITY),
                    |a, (k, l)| if l < a.1 { (k, l) } else { a },
                );
        let lmax = eig.eigenvalues.iter().copied().fold(0.0, f64::max);
        if lmin > RCOND_MIN * lmax {
            return out;
        }
        let v = eig.eigenvectors.column(kmin);
        let (worst, _) =
            v.iter().enumerate().fold(
                (0, -1.0),
                |a, (k, c)| if c.abs() > a.1 { (k, c.abs()) } else { a },
            );
        out.push((
            keep[worst],
            format!(
                "JᵀJ is near-singular (eigenvalue {:.1e} of its unit-diagonal form): it trades off against the others",
                lmin / lmax.max(f64::MIN_POSITIVE)
            ),
        ));
    }
}

/// The uncertainty of a fit.
#[derive(Debug, Clone, PartialEq)]
pub struct Uncertainty {
    /// Residual standard deviation σ = √(SSR/(N − p)) [residual units].
    pub sigma: f64,
    /// Standard deviation of each parameter in its unit, corrected for the residuals'
    /// correlation in time (the sandwich form, see [`uncertainty`]): the one reported.
    pub std: Vec<f64>,
    /// The same from σ² (JᵀJ)⁻¹ alone (independent residuals), for comparison.
    pub std_white: Vec<f64>,
    /// Correlation matrix (p × p) of the corrected covariance.
    pub correlation: Vec<Vec<f64>>,
    /// Lag window (in samples) used for each residual series.
    pub lags: Vec<usize>,
}

/// Longest lag window [samples] of the correlation correction.
pub const MAX_LAGS: usize = 1000;

/// σ, the parameters' standard deviations and correlations from the Jacobian `j` (N × p, in
/// optimiser coordinates), the residuals `r` (N), the row ranges of each residual series
/// (one per session and axis: residuals of different series are taken as independent) and
/// dp/dx per parameter. None when N ≤ p or JᵀJ is not invertible (check [`unidentifiable`]
/// first).
///
/// Two covariances of x: the textbook σ² (JᵀJ)⁻¹, σ² = SSR/(N − p), which assumes
/// independent residuals, and the one reported, (JᵀJ)⁻¹ S (JᵀJ)⁻¹ · N/(N − p) with
/// S = Σ_series [Γ₀ + Σ_{l=1..M} (1 − l/(M+1)) (Γ_l + Γ_lᵀ)], Γ_l = Σ_k g_{k+l} g_kᵀ,
/// g_k = r_k J_k (Newey & West 1987, Bartlett weights). M per series is the largest, over
/// the components of g, of the first lag at which that component's autocorrelation falls
/// inside its white-noise band 2/√n (at most n/4 and [`MAX_LAGS`]). With independent residuals the two agree; encoder quantisation of a
/// slowly moving beam, or model error, is correlated over many ticks, and then the textbook
/// σ is several times too small (docs/identification.md).
pub fn uncertainty(
    j: &DMatrix<f64>,
    r: &[f64],
    series: &[Range<usize>],
    slopes: &[f64],
) -> Option<Uncertainty> {
    let (n, p) = (j.nrows(), j.ncols());
    if n <= p || slopes.len() != p || r.len() != n {
        return None;
    }
    let ssr: f64 = r.iter().map(|v| v * v).sum();
    let sigma2 = ssr / (n - p) as f64;
    let jtj = j.transpose() * j;
    // Invert the unit-diagonal form: same result, better conditioned.
    let d: Vec<f64> = (0..p).map(|i| jtj[(i, i)].sqrt()).collect();
    if d.iter().any(|v| !(v.is_finite() && *v > 0.0)) {
        return None;
    }
    let c = DMatrix::from_fn(p, p, |a, b| jtj[(a, b)] / (d[a] * d[b]));
    let ci = c.try_inverse()?;
    // (JᵀJ)⁻¹ = D⁻¹ C⁻¹ D⁻¹.
    let inv = DMatrix::from_fn(p, p, |a, b| ci[(a, b)] / (d[a] * d[b]));
    let mut meat = DMatrix::<f64>::zeros(p, p);
    let mut lags = Vec::with_capacity(series.len());
    let g = |k: usize, a: usize| r[k] * j[(k, a)];
    for s in series {
        // The window of the score g = r J: what the sandwich's middle sums over.
        let m = (0..p)
            .map(|a| lag_window(&s.clone().map(|k| g(k, a)).collect::<Vec<_>>()))
            .max()
            .unwrap_or(0);
        lags.push(m);
        for l in 0..=m {
            let w = if l == 0 {
                1.0
            } else {
                1.0 - l as f64 / (m + 1) as f64
            };
            let mut gamma = DMatrix::<f64>::zeros(p, p);
            for k in s.start..s.end.saturating_sub(l) {
                for a in 0..p {
                    let ga = g(k + l, a);
                    for b in 0..p {
                        gamma[(a, b)] += ga * g(k, b);
                    }
                }
            }
            if l == 0 {
                meat += gamma;
            } else {
                meat += (&gamma + gamma.transpose()) * w;
            }
        }
    }
    let dof = n as f64 / (n - p) as f64;
    let sandwich = &inv * meat * &inv * dof;
    let phys = |m: &DMatrix<f64>, a: usize, b: usize| m[(a, b)] * slopes[a] * slopes[b];
    let std: Vec<f64> = (0..p)
        .map(|i| phys(&sandwich, i, i).max(0.0).sqrt())
        .collect();
    let std_white: Vec<f64> = (0..p)
        .map(|i| (sigma2 * phys(&inv, i, i)).max(0.0).sqrt())
        .collect();
    if std.iter().chain(&std_white).any(|s| !s.is_finite()) {
        return None;
    }
    let correlation = (0..p)
        .map(|a| {
            (0..p)
                .map(|b| {
                    let s = std[a] * std[b];
                    if s > 0.0 {
                        (phys(&sandwich, a, b) / s).clamp(-1.0, 1.0)
                    } else if a == b {
                        1.0
                    } else {
                        0.0
                    }
                })
                .collect()
        })
        .collect();
    Some(Uncertainty {
        sigma: sigma2.sqrt(),
        std,
        std_white,
        correlation,
        lags,
    })
}

/// The lag window of a series: the first lag whose sample autocorrelation (of the series
/// less its mean) is inside the white-noise band 2/√n, at most n/4 and [`MAX_LAGS`].
fn lag_window(r: &[f64]) -> usize {
    let n = r.len();
    let cap = (n / 4).min(MAX_LAGS);
    if cap == 0 {
        return 0;
    }
    let mean = r.iter().sum::<f64>() / n as f64;
    let e: Vec<f64> = r.iter().map(|v| v - mean).collect();
    let c0: f64 = e.iter().map(|v| v * v).sum();
    if c0 <= 0.0 {
        return 0;
    }
    let band = 2.0 / (n as f64).sqrt();
    (1..=cap)
        .find(|&l| {
            let cl: f64 = e[l..].iter().zip(&e[..n - l]).map(|(a, b)| a * b).sum();
            cl / c0 < band
        })
        .unwrap_or(cap)
}

fn sub(m: &DMatrix<f64>, keep: &[usize]) -> DMatrix<f64> {
    DMatrix::from_fn(keep.len(), keep.len(), |a, b| m[(keep[a], keep[b])])
}

fn unit_diagonal(m: &DMatrix<f64>) -> DMatrix<f64> {
    let p = m.nrows();
    DMatrix::from_fn(p, p, |a, b| m[(a, b)] / (m[(a, a)] * m[(b, b)]).sqrt())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_straight_line_fit_has_the_textbook_standard_errors() {
        // y = a + b t, t = 0..9: var(b) = σ² / Σ(t − t̄)², var(a) = σ² (1/n + t̄²/Sxx).
        let t: Vec<f64> = (0..10).map(f64::from).collect();
        let j = DMatrix::from_fn(10, 2, |i, k| if k == 0 { 1.0 } else { t[i] });
        // Alternating residuals: no correlation to correct for at any lag the window takes.
        let r: Vec<f64> = (0..10)
            .map(|i| if i % 2 == 0 { 1.0 } else { -1.0 })
            .collect();
        let ssr: f64 = 10.0;
        let u = uncertainty(&j, &r, std::slice::from_ref(&(0..10)), &[1.0, 1.0]).expect("fit");
        let s2 = ssr / 8.0;
        let sxx: f64 = t.iter().map(|v| (v - 4.5).powi(2)).sum();
        assert!((u.sigma - s2.sqrt()).abs() < 1e-15);
        assert!((u.std_white[1] - (s2 / sxx).sqrt()).abs() < 1e-14);
        assert!((u.std_white[0] - (s2 * (0.1 + 4.5 * 4.5 / sxx)).sqrt()).abs() < 1e-14);
        // A slope of 2 per coordinate doubles the standard deviation.
        let u2 = uncertainty(&j, &r, std::slice::from_ref(&(0..10)), &[1.0, 2.0]).expect("fit");
        assert!((u2.std_white[1] - 2.0 * u.std_white[1]).abs() < 1e-14);
        assert!((u2.std[1] - 2.0 * u.std[1]).abs() < 1e-14);
    }

    #[test]
    fn correlated_residuals_widen_the_sandwich_but_not_the_textbook_sigma() {
        // A constant slope fitted to residuals that come in long runs of one sign: the
        // runs do not average out as independent residuals would.
        let n = 400;
        let j = DMatrix::from_fn(n, 1, |_, _| 1.0);
        let runs: Vec<f64> = (0..n)
            .map(|i| if (i / 40) % 2 == 0 { 1.0 } else { -1.0 })
            .collect();
        let white: Vec<f64> = (0..n)
            .map(|i| if i % 2 == 0 { 1.0 } else { -1.0 })
            .collect();
        let ur = uncertainty(&j, &runs, std::slice::from_ref(&(0..n)), &[1.0]).expect("runs");
        let uw = uncertainty(&j, &white, std::slice::from_ref(&(0..n)), &[1.0]).expect("white");
        assert!((ur.std_white[0] - uw.std_white[0]).abs() < 1e-15);
        assert!(ur.lags[0] > 10, "{:?}", ur.lags);
        assert!(
            ur.std[0] > 3.0 * ur.std_white[0],
            "{} vs {}",
            ur.std[0],
            ur.std_white[0]
        );
        // Independent-looking residuals: the two agree within the Bartlett window's effect.
        assert!(
            uw.std[0] <= uw.std_white[0] * 1.05,
            "{} vs {}",
            uw.std[0],
            uw.std_white[0]
        );
    }

    #[test]
    fn a_column_without_effect_and_a_duplicated_column_are_named() {
        let j = DMatrix::from_fn(20, 3, |i, k| match k {
            0 => f64::from(i as u32),
            1 => 0.0,
            _ => 1.0 + (f64::from(i as u32) * 0.3).sin(),
        });
        let bad = unidentifiable(&(j.transpose() * &j));
        assert_eq!(bad.iter().map(|b| b.0).collect::<Vec<_>>(), vec![1]);
        // Columns 0 and 2 the same up to a factor: one of them is flagged.
        let j = DMatrix::from_fn(20, 2, |i, k| {
            f64::from(i as u32) * if k == 0 { 1.0 } else { 3.0 }
        });
        let bad = unidentifiable(&(j.transpose() * &j));
        assert_eq!(bad.len(), 1, "{bad:?}");
        assert!(bad[0].1.contains("near-singular"));
        // Independent columns: nothing flagged.
        let j = DMatrix::from_fn(20, 2, |i, k| if k == 0 { 1.0 } else { f64::from(i as u32) });
        assert!(unidentifiable(&(j.transpose() * &j)).is_empty());
    }
}
