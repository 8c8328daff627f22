//! Snapshot tests of the wgpu renderer (`src/render`) and of the app: the rig at two attitudes
//! and at the app's panel size, the pitch fuzzy surface (3D and heat map), the whole app window
//! at t = 3 s of the default scenario and each of its panels, drawn by egui_kittest's wgpu
//! renderer (the 3D views through our egui_wgpu paint callback) on the machine's software
//! renderer. Baselines: `screenshots/render/*.png`, `screenshots/app/*.png`; rewrite with
//! `UPDATE_SNAPSHOTS=1 cargo test --test render` (see docs/rendering.md). Also the HUD layout
//! and `dtras screenshot`.

mod common;

use dtras::app::loop_handle::Clock;
use dtras::app::{AppOptions, DtrasApp};
use dtras::render::hud::{self, HudSizes};
use dtras::render::offscreen::create_render_state;
use dtras::render::{
    rig_view_ui, surface_view_ui, FuzzySurface, OffscreenRenderer, OperatingPoint, RigPose,
    RigViewState, SurfaceMode, SurfaceViewState,
};
use egui_kittest::kittest::Queryable;
use egui_kittest::wgpu::WgpuTestRenderer;
use egui_kittest::{
    try_image_snapshot, try_image_snapshot_options, Harness, SnapshotError, SnapshotOptions,
    SnapshotResults,
};
use std::path::Path;

const SIZE: (f32, f32) = (800.0, 500.0);

/// A harness on our own headless render state (with the renderer's resources registered),
/// fixed size, scale 1, dark theme.
fn harness<'a>(app: impl FnMut(&mut egui::Ui) + 'a) -> Harness<'a> {
    harness_sized(SIZE, app)
}

fn harness_sized<'a>(size: (f32, f32), app: impl FnMut(&mut egui::Ui) + 'a) -> Harness<'a> {
    let mut h = Harness::builder()
        .with_size(egui::vec2(size.0, size.1))
        .with_pixels_per_point(1.0)
        .with_theme(egui::Theme::Dark)
        .renderer(WgpuTestRenderer::from_render_state(render_state()))
        .build_ui(app);
    h.run_steps(2);
    h
}

fn render_state() -> eframe::egui_wgpu::RenderState {
    create_render_state().expect(
        "a wgpu adapter: install mesa-vulkan-drivers (lavapipe) or libegl1 libegl-mesa0 \
         libgl1-mesa-dri (llvmpipe GL)",
    )
}

/// The pose of the second rig snapshot: θ = 30°, ψ = 45°, the down motor fast (blurred disc),
/// the left motor slow (visible blades), thrust arrows, a reference ghost and a trail.
fn pitched_pose(theta_deg: f64) -> (RigPose, RigViewState) {
    let mut state = RigViewState::default();
    for k in 0..=40 {
        let f = f64::from(k) / 40.0;
        let mut p = RigPose::at_attitude_deg(theta_deg * f, 45.0 * f * f);
        p.t_s = f;
        state.record(&p);
    }
    let mut pose = RigPose::at_attitude_deg(theta_deg, 45.0);
    pose.t_s = 1.0 + 1.0 / 40.0;
    pose.reference_rad = Some((40f64.to_radians(), 60f64.to_radians()));
    pose.motor_rpm.down = 9000.0;
    pose.motor_rpm.left = 150.0;
    pose.thrust_n.down = 1.2;
    pose.thrust_n.left = 0.4;
    (pose, state)
}

fn pitch_surface() -> FuzzySurface {
    FuzzySurface::thesis_pitch(61)
}

#[test]
fn rig_at_two_attitudes_matches_snapshots() {
    let mut results = SnapshotResults::new();

    let pose = RigPose::at_attitude_deg(0.0, 0.0);
    let mut state = RigViewState::default();
    let mut h = harness(move |ui| {
        rig_view_ui(ui, &pose, &mut state);
    });
    results.add(h.try_snapshot("render/rig_level"));

    let (pose, mut state) = pitched_pose(30.0);
    let mut h = harness(move |ui| {
        rig_view_ui(ui, &pose, &mut state);
    });
    results.add(h.try_snapshot("render/rig_pitch_30deg"));
    results.unwrap();
}

