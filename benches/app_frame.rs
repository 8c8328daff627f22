//! CPU time of one app frame at 1600×1000 with 60 s of history in every plot (issue 5 target:
//! ≤ 4 ms). Drives the whole app headless with egui_kittest on a manual clock; a frame is the
//! egui pass (layout, plots, decimation) plus tessellation, i.e. everything the app costs on
//! the CPU before the GPU draws. Run: `cargo bench --bench app_frame`.

use criterion::{criterion_group, criterion_main, Criterion};
use dtras::app::loop_handle::Clock;
use dtras::app::{AppOptions, DtrasApp};
use egui_kittest::Harness;

fn app_with_history() -> Harness<'static, DtrasApp> {
    let mut h = Harness::builder()
        .with_size([1600.0, 1000.0])
        .build_eframe(|cc| {
            DtrasApp::new(
                cc,
                AppOptions {
                    scenario: None,
                    clock: Clock::Manual,
                    start_paused: false,
                    persist: false,
                },
            )
            .expect("app starts")
        });
    h.run_steps(2);
    h.state_mut().session_mut().run_for(60.5);
    h.state_mut().plots_mut().window_s = 60.0;
    h.run_steps(3);
    let n = h.state().session().history.records().len();
    assert!(n >= 12_000, "60 s at 200 Hz in the history, got {n}");
    h
}

fn frame(c: &mut Criterion) {
    let mut h = app_with_history();
    c.bench_function("app_frame_1600x1000_60s_history", |b| {
        b.iter(|| {
            h.step();
            let shapes = h.output().shapes.clone();
            let ppp = h.output().pixels_per_point;
            let prims = h.ctx.tessellate(shapes, ppp);
            std::hint::black_box(prims);
        })
    });
    let mut live = app_with_history();
    c.bench_function("app_frame_live_1600x1000_60s_history", |b| {
        b.iter(|| {
            // One 60 Hz frame of simulated time (in the real app the loop thread does this).
            live.state_mut().session_mut().run_for(1.0 / 60.0);
            live.step();
            let shapes = live.output().shapes.clone();
            let ppp = live.output().pixels_per_point;
            std::hint::black_box(live.ctx.tessellate(shapes, ppp));
        })
    });
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(30).measurement_time(std::time::Duration::from_secs(6));
    targets = frame
}
criterion_main!(benches);
