//! Quadrature encoders: pitch 256 lines, yaw 300 lines, ×4 counts; quantised, no noise (SPEC §4).

use crate::model::RigState;
use serde::{Deserialize, Serialize};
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

#[cfg(test)]
mod tests {
    use super::*;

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
