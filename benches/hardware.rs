//! Hardware-path benchmarks (issue 7): link decode throughput (criterion), and two
//! distributions criterion does not report — telemetry-in → command-out latency through a real
//! pseudo-terminal, and the hardware loop's period jitter at 500 Hz — printed as percentiles.
//! Results: docs/performance.md.
// `criterion_group!` generates undocumented public functions.
#![allow(missing_docs)]

use criterion::{criterion_group, Criterion, Throughput};
use dtras::hardware::supervisor::ARM_RISK_STATEMENT;
use dtras::hardware::{
    EmulatorConfig, HardwareLoop, HwCommand, HwLoopConfig, RigEmulator, Transport,
};
use dtras::link::{encode_frame, FrameDecoder, Message, Telemetry, MAX_FRAME};
use dtras::scenario::Scenario;
use std::hint::black_box;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

fn stream(n: usize) -> Vec<u8> {
    let mut v = Vec::with_capacity(n * 46);
    let mut f = [0u8; MAX_FRAME];
    for i in 0..n {
        let t = Telemetry {
            mcu_time_us: i as u32 * 2000,
            enc_pitch: i as i32,
            enc_yaw: -(i as i32),
            gyro: [12, -40, 3],
            accel: [17, -3, 981],
            mag: [250, 12, -398],
            duty_echo: [5600, 5150, 5300, 5000],
            status: 3,
            faults: 0,
            cmd_echo: i as u8,
        };
        let k = encode_frame(&Message::Telemetry(t), i as u8, &mut f);
        v.extend_from_slice(&f[..k]);
    }
    v
}

fn bench_decode(c: &mut Criterion) {
    let n = 10_000;
    let s = stream(n);
    let mut g = c.benchmark_group("link");
    g.throughput(Throughput::Elements(n as u64));
    g.bench_function("decode_telemetry_frames", |b| {
        b.iter(|| {
            let mut d = FrameDecoder::new();
            let mut k = 0usize;
            d.feed(black_box(&s), |_, _| k += 1);
            assert_eq!(k, n);
            k
        });
    });
    g.finish();
}

fn pct(v: &mut [f64], p: f64) -> f64 {
    v.sort_by(f64::total_cmp);
    v[((v.len() as f64 - 1.0) * p).round() as usize]
}

fn scenario() -> Scenario {
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("assets/scenarios/open_loop_level.toml");
    Scenario::load(&p).expect("scenario")
}

/// The PC end of the latency bench: after each write, the next read blocks until data arrive
/// (the thread sleeps in `poll` and is woken by the kernel), so that every `tick` answers
/// exactly one telemetry frame as soon as it can read it. The tick's own reads are what the
/// loop does every period. (A tick loop that never waited would flood the pty with
/// heartbeats, and a flood frame already in flight would pass for an answer.)
struct AnswerEach<T: Transport> {
    inner: T,
    wrote: bool,
    stop: Arc<AtomicBool>,
}

impl<T: Transport> Transport for AnswerEach<T> {
    fn name(&self) -> String {
        self.inner.name()
    }
    fn write_all(&mut self, bytes: &[u8]) -> Result<(), dtras::hardware::TransportError> {
        self.wrote = true;
        self.inner.write_all(bytes)
    }
    fn read(
        &mut self,
        buf: &mut [u8],
        timeout: Duration,
    ) -> Result<usize, dtras::hardware::TransportError> {
        if !self.wrote {
            return self.inner.read(buf, timeout);
        }
        loop {
            let n = self.inner.read(buf, Duration::from_millis(5))?;
            if n > 0 {
                self.wrote = false;
                return Ok(n);
            }
            if self.stop.load(Ordering::Relaxed) {
                return Ok(0);
            }
        }
    }
}

/// MCU side writes a telemetry frame; the PC side (a HardwareLoop tick: poll, EKF, controller,
/// send) answers it as soon as it has read it; the MCU side times until that command arrives.
fn pty_latency() {
    let sc = scenario();
    let (mut mcu, pc, _) = dtras::hardware::transport::pty_pair().expect("pty");
    let stop = Arc::new(AtomicBool::new(false));
    let s2 = stop.clone();
    let pc_thread = std::thread::spawn(move || {
        let port = AnswerEach {
            inner: pc,
            wrote: true,
            stop: s2.clone(),
        };
        let mut lp = HardwareLoop::new(port, &sc, HwLoopConfig::default()).expect("loop");
        let t0 = Instant::now();
        while !s2.load(Ordering::Relaxed) {
            lp.tick(t0.elapsed().as_secs_f64());
        }
    });
    let mut f = [0u8; MAX_FRAME];
    let mut buf = [0u8; 4096];
    let mut lat = Vec::new();
    let mut dec = FrameDecoder::new();
    for i in 0..3000u32 {
        // Drain whatever the PC sent before.
        while mcu.read(&mut buf, Duration::ZERO).unwrap_or(0) > 0 {}
        let t = Telemetry {
            mcu_time_us: i * 2000,
            ..Default::default()
        };
        let k = encode_frame(&Message::Telemetry(t), i as u8, &mut f);
        let sent = Instant::now();
        mcu.write_all(&f[..k]).expect("write");
        let mut got = false;
        while !got && sent.elapsed() < Duration::from_millis(50) {
            let n = mcu.read(&mut buf, Duration::from_millis(5)).unwrap_or(0);
            dec.feed(&buf[..n], |_, _| got = true);
        }
        if got {
            lat.push(sent.elapsed().as_secs_f64() * 1e6);
        }
        std::thread::sleep(Duration::from_micros(500));
    }
    stop.store(true, Ordering::Relaxed);
    let _ = pc_thread.join();
    let n = lat.len();
    println!(
        "pty telemetry→command latency over {n} frames: p50 {:.0} µs, p99 {:.0} µs, max {:.0} µs (target p99 ≤ 1000 µs)",
        pct(&mut lat, 0.5),
        pct(&mut lat, 0.99),
        pct(&mut lat, 1.0)
    );
}

