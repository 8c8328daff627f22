//! Quadrature encoders: pitch 256 lines, yaw 300 lines, ×4 counts; quantised, no noise (SPEC §4).
//! Also the rate of an encoder angle ([`EncoderRate`]), as the hardware loop shows it.

use crate::model::RigState;
use serde::{Deserialize, Serialize};
use std::collections::VecDeque;
use std::f64::consts::TAU;

/// Encoder settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EncoderConfig {
    /// Pitch encoder lines per revolution (counts = 4 × lines).
    pub pitch_lines: u32,
    /// Yaw encoder lines per revolution.
    pub yaw_lines: u32,
}

impl Default for EncoderConfig {
    fn default() -> Self {
        Self {
            pitch_lines: 256,
            yaw_lines: 300,
        }
    }
}

/// Encoder counts at one instant (zero at θ = ψ = 0).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct EncoderReading {
    /// Pitch counts.
    pub pitch_counts: i64,
    /// Yaw counts.
    pub yaw_counts: i64,
}

impl EncoderConfig {
    /// Pitch angle per count [rad].
    pub fn pitch_rad_per_count(&self) -> f64 {
        TAU / (4.0 * f64::from(self.pitch_lines))
    }
    /// Yaw angle per count [rad].
    pub fn yaw_rad_per_count(&self) -> f64 {
        TAU / (4.0 * f64::from(self.yaw_lines))
    }
    /// Quantise the true angles (floor towards −∞, as a counter does).
    pub fn read(&self, x: &RigState) -> EncoderReading {
        EncoderReading {
            pitch_counts: (x.theta_rad / self.pitch_rad_per_count()).floor() as i64,
            yaw_counts: (x.psi_rad / self.yaw_rad_per_count()).floor() as i64,
        }
    }
    /// Angles [rad] (θ, ψ) from counts, at the centre of the count's interval.
    pub fn angles_rad(&self, r: &EncoderReading) -> (f64, f64) {
        (
            (r.pitch_counts as f64 + 0.5) * self.pitch_rad_per_count(),
            (r.yaw_counts as f64 + 0.5) * self.yaw_rad_per_count(),
        )
    }
}

/// Window of [`EncoderRate`] [s].
pub const ENCODER_RATE_WINDOW_S: f64 = 0.15;

/// Angular rates (θ̇, ψ̇) from encoder angles: the difference over a sliding window of
/// [`ENCODER_RATE_WINDOW_S`] (the newest sample against the oldest one not older than the
/// window), i.e. the mean of the sample-to-sample differences over the window — a boxcar
/// low-pass with its first zero at 1 / window (6.7 Hz) and a delay of half the window (75 ms;
/// the rate is for display and the arming check, the estimator has its own).
///
/// Why: one count is 0.35° on pitch, so differentiating sample to sample at the rig's
/// 500 Hz turns each count flip at rest into a 176 °/s spike. Over the window a beam at rest
/// whose count dithers across one boundary reads at most one count per window (2.3 °/s on
/// pitch), and a steady motion reads its true rate within the same bound. The window is long
/// enough for that bound to stay under the 0.05 rad/s (2.9 °/s) below which the hardware loop
/// calls the beam still and lets it be armed: a resting beam must not read as moving.
///
/// A sample not later than the last one (the rig's clock restarted or wrapped) or after a gap
/// longer than the window starts the window afresh (rate 0 until the next sample); a
/// non-finite sample is ignored (rate 0).
#[derive(Debug, Clone, Default)]
pub struct EncoderRate {
    /// (t [s], θ [rad], ψ [rad]) of the window, oldest first.
    samples: VecDeque<(f64, f64, f64)>,
}

impl EncoderRate {
    /// An empty window.
    pub fn new() -> Self {
        Self::default()
    }

    /// Forget the window (a new connection).
    pub fn reset(&mut self) {
        self.samples.clear();
    }

