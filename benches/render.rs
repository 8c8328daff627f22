//! Off-screen frame time of the rig view (and the fuzzy surface view) at 1600×1000 on the
//! adapter the renderer picks (here: the software renderer). One frame = egui pass + scene
//! mesh build + 3D pass into our MSAA targets + blit + egui paint + read-back to the CPU.
//!
//! `cargo bench --bench render` (env `FRAMES`, default 15). Prints the median; results are
//! recorded in docs/performance-render.md.

use dtras::render::mesh::{build_rig_scene, RigGeometry, RigViewOptions};
use dtras::render::{
    rig_view_ui, surface_view_ui, FuzzySurface, OffscreenRenderer, OperatingPoint, RigPose,
    RigViewState, SurfaceViewState,
};
use std::time::{Duration, Instant};

fn median(mut v: Vec<Duration>) -> Duration {
    v.sort();
    v[v.len() / 2]
}

fn report(name: &str, v: Vec<Duration>) {
    let (lo, hi) = (
        v.iter().min().copied().unwrap_or_default(),
        v.iter().max().copied().unwrap_or_default(),
    );
    let n = v.len();
    println!(
        "{name:<34} median {:>8.1} ms   min {:>8.1} ms   max {:>8.1} ms   ({n} frames)",
        median(v).as_secs_f64() * 1e3,
        lo.as_secs_f64() * 1e3,
        hi.as_secs_f64() * 1e3,
    );
}

fn pose(k: usize) -> RigPose {
    let mut p = RigPose::at_attitude_deg(20.0 + k as f64, 30.0 + 2.0 * k as f64);
    p.t_s = k as f64 * 0.016;
    p.reference_rad = Some((0.5, 0.8));
    p.motor_rpm.down = 8000.0;
    p.motor_rpm.left = 200.0;
    p.thrust_n.down = 1.0;
    p.thrust_n.left = 0.3;
    p
}

fn main() {
    let frames: usize = std::env::var("FRAMES")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(15)
        .max(3);
    let mut r = match OffscreenRenderer::new() {
        Ok(r) => r,
        Err(e) => {
            eprintln!("render bench skipped: {e}");
            return;
        }
    };
    println!("adapter: {}", r.adapter_summary());
    let (w, h) = (1600, 1000);

    let mut state = RigViewState::default();
    let mut times = Vec::new();
    for k in 0..frames + 2 {
        let p = pose(k);
        let t0 = Instant::now();
        let img = r.render(w, h, 1.0, 1, |ui| {
            rig_view_ui(ui, &p, &mut state);
        });
        let dt = t0.elapsed();
        if let Err(e) = img {
            eprintln!("frame failed: {e}");
            return;
        }
        if k >= 2 {
            times.push(dt);
        }
    }
    report("rig view 1600x1000 (full frame)", times);

    let g = RigGeometry::default();
    let opts = RigViewOptions::default();
    let mut times = Vec::new();
    for k in 0..frames {
        let p = pose(k);
        let t0 = Instant::now();
        let m = build_rig_scene(&g, &p, Some(&state.trail), &opts);
        times.push(t0.elapsed());
        std::hint::black_box(m.triangle_count());
    }
    report("rig mesh build (CPU only)", times);
    let m = build_rig_scene(&g, &pose(0), Some(&state.trail), &opts);
    println!("rig mesh: {} triangles", m.triangle_count());

    let surface = FuzzySurface::thesis_pitch(61);
    let mut st = SurfaceViewState::default();
    let mut times = Vec::new();
    for k in 0..frames + 2 {
        let op = OperatingPoint {
            e_deg: k as f64,
            edot_deg_s: -(k as f64),
        };
        let t0 = Instant::now();
        if let Err(e) = r.render(w, h, 1.0, 1, |ui| {
            surface_view_ui(ui, &surface, Some(op), &mut st);
        }) {
            eprintln!("frame failed: {e}");
            return;
        }
        if k >= 2 {
            times.push(t0.elapsed());
        }
    }
    report("fuzzy surface view 1600x1000", times);
}
