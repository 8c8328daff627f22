//! Soak tests (issue 12): the app's loop driven for one hour of simulated time as fast as it
//! runs, once on the simulated rig and once on the emulated rig with 5 % dropped and 1 %
//! corrupted frames. Memory stays bounded (the GUI's history holds a full-rate window and a
//! decimated long tier; the loop keeps only its run log) and the recording has every record
//! the loop produced.
//!
//! Each soak runs in a process of its own (the test re-runs this binary with one ignored
//! inner test), so the resident memory measured is that soak's alone. The loop is driven as
//! fast as it runs, but never more than 2 000 rows ahead of the recording's writer thread:
//! in real time the writer is far ahead of the loop, and a soak that outran it would only
//! measure the writer's queue.

mod common;

use dtras::app::history::{History, FULL_CAP, FULL_SLACK, LONG_CAP};
use dtras::app::loop_handle::{Clock, Telemetry};
use dtras::app::session::Session;
use dtras::hardware::supervisor::ARM_RISK_STATEMENT;
use dtras::hardware::{
    EmulatorConfig, FaultInjection, HardwareLoop, HwCommand, HwLoopConfig, MemoryTransport,
    RigEmulator, Transport,
};

use dtras::sim::LoopRecord;
use std::time::{Duration, Instant};

/// One hour of simulated time [s].
const HOUR_S: f64 = 3600.0;
/// Allowed growth of the resident memory from the first minute's end to the hour's [bytes]:
/// by then the bounded history is full, so anything more is a leak.
const GROWTH_AFTER_WARMUP_LIMIT: u64 = 1024 * 1024;
/// Allowed growth over the whole hour, the history's one-time fill included [bytes] (it
/// measured 4.5–5.4 MB for the emulated rig, so a 5 MB limit on it was flaky).
const GROWTH_LIMIT: u64 = 8 * 1024 * 1024;

/// How far the driven loop may run ahead of the recording's writer [rows].
const WRITER_LEAD: u64 = 2000;

/// Run the ignored inner test `name` in a process of its own and show what it printed.
fn in_own_process(name: &str) {
    let out = std::process::Command::new(std::env::current_exe().expect("test binary"))
        .args([
            "--exact",
            name,
            "--ignored",
            "--nocapture",
            "--test-threads",
            "1",
        ])
        .output()
        .expect("runs");
    let text = String::from_utf8_lossy(&out.stdout);
    println!("{text}{}", String::from_utf8_lossy(&out.stderr));
    assert!(out.status.success(), "{name} failed");
    assert!(text.contains("1 passed"), "{name} did not run: {text}");
}

/// Wait until the writer is at most [`WRITER_LEAD`] rows behind `ticks`.
fn pace(rows: impl Fn() -> u64, ticks: u64) {
    while rows() + WRITER_LEAD < ticks {
        std::thread::sleep(Duration::from_micros(200));
    }
}

#[test]
fn one_hour_on_the_simulated_rig_stays_bounded_and_records_every_record() {
    in_own_process("inner_soak_simulated_rig");
}

#[test]
fn one_hour_on_the_emulated_rig_with_dropped_and_corrupted_frames_stays_bounded() {
    in_own_process("inner_soak_emulated_rig");
}

/// Resident set size of this process [bytes] (Linux `/proc/self/statm`).
fn rss_bytes() -> u64 {
    let statm = std::fs::read_to_string("/proc/self/statm").expect("/proc/self/statm");
    let pages: u64 = statm
        .split_whitespace()
        .nth(1)
        .and_then(|v| v.parse().ok())
        .expect("resident pages");
    pages * 4096
}

/// Rows of a telemetry CSV (its lines less the header), counted without holding the file.
fn csv_rows(path: &std::path::Path) -> u64 {
    use std::io::Read;
    let mut f = std::fs::File::open(path).expect("telemetry.csv");
    let mut buf = vec![0u8; 1 << 20];
    let mut lines = 0u64;
    loop {
        let n = f.read(&mut buf).expect("read");
        if n == 0 {
            break;
        }
        lines += buf[..n].iter().filter(|b| **b == b'\n').count() as u64;
    }
    lines - 1
}

fn report(what: &str, ticks: u64, start: u64, after_warmup: u64, end: u64, wall: Duration) {
    println!(
        "soak {what}: {ticks} ticks in {:.1} s wall; RSS start {:.1} MB, after 60 s sim {:.1} MB, \
         end {:.1} MB; growth {:.2} MB from the start, {:.2} MB after warm-up",
        wall.as_secs_f64(),
        start as f64 / 1e6,
        after_warmup as f64 / 1e6,
        end as f64 / 1e6,
        end.saturating_sub(start) as f64 / 1e6,
        end.saturating_sub(after_warmup) as f64 / 1e6,
    );
}

