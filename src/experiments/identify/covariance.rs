//! Uncertainty of a least-squares fit from its Jacobian at the optimum (the standard
//! linearised result, e.g. Seber & Wild, *Nonlinear Regression*, §2.1): with N residuals, p
//! parameters and SSR = Σ r², σ² = SSR / (N − p) and cov(x) = σ² (JᵀJ)⁻¹; a parameter's
//! covariance in its own unit is D cov(x) D with D = diag(dp/dx). It assumes residuals that
//! are independent, of equal variance and small enough for the model to be linear in x over
//! ±σ (docs/identification.md says when that fails).
//!
//! Identifiability: JᵀJ is scaled to unit diagonal (a correlation-like matrix C) and a
//! parameter is not identifiable when its column of J is zero (it does not change the
//! response) or C has an eigenvalue below [`RCOND_MIN`] (a combination of parameters does
//! not change it); then the parameter weighing most in that eigenvector is named, and taken
//! out, until the rest is well conditioned.
//!
//! Must not: simulate, or print.

use nalgebra::{DMatrix, SymmetricEigen};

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
        let keep: Vec<usize> = (0..p).filter(|i| !out.iter().any(|(j, _)| j == i)).collect();
        if keep.len() < 2 {
            return out;
        }
        let c = unit_diagonal(&sub(jtj, &keep));
        let eig = SymmetricEigen::new(c);
        let (kmin, lmin) = eig
            .eigenvalues
            .iter()
            .copied()
            .enumerate()
            .fold((0, f64::INFINITY), |a, (k, l)| if l < a.1 { (k, l) } else { a });
        let lmax = eig.eigenvalues.iter().copied().fold(0.0, f64::max);
        if lmin > RCOND_MIN * lmax {
            return out;
        }
        let v = eig.eigenvectors.column(kmin);
        let (worst, _) = v
            .iter()
            .enumerate()
            .fold((0, -1.0), |a, (k, c)| if c.abs() > a.1 { (k, c.abs()) } else { a });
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
    /// Residual standard deviation σ [residual units].
    pub sigma: f64,
    /// Standard deviation of each parameter in its unit.
    pub std: Vec<f64>,
    /// Correlation matrix (p × p).
    pub correlation: Vec<Vec<f64>>,
}

/// σ, the parameters' standard deviations and correlations from the Jacobian `j` (N × p, in
/// optimiser coordinates), the residual sum of squares and dp/dx per parameter. None when
/// N ≤ p or JᵀJ is not invertible (check [`unidentifiable`] first).
pub fn uncertainty(j: &DMatrix<f64>, ssr: f64, slopes: &[f64]) -> Option<Uncertainty> {
    let (n, p) = (j.nrows(), j.ncols());
    if n <= p || slopes.len() != p {
        return None;
    }
    let sigma2 = ssr / (n - p) as f64;
    let jtj = j.transpose() * j;
    // Invert the unit-diagonal form: same result, better conditioned.
    let d: Vec<f64> = (0..p).map(|i| jtj[(i, i)].sqrt()).collect();
    if d.iter().any(|v| !(v.is_finite() && *v > 0.0)) {
        return None;
    }
    let c = DMatrix::from_fn(p, p, |a, b| jtj[(a, b)] / (d[a] * d[b]));
    let ci = c.try_inverse()?;
    let cov = DMatrix::from_fn(p, p, |a, b| {
        sigma2 * ci[(a, b)] / (d[a] * d[b]) * slopes[a] * slopes[b]
    });
    let std: Vec<f64> = (0..p).map(|i| cov[(i, i)].max(0.0).sqrt()).collect();
    if std.iter().any(|s| !s.is_finite()) {
        return None;
    }
    let correlation = (0..p)
        .map(|a| {
            (0..p)
                .map(|b| {
                    let s = std[a] * std[b];
                    if s > 0.0 {
                        (cov[(a, b)] / s).clamp(-1.0, 1.0)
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
        correlation,
    })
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
        let ssr = 8.0;
        let u = uncertainty(&j, ssr, &[1.0, 1.0]).expect("fit");
        let s2 = ssr / 8.0;
        let sxx: f64 = t.iter().map(|v| (v - 4.5).powi(2)).sum();
        assert!((u.sigma - s2.sqrt()).abs() < 1e-15);
        assert!((u.std[1] - (s2 / sxx).sqrt()).abs() < 1e-14);
        assert!((u.std[0] - (s2 * (0.1 + 4.5 * 4.5 / sxx)).sqrt()).abs() < 1e-14);
        // Intercept and slope of a line on t ≥ 0 are negatively correlated.
        assert!(u.correlation[0][1] < -0.8 && u.correlation[0][1] > -1.0);
        // A slope of 2 per coordinate doubles the standard deviation.
        let u2 = uncertainty(&j, ssr, &[1.0, 2.0]).expect("fit");
        assert!((u2.std[1] - 2.0 * u.std[1]).abs() < 1e-14);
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
        let j = DMatrix::from_fn(20, 2, |i, k| f64::from(i as u32) * if k == 0 { 1.0 } else { 3.0 });
        let bad = unidentifiable(&(j.transpose() * &j));
        assert_eq!(bad.len(), 1, "{bad:?}");
        assert!(bad[0].1.contains("near-singular"));
        // Independent columns: nothing flagged.
        let j = DMatrix::from_fn(20, 2, |i, k| if k == 0 { 1.0 } else { f64::from(i as u32) });
        assert!(unidentifiable(&(j.transpose() * &j)).is_empty());
    }
}
