//! CPU time of one app frame at 1600×1000 with 60 s of history in every plot (issue 5 target:
//! ≤ 4 ms). A frame is the egui pass (layout, every panel, plot decimation, plot items) plus
//! tessellation of its shapes, i.e. everything the app costs on the CPU before the GPU draws.
//!
//! - `app_frame_cpu`: the app run the way eframe runs it (a plain `egui::Context`, AccessKit off
//!   as it is without a screen reader), this thread's CPU time (`CLOCK_THREAD_CPUTIME_ID`),
//!   history not changing (paused).
//! - `app_frame_live_cpu`: the same while 1/60 s of new data arrives before each frame (the
//!   simulation's own work is the loop thread's in the app and is not counted).
//! - `app_frame_kittest_cpu`: the live frame under egui_kittest (AccessKit tree built and
//!   consumed every frame, as the tests run it).
//!
//! - `app_frame_offscreen_1600x1000`: wall time of one whole frame of the app drawn off-screen
//!   on the adapter `OffscreenRenderer` picks (here the software renderer): egui pass,
//!   tessellation, the 3D rig's pass into its MSAA targets, the plots, egui paint and the read-back
//!   of the image (issue 6 target: ≤ 250 ms). 1/60 s of new data before each frame (not timed).
//!   Also prints the median of the single frames, wall time and the CPU time of the whole
//!   process (our thread plus the software renderer's threads; far less sensitive to other load).
//!
//! Run: `cargo bench --bench app_frame` (one: `cargo bench --bench app_frame -- offscreen`).
// `criterion_group!` generates undocumented public functions.
#![allow(missing_docs)]

use criterion::{criterion_group, criterion_main, Criterion};
use dtras::app::loop_handle::Clock;
use dtras::app::{AppOptions, DtrasApp};
use eframe::App as _;
use std::time::Duration;

const SIZE: [f32; 2] = [1600.0, 1000.0];

fn options() -> AppOptions {
    AppOptions {
        scenario: None,
        clock: Clock::Manual,
        start_paused: false,
        persist: false,
    }
}

/// CPU time this thread has used.
fn thread_cpu() -> Duration {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: `ts` is a valid, writable timespec; the clock id is a constant.
    let rc = unsafe { libc::clock_gettime(libc::CLOCK_THREAD_CPUTIME_ID, &mut ts) };
    assert_eq!(rc, 0, "clock_gettime(CLOCK_THREAD_CPUTIME_ID)");
    Duration::new(ts.tv_sec as u64, ts.tv_nsec as u32)
}

/// CPU time the whole process has used (every thread: ours and the software renderer's).
fn process_cpu() -> Duration {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: `ts` is a valid, writable timespec; the clock id is a constant.
    let rc = unsafe { libc::clock_gettime(libc::CLOCK_PROCESS_CPUTIME_ID, &mut ts) };
    assert_eq!(rc, 0, "clock_gettime(CLOCK_PROCESS_CPUTIME_ID)");
    Duration::new(ts.tv_sec as u64, ts.tv_nsec as u32)
}

/// The app on a plain egui context, as eframe drives it.
struct Plain {
    ctx: egui::Context,
    frame: eframe::Frame,
    app: DtrasApp,
    time: f64,
}

impl Plain {
    fn new() -> Self {
        let ctx = egui::Context::default();
        let cc = eframe::CreationContext::_new_kittest(ctx.clone());
        let app = DtrasApp::new(&cc, options()).expect("app starts");
        let mut p = Self {
            ctx,
            frame: eframe::Frame::_new_kittest(),
            app,
            time: 0.0,
        };
        p.frame();
        p.app.session_mut().run_for(60.5);
        p.app.plots_mut().settings.window_s = 60.0;
        for _ in 0..3 {
            p.frame();
        }
        let n = p.app.session().history.records().len();
        assert!(n >= 12_000, "60 s at 200 Hz in the history, got {n}");
        p
    }

    fn frame(&mut self) {
        self.time += 1.0 / 60.0;
        let input = egui::RawInput {
            screen_rect: Some(egui::Rect::from_min_size(egui::Pos2::ZERO, SIZE.into())),
            time: Some(self.time),
            ..Default::default()
        };
        let (app, frame) = (&mut self.app, &mut self.frame);
        let mut out = self.ctx.run_ui(input, |ui| app.ui(ui, frame));
        // Texture uploads are the renderer's job; nothing renders here.
        out.textures_delta.clear();
        std::hint::black_box(self.ctx.tessellate(out.shapes, out.pixels_per_point));
    }
}

