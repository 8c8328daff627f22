//! What the GUI received of the current run, bounded: a full-rate tier of the latest
//! records and a decimated long tier over the whole run, with time lookup and min/max
//! decimation for drawing.
//!
//! ```text
//! run start ─────────── long tier (every k-th record, ≤ LONG_CAP) ──────────▶ now
//!                                           full tier (every record, ≤ FULL_CAP) ──▶ now
//! ```
//!
//! However long a live run goes on, the history holds at most `FULL_CAP + FULL_SLACK` full
//! records and `LONG_CAP` decimated ones (a few MB); the recording is the full record. The
//! long tier's stride doubles whenever it fills (every other record is dropped), so it always
//! spans the run from its start. A replay of a recording keeps every record
//! ([`History::unbounded`]): the file is in memory anyway. Must not: compute physics.

use super::loop_handle::Telemetry;
use crate::sim::LoopRecord;

/// Full-rate records kept (25 s at the simulation's 200 Hz, 10 s at the rig's 500 Hz).
pub const FULL_CAP: usize = 5000;
/// Extra full-rate records before the oldest are dropped in one go (amortises the move).
pub const FULL_SLACK: usize = 250;
/// Decimated records kept over the whole run.
pub const LONG_CAP: usize = 768;

/// The records of the current run as the GUI saw them (see the module doc).
#[derive(Debug)]
pub struct History {
    run_id: u64,
    /// The latest records, every one.
    records: Vec<LoopRecord>,
    /// Records dropped from the front of `records` since the run started.
    dropped: u64,
    /// Every `stride`-th record of the run (by its index in the run).
    long: Vec<LoopRecord>,
    stride: u64,
    /// Records pushed in this run.
    pushed: u64,
    /// Whether the tiers are bounded (live runs) or keep everything (replays).
    bounded: bool,
    /// Bumped whenever the content changes (caches key on it).
    revision: u64,
}

impl Default for History {
    fn default() -> Self {
        Self {
            run_id: 0,
            records: Vec::new(),
            dropped: 0,
            long: Vec::new(),
            stride: 1,
            pushed: 0,
            bounded: true,
            revision: 0,
        }
    }
}

impl History {
    /// A history that keeps every record (a replay of a recording already in memory).
    pub fn unbounded() -> Self {
        Self {
            bounded: false,
            ..Self::default()
        }
    }

    /// Take one telemetry message; a new run clears what was there.
    pub fn push(&mut self, t: Telemetry) {
        if t.run_id != self.run_id {
            self.clear(t.run_id);
        }
        // A record older than the last one can only come from a restart race: keep the
        // series monotonic so the time lookups stay valid.
        if self.records.last().is_some_and(|l| l.t_s >= t.record.t_s) {
            return;
        }
        if self.bounded {
            if self.pushed % self.stride == 0 {
                self.long.push(t.record);
                if self.long.len() > LONG_CAP {
                    // Keep every other one: the tier still spans the run, at half the rate.
                    let mut k = 0;
                    self.long.retain(|_| {
                        k += 1;
                        k % 2 == 1
                    });
                    self.stride *= 2;
                }
            }
            if self.records.len() >= FULL_CAP + FULL_SLACK {
                let n = self.records.len() - FULL_CAP;
                self.records.drain(..n);
                self.dropped += n as u64;
            }
        }
        self.records.push(t.record);
        self.pushed += 1;
        self.revision += 1;
    }

    /// Forget everything (a new run is starting).
    pub fn clear(&mut self, run_id: u64) {
        self.run_id = run_id;
        self.records.clear();
        self.long.clear();
        self.dropped = 0;
        self.stride = 1;
        self.pushed = 0;
        self.revision += 1;
    }

    /// The full-rate records held, in time order (the latest [`FULL_CAP`] or more of a live
    /// run; every record of a replay).
    pub fn records(&self) -> &[LoopRecord] {
        &self.records
    }

    /// The decimated tier: every [`History::stride`]-th record from the run's start (empty
    /// for an unbounded history, whose full tier has everything).
    pub fn long(&self) -> &[LoopRecord] {
        &self.long
    }

    /// Run index of the first record of [`History::records`] (records dropped before it).
    pub fn first_index(&self) -> u64 {
        self.dropped
    }

    /// Records received in this run (held or not).
    pub fn received(&self) -> u64 {
        self.pushed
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

    /// Time of the first record of the run still represented (long tier or full) [s].
    pub fn start_s(&self) -> f64 {
        self.long
            .first()
            .or(self.records.first())
            .map_or(0.0, |r| r.t_s)
    }

    /// Bytes held by the records (both tiers, capacity included): what bounds the memory.
    pub fn heap_bytes(&self) -> usize {
        (self.records.capacity() + self.long.capacity()) * std::mem::size_of::<LoopRecord>()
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
    fn a_long_run_stays_bounded_and_the_long_tier_spans_it_from_the_start() {
        let mut h = History::default();
        let n = 200 * 3600; // one hour at 200 Hz
        for r in recs(n) {
            h.push(Telemetry {
                run_id: 1,
                record: r,
            });
        }
        assert_eq!(h.received(), n as u64);
        assert!(h.records().len() <= FULL_CAP + FULL_SLACK);
        assert!(h.records().len() >= FULL_CAP);
        assert_eq!(h.first_index() as usize + h.records().len(), n);
        assert!(h.long().len() <= LONG_CAP && h.long().len() > LONG_CAP / 2);
        assert_eq!(
            h.long()[0].t_s,
            0.0,
            "the long tier starts at the run's start"
        );
        assert_eq!(h.start_s(), 0.0);
        assert!(h.records().windows(2).all(|w| w[0].t_s < w[1].t_s));
        assert!(h.long().windows(2).all(|w| w[0].t_s < w[1].t_s));
        let cap = (FULL_CAP + FULL_SLACK) * 2 + LONG_CAP * 2;
        assert!(
            h.heap_bytes() <= cap * std::mem::size_of::<LoopRecord>(),
            "{} bytes",
            h.heap_bytes()
        );
    }

    #[test]
    fn an_unbounded_history_keeps_every_record() {
        let mut h = History::unbounded();
        for r in recs(FULL_CAP * 2) {
            h.push(Telemetry {
                run_id: 0,
                record: r,
            });
        }
        assert_eq!(h.records().len(), FULL_CAP * 2);
        assert!(h.long().is_empty());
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
