//! Frequency-response measurement (issue 14 item 2): run a scenario with its chirp on the
//! simulated rig (the same runner and loop stage as every run), estimate the response from
//! the chirp to the axis angle with Welch's H1 and its coherence ([`crate::spectrum`]), and
//! set beside it the linearised closed loop at the operating point ([`crate::linear`]).
//!
//! What is measured: x_k = the chirp c(t_k) (reference chirp: [rad]; output chirp: [% duty]),
//! y_k = the axis angle of the record (simulation: the true angle; rig: the encoder angle)
//! [rad], over the ticks of the sweep. So the response is the closed loop from the injection
//! point to the angle: rad/rad for a reference chirp, rad/% for an output chirp. The
//! operating point is the record of the last tick before the sweep starts. Rows are reported
//! inside [`covered_band`] only, and the default Welch overlap is 3/4 ([`DEFAULT_OVERLAP`]):
//! a sweep is not stationary, and each frequency must fall near the middle of some segment.
//!
//! Must not: print, parse command lines, or write files other than through the writer it is
//! given.

use crate::error::SettingError;
use crate::linear::state_space::{cancel, s_plane};
use crate::linear::{LinearError, Linearisation, Margins, OperatingPoint};
use crate::scenario::Scenario;
use crate::sim::{LoopRecord, SimError, Simulation};
use crate::spectrum::{self, FrequencyResponse, SpectrumError, WelchOptions};
use crate::trajectory::{Axis, Chirp, Injection, Motor};
use nalgebra::Complex;
use std::io::Write;

/// The CSV columns, in order.
pub const FRF_COLUMNS: [&str; 6] = [
    "freq_hz",
    "mag_db",
    "phase_deg",
    "coherence",
    "model_mag_db",
    "model_phase_deg",
];

/// Default Welch overlap for a sweep (a fraction of a segment).
pub const DEFAULT_OVERLAP: f64 = 0.75;

/// Coherence above which a frequency counts as measured (γ² > 0.9).
pub const COHERENCE_THRESHOLD: f64 = 0.9;