#[test]
fn pitch_fuzzy_surface_matches_snapshots() {
    let mut results = SnapshotResults::new();
    let surface = pitch_surface();
    let op = OperatingPoint {
        e_deg: 25.0,
        edot_deg_s: -10.0,
    };
    for (mode, name) in [
        (SurfaceMode::Surface3d, "render/fuzzy_pitch_surface"),
        (SurfaceMode::HeatMap, "render/fuzzy_pitch_heatmap"),
    ] {
        let mut state = SurfaceViewState {
            mode,
            ..SurfaceViewState::default()
        };
        let s = surface.clone();
        let mut h = harness(move |ui| {
            surface_view_ui(ui, &s, Some(op), &mut state);
        });
        results.add(h.try_snapshot(name));
    }
    results.unwrap();
}

/// The threshold must catch a visible change: the beam 3° higher than the baseline fails.
#[test]
fn beam_moved_by_three_degrees_fails_the_snapshot() {
    if std::env::var_os("UPDATE_SNAPSHOTS").is_some() {
        eprintln!("skipped while UPDATE_SNAPSHOTS is set (it would accept the change)");
        return;
    }
    let base = std::path::Path::new("screenshots/render/rig_pitch_30deg.png");
    let dir = tempfile::tempdir().expect("temp dir");
    std::fs::create_dir_all(dir.path().join("render")).expect("temp dir");
    std::fs::copy(base, dir.path().join("render/rig_pitch_30deg.png"))
        .expect("baseline screenshots/render/rig_pitch_30deg.png exists");
    let (pose, mut state) = pitched_pose(33.0);
    let mut h = harness(move |ui| {
        rig_view_ui(ui, &pose, &mut state);
    });
    // Same threshold as kittest.toml, but compared against a copy so nothing is rewritten.
    let opts = SnapshotOptions::new().output_path(dir.path());
    match h.try_snapshot_options("render/rig_pitch_30deg", &opts) {
        Err(SnapshotError::Diff { diff, .. }) => {
            assert!(diff > 500, "only {diff} pixels differ for a 3° change");
            eprintln!("3° change: {diff} pixels differ (threshold from kittest.toml)");
        }
        other => panic!("expected a pixel diff, got {other:?}"),
    }
}

#[test]
fn offscreen_renderer_draws_the_rig_without_a_window() {
    let mut r = OffscreenRenderer::new().expect("a wgpu adapter");
    let pose = RigPose::at_attitude_deg(10.0, 20.0);
    let mut state = RigViewState::default();
    let img = r
        .render(320, 200, 1.0, 2, |ui| {
            rig_view_ui(ui, &pose, &mut state);
        })
        .expect("renders");
    assert_eq!(img.dimensions(), (320, 200));
    // The orange pitch unit must be somewhere in the picture (the 3D pass ran, not only egui).
    let orange = img
        .pixels()
        .filter(|p| p[0] > 150 && p[1] > 60 && p[1] < 140 && p[2] < 60)
        .count();
    assert!(orange > 5, "no pitch-unit pixels: the 3D pass is missing");
}

/// The rig at the size it has in the app's right panel (the HUD must lay out without
/// overlaps there: attitude stacked, hint on two lines).
#[test]
fn rig_at_the_app_panel_size_matches_snapshot() {
    let (pose, mut state) = pitched_pose(30.0);
    let mut h = harness_sized((464.0, 371.0), move |ui| {
        rig_view_ui(ui, &pose, &mut state);
    });
    h.snapshot("render/rig_small");
}

