//! One contract, two codecs: `tests/data/link_frames.txt` (written by an independent Python
//! codec, firmware/tools/gen_link_frames.py) checked against `dtras::link` here and against
//! the firmware's C codec by `make -C firmware test`. Then the MCU behaviours that
//! docs/link-protocol.md settles, checked on the Rust rig emulator (the firmware's host tests
//! check the same list on the C side).
//!
//! Core only (`cargo test --no-default-features --test link_contract`).

mod common;

use dtras::hardware::{EmulatorConfig, RigEmulator};
use dtras::link::{
    cobs, encode_frame, faults, status, FrameDecoder, LinkStats, Message, Telemetry, ARM_MAGIC,
    MAX_BODY, MAX_FRAME,
};

fn hex(s: &str) -> Vec<u8> {
    assert!(s.len() % 2 == 0, "odd hex `{s}`");
    (0..s.len())
        .step_by(2)
        .map(|i| u8::from_str_radix(&s[i..i + 2], 16).expect("hex"))
        .collect()
}

fn message(name: &str, fields: &str) -> Message {
    let v: Vec<i64> = if fields == "-" {
        Vec::new()
    } else {
        fields
            .split(',')
            .map(|x| x.parse().expect("field"))
            .collect()
    };
    let u16s = |i: usize| v[i] as u16;
    match name {
        "Hello" => Message::Hello {
            version: v[0] as u8,
        },
        "SetDuties" => Message::SetDuties {
            duties: [u16s(0), u16s(1), u16s(2), u16s(3)],
        },
        "Arm" => Message::Arm { magic: u16s(0) },
        "Disarm" => Message::Disarm,
        "Heartbeat" => Message::Heartbeat {
            pc_time_ms: u16s(0),
        },
        "HelloAck" => Message::HelloAck {
            version: v[0] as u8,
            duty_ceiling: u16s(1),
            telemetry_hz: u16s(2),
        },
        "Status" => Message::Status {
            status: v[0] as u8,
            faults: v[1] as u8,
            echo_type: v[2] as u8,
        },
        "Telemetry" => {
            assert_eq!(v.len(), 19, "telemetry has 19 fields");
            let i16s = |i: usize| [v[i] as i16, v[i + 1] as i16, v[i + 2] as i16];
            Message::Telemetry(Telemetry {
                mcu_time_us: v[0] as u32,
                enc_pitch: v[1] as i32,
                enc_yaw: v[2] as i32,
                gyro: i16s(3),
                accel: i16s(6),
                mag: i16s(9),
                duty_echo: [u16s(12), u16s(13), u16s(14), u16s(15)],
                status: v[16] as u8,
                faults: v[17] as u8,
                cmd_echo: v[18] as u8,
            })
        }
        other => panic!("unknown message name `{other}`"),
    }
}

#[test]
fn both_codecs_agree_with_the_shared_frames_file() {
    let path = common::root().join("tests/data/link_frames.txt");
    let text = std::fs::read_to_string(&path).expect("tests/data/link_frames.txt");
    let (mut n_ok, mut n_bad) = (0, 0);
    for (ln, line) in text.lines().enumerate() {
        let ln = ln + 1;
        if line.starts_with('#') || line.trim().is_empty() {
            continue;
        }
        let t: Vec<&str> = line.split_whitespace().collect();
        match t[0] {
            "ok" => {
                assert_eq!(t.len(), 6, "line {ln}: {line}");
                let seq: u8 = t[2].parse().expect("seq");
                let m = message(t[1], t[3]);
                let (body, frame) = (hex(t[4]), hex(t[5]));
                // Encode: identical bytes.
                let mut f = [0u8; MAX_FRAME];
                let n = encode_frame(&m, seq, &mut f);
                assert_eq!(&f[..n], &frame[..], "line {ln}: encoding of {m:?}");
                // The body is the COBS decode of the frame without its delimiter.
                let mut b = [0u8; MAX_BODY];
                let k = cobs::decode(&frame[..frame.len() - 1], &mut b).expect("COBS");
                assert_eq!(&b[..k], &body[..], "line {ln}: body");
                // Decode: exactly that message, nothing counted against it.
                let mut d = FrameDecoder::new();
                let mut got = Vec::new();
                d.feed(&frame, |s, m| got.push((s, m)));
                assert_eq!(got, vec![(seq, m)], "line {ln}");
                assert_eq!(
                    d.stats(),
                    LinkStats {
                        frames_ok: 1,
                        ..Default::default()
                    },
                    "line {ln}"
                );
                n_ok += 1;
            }
            "bad" => {
                assert_eq!(t.len(), 3, "line {ln}: {line}");
                let bytes = hex(t[2]);
                let mut d = FrameDecoder::new();
                d.feed(&bytes, |s, m| {
                    panic!("line {ln}: no message expected, got {s} {m:?}")
                });
                let st = d.stats();
                let want = match t[1] {
                    "crc" => (0, 1, 0),
                    "malformed" => (0, 0, 1),
                    "ignored" | "empty" => (0, 0, 0),
                    other => panic!("line {ln}: unknown outcome `{other}`"),
                };
                assert_eq!(
                    (st.frames_ok, st.crc_errors, st.malformed),
                    want,
                    "line {ln}: {} ({st:?})",
                    t[1]
                );
                assert_eq!(st.dropped, 0, "line {ln}");
                n_bad += 1;
            }
            other => panic!("line {ln}: unknown kind `{other}`"),
        }
    }
    assert!(
        n_ok >= 15 && n_bad >= 10,
        "{n_ok} valid, {n_bad} invalid lines"
    );
}

