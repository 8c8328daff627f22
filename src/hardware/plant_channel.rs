//! The plant channel of the firmware-in-the-loop harness (docs/hardware.md, "The plant channel",
//! protocol version 1): `STEP` lines in (the duties measured at the simulated MCU's ESC pins),
//! the project's own [`PlantSim`] stepped to that time, `STATE` lines out (encoder counts and
//! the IMU sample the harness turns into UM7 packets). `dtras plant` runs [`serve`] on
//! stdin/stdout.
//!
//! Must not: model anything itself (the plant is [`PlantSim`]), read the wall clock, or answer
//! a line it could not parse (the harness treats any non-`STATE` answer as the end).

use crate::propulsion::MotorDuties;
use crate::scenario::Scenario;
use crate::sensors::ImuSample;
use crate::sim::PlantSim;
use std::io::{BufRead, Write};

/// The greeting line the plant writes before reading anything (version 1).
pub const GREETING: &str = "DTRAS-PLANT 1";

/// Largest duty on the channel [0.01 %]: 100 %.
pub const MAX_DUTY_WIRE: u16 = 10_000;

/// Largest advance of one `STEP` [µs]. The harness sends one per simulated millisecond; a far
/// larger jump is a broken sender, and stepping it would hang the plant (u64 µs of RK4 steps).
pub const MAX_STEP_ADVANCE_US: u64 = 1_000_000;

/// Why the channel stopped (each names the 1-based input line where that applies).
#[derive(Debug, thiserror::Error)]
pub enum PlantChannelError {
    /// A line that is not a valid `STEP`.
    #[error("plant channel line {line}: {reason}: {text:?}")]
    BadLine {
        /// 1-based line number on stdin.
        line: u64,
        /// What was wrong.
        reason: String,
        /// The line as read (without its newline).
        text: String,
    },
    /// Reading or writing the channel failed.
    #[error("plant channel i/o: {0}")]
    Io(#[from] std::io::Error),
}

/// One parsed `STEP` line.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Step {
    /// Simulated µs since the MCU's power-up.
    pub t_us: u64,
    /// Duties `down up left right` in 0.01 % (0–10000), as measured at the ESC pins.
    pub duties_wire: [u16; 4],
}

impl Step {
    /// The duties as [`MotorDuties`] [%] (value / 100).
    pub fn duties(&self) -> MotorDuties {
        let [down, up, left, right] = self.duties_wire.map(|w| f64::from(w) / 100.0);
        MotorDuties {
            down,
            up,
            left,
            right,
        }
    }
}

/// Parse `STEP <t_us> <down> <up> <left> <right>`; `Err` says what is wrong (no line number).
pub fn parse_step(text: &str) -> Result<Step, String> {
    // Single spaces only, as the protocol says: a tolerant split would accept lines another
    // plant implementation refuses.
    let f: Vec<&str> = text.split(' ').collect();
    if f.first() != Some(&"STEP") {
        return Err("expected a line starting with \"STEP \"".into());
    }
    if f.len() != 6 {
        return Err(format!(
            "expected 6 space-separated fields (STEP t_us down up left right), got {}",
            f.len()
        ));
    }
    let t_us = parse_digits::<u64>(f[1]).ok_or_else(|| format!("t_us {:?} is not a u64", f[1]))?;
    let mut duties_wire = [0u16; 4];
    for (i, (name, s)) in ["down", "up", "left", "right"]
        .iter()
        .zip(&f[2..6])
        .enumerate()
    {
        let w = parse_digits::<u16>(s)
            .filter(|w| *w <= MAX_DUTY_WIRE)
            .ok_or_else(|| format!("duty {name} {s:?} is not an integer in 0..={MAX_DUTY_WIRE}"))?;
        duties_wire[i] = w;
    }
    Ok(Step { t_us, duties_wire })
}

/// Decimal digits only: `str::parse` would also take a leading `+`.
fn parse_digits<T: std::str::FromStr>(s: &str) -> Option<T> {
    if s.is_empty() || !s.bytes().all(|b| b.is_ascii_digit()) {
        return None;
    }
    s.parse().ok()
}

/// One `STATE` answer.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct State {
    /// The plant's time after stepping [µs], rounded.
    pub t_us: u64,
    /// Absolute pitch encoder counts (zero at θ = 0).
    pub enc_pitch: i64,
    /// Absolute yaw encoder counts (zero at ψ = 0).
    pub enc_yaw: i64,
    /// Whether the plant's IMU took a sample during this step.
    pub imu_fresh: bool,
    /// That sample, or the previous one (zeros before the first).
    pub imu: ImuSample,
}

impl State {
    /// The `STATE …` line, without its newline (`{}` of f64: shortest exact decimal).
    pub fn line(&self) -> String {
        let s = &self.imu;
        let v = |a: [f64; 3]| format!("{} {} {}", a[0], a[1], a[2]);
        format!(
            "STATE {} {} {} {} {} {} {}",
            self.t_us,
            self.enc_pitch,
            self.enc_yaw,
            u8::from(self.imu_fresh),
            v(s.gyro_dps),
            v(s.accel_mps2),
            v(s.mag_ut)
        )
    }
}

