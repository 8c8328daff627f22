//! Histograms of a batch's metrics (the Monte-Carlo figures, issue 14 item 6): one panel per
//! metric column with at least two finite values, the counts as a step outline beside the
//! median.
//!
//! Must not: draw, or run anything.

use super::{Figure, Panel, Series, Style};

/// The metrics' histograms: `columns` are (name, values); `bins` bins per panel.
pub fn histograms(id: &str, title: &str, columns: &[(String, Vec<f64>)], bins: usize) -> Figure {
    let bins = bins.max(1);
    let panels = columns
        .iter()
        .filter_map(|(name, vals)| {
            let mut v: Vec<f64> = vals.iter().copied().filter(|x| x.is_finite()).collect();
            if v.len() < 2 {
                return None;
            }
            v.sort_by(f64::total_cmp);
            let (lo, hi) = (v[0], v[v.len() - 1]);
            let width = if hi > lo {
                (hi - lo) / bins as f64
            } else {
                1.0
            };
            let mut counts = vec![0usize; bins];
            for x in &v {
                let b = (((x - lo) / width) as usize).min(bins - 1);
                counts[b] += 1;
            }
            // Step outline: up and across each bin.
            let mut pts = vec![[lo, 0.0]];
            for (b, c) in counts.iter().enumerate() {
                let x0 = lo + width * b as f64;
                pts.push([x0, *c as f64]);
                pts.push([x0 + width, *c as f64]);
            }
            pts.push([lo + width * bins as f64, 0.0]);
            let median = v[v.len() / 2];
            let top = counts.iter().copied().max().unwrap_or(0) as f64;
            Some(Panel {
                title: name.clone(),
                x_label: name.clone(),
                y_label: "runs [count]".into(),
                x_log10: false,
                series: vec![
                    Series {
                        name: format!("{} runs", v.len()),
                        points: pts,
                        style: Style::Line,
                    },
                    Series {
                        name: format!("median {median:.4}"),
                        points: vec![[median, 0.0], [median, top]],
                        style: Style::Dashed,
                    },
                ],
            })
        })
        .collect();
    Figure {
        id: id.into(),
        title: title.into(),
        panels,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn counts_sum_to_the_finite_values_and_empty_columns_have_no_panel() {
        let cols = vec![
            ("a".to_string(), vec![1.0, 2.0, 2.5, 3.0, f64::NAN]),
            ("b".to_string(), vec![f64::NAN]),
        ];
        let f = histograms("h", "H", &cols, 4);
        assert_eq!(f.panels.len(), 1);
        let outline = &f.panels[0].series[0].points;
        // Every bin's top appears twice in the outline.
        let total: f64 = outline[1..outline.len() - 1]
            .iter()
            .step_by(2)
            .map(|p| p[1])
            .sum();
        assert_eq!(total, 4.0);
        assert_eq!(f.panels[0].series[1].name, "median 2.5000");
    }
}
