//! `dtras emulate [--scenario S] [--baud B] [--faults drop=…,corrupt=…,latency_ms=…,disconnect_after_s=…]`:
//! the simulated rig behind a pseudo-terminal, speaking the link protocol as the MCU would.

use anyhow::Context;
use clap::Args;
use dtras::hardware::{EmulatorConfig, FaultInjection, RigEmulator};
use dtras::scenario::Scenario;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};

/// Arguments of `dtras emulate`.
#[derive(Args, Debug)]
pub struct EmulateArgs {
    /// Scenario whose plant, sensors and seed the rig uses (default: assets/scenarios/default.toml).
    #[arg(long)]
    pub scenario: Option<PathBuf>,
    /// Nominal baud rate (a pseudo-terminal carries any rate; recorded for the client).
    #[arg(long, default_value_t = 500_000)]
    pub baud: u32,
    /// Telemetry rate [Hz].
    #[arg(long, default_value_t = 500.0)]
    pub telemetry_hz: f64,
    /// Injected faults, e.g. `drop=0.05,corrupt=0.01,latency_ms=2,disconnect_after_s=10`.
    #[arg(long, default_value = "")]
    pub faults: String,
    /// Stop after this many seconds (default: run until Ctrl-C or an injected disconnect).
    #[arg(long)]
    pub duration_s: Option<f64>,
    /// Log the emulated rig (true state, sensors, duties, motors; arm, disarm, watchdog and
    /// disconnect events) to rerun: `spawn`, `connect[=ADDR]` or `save=FILE.rrd`.
    #[cfg(feature = "rerun")]
    #[arg(long, value_name = "TARGET")]
    pub rerun: Option<dtras::rerun_log::RerunTarget>,
}

/// Run the command.
pub fn run(a: EmulateArgs) -> anyhow::Result<()> {
    let path = a.scenario.unwrap_or_else(|| {
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("assets/scenarios/default.toml")
    });
    let sc =
        Scenario::load(&path).with_context(|| format!("loading scenario {}", path.display()))?;
    let faults: FaultInjection = a
        .faults
        .parse()
        .map_err(|e: String| anyhow::anyhow!("--faults: {e}"))?;
    if !(a.telemetry_hz.is_finite()
        && a.telemetry_hz > 0.0
        && a.telemetry_hz <= sc.file.rates.plant_hz)
    {
        anyhow::bail!(
            "--telemetry-hz must be in (0, plant rate {}] Hz",
            sc.file.rates.plant_hz
        );
    }
    if let Some(d) = a.duration_s {
        if !(d.is_finite() && d > 0.0) {
            anyhow::bail!("--duration-s must be a positive number of seconds, not {d}");
        }
    }
    let cfg = EmulatorConfig {
        telemetry_hz: a.telemetry_hz,
        faults,
        seed: sc.file.seed,
        ..Default::default()
    };
    let (master, _slave, dev) =
        dtras::hardware::transport::pty_pair().context("opening a pseudo-terminal")?;
    println!("{dev}");
    eprintln!(
        "DTRAS rig emulator on {dev} ({} baud nominal, telemetry {} Hz, scenario {}); Ctrl-C to stop",
        a.baud,
        a.telemetry_hz,
        path.display()
    );
    let stop = AtomicBool::new(false);
    let started = std::time::Instant::now();
    let mut emu = RigEmulator::new(&sc, cfg);
    #[cfg(feature = "rerun")]
    let mut log = match &a.rerun {
        Some(t) => {
            emu.observe_plant();
            Some(rerun_side::LogThread::start(t, &sc, &path)?)
        }
        None => None,
    };
    let stats = emu
        .run_observed(master, &stop, |emu| {
            #[cfg(feature = "rerun")]
            if let Some(l) = &mut log {
                l.observe(emu);
            }
            #[cfg(not(feature = "rerun"))]
            let _ = emu;
            if a.duration_s
                .is_some_and(|d| started.elapsed().as_secs_f64() >= d)
            {
                stop.store(true, Ordering::Relaxed);
            }
        })
        .context("emulator port")?;
    eprintln!("emulator stopped: {stats:?}");
    #[cfg(feature = "rerun")]
    if let Some(l) = log {
        let n = l.finish()?;
        eprintln!("logged {n} rows to rerun");
    }
    Ok(())
}

