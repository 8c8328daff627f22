//! A chirp run on the live loop (issue 14 item 2: the Frequency tab's "Run live"), on the
//! simulated rig or the connected one: the session sends the loop a live chirp timed on the
//! records' clock (`crate::stage`), and this capture keeps, from each batch of records the
//! session receives, the chirp value and the measured angle of every tick of the sweep plus
//! the operating point's record — what `experiments::frf::measure_series` needs, 16 bytes a
//! tick (a 60 s sweep at 200 Hz: 190 kB), however long the history keeps records.
//!
//! The sweep is aborted when the motors stop (E-stop, disarm, a fault: a record not armed),
//! the run restarts, the loop's controller, estimator, trajectory or parameters change (the
//! model it is measured against is the one at the start), or records were lost (a gap of more
//! than [`MAX_GAP_TICKS`] control periods): a measurement with a hole is no measurement. A late tick of the rig's real-time
//! loop (this VM oversleeps by a few ms now and then) is not a hole: each sample is taken at
//! its record's own time, chirp and angle alike, as `frf::measure` takes a recording's.
//!
//! Must not: send commands (the session does), or compute the response (`experiments::frf`).

use crate::app::history::History;
use crate::experiments::frf::{self, FrfResult};
use crate::scenario::Scenario;
use crate::sim::LoopRecord;
use crate::trajectory::Chirp;

/// Largest gap between two records of a sweep, in control periods, before it counts as lost
/// records (a late real-time tick is one or two).
pub const MAX_GAP_TICKS: f64 = 10.0;

/// Where a live sweep stands.
#[derive(Debug, Clone, PartialEq)]
pub enum LiveState {
    /// Sent; the sweep has not begun.
    Waiting,
    /// Sweeping (some ticks captured).
    Sweeping,
    /// Every tick of the sweep captured: ready to measure.
    Complete,
    /// Stopped before its end, and why.
    Aborted(String),
}

/// A live sweep being captured (see the module doc).
#[derive(Debug, Clone)]
pub struct LiveChirp {
    /// The chirp, `start_s` on the records' clock.
    pub chirp: Chirp,
    /// The scenario the loop ran when the sweep was started (the linearisation's).
    pub scenario: Scenario,
    /// Where it stands.
    pub state: LiveState,
    /// Whether it runs on the rig (else on the simulated rig).
    pub on_rig: bool,
    run_id: u64,
    next_index: u64,
    last_t_s: Option<f64>,
    op: Option<LoopRecord>,
    x: Vec<f64>,
    y: Vec<f64>,
}

impl LiveChirp {
    /// A capture of `chirp` (on the records' clock) from the records `history` receives
    /// after now.
    pub fn new(chirp: Chirp, scenario: Scenario, history: &History, on_rig: bool) -> Self {
        let n = (chirp.duration_s * scenario.file.rates.control_hz).ceil() as usize + 1;
        Self {
            chirp,
            scenario,
            state: LiveState::Waiting,
            on_rig,
            run_id: history.run_id(),
            next_index: history.received(),
            last_t_s: None,
            op: history.records().last().copied(),
            x: Vec::with_capacity(n),
            y: Vec::with_capacity(n),
        }
    }

    /// Whether the sweep is still waiting or running.
    pub fn running(&self) -> bool {
        matches!(self.state, LiveState::Waiting | LiveState::Sweeping)
    }

    /// Share of the sweep captured, 0 ..= 1.
    pub fn progress(&self) -> f64 {
        match (&self.state, self.last_t_s) {
            (LiveState::Complete, _) => 1.0,
            (_, Some(t)) => ((t - self.chirp.start_s) / self.chirp.duration_s).clamp(0.0, 1.0),
            _ => 0.0,
        }
    }

    /// Stop capturing, saying why (nothing more is taken).
    pub fn abort(&mut self, why: impl Into<String>) {
        if self.running() {
            self.state = LiveState::Aborted(why.into());
        }
    }

    /// Abort if the loop now runs other settings than at the start (`now`: the scenario the
    /// loop publishes): controller, estimator, trajectories or parameters.
    pub fn check_settings(&mut self, now: &Scenario) {
        let (a, b) = (&self.scenario.file, &now.file);
        let changed = if a.controller != b.controller {
            Some("controller")
        } else if a.estimator != b.estimator {
            Some("estimator")
        } else if a.trajectory != b.trajectory {
            Some("trajectory")
        } else if self.scenario.params != now.params {
            Some("parameter")
        } else {
            None
        };
        if let Some(what) = changed {
            self.abort(format!(
                "the {what} settings changed during the sweep (the model is the start's)"
            ));
        }
    }

