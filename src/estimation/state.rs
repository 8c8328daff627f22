//! Named state indices and the fixed-size vector and matrix types every filter uses
//! (x = [θ, θ̇, ψ, ψ̇], SPEC §2), plus the state-and-covariance value a filter hands out and
//! can be reset from.
//!
//! Must not: allocate (every type here is a statically sized nalgebra value).

use crate::model::RigState;
use nalgebra::{SMatrix, SVector};

/// Number of states.
pub const N_STATES: usize = 4;
/// Index of θ [rad].
pub const THETA: usize = 0;
/// Index of θ̇ [rad/s].
pub const THETA_RATE: usize = 1;
/// Index of ψ [rad].
pub const PSI: usize = 2;
/// Index of ψ̇ [rad/s].
pub const PSI_RATE: usize = 3;

/// State vector x = [θ, θ̇, ψ, ψ̇] (SI).
pub type StateVector = SVector<f64, N_STATES>;
/// 4 × 4 matrix (covariances, Jacobians).
pub type StateMatrix = SMatrix<f64, N_STATES, N_STATES>;

/// Convert a rig state into a state vector.
#[inline]
pub fn vector_from_state(x: &RigState) -> StateVector {
    StateVector::from(x.to_array())
}

/// Convert a state vector into a rig state.
#[inline]
pub fn state_from_vector(v: &StateVector) -> RigState {
    RigState::from_array([v[THETA], v[THETA_RATE], v[PSI], v[PSI_RATE]])
}

/// An estimate and its covariance: everything a Kalman filter remembers. `N` is 4 for the
/// rig state, 6 with the disturbance states of `disturbance.rs`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StateAndCovariance<const N: usize = N_STATES> {
    /// x̂ (SI).
    pub x: SVector<f64, N>,
    /// P (SI: rad², (rad/s)², …).
    pub p: SMatrix<f64, N, N>,
}

impl StateAndCovariance {
    /// Start at `x0` with a diagonal covariance `p_diag` (SI).
    pub fn new(x0: &RigState, p_diag: [f64; N_STATES]) -> Self {
        Self {
            x: vector_from_state(x0),
            p: StateMatrix::from_diagonal(&StateVector::from(p_diag)),
        }
    }
}

impl<const N: usize> StateAndCovariance<N> {
    /// Standard deviation of each component √P_ii (SI; NaN-free: negative variances give 0).
    pub fn std_dev(&self) -> [f64; N] {
        let mut s = [0.0; N];
        for (i, v) in s.iter_mut().enumerate() {
            *v = self.p[(i, i)].max(0.0).sqrt();
        }
        s
    }

    /// True when x̂ and P are finite.
    pub fn is_finite(&self) -> bool {
        // Branch-free over the contiguous storage (20–42 numbers, every tick).
        let mut finite = true;
        for v in self.x.as_slice().iter().chain(self.p.as_slice()) {
            finite &= v.is_finite();
        }
        finite
    }
}

/// Degree-based variance diagonal [deg², (deg/s)², deg², (deg/s)²] → SI [rad², (rad/s)², …]
/// (SPEC §5.6: Q and R are given in degree units and converted inside the filter).
#[inline]
pub fn diag_deg2_to_si(d: [f64; N_STATES]) -> [f64; N_STATES] {
    let k = (std::f64::consts::PI / 180.0).powi(2);
    d.map(|v| v * k)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn state_vector_round_trips_and_indices_match_rig_state_order() {
        let x = RigState::from_array([0.1, -0.2, 0.3, -0.4]);
        let v = vector_from_state(&x);
        assert_eq!(v[THETA], 0.1);
        assert_eq!(v[THETA_RATE], -0.2);
        assert_eq!(v[PSI], 0.3);
        assert_eq!(v[PSI_RATE], -0.4);
        assert_eq!(state_from_vector(&v), x);
    }

    #[test]
    fn a_non_finite_number_anywhere_in_the_estimate_is_seen() {
        let ok = StateAndCovariance::new(&RigState::default(), [1e-4; 4]);
        assert!(ok.is_finite());
        for i in 0..4 {
            let mut bad = ok;
            bad.x[i] = f64::NAN;
            assert!(!bad.is_finite(), "x[{i}]");
        }
        for i in 0..16 {
            let mut bad = ok;
            bad.p[i] = if i % 2 == 0 {
                f64::INFINITY
            } else {
                f64::NEG_INFINITY
            };
            assert!(!bad.is_finite(), "P[{i}]");
        }
    }

    #[test]
    fn one_deg2_is_pi_over_180_squared_rad2() {
        let s = diag_deg2_to_si([1.0, 0.02, 0.0, 4.0]);
        assert!((s[0] - (1f64.to_radians()).powi(2)).abs() < 1e-18);
        assert!((s[3] - (2f64.to_radians()).powi(2)).abs() < 1e-18);
        assert_eq!(s[2], 0.0);
    }
}
