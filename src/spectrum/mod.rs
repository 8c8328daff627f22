//! Spectral estimation of sampled signals: Welch's averaged periodogram ([`welch::psd`]), the
//! cross-spectra of two signals, and from them the H1 frequency-response estimate with its
//! coherence ([`welch::h1`]). The FFTs are realfft's (no hand-written transform).
//!
//! `dtras frf` (issue 14 item 2) and the app's spectrum view call it; it knows nothing of the
//! rig: plain sample slices and a sample rate in, frequencies and spectra out.
//!
//! Must not: import any other module of the crate, allocate per sample inside a segment loop
//! beyond its scratch buffers, or accept non-finite samples.

pub mod welch;

pub use welch::{cross_spectra, h1, psd, CrossSpectra, Detrend, FrequencyResponse, WelchOptions};

/// Why a spectrum could not be computed (every variant carries the offending values).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SpectrumError {
    /// The sample rate is not a finite number > 0.
    #[error("sample rate must be a finite number > 0 Hz, got {fs_hz}")]
    BadSampleRate {
        /// The rate given [Hz].
        fs_hz: f64,
    },
    /// The segment is too short to hold a spectrum.
    #[error("segment length must be at least {min} samples, got {segment_len}")]
    BadSegmentLength {
        /// The length given.
        segment_len: usize,
        /// The least accepted.
        min: usize,
    },
    /// The overlap is not a fraction in [0, 1).
    #[error("overlap must be a fraction in [0, 1), got {overlap}")]
    BadOverlap {
        /// The fraction given.
        overlap: f64,
    },
    /// The signal is shorter than one segment.
    #[error("signal of {len} samples is shorter than one segment of {segment_len}")]
    TooShort {
        /// Samples in the signal.
        len: usize,
        /// Samples per segment.
        segment_len: usize,
    },
    /// The two signals of a cross-spectrum differ in length.
    #[error("input has {x_len} samples but output has {y_len}")]
    LengthMismatch {
        /// Samples of x.
        x_len: usize,
        /// Samples of y.
        y_len: usize,
    },
    /// A sample is NaN or infinite.
    #[error("sample {index} of {signal} is not finite ({value})")]
    NonFinite {
        /// Which signal (`x` or `y`).
        signal: &'static str,
        /// Its index.
        index: usize,
        /// Its value.
        value: f64,
    },
}
