//! Sign checks of bring-up: guided moves ("tilt the beam up: θ rises") that read live
//! telemetry and turn pass or fail on the sign of the measured change. They catch swapped
//! encoder wires, a UM7 mounted the wrong way round and motors wired to the wrong ESC output
//! before the controller ever runs on them.
//!
//! A check takes its first value as the baseline and decides on the first excursion beyond
//! its threshold: in the expected direction it passes, in the other it fails. The conventions
//! are docs/link-protocol.md's (*Encoders and IMU axes*): +θ main-beam end up, +ψ
//! counter-clockwise from above, gyro y = −θ̇, gyro z = ψ̇ cos θ; the down motor raises θ, the
//! left motor drives +ψ (SPEC §1).
//!
//! Must not: command the rig (the motor checks need the motor test running; the user drives it).

use crate::sim::LoopRecord;

/// What a check measures.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Quantity {
    /// Pitch angle from the encoder [deg].
    ThetaDeg,
    /// Yaw angle from the encoder [deg].
    PsiDeg,
    /// Gyro y [deg/s] (fresh IMU samples only).
    GyroYDps,
    /// Gyro z [deg/s] (fresh IMU samples only).
    GyroZDps,
}

impl Quantity {
    /// The value in `r`, `None` when the record has none (no fresh IMU sample).
    pub fn read(self, r: &LoopRecord) -> Option<f64> {
        match self {
            Self::ThetaDeg => Some(r.truth.theta_rad.to_degrees()),
            Self::PsiDeg => Some(r.truth.psi_rad.to_degrees()),
            Self::GyroYDps => r.imu_fresh.then_some(r.imu.gyro_dps[1]),
            Self::GyroZDps => r.imu_fresh.then_some(r.imu.gyro_dps[2]),
        }
    }
    /// Name with unit, as the panel shows it.
    pub fn label(self) -> &'static str {
        match self {
            Self::ThetaDeg => "θ [°]",
            Self::PsiDeg => "ψ [°]",
            Self::GyroYDps => "gyro y [°/s]",
            Self::GyroZDps => "gyro z [°/s]",
        }
    }
}

/// One guided check.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SignCheck {
    /// What the user does and what should happen.
    pub instruction: &'static str,
    /// What is measured.
    pub quantity: Quantity,
    /// Whether the quantity should rise (else fall).
    pub expect_rise: bool,
    /// Change from the baseline that decides [unit of the quantity].
    pub threshold: f64,
    /// What a failure most likely means.
    pub if_wrong: &'static str,
}

/// Change of angle that decides an encoder check [deg]: far above one count (0.35°), well
/// within a hand's move.
pub const ANGLE_THRESHOLD_DEG: f64 = 3.0;
/// Rate that decides a gyro check [deg/s]: above UM7 noise and a bias not yet calibrated.
pub const RATE_THRESHOLD_DPS: f64 = 10.0;

/// Every check, in the order a rig owner does them (hand moves first, then the motors).
pub const SIGN_CHECKS: [SignCheck; 8] = [
    SignCheck {
        instruction: "Tilt the beam up (main-beam end up): θ rises",
        quantity: Quantity::ThetaDeg,
        expect_rise: true,
        threshold: ANGLE_THRESHOLD_DEG,
        if_wrong: "swap the pitch encoder's A and B wires",
    },
    SignCheck {
        instruction: "Tilt the beam up: gyro y reads negative",
        quantity: Quantity::GyroYDps,
        expect_rise: false,
        threshold: RATE_THRESHOLD_DPS,
        if_wrong: "the UM7 is mounted turned about x or z; fix the mounting",
    },
    SignCheck {
        instruction: "Turn the beam left (CCW from above): ψ rises",
        quantity: Quantity::PsiDeg,
        expect_rise: true,
        threshold: ANGLE_THRESHOLD_DEG,
        if_wrong: "swap the yaw encoder's A and B wires",
    },
    SignCheck {
        instruction: "Turn the beam left: gyro z reads positive",
        quantity: Quantity::GyroZDps,
        expect_rise: true,
        threshold: RATE_THRESHOLD_DPS,
        if_wrong: "the UM7 is mounted upside down; fix the mounting",
    },
    SignCheck {
        instruction: "Motor test, down motor: θ rises",
        quantity: Quantity::ThetaDeg,
        expect_rise: true,
        threshold: ANGLE_THRESHOLD_DEG,
        if_wrong: "down and up ESC outputs swapped, or the propeller/rotation reversed",
    },
    SignCheck {
        instruction: "Motor test, up motor: θ falls",
        quantity: Quantity::ThetaDeg,
        expect_rise: false,
        threshold: ANGLE_THRESHOLD_DEG,
        if_wrong: "down and up ESC outputs swapped, or the propeller/rotation reversed",
    },
    SignCheck {
        instruction: "Motor test, left motor: ψ rises",
        quantity: Quantity::PsiDeg,
        expect_rise: true,
        threshold: ANGLE_THRESHOLD_DEG,
        if_wrong: "left and right ESC outputs swapped, or the propeller/rotation reversed",
    },
    SignCheck {
        instruction: "Motor test, right motor: ψ falls",
        quantity: Quantity::PsiDeg,
        expect_rise: false,
        threshold: ANGLE_THRESHOLD_DEG,
        if_wrong: "left and right ESC outputs swapped, or the propeller/rotation reversed",
    },
];

