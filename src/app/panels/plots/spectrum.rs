//! The spectrum view: the power spectral density (Welch's method, `spectrum::welch::psd`)
//! of any plotted line over the visible time range, in its own window, as PX4's log review
//! shows it: dB re unit²/Hz against frequency, with the strongest peak read out.
//!
//! Must not: compute a transform itself (the core's Welch estimator does), or draw into the
//! plot grid.

use crate::spectrum::welch::{psd, WelchOptions};
use egui_plot::{Line, Plot};

/// Segment lengths offered [samples] (resolution f_s / length).
pub const SEGMENTS: [usize; 5] = [256, 512, 1024, 2048, 4096];

/// A computed spectrum.
#[derive(Debug, Clone, PartialEq)]
pub struct SpectrumLine {
    /// Frequencies [Hz].
    pub freqs_hz: Vec<f64>,
    /// 10·log10(P_xx) [dB re unit²/Hz] (P_xx = 0 drawn at −300 dB).
    pub psd_db: Vec<f64>,
    /// Sample rate [Hz] of the records it came from.
    pub fs_hz: f64,
    /// Records it came from.
    pub records: usize,
    /// The strongest bin above DC: (frequency [Hz], dB).
    pub peak: Option<(f64, f64)>,
}

/// The PSD of samples `v` at times `t` (uniform within 1 %; else an error saying so), with
/// segments of `segment_len` (shortened to the data when they are fewer, at least 64).
pub fn spectrum_of(t: &[f64], v: &[f32], segment_len: usize) -> Result<SpectrumLine, String> {
    let n = t.len().min(v.len());
    if n < 64 {
        return Err(format!("{n} samples in view: zoom out to at least 64"));
    }
    let span = t[n - 1] - t[0];
    if !matches!(span.partial_cmp(&0.0), Some(std::cmp::Ordering::Greater)) {
        return Err("the samples in view have no time span".into());
    }
    let dt = span / (n - 1) as f64;
    let irregular = t[..n]
        .windows(2)
        .any(|w| ((w[1] - w[0]) - dt).abs() > 0.01 * dt);
    if irregular {
        return Err(
            "the samples in view are not evenly spaced (the view reaches into the decimated \
             history): look at a range within the recent full-rate records"
                .into(),
        );
    }
    let fs_hz = 1.0 / dt;
    let x: Vec<f64> = v[..n].iter().map(|&y| f64::from(y)).collect();
    if let Some(i) = x.iter().position(|y| !y.is_finite()) {
        return Err(format!("sample {i} (t = {:.3} s) is not finite", t[i]));
    }
    // Largest power of two ≤ n, at least 64, at most the asked length.
    let fit = 1usize << (usize::BITS - 1 - n.leading_zeros());
    let seg = segment_len.min(fit).max(64);
    let (freqs_hz, pxx) =
        psd(&x, fs_hz, &WelchOptions::with_segment_len(seg)).map_err(|e| e.to_string())?;
    let psd_db: Vec<f64> = pxx
        .iter()
        .map(|p| if *p > 0.0 { 10.0 * p.log10() } else { -300.0 })
        .collect();
    let peak = freqs_hz
        .iter()
        .zip(&psd_db)
        .skip(1)
        .max_by(|a, b| a.1.total_cmp(b.1))
        .map(|(f, d)| (*f, *d));
    Ok(SpectrumLine {
        freqs_hz,
        psd_db,
        fs_hz,
        records: n,
        peak,
    })
}

/// What a spectrum was computed from: slot, segment length, run, first index, range.
type CacheKey = (usize, usize, u64, u64, usize, usize);

/// The spectrum window's state.
#[derive(Debug, Clone, PartialEq)]
pub struct SpectrumView {
    /// Shown.
    pub open: bool,
    /// Series slot (order of [`super::PLOTS`]'s lines).
    pub slot: usize,
    /// Samples per Welch segment.
    pub segment_len: usize,
    /// The last result and what it was computed from.
    cache: Option<(CacheKey, Result<SpectrumLine, String>)>,
}

impl Default for SpectrumView {
    fn default() -> Self {
        Self {
            open: false,
            slot: 0,
            segment_len: 1024,
            cache: None,
        }
    }
}

impl SpectrumView {
    /// The spectrum shown last (None before the window first drew).
    pub fn result(&self) -> Option<&Result<SpectrumLine, String>> {
        self.cache.as_ref().map(|(_, r)| r)
    }

