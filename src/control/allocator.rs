//! The control allocator: the one clamp every controller output passes ([0, 100] % and then
//! the duty ceiling, SPEC §6), the active/reactive motor split of thesis eq. 4.4–4.7 (pitch)
//! and 4.11–4.14 (yaw) with the signs of SPEC §1, and the inverse thrust → duty curves that
//! turn a net thrust demand into the duties of one motor pair.
//!
//! Must not: see the true state, hold controller memory.

use crate::propulsion::{MotorCurve, MotorDuties, PerMotor, Propulsion};
use serde::{Deserialize, Serialize};

/// Clamp duties to [0, min(ceiling, 100)] %; non-finite duties become 0 (motor stopped).
pub fn clamp_duties(d: MotorDuties, ceiling_pct: f64) -> MotorDuties {
    d.clamped(ceiling_pct)
}

/// The last step of every controller: any non-finite duty ⇒ all four motors at zero
/// throttle (SPEC §6: never NaN); otherwise the clamp of [`clamp_duties`].
pub fn finish(d: MotorDuties, ceiling_pct: f64) -> MotorDuties {
    if d.is_finite() {
        clamp_duties(d, ceiling_pct)
    } else {
        MotorDuties::zero()
    }
}

/// sgn with sgn(0) = 0 (SPEC §6).
#[inline]
pub fn sgn(x: f64) -> f64 {
    if x > 0.0 {
        1.0
    } else if x < 0.0 {
        -1.0
    } else {
        0.0
    }
}

/// The signals of one axis as the thesis controllers see them: degrees at this boundary
/// (SPEC §1), converted from the SI estimate by the caller.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct AxisSignals {
    /// Position error e = r − y [deg].
    pub e_deg: f64,
    /// Velocity relative to the reference v = ẏ − ṙ [deg/s] (= θ̇ of eq. 4.1 for steps,
    /// where ṙ = 0; = −ė).
    pub v_dps: f64,
    /// Estimated angular acceleration ÿ [deg/s²].
    pub accel_dps2: f64,
}

/// Gains of one motor's CFSF controller (thesis Table 4.1, eq. 4.1–4.2), units in the names.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CfsfMotorGains {
    /// Position gain K_P [1/s]: velocity demand per degree of error.
    pub k_p_per_s: f64,
    /// Velocity gain K_V [1/s]: acceleration demand per deg/s of velocity error.
    pub k_v_per_s: f64,
    /// Acceleration gain K_A [% duty per deg/s²]: duty per deg/s² of acceleration error.
    pub k_a_pct_per_dps2: f64,
    /// Reactive output gain K_R [% duty per deg/s²] applied to eq. 4.2 (the printed eq. 4.2
    /// has no output gain; see docs/control.md).
    pub k_r_pct_per_dps2: f64,
}

/// Duty contributions [% points] of one axis's motor pair: the "positive" motor makes
/// positive torque (down for pitch, left for yaw), the "negative" one the mirror (up, right).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PairDuty {
    /// Active part on the positive motor (u_dac / u_lac).
    pub positive_active: f64,
    /// Reactive part on the positive motor (u_drc / u_lrc).
    pub positive_reactive: f64,
    /// Active part on the negative motor (u_uac / u_rac).
    pub negative_active: f64,
    /// Reactive part on the negative motor (u_urc / u_rrc).
    pub negative_reactive: f64,
}

impl PairDuty {
    /// Total for the positive motor (active + reactive).
    pub fn positive(&self) -> f64 {
        self.positive_active + self.positive_reactive
    }
    /// Total for the negative motor (active + reactive).
    pub fn negative(&self) -> f64 {
        self.negative_active + self.negative_reactive
    }
}