    /// Take the records `history` received since the last call.
    pub fn update(&mut self, history: &History) {
        if !self.running() {
            return;
        }
        if history.run_id() != self.run_id {
            return self.abort("the run restarted during the sweep");
        }
        if self.next_index < history.first_index() {
            return self.abort("records were dropped before the plots took them: measure again");
        }
        let recs = history.records();
        let from = (self.next_index - history.first_index()) as usize;
        self.next_index = history.received();
        let tick_s = 1.0 / self.scenario.file.rates.control_hz;
        for r in recs.get(from..).unwrap_or_default() {
            if r.t_s < self.chirp.start_s {
                self.op = Some(*r);
                if !r.armed {
                    return self.abort("the motors are stopped: arm before a chirp");
                }
                continue;
            }
            if r.t_s >= self.chirp.end_s() {
                self.state = LiveState::Complete;
                return;
            }
            if !r.armed {
                return self.abort(format!(
                    "the motors stopped at t = {:.2} s (E-stop, disarm or a fault)",
                    r.t_s
                ));
            }
            if let Some(t) = self.last_t_s {
                if r.t_s - t > MAX_GAP_TICKS * tick_s {
                    return self.abort(format!(
                        "ticks were lost between t = {t:.3} s and {:.3} s",
                        r.t_s
                    ));
                }
            }
            self.state = LiveState::Sweeping;
            self.last_t_s = Some(r.t_s);
            self.x.push(self.chirp.eval(r.t_s).0);
            self.y.push(frf::measured_angle(&self.chirp, r));
        }
    }

    /// The measurement of a complete sweep (as `dtras frf` measures a run); Err: why not.
    pub fn measure(&self) -> Result<FrfResult, String> {
        if self.state != LiveState::Complete {
            return Err("the sweep has not completed".into());
        }
        let op = self
            .op
            .as_ref()
            .ok_or("no record before the sweep: no operating point")?;
        frf::measure_series(
            &self.scenario,
            &self.chirp,
            op,
            &self.x,
            &self.y,
            None,
            frf::DEFAULT_OVERLAP,
        )
        .map_err(|e| e.to_string())
    }

    /// Bytes held by the captured samples (bounded by the sweep's length).
    pub fn heap_bytes(&self) -> usize {
        (self.x.capacity() + self.y.capacity()) * std::mem::size_of::<f64>()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::app::loop_handle::Telemetry;
    use crate::trajectory::{Axis, Injection};
    use std::path::Path;

    fn scenario() -> Scenario {
        Scenario::load(
            &Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/scenarios/frf_pitch.toml"),
        )
        .expect("loads")
    }

    fn chirp() -> Chirp {
        Chirp {
            axis: Axis::Pitch,
            inject: Injection::Reference,
            motor: None,
            f0_hz: 0.5,
            f1_hz: 5.0,
            amplitude_deg: Some(1.0),
            amplitude_pct: None,
            duration_s: 1.0,
            start_s: 0.5,
        }
    }

    fn push(h: &mut History, t_s: f64, armed: bool) {
        let mut record = LoopRecord {
            t_s,
            armed,
            ..LoopRecord::default()
        };
        record.truth.theta_rad = 0.1 * t_s;
        h.push(Telemetry { run_id: 0, record });
    }

    /// Feed records at 200 Hz from 0 to `until`, skipping the ticks in `skip`.
    fn feed(c: &mut LiveChirp, h: &mut History, until: f64, skip: std::ops::Range<usize>) {
        let n = (until * 200.0) as usize;
        for k in 0..n {
            if !skip.contains(&k) {
                push(h, k as f64 / 200.0, true);
            }
            if k % 7 == 0 {
                c.update(h);
            }
        }
        c.update(h);
    }

    #[test]
    fn a_late_tick_is_kept_and_a_hole_or_a_stop_aborts() {
        // Complete, with one tick missing (a late real-time tick): every sample taken.
        let mut h = History::default();
        let mut c = LiveChirp::new(chirp(), scenario(), &h, false);
        feed(&mut c, &mut h, 2.0, 150..151);
        assert_eq!(c.state, LiveState::Complete);
        assert_eq!(c.x.len(), 199, "200 ticks of the sweep less the late one");
        assert_eq!(
            c.op.map(|r| r.t_s),
            Some(0.495),
            "the tick before the sweep"
        );
        assert_eq!(c.progress(), 1.0);
        // A hole of more than MAX_GAP_TICKS: lost records.
        let mut h = History::default();
        let mut c = LiveChirp::new(chirp(), scenario(), &h, false);
        feed(&mut c, &mut h, 2.0, 120..140);
        match &c.state {
            LiveState::Aborted(why) => assert!(why.contains("ticks were lost"), "{why}"),
            other => panic!("{other:?}"),
        }
        // The motors stop mid-sweep.
        let mut h = History::default();
        let mut c = LiveChirp::new(chirp(), scenario(), &h, false);
        feed(&mut c, &mut h, 0.8, 0..0);
        assert_eq!(c.state, LiveState::Sweeping);
        push(&mut h, 0.8, false);
        c.update(&h);
        match &c.state {
            LiveState::Aborted(why) => assert!(why.contains("motors stopped"), "{why}"),
            other => panic!("{other:?}"),
        }
        assert!(c.measure().is_err(), "an aborted sweep is not measured");
    }

    #[test]
    fn a_settings_change_during_the_sweep_aborts_it() {
        let sc = scenario();
        let h = History::default();
        let mut c = LiveChirp::new(chirp(), sc.clone(), &h, false);
        let mut now = sc.clone();
        now.file.sensors.imu.noise_scale = 2.0;
        c.check_settings(&now);
        assert!(
            c.running(),
            "the noise is not a setting of the loop's model"
        );
        now.file.controller.lqr.pitch.angle_deg *= 2.0;
        c.check_settings(&now);
        match &c.state {
            LiveState::Aborted(why) => assert!(why.contains("controller settings"), "{why}"),
            other => panic!("{other:?}"),
        }
    }
}
