//! `dtras um7 decode FILE`: print every register of every valid UM7 packet as one JSON line,
//! then the packet counts.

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