    /// The window. `names` are the lines' "plot · line" labels by slot, `samples(slot)` the
    /// visible samples of one line with its time base, `key` what they depend on.
    pub(super) fn window_ui<'a>(
        &mut self,
        ctx: &egui::Context,
        names: &[(String, &'static str)],
        key: (u64, u64, usize, usize),
        samples: impl Fn(usize) -> (&'a [f64], &'a [f32]),
    ) {
        if !self.open {
            return;
        }
        let mut open = true;
        egui::Window::new("Spectrum")
            .default_size(egui::vec2(560.0, 360.0))
            .open(&mut open)
            .show(ctx, |ui| {
                ui.horizontal(|ui| {
                    ui.label("line");
                    let current = names.get(self.slot).map_or("", |(n, _)| n.as_str());
                    egui::ComboBox::from_id_salt("spectrum_line")
                        .selected_text(current)
                        .width(260.0)
                        .show_ui(ui, |ui| {
                            for (i, (n, _)) in names.iter().enumerate() {
                                ui.selectable_value(&mut self.slot, i, n);
                            }
                        });
                    ui.label("segment");
                    egui::ComboBox::from_id_salt("spectrum_segment")
                        .selected_text(format!("{}", self.segment_len))
                        .show_ui(ui, |ui| {
                            for s in SEGMENTS {
                                ui.selectable_value(&mut self.segment_len, s, format!("{s}"));
                            }
                        });
                });
                let k = (self.slot, self.segment_len, key.0, key.1, key.2, key.3);
                if self.cache.as_ref().is_none_or(|(ck, _)| *ck != k) {
                    let (t, v) = samples(self.slot);
                    self.cache = Some((k, spectrum_of(t, v, self.segment_len)));
                }
                let unit = names.get(self.slot).map_or("", |(_, u)| *u);
                match self.cache.as_ref().map(|(_, r)| r) {
                    Some(Ok(s)) => {
                        ui.label(format!(
                            "Welch PSD of the visible range: {} records at {:.0} Hz, \
                             resolution {:.3} Hz{}",
                            s.records,
                            s.fs_hz,
                            s.freqs_hz.get(1).copied().unwrap_or(0.0),
                            s.peak.map_or(String::new(), |(f, d)| format!(
                                " · peak {f:.2} Hz, {d:.1} dB"
                            ))
                        ));
                        let pts: Vec<[f64; 2]> = s
                            .freqs_hz
                            .iter()
                            .zip(&s.psd_db)
                            .map(|(f, d)| [*f, *d])
                            .collect();
                        let y_label = format!("PSD [dB re {unit}²/Hz]");
                        Plot::new("spectrum_plot")
                            .x_axis_label("frequency [Hz]")
                            .y_axis_label(y_label)
                            .show(ui, |p| p.line(Line::new("PSD", pts).width(1.5)));
                    }
                    Some(Err(e)) => {
                        ui.colored_label(crate::app::fields::ERROR_COLOR, e);
                    }
                    None => {}
                }
            });
        if !open {
            self.open = false;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_sine_peaks_at_its_frequency() {
        let fs = 1000.0;
        let t: Vec<f64> = (0..8000).map(|i| f64::from(i) / fs).collect();
        let v: Vec<f32> = t
            .iter()
            .map(|t| (2.0 * std::f64::consts::PI * 12.5 * t).sin() as f32)
            .collect();
        let s = spectrum_of(&t, &v, 1024).expect("a spectrum");
        assert!((s.fs_hz - fs).abs() < 1e-6);
        let (f, _) = s.peak.expect("a peak");
        assert!((f - 12.5).abs() <= fs / 1024.0, "peak at {f} Hz");
    }

    #[test]
    fn uneven_short_or_non_finite_samples_say_why() {
        let t: Vec<f64> = (0..200).map(|i| f64::from(i * i) * 1e-4).collect();
        let v = vec![0.0f32; 200];
        assert!(spectrum_of(&t, &v, 256)
            .unwrap_err()
            .contains("not evenly spaced"));
        assert!(spectrum_of(&t[..10], &v[..10], 256)
            .unwrap_err()
            .contains("10 samples"));
        let t: Vec<f64> = (0..200).map(|i| f64::from(i) * 1e-3).collect();
        let mut v = vec![0.0f32; 200];
        v[7] = f32::NAN;
        assert!(spectrum_of(&t, &v, 256).unwrap_err().contains("sample 7"));
    }

    #[test]
    fn short_views_use_a_shorter_segment() {
        let t: Vec<f64> = (0..300).map(|i| f64::from(i) * 1e-3).collect();
        let v: Vec<f32> = (0..300).map(|i| (i as f32 * 0.3).sin()).collect();
        let s = spectrum_of(&t, &v, 4096).expect("a spectrum");
        assert_eq!(s.freqs_hz.len(), 256 / 2 + 1);
    }
}
