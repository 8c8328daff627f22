//! The session's files: open and save a scenario (relative references rebased), export the
//! run as CSV, the recent-files list, and the default scenario.
//!
//! Must not: parse scenario files itself (the core's `Scenario::load` does).

use super::Session;
use crate::app::file_dialog::FileKind;
use crate::model::ParamSet;
use crate::scenario::{Scenario, ScenarioFile};
use crate::sim::{Simulation, TelemetryWriter};
use crate::trajectory::Trajectory;
use anyhow::Context;
use std::path::{Path, PathBuf};

impl Session {
    /// Load a scenario file. On failure the error (file, line, field) is kept in
    /// `scenario_error` and the running session is left exactly as it was.
    pub fn open_scenario(&mut self, path: &Path) -> bool {
        let loaded = Scenario::load(path)
            .with_context(|| format!("loading scenario {}", path.display()))
            .and_then(|sc| {
                Simulation::new(&sc)
                    .with_context(|| format!("building scenario {}", path.display()))?;
                Ok(sc)
            });
        match loaded {
            Ok(sc) => {
                self.scenario = sc.clone();
                self.saved_file = sc.file.clone();
                self.saved_params = sc.params.clone();
                self.loaded = sc;
                self.params_edited = false;
                self.scenario_error = None;
                self.recent.push(FileKind::Scenario, path);
                self.restart();
                self.info(format!("opened {}", path.display()));
                true
            }
            Err(e) => {
                let text = format!("{e:#}");
                self.error(text.clone());
                self.scenario_error = Some(text);
                if !path.is_file() {
                    self.recent.remove(FileKind::Scenario, path);
                }
                false
            }
        }
    }

    /// Whether the scenario (with its parameter set) differs from the file it was last
    /// opened from or saved to.
    pub fn unsaved_changes(&self) -> bool {
        self.scenario.file != self.saved_file || self.scenario.params != self.saved_params
    }

    /// What differs from the last opened or saved file: the scenario's top-level sections
    /// (`controller`, `trajectory`, …) and `parameters`, in file order.
    pub fn unsaved_sections(&self) -> Vec<String> {
        let table = |f: &ScenarioFile| match toml::Value::try_from(f) {
            Ok(toml::Value::Table(t)) => t,
            _ => toml::Table::new(),
        };
        let (now, then) = (table(&self.scenario.file), table(&self.saved_file));
        let mut out: Vec<String> = now
            .iter()
            .filter(|(k, v)| then.get(*k) != Some(*v))
            .map(|(k, _)| k.clone())
            .collect();
        out.extend(then.keys().filter(|k| !now.contains_key(*k)).cloned());
        if self.scenario.params != self.saved_params {
            out.push("parameters".into());
        }
        out
    }

    /// Load a parameter file and run with it (the run restarts). On failure the error
    /// (file, line, field) goes to the status bar and nothing changes.
    pub fn open_params(&mut self, path: &Path) -> bool {
        let result = ParamSet::load(path)
            .map_err(|e| e.to_string())
            .and_then(|p| self.apply_params(p));
        match result {
            Ok(()) => {
                self.recent.push(FileKind::Params, path);
                self.info(format!("parameters from {}", path.display()));
                true
            }
            Err(e) => {
                self.error(format!("parameter file not loaded: {e}"));
                if !path.is_file() {
                    self.recent.remove(FileKind::Params, path);
                }
                false
            }
        }
    }

    /// Write a parameter set as a parameter file.
    pub fn save_params(&mut self, params: &ParamSet, path: &Path) -> anyhow::Result<()> {
        std::fs::write(path, params.to_toml_string())
            .with_context(|| format!("writing parameter set {}", path.display()))?;
        self.recent.push(FileKind::Params, path);
        self.info(format!("saved {}", path.display()));
        Ok(())
    }

