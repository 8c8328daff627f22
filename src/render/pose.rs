//! What the rig view draws, as plain values: attitude, reference (for the ghost), motor speeds
//! and thrusts, taken from one [`LoopRecord`]. Must not: hold references into the simulation.

use crate::propulsion::PerMotor;
use crate::sim::LoopRecord;
use std::collections::VecDeque;

/// One frame of the rig: everything the 3D view needs, in SI units.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RigPose {
    /// Time [s] (drives the propeller blade angles).
    pub t_s: f64,
    /// Pitch θ [rad], + = main-beam end up.
    pub theta_rad: f64,
    /// Yaw ψ [rad], + = counter-clockwise seen from above.
    pub psi_rad: f64,
    /// Reference attitude (θ_r, ψ_r) [rad] drawn as a translucent ghost; `None` hides it.
    pub reference_rad: Option<(f64, f64)>,
    /// Motor speeds [rpm].
    pub motor_rpm: PerMotor<f64>,
    /// Motor thrusts [N] (drawn as arrows scaled by thrust).
    pub thrust_n: PerMotor<f64>,
}

impl Default for RigPose {
    fn default() -> Self {
        Self::at_attitude(0.0, 0.0)
    }
}

impl RigPose {
    /// A still rig at (θ, ψ) [rad]: motors stopped, no thrust, no ghost.
    pub fn at_attitude(theta_rad: f64, psi_rad: f64) -> Self {
        Self {
            t_s: 0.0,
            theta_rad,
            psi_rad,
            reference_rad: None,
            motor_rpm: PerMotor::splat(0.0),
            thrust_n: PerMotor::splat(0.0),
        }
    }

    /// A still rig at (θ, ψ) given in degrees (tests, screenshots).
    pub fn at_attitude_deg(theta_deg: f64, psi_deg: f64) -> Self {
        Self::at_attitude(theta_deg.to_radians(), psi_deg.to_radians())
    }

    /// The pose of one loop tick: true attitude, reference, motor speeds and thrusts.
    pub fn from_record(r: &LoopRecord) -> Self {
        Self {
            t_s: r.t_s,
            theta_rad: r.truth.theta_rad,
            psi_rad: r.truth.psi_rad,
            reference_rad: Some((r.reference.theta_rad, r.reference.psi_rad)),
            motor_rpm: r.motor_rpm,
            thrust_n: r.thrust_n,
        }
    }

    /// Blade angle [rad] of each propeller at `t_s` from its motor speed (the down and left
    /// props turn one way, up and right the other, as coaxial pairs do).
    pub fn prop_angle_rad(&self) -> PerMotor<f64> {
        let turn = |rpm: f64, sign: f64| {
            if rpm.is_finite() && self.t_s.is_finite() {
                (sign * rpm / 60.0 * std::f64::consts::TAU * self.t_s)
                    .rem_euclid(std::f64::consts::TAU)
            } else {
                0.0
            }
        };
        PerMotor {
            down: turn(self.motor_rpm.down, 1.0),
            up: turn(self.motor_rpm.up, -1.0),
            left: turn(self.motor_rpm.left, 1.0),
            right: turn(self.motor_rpm.right, -1.0),
        }
    }
}

/// The recent attitudes of the rig, oldest first, for the trail of the main-beam tip.
#[derive(Debug, Clone, PartialEq)]
pub struct RigTrail {
    points: VecDeque<(f64, f64)>,
    capacity: usize,
}

impl Default for RigTrail {
    fn default() -> Self {
        Self::with_capacity(400)
    }
}

impl RigTrail {
    /// An empty trail keeping at most `capacity` attitudes.
    pub fn with_capacity(capacity: usize) -> Self {
        Self {
            points: VecDeque::with_capacity(capacity.min(4096)),
            capacity: capacity.max(2),
        }
    }

    /// Add the attitude of a pose (non-finite attitudes are skipped).
    pub fn push(&mut self, pose: &RigPose) {
        if !(pose.theta_rad.is_finite() && pose.psi_rad.is_finite()) {
            return;
        }
        if self.points.len() == self.capacity {
            self.points.pop_front();
        }
        self.points.push_back((pose.theta_rad, pose.psi_rad));
    }

    /// Forget every point.
    pub fn clear(&mut self) {
        self.points.clear();
    }

    /// The attitudes (θ, ψ) [rad], oldest first.
    pub fn attitudes(&self) -> impl ExactSizeIterator<Item = (f64, f64)> + '_ {
        self.points.iter().copied()
    }

    /// Number of points.
    pub fn len(&self) -> usize {
        self.points.len()
    }

    /// Whether the trail is empty.
    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn trail_keeps_only_its_capacity_and_skips_nan() {
        let mut t = RigTrail::with_capacity(3);
        for i in 0..5 {
            t.push(&RigPose::at_attitude(f64::from(i), 0.0));
        }
        t.push(&RigPose::at_attitude(f64::NAN, 0.0));
        let v: Vec<_> = t.attitudes().map(|a| a.0).collect();
        assert_eq!(v, vec![2.0, 3.0, 4.0]);
    }

    #[test]
    fn prop_angle_is_zero_when_still_and_wraps() {
        let mut p = RigPose::default();
        assert_eq!(p.prop_angle_rad().down, 0.0);
        p.motor_rpm.down = 60.0;
        p.t_s = 1.25;
        assert!((p.prop_angle_rad().down - 0.25 * std::f64::consts::TAU).abs() < 1e-9);
    }
}
