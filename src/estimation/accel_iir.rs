//! Angular acceleration estimate (thesis §3.10.4, SPEC §5.7): finite difference of the
//! estimated rate (eq. 3.84) smoothed by a second-order IIR low-pass. The thesis's eq.
//! 3.86–3.87 do not define their coefficients; we use a Butterworth biquad (bilinear transform
//! with pre-warping, Q = 1/√2) whose cut-off is the setting. Its quality is the SNR of eq. 3.85.
//!
//! Must not: allocate per sample.

use crate::error::SettingError;
use serde::{Deserialize, Serialize};
use std::f64::consts::{PI, SQRT_2};

/// Which rate the acceleration is differenced from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum AccelSource {
    /// The filter's estimated rate (smooth; the default).
    #[default]
    EstimatedRate,
    /// The measured (fused gyro) rate, held between IMU samples: thesis §3.10.4's difference
    /// of the gyro rate, so measurement noise reaches the controller as on the rig (SPEC §11).
    MeasuredRate,
}

/// Settings of the acceleration filter (`[estimator.accel]`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct AccelFilterConfig {
    /// Low-pass cut-off [Hz] (must stay below half the control rate).
    pub cutoff_hz: f64,
    /// The rate the acceleration is differenced from.
    pub source: AccelSource,
}

impl Default for AccelFilterConfig {
    fn default() -> Self {
        Self {
            cutoff_hz: 8.0,
            source: AccelSource::EstimatedRate,
        }
    }
}

impl AccelFilterConfig {
    /// Check the settings; the error's field is relative to this value.
    pub fn validate(&self) -> Result<(), SettingError> {
        if !(self.cutoff_hz.is_finite() && self.cutoff_hz > 0.0) {
            return Err(SettingError::new(
                "cutoff_hz",
                format!("must be finite and > 0, got {}", self.cutoff_hz),
            ));
        }
        Ok(())
    }
}

/// Direct-form-I biquad y = b0 x + b1 x₁ + b2 x₂ − a1 y₁ − a2 y₂.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Biquad {
    b: [f64; 3],
    a: [f64; 2],
    x1: f64,
    x2: f64,
    y1: f64,
    y2: f64,
}

impl Biquad {
    /// Second-order Butterworth low-pass at `cutoff_hz` for sample period `dt_s`. The cut-off
    /// is limited to 0.45 of the sample rate so the design stays stable.
    pub fn butterworth_low_pass(cutoff_hz: f64, dt_s: f64) -> Self {
        let fs = 1.0 / dt_s;
        let fc = cutoff_hz.min(0.45 * fs);
        let k = (PI * fc / fs).tan();
        let norm = 1.0 / (1.0 + SQRT_2 * k + k * k);
        let b0 = k * k * norm;
        Self {
            b: [b0, 2.0 * b0, b0],
            a: [
                2.0 * (k * k - 1.0) * norm,
                (1.0 - SQRT_2 * k + k * k) * norm,
            ],
            ..Default::default()
        }
    }

    /// Filter one sample.
    #[inline]
    pub fn filter(&mut self, x: f64) -> f64 {
        let y = self.b[0] * x + self.b[1] * self.x1 + self.b[2] * self.x2
            - self.a[0] * self.y1
            - self.a[1] * self.y2;
        self.x2 = self.x1;
        self.x1 = x;
        self.y2 = self.y1;
        self.y1 = y;
        y
    }

    /// Set the memory as if `v` had been the input and output forever (no start-up step).
    pub fn settle_at(&mut self, v: f64) {
        self.x1 = v;
        self.x2 = v;
        self.y1 = v;
        self.y2 = v;
    }
}

/// Acceleration estimator for both axes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AccelFilter {
    cutoff_hz: f64,
    source: AccelSource,
    dt_s: f64,
    filters: [Biquad; 2],
    prev_rates: [f64; 2],
    raw: [f64; 2],
}

impl AccelFilter {
    /// New filter starting from the rates (θ̇, ψ̇) [rad/s] with zero acceleration.
    pub fn new(cfg: &AccelFilterConfig, rates: [f64; 2]) -> Self {
        Self {
            cutoff_hz: cfg.cutoff_hz,
            source: cfg.source,
            dt_s: 0.0,
            filters: [Biquad::default(); 2],
            prev_rates: rates,
            raw: [0.0; 2],
        }
    }

    /// Restart at rates (θ̇, ψ̇), zero acceleration.
    pub fn reset(&mut self, rates: [f64; 2]) {
        self.prev_rates = rates;
        self.raw = [0.0; 2];
        for f in &mut self.filters {
            f.settle_at(0.0);
        }
    }

    /// Change the cut-off (coefficients are redesigned at the next sample; memory kept).
    pub fn set_config(&mut self, cfg: &AccelFilterConfig) {
        self.source = cfg.source;
        if cfg.cutoff_hz != self.cutoff_hz {
            self.cutoff_hz = cfg.cutoff_hz;
            self.dt_s = 0.0;
        }
    }

