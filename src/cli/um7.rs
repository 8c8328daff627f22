//! `dtras um7 decode FILE`: print every register of every valid UM7 packet as one JSON line,
//! then the packet counts. `dtras um7 emulate`: an emulated UM7 on a pseudo-terminal (its path
//! on the first line of stdout), for trying the hardware loop's UM7 port without a sensor.

use anyhow::Context;
use clap::{Args, Subcommand};
use dtras::um7::{self, RegisterValue};
use std::io::Write;
use std::path::PathBuf;

/// Arguments of `dtras um7`.
#[derive(Args, Debug)]
pub struct Um7Args {
    #[command(subcommand)]
    cmd: Um7Cmd,
}

#[derive(Subcommand, Debug)]
enum Um7Cmd {
    /// Decode a captured UM7 byte stream (FILE), or a live sensor (--port).
    Decode {
        /// Captured binary stream.
        #[arg(required_unless_present = "port")]
        file: Option<PathBuf>,
        /// Serial port of a live UM7 (e.g. /dev/ttyUSB0).
        #[arg(long, conflicts_with = "file")]
        port: Option<String>,
        /// Baud rate of the live port (UM7 default 115200).
        #[arg(long, default_value_t = 115_200)]
        baud: u32,
        /// Stop after this many seconds of live data (default: until Ctrl-C).
        #[arg(long)]
        seconds: Option<f64>,
    },
    /// Run an emulated UM7 on a pseudo-terminal: prints its path, then broadcasts processed
    /// gyro, accel and mag and answers rate writes and ZERO_GYROS (docs/hardware.md).
    Emulate {
        /// All-processed broadcast rate at power-up [Hz] (0 = off).
        #[arg(long, default_value_t = 100)]
        rate_hz: u8,
        /// Gyro bias [°/s] in rig axes, `x,y,z` (ZERO_GYROS removes it).
        #[arg(long, default_value = "0,0,0", allow_hyphen_values = true)]
        gyro_bias_dps: String,
        /// Injected faults, e.g. `corrupt=0.01,non_finite=0.01` (probabilities per packet).
        #[arg(long, default_value = "")]
        faults: String,
        /// Stop after this many seconds (default: until Ctrl-C).
        #[arg(long)]
        duration_s: Option<f64>,
    },
}

/// One JSON line per register.
pub fn register_line(addr: u8, word: u32) -> String {
    let name = um7::register_name(addr)
        .map(str::to_string)
        .unwrap_or_else(|| format!("REG_0x{addr:02X}"));
    let values = match um7::register_value(addr, word) {
        RegisterValue::Values(v) => serde_json::json!(v),
        RegisterValue::Raw(w) => serde_json::json!([w]),
    };
    serde_json::json!({"address": addr, "name": name, "values": values}).to_string()
}

/// Run the command.
pub fn run(a: Um7Args) -> anyhow::Result<()> {
    match a.cmd {
        Um7Cmd::Decode {
            file: None,
            port: Some(port),
            baud,
            seconds,
        } => live(&port, baud, seconds),
        Um7Cmd::Decode {
            file: None,
            port: None,
            ..
        } => anyhow::bail!("give a FILE or --port"),
        Um7Cmd::Emulate {
            rate_hz,
            gyro_bias_dps,
            faults,
            duration_s,
        } => emulate(rate_hz, &gyro_bias_dps, &faults, duration_s),
        Um7Cmd::Decode {
            file: Some(file), ..
        } => {
            let bytes =
                std::fs::read(&file).with_context(|| format!("reading {}", file.display()))?;
            let mut dec = um7::Decoder::new();
            let stdout = std::io::stdout();
            let mut out = std::io::BufWriter::new(stdout.lock());
            feed_and_print(&mut dec, &bytes, &mut out)?;
            finish_and_print(&mut dec, &mut out)
        }
    }
}

#[cfg(feature = "hardware")]
fn live(port: &str, baud: u32, seconds: Option<f64>) -> anyhow::Result<()> {
    use dtras::hardware::Transport;
    let mut t = dtras::hardware::transport::open_port(port, baud)?;
    let mut dec = um7::Decoder::new();
    let start = std::time::Instant::now();
    let mut buf = [0u8; 512];
    let stdout = std::io::stdout();
    let mut out = std::io::LineWriter::new(stdout.lock());
    while seconds.is_none_or(|s| start.elapsed().as_secs_f64() < s) {
        let n = t.read(&mut buf, std::time::Duration::from_millis(50))?;
        feed_and_print(&mut dec, &buf[..n], &mut out)?;
    }
    finish_and_print(&mut dec, &mut out)
}