/// Where a check stands.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Verdict {
    /// No decisive change yet.
    Waiting,
    /// Changed the expected way by `change`.
    Pass {
        /// The measured change at the decision.
        change: f64,
    },
    /// Changed the other way by `change`.
    Fail {
        /// The measured change at the decision.
        change: f64,
    },
}

/// A check in progress over a stream of records.
#[derive(Debug, Clone, PartialEq)]
pub struct SignCheckRun {
    /// The check.
    pub check: SignCheck,
    baseline: Option<f64>,
    /// The latest change from the baseline.
    pub change: f64,
    /// The verdict (fixed once decided).
    pub verdict: Verdict,
}

impl SignCheckRun {
    /// Start a check; its first value is the baseline.
    pub fn new(check: SignCheck) -> Self {
        Self {
            check,
            baseline: None,
            change: 0.0,
            verdict: Verdict::Waiting,
        }
    }

    /// Feed one record; returns the verdict (decided once, then kept).
    pub fn feed(&mut self, r: &LoopRecord) -> Verdict {
        let Some(v) = self.check.quantity.read(r) else {
            return self.verdict;
        };
        if !v.is_finite() {
            return self.verdict;
        }
        // Rates are compared with the rate at rest (a bias that is not yet calibrated
        // cancels); angles with where the beam started.
        let base = *self.baseline.get_or_insert(v);
        self.change = v - base;
        if self.verdict == Verdict::Waiting && self.change.abs() >= self.check.threshold {
            let rose = self.change > 0.0;
            self.verdict = if rose == self.check.expect_rise {
                Verdict::Pass {
                    change: self.change,
                }
            } else {
                Verdict::Fail {
                    change: self.change,
                }
            };
        }
        self.verdict
    }
}

/// A check's verdict over recorded telemetry (from its first record on).
pub fn evaluate(check: SignCheck, records: &[LoopRecord]) -> Verdict {
    let mut run = SignCheckRun::new(check);
    for r in records {
        if run.feed(r) != Verdict::Waiting {
            break;
        }
    }
    run.verdict
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rec(t: f64, theta_deg: f64, psi_deg: f64, gyro: Option<[f64; 3]>) -> LoopRecord {
        let mut r = LoopRecord {
            t_s: t,
            ..Default::default()
        };
        r.truth.theta_rad = theta_deg.to_radians();
        r.truth.psi_rad = psi_deg.to_radians();
        if let Some(g) = gyro {
            r.imu.gyro_dps = g;
            r.imu_fresh = true;
        }
        r
    }

    #[test]
    fn tilting_up_passes_the_theta_check_and_tilting_down_fails_it() {
        let up: Vec<_> = (0..100)
            .map(|i| rec(f64::from(i) * 0.01, -9.0 + f64::from(i) * 0.1, 0.0, None))
            .collect();
        let down: Vec<_> = (0..100)
            .map(|i| rec(f64::from(i) * 0.01, -9.0 - f64::from(i) * 0.1, 0.0, None))
            .collect();
        let check = SIGN_CHECKS[0];
        assert!(
            matches!(evaluate(check, &up), Verdict::Pass { change } if (change - 3.0).abs() < 0.11)
        );
        assert!(matches!(evaluate(check, &down), Verdict::Fail { change } if change < -2.9));
        // A small wobble decides nothing.
        let still: Vec<_> = (0..100)
            .map(|i| rec(0.0, f64::from(i).sin(), 0.0, None))
            .collect();
        assert_eq!(evaluate(check, &still), Verdict::Waiting);
    }

    #[test]
    fn gyro_checks_use_fresh_samples_relative_to_the_rate_at_rest() {
        // Bias −4 °/s on y; pitching up reads −θ̇ (negative) on top of it.
        let mut recs = vec![rec(0.0, 0.0, 0.0, Some([0.0, -4.0, 1.0]))];
        // A stale record (no fresh sample) with a wild value is ignored.
        let mut stale = rec(0.01, 0.0, 0.0, None);
        stale.imu.gyro_dps = [0.0, 100.0, 0.0];
        recs.push(stale);
        recs.push(rec(0.02, 1.0, 0.0, Some([0.0, -20.0, 1.0])));
        let v = evaluate(SIGN_CHECKS[1], &recs);
        assert!(
            matches!(v, Verdict::Pass { change } if (change + 16.0).abs() < 1e-9),
            "{v:?}"
        );
        // Gyro z reads negative while turning left: a UM7 upside down.
        let recs = [
            rec(0.0, 0.0, 0.0, Some([0.0; 3])),
            rec(0.1, 0.0, 5.0, Some([0.0, 0.0, -15.0])),
        ];
        assert!(matches!(
            evaluate(SIGN_CHECKS[3], &recs),
            Verdict::Fail { .. }
        ));
    }

    #[test]
    fn a_decided_check_keeps_its_verdict_and_each_motor_check_expects_its_sign() {
        let mut run = SignCheckRun::new(SIGN_CHECKS[7]); // right motor: ψ falls
        run.feed(&rec(0.0, 0.0, 10.0, None));
        assert!(matches!(
            run.feed(&rec(1.0, 0.0, 6.0, None)),
            Verdict::Pass { .. }
        ));
        // Swinging back afterwards does not undo it.
        assert!(matches!(
            run.feed(&rec(2.0, 0.0, 20.0, None)),
            Verdict::Pass { .. }
        ));
        let rises: Vec<bool> = SIGN_CHECKS[4..].iter().map(|c| c.expect_rise).collect();
        assert_eq!(
            rises,
            [true, false, true, false],
            "down ↑θ, up ↓θ, left ↑ψ, right ↓ψ"
        );
    }
}
