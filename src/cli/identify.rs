//! `dtras identify --thrust FILE --static FILE --out params.toml`.

use anyhow::Context;
use clap::Args;
use dtras::model::identification;
use std::io::Write;
use std::path::PathBuf;

/// Arguments of `dtras identify`.
#[derive(Args, Debug)]
pub struct IdentifyArgs {
    /// Static thrust table (layout of thesis Table 3.2).
    #[arg(long)]
    pub thrust: PathBuf,
    /// Static pitch table (layout of thesis Table 3.4).
    #[arg(long = "static")]
    pub static_table: PathBuf,
    /// Parameter file to write.
    #[arg(long)]
    pub out: PathBuf,
}

/// Run the command.
pub fn run(a: IdentifyArgs) -> anyhow::Result<()> {
    let id =
        identification::identify(&a.thrust, &a.static_table).context("identification failed")?;
    print!("{}", identification::report(&id));
    let text = id.params.to_toml_string();
    super::write_atomic(&a.out, |w| {
        w.write_all(text.as_bytes())?;
        Ok(())
    })?;
    println!("wrote {}", a.out.display());
    Ok(())
}