#[test]
#[ignore = "run in its own process by one_hour_on_the_simulated_rig_…"]
fn inner_soak_simulated_rig() {
    let dir = tempfile::tempdir().expect("tmp");
    let rec_dir = dir.path().join("sim");
    let sc = dtras::app::default_scenario().expect("default scenario");
    let mut s = Session::start(sc, Clock::Manual, false).expect("session");
    s.start_recording(&rec_dir).expect("recording");
    let wall = Instant::now();
    let start = rss_bytes();
    let mut after_warmup = start;
    let mut t = 0.0;
    while t < HOUR_S {
        // 0.2 s of (virtual) wall time per call: under the loop's 0.25 s catch-up limit.
        s.run_for(0.2);
        t += 0.2;
        if let Some(r) = &s.recording {
            pace(|| r.writer.status().rows, s.handle.shared().ticks());
        }
        if (t - 60.0).abs() < 0.1 {
            after_warmup = rss_bytes();
        }
    }
    let end = rss_bytes();
    let ticks = s.handle.shared().ticks();
    report(
        "simulated rig",
        ticks,
        start,
        after_warmup,
        end,
        wall.elapsed(),
    );
    assert!(ticks >= (HOUR_S * 200.0) as u64, "{ticks} ticks");
    assert!(s.history.records().len() <= FULL_CAP + FULL_SLACK);
    assert!(s.history.long().len() <= LONG_CAP);
    assert_eq!(
        s.history.start_s(),
        0.0,
        "the long tier reaches back to t = 0"
    );
    assert!(
        end.saturating_sub(start) < GROWTH_LIMIT,
        "resident memory grew {} bytes over the hour",
        end - start
    );
    assert!(
        end.saturating_sub(after_warmup) < GROWTH_AFTER_WARMUP_LIMIT,
        "resident memory grew {} bytes after the first minute",
        end.saturating_sub(after_warmup)
    );
    s.stop_recording();
    let rep = s
        .finish_recording(Duration::from_secs(300))
        .expect("the recording finishes");
    assert_eq!(rep.error, None);
    assert_eq!(
        rep.rows, ticks,
        "the recording has every record the loop produced"
    );
    assert_eq!(csv_rows(&rec_dir.join("telemetry.csv")), ticks);
}

#[test]
#[ignore = "run in its own process by one_hour_on_the_emulated_rig_…"]
fn inner_soak_emulated_rig() {
    let dir = tempfile::tempdir().expect("tmp");
    let rec_dir = dir.path().join("rig");
    let sc = dtras::app::default_scenario().expect("default scenario");
    let (a, mut emu_port) = MemoryTransport::pair();
    let mut emu = RigEmulator::new(
        &sc,
        EmulatorConfig {
            faults: FaultInjection {
                drop: 0.05,
                corrupt: 0.01,
                ..Default::default()
            },
            ..Default::default()
        },
    );
    let cfg = HwLoopConfig::default();
    let dt = 1.0 / cfg.rate_hz;
    let mut lp = HardwareLoop::new(a, &sc, cfg).expect("loop");
    let (sink, writer) = dtras::record::start_writer(&rec_dir).expect("writer");
    lp.set_recording(Some(sink), 0.0);
    lp.hello();
    // The app's side: every record the loop hands over goes into the GUI's history.
    let mut history = History::default();
    let mut buf = [0u8; 4096];
    let (mut t, mut ticks, mut armed_ticks) = (0.0, 0u64, 0u64);
    let mut tick = |lp: &mut HardwareLoop<MemoryTransport>, t: f64| -> LoopRecord {
        loop {
            let n = emu_port.read(&mut buf, Duration::ZERO).expect("read");
            if n == 0 {
                break;
            }
            emu.receive(t, &buf[..n]);
        }
        emu.advance(t);
        let out = emu.take_output(t);
        if !out.is_empty() {
            emu_port.write_all(&out).expect("write");
        }
        lp.tick(t)
    };
    let wall = Instant::now();
    let start = rss_bytes();
    let mut after_warmup = start;
    let mut next_arm = 0.5;
    while t < HOUR_S {
        t += dt;
        let r = tick(&mut lp, t);
        ticks += 1;
        armed_ticks += u64::from(r.armed);
        let armed = r.armed;
        history.push(Telemetry {
            run_id: 1,
            record: r,
        });
        // Arm (again after a fault a lost frame may cause) so the motors run most of the hour.
        if ticks % 500 == 0 {
            pace(|| writer.status().rows, ticks);
        }
        if !armed && t >= next_arm {
            let _ = lp.handle(HwCommand::ClearFault, t);
            let _ = lp.handle(HwCommand::Arm(ARM_RISK_STATEMENT.into()), t);
            next_arm = t + 1.0;
        }
        if (t - 60.0).abs() < dt / 2.0 {
            after_warmup = rss_bytes();
        }
    }
    let end = rss_bytes();
    report(
        "emulated rig",
        ticks,
        start,
        after_warmup,
        end,
        wall.elapsed(),
    );
    let stats = lp.link_stats();
    assert!(
        stats.crc_errors > 0,
        "corruption must have been injected and counted"
    );
    assert!(
        armed_ticks > ticks / 2,
        "armed {armed_ticks} of {ticks} ticks"
    );
    assert!(history.records().len() <= FULL_CAP + FULL_SLACK);
    assert!(
        end.saturating_sub(start) < GROWTH_LIMIT,
        "resident memory grew {} bytes over the hour",
        end - start
    );
    assert!(
        end.saturating_sub(after_warmup) < GROWTH_AFTER_WARMUP_LIMIT,
        "resident memory grew {} bytes after the first minute",
        end.saturating_sub(after_warmup)
    );
    lp.set_recording(None, t);
    let st = writer.finish();
    assert_eq!(st.error, None);
    assert_eq!(
        st.rows, ticks,
        "the recording has every record the loop produced"
    );
    assert_eq!(csv_rows(&rec_dir.join("telemetry.csv")), ticks);
}
