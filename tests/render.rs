//! Snapshot tests of the wgpu renderer (`src/render`): the rig at two attitudes and the pitch
//! fuzzy surface (3D and heat map), drawn through the egui_wgpu paint callback by egui_kittest's
//! wgpu renderer on the machine's software renderer. Baselines: `screenshots/render/*.png`;
//! rewrite with `UPDATE_SNAPSHOTS=1 cargo test --test render` (see docs/rendering.md).

use dtras::render::offscreen::create_render_state;
use dtras::render::{
    rig_view_ui, surface_view_ui, FuzzySurface, OffscreenRenderer, OperatingPoint, RigPose,
    RigViewState, SurfaceMode, SurfaceViewState,
};
use egui_kittest::wgpu::WgpuTestRenderer;
use egui_kittest::{Harness, SnapshotError, SnapshotOptions, SnapshotResults};

const SIZE: (f32, f32) = (800.0, 500.0);

/// A harness on our own headless render state (with the renderer's resources registered),
/// fixed size, scale 1, dark theme.
fn harness<'a>(app: impl FnMut(&mut egui::Ui) + 'a) -> Harness<'a> {
    let rs = create_render_state().expect(
        "a wgpu adapter: install mesa-vulkan-drivers (lavapipe) or libegl1 libegl-mesa0 \
         libgl1-mesa-dri (llvmpipe GL)",
    );
    let mut h = Harness::builder()
        .with_size(egui::vec2(SIZE.0, SIZE.1))
        .with_pixels_per_point(1.0)
        .with_theme(egui::Theme::Dark)
        .renderer(WgpuTestRenderer::from_render_state(rs))
        .build_ui(app);
    h.run_steps(2);
    h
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

#[test]
fn screenshot_command_writes_a_png_and_refuses_unwired_views() {
    let dir = tempfile::tempdir().expect("temp dir");
    let out = dir.path().join("rig.png");
    let run = |view: &str, out: &std::path::Path| {
        std::process::Command::new(env!("CARGO_BIN_EXE_dtras"))
            .args(["screenshot", "--scenario", "assets/scenarios/default.toml"])
            .args(["--at", "0.5", "--view", view, "--size", "320x200", "--out"])
            .arg(out)
            .output()
            .expect("runs dtras")
    };
    let ok = run("rig", &out);
    assert!(
        ok.status.success(),
        "{}",
        String::from_utf8_lossy(&ok.stderr)
    );
    let img = image::open(&out).expect("a PNG").to_rgba8();
    assert_eq!(img.dimensions(), (320, 200));

    let app = run("app", &dir.path().join("app.png"));
    assert!(!app.status.success());
    let msg = String::from_utf8_lossy(&app.stderr);
    assert!(msg.contains("not wired"), "{msg}");
    assert!(!dir.path().join("app.png").exists());
}
