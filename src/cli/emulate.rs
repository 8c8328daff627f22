//! `dtras emulate [--scenario S] [--baud B] [--faults drop=…,corrupt=…,latency_ms=…,disconnect_after_s=…]`:
//! the simulated rig behind a pseudo-terminal, speaking the link protocol as the MCU would.

use anyhow::Context;
use clap::Args;
use dtras::hardware::{EmulatorConfig, FaultInjection, RigEmulator};
use dtras::scenario::Scenario;
use std::path::PathBuf;
use std::sync::atomic::AtomicBool;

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
    let stats = RigEmulator::new(&sc, cfg)
        .run(master, &stop)
        .context("emulator port")?;
    eprintln!("emulator stopped: {stats:?}");
    Ok(())
}