/// The texts of the rig HUD at the sizes the app's rig panel can have, and smaller: inside
/// the view, never overlapping, and the attitude always shown.
#[test]
fn the_rig_hud_never_overlaps_at_any_size() {
    // About the sizes of the real texts (pitched pose with a reference).
    let s = HudSizes {
        head_line: egui::vec2(372.0, 17.0),
        head_stacked: egui::vec2(150.0, 51.0),
        motors: egui::vec2(187.0, 62.0),
        legend: egui::vec2(218.0, 80.0),
        hint_line: egui::vec2(374.0, 15.0),
        hint_two_lines: egui::vec2(190.0, 30.0),
    };
    let mut shown = [0usize; 4];
    for w in (120..=1700).step_by(10) {
        for h in (80..=1100).step_by(10) {
            let view =
                egui::Rect::from_min_size(egui::pos2(30.0, 40.0), egui::vec2(w as f32, h as f32));
            let lay = hud::layout(view, &s);
            let rects = lay.rects();
            for (i, a) in rects.iter().enumerate() {
                if w as f32 >= s.head_stacked.x + 2.0 * hud::PAD
                    && h as f32 >= s.head_stacked.y + 2.0 * hud::PAD
                {
                    assert!(view.contains_rect(*a), "{w}×{h}: {a:?} outside {view:?}");
                }
                for b in &rects[i + 1..] {
                    assert!(!a.intersects(*b), "{w}×{h}: {a:?} overlaps {b:?}");
                }
            }
            shown[0] += usize::from(lay.motors.is_some());
            shown[1] += usize::from(lay.legend.is_some());
            shown[2] += usize::from(lay.hint.is_some());
            shown[3] += usize::from(lay.head.1);
        }
    }
    assert!(
        shown.iter().all(|n| *n > 0),
        "every block shows somewhere: {shown:?}"
    );
    // Wide: everything on the original spots (one-line attitude, table at the top right,
    // legend bottom left, one-line hint bottom right).
    let view = egui::Rect::from_min_size(egui::Pos2::ZERO, egui::vec2(800.0, 500.0));
    let lay = hud::layout(view, &s);
    assert!(!lay.head.1);
    assert_eq!(
        lay.motors.map(|r| r.right_top()),
        Some(egui::pos2(792.0, 8.0))
    );
    assert_eq!(
        lay.legend.map(|r| r.left_bottom()),
        Some(egui::pos2(8.0, 492.0))
    );
    assert!(
        matches!(lay.hint, Some((r, hud::HintForm::OneLine)) if r.right_bottom() == egui::pos2(792.0, 492.0))
    );
    // The app's panel: the motors stay, the attitude stacks, the hint folds.
    let lay = hud::layout(
        egui::Rect::from_min_size(egui::Pos2::ZERO, egui::vec2(464.0, 371.0)),
        &s,
    );
    assert!(lay.head.1 && lay.motors.is_some() && lay.legend.is_some());
    assert!(matches!(lay.hint, Some((_, hud::HintForm::TwoLines))));
}

const APP_SIZE: [f32; 2] = [1600.0, 1000.0];

/// The app on a manual clock on our render state (3D resources registered by the app, as in
/// the window), dark theme, scale 1: two frames, the default scenario run for `t_s`, two more.
fn app_harness(
    t_s: f64,
    before_run: impl FnOnce(&mut Harness<'static, DtrasApp>),
) -> Harness<'static, DtrasApp> {
    let mut h = Harness::builder()
        .with_size(APP_SIZE)
        .with_pixels_per_point(1.0)
        .with_theme(egui::Theme::Dark)
        .renderer(WgpuTestRenderer::from_render_state(render_state()))
        .build_eframe(|cc| {
            DtrasApp::new(
                cc,
                AppOptions {
                    // Relative (the tests run in the package root): the Source tab shows the
                    // path, and an absolute one would differ between checkouts.
                    scenario: Some("assets/scenarios/default.toml".into()),
                    clock: Clock::Manual,
                    start_paused: false,
                    persist: false,
                },
            )
            .expect("the app starts on the default scenario")
        });
    h.run_steps(2);
    // The default recording folder is named after the wall-clock time: fix it for the picture.
    h.state_mut()
        .session_mut()
        .set_record_dir("recordings/run-20261212-120000".into());
    before_run(&mut h);
    h.state_mut().session_mut().run_for(t_s);
    h.run_steps(2);
    h
}

