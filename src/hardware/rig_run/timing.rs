//! Timing of a headless rig run (`dtras rig --timing`, docs/performance.md): the loop's period
//! jitter, the round trip of every command (from the loop's [`crate::link::LinkStats`]) and the
//! PC's share of the telemetry → command path, each as a distribution over the whole run.
//!
//! Must not: allocate per sample in the common case or wait for another thread (it runs on the
//! loop's thread, between its ticks).

use super::super::transport::{Transport, TransportError};
use crate::link::RttTracker;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// Samples up to this many µs go into exact 1 µs bins; longer ones are kept one by one (rare:
/// a period that long faults the link).
pub const BINNED_US: usize = 200_000;

/// A distribution of durations in whole microseconds (exact nearest-rank percentiles).
#[derive(Debug, Clone)]
pub struct Histogram {
    bins: Vec<u32>,
    over: Vec<u32>,
    n: u64,
    sum_us: u64,
    min_us: u32,
    max_us: u32,
}

impl Default for Histogram {
    fn default() -> Self {
        Self::new()
    }
}

/// Summary of a [`Histogram`] [µs].
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Spread {
    /// Number of samples.
    pub samples: u64,
    /// Smallest.
    pub min_us: u32,
    /// Mean.
    pub mean_us: f64,
    /// Median (nearest rank).
    pub p50_us: u32,
    /// 99th percentile (nearest rank).
    pub p99_us: u32,
    /// Largest.
    pub max_us: u32,
}

impl Histogram {
    /// Empty.
    pub fn new() -> Self {
        Self {
            bins: vec![0; BINNED_US],
            over: Vec::new(),
            n: 0,
            sum_us: 0,
            min_us: u32::MAX,
            max_us: 0,
        }
    }

    /// Add one sample [µs].
    pub fn add_us(&mut self, us: u32) {
        match self.bins.get_mut(us as usize) {
            Some(b) => *b = b.saturating_add(1),
            None => self.over.push(us),
        }
        self.n += 1;
        self.sum_us += u64::from(us);
        self.min_us = self.min_us.min(us);
        self.max_us = self.max_us.max(us);
    }

    /// Add one sample [s] (rounded to µs; negative counts as 0).
    pub fn add_s(&mut self, s: f64) {
        self.add_us((s.max(0.0) * 1e6).round().min(f64::from(u32::MAX)) as u32);
    }

    /// The smallest value with at least `p` of the samples at or below it (0 when empty).
    fn percentile(&self, p: f64) -> u32 {
        if self.n == 0 {
            return 0;
        }
        let rank = ((self.n as f64 * p).ceil() as u64).clamp(1, self.n);
        let mut seen = 0u64;
        for (us, c) in self.bins.iter().enumerate() {
            seen += u64::from(*c);
            if seen >= rank {
                return us as u32;
            }
        }
        let mut over = self.over.clone();
        over.sort_unstable();
        let k = (rank - seen - 1) as usize;
        over.get(k).copied().unwrap_or(self.max_us)
    }

    /// Count, min, mean, p50, p99, max.
    pub fn spread(&self) -> Spread {
        if self.n == 0 {
            return Spread::default();
        }
        Spread {
            samples: self.n,
            min_us: self.min_us,
            mean_us: self.sum_us as f64 / self.n as f64,
            p50_us: self.percentile(0.50),
            p99_us: self.percentile(0.99),
            max_us: self.max_us,
        }
    }
}

/// What `--timing` reports.
#[derive(Debug, Clone, PartialEq)]
pub struct TimingReport {
    /// The loop's nominal period [µs].
    pub period_us: f64,
    /// |period − nominal| between consecutive ticks [µs].
    pub jitter: Spread,
    /// Round trips (command sent → first telemetry echoing it read), one per closed trip.
    pub rtt: Spread,
    /// Round trips that left the tracker's window before a tick could take them (more than
    /// [`crate::link::rtt::RTT_WINDOW`] in one tick; 0 on a healthy link).
    pub rtt_unsampled: u64,
    /// The PC's share of telemetry → command: from the read that returned a tick's first
    /// telemetry bytes to the write of that tick's command (estimator, controller, gate).
    pub pc_latency: Spread,
}

/// Per-tick timing, kept by the loop thread's `on_tick`.
#[derive(Debug, Default)]
pub(super) struct TickTimer {
    last: Option<Instant>,
    jitter: Histogram,
    rtt: Histogram,
    rtt_seen: u64,
    rtt_unsampled: u64,
}

