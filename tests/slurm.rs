//! Sharded runs through a real scheduler (issue 14 item 7): `deploy/slurm/single-node.sh`
//! brings up a one-node Slurm (munged, slurmctld, slurmd started by hand under a work folder),
//! runs `dtras montecarlo` as a 4-task array job plus its afterok merge job, and compares the
//! merged CSV with an unsharded run byte for byte (docs/scaling.md).
//!
//! It needs root and Debian's `slurm-wlm` and `munge` installed; CI installs them (.ci/run),
//! so there it runs. Elsewhere it prints one line saying what is missing and passes: the
//! script itself would install the packages, which a test must not do behind one's back.
//!
//! Must not: install anything, or leave a daemon running (the script stops what it started,
//! on success and on failure).

mod common;

use std::process::Command;

/// Why the single-node Slurm cannot run here, if it cannot.
fn missing() -> Option<String> {
    let root = Command::new("id")
        .arg("-u")
        .output()
        .is_ok_and(|o| String::from_utf8_lossy(&o.stdout).trim() == "0");
    if !root {
        return Some(
            "the single-node Slurm test skipped: it needs root (it starts daemons)".into(),
        );
    }
    let absent: Vec<&str> = ["slurmctld", "slurmd", "munged", "sbatch", "munge"]
        .into_iter()
        .filter(|tool| {
            !Command::new("sh")
                .args(["-c", &format!("command -v {tool}")])
                .stdout(std::process::Stdio::null())
                .status()
                .is_ok_and(|s| s.success())
        })
        .collect();
    (!absent.is_empty()).then(|| {
        format!(
            "the single-node Slurm test skipped: {} not installed \
             (`apt-get install --no-install-recommends slurm-wlm munge`)",
            absent.join(", ")
        )
    })
}

#[test]
fn a_four_task_slurm_array_merges_to_the_unsharded_monte_carlo_csv() {
    if let Some(why) = missing() {
        eprintln!("{why}");
        return;
    }
    let work = tempfile::tempdir().expect("work folder");
    let out = Command::new("bash")
        .arg(common::root().join("deploy/slurm/single-node.sh"))
        .env("DTRAS_BIN", env!("CARGO_BIN_EXE_dtras"))
        .env("DTRAS_SCENARIO", common::asset("scenarios/step_cfsf.toml"))
        .env("DTRAS_DRAWS", "8")
        .env("DTRAS_SHARDS", "4")
        .env("WORK", work.path())
        .env("TIMEOUT_S", "300")
        .output()
        .expect("run single-node.sh");
    let stdout = String::from_utf8_lossy(&out.stdout);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        out.status.success() && stdout.contains("PASS: 4 Slurm array tasks merged = unsharded run"),
        "single-node.sh failed ({}):\n{stdout}\n{stderr}",
        out.status
    );
    // The merged CSV is really there: a header and one row per draw.
    let merged = std::fs::read_to_string(work.path().join("out/montecarlo.csv")).expect("merged");
    assert_eq!(merged.lines().count(), 1 + 8, "{merged}");
    let unsharded = std::fs::read_to_string(work.path().join("unsharded.csv")).expect("unsharded");
    assert_eq!(merged, unsharded);
}