/// Active and reactive CFSF terms of one motor pair, thesis eq. 4.4–4.7 (pitch; eq. 4.11–4.14
/// for yaw are the same with left = down, right = up), in the signs of SPEC §1 and sgn(0) = 0.
///
/// With e = r − y and v = ẏ − ṙ:
/// - positive motor, active (eq. 4.4):  ½(sgn e + 1) · [(e K_P − v) K_V − ÿ] K_A
/// - positive motor, reactive (eq. 4.5): −¼(sgn(−e) + 1)(sgn v − 1) · (e K_P − v) K_V · K_R
/// - negative motor, active (eq. 4.6):  ½(sgn(−e) + 1) · [(−e K_P + v) K_V + ÿ] K_A
/// - negative motor, reactive (eq. 4.7): ¼(sgn e + 1)(sgn v + 1) · (−e K_P + v) K_V · K_R
///
/// Eq. 4.7 and 4.12 are printed with (+e K_P + v); the mirror image of eq. 4.5 (used here, see
/// docs/control.md) is (−e K_P + v). `printed_reactive = true` selects the printed form.
pub fn cfsf_pair(
    s: &AxisSignals,
    pos: &CfsfMotorGains,
    neg: &CfsfMotorGains,
    printed_reactive: bool,
) -> PairDuty {
    let (e, v, a) = (s.e_deg, s.v_dps, s.accel_dps2);
    let se = sgn(e);
    let sv = sgn(v);
    // eq. 4.1 for the positive motor; its mirror for the negative one.
    let pos_vel = e * pos.k_p_per_s - v;
    let neg_vel = -e * neg.k_p_per_s + v;
    let positive_active = 0.5 * (se + 1.0) * (pos_vel * pos.k_v_per_s - a) * pos.k_a_pct_per_dps2; // eq. 4.4
    let positive_reactive =
        -0.25 * (-se + 1.0) * (sv - 1.0) * pos_vel * pos.k_v_per_s * pos.k_r_pct_per_dps2; // eq. 4.5
    let negative_active = 0.5 * (-se + 1.0) * (neg_vel * neg.k_v_per_s + a) * neg.k_a_pct_per_dps2; // eq. 4.6
    let neg_reactive_vel = if printed_reactive {
        e * neg.k_p_per_s + v
    } else {
        neg_vel
    };
    let negative_reactive =
        0.25 * (se + 1.0) * (sv + 1.0) * neg_reactive_vel * neg.k_v_per_s * neg.k_r_pct_per_dps2; // eq. 4.7
    PairDuty {
        positive_active,
        positive_reactive,
        negative_active,
        negative_reactive,
    }
}

/// Inverse of one motor's steady thrust curve: thrust [N] → duty [%], the exact inverse of
/// the piecewise-linear [`MotorCurve::steady_thrust_n`] on its increasing part.
#[derive(Debug, Clone, PartialEq)]
pub struct ThrustInverse {
    thrust_n: Vec<f64>,
    duty_pct: Vec<f64>,
}

impl ThrustInverse {
    /// Build from a motor curve (keeps only strictly increasing thrust points).
    pub fn new(c: &MotorCurve) -> Self {
        let mut thrust_n = Vec::with_capacity(c.thrust_n.len());
        let mut duty_pct = Vec::with_capacity(c.thrust_n.len());
        for (t, d) in c.thrust_n.iter().zip(&c.duty_pct) {
            if !(t.is_finite() && d.is_finite()) {
                continue;
            }
            if thrust_n.last().is_none_or(|last| t > last) {
                thrust_n.push(*t);
                duty_pct.push(*d);
            }
        }
        Self { thrust_n, duty_pct }
    }

    /// Duty [%] at which the motor just starts making thrust (the dead-zone edge: the first
    /// table point, thrust 0). Adding duty from here turns straight into thrust.
    pub fn idle_pct(&self) -> f64 {
        self.duty_pct.first().copied().unwrap_or(50.0)
    }

    /// Largest thrust of the table [N] (saturation).
    pub fn max_thrust_n(&self) -> f64 {
        self.thrust_n.last().copied().unwrap_or(0.0)
    }

    /// Duty [%] giving steady thrust `thrust_n`: the idle duty for T ≤ 0, the last table duty
    /// beyond saturation, linear in between; non-finite ⇒ 0 (stopped).
    pub fn duty_pct(&self, thrust_n: f64) -> f64 {
        if !thrust_n.is_finite() {
            return 0.0;
        }
        let (ts, ds) = (&self.thrust_n, &self.duty_pct);
        let n = ts.len();
        if n == 0 {
            return 0.0;
        }
        if thrust_n <= ts[0] {
            return ds[0];
        }
        if thrust_n >= ts[n - 1] {
            return ds[n - 1];
        }
        for i in 1..n {
            if thrust_n <= ts[i] {
                let f = (thrust_n - ts[i - 1]) / (ts[i] - ts[i - 1]);
                return ds[i - 1] + f * (ds[i] - ds[i - 1]);
            }
        }
        ds[n - 1]
    }
}

/// The four inverse curves.
#[derive(Debug, Clone, PartialEq)]
pub struct Allocator {
    /// Per-motor inverse thrust curves.
    pub inverse: PerMotor<ThrustInverse>,
}

impl Allocator {
    /// Build from the propulsion model of a parameter set.
    pub fn new(p: &Propulsion) -> Self {
        Self {
            inverse: PerMotor {
                down: ThrustInverse::new(&p.curves.down),
                up: ThrustInverse::new(&p.curves.up),
                left: ThrustInverse::new(&p.curves.left),
                right: ThrustInverse::new(&p.curves.right),
            },
        }
    }

    /// Idle (dead-zone edge) duty of every motor [%].
    pub fn idle_pct(&self) -> MotorDuties {
        PerMotor {
            down: self.inverse.down.idle_pct(),
            up: self.inverse.up.idle_pct(),
            left: self.inverse.left.idle_pct(),
            right: self.inverse.right.idle_pct(),
        }
    }