// ---- The emulator follows docs/link-protocol.md "MCU behaviour in detail" ----

/// The emulator on a scenario with the beam at rest (−11.21°), driven by a simulated clock.
struct Rig {
    emu: RigEmulator,
    t: f64,
    seq: u8,
    dec: FrameDecoder,
    got: Vec<(f64, Message)>,
}

impl Rig {
    fn new() -> Self {
        let sc = common::scenario_from(
            r#"
name = "contract"
params = "../params/default.toml"
duration_s = 60.0
[initial]
theta_deg = -11.2133
"#,
        );
        Self {
            emu: RigEmulator::new(&sc, EmulatorConfig::default()),
            t: 0.0,
            seq: 0,
            dec: FrameDecoder::new(),
            got: Vec::new(),
        }
    }
    fn send(&mut self, m: Message) -> u8 {
        let mut f = [0u8; MAX_FRAME];
        let s = self.seq;
        let n = encode_frame(&m, s, &mut f);
        self.seq = self.seq.wrapping_add(1);
        self.emu.receive(self.t, &f[..n]);
        s
    }
    fn raw(&mut self, bytes: &[u8]) {
        self.emu.receive(self.t, bytes);
    }
    /// Run for `dt` seconds in 1 ms steps, collecting what the rig sends.
    fn run(&mut self, dt: f64) {
        let end = self.t + dt;
        while self.t < end - 1e-9 {
            self.t += 0.001;
            self.emu.advance(self.t);
            let out = self.emu.take_output(self.t);
            let t = self.t;
            let got = &mut self.got;
            self.dec.feed(&out, |_, m| got.push((t, m)));
        }
    }
    fn telemetry(&self) -> Vec<Telemetry> {
        self.got
            .iter()
            .filter_map(|(_, m)| match m {
                Message::Telemetry(t) => Some(*t),
                _ => None,
            })
            .collect()
    }
    fn last_telemetry(&self) -> Telemetry {
        *self.telemetry().last().expect("telemetry")
    }
    fn statuses(&self) -> Vec<(u8, u8, u8)> {
        self.got
            .iter()
            .filter_map(|(_, m)| match m {
                Message::Status {
                    status,
                    faults,
                    echo_type,
                } => Some((*status, *faults, *echo_type)),
                _ => None,
            })
            .collect()
    }
    fn duties(&mut self, d: [u16; 4]) -> u8 {
        self.send(Message::SetDuties { duties: d })
    }
}

#[test]
fn emulator_streams_only_after_hello_and_answers_any_version_with_its_own() {
    let mut r = Rig::new();
    r.run(0.2);
    assert!(r.got.is_empty(), "nothing before the first Hello");
    assert!(!r.emu.armed(), "disarmed at power-up");
    r.send(Message::Hello { version: 1 });
    r.run(0.1);
    assert_eq!(
        r.got.first().map(|m| m.1),
        Some(Message::HelloAck {
            version: 2,
            duty_ceiling: 7400,
            telemetry_hz: 500
        })
    );
    // Telemetry after a version mismatch: it streams (the PC is the one that refuses).
    let n = r.telemetry().len();
    assert!((49..=51).contains(&n), "{n} frames in 100 ms");
    // The watchdog does not run while disarmed: no commands for 300 ms, no fault.
    assert_eq!(r.last_telemetry().faults & faults::WATCHDOG, 0);
    // A Hello mid-stream is answered again and changes nothing else.
    r.send(Message::Hello { version: 2 });
    r.run(0.01);
    let acks = r
        .got
        .iter()
        .filter(|m| matches!(m.1, Message::HelloAck { .. }))
        .count();
    assert_eq!(acks, 2);
    assert!(
        r.statuses().is_empty(),
        "Status only answers Arm and Disarm"
    );
    // IMU fresh: set in the frames after a new sample (110 Hz of 500 Hz), never a timeout.
    let tl = r.telemetry();
    let fresh = tl
        .iter()
        .filter(|t| t.status & status::IMU_FRESH != 0)
        .count();
    assert!((8..=15).contains(&fresh), "{fresh} fresh of {}", tl.len());
    assert!(tl.iter().all(|t| t.faults & faults::IMU_TIMEOUT == 0));
}

#[test]
fn emulator_encoders_count_from_the_power_up_pose() {
    let mut r = Rig::new();
    r.send(Message::Hello { version: 2 });
    r.run(0.05);
    let t = r.last_telemetry();
    // The beam rests at −11.2133° (−32 counts from level): a real incremental encoder reads 0.
    assert_eq!((t.enc_pitch, t.enc_yaw), (0, 0));
}