/// Why a frequency-response measurement failed.
#[derive(Debug, thiserror::Error)]
pub enum FrfError {
    /// The scenario has no `[chirp]` and none was given.
    #[error("the scenario has no [chirp] table and no chirp was given")]
    NoChirp,
    /// The chirp (or the scenario with it) is invalid.
    #[error(transparent)]
    Setting(#[from] SettingError),
    /// The simulation could not be built.
    #[error("simulation: {0}")]
    Sim(#[from] SimError),
    /// A recorded session measured without a chirp in its scenario.
    #[error("{}: the recorded scenario has no [chirp]: record a session that runs one", dir.display())]
    RecordingWithoutChirp {
        /// The session folder.
        dir: std::path::PathBuf,
    },
    /// The measurement of a recorded session failed (the reason names no folder: this does).
    #[error("{}: {reason}", dir.display())]
    InSession {
        /// The session folder.
        dir: std::path::PathBuf,
        /// Why.
        reason: String,
    },
    /// A recorded session could not be read.
    #[error(transparent)]
    Session(#[from] crate::record::SessionError),
    /// The spectra could not be computed (too few samples for a segment, …).
    #[error("spectrum: {0}")]
    Spectrum(#[from] SpectrumError),
    /// The loop could not be linearised.
    #[error("linearisation: {0}")]
    Linear(#[from] LinearError),
    /// The sweep is too short for the Welch segment: no frequency is swept past half a
    /// segment from both ends.
    #[error("a sweep of {duration_s} s measures no band with segments of {segment_s} s: lengthen the sweep or shorten --segment-len")]
    BandTooNarrow {
        /// Sweep duration [s].
        duration_s: f64,
        /// Segment duration [s].
        segment_s: f64,
    },
    /// An output chirp on a motor that does not work at the operating point (dead zone or
    /// clamp): it would measure nothing linear.
    #[error("the {motor} motor has no thrust authority at the operating point (duty {duty_pct:.2} %): inject on the {other} motor (`motor = \"{other}\"`)")]
    NoAuthority {
        /// The chirp's motor.
        motor: &'static str,
        /// Its duty there [%].
        duty_pct: f64,
        /// The axis's other motor.
        other: &'static str,
    },
}

/// One CSV row.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FrfRow {
    /// Frequency [Hz].
    pub freq_hz: f64,
    /// Measured |H| [dB].
    pub mag_db: f64,
    /// Measured ∠H [deg], (−180, 180].
    pub phase_deg: f64,
    /// Coherence γ² ∈ [0, 1].
    pub coherence: f64,
    /// Linearised model |H| [dB].
    pub model_mag_db: f64,
    /// Linearised model ∠H [deg], (−180, 180].
    pub model_phase_deg: f64,
}

/// The margins of one axis's loop.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LoopMargins {
    /// The axis.
    pub axis: Axis,
    /// Where the loop is broken (the axis's working motor).
    pub motor: Motor,
    /// Gain and phase margins.
    pub margins: Margins,
}

/// What a measurement gives (module doc).
#[derive(Debug, Clone)]
pub struct FrfResult {
    /// The chirp run.
    pub chirp: Chirp,
    /// Sample rate of the estimate (the control rate) [Hz].
    pub fs_hz: f64,
    /// Welch settings used.
    pub welch: WelchOptions,
    /// The full H1 estimate (every bin).
    pub measured: FrequencyResponse,
    /// Rows inside the chirp's band, with the model beside them.
    pub rows: Vec<FrfRow>,
    /// The linearisation the model side comes from.
    pub linearisation: Linearisation,
    /// The motor of the loop: the output chirp's, or the axis's working motor.
    pub motor: Motor,
    /// Closed-loop poles as continuous equivalents s = ln(z)/T [rad/s].
    pub closed_loop_poles: Vec<Complex<f64>>,
    /// Poles of the plant from `motor` to the angle, cancelled against its zeros [rad/s].
    pub plant_poles: Vec<Complex<f64>>,
    /// Zeros of that plant (continuous) [rad/s].
    pub plant_zeros: Vec<Complex<f64>>,
    /// Margins of the pitch and the yaw loop.
    pub margins: Vec<LoopMargins>,
    /// Frequencies with γ² > [`COHERENCE_THRESHOLD`].
    pub coherent: usize,
    /// Largest |measured − model| magnitude over the coherent rows [dB].
    pub worst_mag_db: f64,
    /// Largest |measured − model| phase (wrapped) over the coherent rows [deg].
    pub worst_phase_deg: f64,
    /// What was assumed or noticed (linearisation notes, an unsettled start).
    pub notes: Vec<String>,
}

/// The scenario with `chirp` in it, its duration stretched to the sweep's end, validated.
pub fn with_chirp(scenario: &Scenario, chirp: Chirp) -> Result<Scenario, FrfError> {
    let mut sc = scenario.clone();
    let end = chirp.end_s();
    sc.file.chirp = Some(chirp);
    if sc.file.duration_s < end {
        sc.file.duration_s = end;
    }
    sc.file.validate()?;
    Ok(sc)
}

/// Default Welch segment for `n` samples: the largest power of two ≤ n/4 (seven half-
/// overlapping segments), within 256 ..= 16384 and never above n.
pub fn default_segment_len(n: usize) -> usize {
    let mut s = 256;
    while s * 2 <= n / 4 && s < 16_384 {
        s *= 2;
    }
    s.min(n.max(1))
}

/// Wrap an angle to (−180, 180] [deg].
pub fn wrap_deg(a: f64) -> f64 {
    let w = a.rem_euclid(360.0);
    if w > 180.0 {
        w - 360.0
    } else {
        w
    }
}

/// Run `scenario` (which must carry a chirp: see [`with_chirp`]) and measure its frequency
/// response; `segment_len` None picks [`default_segment_len`].
pub fn run(
    scenario: &Scenario,
    segment_len: Option<usize>,
    overlap: f64,
) -> Result<FrfResult, FrfError> {
    let chirp = scenario.file.chirp.clone().ok_or(FrfError::NoChirp)?;
    let records = Simulation::new(scenario)?.run_collect();
    measure(scenario, &chirp, &records, segment_len, overlap)
}

/// Measure a recorded session (a `dtras sim|rig --record` or app recording folder) that ran
/// a chirp: the chirp is its scenario's `[chirp]`, the angle its records' (on the rig: the
/// encoders).
/// `segment_len` and `overlap` as in [`run`].
pub fn measure_session(
    dir: &std::path::Path,
    segment_len: Option<usize>,
    overlap: f64,
) -> Result<FrfResult, FrfError> {
    let session = crate::record::Session::open(dir)?;
    // The scenario's chirp (on the rig timed from arming: moved onto the records' clock),
    // else the last live chirp the session ran (the Frequency tab's "Run live": already on
    // the records' clock, as `measure` reads it).
    let chirp = match &session.scenario.file.chirp {
        Some(c) if session.meta.source == crate::record::Source::Hardware => {
            on_record_clock(c, &session.events).map_err(|reason| FrfError::InSession {
                dir: dir.into(),
                reason,
            })?
        }
        Some(c) => c.clone(),
        None => last_live_chirp(&session.events)
            .ok_or_else(|| FrfError::RecordingWithoutChirp { dir: dir.into() })?,
    };
    let data = session.read_data()?;
    measure(
        &session.scenario,
        &chirp,
        &data.records,
        segment_len,
        overlap,
    )
    .map_err(|e| FrfError::InSession {
        dir: dir.into(),
        reason: e.to_string(),
    })
}

/// The last live chirp a session started and ran to its end: a `live_chirp` event with the
/// chirp, not followed before its end by an abort (a `live_chirp` event without one) or by
/// whatever stopped the motors (E-stop, disarm).
fn last_live_chirp(events: &[crate::record::Event]) -> Option<Chirp> {
    let mut last: Option<Chirp> = None;
    for e in events {
        let started = match e.kind.as_str() {
            "live_chirp" => e
                .detail
                .get("chirp")
                .and_then(|c| serde_json::from_value::<Chirp>(c.clone()).ok()),
            k if stops_motors(k) => None,
            _ => continue,
        };
        match started {
            Some(c) => last = Some(c),
            None if last.as_ref().is_some_and(|c| e.t_s < c.end_s()) => last = None,
            None => {}
        }
    }
    last
}

/// Whether an event kind stops the motors (and so ends whatever the loop was sweeping).
fn stops_motors(kind: &str) -> bool {
    matches!(
        kind,
        "emergency_stop" | "disarm" | "stop" | "motors_stopped" | "port_lost"
    )
}

/// A rig session's scenario chirp on the records' clock. On the rig the reference (and the
/// scenario's chirp with it) runs from arming, while records carry the loop's time: the sweep
/// ran from `start_s` after the `arm` event that stayed armed to its end. Err: why no such
/// arm is in the recording.
pub fn on_record_clock(chirp: &Chirp, events: &[crate::record::Event]) -> Result<Chirp, String> {
    let mut armed_at: Option<f64> = None;
    let mut ran = None;
    for e in events {
        if e.kind == "arm" {
            armed_at = Some(e.t_s);
        } else if stops_motors(&e.kind) {
            if let Some(t_a) = armed_at.take() {
                if e.t_s >= t_a + chirp.end_s() {
                    ran = Some(t_a);
                }
            }
        }
    }
    // Still armed when the recording ended: the records say whether the sweep is in them.
    let t_a = ran.or(armed_at).ok_or_else(|| {
        "the recording holds no arm that stayed armed through the chirp (on the rig the \
         scenario's chirp runs from arming: start the recording before arming, or use the \
         Frequency tab's Run live)"
            .to_string()
    })?;
    Ok(Chirp {
        start_s: t_a + chirp.start_s,
        ..chirp.clone()
    })
}

/// The axis angle a chirp is measured on: the record's true angle (simulation) or its
/// encoder angle (rig) [rad].
pub fn measured_angle(chirp: &Chirp, r: &LoopRecord) -> f64 {
    match chirp.axis {
        Axis::Pitch => r.truth.theta_rad,
        Axis::Yaw => r.truth.psi_rad,
    }
}

/// The measurement from a run's records (simulated or recorded with the same chirp).
pub fn measure(
    scenario: &Scenario,
    chirp: &Chirp,
    records: &[LoopRecord],
    segment_len: Option<usize>,
    overlap: f64,
) -> Result<FrfResult, FrfError> {
    let (x, y): (Vec<f64>, Vec<f64>) = records
        .iter()
        .filter(|r| chirp.active(r.t_s))
        .map(|r| (chirp.eval(r.t_s).0, measured_angle(chirp, r)))
        .unzip();
    // The operating point: the last tick before the sweep (the first if it starts at once).
    let before = records
        .iter()
        .take_while(|r| r.t_s < chirp.start_s)
        .last()
        .or(records.first());
    let Some(op_rec) = before else {
        return Err(SpectrumError::TooShort {
            len: 0,
            segment_len: segment_len.unwrap_or_else(|| default_segment_len(0)),
        }
        .into());
    };
    measure_series(scenario, chirp, op_rec, &x, &y, segment_len, overlap)
}

/// The measurement from the sweep's samples alone: `x` the chirp and `y` the angle
/// ([`measured_angle`]) at each control tick of the sweep, `op_rec` the record of the
/// operating point (the last tick before the sweep). What a live capture keeps instead of
/// every record.
pub fn measure_series(
    scenario: &Scenario,
    chirp: &Chirp,
    op_rec: &LoopRecord,
    x: &[f64],
    y: &[f64],
    segment_len: Option<usize>,
    overlap: f64,
) -> Result<FrfResult, FrfError> {
    let fs_hz = scenario.file.rates.control_hz;
    let welch = WelchOptions {
        segment_len: segment_len.unwrap_or_else(|| default_segment_len(x.len())),
        overlap,
        ..WelchOptions::default()
    };
    let measured = spectrum::h1(x, y, fs_hz, &welch)?;
    let op = OperatingPoint {
        state: op_rec.truth,
        duties: op_rec.duties,
        reference: op_rec.reference,
    };
    let mut notes = Vec::new();
    let rest = 0.5f64.to_radians();
    if op_rec.truth.theta_rate_rad_s.abs() > rest || op_rec.truth.psi_rate_rad_s.abs() > rest {
        notes.push(format!(
            "operating point not at rest at t = {:.2} s (θ̇ {:.2}°/s, ψ̇ {:.2}°/s): start the chirp later or add [initial] settle_s",
            op_rec.t_s,
            op_rec.truth.theta_rate_rad_s.to_degrees(),
            op_rec.truth.psi_rate_rad_s.to_degrees()
        ));
    }
    let lin = Linearisation::new(scenario, &op)?;
    notes.extend(lin.notes.iter().cloned());
    let motor = match chirp.inject {
        Injection::Output => {
            let m = chirp.motor();
            let duty_pct = op.duties.to_array()[m.index()];
            let ceiling = scenario.file.controller.duty_ceiling_pct;
            let thrust_gain = lin.plant.A[(axis_row(chirp.axis), 4 + m.index())];
            if thrust_gain == 0.0 || duty_pct >= ceiling - 1e-9 {
                let other = if m == Motor::positive(chirp.axis) {
                    Motor::negative(chirp.axis)
                } else {
                    Motor::positive(chirp.axis)
                };
                return Err(FrfError::NoAuthority {
                    motor: m.as_str(),
                    duty_pct,
                    other: other.as_str(),
                });
            }
            m
        }
        Injection::Reference => lin.active_motor(chirp.axis),
    };
    let model = lin.closed_loop(chirp.axis, chirp.inject, motor)?;
    let (band_lo_hz, band_hi_hz) = covered_band(chirp, welch.segment_len as f64 / fs_hz);
    if band_lo_hz >= band_hi_hz {
        return Err(FrfError::BandTooNarrow {
            duration_s: chirp.duration_s,
            segment_s: welch.segment_len as f64 / fs_hz,
        });
    }
    let mag = measured.mag_db();
    let phase = measured.phase_deg();
    let mut rows = Vec::new();
    for (i, f) in measured.freqs_hz.iter().enumerate() {
        if *f < band_lo_hz || *f > band_hi_hz || *f <= 0.0 || measured.h[i].norm() == 0.0 {
            continue;
        }
        let h = lin.closed_loop_response(&model, chirp.inject, *f)?;
        rows.push(FrfRow {
            freq_hz: *f,
            mag_db: mag[i],
            phase_deg: phase[i],
            coherence: measured.coherence[i],
            model_mag_db: 20.0 * h.norm().log10(),
            model_phase_deg: h.arg().to_degrees(),
        });
    }
    let (mut coherent, mut worst_mag_db, mut worst_phase_deg) = (0, 0.0f64, 0.0f64);
    for r in rows.iter().filter(|r| r.coherence > COHERENCE_THRESHOLD) {
        coherent += 1;
        worst_mag_db = worst_mag_db.max((r.mag_db - r.model_mag_db).abs());
        worst_phase_deg = worst_phase_deg.max(wrap_deg(r.phase_deg - r.model_phase_deg).abs());
    }
    let domain = lin.plant_sampled.domain;
    let closed_loop_poles = lin
        .closed_loop_poles()?
        .into_iter()
        .map(|p| s_plane(p, domain))
        .collect();
    let plant = lin.plant_siso(chirp.axis, motor)?;
    let (plant_poles, plant_zeros) = cancel(&plant.poles(), &plant.zeros(), 1e-6);
    let mut margins = Vec::with_capacity(2);
    for axis in [Axis::Pitch, Axis::Yaw] {
        let m = if axis == chirp.axis {
            motor
        } else {
            lin.active_motor(axis)
        };
        margins.push(LoopMargins {
            axis,
            motor: m,
            margins: lin.margins(m)?,
        });
    }
    Ok(FrfResult {
        chirp: chirp.clone(),
        fs_hz,
        welch,
        measured,
        rows,
        linearisation: lin,
        motor,
        closed_loop_poles,
        plant_poles,
        plant_zeros,
        margins,
        coherent,
        worst_mag_db,
        worst_phase_deg,
        notes,
    })
}

/// The band a sweep measures with segments of `segment_s`: the frequencies the chirp passes
/// at least half a segment after its start and before its end, [f(T_seg/2), f(T − T_seg/2)]
/// (a frequency swept past at the very edge of the sweep falls only on window tails, where
/// the response lags the input: biased). Reported rows stay inside it.
pub fn covered_band(chirp: &Chirp, segment_s: f64) -> (f64, f64) {
    let at = |tau: f64| chirp.f0_hz * (chirp.f1_hz / chirp.f0_hz).powf(tau / chirp.duration_s);
    let half = 0.5 * segment_s;
    (at(half), at(chirp.duration_s - half))
}

fn axis_row(axis: Axis) -> usize {
    match axis {
        Axis::Pitch => 1,
        Axis::Yaw => 3,
    }
}

/// Write the rows as CSV with exactly the columns [`FRF_COLUMNS`] (shortest round-trip
/// numbers, so the same run gives the same bytes).
pub fn write_csv(w: &mut impl Write, rows: &[FrfRow]) -> std::io::Result<()> {
    writeln!(w, "{}", FRF_COLUMNS.join(","))?;
    for r in rows {
        writeln!(
            w,
            "{},{},{},{},{},{}",
            r.freq_hz, r.mag_db, r.phase_deg, r.coherence, r.model_mag_db, r.model_phase_deg
        )?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::record::Event;
    use serde_json::json;

    fn chirp(start_s: f64) -> Chirp {
        Chirp {
            axis: Axis::Pitch,
            inject: Injection::Reference,
            motor: None,
            f0_hz: 0.5,
            f1_hz: 5.0,
            amplitude_deg: Some(1.0),
            amplitude_pct: None,
            duration_s: 10.0,
            start_s,
        }
    }

    fn ev(t_s: f64, kind: &str, detail: serde_json::Value) -> Event {
        Event {
            t_s,
            row: 0,
            kind: kind.into(),
            detail,
        }
    }

    #[test]
    fn a_rig_chirp_runs_from_the_arm_that_stayed_armed_through_it() {
        let c = chirp(2.0);
        // Armed at 3 s but stopped at 8 s (before 3 + 12); armed again at 20 s until 40 s.
        let events = vec![
            ev(3.0, "arm", json!({})),
            ev(8.0, "emergency_stop", json!({"duties_zeroed": true})),
            ev(20.0, "arm", json!({})),
            ev(40.0, "disarm", json!({"duties_zeroed": true})),
        ];
        assert_eq!(on_record_clock(&c, &events).expect("found").start_s, 22.0);
        // Still armed when the recording ends: that arm.
        assert_eq!(
            on_record_clock(&c, &events[..3]).expect("found").start_s,
            22.0
        );
        // Armed before the recording began: no way to know when the sweep ran.
        let err = on_record_clock(&c, &[]).expect_err("no arm");
        assert!(err.contains("start the recording before arming"), "{err}");
    }

    #[test]
    fn a_live_chirp_counts_unless_it_was_aborted_before_its_end() {
        let c = chirp(5.0);
        let started = ev(4.5, "live_chirp", json!({ "chirp": c }));
        let none = || json!({ "chirp": null });
        assert_eq!(
            last_live_chirp(std::slice::from_ref(&started)),
            Some(c.clone())
        );
        // Aborted mid-sweep, by its button or the E-stop: none.
        for abort in [
            ev(9.0, "live_chirp", none()),
            ev(9.0, "emergency_stop", json!({})),
        ] {
            assert_eq!(last_live_chirp(&[started.clone(), abort]), None);
        }
        // A disarm after the sweep's end (15 s) does not undo it.
        assert_eq!(
            last_live_chirp(&[started.clone(), ev(16.0, "disarm", json!({}))]),
            Some(c.clone())
        );
        // The last sweep that ran wins.
        let later = chirp(30.0);
        assert_eq!(
            last_live_chirp(&[started, ev(29.0, "live_chirp", json!({ "chirp": later }))]),
            Some(later)
        );
    }
}