    /// Save the session's scenario (with its live edits) as TOML. Relative file references
    /// are rewritten so they still resolve from the new folder; an edited parameter set is
    /// written beside it as `<name>.params.toml`.
    pub fn save_scenario(&mut self, path: &Path) -> anyhow::Result<()> {
        let new_base = path
            .parent()
            .filter(|p| !p.as_os_str().is_empty())
            .unwrap_or(Path::new("."))
            .to_path_buf();
        let mut file = self.scenario.file.clone();
        rebase_paths(&mut file, &self.scenario.base_dir(), &new_base);
        if self.params_edited || self.scenario.params != self.saved_params {
            let stem = path
                .file_stem()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_else(|| "scenario".into());
            let pname = format!("{stem}.params.toml");
            let ppath = new_base.join(&pname);
            std::fs::write(&ppath, self.scenario.params.to_toml_string())
                .with_context(|| format!("writing parameter set {}", ppath.display()))?;
            file.params = PathBuf::from(pname);
        }
        let sc = Scenario {
            file,
            params: self.scenario.params.clone(),
            path: Some(path.to_path_buf()),
        };
        std::fs::write(path, sc.to_toml_string())
            .with_context(|| format!("writing scenario {}", path.display()))?;
        self.scenario.path = Some(path.to_path_buf());
        self.scenario.file = sc.file;
        self.saved_file = self.scenario.file.clone();
        self.saved_params = self.scenario.params.clone();
        self.recent.push(FileKind::Scenario, path);
        self.info(format!("saved {}", path.display()));
        Ok(())
    }

    /// Write every record of the current run as telemetry CSV: the run is produced again
    /// from its log (the loop keeps no records), streamed to the file, so this works however
    /// long the run has been going. Returns the number of records written.
    pub fn export_csv(&mut self, path: &Path) -> anyhow::Result<usize> {
        let log = self.handle.run_log()?;
        let f =
            std::fs::File::create(path).with_context(|| format!("creating {}", path.display()))?;
        let mut w = TelemetryWriter::new(std::io::BufWriter::new(f))
            .with_context(|| format!("writing {}", path.display()))?;
        let mut replay = log.replay();
        let mut n = 0;
        while let Some(r) = replay.next_record()? {
            w.write(&r)
                .with_context(|| format!("writing {}", path.display()))?;
            n += 1;
        }
        w.flush()
            .with_context(|| format!("writing {}", path.display()))?;
        self.info(format!("exported {n} records to {}", path.display()));
        Ok(n)
    }
}

/// Make relative file references of `file` resolve from `new_base` instead of `old_base`.
fn rebase_paths(file: &mut ScenarioFile, old_base: &Path, new_base: &Path) {
    if old_base == new_base {
        return;
    }
    let fix = |p: &mut PathBuf| {
        if p.is_relative() {
            let abs = old_base.join(&*p);
            *p = std::fs::canonicalize(&abs).unwrap_or(abs);
        }
    };
    fix(&mut file.params);
    for tr in [&mut file.trajectory.pitch, &mut file.trajectory.yaw] {
        if let Trajectory::Csv { file: f, .. } = tr {
            fix(f);
        }
    }
    if let Some(c) = &mut file.controller.open_loop.csv {
        fix(c);
    }
}

/// The default scenario: `assets/scenarios/default.toml` of the source tree when present,
/// else the copy compiled into the program (with the default parameter set).
pub fn default_scenario() -> anyhow::Result<Scenario> {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/scenarios/default.toml");
    if path.is_file() {
        return Scenario::load(&path)
            .with_context(|| format!("loading the default scenario {}", path.display()));
    }
    embedded_default_scenario()
}

/// The default scenario compiled into the program.
pub fn embedded_default_scenario() -> anyhow::Result<Scenario> {
    let text = include_str!("../../../assets/scenarios/default.toml");
    let ptext = include_str!("../../../assets/params/default.toml");
    let params = ParamSet::from_toml_str(ptext, Path::new("(built-in) params/default.toml"))
        .context("built-in parameter set")?;
    let file: ScenarioFile = toml::from_str(text).context("built-in default scenario")?;
    file.validate()
        .map_err(|e| anyhow::anyhow!("built-in default scenario: {e}"))?;
    Ok(Scenario {
        file,
        params,
        path: None,
    })
}
