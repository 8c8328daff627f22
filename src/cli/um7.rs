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
    /// Decode a captured UM7 byte stream.
    Decode {
        /// Captured binary stream.
        file: PathBuf,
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
        Um7Cmd::Decode { file } => {
            let bytes =
                std::fs::read(&file).with_context(|| format!("reading {}", file.display()))?;
            let mut dec = um7::Decoder::new();
            let stdout = std::io::stdout();
            let mut out = std::io::BufWriter::new(stdout.lock());
            let mut res = Ok(());
            dec.feed(&bytes, |p| {
                for (addr, word) in p.registers() {
                    if res.is_ok() {
                        res = writeln!(out, "{}", register_line(addr, word));
                    }
                }
            });
            res?;
            dec.finish();
            let st = dec.stats();
            writeln!(
                out,
                "{}",
                serde_json::json!({"valid_packets": st.valid_packets, "rejected_packets": st.rejected_packets})
            )?;
            Ok(())
        }
    }
}
