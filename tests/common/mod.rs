//! Shared helpers for the integration tests.
#![allow(dead_code)]

#[cfg(feature = "rerun")]
pub mod rrd;

use std::path::PathBuf;

/// Repository root.
pub fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// A file under assets/.
pub fn asset(rel: &str) -> PathBuf {
    root().join("assets").join(rel)
}

/// The shipped default parameter set.
pub fn default_params() -> dtras::model::ParamSet {
    dtras::model::ParamSet::load(&asset("params/default.toml")).expect("default params load")
}

/// Build a scenario from TOML text as if it lived in assets/scenarios/.
pub fn scenario_from(text: &str) -> dtras::scenario::Scenario {
    dtras::scenario::Scenario::from_toml_str(text, &asset("scenarios/test.toml"))
        .expect("scenario parses")
}

/// The beam's idle rest angle with the shipped parameters [deg] (motors below their dead zone:
/// gravity against the cable spring). Rig tests start here because arming needs a still beam;
/// `tests/core.rs` checks it against the model, so a regenerated parameter file says so.
pub const REST_THETA_DEG: f64 = -11.2133;

/// Body of the CFSF pitch step the rig tests share (20° at 0.5 s after arming, EKF, 500 Hz
/// control), the beam starting at rest ([`REST_THETA_DEG`]).
pub const CFSF_PITCH_STEP: &str = r#"
[rates]
plant_hz = 1000.0
imu_hz = 110.0
control_hz = 500.0
[initial]
theta_deg = -11.2133
[trajectory.pitch]
type = "step"
initial_deg = 0.0
final_deg = 20.0
at_s = 0.5
[controller]
kind = "cfsf"
[estimator]
kind = "ekf"
"#;

/// Write a rig-test scenario `name` into `dir` (the shipped parameters by absolute path, an
/// hour long, seed 3) from a TOML `body`, and load it.
pub fn rig_scenario_file(
    dir: &std::path::Path,
    name: &str,
    body: &str,
) -> (PathBuf, dtras::scenario::Scenario) {
    let params = asset("params/default.toml");
    let text = format!(
        "name = \"{name}\"\nparams = \"{}\"\nduration_s = 3600.0\nseed = 3\n{body}",
        params.display()
    );
    let path = dir.join(format!("{name}.toml"));
    std::fs::write(&path, text).expect("write scenario");
    let sc = dtras::scenario::Scenario::load(&path).expect("scenario loads");
    (path, sc)
}

/// Whether `tool` is on PATH.
fn on_path(tool: &str) -> bool {
    std::process::Command::new("sh")
        .args(["-c", &format!("command -v {tool}")])
        .stdout(std::process::Stdio::null())
        .status()
        .is_ok_and(|s| s.success())
}

/// Whether the firmware in the loop can run here, building it once. `false` (after one line
/// on stderr) only when the AVR toolchain or simavr is missing and nothing is built; a build
/// that fails with the tools present is a failure, not a skip.
pub fn firmware_ready() -> bool {
    static READY: std::sync::OnceLock<Result<(), String>> = std::sync::OnceLock::new();
    let r = READY.get_or_init(|| {
        let fw = root().join("firmware");
        let built = [
            "build/dtras-hil",
            "build/dtras-atmega2560.elf",
            "build/dtras-atmega128.elf",
        ]
        .iter()
        .all(|p| fw.join(p).is_file());
        let tools = on_path("avr-gcc")
            && on_path("make")
            && std::path::Path::new("/usr/include/simavr/sim_avr.h").is_file();
        if !tools {
            return if built {
                Ok(())
            } else {
                Err(
                    "firmware-in-the-loop tests skipped: avr-gcc, avr-libc or simavr is missing \
                     and firmware/build is not built; install them with \
                     `sudo apt-get install gcc-avr avr-libc simavr libsimavr-dev` \
                     (then `make -C firmware`)"
                        .into(),
                )
            };
        }
        let o = std::process::Command::new("make")
            .arg("-s")
            .arg("-C")
            .arg(&fw)
            .output()
            .expect("run make");
        assert!(
            o.status.success(),
            "make -C firmware failed although the tools are installed:\n{}",
            String::from_utf8_lossy(&o.stderr)
        );
        Ok(())
    });
    match r {
        Ok(()) => true,
        Err(msg) => {
            eprintln!("{msg}");
            false
        }
    }
}

/// A 2-s pitch sine tracked by the CFSF, recorded as `dtras sim --record` records it, from the
/// default parameters with `k_p` × 1.3 (as tests/identify_dynamic.rs records its sessions).
pub fn pitch_sine_session(dir: &std::path::Path) -> PathBuf {
    let mut truth = default_params();
    truth.k_p.value *= 1.3;
    let pp = dir.join("truth.toml");
    std::fs::write(&pp, truth.to_toml_string()).expect("write params");
    let sp = dir.join("scenario.toml");
    let text = format!(
        "name = \"synthetic\"\nparams = \"{}\"\nseed = 5\nduration_s = 2.0\n\
         [rates]\nplant_hz = 1000.0\nimu_hz = 110.0\ncontrol_hz = 200.0\n\
         [initial]\ntheta_deg = -11.2133\n\
         [trajectory.pitch]\ntype = \"sine\"\namplitude_deg = 20.0\nomega_rad_s = 4.0\n\
         [controller]\nkind = \"cfsf\"\n[estimator]\nkind = \"ekf\"\n",
        pp.display()
    );
    std::fs::write(&sp, text).expect("write scenario");
    let sc = dtras::scenario::Scenario::load(&sp).expect("scenario loads");
    let sd = dir.join("pitch_sine");
    let mut rec = dtras::record::Recorder::create(&sd, &sc).expect("recorder");
    let mut sim = dtras::sim::Simulation::new(&sc).expect("sim");
    while !sim.finished() {
        rec.record(&sim.step()).expect("row");
    }
    rec.finish().expect("finish");
    sd
}