#[test]
fn emulator_unknown_types_are_ignored_and_bad_frames_set_bit_1_once() {
    let mut r = Rig::new();
    r.send(Message::Hello { version: 2 });
    r.run(0.01);
    let echo = r.last_telemetry().cmd_echo;
    // Unknown type 0x42 with a good CRC (from the frames file): no fault, not echoed.
    let n0 = r.telemetry().len();
    r.raw(&hex("084203090807e4b800"));
    r.run(0.004);
    let after = &r.telemetry()[n0..];
    assert!(!after.is_empty());
    assert!(after.iter().all(|t| t.faults & faults::BAD_FRAME == 0));
    assert!(
        after.iter().all(|t| t.cmd_echo == echo),
        "cmd_echo counts only known types"
    );
    // A CRC error: bit 1 in the next telemetry only.
    r.raw(&hex("0702018812881301010103d8eb00"));
    let n = r.telemetry().len();
    r.run(0.006);
    let tl = r.telemetry();
    assert_ne!(tl[n].faults & faults::BAD_FRAME, 0);
    assert_eq!(tl.last().expect("t").faults & faults::BAD_FRAME, 0);
    // Empty frames are nothing.
    r.raw(&[0, 0, 0]);
    r.run(0.004);
    assert_eq!(r.last_telemetry().faults & faults::BAD_FRAME, 0);
    // cmd_echo follows any valid frame of a known type.
    let s = r.send(Message::Heartbeat { pc_time_ms: 1 });
    r.run(0.004);
    assert_eq!(r.last_telemetry().cmd_echo, s);
}

#[test]
fn emulator_arming_ceiling_watchdog_and_fault_bits_follow_the_contract() {
    let mut r = Rig::new();
    r.send(Message::Hello { version: 2 });
    r.run(0.01);
    // Wrong magic: refused, bit 2, answered by Status.
    r.send(Message::Arm { magic: 0x1234 });
    r.run(0.002);
    assert_eq!(r.statuses().last(), Some(&(0, faults::ARM_REFUSED, 0x03)));
    // Duties above idle: refused too.
    r.duties([5001, 0, 0, 0]);
    r.send(Message::Arm { magic: ARM_MAGIC });
    r.run(0.002);
    assert!(!r.emu.armed());
    // Idle: armed; a successful Arm clears bit 2.
    r.duties([5000, 0, 0, 0]);
    r.send(Message::Arm { magic: ARM_MAGIC });
    r.run(0.002);
    assert!(r.emu.armed());
    assert_eq!(r.statuses().last(), Some(&(status::ARMED, 0, 0x03)));
    // SetDuties above 10000: taken as 10000, then the ceiling: 7400 with status bit 2.
    r.duties([12000, 8000, 7400, 0]);
    r.run(0.004);
    let t = r.last_telemetry();
    assert_eq!(t.duty_echo, [7400, 7400, 7400, 0]);
    assert_ne!(t.status & status::CEILING_CLAMPED, 0);
    // A wrong magic while armed: refused (bit 2) and still armed.
    r.send(Message::Arm { magic: 0 });
    r.run(0.002);
    assert!(r.emu.armed());
    assert_eq!(
        r.statuses().last(),
        Some(&(
            status::ARMED | status::CEILING_CLAMPED,
            faults::ARM_REFUSED,
            0x03
        ))
    );
    // Watchdog: armed, commands stop: cut 100 ms after the last one.
    let t_last = r.t;
    r.duties([6000, 0, 0, 0]);
    r.run(0.099);
    assert!(r.emu.armed(), "still armed at 99 ms");
    r.run(0.002);
    assert!(!r.emu.armed(), "cut by 101 ms");
    let cut = r.emu.last_watchdog_cut_s.expect("cut");
    assert!(
        (cut - t_last - 0.1).abs() < 0.0015,
        "cut at {:.4} s",
        cut - t_last
    );
    r.run(0.004);
    let t = r.last_telemetry();
    assert_eq!(t.duty_echo, [0; 4]);
    assert_ne!(t.faults & faults::WATCHDOG, 0);
    assert_eq!(t.status & (status::ARMED | status::CEILING_CLAMPED), 0);
    // The commanded duties survive the trip: re-arming is refused until an idle command,
    // and a refused Arm leaves bit 0 set; only a successful one clears it.
    r.send(Message::Arm { magic: ARM_MAGIC });
    r.run(0.002);
    assert!(!r.emu.armed());
    assert_eq!(
        r.statuses().last(),
        Some(&(0, faults::WATCHDOG | faults::ARM_REFUSED, 0x03))
    );
    r.duties([0; 4]);
    r.send(Message::Arm { magic: ARM_MAGIC });
    r.run(0.002);
    assert_eq!(r.statuses().last(), Some(&(status::ARMED, 0, 0x03)));
    // Disarm: outputs zero, Status answers.
    r.send(Message::Disarm);
    r.run(0.004);
    assert_eq!(r.statuses().last(), Some(&(0, 0, 0x04)));
    assert_eq!(r.last_telemetry().duty_echo, [0; 4]);
}