/// Draw frames until a label containing `text` shows (a worker thread's result), at most a
/// minute.
fn wait_for_label(h: &mut Harness<'static, DtrasApp>, text: &str) {
    let until = std::time::Instant::now() + std::time::Duration::from_secs(60);
    while h.query_by_label_contains(text).is_none() {
        assert!(
            std::time::Instant::now() < until,
            "no `{text}` within a minute"
        );
        std::thread::sleep(std::time::Duration::from_millis(10));
        h.run_steps(1);
    }
}

/// The part of a 1:1 render inside `rect` (points = pixels here).
fn crop(image: &image::RgbaImage, rect: egui::Rect) -> image::RgbaImage {
    let x0 = rect.left().floor().max(0.0) as u32;
    let y0 = rect.top().floor().max(0.0) as u32;
    let x1 = (rect.right().ceil() as u32).min(image.width());
    let y1 = (rect.bottom().ceil() as u32).min(image.height());
    assert!(x1 > x0 && y1 > y0, "empty region {rect:?}");
    image::imageops::crop_imm(image, x0, y0, x1 - x0, y1 - y0).to_image()
}

const TABS: [&str; 16] = [
    "Source",
    "Bring-up",
    "Controller",
    "Estimator",
    "Consistency",
    "Trajectory",
    "Disturbances",
    "Parameters",
    "Identify",
    "Metrics",
    "Steps",
    "Frequency",
    "Tune",
    "Monte-Carlo",
    "Fuzzy",
    "Recording",
];

/// The whole window at t = 3 s of the default scenario (also the README's picture), the plot
/// area and the 3D rig panel cut from it, and the side bar with each tab selected.
#[test]
fn the_app_and_each_panel_match_snapshots() {
    let mut h = app_harness(3.0, |_| {});
    let t = h.state().session().handle.shared().sim_time_s();
    assert!((t - 3.0).abs() < 0.011, "t = {t}");
    let mut results = SnapshotResults::new();
    let image = h.render().expect("headless render");
    assert_eq!(image.dimensions(), (1600, 1000));
    results.add(try_image_snapshot(&image, "app/main_window"));
    let regions = h.state().regions();
    results.add(try_image_snapshot(
        &crop(&image, regions.plots),
        "app/panel_plots",
    ));
    let rig = regions.rig.expect("the 3D rig panel is shown by default");
    results.add(try_image_snapshot(&crop(&image, rig), "app/panel_rig"));
    for tab in TABS {
        h.get_by_label(tab).click();
        h.run_steps(1);
        // No synthetic cursor and no hover highlight in the picture.
        h.remove_cursor();
        h.run_steps(2);
        assert_eq!(h.state().tab(), tab);
        let image = h.render().expect("headless render");
        let side = h.state().regions().side;
        // "Bring-up" → panel_bringup.
        let name = format!("app/panel_{}", tab.to_lowercase().replace('-', ""));
        results.add(try_image_snapshot(&crop(&image, side), name));
    }
    results.unwrap();
}

/// The Identify tab after a fit of the synthetic pitch session (k_p and τ_m): the value table,
/// the residuals and the overlay of recorded and simulated pitch.
#[test]
fn the_identify_tab_with_a_fit_matches_its_snapshot() {
    let dir = tempfile::tempdir().expect("tempdir");
    let sd = common::pitch_sine_session(dir.path());
    let mut h = app_harness(3.0, |_| {});
    h.get_by_label("Identify").click();
    h.run_steps(2);
    h.get_by_label("identify session folder").click();
    h.run_steps(1);
    h.get_by_label("identify session folder")
        .type_text(&sd.display().to_string());
    h.run_steps(1);
    h.get_by_label("Add session").click();
    wait_for_label(&mut h, "inertia_scale_theta");
    h.get_by_label("inertia_scale_theta").click();
    h.run_steps(1);
    h.get_by_label("Fit").click();
    wait_for_label(&mut h, "Use in session");
    h.remove_cursor();
    h.run_steps(2);
    let image = h.render().expect("headless render");
    let side = h.state().regions().side;
    let mut results = SnapshotResults::new();
    results.add(try_image_snapshot(
        &crop(&image, side),
        "app/panel_identify_fit",
    ));
    results.unwrap();
}

