//! The plotted values of the history as columns (f32 per series), kept in step with the
//! history's full-rate and decimated tiers so a frame reads compact arrays.
//!
//! Must not: draw, or keep records (only the plotted values).

use super::series::{SeriesContext, PLOTS};
use crate::app::history::History;
use crate::sim::LoopRecord;

/// Every plotted value of the records the history holds, one column per series (f32 is
/// plenty for drawing), kept in step with the history's tiers so a frame reads compact
/// arrays instead of records: the full-rate tier slides with the history's (what it drops
/// is dropped here), the decimated long tier is rebuilt when it changes (≤ `LONG_CAP` rows).
#[derive(Debug, Default)]
pub(super) struct SeriesColumns {
    pub(super) run_id: u64,
    /// Run index of `t[0]`.
    pub(super) first: u64,
    pub(super) ctx_bits: (u64, u64),
    pub(super) t: Vec<f64>,
    pub(super) cols: Vec<Vec<f32>>,
    /// What the long tier was built from: (length, time of its last record).
    pub(super) long_key: (usize, u64),
    pub(super) long_t: Vec<f64>,
    pub(super) long_cols: Vec<Vec<f32>>,
}

fn fill_columns(recs: &[LoopRecord], ctx: &SeriesContext, t: &mut Vec<f64>, cols: &mut [Vec<f32>]) {
    t.extend(recs.iter().map(|r| r.t_s));
    let mut k = 0;
    for def in PLOTS {
        for s in def.series {
            if let Some(col) = cols.get_mut(k) {
                col.extend(recs.iter().map(|r| (s.value)(r, ctx) as f32));
            }
            k += 1;
        }
    }
}

impl SeriesColumns {
    pub(super) fn update(&mut self, h: &History, ctx: &SeriesContext) {
        let recs = h.records();
        let bits = (
            ctx.pitch_rad_per_count.to_bits(),
            ctx.yaw_rad_per_count.to_bits(),
        );
        let n_series: usize = PLOTS.iter().map(|p| p.series.len()).sum();
        let held_end = h.first_index() + recs.len() as u64;
        if h.run_id() != self.run_id
            || held_end < self.first + self.t.len() as u64
            || bits != self.ctx_bits
            || self.cols.len() != n_series
        {
            self.run_id = h.run_id();
            self.first = h.first_index();
            self.ctx_bits = bits;
            self.t.clear();
            self.cols = vec![Vec::new(); n_series];
            self.long_key = (usize::MAX, 0);
        }
        // Drop what the history dropped.
        if h.first_index() > self.first {
            let n = ((h.first_index() - self.first) as usize).min(self.t.len());
            self.t.drain(..n);
            for c in &mut self.cols {
                c.drain(..n.min(c.len()));
            }
            self.first = h.first_index();
        }
        let have = self.first + self.t.len() as u64;
        let from = (have - h.first_index()) as usize;
        if let Some(new) = recs.get(from..).filter(|n| !n.is_empty()) {
            fill_columns(new, ctx, &mut self.t, &mut self.cols);
        }
        let long = h.long();
        let key = (long.len(), long.last().map_or(0, |r| r.t_s.to_bits()));
        if key != self.long_key {
            self.long_key = key;
            self.long_t.clear();
            self.long_cols = vec![Vec::new(); n_series];
            fill_columns(long, ctx, &mut self.long_t, &mut self.long_cols);
        }
    }

    /// Index range of the samples with t in [t0, t1], one more on each side.
    pub(super) fn window(&self, t0: f64, t1: f64) -> std::ops::Range<usize> {
        let a = self.t.partition_point(|t| *t < t0).saturating_sub(1);
        let b = (self.t.partition_point(|t| *t <= t1) + 1).min(self.t.len());
        a..b.max(a)
    }

    /// The long tier's points of series `k` in [t0, t1] that lie before the full-rate
    /// tier (a view reaching back past what is held at full rate).
    pub(super) fn older_points(&self, k: usize, t0: f64, t1: f64) -> Vec<[f64; 2]> {
        let end_t = self.t.first().copied().unwrap_or(f64::INFINITY).min(t1);
        let Some(col) = self.long_cols.get(k) else {
            return Vec::new();
        };
        self.long_t
            .iter()
            .zip(col)
            .filter(|(t, v)| **t >= t0 && **t < end_t && v.is_finite())
            .map(|(t, v)| [*t, f64::from(*v)])
            .collect()
    }

    /// The value of series `k` at `at` [s] (see [`super::cursors::value_at`]): from the
    /// full-rate tier where it holds `at`, else from the decimated long tier.
    pub(super) fn value_at(&self, k: usize, at: f64, hold: bool) -> Option<f64> {
        let full = self.cols.get(k)?;
        if self.t.first().is_some_and(|t0| at >= *t0) {
            return super::cursors::value_at(&self.t, full, at, hold);
        }
        super::cursors::value_at(&self.long_t, self.long_cols.get(k)?, at, hold)
    }

    /// The time base and columns that hold `[t0, …]` at the highest rate: the full-rate tier
    /// when it reaches back to `t0`, else the decimated long tier.
    pub(super) fn tier_for(&self, t0: f64) -> (&[f64], &[Vec<f32>]) {
        if self.t.first().is_some_and(|first| t0 >= *first) || self.long_t.is_empty() {
            (&self.t, &self.cols)
        } else {
            (&self.long_t, &self.long_cols)
        }
    }
}
