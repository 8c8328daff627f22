//! Welch's method: the signal is cut into segments of `segment_len` samples that overlap by
//! the fraction `overlap`, each segment has its mean removed (optional) and is multiplied by
//! a periodic Hann window, transformed with realfft, and the periodograms are averaged
//! (P. D. Welch, IEEE Trans. Audio Electroacoust. 15(2), 1967).
//!
//! Conventions (one-sided, density scaling, as scipy.signal.welch):
//! - P_xx(f) = 2 ⟨|X(f)|²⟩ / (f_s Σ w²) [unit²/Hz], the factor 2 absent at DC and at the
//!   Nyquist bin of an even segment, so Σ P_xx Δf equals the mean-square of the windowed,
//!   detrended signal (Parseval).
//! - The cross-spectrum is P_yx(f) = 2 ⟨Y(f) X*(f)⟩ / (f_s Σ w²).
//! - H1 = P_yx / P_xx (the least-squares estimate of a linear system's response when the noise
//!   is on the output), coherence γ² = |P_yx|² / (P_xx P_yy) ∈ [0, 1].
//! - Frequencies are k f_s / segment_len for k = 0 … segment_len / 2.
//!
//! Must not: accept non-finite samples (refused with their index), or panic on user input.

use super::SpectrumError;
use realfft::num_complex::Complex;
use realfft::RealFftPlanner;

/// Shortest accepted segment [samples].
pub const MIN_SEGMENT_LEN: usize = 8;

/// What is removed from each segment before windowing.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Detrend {
    /// Nothing.
    None,
    /// The segment's mean (scipy's `detrend='constant'`, the default).
    #[default]
    Mean,
}

/// Welch settings: segment length, overlap and detrending.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WelchOptions {
    /// Samples per segment (the frequency resolution is f_s / segment_len).
    pub segment_len: usize,
    /// Overlap of neighbouring segments as a fraction of a segment, in [0, 1) (default 0.5).
    pub overlap: f64,
    /// Removed from each segment before the window.
    pub detrend: Detrend,
}

impl Default for WelchOptions {
    fn default() -> Self {
        Self {
            segment_len: 1024,
            overlap: 0.5,
            detrend: Detrend::Mean,
        }
    }
}

impl WelchOptions {
    /// Options with `segment_len` samples per segment, half overlap, mean removed.
    pub fn with_segment_len(segment_len: usize) -> Self {
        Self {
            segment_len,
            ..Self::default()
        }
    }

    /// Check the options against a sample rate and a signal length.
    pub fn validate(&self, fs_hz: f64, len: usize) -> Result<(), SpectrumError> {
        if !(fs_hz.is_finite() && fs_hz > 0.0) {
            return Err(SpectrumError::BadSampleRate { fs_hz });
        }
        if self.segment_len < MIN_SEGMENT_LEN {
            return Err(SpectrumError::BadSegmentLength {
                segment_len: self.segment_len,
                min: MIN_SEGMENT_LEN,
            });
        }
        if !(self.overlap.is_finite() && (0.0..1.0).contains(&self.overlap)) {
            return Err(SpectrumError::BadOverlap {
                overlap: self.overlap,
            });
        }
        if len < self.segment_len {
            return Err(SpectrumError::TooShort {
                len,
                segment_len: self.segment_len,
            });
        }
        Ok(())
    }

    /// Samples between the starts of neighbouring segments (at least 1).
    pub fn step(&self) -> usize {
        let overlap = (self.overlap * self.segment_len as f64).round() as usize;
        self.segment_len.saturating_sub(overlap).max(1)
    }

    /// Number of segments that fit in `len` samples (0 when not even one does).
    pub fn segments(&self, len: usize) -> usize {
        if len < self.segment_len || self.segment_len == 0 {
            0
        } else {
            (len - self.segment_len) / self.step() + 1
        }
    }
}