/// The whole window in the light theme (the top-bar toggle), and the Help overlay (F1) over
/// the dark window.
#[test]
fn the_light_theme_and_the_help_overlay_match_snapshots() {
    let mut results = SnapshotResults::new();
    let mut h = app_harness(3.0, |_| {});
    h.get_by_label("Light").click();
    h.run_steps(1);
    h.remove_cursor();
    h.run_steps(2);
    assert!(!h.state().dark());
    let image = h.render().expect("headless render");
    results.add(try_image_snapshot(&image, "app/main_window_light"));

    let mut h = app_harness(3.0, |_| {});
    h.key_press(egui::Key::F1);
    // The anchored window is measured on its first frame, placed on the next.
    h.run_steps(4);
    assert!(h.state().help_open());
    let image = h.render().expect("headless render");
    results.add(try_image_snapshot(&image, "app/help_overlay"));
    results.unwrap();
}

/// Compare `image` with a copy of the baseline `screenshots/<name>.png` (same thresholds as
/// kittest.toml, nothing rewritten): 0 when it passes, else how many pixels fail.
fn failing_pixels_against_baseline(image: &image::RgbaImage, name: &str) -> i32 {
    let dir = tempfile::tempdir().expect("temp dir");
    let copy = dir.path().join(format!("{name}.png"));
    std::fs::create_dir_all(copy.parent().expect("a folder")).expect("temp dir");
    std::fs::copy(format!("screenshots/{name}.png"), &copy)
        .unwrap_or_else(|e| panic!("baseline screenshots/{name}.png: {e}"));
    let opts = SnapshotOptions::new().output_path(dir.path());
    match try_image_snapshot_options(image, name, &opts) {
        Err(SnapshotError::Diff { diff, .. }) => diff,
        Ok(()) => 0,
        Err(other) => panic!("expected a comparison, got {other}"),
    }
}

/// The tolerance must catch a visible change of the app's plots: one line hidden (its legend
/// entry clicked), or the pitch gain k_p raised from 4.0 to 5.5 before the run.
#[test]
fn a_hidden_plot_line_or_a_changed_gain_fails_the_plots_snapshot() {
    if std::env::var_os("UPDATE_SNAPSHOTS").is_some() {
        eprintln!("skipped while UPDATE_SNAPSHOTS is set (it would accept the change)");
        return;
    }
    // The unchanged app passes (the comparison itself works).
    let mut h = app_harness(3.0, |_| {});
    let image = h.render().expect("headless render");
    let unchanged = crop(&image, h.state().regions().plots);
    assert_eq!(
        failing_pixels_against_baseline(&unchanged, "app/panel_plots"),
        0
    );

    h.get_by_label("dθ/dt estimate").click();
    h.run_steps(1);
    h.remove_cursor();
    h.run_steps(2);
    let image = h.render().expect("headless render");
    let hidden = crop(&image, h.state().regions().plots);
    let diff = failing_pixels_against_baseline(&hidden, "app/panel_plots");
    eprintln!("dθ/dt estimate hidden: {diff} pixels of the plots differ");
    assert!(diff > 100, "only {diff} pixels differ with a line hidden");

    let mut h = app_harness(3.0, |h| {
        h.get_by_label("cfsf.pitch_down.k_p_per_s").click();
        h.run_steps(2);
        h.event(egui::Event::Text("5.5".to_owned()));
        h.run_steps(1);
        h.key_press(egui::Key::Enter);
        h.remove_cursor();
        h.run_steps(2);
    });
    let sim = h
        .state()
        .session()
        .handle
        .simulation()
        .expect("manual clock");
    assert_eq!(
        sim.scenario().file.controller.cfsf.pitch_down.k_p_per_s,
        5.5
    );
    let image = h.render().expect("headless render");
    let plots = crop(&image, h.state().regions().plots);
    let diff = failing_pixels_against_baseline(&plots, "app/panel_plots");
    eprintln!("k_p 4.0 → 5.5: {diff} pixels of the plots differ");
    assert!(diff > 100, "only {diff} pixels differ for a changed gain");
}