    /// Net thrusts U_θ = T_down − T_up and U_ψ = T_left − T_right [N] (SPEC §1) → duties:
    /// a positive net thrust goes to the positive motor (down / left), whose mirror idles at
    /// its dead-zone edge (zero thrust), and vice versa. Not yet clamped.
    pub fn net_thrust_to_duties(&self, u_theta_n: f64, u_psi_n: f64) -> MotorDuties {
        let inv = &self.inverse;
        let (down, up) = split(u_theta_n, &inv.down, &inv.up);
        let (left, right) = self.yaw_pair_duties(u_psi_n);
        PerMotor {
            down,
            up,
            left,
            right,
        }
    }
}

impl Allocator {
    /// The yaw half of [`Allocator::net_thrust_to_duties`]: (left, right) duties for U_ψ [N].
    pub fn yaw_pair_duties(&self, u_psi_n: f64) -> (f64, f64) {
        split(u_psi_n, &self.inverse.left, &self.inverse.right)
    }
}

fn split(u_n: f64, pos: &ThrustInverse, neg: &ThrustInverse) -> (f64, f64) {
    if u_n >= 0.0 {
        (pos.duty_pct(u_n), neg.idle_pct())
    } else {
        (pos.idle_pct(), neg.duty_pct(-u_n))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn terms() -> CfsfMotorGains {
        CfsfMotorGains {
            k_p_per_s: 3.0,
            k_v_per_s: 10.0,
            k_a_pct_per_dps2: 0.02,
            k_r_pct_per_dps2: 0.01,
        }
    }

    #[test]
    fn reactive_term_acts_only_on_the_motor_opposite_the_active_one() {
        let g = terms();
        let vals = [-40.0, -3.0, -0.1, 0.1, 2.0, 50.0];
        for &e in &vals {
            for &v in &vals {
                for &a in &[-100.0, 0.0, 100.0] {
                    let s = AxisSignals {
                        e_deg: e,
                        v_dps: v,
                        accel_dps2: a,
                    };
                    for printed in [false, true] {
                        let p = cfsf_pair(&s, &g, &g, printed);
                        if e > 0.0 {
                            // down/left active, no reactive there; up/right not active.
                            assert_eq!(p.positive_reactive, 0.0);
                            assert_eq!(p.negative_active, 0.0);
                        } else {
                            assert_eq!(p.negative_reactive, 0.0);
                            assert_eq!(p.positive_active, 0.0);
                        }
                    }
                }
            }
        }
    }

    #[test]
    fn reactive_brakes_only_when_moving_towards_the_reference() {
        let g = terms();
        // Below the reference (e > 0), rising fast (v > K_P e): the up motor brakes.
        let s = AxisSignals {
            e_deg: 5.0,
            v_dps: 40.0,
            accel_dps2: 0.0,
        };
        let p = cfsf_pair(&s, &g, &g, false);
        assert!(p.negative_reactive > 0.0);
        // Rising slowly: the mirrored reactive term is negative (clamped away later).
        let s = AxisSignals { v_dps: 5.0, ..s };
        assert!(cfsf_pair(&s, &g, &g, false).negative_reactive < 0.0);
        // Falling (moving away): no reactive at all.
        let s = AxisSignals { v_dps: -5.0, ..s };
        assert_eq!(cfsf_pair(&s, &g, &g, false).negative_reactive, 0.0);
    }

    #[test]
    fn zero_error_and_rates_give_zero_cfsf_terms() {
        let g = terms();
        let p = cfsf_pair(&AxisSignals::default(), &g, &g, false);
        assert_eq!(p, PairDuty::default());
    }

    #[test]
    fn thrust_inverse_inverts_the_curve() {
        let p = crate::control::test_params();
        let prop = p.propulsion();
        let a = Allocator::new(&prop);
        for t in [0.05, 0.3, 1.0, 2.5] {
            let d = a.inverse.down.duty_pct(t);
            assert!((prop.curves.down.steady_thrust_n(d) - t).abs() < 1e-9);
            let d = a.inverse.up.duty_pct(t);
            assert!((prop.curves.up.steady_thrust_n(d) - t).abs() < 1e-9);
        }
        assert_eq!(a.inverse.down.duty_pct(-1.0), a.inverse.down.idle_pct());
        assert_eq!(a.inverse.down.duty_pct(f64::NAN), 0.0);
    }

    #[test]
    fn net_thrust_goes_to_the_motor_of_its_sign() {
        let p = crate::control::test_params();
        let a = Allocator::new(&p.propulsion());
        let idle = a.idle_pct();
        let d = a.net_thrust_to_duties(0.5, -0.4);
        assert!(d.down > idle.down && d.up == idle.up);
        assert!(d.right > idle.right && d.left == idle.left);
    }

    #[test]
    fn finish_zeroes_everything_on_nan() {
        let d = MotorDuties {
            down: 60.0,
            up: f64::NAN,
            left: 55.0,
            right: 55.0,
        };
        assert_eq!(finish(d, 74.0), MotorDuties::zero());
        let d = MotorDuties::splat(90.0);
        assert_eq!(finish(d, 74.0), MotorDuties::splat(74.0));
    }
}
