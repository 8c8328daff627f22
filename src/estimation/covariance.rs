//! Covariance maths shared by the Kalman filters: the noise settings Q and R (SPEC §5.6,
//! thesis eq. 3.83), the covariance prediction (eq. 3.72), the measurement update with the
//! Joseph form (eq. 3.73–3.75, written so P stays symmetric positive definite), and checks.
//!
//! Must not: allocate, or change a covariance it has found not positive definite.

use super::state::{diag_deg2_to_si, StateAndCovariance, StateMatrix, StateVector, N_STATES};
use crate::error::SettingError;
use nalgebra::{Cholesky, SMatrix};
use serde::{Deserialize, Serialize};

/// Process and measurement noise of a model-based filter, in the thesis's degree units.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct KalmanConfig {
    /// Diagonal of Q [deg², (deg/s)², deg², (deg/s)²] per IMU period (eq. 3.83: 1e-4 each).
    /// Prediction steps of another length get Q scaled by dt · imu_rate.
    pub q_diag_deg2: [f64; N_STATES],
    /// Diagonal of R [deg², (deg/s)², deg², (deg/s)²] (eq. 3.83: 0.02, 0.5, 0.03, 0.6).
    pub r_diag_deg2: [f64; N_STATES],
    /// Initial standard deviation of every state after a reset [deg or deg/s].
    pub initial_std_deg: f64,
    /// Innovation gate: refuse an update whose normalised innovation z_i/√S_ii exceeds this in
    /// any component (0 = no gate).
    pub gate_sigma: f64,
    /// Linearisation point θ⁰ of the `kf` variant [deg] (ψ⁰ = θ̇⁰ = ψ̇⁰ = 0, hover thrust).
    pub equilibrium_theta_deg: f64,
    /// Thrust input through the motor lag τ_m (true) or at steady motor speed (false).
    pub motor_lag: bool,
    /// Add a random-walk disturbance state per axis (a 6-state filter, `disturbance.rs`;
    /// SPEC §11): the filter then follows a hand or a push the model cannot know.
    pub disturbance_states: bool,
    /// Diagonal of the disturbance states' Q [(deg/s²)², (deg/s²)²] per IMU period.
    pub disturbance_q_diag_dps2_sq: [f64; 2],
    /// Standard deviation of the disturbance states after a reset [deg/s²].
    pub disturbance_initial_std_dps2: f64,
}

impl Default for KalmanConfig {
    fn default() -> Self {
        Self {
            q_diag_deg2: [1e-4; N_STATES],
            r_diag_deg2: [0.02, 0.5, 0.03, 0.6],
            initial_std_deg: 1.0,
            gate_sigma: 0.0,
            equilibrium_theta_deg: 0.0,
            motor_lag: true,
            disturbance_states: false,
            disturbance_q_diag_dps2_sq: [DEFAULT_DISTURBANCE_Q_DPS2_SQ; 2],
            disturbance_initial_std_dps2: DEFAULT_DISTURBANCE_STD_DPS2,
        }
    }
}

/// Default Q of a disturbance state per IMU period [(deg/s²)²] (docs/estimation.md).
pub const DEFAULT_DISTURBANCE_Q_DPS2_SQ: f64 = 100.0;
/// Default initial standard deviation of a disturbance state [deg/s²].
pub const DEFAULT_DISTURBANCE_STD_DPS2: f64 = 100.0;

