//! Two time cursors across the plot grid (A and B, as PlotJuggler's and MATLAB's data
//! cursors): where they are, Δt between them, and each line's value at both and its Δy.
//!
//! Must not: draw (the panel does) or read the loop.

/// Which cursor.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Which {
    /// Set by a click.
    A,
    /// Set by Shift+click.
    B,
}

/// The two cursors' times [s] (None: not placed).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Cursors {
    /// Cursor A [s].
    pub a_s: Option<f64>,
    /// Cursor B [s].
    pub b_s: Option<f64>,
}

impl Cursors {
    /// Place a cursor; a non-finite time is ignored.
    pub fn set(&mut self, which: Which, t_s: f64) {
        if !t_s.is_finite() {
            return;
        }
        match which {
            Which::A => self.a_s = Some(t_s),
            Which::B => self.b_s = Some(t_s),
        }
    }

    /// Remove both.
    pub fn clear(&mut self) {
        *self = Self::default();
    }

    /// Whether either is placed.
    pub fn any(&self) -> bool {
        self.a_s.is_some() || self.b_s.is_some()
    }

    /// B − A [s], when both are placed.
    pub fn delta_t_s(&self) -> Option<f64> {
        Some(self.b_s? - self.a_s?)
    }

    /// The readout of the controls row: "A 2.000 s · B 3.250 s · Δt 1.250 s (0.800 Hz)".
    pub fn summary(&self) -> String {
        let mut parts = Vec::new();
        if let Some(a) = self.a_s {
            parts.push(format!("A {a:.3} s"));
        }
        if let Some(b) = self.b_s {
            parts.push(format!("B {b:.3} s"));
        }
        if let Some(dt) = self.delta_t_s() {
            let f = if dt.abs() > 1e-9 {
                format!(" ({:.3} Hz)", 1.0 / dt.abs())
            } else {
                String::new()
            };
            parts.push(format!("Δt {dt:.3} s{f}"));
        }
        parts.join(" · ")
    }
}

/// The value of a sampled line at `at` [s]: the sample at or before `at` when `hold` (a
/// quantised measurement holds its value), else linear between the two samples around it.
/// None outside the samples or where a sample is not finite.
pub fn value_at(t: &[f64], v: &[f32], at: f64, hold: bool) -> Option<f64> {
    let n = t.len().min(v.len());
    let (t, v) = (&t[..n], &v[..n]);
    if n == 0 || !at.is_finite() || at < t[0] || at > t[n - 1] {
        return None;
    }
    // First sample after `at`; the one before it is at or before `at`.
    let i = t.partition_point(|x| *x <= at);
    let lo = i.saturating_sub(1);
    let y0 = f64::from(v[lo]);
    let y = if hold || i >= n || t[i] <= t[lo] {
        y0
    } else {
        let y1 = f64::from(v[i]);
        y0 + (y1 - y0) * (at - t[lo]) / (t[i] - t[lo])
    };
    y.is_finite().then_some(y)
}

/// "Δ+12.34" for a legend entry: B's value less A's, with as many decimals as a span of
/// `scale` needs (at least 3 significant figures of it).
pub fn delta_text(a: f64, b: f64, scale: f64) -> String {
    let d = b - a;
    let decimals = if scale > 0.0 && scale.is_finite() {
        (3.0 - scale.log10().floor()).clamp(0.0, 6.0) as usize
    } else {
        3
    };
    format!("Δ{d:+.decimals$}")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn values_between_samples_are_interpolated_or_held() {
        let t = [0.0, 1.0, 2.0];
        let v = [0.0f32, 10.0, 30.0];
        assert_eq!(value_at(&t, &v, 0.5, false), Some(5.0));
        assert_eq!(value_at(&t, &v, 1.5, false), Some(20.0));
        assert_eq!(value_at(&t, &v, 1.5, true), Some(10.0));
        assert_eq!(value_at(&t, &v, 2.0, false), Some(30.0));
        assert_eq!(value_at(&t, &v, 0.0, true), Some(0.0));
        assert_eq!(value_at(&t, &v, -0.1, false), None);
        assert_eq!(value_at(&t, &v, 2.1, false), None);
        assert_eq!(value_at(&t, &[0.0, f32::NAN, 1.0], 1.0, true), None);
        assert_eq!(value_at(&[], &[], 0.0, true), None);
    }

    #[test]
    fn the_summary_gives_delta_t_and_its_frequency() {
        let mut c = Cursors::default();
        assert!(!c.any());
        c.set(Which::A, 2.0);
        c.set(Which::B, f64::NAN);
        assert_eq!(c.summary(), "A 2.000 s");
        assert_eq!(c.delta_t_s(), None);
        c.set(Which::B, 3.25);
        assert_eq!(c.delta_t_s(), Some(1.25));
        assert_eq!(c.summary(), "A 2.000 s · B 3.250 s · Δt 1.250 s (0.800 Hz)");
        c.clear();
        assert!(!c.any());
    }

    #[test]
    fn deltas_have_the_decimals_their_scale_needs() {
        assert_eq!(delta_text(1.0, 13.345, 40.0), "Δ+12.35");
        assert_eq!(delta_text(1.0, 0.5, 2.0), "Δ-0.500");
        assert_eq!(delta_text(0.0, 250.0, 800.0), "Δ+250.0");
    }
}
