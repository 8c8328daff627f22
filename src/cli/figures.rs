//! `dtras figures --out DIR`: regenerate the thesis figures of SPEC §9 as PNGs (drawn with the
//! app's own plot widgets, off-screen) plus each figure's data as CSV.

use anyhow::Context;
use clap::Args;
use dtras::figures::{self, Assets, Figure, Style};
use dtras::render::offscreen::OffscreenRenderer;
use egui_plot::{Legend, Line, LineStyle, Plot, PlotPoints, Points};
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
    /// Width of each PNG [px].
    #[arg(long, default_value_t = 1200)]
    pub width: u32,
    /// Also write the fidelity page (thesis beside ours, written into the output folder as
    /// fidelity.md whenever every figure is built) to this file, e.g. docs/fidelity.md.
    #[arg(long)]
    pub fidelity: Option<PathBuf>,
}

const PANEL_H: u32 = 420;

/// Draw one figure: title, then its panels stacked.
pub fn figure_ui(ui: &mut egui::Ui, f: &Figure, panel_h: f32) {
    ui.vertical_centered(|ui| ui.heading(&f.title));
    for (i, p) in f.panels.iter().enumerate() {
        ui.label(egui::RichText::new(&p.title).strong());
        Plot::new(format!("{}_{i}", f.id))
            .height(panel_h)
            .legend(Legend::default())
            .x_axis_label(p.x_label.clone())
            .y_axis_label(p.y_label.clone())
            .allow_drag(false)
            .allow_zoom(false)
            .allow_scroll(false)
            .show(ui, |plot| {
                for s in &p.series {
                    let pts = PlotPoints::from(s.points.clone());
                    match s.style {
                        Style::Line => plot.line(Line::new(s.name.clone(), pts).width(1.5)),
                        Style::Dashed => plot.line(
                            Line::new(s.name.clone(), pts)
                                .width(1.5)
                                .style(LineStyle::dashed_dense()),
                        ),
                        Style::Points => plot.points(Points::new(s.name.clone(), pts).radius(3.0)),
                    }
                }
            });
    }
}

/// Run the command.
pub fn run(a: FiguresArgs) -> anyhow::Result<()> {
    // Before the rayon pool below starts its threads.
    dtras::render::offscreen::prepare_headless_environment();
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
    let mut renderer = OffscreenRenderer::new().context("creating the off-screen renderer")?;
    for (id, f) in ids.iter().zip(&built) {
        bar.set_message(id.to_string());
        let h = 60 + f.panels.len() as u32 * (PANEL_H + 30);
        let img = renderer
            .render(a.width, h, 1.0, 3, |ui| figure_ui(ui, f, PANEL_H as f32))
            .with_context(|| format!("rendering {id}"))?;
        let png = a.out.join(format!("{id}.png"));
        img.save(&png)
            .with_context(|| format!("writing {}", png.display()))?;
        std::fs::write(a.out.join(format!("{id}.csv")), f.to_csv())?;
        bar.inc(1);
    }
    bar.set_message("tables");
    for (name, text) in dtras::experiments::thesis_tables::thesis_table_files()? {
        let path = a.out.join(name);
        std::fs::write(&path, text).with_context(|| format!("writing {}", path.display()))?;
    }
    bar.inc(1);
    if a.only.is_empty() {
        bar.set_message("fidelity page");
        let page = figures::fidelity::page(&assets, &built).context("the fidelity page")?;
        let mut targets = vec![a.out.join("fidelity.md")];
        targets.extend(a.fidelity.clone());
        for path in targets {
            std::fs::write(&path, &page).with_context(|| format!("writing {}", path.display()))?;
        }
    }
    bar.finish_with_message(format!(
        "wrote {} figures and Tables 5.1/5.2 to {}",
        ids.len(),
        a.out.display()
    ));
    Ok(())
}