fn dtras_screenshot(args: &[&str], out: &Path) -> std::process::Output {
    std::process::Command::new(env!("CARGO_BIN_EXE_dtras"))
        .args(["screenshot", "--scenario", "assets/scenarios/default.toml"])
        .args(args)
        .arg("--out")
        .arg(out)
        .output()
        .expect("runs dtras")
}

fn count(img: &image::RgbaImage, f: impl Fn(&image::Rgba<u8>) -> bool) -> usize {
    img.pixels().filter(|p| f(p)).count()
}

/// `--view rig|app|plots` write PNGs of the asked size with what each view must show; the
/// app view is the same picture as the snapshot test's window.
#[test]
fn screenshot_command_writes_every_view() {
    let dir = tempfile::tempdir().expect("temp dir");
    let shot_with = |view: &str, at: &str, size: &str, extra: &[&str]| {
        let out = dir.path().join(format!("{view}{}.png", extra.join("_")));
        let mut args = vec!["--at", at, "--view", view, "--size", size];
        args.extend_from_slice(extra);
        let r = dtras_screenshot(&args, &out);
        assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
        image::open(&out).expect("a PNG").to_rgba8()
    };
    let shot = |view: &str, at: &str, size: &str| shot_with(view, at, size, &[]);
    let orange = |p: &image::Rgba<u8>| p[0] > 150 && p[1] > 60 && p[1] < 140 && p[2] < 60;
    // The "true" plot lines (0x4f, 0x9d, 0xff).
    let blue = |p: &image::Rgba<u8>| {
        (i32::from(p[0]) - 0x4f).abs() < 24 && (i32::from(p[1]) - 0x9d).abs() < 24 && p[2] > 220
    };

    let rig = shot("rig", "0.5", "320x200");
    assert_eq!(rig.dimensions(), (320, 200));
    assert!(count(&rig, orange) > 5, "no pitch unit in the rig view");

    let plots = shot("plots", "3", "900x600");
    assert_eq!(plots.dimensions(), (900, 600));
    assert!(count(&plots, blue) > 100, "no plot lines in the plots view");
    assert!(
        count(&plots, orange) < count(&plots, blue),
        "a 3D view in the plots view?"
    );

    let app = shot("app", "3", "1600x1000");
    assert_eq!(app.dimensions(), (1600, 1000));
    assert!(count(&app, blue) > 100, "no plot lines in the app view");
    assert!(count(&app, orange) > 5, "no 3D rig in the app view");
    // Another tab: the side bar changes (the Fuzzy tab's rule table and surfaces), the rest not.
    let fuzzy = shot_with("app", "3", "1600x1000", &["--tab", "Fuzzy"]);
    let changed = app
        .pixels()
        .zip(fuzzy.pixels())
        .filter(|(a, b)| a != b)
        .count();
    assert!(
        changed > 50_000,
        "--tab Fuzzy changed only {changed} pixels"
    );
    // The same window as `the_app_and_each_panel_match_snapshots` draws (same thresholds).
    if std::env::var_os("UPDATE_SNAPSHOTS").is_none() {
        let diff = failing_pixels_against_baseline(&app, "app/main_window");
        assert_eq!(
            diff, 0,
            "`dtras screenshot --view app` differs from the snapshot test's window"
        );
    }
}

