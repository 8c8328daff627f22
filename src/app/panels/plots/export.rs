//! Export of what the plots show: the visible time range of the visible lines as a wide CSV
//! (one time column, one column per line, named with its unit) or as a figure (PNG or SVG,
//! drawn by the publication renderer, one panel per plot).
//!
//! Must not: read the loop, or choose what is visible (the panel passes it).

use crate::app::history::decimate_min_max;
use crate::figures::{Figure, Panel, Series, Style};
use std::fmt::Write as _;

/// Points per line in an exported figure (min/max decimated, so no peak is lost).
const FIGURE_COLUMNS: usize = 1200;

/// One visible line of one plot, with its samples (on the time base passed beside it).
pub struct ViewLine<'a> {
    /// The plot's title ("pitch θ [°]").
    pub plot_title: &'a str,
    /// The line's legend name.
    pub name: &'a str,
    /// Its unit ("°").
    pub unit: &'a str,
    /// Dashed in the plot (a reference).
    pub dashed: bool,
    /// Its values, one per time sample.
    pub values: &'a [f32],
}

fn csv_field(s: &str) -> String {
    if s.contains([',', '"', '\n']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

/// The samples with `t0 ≤ t ≤ t1` as CSV: `t [s]`, then `<name> [<unit>]` per line. Returns
/// the text and the number of rows.
pub fn view_csv(t: &[f64], lines: &[ViewLine<'_>], t0: f64, t1: f64) -> (String, usize) {
    let mut out = String::from("t [s]");
    for l in lines {
        out.push(',');
        out.push_str(&csv_field(&format!("{} [{}]", l.name, l.unit)));
    }
    out.push('\n');
    let a = t.partition_point(|x| *x < t0);
    let b = t.partition_point(|x| *x <= t1);
    for (i, ti) in t.iter().enumerate().take(b).skip(a) {
        let _ = write!(out, "{ti}");
        for l in lines {
            out.push(',');
            if let Some(v) = l.values.get(i).filter(|v| v.is_finite()) {
                let _ = write!(out, "{v}");
            }
        }
        out.push('\n');
    }
    (out, b.saturating_sub(a))
}

/// The visible range as a figure: one panel per plot (in the order given), its lines
/// min/max-decimated to [`FIGURE_COLUMNS`] points.
pub fn view_figure(t: &[f64], lines: &[ViewLine<'_>], t0: f64, t1: f64) -> Figure {
    let a = t.partition_point(|x| *x < t0);
    let b = t.partition_point(|x| *x <= t1).max(a);
    let mut panels: Vec<Panel> = Vec::new();
    for l in lines {
        let mut points = Vec::new();
        let values = l.values.get(a..b.min(l.values.len())).unwrap_or(&[]);
        decimate_min_max(
            &t[a..a + values.len()],
            values,
            FIGURE_COLUMNS,
            0.0,
            &mut points,
        );
        let series = Series {
            name: l.name.to_string(),
            points,
            style: if l.dashed { Style::Dashed } else { Style::Line },
        };
        match panels.iter_mut().find(|p| p.title == l.plot_title) {
            Some(p) => p.series.push(series),
            None => panels.push(Panel {
                title: l.plot_title.to_string(),
                x_label: "t [s]".into(),
                y_label: l.plot_title.to_string(),
                series: vec![series],
                x_log10: false,
            }),
        }
    }
    Figure {
        id: "dtras_view".into(),
        title: format!("DTRAS Studio plots, t = {t0:.2} to {t1:.2} s"),
        panels,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn lines<'a>(a: &'a [f32], b: &'a [f32]) -> Vec<ViewLine<'a>> {
        vec![
            ViewLine {
                plot_title: "pitch θ [°]",
                name: "θ true",
                unit: "°",
                dashed: false,
                values: a,
            },
            ViewLine {
                plot_title: "duties [%]",
                name: "up, left",
                unit: "%",
                dashed: true,
                values: b,
            },
        ]
    }

    #[test]
    fn the_csv_holds_the_visible_range_of_every_visible_line_with_units() {
        let t = [0.0, 0.5, 1.0, 1.5, 2.0];
        let a = [1.0, 2.0, 3.0, 4.0, 5.0];
        let b = [10.0, f32::NAN, 30.0, 40.0, 50.0];
        let (csv, rows) = view_csv(&t, &lines(&a, &b), 0.5, 1.5);
        assert_eq!(rows, 3);
        assert_eq!(
            csv,
            "t [s],θ true [°],\"up, left [%]\"\n0.5,2,\n1,3,30\n1.5,4,40\n"
        );
    }

    #[test]
    fn the_figure_has_a_panel_per_plot_and_keeps_styles_and_peaks() {
        let t: Vec<f64> = (0..10_000).map(|i| f64::from(i) * 1e-3).collect();
        let mut a: Vec<f32> = vec![0.0; t.len()];
        a[5000] = 100.0;
        let b: Vec<f32> = vec![1.0; t.len()];
        let fig = view_figure(&t, &lines(&a, &b), 1.0, 9.0);
        assert_eq!(fig.panels.len(), 2);
        assert_eq!(fig.panels[1].series[0].style, Style::Dashed);
        let pts = &fig.panels[0].series[0].points;
        assert!(pts.len() <= 2 * FIGURE_COLUMNS + 2, "{} points", pts.len());
        assert!(
            pts.iter().any(|p| p[1] == 100.0),
            "the peak survives decimation"
        );
        assert!(pts.iter().all(|p| (1.0..=9.0).contains(&p[0])));
    }
}
