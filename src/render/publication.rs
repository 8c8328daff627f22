//! Publication figures (issue 16, item 1): a [`Figure`]'s panels drawn with plotters as
//! vector SVG and as a PNG at a given resolution (300 dpi by default), light (the default) or
//! dark, in one font (the app's bundled Ubuntu Light, so the output does not depend on the
//! fonts a machine has), axis labels with units, panels stacked one above the other as the
//! thesis's multi-part figures are. The app keeps egui_plot for its live plots.
//!
//! Layout in physical units: 6.5 in wide (a page's text width), 2.4 in per panel, 9 pt labels,
//! 10 pt captions, 1 pt lines; pixels = inches × dpi. References (the figures' dashed series)
//! are drawn solid in the text colour, so every series is one path in the SVG; the others take
//! the Okabe–Ito colour-blind-safe palette in series order, the same colour for the same
//! series name's position in every panel.
//!
//! Must not: compute figure data (`crate::figures` does), or read system fonts.

use crate::figures::{Figure, Panel, Style};
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::{register_font, FontStyle};
use std::path::Path;
use std::sync::Once;

/// Light or dark.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Theme {
    /// White background (print).
    #[default]
    Light,
    /// The app's dark background (slides).
    Dark,
}

/// Size and look of a publication figure.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PublicationStyle {
    /// Light or dark.
    pub theme: Theme,
    /// Resolution of the PNG [dots per inch]; the SVG uses the same pixel grid.
    pub dpi: f64,
}

impl Default for PublicationStyle {
    fn default() -> Self {
        Self {
            theme: Theme::Light,
            dpi: 300.0,
        }
    }
}

/// Why a figure could not be drawn or written.
#[derive(Debug, thiserror::Error)]
pub enum PublicationError {
    /// The plotting backend failed (its message).
    #[error("drawing {figure}: {reason}")]
    Draw {
        /// The figure id.
        figure: String,
        /// The backend's message.
        reason: String,
    },
    /// The figure has no panel.
    #[error("figure {0} has no panel to draw")]
    Empty(String),
}

/// Figure width [in].
const WIDTH_IN: f64 = 6.5;
/// Height of one panel [in].
const PANEL_IN: f64 = 2.4;
/// Height of the title band [in].
const TITLE_IN: f64 = 0.35;
/// The font family the figures use (registered from the bundled font).
const FAMILY: &str = "sans-serif";
/// Okabe–Ito palette (without black, which the references take).
const PALETTE: [(u8, u8, u8); 7] = [
    (0x00, 0x72, 0xB2),
    (0xE6, 0x9F, 0x00),
    (0x00, 0x9E, 0x73),
    (0xD5, 0x5E, 0x00),
    (0xCC, 0x79, 0xA7),
    (0x56, 0xB4, 0xE9),
    (0xF0, 0xE4, 0x42),
];

static FONT: Once = Once::new();

/// Register the bundled font with plotters (once per process).
fn register() {
    FONT.call_once(|| {
        // The bundled font is valid (egui loads the same bytes); a failure would only lose
        // text, never data, so it is not an error here.
        let _ = register_font(
            FAMILY,
            FontStyle::Normal,
            epaint_default_fonts::UBUNTU_LIGHT,
        );
    });
}

/// Panels per row: one (stacked, as the thesis's figures) up to [`MAX_STACKED`] panels, three
/// beyond (a batch's histograms).
fn columns(fig: &Figure) -> usize {
    if fig.panels.len() > MAX_STACKED {
        3
    } else {
        1
    }
}

/// Most panels drawn one above the other.
const MAX_STACKED: usize = 8;

/// The figure's size in pixels at `dpi`.
pub fn size_px(fig: &Figure, dpi: f64) -> (u32, u32) {
    let rows = fig.panels.len().div_ceil(columns(fig));
    let h = TITLE_IN + PANEL_IN * rows as f64;
    ((WIDTH_IN * dpi).round() as u32, (h * dpi).round() as u32)
}

struct Colors {
    bg: RGBColor,
    fg: RGBColor,
    grid: RGBColor,
}

fn colors(t: Theme) -> Colors {
    match t {
        Theme::Light => Colors {
            bg: RGBColor(255, 255, 255),
            fg: RGBColor(0x20, 0x20, 0x20),
            grid: RGBColor(0xDD, 0xDD, 0xDD),
        },
        Theme::Dark => Colors {
            bg: RGBColor(0x1B, 0x1B, 0x1B),
            fg: RGBColor(0xE0, 0xE0, 0xE0),
            grid: RGBColor(0x3A, 0x3A, 0x3A),
        },
    }
}