impl KalmanConfig {
    /// Check the settings; the error's field is relative to this value.
    pub fn validate(&self) -> Result<(), SettingError> {
        for (i, v) in self.q_diag_deg2.iter().enumerate() {
            if !(v.is_finite() && *v >= 0.0) {
                return Err(SettingError::new(
                    format!("q_diag_deg2[{i}]"),
                    format!("must be finite and ≥ 0, got {v}"),
                ));
            }
        }
        for (i, v) in self.r_diag_deg2.iter().enumerate() {
            if !(v.is_finite() && *v > 0.0) {
                return Err(SettingError::new(
                    format!("r_diag_deg2[{i}]"),
                    format!("must be finite and > 0, got {v}"),
                ));
            }
        }
        if !(self.initial_std_deg.is_finite() && self.initial_std_deg > 0.0) {
            return Err(SettingError::new(
                "initial_std_deg",
                format!("must be finite and > 0, got {}", self.initial_std_deg),
            ));
        }
        if !(self.gate_sigma.is_finite() && self.gate_sigma >= 0.0) {
            return Err(SettingError::new(
                "gate_sigma",
                format!("must be finite and ≥ 0, got {}", self.gate_sigma),
            ));
        }
        if !(self.equilibrium_theta_deg.is_finite() && self.equilibrium_theta_deg.abs() < 85.0) {
            return Err(SettingError::new(
                "equilibrium_theta_deg",
                format!(
                    "must be inside the pitch stops (|θ⁰| < 85°), got {}",
                    self.equilibrium_theta_deg
                ),
            ));
        }
        for (i, v) in self.disturbance_q_diag_dps2_sq.iter().enumerate() {
            if !(v.is_finite() && *v >= 0.0) {
                return Err(SettingError::new(
                    format!("disturbance_q_diag_dps2_sq[{i}]"),
                    format!("must be finite and ≥ 0, got {v}"),
                ));
            }
        }
        let d0 = self.disturbance_initial_std_dps2;
        if !(d0.is_finite() && d0 > 0.0) {
            return Err(SettingError::new(
                "disturbance_initial_std_dps2",
                format!("must be finite and > 0, got {d0}"),
            ));
        }
        Ok(())
    }

    /// Q of the disturbance states per IMU period, SI [(rad/s²)²].
    pub fn disturbance_q_si(&self) -> [f64; 2] {
        let k = (std::f64::consts::PI / 180.0).powi(2);
        self.disturbance_q_diag_dps2_sq.map(|v| v * k)
    }

    /// Initial variance of the disturbance states, SI [(rad/s²)²].
    pub fn disturbance_p0_si(&self) -> [f64; 2] {
        [self.disturbance_initial_std_dps2.to_radians().powi(2); 2]
    }

    /// Q per IMU period in SI units.
    pub fn q_si(&self) -> StateMatrix {
        StateMatrix::from_diagonal(&StateVector::from(diag_deg2_to_si(self.q_diag_deg2)))
    }

    /// R in SI units.
    pub fn r_si(&self) -> StateMatrix {
        StateMatrix::from_diagonal(&StateVector::from(diag_deg2_to_si(self.r_diag_deg2)))
    }

    /// Initial covariance diagonal (SI).
    pub fn p0_diag_si(&self) -> [f64; N_STATES] {
        diag_deg2_to_si([self.initial_std_deg.powi(2); N_STATES])
    }
}

/// Why a covariance step was refused.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CovarianceFault {
    /// The innovation covariance S = H P Hᵀ + R is not positive definite.
    InnovationNotPositiveDefinite,
    /// The result was not finite or not positive definite.
    ResultNotPositiveDefinite,
    /// The innovation exceeded the gate.
    Gated,
}

/// What one measurement update did (for logging and tuning).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct UpdateReport {
    /// Innovation y = z − H x̂⁻ (SI).
    pub innovation: [f64; N_STATES],
    /// Diagonal of the innovation covariance S (SI).
    pub innovation_var: [f64; N_STATES],
    /// Largest normalised innovation |y_i|/√S_ii.
    pub gate_ratio: f64,
    /// Whether the update was applied.
    pub accepted: bool,
    /// Normalised innovation squared NIS = yᵀ S⁻¹ y with the full S (`consistency.rs`), when
    /// S was positive definite (always for an applied update); read back from a telemetry
    /// file only when it has the `est_nis_sigma2` column.
    pub nis: Option<f64>,
    /// √det S = Π L_ii of the Cholesky factor S = L Lᵀ (SI units), when S was positive
    /// definite: the innovation likelihood's ln det S = 2 ln √det S without a logarithm per
    /// step. Not in the telemetry.
    pub sqrt_det_s: Option<f64>,
}

impl UpdateReport {
    /// ln det S (SI units), when S was positive definite and √det S is known.
    pub fn ln_det_s(&self) -> Option<f64> {
        self.sqrt_det_s.map(|d| 2.0 * d.ln())
    }
}

/// NIS yᵀ S⁻¹ y = |w|² with L w = y, and √det S = Π L_ii, from the lower Cholesky factor L of
/// S (forward substitution; a few multiplies, no logarithm).
#[inline]
fn nis_terms(l: &StateMatrix, y: &StateVector) -> (f64, f64) {
    let mut w = [0.0; N_STATES];
    let (mut nis, mut sqrt_det) = (0.0, 1.0);
    for i in 0..N_STATES {
        let mut v = y[i];
        for (k, wk) in w.iter().enumerate().take(i) {
            v -= l[(i, k)] * wk;
        }
        let lii = l[(i, i)];
        w[i] = v / lii;
        nis += w[i] * w[i];
        sqrt_det *= lii;
    }
    (nis, sqrt_det)
}