/// The emulator's rerun log, written on its own thread so the rig's timing never waits for it.
#[cfg(feature = "rerun")]
mod rerun_side {
    use dtras::hardware::RigEmulator;
    use dtras::record::Event;
    use dtras::rerun_log::{RerunLogger, RerunTarget};
    use dtras::scenario::Scenario;
    use dtras::sim::LoopRecord;
    use std::path::Path;
    use std::sync::mpsc::{channel, Sender};
    use std::thread::JoinHandle;

    enum Msg {
        Row(Box<LoopRecord>),
        Event(Event),
    }

    /// Feeds a [`RerunLogger`] on a thread from the emulator's observer.
    pub struct LogThread {
        tx: Sender<Msg>,
        thread: JoinHandle<anyhow::Result<u64>>,
        armed: bool,
        watchdog_trips: u64,
        disconnected: bool,
        rows: u64,
    }

    impl LogThread {
        /// Open the log (errors here, before the rig starts) and start its thread.
        pub fn start(target: &RerunTarget, sc: &Scenario, path: &Path) -> anyhow::Result<Self> {
            let name = format!("emulated rig: {}", path.display());
            let mut logger = RerunLogger::open_plant(target, sc, &name)?;
            let (tx, rx) = channel::<Msg>();
            let thread = std::thread::Builder::new()
                .name("dtras-rerun".into())
                .spawn(move || {
                    for m in rx {
                        match m {
                            Msg::Row(r) => logger.record(&r)?,
                            Msg::Event(e) => logger.event(&e)?,
                        }
                    }
                    Ok(logger.finish()?)
                })?;
            let _ = tx.send(Msg::Event(Event {
                t_s: 0.0,
                row: 0,
                kind: "emulator_start".into(),
                detail: serde_json::json!({ "scenario": sc.file.name }),
            }));
            Ok(Self {
                tx,
                thread,
                armed: false,
                watchdog_trips: 0,
                disconnected: false,
                rows: 0,
            })
        }

        fn event(&self, t_s: f64, row: u64, kind: &str, detail: serde_json::Value) {
            let _ = self.tx.send(Msg::Event(Event {
                t_s,
                row,
                kind: kind.into(),
                detail,
            }));
        }

        /// Take the rig's new plant records and log changes of arming, watchdog and link.
        pub fn observe(&mut self, emu: &mut RigEmulator) {
            for r in emu.take_plant_records() {
                if r.armed != self.armed {
                    self.armed = r.armed;
                    let kind = if r.armed { "arm" } else { "disarm" };
                    self.event(r.t_s, self.rows, kind, serde_json::Value::Null);
                }
                self.rows += 1;
                let _ = self.tx.send(Msg::Row(Box::new(r)));
            }
            let t = emu.plant().time_s();
            let trips = emu.stats().watchdog_trips;
            if trips > self.watchdog_trips {
                self.watchdog_trips = trips;
                self.event(
                    t,
                    self.rows,
                    "fault",
                    serde_json::json!({"watchdog": "no valid command for 100 ms: motors cut"}),
                );
            }
            if emu.disconnected() && !self.disconnected {
                self.disconnected = true;
                self.event(
                    t,
                    self.rows,
                    "link_lost",
                    serde_json::json!({"injected": true}),
                );
            }
        }

        /// Close the channel, let the thread send the rest, and wait for the sink.
        pub fn finish(self) -> anyhow::Result<u64> {
            drop(self.tx);
            self.thread
                .join()
                .map_err(|_| anyhow::anyhow!("the rerun log thread panicked"))?
        }
    }
}