/// The averaged auto- and cross-spectra of an input x and an output y (one-sided, density
/// scaling; see the module doc).
#[derive(Debug, Clone, PartialEq)]
pub struct CrossSpectra {
    /// Frequencies [Hz], k f_s / segment_len.
    pub freqs_hz: Vec<f64>,
    /// P_xx [x²/Hz].
    pub pxx: Vec<f64>,
    /// P_yy [y²/Hz].
    pub pyy: Vec<f64>,
    /// P_yx = 2⟨Y X*⟩ / (f_s Σw²) [x·y/Hz].
    pub pyx: Vec<Complex<f64>>,
    /// Segments averaged.
    pub segments: usize,
}

impl CrossSpectra {
    /// H1 = P_yx / P_xx and γ² = |P_yx|² / (P_xx P_yy) at every frequency (0 where P_xx or
    /// P_yy is 0: no excitation, no estimate).
    pub fn h1(&self) -> FrequencyResponse {
        let n = self.freqs_hz.len();
        let mut h = Vec::with_capacity(n);
        let mut coherence = Vec::with_capacity(n);
        for i in 0..n {
            let (pxx, pyy, pyx) = (self.pxx[i], self.pyy[i], self.pyx[i]);
            if pxx > 0.0 {
                h.push(pyx / pxx);
            } else {
                h.push(Complex::new(0.0, 0.0));
            }
            let den = pxx * pyy;
            coherence.push(if den > 0.0 {
                (pyx.norm_sqr() / den).clamp(0.0, 1.0)
            } else {
                0.0
            });
        }
        FrequencyResponse {
            freqs_hz: self.freqs_hz.clone(),
            h,
            coherence,
        }
    }
}

/// A measured frequency response: complex H(f) with the coherence of each frequency.
#[derive(Debug, Clone, PartialEq)]
pub struct FrequencyResponse {
    /// Frequencies [Hz].
    pub freqs_hz: Vec<f64>,
    /// H(f) [output unit per input unit].
    pub h: Vec<Complex<f64>>,
    /// γ²(f) ∈ [0, 1].
    pub coherence: Vec<f64>,
}

impl FrequencyResponse {
    /// |H| in decibels, 20 log₁₀|H| [dB] (−∞ where H = 0).
    pub fn mag_db(&self) -> Vec<f64> {
        self.h.iter().map(|h| 20.0 * h.norm().log10()).collect()
    }
    /// ∠H in degrees, wrapped to (−180, 180] [deg].
    pub fn phase_deg(&self) -> Vec<f64> {
        self.h.iter().map(|h| h.arg().to_degrees()).collect()
    }
}

fn check_finite(signal: &'static str, v: &[f64]) -> Result<(), SpectrumError> {
    match v.iter().position(|s| !s.is_finite()) {
        Some(index) => Err(SpectrumError::NonFinite {
            signal,
            index,
            value: v[index],
        }),
        None => Ok(()),
    }
}

/// Periodic Hann window w[n] = ½ − ½ cos(2π n / N).
fn hann(n: usize) -> Vec<f64> {
    (0..n)
        .map(|i| 0.5 - 0.5 * (std::f64::consts::TAU * i as f64 / n as f64).cos())
        .collect()
}

/// One-sided density scale of bin k: 2 / (f_s Σw² · segments), 1× at DC and at the Nyquist
/// bin of an even segment.
fn bin_scales(n: usize, fs_hz: f64, window: &[f64], segments: usize) -> Vec<f64> {
    let s2: f64 = window.iter().map(|w| w * w).sum();
    let base = 1.0 / (fs_hz * s2 * segments as f64);
    (0..=n / 2)
        .map(|k| {
            if k == 0 || (n % 2 == 0 && k == n / 2) {
                base
            } else {
                2.0 * base
            }
        })
        .collect()
}

/// Windowed segment starting at `start` into `buf` (mean removed when asked).
fn load_segment(buf: &mut [f64], x: &[f64], start: usize, window: &[f64], detrend: Detrend) {
    let seg = &x[start..start + buf.len()];
    let mean = match detrend {
        Detrend::None => 0.0,
        Detrend::Mean => seg.iter().sum::<f64>() / seg.len() as f64,
    };
    for ((b, s), w) in buf.iter_mut().zip(seg).zip(window) {
        *b = (s - mean) * w;
    }
}