/// Make P exactly symmetric: ½(P + Pᵀ).
#[inline]
pub fn symmetrize<const N: usize>(p: &SMatrix<f64, N, N>) -> SMatrix<f64, N, N> {
    (p + p.transpose()) * 0.5
}

/// True when P is symmetric to `tol` relative to its largest element.
pub fn is_symmetric(p: &StateMatrix, tol: f64) -> bool {
    let scale = p.amax().max(f64::MIN_POSITIVE);
    (p - p.transpose()).amax() <= tol * scale
}

/// True when P is finite, symmetric and positive definite (its Cholesky factor exists).
pub fn is_positive_definite(p: &StateMatrix) -> bool {
    p.iter().all(|v| v.is_finite()) && is_symmetric(p, 1e-9) && Cholesky::new(*p).is_some()
}

/// Covariance prediction P⁻ = F P Fᵀ + Q (thesis eq. 3.72), symmetrised.
#[inline]
pub fn predict_covariance<const N: usize>(
    f: &SMatrix<f64, N, N>,
    p: &SMatrix<f64, N, N>,
    q: &SMatrix<f64, N, N>,
) -> SMatrix<f64, N, N> {
    symmetrize(&(f * p * f.transpose() + q))
}

/// Measurement update with a linear measurement z = H x + v (thesis eq. 3.73–3.75), the
/// covariance in Joseph form P = (I − K H) P⁻ (I − K H)ᵀ + K R Kᵀ, which keeps P symmetric
/// positive definite for any gain. Refused (prior returned unchanged, with the reason) when S
/// is not positive definite, the gate trips, or the result is not finite.
#[allow(non_snake_case)]
pub fn joseph_update(
    prior: &StateAndCovariance,
    z: &StateVector,
    H: &StateMatrix,
    R: &StateMatrix,
    gate_sigma: f64,
) -> (StateAndCovariance, UpdateReport, Option<CovarianceFault>) {
    let P = &prior.p;
    let y = z - H * prior.x;
    let S = symmetrize(&(H * P * H.transpose() + R));
    let mut report = UpdateReport::default();
    for i in 0..N_STATES {
        report.innovation[i] = y[i];
        report.innovation_var[i] = S[(i, i)];
        if S[(i, i)] > 0.0 {
            report.gate_ratio = report.gate_ratio.max(y[i].abs() / S[(i, i)].sqrt());
        }
    }
    let Some(chol) = Cholesky::new(S) else {
        return (
            *prior,
            report,
            Some(CovarianceFault::InnovationNotPositiveDefinite),
        );
    };
    let (nis, sqrt_det_s) = nis_terms(&chol.l(), &y);
    report.nis = Some(nis);
    report.sqrt_det_s = Some(sqrt_det_s);
    if gate_sigma > 0.0 && report.gate_ratio > gate_sigma {
        return (*prior, report, Some(CovarianceFault::Gated));
    }
    // K = P Hᵀ S⁻¹, via the Cholesky solve of S Kᵀ = H P (S and P symmetric).
    let K = chol.solve(&(H * P)).transpose();
    let x = prior.x + K * y;
    let ikh = StateMatrix::identity() - K * H;
    let p = symmetrize(&(ikh * P * ikh.transpose() + K * R * K.transpose()));
    let post = StateAndCovariance { x, p };
    if !plausibly_positive_definite(&post) {
        return (
            *prior,
            report,
            Some(CovarianceFault::ResultNotPositiveDefinite),
        );
    }
    report.accepted = true;
    (post, report, None)
}

/// Cheap per-step guard on an updated covariance: finite, positive diagonal, and every
/// correlation |P_ij| < √(P_ii P_jj). The Joseph form keeps P positive definite in exact
/// arithmetic whenever P⁻ is PSD and R is PD; this catches numerical breakdown without a
/// Cholesky factorisation per step (the tests check full positive definiteness).
#[inline]
fn plausibly_positive_definite<const N: usize>(sc: &StateAndCovariance<N>) -> bool {
    if !sc.is_finite() {
        return false;
    }
    for i in 0..N {
        if sc.p[(i, i)] <= 0.0 {
            return false;
        }
        for j in 0..i {
            if sc.p[(i, j)] * sc.p[(i, j)] >= sc.p[(i, i)] * sc.p[(j, j)] {
                return false;
            }
        }
    }
    true
}

