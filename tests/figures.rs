//! Publication figures (issue 16, item 1): `dtras figures` draws every figure of SPEC §9 and
//! §11 with plotters as SVG and PNG, light by default. The SVGs parse and hold one path per
//! line series (and one marker per measured point) with the panels' labels; the light PNGs
//! match their baselines in `screenshots/figures/` (`UPDATE_SNAPSHOTS=1` rewrites them; look at
//! them before committing).

use dtras::figures::{self, Assets, Figure, Style};
use dtras::render::publication::{self, PublicationStyle, Theme};
use std::path::{Path, PathBuf};
use std::process::Command;

/// Baselines are drawn at 100 dpi (650 px wide) to keep the repository small; the command's
/// default is 300 dpi.
const BASELINE_DPI: f64 = 100.0;
/// Largest share of pixels allowed to differ from a baseline by more than `CHANNEL_TOL`.
const PIXEL_SHARE_TOL: f64 = 0.002;
const CHANNEL_TOL: u8 = 24;

fn all_figures() -> Vec<Figure> {
    figures::build_all(&Assets::shipped(), |_| {})
        .into_iter()
        .collect::<Result<_, _>>()
        .expect("every figure builds")
}

fn baseline_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("screenshots/figures")
}

#[test]
fn every_figure_is_an_svg_with_one_path_per_line_series_and_its_labels() {
    let style = PublicationStyle::default();
    for f in all_figures() {
        let text = publication::svg(&f, &style).expect("svg");
        let doc = roxmltree::Document::parse(&text)
            .unwrap_or_else(|e| panic!("{}: the SVG does not parse: {e}", f.id));
        let polylines = doc
            .descendants()
            .filter(|n| n.has_tag_name("polyline"))
            .filter(|n| {
                n.attribute("points")
                    .map_or(0, |p| p.split_whitespace().count())
                    >= 3
            })
            .count();
        let lines = f
            .panels
            .iter()
            .flat_map(|p| &p.series)
            .filter(|s| s.style != Style::Points && s.points.len() >= 3)
            .count();
        assert_eq!(polylines, lines, "{}: one path per line series", f.id);
        let circles = doc
            .descendants()
            .filter(|n| n.has_tag_name("circle"))
            .count();
        let points: usize = f
            .panels
            .iter()
            .flat_map(|p| &p.series)
            .filter(|s| s.style == Style::Points)
            .map(|s| s.points.len() + 1)
            .sum();
        assert_eq!(
            circles, points,
            "{}: a marker per point and per legend entry",
            f.id
        );
        let texts: Vec<&str> = doc
            .descendants()
            .filter(|n| n.has_tag_name("text"))
            .filter_map(|n| n.text())
            .collect();
        for p in &f.panels {
            for label in [&p.title, &p.x_label, &p.y_label] {
                assert!(
                    texts.iter().any(|t| t.trim() == label.as_str()),
                    "{}: `{label}` is not written",
                    f.id
                );
            }
        }
    }
}

#[test]
fn light_figure_pngs_match_their_baselines_and_dark_is_dark() {
    let update = std::env::var_os("UPDATE_SNAPSHOTS").is_some();
    let style = PublicationStyle {
        theme: Theme::Light,
        dpi: BASELINE_DPI,
    };
    let mut failures = Vec::new();
    if update {
        std::fs::create_dir_all(baseline_dir()).expect("baseline folder");
    }
    for f in all_figures() {
        let path = baseline_dir().join(format!("{}.png", f.id));
        if update {
            publication::write_png(&f, &style, &path).expect("writes");
            continue;
        }
        let (w, h, got) = publication::rgb(&f, &style).expect("draws");
        let Ok(want) = image::open(&path) else {
            failures.push(format!("{}: no baseline {}", f.id, path.display()));
            continue;
        };
        let want = want.to_rgb8();
        if want.dimensions() != (w, h) {
            failures.push(format!(
                "{}: size {:?} vs {:?}",
                f.id,
                (w, h),
                want.dimensions()
            ));
            continue;
        }
        let differ = got
            .chunks(3)
            .zip(want.as_raw().chunks(3))
            .filter(|(a, b)| a.iter().zip(*b).any(|(x, y)| x.abs_diff(*y) > CHANNEL_TOL))
            .count();
        let share = differ as f64 / (f64::from(w) * f64::from(h));
        if share > PIXEL_SHARE_TOL {
            failures.push(format!(
                "{}: {:.2} % of the pixels differ",
                f.id,
                100.0 * share
            ));
        }
    }
    assert!(
        failures.is_empty(),
        "{}\n(UPDATE_SNAPSHOTS=1 cargo test --test figures rewrites the baselines)",
        failures.join("\n")
    );
    // The dark theme draws on a dark background, light on white.
    let f = figures::build("fig_4_08_10_membership", &Assets::shipped()).expect("figure");
    for (theme, dark) in [(Theme::Dark, true), (Theme::Light, false)] {
        let (_, _, px) =
            publication::rgb(&f, &PublicationStyle { theme, dpi: 50.0 }).expect("draws");
        assert_eq!(px[0] < 64, dark, "{theme:?}: corner pixel {:?}", &px[..3]);
    }
}

#[test]
fn the_figures_command_writes_the_formats_asked_for_and_refuses_a_bad_dpi() {
    let dir = tempfile::tempdir().expect("tmp");
    let out = dir.path().to_str().expect("utf-8");
    let run = |args: &[&str]| {
        Command::new(env!("CARGO_BIN_EXE_dtras"))
            .args(args)
            .output()
            .expect("runs")
    };
    let o = run(&[
        "figures",
        "--out",
        out,
        "--only",
        "fig_3_14_pitch_vs_pwm",
        "--format",
        "svg",
        "--theme",
        "dark",
        "--dpi",
        "100",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let svg = dir.path().join("fig_3_14_pitch_vs_pwm.svg");
    assert!(svg.exists() && dir.path().join("fig_3_14_pitch_vs_pwm.csv").exists());
    assert!(
        !dir.path().join("fig_3_14_pitch_vs_pwm.png").exists(),
        "png not asked for"
    );
    assert!(
        !dir.path().join("fidelity.md").exists(),
        "the fidelity page comes only with every figure"
    );
    let o = run(&["figures", "--out", out, "--dpi", "0"]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success());
    assert_eq!(err.trim().lines().count(), 1, "{err}");
    assert!(err.contains("--dpi"), "{err}");
}

/// Every title, axis label and legend name is drawn in the bundled font: a character it has no
/// glyph for would print as a box.
#[test]
fn every_figure_text_uses_only_glyphs_the_font_has() {
    use ab_glyph::Font;
    let font = ab_glyph::FontRef::try_from_slice(epaint_default_fonts::UBUNTU_LIGHT).expect("font");
    let mut missing = Vec::new();
    for f in all_figures() {
        let mut texts = vec![f.title.clone()];
        for p in &f.panels {
            texts.extend([p.title.clone(), p.x_label.clone(), p.y_label.clone()]);
            texts.extend(p.series.iter().map(|s| s.name.clone()));
        }
        for t in texts {
            for c in t.chars().filter(|c| !c.is_whitespace()) {
                if font.glyph_id(c).0 == 0 {
                    missing.push(format!("{}: `{c}` (U+{:04X}) in `{t}`", f.id, c as u32));
                }
            }
        }
    }
    assert!(missing.is_empty(), "{}", missing.join("\n"));
}