/// Welch power spectral density of `x` sampled at `fs_hz`: returns (frequencies [Hz],
/// P_xx [x²/Hz]), one-sided with density scaling (module doc).
pub fn psd(
    x: &[f64],
    fs_hz: f64,
    options: &WelchOptions,
) -> Result<(Vec<f64>, Vec<f64>), SpectrumError> {
    options.validate(fs_hz, x.len())?;
    check_finite("x", x)?;
    let n = options.segment_len;
    let segments = options.segments(x.len());
    let window = hann(n);
    let mut planner = RealFftPlanner::<f64>::new();
    let fft = planner.plan_fft_forward(n);
    let mut buf = fft.make_input_vec();
    let mut spec = fft.make_output_vec();
    let mut scratch = fft.make_scratch_vec();
    let mut acc = vec![0.0; n / 2 + 1];
    for s in 0..segments {
        load_segment(&mut buf, x, s * options.step(), &window, options.detrend);
        // The lengths come from the plan itself, so the transform cannot fail.
        if fft
            .process_with_scratch(&mut buf, &mut spec, &mut scratch)
            .is_err()
        {
            continue;
        }
        for (a, c) in acc.iter_mut().zip(&spec) {
            *a += c.norm_sqr();
        }
    }
    let scales = bin_scales(n, fs_hz, &window, segments);
    let pxx = acc.iter().zip(&scales).map(|(a, s)| a * s).collect();
    Ok((frequencies(n, fs_hz), pxx))
}

/// Frequencies of the one-sided bins of a `n`-sample segment at `fs_hz` [Hz].
pub fn frequencies(n: usize, fs_hz: f64) -> Vec<f64> {
    (0..=n / 2).map(|k| k as f64 * fs_hz / n as f64).collect()
}

/// Welch auto- and cross-spectra of an input `x` and an output `y` sampled together at
/// `fs_hz` (same segments, same window).
pub fn cross_spectra(
    x: &[f64],
    y: &[f64],
    fs_hz: f64,
    options: &WelchOptions,
) -> Result<CrossSpectra, SpectrumError> {
    if x.len() != y.len() {
        return Err(SpectrumError::LengthMismatch {
            x_len: x.len(),
            y_len: y.len(),
        });
    }
    options.validate(fs_hz, x.len())?;
    check_finite("x", x)?;
    check_finite("y", y)?;
    let n = options.segment_len;
    let segments = options.segments(x.len());
    let window = hann(n);
    let mut planner = RealFftPlanner::<f64>::new();
    let fft = planner.plan_fft_forward(n);
    let mut buf = fft.make_input_vec();
    let mut sx = fft.make_output_vec();
    let mut sy = fft.make_output_vec();
    let mut scratch = fft.make_scratch_vec();
    let bins = n / 2 + 1;
    let (mut pxx, mut pyy) = (vec![0.0; bins], vec![0.0; bins]);
    let mut pyx = vec![Complex::new(0.0, 0.0); bins];
    for s in 0..segments {
        let start = s * options.step();
        load_segment(&mut buf, x, start, &window, options.detrend);
        let ok_x = fft.process_with_scratch(&mut buf, &mut sx, &mut scratch);
        load_segment(&mut buf, y, start, &window, options.detrend);
        let ok_y = fft.process_with_scratch(&mut buf, &mut sy, &mut scratch);
        if ok_x.is_err() || ok_y.is_err() {
            continue;
        }
        for k in 0..bins {
            pxx[k] += sx[k].norm_sqr();
            pyy[k] += sy[k].norm_sqr();
            pyx[k] += sy[k] * sx[k].conj();
        }
    }
    let scales = bin_scales(n, fs_hz, &window, segments);
    for k in 0..bins {
        pxx[k] *= scales[k];
        pyy[k] *= scales[k];
        pyx[k] *= scales[k];
    }
    Ok(CrossSpectra {
        freqs_hz: frequencies(n, fs_hz),
        pxx,
        pyy,
        pyx,
        segments,
    })
}