/// Lower Cholesky factor L (S = L Lᵀ) of an N × N matrix (4 for the measurement, 4 or 6 for
/// the UKF's state), written out for the fixed size (the generic factorisation costs several
/// times more per step). `None` unless S is positive definite (every pivot > 0 and finite).
#[inline]
pub fn cholesky<const N: usize>(s: &SMatrix<f64, N, N>) -> Option<SMatrix<f64, N, N>> {
    let mut l = SMatrix::<f64, N, N>::zeros();
    for j in 0..N {
        let mut d = s[(j, j)];
        for k in 0..j {
            d -= l[(j, k)] * l[(j, k)];
        }
        if !(d > 0.0 && d.is_finite()) {
            return None;
        }
        let ljj = d.sqrt();
        l[(j, j)] = ljj;
        let inv = 1.0 / ljj;
        for i in (j + 1)..N {
            let mut v = s[(i, j)];
            for k in 0..j {
                v -= l[(i, k)] * l[(j, k)];
            }
            l[(i, j)] = v * inv;
        }
    }
    Some(l)
}

/// [`cholesky`] of a 4 × 4 matrix (the innovation covariance S).
#[inline]
pub fn cholesky4(s: &StateMatrix) -> Option<StateMatrix> {
    cholesky(s)
}

/// Solve L Lᵀ X = B for X (4 × C) given the 4 × 4 factor from [`cholesky4`].
#[inline]
pub fn cholesky4_solve<const C: usize>(
    l: &StateMatrix,
    b: &SMatrix<f64, N_STATES, C>,
) -> SMatrix<f64, N_STATES, C> {
    let mut x = *b;
    for c in 0..C {
        for i in 0..N_STATES {
            let mut v = x[(i, c)];
            for k in 0..i {
                v -= l[(i, k)] * x[(k, c)];
            }
            x[(i, c)] = v / l[(i, i)];
        }
        for i in (0..N_STATES).rev() {
            let mut v = x[(i, c)];
            for k in (i + 1)..N_STATES {
                v -= l[(k, i)] * x[(k, c)];
            }
            x[(i, c)] = v / l[(i, i)];
        }
    }
    x
}

