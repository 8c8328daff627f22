//! `dtras rig SCENARIO --port PATH [--arm] [--duration-s N] [--record DIR] [--rerun T] [--timing]`:
//! a scenario on a connected rig without the GUI (`dtras::hardware::rig_run`, docs/hardware.md
//! "Headless rig runs"). Progress goes to stderr, the summary line (and the timing line) to
//! stdout.
//!
//! Must not: hold run logic (parse, call the library, print).

use anyhow::Context;
use clap::Args;
use dtras::hardware::rig_run::{self, timing::Spread, Progress, RigRunOptions, RigRunReport};
use dtras::hardware::HwLoopConfig;
use dtras::scenario::Scenario;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

/// Arguments of `dtras rig`.
#[derive(Args, Debug)]
pub struct RigArgs {
    /// Scenario TOML file (its estimator, controller and trajectory run on the rig).
    pub scenario: PathBuf,
    /// Serial port of the rig (e.g. /dev/serial/by-id/…, or the /dev/pts/N that `dtras
    /// emulate` or `firmware/hil/run` prints).
    #[arg(long)]
    pub port: String,
    /// Baud rate (the firmware's default is 500 000; a pseudo-terminal ignores it).
    #[arg(long, default_value_t = 500_000)]
    pub baud: u32,
    /// Arm after the handshake: the motors get the controller's duties. Passing it acknowledges:
    /// "I understand that arming spins four propellers that can cut fingers; the rig is clear,
    /// clamped, and I can reach the emergency stop". Without it the run stays disarmed.
    #[arg(long)]
    pub arm: bool,
    /// Seconds to run after the handshake (armed: after arming). Default: the scenario's
    /// duration_s. Ctrl-C ends the run earlier (disarm, stop, flush).
    #[arg(long)]
    pub duration_s: Option<f64>,
    /// Record the run into this session folder (new or empty; same format as `dtras sim
    /// --record`).
    #[arg(long)]
    pub record: Option<PathBuf>,
    /// Log the run to rerun: `spawn` (start a viewer), `connect[=ADDR]` (a running viewer) or
    /// `save=FILE.rrd`.
    #[cfg(feature = "rerun")]
    #[arg(long, value_name = "TARGET")]
    pub rerun: Option<dtras::rerun_log::RerunTarget>,
    /// With --record: also write the rerun log as `session.rrd` into the session folder.
    #[cfg(feature = "rerun")]
    #[arg(long, requires = "record", conflicts_with = "rerun")]
    pub rrd: bool,
    /// Seconds to wait for the rig's HelloAck and first telemetry.
    #[arg(long, default_value_t = 5.0)]
    pub handshake_timeout_s: f64,
    /// Busy-wait the loop's whole period (costs a core; keeps the period on machines whose
    /// sleeps wake late).
    #[arg(long)]
    pub spin_wait: bool,
    /// Print the loop's timing at the end: period jitter, round trips, PC read → command.
    #[arg(long)]
    pub timing: bool,
}

fn ms(us: f64) -> String {
    format!("{:.2} ms", us / 1000.0)
}

fn spread(s: &Spread) -> String {
    format!(
        "p50 {} µs, p99 {} µs, max {} µs ({} samples)",
        s.p50_us, s.p99_us, s.max_us, s.samples
    )
}

fn summary(r: &RigRunReport) -> String {
    let l = &r.link;
    let mut line = format!(
        "rig run: {} records ({} armed) in {:.2} s, ended: {}; link: {} frames ok, {} bad \
         ({} CRC, {} malformed), {} dropped; round trip mean {}, p99 {}, max {} (last {})",
        r.records,
        r.armed_records,
        r.run_s,
        r.end,
        l.frames_ok,
        l.crc_errors + l.malformed,
        l.crc_errors,
        l.malformed,
        l.dropped,
        ms(f64::from(l.rtt.mean_us)),
        ms(f64::from(l.rtt.p99_us)),
        ms(f64::from(l.rtt.max_us)),
        l.rtt.window
    );
    if let Some(rec) = &r.recording {
        line.push_str(&format!(
            "; recorded {} rows, {} events to {}",
            rec.rows,
            rec.events,
            rec.dir.display()
        ));
    }
    if let Some(Ok(n)) = &r.rerun {
        line.push_str(&format!("; logged {n} rows to rerun"));
    }
    line
}

/// Run the command.
pub fn run(a: RigArgs) -> anyhow::Result<()> {
    // First, so that a Ctrl-C during the handshake stops cleanly too. A second one exits at
    // once: the rig's own watchdog then cuts the motors.
    let stop = Arc::new(AtomicBool::new(false));
    let s2 = stop.clone();
    ctrlc::set_handler(move || {
        if s2.swap(true, Ordering::SeqCst) {
            eprintln!(
                "second interrupt: exiting now; the rig's watchdog cuts the motors within {:.0} ms",
                dtras::link::WATCHDOG_S * 1000.0
            );
            std::process::exit(130);
        }
    })
    .context("installing the Ctrl-C handler")?;
    let sc = Scenario::load(&a.scenario)
        .with_context(|| format!("loading scenario {}", a.scenario.display()))?;
    let mut opts = RigRunOptions::new(&a.port);
    opts.baud = a.baud;
    opts.arm = a.arm;
    opts.duration_s = a.duration_s;
    opts.record.clone_from(&a.record);
    #[cfg(feature = "rerun")]
    {
        opts.rerun = super::rerun_target(a.rerun.clone(), a.rrd, a.record.as_deref());
    }
    opts.handshake_timeout_s = a.handshake_timeout_s;
    opts.loop_cfg = HwLoopConfig {
        spin_wait: a.spin_wait,
        ..HwLoopConfig::default()
    };
    opts.timing = a.timing;
    let port = a.port.clone();
    let report = rig_run::run(&sc, &opts, &stop, |p| match p {
        Progress::Handshake(h) => eprintln!(
            "rig on {port}: link protocol v{}, duty ceiling {:.2} % (PC side {:.2} %), watchdog \
             {:.0} ms, telemetry {} Hz",
            h.rig_version,
            h.rig_ceiling_pct,
            h.pc_ceiling_pct,
            h.watchdog_s * 1000.0,
            h.telemetry_hz
        ),
        Progress::Armed(d) => eprintln!(
            "ARMED: running {} for {d} s; Ctrl-C disarms and stops",
            sc.file.name
        ),
        Progress::Disarmed(d) => eprintln!(
            "running DISARMED (no --arm) for {d} s: telemetry, estimator and controller run, \
             the rig gets heartbeats and no duties"
        ),
        Progress::Stopping(why) => eprintln!("stopping ({why}): disarming, flushing"),
    })?;
    println!("{}", summary(&report));
    if let Some(t) = &report.timing {
        println!(
            "timing: loop period {:.0} µs, |period − nominal| {}; round trip {} ({} not sampled); \
             PC read → command {}",
            t.period_us,
            spread(&t.jitter),
            spread(&t.rtt),
            t.rtt_unsampled,
            spread(&t.pc_latency)
        );
    }
    if let Some(rec) = &report.recording {
        if let Some(e) = &rec.error {
            anyhow::bail!("the recording in {} is incomplete: {e}", rec.dir.display());
        }
        if let Some(e) = &rec.rerun_error {
            anyhow::bail!("the rerun log failed (the session folder is complete): {e}");
        }
    }
    if let Some(Err(e)) = &report.rerun {
        anyhow::bail!("the rerun log failed: {e}");
    }
    if !report.end.is_normal() {
        anyhow::bail!("the rig run ended early: {}", report.end);
    }
    Ok(())
}