/// Issue 16: a headless command prints nothing on stderr, even without a desktop session
/// (no XDG_RUNTIME_DIR: Mesa's Vulkan device-select layer used to make libwayland print
/// "XDG_RUNTIME_DIR is invalid or not set" twice).
#[test]
fn a_headless_screenshot_prints_nothing_on_stderr_without_a_desktop_session() {
    let dir = tempfile::tempdir().expect("temp dir");
    for view in ["rig", "app"] {
        let out = dir.path().join(format!("{view}.png"));
        let r = std::process::Command::new(env!("CARGO_BIN_EXE_dtras"))
            .args(["screenshot", "--scenario", "assets/scenarios/default.toml"])
            .args(["--at", "0.5", "--view", view, "--size", "640x400", "--out"])
            .arg(&out)
            .env_remove("XDG_RUNTIME_DIR")
            .env_remove("WAYLAND_DISPLAY")
            .env_remove("NODEVICE_SELECT")
            .output()
            .expect("runs dtras");
        let err = String::from_utf8_lossy(&r.stderr);
        assert!(r.status.success(), "{view}: {err}");
        assert!(out.exists());
        assert!(err.is_empty(), "{view}: stderr is not empty: {err}");
    }
}

/// Bad input is refused with a message that says what is wrong, and writes nothing.
#[test]
fn screenshot_command_refuses_bad_input() {
    let dir = tempfile::tempdir().expect("temp dir");
    let out = dir.path().join("x.png");
    for (args, expected) in [
        (
            &["--at", "12", "--view", "app"][..],
            "beyond the end of scenario",
        ),
        (&["--at", "10.5", "--view", "rig"][..], "duration_s = 10"),
        (
            &["--at=-1", "--view", "plots"][..],
            "--at must be a time ≥ 0 s",
        ),
        (
            &["--view", "rig", "--axis", "yaw"][..],
            "--axis applies to --view fuzzy only",
        ),
        (
            &["--view", "plots", "--tab", "Fuzzy"][..],
            "--tab applies to --view app only",
        ),
        (
            &["--view", "app", "--tab", "Nope"][..],
            "no tab `Nope`; the tabs are Source, Bring-up, Controller",
        ),
        (
            &["--view", "table"][..],
            "invalid value 'table' for '--view",
        ),
        (
            &["--view", "app", "--size", "100"][..],
            "is not WIDTHxHEIGHT",
        ),
    ] {
        let r = dtras_screenshot(args, &out);
        let msg = String::from_utf8_lossy(&r.stderr);
        assert!(!r.status.success(), "{args:?} succeeded");
        assert!(msg.contains(expected), "{args:?}: {msg}");
        assert!(!out.exists(), "{args:?} wrote a file");
    }
}