fn kittest_app() -> egui_kittest::Harness<'static, DtrasApp> {
    let mut h = egui_kittest::Harness::builder()
        .with_size(SIZE)
        .build_eframe(|cc| DtrasApp::new(cc, options()).expect("app starts"));
    h.run_steps(2);
    h.state_mut().session_mut().run_for(60.5);
    h.state_mut().plots_mut().settings.window_s = 60.0;
    h.run_steps(3);
    h
}

fn cpu_of(iters: u64, mut f: impl FnMut()) -> Duration {
    let start = thread_cpu();
    for _ in 0..iters {
        f();
    }
    thread_cpu() - start
}

fn benches(c: &mut Criterion) {
    let mut plain = Plain::new();
    c.bench_function("app_frame_cpu", |b| {
        b.iter_custom(|iters| cpu_of(iters, || plain.frame()));
    });
    let mut live = Plain::new();
    c.bench_function("app_frame_live_cpu", |b| {
        b.iter_custom(|iters| {
            let mut gui = Duration::ZERO;
            for _ in 0..iters {
                live.app.session_mut().run_for(1.0 / 60.0);
                gui += cpu_of(1, || live.frame());
            }
            gui
        });
    });
    let mut h = kittest_app();
    c.bench_function("app_frame_kittest_cpu", |b| {
        b.iter_custom(|iters| {
            let mut gui = Duration::ZERO;
            for _ in 0..iters {
                h.state_mut().session_mut().run_for(1.0 / 60.0);
                gui += cpu_of(1, || {
                    h.step();
                    let shapes = h.output().shapes.clone();
                    let ppp = h.output().pixels_per_point;
                    std::hint::black_box(h.ctx.tessellate(shapes, ppp));
                });
            }
            gui
        });
    });
}

fn offscreen(c: &mut Criterion) {
    let mut renderer = match dtras::render::OffscreenRenderer::new() {
        Ok(r) => r,
        Err(e) => {
            eprintln!("app_frame_offscreen skipped: {e}");
            return;
        }
    };
    println!("adapter: {}", renderer.adapter_summary());
    let mut app = DtrasApp::headless(options()).expect("app starts");
    let (w, h) = (SIZE[0] as u32, SIZE[1] as u32);
    let frame = |app: &mut DtrasApp, r: &mut dtras::render::OffscreenRenderer| {
        let img = r
            .render_root(w, h, 1.0, 1, |ui| app.frame_ui(ui))
            .expect("off-screen frame");
        std::hint::black_box(img);
    };
    frame(&mut app, &mut renderer);
    app.session_mut().run_for(60.5);
    app.plots_mut().settings.window_s = 60.0;
    for _ in 0..3 {
        frame(&mut app, &mut renderer);
    }
    let n = app.session().history.records().len();
    assert!(n >= 12_000, "60 s at 200 Hz in the history, got {n}");
    let mut frames = Vec::new();
    let mut cpu = Vec::new();
    c.bench_function("app_frame_offscreen_1600x1000", |b| {
        b.iter_custom(|iters| {
            let mut total = Duration::ZERO;
            for _ in 0..iters {
                app.session_mut().run_for(1.0 / 60.0);
                let (t0, c0) = (std::time::Instant::now(), process_cpu());
                frame(&mut app, &mut renderer);
                let dt = t0.elapsed();
                cpu.push(process_cpu() - c0);
                frames.push(dt);
                total += dt;
            }
            total
        });
    });
    // The wall time depends on what else runs on the machine; the CPU time much less.
    for (what, mut v) in [("wall", frames), ("process CPU", cpu)] {
        v.sort();
        if let Some(m) = v.get(v.len() / 2) {
            println!(
                "app_frame_offscreen_1600x1000 {what}: median of {} frames {:.1} ms (min {:.1}, max {:.1})",
                v.len(),
                m.as_secs_f64() * 1e3,
                v[0].as_secs_f64() * 1e3,
                v[v.len() - 1].as_secs_f64() * 1e3,
            );
        }
    }
}

criterion_group! {
    name = app;
    config = Criterion::default()
        .sample_size(30)
        .measurement_time(Duration::from_secs(6));
    targets = benches
}
criterion_group! {
    name = app_offscreen;
    // ~0.1–0.3 s a frame on a software renderer: few, equal-sized samples.
    config = Criterion::default()
        .sample_size(10)
        .warm_up_time(Duration::from_secs(1))
        .measurement_time(Duration::from_secs(6));
    targets = offscreen
}
criterion_main!(app, app_offscreen);
