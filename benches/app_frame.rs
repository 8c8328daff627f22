//! CPU time of one app frame at 1600×1000 with 60 s of history in every plot (issue 5 target:
//! ≤ 4 ms). Drives the whole app headless with egui_kittest on a manual clock; a frame is the
//! egui pass (layout, plots, decimation) plus tessellation, i.e. everything the app costs on
//! the CPU before the GPU draws. The `_cpu` benches report this thread's CPU time
//! (`CLOCK_THREAD_CPUTIME_ID`), so other load on the machine does not count; the `_wall` one
//! is criterion's usual wall clock. Run: `cargo bench --bench app_frame`.

use criterion::{criterion_group, criterion_main, Criterion};
use dtras::app::loop_handle::Clock;
use dtras::app::{AppOptions, DtrasApp};
use egui_kittest::Harness;
use std::time::Duration;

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
    h.state_mut().plots_mut().settings.window_s = 60.0;
    h.run_steps(3);
    let n = h.state().session().history.records().len();
    assert!(n >= 12_000, "60 s at 200 Hz in the history, got {n}");
    h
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

/// One frame: the egui pass and the tessellation of its shapes.
fn frame(h: &mut Harness<'static, DtrasApp>) {
    h.step();
    let shapes = h.output().shapes.clone();
    let ppp = h.output().pixels_per_point;
    std::hint::black_box(h.ctx.tessellate(shapes, ppp));
}

fn benches(c: &mut Criterion) {
    let mut h = app_with_history();
    c.bench_function("app_frame_cpu", |b| {
        b.iter_custom(|iters| {
            let start = thread_cpu();
            for _ in 0..iters {
                frame(&mut h);
            }
            thread_cpu() - start
        })
    });
    c.bench_function("app_frame_wall", |b| b.iter(|| frame(&mut h)));
    let mut live = app_with_history();
    c.bench_function("app_frame_live_cpu", |b| {
        b.iter_custom(|iters| {
            let mut gui = Duration::ZERO;
            for _ in 0..iters {
                // 1/60 s of simulation (the loop thread's work in the real app; not counted).
                live.state_mut().session_mut().run_for(1.0 / 60.0);
                let start = thread_cpu();
                frame(&mut live);
                gui += thread_cpu() - start;
            }
            gui
        })
    });
}

criterion_group! {
    name = app;
    config = Criterion::default()
        .sample_size(30)
        .measurement_time(Duration::from_secs(6));
    targets = benches
}
criterion_main!(app);
