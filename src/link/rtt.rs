//! Round-trip latency from echoed sequence numbers (protocol v2): the PC stamps every frame it
//! sends with its send time, the MCU echoes the `seq` of the last valid frame it received in
//! every `Telemetry` (`cmd_echo`), and the first telemetry that echoes a new `seq` closes that
//! frame's round trip.
//!
//! A round trip so measured includes the MCU's wait for its next telemetry slot (up to one
//! telemetry period) and however late the PC reads the port. `seq` is 8 bits: a round trip
//! longer than 256 PC frames (512 ms at 500 Hz) cannot be told from a short one, but the
//! telemetry timeout (200 ms) faults the link long before that.
//!
//! Must not: read clocks (the caller passes the times) or allocate.

/// Round trips kept for the statistics (about one second at 500 Hz).
pub const RTT_WINDOW: usize = 512;

/// Round-trip statistics over the last [`RTT_WINDOW`] round trips [µs].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct RttSummary {
    /// Round trips measured since the start (all connections).
    pub samples: u64,
    /// Round trips in the window (≤ [`RTT_WINDOW`]).
    pub window: u32,
    /// The latest round trip.
    pub last_us: u32,
    /// Shortest in the window.
    pub min_us: u32,
    /// Mean of the window.
    pub mean_us: u32,
    /// 99th percentile of the window (nearest rank).
    pub p99_us: u32,
    /// Longest in the window.
    pub max_us: u32,
}

/// Send stamps per sequence number and the latest round trips (see module doc).
#[derive(Debug, Clone)]
pub struct RttTracker {
    /// Send time [s] of the latest frame with each seq; NaN when none is outstanding.
    sent_s: [f64; 256],
    last_echo: Option<u8>,
    ring: [u32; RTT_WINDOW],
    len: usize,
    next: usize,
    total: u64,
    last_us: u32,
}

impl Default for RttTracker {
    fn default() -> Self {
        Self::new()
    }
}

impl RttTracker {
    /// No frames sent, no round trips.
    pub fn new() -> Self {
        Self {
            sent_s: [f64::NAN; 256],
            last_echo: None,
            ring: [0; RTT_WINDOW],
            len: 0,
            next: 0,
            total: 0,
            last_us: 0,
        }
    }

    /// The PC sent frame `seq` at `t_s`.
    pub fn on_sent(&mut self, seq: u8, t_s: f64) {
        self.sent_s[seq as usize] = t_s;
    }

    /// A telemetry frame echoing `echo` arrived at `t_s`; returns the round trip [s] when it
    /// acknowledges a frame not acknowledged before.
    pub fn on_echo(&mut self, echo: u8, t_s: f64) -> Option<f64> {
        // Telemetry repeats the echo until a newer frame arrives: only a change closes a trip.
        if self.last_echo == Some(echo) {
            return None;
        }
        self.last_echo = Some(echo);
        // Taken, so a later repeat of this seq cannot match a stale stamp.
        let sent = std::mem::replace(&mut self.sent_s[echo as usize], f64::NAN);
        if !sent.is_finite() || !t_s.is_finite() || t_s < sent {
            return None;
        }
        let rtt = t_s - sent;
        let us = (rtt * 1e6).round().min(f64::from(u32::MAX)) as u32;
        self.ring[self.next] = us;
        self.next = (self.next + 1) % RTT_WINDOW;
        self.len = (self.len + 1).min(RTT_WINDOW);
        self.total += 1;
        self.last_us = us;
        Some(rtt)
    }

    /// A new connection: forget outstanding stamps and the last echo (an echo from the old
    /// connection must not close a trip of the new one); the statistics stay.
    pub fn new_connection(&mut self) {
        self.sent_s = [f64::NAN; 256];
        self.last_echo = None;
    }

    /// Round trips measured since the start (all connections).
    pub fn total(&self) -> u64 {
        self.total
    }