/// Welch H1 estimate H = P_yx / P_xx of the response from input `x` to output `y`, with the
/// coherence γ² = |P_yx|² / (P_xx P_yy) (module doc).
pub fn h1(
    x: &[f64],
    y: &[f64],
    fs_hz: f64,
    options: &WelchOptions,
) -> Result<FrequencyResponse, SpectrumError> {
    Ok(cross_spectra(x, y, fs_hz, options)?.h1())
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;
    use rand_distr::{Distribution, StandardNormal};

    fn noise(n: usize, seed: u64) -> Vec<f64> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        (0..n).map(|_| StandardNormal.sample(&mut rng)).collect()
    }

    #[test]
    fn psd_of_a_sine_peaks_at_its_frequency_and_keeps_its_power() {
        let fs = 1000.0;
        let f = 62.5; // on a bin of a 1024-sample segment: 64 · 1000 / 1024
        let amp: f64 = 3.0;
        let x: Vec<f64> = (0..20_000)
            .map(|i| amp * (std::f64::consts::TAU * f * f64::from(i) / fs).sin())
            .collect();
        let (freqs, p) = psd(&x, fs, &WelchOptions::with_segment_len(1024)).expect("psd");
        let peak = (0..p.len())
            .max_by(|&a, &b| p[a].total_cmp(&p[b]))
            .expect("bins");
        assert!((freqs[peak] - f).abs() < 1e-9, "peak at {}", freqs[peak]);
        // Parseval: Σ P Δf is the mean square A²/2 (the Hann window spreads it over 3 bins).
        let df = freqs[1] - freqs[0];
        let power: f64 = p.iter().sum::<f64>() * df;
        assert!(
            (power - amp * amp / 2.0).abs() < 1e-3 * amp * amp,
            "{power}"
        );
    }

    #[test]
    fn psd_of_white_noise_is_flat_at_its_variance_over_half_the_rate() {
        let fs = 200.0;
        let sigma = 0.5;
        let x: Vec<f64> = noise(200_000, 3).iter().map(|v| sigma * v).collect();
        let (_, p) = psd(&x, fs, &WelchOptions::with_segment_len(256)).expect("psd");
        // One-sided density of white noise: 2σ²/f_s.
        let level = 2.0 * sigma * sigma / fs;
        let inner = &p[1..p.len() - 1];
        let mean = inner.iter().sum::<f64>() / inner.len() as f64;
        assert!((mean / level - 1.0).abs() < 0.02, "{mean} vs {level}");
        for v in inner {
            assert!((v / level - 1.0).abs() < 0.35, "{v} vs {level}");
        }
    }

    #[test]
    fn h1_of_an_fir_filter_is_its_transfer_function_with_coherence_one() {
        // y[k] = 0.5 x[k] + 0.3 x[k−1] − 0.2 x[k−2]: H(e^{jω}) = 0.5 + 0.3 e^{−jω} − 0.2 e^{−2jω}.
        let x = noise(50_000, 11);
        let y: Vec<f64> = (0..x.len())
            .map(|k| {
                let at = |d: usize| if k >= d { x[k - d] } else { 0.0 };
                0.5 * at(0) + 0.3 * at(1) - 0.2 * at(2)
            })
            .collect();
        let fs = 100.0;
        let r = h1(&x, &y, fs, &WelchOptions::with_segment_len(512)).expect("h1");
        for (i, f) in r.freqs_hz.iter().enumerate().skip(1) {
            let w = std::f64::consts::TAU * f / fs;
            let e = |m: f64| Complex::from_polar(1.0, -m * w);
            let exact = e(0.0) * 0.5 + e(1.0) * 0.3 - e(2.0) * 0.2;
            assert!(
                (r.h[i] - exact).norm() < 2e-3,
                "{f} Hz: {} vs {exact}",
                r.h[i]
            );
            // Not exactly 1: each segment's edges cut the filter's two-sample memory, which
            // shows most where |H| is small; at its zero (H(e^{jπ}) = 0, the last bins) the
            // output is leakage alone and γ² says nothing.
            let floor = match exact.norm() {
                m if m > 0.2 => 0.995,
                m if m > 0.05 => 0.95,
                _ => continue,
            };
            assert!(r.coherence[i] > floor, "{f} Hz: γ² {}", r.coherence[i]);
        }
    }

    #[test]
    fn h1_of_a_first_order_lag_matches_and_noise_lowers_the_coherence() {
        // y[k] = a y[k−1] + (1 − a) x[k]: H(z) = (1 − a) / (1 − a z⁻¹).
        let a = 0.9;
        let x = noise(100_000, 5);
        let mut y = vec![0.0; x.len()];
        for k in 0..x.len() {
            let prev = if k > 0 { y[k - 1] } else { 0.0 };
            y[k] = a * prev + (1.0 - a) * x[k];
        }
        let fs = 1000.0;
        let opts = WelchOptions::with_segment_len(1024);
        let r = h1(&x, &y, fs, &opts).expect("h1");
        for (i, f) in r.freqs_hz.iter().enumerate().skip(1) {
            let z = Complex::from_polar(1.0, -std::f64::consts::TAU * f / fs);
            let exact = Complex::new(1.0 - a, 0.0) / (Complex::new(1.0, 0.0) - z * a);
            let rel = (r.h[i] - exact).norm() / exact.norm();
            // The window's leakage biases the lowest bins most (1.5 % at the first).
            assert!(rel < 0.02, "{f} Hz: {} vs {exact}", r.h[i]);
            assert!(r.coherence[i] > 0.98, "{f} Hz: γ² {}", r.coherence[i]);
        }
        // Output noise as large as the response at high frequency: γ² drops well below 1
        // there, H1 stays unbiased on average.
        let n2 = noise(x.len(), 6);
        let noisy: Vec<f64> = y.iter().zip(&n2).map(|(v, n)| v + 0.05 * n).collect();
        let r2 = h1(&x, &noisy, fs, &opts).expect("h1");
        let hi: Vec<f64> = r2
            .freqs_hz
            .iter()
            .zip(&r2.coherence)
            .filter(|(f, _)| **f > 200.0)
            .map(|(_, c)| *c)
            .collect();
        let mean_hi = hi.iter().sum::<f64>() / hi.len() as f64;
        assert!(mean_hi < 0.9, "mean γ² above 200 Hz with noise: {mean_hi}");
        assert!(r2.coherence.iter().all(|c| (0.0..=1.0).contains(c)));
    }

    #[test]
    fn bad_input_is_refused_with_its_values() {
        let x = vec![0.0; 100];
        let o = WelchOptions::with_segment_len(64);
        assert_eq!(
            psd(&x, 0.0, &o),
            Err(SpectrumError::BadSampleRate { fs_hz: 0.0 })
        );
        assert_eq!(
            psd(&x, 10.0, &WelchOptions::with_segment_len(4)),
            Err(SpectrumError::BadSegmentLength {
                segment_len: 4,
                min: MIN_SEGMENT_LEN
            })
        );
        assert_eq!(
            psd(&x[..10], 10.0, &o),
            Err(SpectrumError::TooShort {
                len: 10,
                segment_len: 64
            })
        );
        let mut bad = x.clone();
        bad[7] = f64::NAN;
        assert!(matches!(
            psd(&bad, 10.0, &o),
            Err(SpectrumError::NonFinite { index: 7, .. })
        ));
        assert_eq!(
            h1(&x, &x[..99], 10.0, &o),
            Err(SpectrumError::LengthMismatch {
                x_len: 100,
                y_len: 99
            })
        );
        let o = WelchOptions { overlap: 1.0, ..o };
        assert_eq!(
            psd(&x, 10.0, &o),
            Err(SpectrumError::BadOverlap { overlap: 1.0 })
        );
    }
}