impl TickTimer {
    /// A tick ended at `now`; `rtt` holds the loop's round trips so far (every one closed
    /// since the last tick is added).
    pub(super) fn tick(&mut self, now: Instant, period: Duration, rtt: &RttTracker) {
        if let Some(prev) = self.last {
            let dt = (now - prev).as_secs_f64();
            self.jitter.add_s((dt - period.as_secs_f64()).abs());
        }
        self.last = Some(now);
        let new = rtt.total().saturating_sub(self.rtt_seen);
        if new > 0 {
            let n = usize::try_from(new).unwrap_or(usize::MAX);
            let mut taken = 0u64;
            for us in rtt.latest(n) {
                self.rtt.add_us(us);
                taken += 1;
            }
            self.rtt_unsampled += new - taken;
            self.rtt_seen = rtt.total();
        }
    }

    /// The report, with the PC latency measured by the port wrapper.
    pub(super) fn report(&self, period: Duration, pc_latency: &Histogram) -> TimingReport {
        TimingReport {
            period_us: period.as_secs_f64() * 1e6,
            jitter: self.jitter.spread(),
            rtt: self.rtt.spread(),
            rtt_unsampled: self.rtt_unsampled,
            pc_latency: pc_latency.spread(),
        }
    }
}

/// The rig's port, timing (when on) how long the loop holds telemetry before its next write.
pub struct TimedPort<T: Transport> {
    inner: T,
    first_rx: Option<Instant>,
    latency: Option<Arc<Mutex<Histogram>>>,
}

impl<T: Transport> TimedPort<T> {
    /// Wrap `inner`; with `latency`, every write that follows received bytes adds the time
    /// since the first of those reads.
    pub fn new(inner: T, latency: Option<Arc<Mutex<Histogram>>>) -> Self {
        Self {
            inner,
            first_rx: None,
            latency,
        }
    }
}

impl<T: Transport> Transport for TimedPort<T> {
    fn name(&self) -> String {
        self.inner.name()
    }
    fn write_all(&mut self, bytes: &[u8]) -> Result<(), TransportError> {
        if let (Some(t), Some(h)) = (self.first_rx.take(), &self.latency) {
            // Only the loop thread writes; the report is read after it has ended.
            if let Ok(mut h) = h.lock() {
                h.add_s(t.elapsed().as_secs_f64());
            }
        }
        self.inner.write_all(bytes)
    }
    fn read(&mut self, buf: &mut [u8], timeout: Duration) -> Result<usize, TransportError> {
        let n = self.inner.read(buf, timeout)?;
        if n > 0 && self.latency.is_some() && self.first_rx.is_none() {
            self.first_rx = Some(Instant::now());
        }
        Ok(n)
    }
    fn reopen(&mut self) -> Result<(), TransportError> {
        self.first_rx = None;
        self.inner.reopen()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_round_trip_closed_since_the_last_tick_is_taken_and_the_period_error_is_absolute() {
        let mut r = RttTracker::new();
        let mut t = TickTimer::default();
        let (t0, p) = (Instant::now(), Duration::from_millis(2));
        // Three trips closed within one tick (a burst after a stall): all three count.
        for i in 0..3u8 {
            r.on_sent(i, 0.0);
            r.on_echo(i, 0.001 * f64::from(i + 1)).expect("trip");
        }
        t.tick(t0, p, &r);
        t.tick(t0 + Duration::from_micros(2100), p, &r);
        t.tick(t0 + Duration::from_micros(4000), p, &r);
        let rep = t.report(p, &Histogram::new());
        let s = rep.rtt;
        assert_eq!(
            (s.samples, s.min_us, s.max_us, rep.rtt_unsampled),
            (3, 1000, 3000, 0)
        );
        assert_eq!(
            (rep.jitter.samples, rep.jitter.max_us, rep.jitter.min_us),
            (2, 100, 100)
        );
        assert_eq!(rep.period_us, 2000.0);
    }

    #[test]
    fn percentiles_are_the_nearest_rank_also_beyond_the_bins() {
        let mut h = Histogram::new();
        assert_eq!(h.spread(), Spread::default());
        for us in 1..=100 {
            h.add_us(us);
        }
        let s = h.spread();
        assert_eq!(
            (s.samples, s.min_us, s.p50_us, s.p99_us, s.max_us),
            (100, 1, 50, 99, 100)
        );
        assert!((s.mean_us - 50.5).abs() < 1e-12);
        // Two long samples past the bins: the 99th percentile of 102 samples is the 101st.
        h.add_us(300_000);
        h.add_us(250_000);
        let s = h.spread();
        assert_eq!((s.p99_us, s.max_us), (250_000, 300_000));
        h.add_s(-1.0);
        assert_eq!(h.spread().min_us, 0);
    }
}