/// Make the calling thread SCHED_FIFO (priority 10); false where not permitted.
fn try_realtime() -> bool {
    let p = libc::sched_param { sched_priority: 10 };
    // SAFETY: pid 0 is the calling thread; `p` is a valid parameter block for the call.
    unsafe { libc::sched_setscheduler(0, libc::SCHED_FIFO, &p) == 0 }
}

/// The hardware loop at 500 Hz against the emulator on a pty for 5 s: period jitter. With
/// `realtime`, the loop thread runs SCHED_FIFO (if this process may).
fn loop_jitter(spin_wait: bool, realtime: bool) {
    let sc = scenario();
    let (master, slave, _) = dtras::hardware::transport::pty_pair().expect("pty");
    let stop = Arc::new(AtomicBool::new(false));
    let s2 = stop.clone();
    let emu = RigEmulator::new(&sc, EmulatorConfig::default());
    let emu_thread = std::thread::spawn(move || emu.run(master, &s2));
    let (cmd_tx, cmd_rx) = std::sync::mpsc::channel();
    let (rec_tx, _rec_rx) = std::sync::mpsc::sync_channel(10);
    let lp = HardwareLoop::new(
        slave,
        &sc,
        HwLoopConfig {
            spin_wait,
            ..Default::default()
        },
    )
    .expect("loop");
    let ticks = Arc::new(std::sync::Mutex::new(Vec::with_capacity(3000)));
    let t2 = ticks.clone();
    let (rt_tx, rt_rx) = std::sync::mpsc::channel();
    let rtt = Arc::new(std::sync::Mutex::new(dtras::link::RttSummary::default()));
    let r2 = rtt.clone();
    let h = std::thread::spawn(move || {
        let _ = rt_tx.send(realtime && try_realtime());
        let mut n = 0u64;
        lp.run(cmd_rx, rec_tx, move |_, l| {
            let now = Instant::now();
            if let Ok(mut v) = t2.lock() {
                v.push(now);
            }
            n += 1;
            // The round trips of the last 512 (≈ 1 s): taken every 250 ticks, after the stamp.
            if n % 250 == 0 {
                if let Ok(mut r) = r2.lock() {
                    *r = l.link_stats().rtt;
                }
            }
        })
    });
    std::thread::sleep(Duration::from_millis(300));
    let _ = cmd_tx.send(HwCommand::Arm(ARM_RISK_STATEMENT.into()));
    std::thread::sleep(Duration::from_secs(5));
    let _ = cmd_tx.send(HwCommand::Stop);
    let _ = h.join();
    stop.store(true, Ordering::Relaxed);
    let _ = emu_thread.join();
    let v = ticks.lock().map(|v| v.clone()).unwrap_or_default();
    let mut jit: Vec<f64> = v
        .windows(2)
        .map(|w| ((w[1] - w[0]).as_secs_f64() * 1e6 - 2000.0).abs())
        .collect();
    let n = jit.len();
    let rt = match (realtime, rt_rx.try_recv().unwrap_or(false)) {
        (false, _) => "",
        (true, true) => ", SCHED_FIFO",
        (true, false) => ", SCHED_FIFO refused (not permitted): normal priority",
    };
    println!(
        "hardware loop at 500 Hz (spin_wait = {spin_wait}{rt}), {n} periods: |period − 2 ms| p50 {:.0} µs, p99 {:.0} µs, max {:.0} µs (target p99 ≤ 200 µs)",
        pct(&mut jit, 0.5),
        pct(&mut jit, 0.99),
        pct(&mut jit, 1.0)
    );
    let r = rtt.lock().map(|r| *r).unwrap_or_default();
    println!(
        "  round trip PC → rig → PC over the last {} (of {}): min {} µs, mean {} µs, p99 {} µs, max {} µs",
        r.window, r.samples, r.min_us, r.mean_us, r.p99_us, r.max_us
    );
}

criterion_group!(benches, bench_decode);

fn main() {
    benches();
    Criterion::default().configure_from_args().final_summary();
    if std::env::args().any(|a| a == "--list") {
        return;
    }
    pty_latency();
    loop_jitter(false, false);
    loop_jitter(true, false);
    // Sleep-then-spin only: a thread at real-time priority that spins the whole period would
    // take a core from everything else.
    #[cfg(target_os = "linux")]
    loop_jitter(false, true);
}