    /// Feed the rates at the end of a step of `dt_s`; returns the filtered [θ̈, ψ̈] [rad/s²].
    /// A non-positive or non-finite dt, or non-finite rates, return the last output.
    pub fn update(&mut self, rates: [f64; 2], dt_s: f64) -> [f64; 2] {
        if !(dt_s.is_finite() && dt_s > 0.0 && rates.iter().all(|v| v.is_finite())) {
            return self.output();
        }
        if dt_s != self.dt_s {
            // Redesign for the new period, keeping the memory.
            for f in &mut self.filters {
                let mem = *f;
                *f = Biquad::butterworth_low_pass(self.cutoff_hz, dt_s);
                f.x1 = mem.x1;
                f.x2 = mem.x2;
                f.y1 = mem.y1;
                f.y2 = mem.y2;
            }
            self.dt_s = dt_s;
        }
        let mut out = [0.0; 2];
        for i in 0..2 {
            // Eq. 3.84: θ̈ ≈ Δθ̇ / Δt.
            self.raw[i] = (rates[i] - self.prev_rates[i]) / dt_s;
            out[i] = self.filters[i].filter(self.raw[i]);
        }
        self.prev_rates = rates;
        out
    }

    /// The rate this filter differences (the estimator feeds it accordingly).
    pub fn source(&self) -> AccelSource {
        self.source
    }

    /// Last filtered output [rad/s²].
    pub fn output(&self) -> [f64; 2] {
        [self.filters[0].y1, self.filters[1].y1]
    }

    /// Last unfiltered finite difference [rad/s²] (eq. 3.84).
    pub fn raw(&self) -> [f64; 2] {
        self.raw
    }
}

/// Signal-to-noise ratio in dB (thesis eq. 3.85): 20 log₁₀(X_s / N_s) with X_s the RMS of the
/// reference signal and N_s the RMS of (estimate − reference). `None` for empty or unequal
/// inputs or a zero noise.
pub fn snr_db(reference: &[f64], estimate: &[f64]) -> Option<f64> {
    if reference.is_empty() || reference.len() != estimate.len() {
        return None;
    }
    let n = reference.len() as f64;
    let xs = (reference.iter().map(|v| v * v).sum::<f64>() / n).sqrt();
    let ns = (reference
        .iter()
        .zip(estimate)
        .map(|(r, e)| (e - r).powi(2))
        .sum::<f64>()
        / n)
        .sqrt();
    if ns > 0.0 && xs.is_finite() && ns.is_finite() {
        Some(20.0 * (xs / ns).log10())
    } else {
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn butterworth_has_unit_dc_gain_and_minus_3_db_at_cutoff() {
        let dt = 1.0 / 200.0;
        let fc = 10.0;
        let gain = |f_hz: f64| {
            let mut b = Biquad::butterworth_low_pass(fc, dt);
            let mut peak: f64 = 0.0;
            for k in 0..20000 {
                let y = b.filter((2.0 * PI * f_hz * f64::from(k) * dt).sin());
                if k > 15000 {
                    peak = peak.max(y.abs());
                }
            }
            peak
        };
        let mut b = Biquad::butterworth_low_pass(fc, dt);
        let mut y = 0.0;
        for _ in 0..2000 {
            y = b.filter(1.0);
        }
        assert!((y - 1.0).abs() < 1e-9);
        assert!((gain(fc) - SQRT_2.recip()).abs() < 0.01, "{}", gain(fc));
        assert!(gain(60.0) < 0.05);
    }

    #[test]
    fn differentiating_a_ramp_of_rate_gives_its_slope() {
        let mut f = AccelFilter::new(&AccelFilterConfig::default(), [0.0, 0.0]);
        let dt = 0.005;
        let mut out = [0.0; 2];
        for k in 1..=2000 {
            let t = f64::from(k) * dt;
            out = f.update([2.0 * t, -0.5 * t], dt);
        }
        assert!((out[0] - 2.0).abs() < 1e-9 && (out[1] + 0.5).abs() < 1e-9);
        assert!((f.raw()[0] - 2.0).abs() < 1e-9);
    }

    #[test]
    fn snr_of_eq_3_85_is_20_db_for_a_tenth_rms_error() {
        let r: Vec<f64> = (0..1000).map(|k| (f64::from(k) * 0.01).sin()).collect();
        let e: Vec<f64> = r
            .iter()
            .enumerate()
            .map(|(k, v)| v + if k % 2 == 0 { 0.1 } else { -0.1 } * (0.5f64).sqrt() * 2f64.sqrt())
            .collect();
        let xs = (r.iter().map(|v| v * v).sum::<f64>() / 1000.0).sqrt();
        let snr = snr_db(&r, &e).expect("finite");
        assert!((snr - 20.0 * (xs / 0.1).log10()).abs() < 1e-9);
        assert_eq!(snr_db(&r, &r), None);
        assert_eq!(snr_db(&[], &[]), None);
    }
}
