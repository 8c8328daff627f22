//! `dtras figures --out DIR`: regenerate the thesis figures of SPEC §9 and §11 as publication
//! figures (vector SVG and 300-dpi PNG, light by default; `render::publication`), each
//! figure's data as CSV, Tables 5.1/5.2, and the fidelity page.

use anyhow::Context;
use clap::{Args, ValueEnum};
use dtras::figures::{self, Assets, Figure};
use dtras::render::publication::{self, PublicationStyle, Theme};
use indicatif::{ProgressBar, ProgressStyle};
use std::path::PathBuf;

/// Arguments of `dtras figures`.
#[derive(Args, Debug)]
pub struct FiguresArgs {
    /// Output folder (created).
    #[arg(long)]
    pub out: PathBuf,
    /// Only these figures (ids as listed by --list).
    #[arg(long, value_delimiter = ',')]
    pub only: Vec<String>,
    /// List the figure ids and exit.
    #[arg(long)]
    pub list: bool,
    /// Output formats: vector SVG, PNG, or both.
    #[arg(long, value_delimiter = ',', default_values_t = [Format::Svg, Format::Png])]
    pub format: Vec<Format>,
    /// Light (print, the default) or dark (the app's look).
    #[arg(long, value_enum, default_value_t = ThemeArg::Light)]
    pub theme: ThemeArg,
    /// Resolution of the PNGs [dots per inch] (the figures are 6.5 in wide).
    #[arg(long, default_value_t = 300.0)]
    pub dpi: f64,
    /// Also write the fidelity page (thesis beside ours, written into the output folder as
    /// fidelity.md whenever every figure is built) to this file, e.g. docs/fidelity.md.
    #[arg(long)]
    pub fidelity: Option<PathBuf>,
}

/// A figure file format.
#[derive(ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum Format {
    /// Vector SVG.
    Svg,
    /// Raster PNG at --dpi.
    Png,
}

impl std::fmt::Display for Format {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Format::Svg => "svg",
            Format::Png => "png",
        })
    }
}

/// The figures' theme.
#[derive(ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum ThemeArg {
    /// White background.
    Light,
    /// Dark background.
    Dark,
}

/// Run the command.
pub fn run(a: FiguresArgs) -> anyhow::Result<()> {
    if !(a.dpi.is_finite() && (30.0..=1200.0).contains(&a.dpi)) {
        anyhow::bail!("--dpi must be 30 ..= 1200, got {}", a.dpi);
    }
    if a.format.is_empty() {
        anyhow::bail!("--format needs svg, png or both");
    }
    if a.list {
        for id in figures::FIGURE_IDS {
            println!("{id}");
        }
        return Ok(());
    }
    if a.fidelity.is_some() && !a.only.is_empty() {
        anyhow::bail!("--fidelity needs every figure: leave out --only");
    }
    let ids: Vec<&str> = if a.only.is_empty() {
        figures::FIGURE_IDS.to_vec()
    } else {
        for o in &a.only {
            if !figures::FIGURE_IDS.contains(&o.as_str()) {
                anyhow::bail!("unknown figure `{o}` (dtras figures --list)");
            }
        }
        figures::FIGURE_IDS
            .iter()
            .copied()
            .filter(|id| a.only.iter().any(|o| o == id))
            .collect()
    };
    std::fs::create_dir_all(&a.out).with_context(|| format!("creating {}", a.out.display()))?;
    let assets = Assets::shipped();
    let bar = ProgressBar::new(2 * ids.len() as u64 + 1);
    bar.set_style(
        ProgressStyle::with_template("{bar:40} {pos}/{len} {msg}")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    bar.set_message("simulating");
    let built: Vec<_> = {
        use rayon::prelude::*;
        ids.par_iter()
            .map(|id| {
                let r = figures::build(id, &assets);
                bar.inc(1);
                r
            })
            .collect()
    };
    let built = ids
        .iter()
        .zip(built)
        .map(|(id, f)| f.with_context(|| format!("building {id}")))
        .collect::<anyhow::Result<Vec<Figure>>>()?;
    let style = PublicationStyle {
        theme: match a.theme {
            ThemeArg::Light => Theme::Light,
            ThemeArg::Dark => Theme::Dark,
        },
        dpi: a.dpi,
    };
    for (id, f) in ids.iter().zip(&built) {
        bar.set_message(id.to_string());
        if a.format.contains(&Format::Svg) {
            let path = a.out.join(format!("{id}.svg"));
            let text = publication::svg(f, &style)?;
            std::fs::write(&path, text).with_context(|| format!("writing {}", path.display()))?;
        }
        if a.format.contains(&Format::Png) {
            publication::write_png(f, &style, &a.out.join(format!("{id}.png")))?;
        }
        std::fs::write(a.out.join(format!("{id}.csv")), f.to_csv())?;
        bar.inc(1);
    }
    // The tables and the fidelity page come with the whole set (not with --only).
    if a.only.is_empty() {
        bar.set_message("tables");
        for (name, text) in dtras::experiments::thesis_tables::thesis_table_files()? {
            let path = a.out.join(name);
            std::fs::write(&path, text).with_context(|| format!("writing {}", path.display()))?;
        }
        bar.inc(1);
        bar.set_message("fidelity page");
        let page = figures::fidelity::page(&assets, &built).context("the fidelity page")?;
        let mut targets = vec![a.out.join("fidelity.md")];
        targets.extend(a.fidelity.clone());
        for path in targets {
            std::fs::write(&path, &page).with_context(|| format!("writing {}", path.display()))?;
        }
    }
    bar.finish_with_message(format!(
        "wrote {} figures (and with every figure Tables 5.1/5.2 and the fidelity page) to {}",
        ids.len(),
        a.out.display()
    ));
    Ok(())
}
