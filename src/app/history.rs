//! What the GUI received of the current run (every record the telemetry channel delivered),
//! with time lookup and min/max decimation for drawing.
//!
//! The full data stay here; only what is drawn is decimated. Must not: compute physics.

use super::loop_handle::Telemetry;
use crate::sim::LoopRecord;

/// The records of the current run as the GUI saw them.
#[derive(Debug, Default)]
pub struct History {
    run_id: u64,
    records: Vec<LoopRecord>,
    /// Bumped whenever the content changes (caches key on it).
    revision: u64,
}

impl History {
    /// Take one telemetry message; a new run clears what was there.
    pub fn push(&mut self, t: Telemetry) {
        if t.run_id != self.run_id {
            self.run_id = t.run_id;
            self.records.clear();
        }
        // A record older than the last one can only come from a restart race: keep the
        // series monotonic so the time lookups stay valid.
        if self.records.last().is_some_and(|l| l.t_s >= t.record.t_s) {
            return;
        }
        self.records.push(t.record);
        self.revision += 1;
    }

    /// Forget everything (a new run is starting).
    pub fn clear(&mut self, run_id: u64) {
        self.run_id = run_id;
        self.records.clear();
        self.revision += 1;
    }

    /// Every record received, in time order.
    pub fn records(&self) -> &[LoopRecord] {
        &self.records
    }

    /// The run these records belong to.
    pub fn run_id(&self) -> u64 {
        self.run_id
    }

    /// Changes whenever the records change.
    pub fn revision(&self) -> u64 {
        self.revision
    }

    /// Time of the last record [s] (0 when empty).
    pub fn end_s(&self) -> f64 {
        self.records.last().map_or(0.0, |r| r.t_s)
    }

    /// The records with `t0 ≤ t ≤ t1`, plus one on each side so lines reach the edges.
    pub fn window(&self, t0: f64, t1: f64) -> &[LoopRecord] {
        let a = self
            .records
            .partition_point(|r| r.t_s < t0)
            .saturating_sub(1);
        let b = (self.records.partition_point(|r| r.t_s <= t1) + 1).min(self.records.len());
        if a >= b {
            return &[];
        }
        &self.records[a..b]
    }
}

/// Min/max decimation: at most two points (the column's minimum and maximum, in time order)
/// per column of `columns` equal index ranges of the samples (`t`, `v`); a column whose
/// values span no more than `y_eps` (about half a pixel) gives one point, its last sample.
/// Non-finite values are left out. Short series come back unchanged.
pub fn decimate_min_max(t: &[f64], v: &[f32], columns: usize, y_eps: f32, out: &mut Vec<[f64; 2]>) {
    out.clear();
    let n = t.len().min(v.len());
    let (t, v) = (&t[..n], &v[..n]);
    let columns = columns.max(1);
    if n <= 2 * columns {
        out.extend(
            t.iter()
                .zip(v)
                .filter(|(_, y)| y.is_finite())
                .map(|(x, y)| [*x, f64::from(*y)]),
        );
        return;
    }
    out.reserve(2 * columns + 2);
    let per = n.div_ceil(columns);
    for (tc, vc) in t.chunks(per).zip(v.chunks(per)) {
        // Comparisons with NaN are false, so NaN never becomes an extreme.
        let (mut il, mut ih) = (usize::MAX, usize::MAX);
        let (mut yl, mut yh) = (f32::INFINITY, f32::NEG_INFINITY);
        for (i, &y) in vc.iter().enumerate() {
            if y < yl {
                yl = y;
                il = i;
            }
            if y > yh {
                yh = y;
                ih = i;
            }
        }
        if il == usize::MAX || !yl.is_finite() || !yh.is_finite() {
            continue;
        }
        if yh - yl <= y_eps {
            let last = vc.iter().rposition(|y| y.is_finite()).unwrap_or(il);
            out.push([tc[last], f64::from(vc[last])]);
        } else if il == ih {
            out.push([tc[il], f64::from(yl)]);
        } else if il < ih {
            out.push([tc[il], f64::from(yl)]);
            out.push([tc[ih], f64::from(yh)]);
        } else {
            out.push([tc[ih], f64::from(yh)]);
            out.push([tc[il], f64::from(yl)]);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn recs(n: usize) -> Vec<LoopRecord> {
        (0..n)
            .map(|i| LoopRecord {
                t_s: i as f64 * 0.005,
                truth: crate::model::RigState {
                    theta_rad: ((i * 7919) % 101) as f64,
                    ..Default::default()
                },
                ..Default::default()
            })
            .collect()
    }

    #[test]
    fn decimation_keeps_every_column_extreme() {
        let r = recs(12_000);
        let t: Vec<f64> = r.iter().map(|r| r.t_s).collect();
        let v: Vec<f32> = r.iter().map(|r| r.truth.theta_rad as f32).collect();
        let mut out = Vec::new();
        decimate_min_max(&t, &v, 600, 0.0, &mut out);
        assert!(out.len() <= 1200);
        let max = out.iter().map(|p| p[1]).fold(f64::MIN, f64::max);
        let min = out.iter().map(|p| p[1]).fold(f64::MAX, f64::min);
        assert_eq!(max, 100.0);
        assert_eq!(min, 0.0);
        assert!(out.windows(2).all(|w| w[0][0] <= w[1][0]));
    }

    #[test]
    fn window_includes_one_record_beyond_each_edge() {
        let mut h = History::default();
        for r in recs(100) {
            h.push(Telemetry {
                run_id: 0,
                record: r,
            });
        }
        let w = h.window(0.1, 0.2);
        assert!(w.first().is_some_and(|r| r.t_s < 0.1));
        assert!(w.last().is_some_and(|r| r.t_s > 0.2));
    }
}