/// x and y ranges of a panel's data, y padded by 5 % (a flat series gets ±1).
fn ranges(p: &Panel) -> (std::ops::Range<f64>, std::ops::Range<f64>) {
    let (mut x0, mut x1, mut y0, mut y1) = (
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
    );
    for q in p.series.iter().flat_map(|s| &s.points) {
        if q[0].is_finite() && q[1].is_finite() {
            x0 = x0.min(q[0]);
            x1 = x1.max(q[0]);
            y0 = y0.min(q[1]);
            y1 = y1.max(q[1]);
        }
    }
    // Also true when there is no finite point (the bounds stayed infinite).
    if x0.partial_cmp(&x1) != Some(std::cmp::Ordering::Less) {
        (x0, x1) = (x0.min(0.0) - 1.0, x1.max(0.0) + 1.0);
    }
    if y0.partial_cmp(&y1) != Some(std::cmp::Ordering::Less) {
        (y0, y1) = (y0.min(0.0) - 1.0, y1.max(0.0) + 1.0);
    }
    let pad = 0.05 * (y1 - y0);
    (x0..x1, (y0 - pad)..(y1 + pad))
}

/// Decimals that tell ticks over a range of `span` apart (three significant digits of the
/// span, at most six decimals).
fn tick_decimals(span: f64) -> usize {
    if span > 0.0 && span.is_finite() {
        (2.0 - span.log10().floor()).clamp(0.0, 6.0) as usize
    } else {
        3
    }
}

/// A tick label with `decimals`, without trailing zeros.
fn tick(v: f64, decimals: usize) -> String {
    let s = format!("{v:.decimals$}");
    // Only a fraction's trailing zeros go ("10" stays "10", "2.50" becomes "2.5").
    let s = if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.')
    } else {
        s.as_str()
    };
    if s == "-0" {
        "0".into()
    } else {
        s.to_string()
    }
}

/// The corner whose legend box (a `w` × `h` fraction of the ranges) covers the fewest data
/// points: the legend goes where it hides the least.
fn legend_corner(
    p: &Panel,
    xr: &std::ops::Range<f64>,
    yr: &std::ops::Range<f64>,
    w: f64,
    h: f64,
) -> SeriesLabelPosition {
    let (dx, dy) = (xr.end - xr.start, yr.end - yr.start);
    let corners = [
        (SeriesLabelPosition::UpperRight, 1.0 - w, 1.0 - h),
        (SeriesLabelPosition::UpperLeft, 0.0, 1.0 - h),
        (SeriesLabelPosition::LowerRight, 1.0 - w, 0.0),
        (SeriesLabelPosition::LowerLeft, 0.0, 0.0),
    ];
    let mut best = (usize::MAX, SeriesLabelPosition::UpperRight);
    for (pos, fx, fy) in corners {
        let (x0, y0) = (xr.start + fx * dx, yr.start + fy * dy);
        let (x1, y1) = (x0 + w * dx, y0 + h * dy);
        let n = p
            .series
            .iter()
            .flat_map(|s| &s.points)
            .filter(|q| q[0] >= x0 && q[0] <= x1 && q[1] >= y0 && q[1] <= y1)
            .count();
        if n < best.0 {
            best = (n, pos);
        }
    }
    best.1
}