    /// The latest `n` round trips [µs], oldest first; at most the window's (no sorting: cheap
    /// enough for every tick).
    pub fn latest(&self, n: usize) -> impl Iterator<Item = u32> + '_ {
        let n = n.min(self.len);
        (0..n).map(move |k| self.ring[(self.next + RTT_WINDOW - n + k) % RTT_WINDOW])
    }

    /// Statistics of the window (sorts a copy: call it at display rate, not per frame).
    pub fn summary(&self) -> RttSummary {
        if self.len == 0 {
            return RttSummary {
                samples: self.total,
                ..Default::default()
            };
        }
        let mut v = self.ring;
        let w = &mut v[..self.len];
        w.sort_unstable();
        let sum: u64 = w.iter().map(|x| u64::from(*x)).sum();
        // Nearest rank: the smallest value with at least 99 % of the window at or below it.
        let rank = (self.len * 99).div_ceil(100).max(1);
        RttSummary {
            samples: self.total,
            window: self.len as u32,
            last_us: self.last_us,
            min_us: w[0],
            mean_us: (sum / self.len as u64) as u32,
            p99_us: w[rank - 1],
            max_us: w[self.len - 1],
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_trip_closes_on_the_first_telemetry_echoing_a_new_seq_only() {
        let mut r = RttTracker::new();
        r.on_sent(7, 1.000);
        r.on_sent(8, 1.002);
        let rtt = r.on_echo(7, 1.0031).expect("trip of frame 7");
        assert!((rtt - 0.0031).abs() < 1e-12);
        assert_eq!(
            r.on_echo(7, 1.005),
            None,
            "a repeated echo is not a new trip"
        );
        assert!((r.on_echo(8, 1.0055).expect("trip 8") - 0.0035).abs() < 1e-12);
        // An echo of a frame never sent (or already acknowledged) closes nothing.
        assert_eq!(r.on_echo(9, 1.006), None);
        assert_eq!(r.on_echo(8, 1.007), None);
        let s = r.summary();
        assert_eq!((s.samples, s.window), (2, 2));
        assert_eq!(
            (s.last_us, s.min_us, s.max_us, s.mean_us),
            (3500, 3100, 3500, 3300)
        );
        assert_eq!(s.p99_us, 3500);
    }

    #[test]
    fn the_window_keeps_the_latest_trips_and_p99_is_the_nearest_rank() {
        let mut r = RttTracker::new();
        // 1000 trips of 1..=1000 µs: the window holds the last 512 (489..=1000 µs).
        for i in 0..1000u32 {
            let seq = (i % 256) as u8;
            let t0 = f64::from(i);
            r.on_sent(seq, t0);
            r.on_echo(seq, t0 + f64::from(i + 1) * 1e-6).expect("trip");
        }
        let s = r.summary();
        assert_eq!((s.samples, s.window), (1000, RTT_WINDOW as u32));
        assert_eq!((s.min_us, s.max_us, s.last_us), (489, 1000, 1000));
        // rank ⌈0.99 · 512⌉ = 507 → the 507th smallest, 489 + 506.
        assert_eq!(s.p99_us, 995);
        assert_eq!(s.mean_us, (489 + 1000) / 2);
        // The latest trips in order, without sorting, at most the window.
        assert_eq!(r.total(), 1000);
        assert_eq!(r.latest(3).collect::<Vec<_>>(), [998, 999, 1000]);
        let all: Vec<u32> = r.latest(10_000).collect();
        assert_eq!((all.len(), all[0], all[511]), (RTT_WINDOW, 489, 1000));
    }

    #[test]
    fn a_new_connection_forgets_outstanding_stamps_and_bad_times_are_ignored() {
        let mut r = RttTracker::new();
        r.on_sent(3, 5.0);
        r.new_connection();
        assert_eq!(r.on_echo(3, 5.1), None);
        r.on_sent(4, 6.0);
        assert_eq!(
            r.on_echo(4, 5.9),
            None,
            "an echo before the send is not a trip"
        );
        r.on_sent(5, 7.0);
        assert_eq!(r.on_echo(5, f64::NAN), None);
        assert_eq!(r.summary(), RttSummary::default());
    }
}