    /// Add the angles (θ, ψ) [rad] measured at `t_s` [s]; returns (θ̇, ψ̇) [rad/s].
    pub fn update(&mut self, t_s: f64, theta_rad: f64, psi_rad: f64) -> (f64, f64) {
        if !(t_s.is_finite() && theta_rad.is_finite() && psi_rad.is_finite()) {
            // Nothing to differentiate; keep the window for the next good sample.
            return (0.0, 0.0);
        }
        let restart = self
            .samples
            .back()
            .is_some_and(|&(t, _, _)| t_s <= t || t_s - t > ENCODER_RATE_WINDOW_S);
        if restart {
            self.samples.clear();
        }
        self.samples.push_back((t_s, theta_rad, psi_rad));
        while self
            .samples
            .front()
            .is_some_and(|&(t, _, _)| t_s - t > ENCODER_RATE_WINDOW_S + 1e-9)
        {
            self.samples.pop_front();
        }
        match self.samples.front() {
            Some(&(t0, th0, ps0)) if t_s > t0 => {
                let dt = t_s - t0;
                ((theta_rad - th0) / dt, (psi_rad - ps0) / dt)
            }
            _ => (0.0, 0.0),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A beam at rest exactly on a count boundary, its count flipping at random between the
    /// two neighbours (vibration, electrical noise), read at the rig's 500 Hz: the windowed rate
    /// stays within one count per window, where the sample-to-sample difference spikes to
    /// 176 °/s.
    #[test]
    fn a_quantised_encoder_at_rest_reads_a_rate_within_one_count_per_window() {
        use rand::{Rng, SeedableRng};
        let e = EncoderConfig::default();
        let q = e.pitch_rad_per_count();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let mut f = EncoderRate::new();
        let (mut worst, mut worst_raw) = (0.0f64, 0.0f64);
        let mut prev: Option<f64> = None;
        let dt = 0.002;
        for k in 0..5000 {
            let t = f64::from(k) * dt;
            let x = RigState {
                theta_rad: 100.0 * q + rng.random_range(-0.3..0.3) * q,
                psi_rad: -20.0 * e.yaw_rad_per_count() + rng.random_range(-0.3..0.3) * q,
                ..Default::default()
            };
            let (th, ps) = e.angles_rad(&e.read(&x));
            let (r_th, r_ps) = f.update(t, th, ps);
            if f64::from(k) * dt >= ENCODER_RATE_WINDOW_S {
                worst = worst.max(r_th.abs()).max(r_ps.abs());
            }
            if let Some(p) = prev {
                worst_raw = worst_raw.max(((th - p) / dt).abs());
            }
            prev = Some(th);
        }
        let bound = q / (ENCODER_RATE_WINDOW_S - dt);
        assert!(
            worst_raw.to_degrees() > 150.0,
            "the raw difference spikes: {} °/s",
            worst_raw.to_degrees()
        );
        assert!(
            worst <= bound + 1e-12,
            "{} °/s > {} °/s",
            worst.to_degrees(),
            bound.to_degrees()
        );
        // Under the hardware loop's "still" threshold for arming (0.05 rad/s).
        assert!(bound < 0.05, "{} °/s", bound.to_degrees());
    }

    /// A steady 30 °/s turn reads 30 °/s within one count per window once the window is full,
    /// and a clock that restarts starts the window afresh.
    #[test]
    fn a_steady_motion_reads_its_rate_and_a_restarted_clock_resets_the_window() {
        let e = EncoderConfig::default();
        let mut f = EncoderRate::new();
        let rate = 30f64.to_radians();
        let dt = 0.002;
        let mut last = (0.0, 0.0);
        for k in 0..500 {
            let t = f64::from(k) * dt;
            let x = RigState {
                theta_rad: 0.1 + rate * t,
                psi_rad: -rate * t,
                ..Default::default()
            };
            let (th, ps) = e.angles_rad(&e.read(&x));
            last = f.update(t, th, ps);
        }
        let tol = e.pitch_rad_per_count() / (ENCODER_RATE_WINDOW_S - dt);
        assert!((last.0 - rate).abs() <= tol, "{}", last.0.to_degrees());
        assert!((last.1 + rate).abs() <= tol, "{}", last.1.to_degrees());
        assert_eq!(f.update(0.0, 5.0, 5.0), (0.0, 0.0), "clock restarted");
        let (r, _) = f.update(0.01, 5.0 + 0.01 * rate, 5.0);
        assert!((r - rate).abs() < 1e-9);
    }

    #[test]
    fn quantisation_error_is_at_most_half_a_count() {
        let e = EncoderConfig::default();
        for i in 0..1000 {
            let th = -1.4 + f64::from(i) * 0.0028;
            let x = RigState {
                theta_rad: th,
                psi_rad: -2.0 * th,
                ..Default::default()
            };
            let (t, p) = e.angles_rad(&e.read(&x));
            assert!((t - th).abs() <= 0.5 * e.pitch_rad_per_count() + 1e-12);
            assert!((p + 2.0 * th).abs() <= 0.5 * e.yaw_rad_per_count() + 1e-12);
        }
        assert_eq!(
            e.read(&RigState {
                theta_rad: TAU,
                ..Default::default()
            })
            .pitch_counts,
            1024
        );
    }
}