/// The plot area with both cursors placed (Δt in the controls row, each legend entry's Δy),
/// zoomed in to single records around the step (the measured angle as a step line), the
/// open-scenario dialog over the window, the unsaved-changes question and the spectrum
/// window.
#[test]
fn cursors_zoomed_plots_the_file_dialog_and_the_unsaved_question_match_snapshots() {
    use dtras::app::file_dialog::FileKind;
    use dtras::app::panels::plots::cursors::Which;
    let mut results = SnapshotResults::new();
    let mut h = app_harness(3.0, |_| {});
    {
        let c = &mut h.state_mut().plots_mut().cursors;
        c.set(Which::A, 0.8);
        c.set(Which::B, 2.2);
    }
    h.run_steps(1);
    h.remove_cursor();
    h.run_steps(2);
    let image = h.render().expect("headless render");
    results.add(try_image_snapshot(
        &crop(&image, h.state().regions().plots),
        "app/plots_cursors",
    ));

    let mut h = app_harness(1.3, |h| h.state_mut().set_paused(false));
    h.state_mut().set_paused(true);
    {
        let p = h.state_mut().plots_mut();
        p.settings.follow = false;
        p.settings.window_s = 0.5;
        p.view_end_s = 1.3;
        p.force_bounds = true;
    }
    h.run_steps(1);
    h.remove_cursor();
    h.run_steps(2);
    let image = h.render().expect("headless render");
    results.add(try_image_snapshot(
        &crop(&image, h.state().regions().plots),
        "app/plots_zoomed",
    ));

    let mut h = app_harness(3.0, |_| {});
    // The dialog starts in the folder of the scenario's file: a fixed one, not the shipped
    // scenarios (their list changes).
    h.state_mut().session_mut().scenario.path = Some("tests/data/dialog/a_scenario.toml".into());
    h.state_mut().session_mut().recent.push(
        FileKind::Scenario,
        Path::new("tests/data/dialog/a_scenario.toml"),
    );
    h.get_by_label("File").click();
    h.run_steps(2);
    h.get_by_label("Open scenario…").click();
    h.run_steps(3);
    h.remove_cursor();
    h.run_steps(2);
    let image = h.render().expect("headless render");
    results.add(try_image_snapshot(&image, "app/open_dialog"));

    let mut h = app_harness(3.0, |h| {
        h.get_by_label("cfsf.pitch_down.k_p_per_s").click();
        h.run_steps(2);
        h.event(egui::Event::Text("5.5".to_owned()));
        h.run_steps(1);
        h.key_press(egui::Key::Enter);
        h.run_steps(2);
    });
    h.state_mut()
        .ask_discard_then(dtras::app::PendingDiscard::PickScenario);
    h.run_steps(1);
    h.remove_cursor();
    h.run_steps(3);
    let image = h.render().expect("headless render");
    results.add(try_image_snapshot(&image, "app/unsaved_question"));

    let mut h = app_harness(6.0, |_| {});
    h.state_mut().set_paused(true);
    h.get_by_label("Spectrum").click();
    h.run_steps(1);
    h.remove_cursor();
    h.run_steps(3);
    let image = h.render().expect("headless render");
    results.add(try_image_snapshot(&image, "app/spectrum"));
    results.unwrap();
}

/// The Frequency tab while a chirp runs on the live loop ("Run live", 60 s sweep, 5 s in):
/// the progress bar with the share swept and the instantaneous frequency, Abort beside it,
/// the settings greyed out.
#[test]
fn the_frequency_tab_during_a_live_chirp_matches_its_snapshot() {
    let mut h = app_harness(0.5, |_| {});
    h.get_by_label("Frequency").click();
    h.run_steps(2);
    h.get_by_label("Run live").click();
    h.run_steps(2);
    h.state_mut().session_mut().run_for(5.5);
    h.remove_cursor();
    h.run_steps(3);
    assert!(
        h.query_by_label("Abort").is_some(),
        "Abort shows while the chirp runs"
    );
    let image = h.render().expect("headless render");
    let side = h.state().regions().side;
    let mut results = SnapshotResults::new();
    results.add(try_image_snapshot(
        &crop(&image, side),
        "app/frequency_live",
    ));
    results.unwrap();
}

/// The Frequency tab after a measurement of the default scenario's pitch loop (0.5° reference
/// chirp, 0.1–10 Hz over 20 s): summary, Bode magnitude and phase with the model, coherence,
/// margins.
#[test]
fn the_frequency_tab_with_a_measurement_matches_its_snapshot() {
    let mut h = app_harness(0.5, |_| {});
    h.state_mut().set_paused(true);
    h.get_by_label("Frequency").click();
    h.run_steps(2);
    h.get_by_label("frf duration").click();
    h.run_steps(2);
    h.event(egui::Event::Text("20".to_owned()));
    h.key_press(egui::Key::Enter);
    h.run_steps(2);
    h.get_by_label("Measure on the simulated rig").click();
    h.run_steps(2);
    wait_for_label(&mut h, "bins with γ²");
    h.remove_cursor();
    h.run_steps(3);
    let image = h.render().expect("headless render");
    let side = h.state().regions().side;
    let mut results = SnapshotResults::new();
    results.add(try_image_snapshot(
        &crop(&image, side),
        "app/frequency_result",
    ));
    results.unwrap();
}