/// The plant behind the channel: a [`PlantSim`] and the last IMU sample it reported.
#[derive(Debug, Clone)]
pub struct PlantChannel {
    plant: PlantSim,
    last_imu: ImuSample,
    last_t_us: Option<u64>,
}

impl PlantChannel {
    /// The scenario's plant at its initial state, motors stopped.
    pub fn new(scenario: &Scenario) -> Self {
        Self {
            plant: PlantSim::new(scenario),
            last_imu: ImuSample::default(),
            last_t_us: None,
        }
    }

    /// The plant (for tests and logs).
    pub fn plant(&self) -> &PlantSim {
        &self.plant
    }

    /// Apply a step's duties, step the plant while a whole plant step fits before `t_us`
    /// (as `RigEmulator::advance`), and answer. `Err` when `t_us` does not increase or jumps
    /// more than [`MAX_STEP_ADVANCE_US`].
    pub fn step(&mut self, step: &Step) -> Result<State, String> {
        if let Some(prev) = self.last_t_us {
            if step.t_us <= prev {
                return Err(format!(
                    "t_us {} does not increase (previous STEP at {prev})",
                    step.t_us
                ));
            }
            if step.t_us - prev > MAX_STEP_ADVANCE_US {
                return Err(format!(
                    "t_us {} jumps {} µs past the previous STEP (at most {MAX_STEP_ADVANCE_US})",
                    step.t_us,
                    step.t_us - prev
                ));
            }
        } else if step.t_us > MAX_STEP_ADVANCE_US {
            return Err(format!(
                "first t_us {} is more than {MAX_STEP_ADVANCE_US} µs after power-up",
                step.t_us
            ));
        }
        self.last_t_us = Some(step.t_us);
        // The duties measured over the last millisecond drive the next one.
        self.plant.set_duties(&step.duties());
        let dt = 1.0 / self.plant.plant_hz();
        let until_s = step.t_us as f64 * 1e-6;
        let mut fresh = false;
        while self.plant.time_s() + dt <= until_s + 1e-12 {
            self.plant.step();
            if let Some(s) = self.plant.take_imu() {
                self.last_imu = s;
                fresh = true;
            }
        }
        let enc = self.plant.encoders();
        Ok(State {
            t_us: (self.plant.time_s() * 1e6).round() as u64,
            enc_pitch: enc.pitch_counts,
            enc_yaw: enc.yaw_counts,
            imu_fresh: fresh,
            imu: self.last_imu,
        })
    }
}