/// Draw `fig` on `root`.
fn draw<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    fig: &Figure,
    style: &PublicationStyle,
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    let c = colors(style.theme);
    let px = |pt: f64| (pt * style.dpi / 72.0).round();
    root.fill(&c.bg)?;
    let title_h = (TITLE_IN * style.dpi).round() as u32;
    let (title, body) = root.split_vertically(title_h);
    let font = |pt: f64| (FAMILY, px(pt)).into_font().color(&c.fg);
    title.draw_text(
        &fig.title,
        &font(11.0).pos(plotters::style::text_anchor::Pos::new(
            plotters::style::text_anchor::HPos::Center,
            plotters::style::text_anchor::VPos::Center,
        )),
        ((WIDTH_IN * style.dpi / 2.0) as i32, (title_h / 2) as i32),
    )?;
    let line_w = px(1.0).max(1.0) as u32;
    let cols = columns(fig);
    for (area, p) in body
        .split_evenly((fig.panels.len().div_ceil(cols), cols))
        .iter()
        .zip(&fig.panels)
    {
        let (xr, yr) = ranges(p);
        let (xd, yd) = (
            tick_decimals(xr.end - xr.start),
            tick_decimals(yr.end - yr.start),
        );
        // The legend's size as fractions of the plot: 9 pt rows, the longest name at 8 pt.
        let longest = p
            .series
            .iter()
            .map(|s| s.name.chars().count())
            .max()
            .unwrap_or(0);
        let plot_w_pt = WIDTH_IN * 72.0 / cols as f64 - 60.0;
        let plot_h_pt = PANEL_IN * 72.0 - 62.0;
        let legend = legend_corner(
            p,
            &xr,
            &yr,
            ((longest as f64 * 4.6 + 30.0) / plot_w_pt).min(0.9),
            ((p.series.len() as f64 * 10.5 + 8.0) / plot_h_pt).min(0.95),
        );
        let mut chart = ChartBuilder::on(area)
            .caption(&p.title, font(10.0))
            .margin(px(6.0) as u32)
            .margin_right(px(14.0) as u32)
            .x_label_area_size(px(26.0) as u32)
            .y_label_area_size(px(40.0) as u32)
            .build_cartesian_2d(xr, yr)?;
        chart
            .configure_mesh()
            .x_desc(&p.x_label)
            .y_desc(&p.y_label)
            .axis_desc_style(font(9.0))
            .label_style(font(8.0))
            .axis_style(c.fg.stroke_width(line_w))
            .bold_line_style(c.grid.stroke_width((line_w / 2).max(1)))
            .light_line_style(c.bg)
            .x_labels(if cols > 1 { 4 } else { 8 })
            .y_labels(6)
            .x_label_formatter(&|v| {
                if p.x_log10 {
                    crate::figures::bode::log10_tick(*v)
                } else {
                    tick(*v, xd)
                }
            })
            .y_label_formatter(&|v| tick(*v, yd))
            .draw()?;
        let mut k = 0;
        for s in &p.series {
            let color = if s.style == Style::Dashed {
                c.fg
            } else {
                let (r, g, b) = PALETTE[k % PALETTE.len()];
                k += 1;
                RGBColor(r, g, b)
            };
            let pts = s
                .points
                .iter()
                .filter(|q| q[0].is_finite() && q[1].is_finite())
                .map(|q| (q[0], q[1]));
            let legend_w = px(14.0) as i32;
            match s.style {
                Style::Line | Style::Dashed => {
                    let w = if s.style == Style::Dashed {
                        (line_w * 2 / 3).max(1)
                    } else {
                        line_w
                    };
                    chart
                        .draw_series(LineSeries::new(pts, color.stroke_width(w)))?
                        .label(&s.name)
                        .legend(move |(x, y)| {
                            PathElement::new(vec![(x, y), (x + legend_w, y)], color.stroke_width(w))
                        });
                }
                Style::Points => {
                    let r = px(2.0) as u32;
                    chart
                        .draw_series(pts.map(|q| Circle::new(q, r, color.filled())))?
                        .label(&s.name)
                        .legend(move |(x, y)| {
                            Circle::new((x + legend_w / 2, y), r, color.filled())
                        });
                }
            }
        }
        chart
            .configure_series_labels()
            .position(legend)
            .legend_area_size(px(20.0) as u32)
            .background_style(c.bg.mix(0.85))
            .border_style(c.grid)
            .label_font(font(8.0))
            .margin(px(4.0) as u32)
            .draw()?;
    }
    root.present()
}

fn draw_err(fig: &Figure, e: impl std::fmt::Display) -> PublicationError {
    PublicationError::Draw {
        figure: fig.id.clone(),
        reason: e.to_string(),
    }
}

/// The figure as an SVG document.
pub fn svg(fig: &Figure, style: &PublicationStyle) -> Result<String, PublicationError> {
    if fig.panels.is_empty() {
        return Err(PublicationError::Empty(fig.id.clone()));
    }
    register();
    let mut out = String::new();
    {
        let root = SVGBackend::with_string(&mut out, size_px(fig, style.dpi)).into_drawing_area();
        draw(&root, fig, style).map_err(|e| draw_err(fig, e))?;
    }
    Ok(out)
}

/// The figure as RGB pixels (width, height, row-major RGB8).
pub fn rgb(
    fig: &Figure,
    style: &PublicationStyle,
) -> Result<(u32, u32, Vec<u8>), PublicationError> {
    if fig.panels.is_empty() {
        return Err(PublicationError::Empty(fig.id.clone()));
    }
    register();
    let (w, h) = size_px(fig, style.dpi);
    let mut buf = vec![0u8; w as usize * h as usize * 3];
    {
        let root = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
        draw(&root, fig, style).map_err(|e| draw_err(fig, e))?;
    }
    Ok((w, h, buf))
}

/// Write the figure as a PNG (with its resolution recorded as pixels per metre).
pub fn write_png(
    fig: &Figure,
    style: &PublicationStyle,
    path: &Path,
) -> Result<(), PublicationError> {
    let (w, h, buf) = rgb(fig, style)?;
    let img = image::RgbImage::from_raw(w, h, buf).ok_or_else(|| PublicationError::Draw {
        figure: fig.id.clone(),
        reason: "pixel buffer of the wrong size".into(),
    })?;
    img.save(path).map_err(|e| PublicationError::Draw {
        figure: fig.id.clone(),
        reason: format!("writing {}: {e}", path.display()),
    })
}