/// [`joseph_update`] specialised to H = [I₄ 0] (the fused measurement z = x_{0..4} + v, SPEC
/// §5.6; N = 4 is H = I, N = 6 adds the unmeasured disturbance states) and a diagonal R given
/// by `r_diag`: the same result with the identity products left out.
pub fn joseph_update_identity<const N: usize>(
    prior: &StateAndCovariance<N>,
    z: &StateVector,
    r_diag: &StateVector,
    gate_sigma: f64,
) -> (StateAndCovariance<N>, UpdateReport, Option<CovarianceFault>) {
    let p = &prior.p;
    let y: StateVector = z - prior.x.fixed_rows::<N_STATES>(0);
    let mut s: StateMatrix = p.fixed_view::<N_STATES, N_STATES>(0, 0).into_owned();
    for i in 0..N_STATES {
        s[(i, i)] += r_diag[i];
    }
    let mut report = UpdateReport::default();
    for i in 0..N_STATES {
        report.innovation[i] = y[i];
        report.innovation_var[i] = s[(i, i)];
        if s[(i, i)] > 0.0 {
            report.gate_ratio = report.gate_ratio.max(y[i].abs() / s[(i, i)].sqrt());
        }
    }
    let Some(l) = cholesky4(&s) else {
        return (
            *prior,
            report,
            Some(CovarianceFault::InnovationNotPositiveDefinite),
        );
    };
    let (nis, sqrt_det_s) = nis_terms(&l, &y);
    report.nis = Some(nis);
    report.sqrt_det_s = Some(sqrt_det_s);
    if gate_sigma > 0.0 && report.gate_ratio > gate_sigma {
        return (*prior, report, Some(CovarianceFault::Gated));
    }
    // K = P Hᵀ S⁻¹ (N × 4), via S Kᵀ = H P.
    let hp: SMatrix<f64, N_STATES, N> = p.fixed_view::<N_STATES, N>(0, 0).into_owned();
    let k: SMatrix<f64, N, N_STATES> = cholesky4_solve(&l, &hp).transpose();
    let x = prior.x + k * y;
    // I − K H: K H is K in the first four columns.
    let mut ik = SMatrix::<f64, N, N>::identity();
    for j in 0..N_STATES {
        for i in 0..N {
            ik[(i, j)] -= k[(i, j)];
        }
    }
    let mut kr = k;
    for j in 0..N_STATES {
        for i in 0..N {
            kr[(i, j)] *= r_diag[j];
        }
    }
    let pn = ik * p * ik.transpose() + kr * k.transpose();
    let post = StateAndCovariance {
        x,
        p: symmetrize(&pn),
    };
    if !plausibly_positive_definite(&post) {
        return (
            *prior,
            report,
            Some(CovarianceFault::ResultNotPositiveDefinite),
        );
    }
    report.accepted = true;
    (post, report, None)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn spd() -> StateMatrix {
        let a = StateMatrix::from_fn(|i, j| ((i * 7 + j * 3) % 5) as f64 * 0.1 + 0.05);
        a * a.transpose() + StateMatrix::identity() * 0.01
    }

    #[test]
    fn joseph_update_equals_the_textbook_update_for_the_optimal_gain() {
        let prior = StateAndCovariance {
            x: StateVector::new(0.1, 0.2, -0.3, 0.4),
            p: spd(),
        };
        let h = StateMatrix::identity();
        let r = StateMatrix::from_diagonal(&StateVector::new(0.01, 0.02, 0.03, 0.04));
        let z = StateVector::new(0.0, 0.1, 0.0, 0.5);
        let (post, rep, fault) = joseph_update(&prior, &z, &h, &r, 0.0);
        assert!(fault.is_none() && rep.accepted);
        let s = prior.p + r;
        let k = prior.p * s.try_inverse().expect("invertible");
        let x = prior.x + k * (z - prior.x);
        let p = (StateMatrix::identity() - k) * prior.p;
        assert!((post.x - x).amax() < 1e-12);
        assert!((post.p - p).amax() < 1e-12);
        assert!(is_positive_definite(&post.p));
    }

    #[test]
    fn fixed_size_cholesky_matches_nalgebra_and_solves() {
        let s = spd();
        let l = cholesky4(&s).expect("SPD");
        let n = Cholesky::new(s).expect("SPD").l();
        assert!((l - n).amax() < 1e-12);
        let b = StateMatrix::from_fn(|i, j| (i as f64 - j as f64) * 0.3 + 1.0);
        let x = cholesky4_solve(&l, &b);
        assert!((s * x - b).amax() < 1e-10);
        assert!(cholesky4(&(-s)).is_none());
        let mut bad = s;
        bad[(2, 2)] = f64::NAN;
        assert!(cholesky4(&bad).is_none());
    }

    #[test]
    fn identity_update_equals_the_general_joseph_update_with_h_equal_identity() {
        let prior = StateAndCovariance {
            x: StateVector::new(0.1, 0.2, -0.3, 0.4),
            p: spd(),
        };
        let rd = StateVector::new(0.01, 0.02, 0.03, 0.04);
        let z = StateVector::new(0.0, 0.1, 0.0, 0.5);
        let (a, ra, fa) = joseph_update(
            &prior,
            &z,
            &StateMatrix::identity(),
            &StateMatrix::from_diagonal(&rd),
            0.0,
        );
        let (b, rb, fb) = joseph_update_identity(&prior, &z, &rd, 0.0);
        assert_eq!((fa, fb), (None, None));
        assert!((a.x - b.x).amax() < 1e-15 && (a.p - b.p).amax() < 1e-15);
        assert_eq!(ra.innovation, rb.innovation);
        assert!(is_positive_definite(&b.p));
        let (_, _, f) = joseph_update_identity(&prior, &(z * 1e3), &rd, 3.0);
        assert_eq!(f, Some(CovarianceFault::Gated));
    }

    #[test]
    fn the_update_reports_nis_and_sqrt_det_of_the_full_innovation_covariance() {
        let prior = StateAndCovariance {
            x: StateVector::new(0.1, 0.2, -0.3, 0.4),
            p: spd(),
        };
        let rd = StateVector::new(0.01, 0.02, 0.03, 0.04);
        let z = StateVector::new(0.0, 0.1, 0.0, 0.5);
        let s = prior.p + StateMatrix::from_diagonal(&rd);
        let y = z - prior.x;
        let nis = (y.transpose() * s.try_inverse().expect("invertible") * y)[(0, 0)];
        let det = s.determinant();
        let (_, a, _) = joseph_update_identity(&prior, &z, &rd, 0.0);
        let (_, b, _) = joseph_update(
            &prior,
            &z,
            &StateMatrix::identity(),
            &StateMatrix::from_diagonal(&rd),
            0.0,
        );
        for r in [a, b] {
            let n = r.nis.expect("S is positive definite");
            assert!((n - nis).abs() < 1e-9 * nis, "{n} vs {nis}");
            let d = r.sqrt_det_s.expect("S is positive definite");
            assert!((d * d - det).abs() < 1e-9 * det, "{} vs {det}", d * d);
            assert!((r.ln_det_s().expect("known") - det.ln()).abs() < 1e-9);
        }
        // The off-diagonal of S matters: NIS is not the sum of the normalised squares.
        let diag: f64 = (0..4).map(|i| y[i] * y[i] / s[(i, i)]).sum();
        assert!((diag - nis).abs() > 1e-3 * nis);
        // A gated update still reports its NIS; one without a Cholesky factor has none.
        let (_, g, f) = joseph_update_identity(&prior, &(z * 1e3), &rd, 3.0);
        assert_eq!(f, Some(CovarianceFault::Gated));
        assert!(g.nis.is_some_and(|v| v > 9.0));
        let zero = StateAndCovariance {
            x: prior.x,
            p: StateMatrix::zeros(),
        };
        let (_, n, _) = joseph_update(
            &zero,
            &z,
            &StateMatrix::identity(),
            &StateMatrix::zeros(),
            0.0,
        );
        assert_eq!((n.nis, n.sqrt_det_s), (None, None));
    }

    #[test]
    fn update_with_non_positive_definite_innovation_covariance_changes_nothing() {
        let prior = StateAndCovariance {
            x: StateVector::new(0.1, 0.2, -0.3, 0.4),
            p: StateMatrix::zeros(),
        };
        let r = StateMatrix::zeros();
        let (post, rep, fault) = joseph_update(
            &prior,
            &StateVector::zeros(),
            &StateMatrix::identity(),
            &r,
            0.0,
        );
        assert_eq!(fault, Some(CovarianceFault::InnovationNotPositiveDefinite));
        assert!(!rep.accepted);
        assert_eq!(post, prior);
    }

    #[test]
    fn gate_refuses_an_outlier_and_keeps_the_prior() {
        let prior = StateAndCovariance {
            x: StateVector::zeros(),
            p: StateMatrix::identity() * 1e-4,
        };
        let r = StateMatrix::identity() * 1e-4;
        let z = StateVector::new(1.0, 0.0, 0.0, 0.0);
        let (post, rep, fault) = joseph_update(&prior, &z, &StateMatrix::identity(), &r, 5.0);
        assert_eq!(fault, Some(CovarianceFault::Gated));
        assert!(rep.gate_ratio > 50.0);
        assert_eq!(post, prior);
    }

    #[test]
    fn predicted_covariance_is_symmetric_and_positive_definite() {
        let f = StateMatrix::from_fn(|i, j| {
            if i == j {
                1.0
            } else {
                0.01 * (i + 2 * j) as f64
            }
        });
        let p = predict_covariance(&f, &spd(), &(StateMatrix::identity() * 1e-8));
        assert!(is_symmetric(&p, 0.0));
        assert!(is_positive_definite(&p));
        assert!(!is_positive_definite(&(-p)));
    }

    #[test]
    fn default_noise_is_eq_3_83_in_degree_units() {
        let c = KalmanConfig::default();
        assert_eq!(c.r_diag_deg2, [0.02, 0.5, 0.03, 0.6]);
        let r = c.r_si();
        assert!((r[(0, 0)].sqrt().to_degrees() - 0.02f64.sqrt()).abs() < 1e-12);
        assert!(c.validate().is_ok());
        let bad = KalmanConfig {
            r_diag_deg2: [0.02, 0.0, 0.03, 0.6],
            ..Default::default()
        };
        assert_eq!(bad.validate().unwrap_err().field, "r_diag_deg2[1]");
    }
}