/// Speak the channel until end of input: greet, then answer every `STEP` with one flushed
/// `STATE`. Returns the number of steps answered; a bad line ends it with
/// [`PlantChannelError::BadLine`] before anything is answered for it.
pub fn serve(
    channel: &mut PlantChannel,
    input: impl BufRead,
    mut output: impl Write,
) -> Result<u64, PlantChannelError> {
    writeln!(output, "{GREETING}")?;
    output.flush()?;
    let mut steps = 0u64;
    for (i, line) in input.lines().enumerate() {
        let text = line?;
        let bad = |reason: String| PlantChannelError::BadLine {
            line: i as u64 + 1,
            reason,
            text: text.clone(),
        };
        let step = parse_step(&text).map_err(bad)?;
        let state = channel.step(&step).map_err(bad)?;
        writeln!(output, "{}", state.line())?;
        // The harness waits for this answer before the next STEP.
        output.flush()?;
        steps += 1;
    }
    Ok(steps)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scenario() -> Scenario {
        let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
        Scenario::load(&root.join("assets/scenarios/rig_still.toml")).expect("scenario")
    }

    #[test]
    fn a_step_line_parses_to_time_and_duties_in_percent() {
        let s = parse_step("STEP 2000 5600 5150 0 10000").expect("parses");
        assert_eq!(s.t_us, 2000);
        assert_eq!(s.duties_wire, [5600, 5150, 0, 10000]);
        let d = s.duties();
        assert_eq!((d.down, d.up, d.left, d.right), (56.0, 51.5, 0.0, 100.0));
    }

    #[test]
    fn malformed_step_lines_are_refused_with_the_reason() {
        let cases = [
            ("", "STEP"),
            ("STATE 0 0 0 0 0", "STEP"),
            ("STEP 0 0 0 0", "6 space-separated"),
            ("STEP 0 0 0 0 0 0", "6 space-separated"),
            ("STEP  0 0 0 0 0", "6 space-separated"),
            ("STEP -1 0 0 0 0", "t_us"),
            ("STEP 1e3 0 0 0 0", "t_us"),
            ("STEP 0 10001 0 0 0", "duty down"),
            ("STEP 0 0 nan 0 0", "duty up"),
            ("STEP 0 0 0 inf 0", "duty left"),
            ("STEP 0 0 0 0 -5", "duty right"),
            ("STEP 0 0 0 0 +5", "duty right"),
            ("STEP 0 0 0 0 65536", "duty right"),
            ("STEP 0 0 0 0 5.5", "duty right"),
        ];
        for (line, want) in cases {
            let e = parse_step(line).expect_err(line);
            assert!(e.contains(want), "{line:?}: {e}");
        }
    }

    #[test]
    fn the_plant_steps_to_each_millisecond_and_answers_absolute_counts_and_imu_samples() {
        let sc = scenario();
        let mut ch = PlantChannel::new(&sc);
        let mut reference = PlantSim::new(&sc);
        let s0 = ch
            .step(&Step {
                t_us: 0,
                duties_wire: [0; 4],
            })
            .expect("step");
        // At t = 0 nothing is stepped: the power-up pose (θ ≈ −11.2°: non-zero absolute counts).
        assert_eq!(s0.t_us, 0);
        assert!(!s0.imu_fresh);
        assert_eq!(s0.imu, ImuSample::default());
        assert_eq!(s0.enc_pitch, reference.encoders().pitch_counts);
        assert_ne!(s0.enc_pitch, 0);
        let mut fresh = 0;
        for k in 1..=100u64 {
            let st = ch
                .step(&Step {
                    t_us: k * 1000,
                    duties_wire: [6000, 5500, 0, 0],
                })
                .expect("step");
            reference.set_duties(&MotorDuties {
                down: 60.0,
                up: 55.0,
                left: 0.0,
                right: 0.0,
            });
            let mut ref_fresh = None;
            // 1 kHz plant: exactly one plant step per millisecond.
            reference.step();
            if let Some(s) = reference.take_imu() {
                ref_fresh = Some(s);
            }
            assert_eq!(st.t_us, k * 1000);
            assert_eq!(st.enc_pitch, reference.encoders().pitch_counts);
            assert_eq!(st.imu_fresh, ref_fresh.is_some());
            if let Some(s) = ref_fresh {
                assert_eq!(st.imu, s);
                fresh += 1;
            }
        }
        // 110 Hz IMU over 100 ms.
        assert!((10..=12).contains(&fresh), "{fresh}");
        assert_eq!(ch.plant().duties().down, 60.0);
    }

    #[test]
    fn time_going_backwards_or_jumping_is_refused() {
        let mut ch = PlantChannel::new(&scenario());
        let st = |t_us| Step {
            t_us,
            duties_wire: [0; 4],
        };
        ch.step(&st(0)).expect("first");
        ch.step(&st(1000)).expect("second");
        assert!(ch
            .step(&st(1000))
            .unwrap_err()
            .contains("does not increase"));
        assert!(ch.step(&st(500)).unwrap_err().contains("does not increase"));
        assert!(ch.step(&st(5_000_000)).unwrap_err().contains("jumps"));
        let mut fresh = PlantChannel::new(&scenario());
        assert!(fresh
            .step(&st(u64::MAX))
            .unwrap_err()
            .contains("first t_us"));
    }

    #[test]
    fn serve_greets_answers_one_state_per_step_and_names_the_bad_line() {
        let sc = scenario();
        let mut ch = PlantChannel::new(&sc);
        let mut out = Vec::new();
        let n = serve(
            &mut ch,
            "STEP 0 0 0 0 0\nSTEP 1000 0 0 0 0\nSTEP 2000 0 0 0 0\n".as_bytes(),
            &mut out,
        )
        .expect("serves");
        assert_eq!(n, 3);
        let text = String::from_utf8(out).expect("utf8");
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(lines[0], GREETING);
        assert_eq!(lines.len(), 4);
        for (k, l) in lines[1..].iter().enumerate() {
            let f: Vec<&str> = l.split(' ').collect();
            assert_eq!(f[0], "STATE");
            assert_eq!(f.len(), 14, "{l}");
            assert_eq!(f[1], (k * 1000).to_string());
            // Every number reads back as a C strtod would.
            for x in &f[2..] {
                x.parse::<f64>().expect("a decimal");
            }
        }
        let mut ch = PlantChannel::new(&sc);
        let mut out = Vec::new();
        let e = serve(
            &mut ch,
            "STEP 0 0 0 0 0\nSTEP 1000 0 0 0 12000\nSTEP 2000 0 0 0 0\n".as_bytes(),
            &mut out,
        )
        .expect_err("bad line");
        let msg = e.to_string();
        assert!(
            matches!(e, PlantChannelError::BadLine { line: 2, .. }),
            "{msg}"
        );
        assert!(
            msg.contains("line 2") && msg.contains("duty right"),
            "{msg}"
        );
        // The bad line got no answer: greeting and the first STATE only.
        assert_eq!(String::from_utf8(out).expect("utf8").lines().count(), 2);
    }

    #[test]
    fn the_same_steps_give_the_same_states() {
        let sc = scenario();
        let run = || {
            let mut ch = PlantChannel::new(&sc);
            (0..300u64)
                .map(|k| {
                    ch.step(&Step {
                        t_us: k * 1000,
                        duties_wire: [5800, 5200, 5100, 5000],
                    })
                    .expect("step")
                    .line()
                })
                .collect::<Vec<_>>()
        };
        assert_eq!(run(), run());
    }
}