/// `x,y,z` as three finite numbers.
fn parse_triple(what: &str, s: &str) -> anyhow::Result<[f64; 3]> {
    let v: Vec<f64> = s
        .split(',')
        .map(|p| p.trim().parse::<f64>())
        .collect::<Result<_, _>>()
        .map_err(|_| anyhow::anyhow!("{what}: `{s}` is not three numbers x,y,z"))?;
    match v[..] {
        [x, y, z] if v.iter().all(|a| a.is_finite()) => Ok([x, y, z]),
        _ => anyhow::bail!("{what}: `{s}` is not three finite numbers x,y,z"),
    }
}

/// The emulator's faults from `corrupt=P,non_finite=P` (probabilities per packet).
fn parse_faults(cfg: &mut um7::Um7EmulatorConfig, s: &str) -> anyhow::Result<()> {
    for part in s.split(',').map(str::trim).filter(|p| !p.is_empty()) {
        let (k, v) = part
            .split_once('=')
            .ok_or_else(|| anyhow::anyhow!("--faults: `{part}`: expected key=value"))?;
        let p: f64 = v
            .trim()
            .parse()
            .ok()
            .filter(|p: &f64| (0.0..=1.0).contains(p))
            .ok_or_else(|| {
                anyhow::anyhow!("--faults: `{k}`: a probability in [0, 1], got `{v}`")
            })?;
        match k.trim() {
            "corrupt" => cfg.corrupt = p,
            "non_finite" => cfg.non_finite = p,
            other => anyhow::bail!("--faults: unknown fault `{other}` (corrupt, non_finite)"),
        }
    }
    Ok(())
}

#[cfg(all(unix, feature = "hardware"))]
fn emulate(
    rate_hz: u8,
    gyro_bias_dps: &str,
    faults: &str,
    duration_s: Option<f64>,
) -> anyhow::Result<()> {
    let mut cfg = um7::Um7EmulatorConfig {
        all_processed_rate_hz: rate_hz,
        gyro_bias_dps: parse_triple("--gyro-bias-dps", gyro_bias_dps)?,
        ..Default::default()
    };
    parse_faults(&mut cfg, faults)?;
    if let Some(d) = duration_s {
        if !(d.is_finite() && d > 0.0) {
            anyhow::bail!("--duration-s must be a positive number of seconds, not {d}");
        }
    }
    let emu = dtras::hardware::Um7Pty::new(cfg).context("starting the emulated UM7")?;
    println!("{}", emu.path());
    eprintln!(
        "emulated UM7 on {} ({rate_hz} Hz, at rest, gyro bias {gyro_bias_dps} °/s); Ctrl-C to stop",
        emu.path()
    );
    let start = std::time::Instant::now();
    while duration_s.is_none_or(|d| start.elapsed().as_secs_f64() < d) {
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    let stats = emu.stop().context("emulated UM7")?;
    eprintln!("emulated UM7 stopped: {stats:?}");
    Ok(())
}

#[cfg(not(all(unix, feature = "hardware")))]
fn emulate(_: u8, _: &str, _: &str, _: Option<f64>) -> anyhow::Result<()> {
    anyhow::bail!("this build has no pseudo-terminals (feature `hardware` on unix)")
}

/// Decode `bytes` and print one JSON line per register of every valid packet.
fn feed_and_print(
    dec: &mut um7::Decoder,
    bytes: &[u8],
    out: &mut impl Write,
) -> std::io::Result<()> {
    let mut res = Ok(());
    dec.feed(bytes, |p| {
        for (addr, word) in p.registers() {
            if res.is_ok() {
                res = writeln!(out, "{}", register_line(addr, word));
            }
        }
    });
    res
}

/// End of stream: count a trailing partial packet and print the closing counts line.
fn finish_and_print(dec: &mut um7::Decoder, out: &mut impl Write) -> anyhow::Result<()> {
    dec.finish();
    let st = dec.stats();
    writeln!(
        out,
        "{}",
        serde_json::json!({"valid_packets": st.valid_packets, "rejected_packets": st.rejected_packets})
    )?;
    Ok(())
}

#[cfg(not(feature = "hardware"))]
fn live(_port: &str, _baud: u32, _seconds: Option<f64>) -> anyhow::Result<()> {
    anyhow::bail!("this build has no serial support (feature `hardware`)")
}
