//! Open and save dialogs for the app's files (scenarios, parameter files, recordings,
//! CSV trajectories and tables, exported views), and the recent files of each kind.
//!
//! The dialogs are egui_file's: drawn by egui itself, so they work the same in the window,
//! under Xvfb and in the headless tests (a native dialog through rfd needs a desktop portal
//! or GTK, which neither CI nor a bare Xvfb has). Each dialog starts in the folder of the
//! kind's most recent file and shows only that kind's files (folders always).
//!
//! Must not: open or write the files themselves (the session does), or know the panels.

use egui_file::FileDialog;
use std::path::{Path, PathBuf};

/// Most recent files remembered per kind.
pub const RECENT_PER_KIND: usize = 8;

/// What a dialog picks.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
pub enum FileKind {
    /// A scenario (`.toml`).
    Scenario,
    /// A parameter file (`.toml`).
    Params,
    /// A recorded session (a folder).
    Recording,
    /// A reference trajectory (`t_s,value_deg` CSV).
    TrajectoryCsv,
    /// A table of static tests (thrust or pitch-vs-PWM CSV).
    TableCsv,
    /// A CSV written by the app (run or view export).
    ExportCsv,
    /// An image written by the app (`.png` or `.svg`).
    ExportImage,
}

impl FileKind {
    /// File-name extensions shown (lower case); empty for a folder.
    pub fn extensions(self) -> &'static [&'static str] {
        match self {
            Self::Scenario | Self::Params => &["toml"],
            Self::Recording => &[],
            Self::TrajectoryCsv | Self::TableCsv | Self::ExportCsv => &["csv"],
            Self::ExportImage => &["png", "svg"],
        }
    }

    /// Whether the dialog picks a folder.
    pub fn is_folder(self) -> bool {
        self == Self::Recording
    }

    /// Plural noun for menus ("Scenarios").
    pub fn plural(self) -> &'static str {
        match self {
            Self::Scenario => "Scenarios",
            Self::Params => "Parameter files",
            Self::Recording => "Recordings",
            Self::TrajectoryCsv => "Trajectory CSVs",
            Self::TableCsv => "Static-test tables",
            Self::ExportCsv => "Exported CSVs",
            Self::ExportImage => "Exported images",
        }
    }

    /// Whether `path` is a file of this kind (by extension; folders for recordings).
    pub fn accepts(self, path: &Path) -> bool {
        if self.is_folder() {
            return true;
        }
        let ext = path
            .extension()
            .map(|e| e.to_string_lossy().to_ascii_lowercase())
            .unwrap_or_default();
        self.extensions().iter().any(|x| *x == ext)
    }
}

/// Open an existing file or write a new one.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mode {
    /// Pick an existing file (or folder).
    Open,
    /// Name a file to write.
    Save,
}

/// Recently used files, newest first, per kind (remembered between runs).
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default)]
pub struct RecentFiles {
    lists: Vec<(FileKind, Vec<PathBuf>)>,
}

impl RecentFiles {
    /// The files of one kind, newest first.
    pub fn of(&self, kind: FileKind) -> &[PathBuf] {
        self.lists
            .iter()
            .find(|(k, _)| *k == kind)
            .map_or(&[], |(_, v)| v.as_slice())
    }

    /// Put `path` first in its kind's list (once), keeping at most [`RECENT_PER_KIND`].
    pub fn push(&mut self, kind: FileKind, path: &Path) {
        let i = match self.lists.iter().position(|(k, _)| *k == kind) {
            Some(i) => i,
            None => {
                self.lists.push((kind, Vec::new()));
                self.lists.len() - 1
            }
        };
        let list = &mut self.lists[i].1;
        list.retain(|q| q != path);
        list.insert(0, path.to_path_buf());
        list.truncate(RECENT_PER_KIND);
    }

    /// Forget `path` (it could not be opened).
    pub fn remove(&mut self, kind: FileKind, path: &Path) {
        if let Some((_, list)) = self.lists.iter_mut().find(|(k, _)| *k == kind) {
            list.retain(|q| q != path);
        }
    }
}

/// One dialog slot: at most one dialog open at a time, tagged with what its path is for.
pub struct FilePicker<P> {
    open: Option<(FileDialog, P, FileKind, Mode)>,
}

impl<P> std::fmt::Debug for FilePicker<P> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("FilePicker")
            .field("open", &self.open.as_ref().map(|(_, _, k, m)| (k, m)))
            .finish()
    }
}

impl<P> Default for FilePicker<P> {
    fn default() -> Self {
        Self { open: None }
    }
}

impl<P: Copy> FilePicker<P> {
    /// Open a dialog for `purpose`, in the folder of `start` (a file or folder; else the
    /// working folder), with `start`'s file name filled in when saving.
    pub fn open(
        &mut self,
        purpose: P,
        kind: FileKind,
        mode: Mode,
        title: &str,
        start: Option<&Path>,
    ) {
        let mut d = match (kind.is_folder(), mode) {
            (true, _) => FileDialog::select_folder(),
            (false, Mode::Open) => FileDialog::open_file(),
            (false, Mode::Save) => FileDialog::save_file(),
        };
        if let Some(s) = start {
            let folder = if s.is_dir() && !kind.is_folder() {
                Some(s.to_path_buf())
            } else {
                s.parent()
                    .filter(|p| !p.as_os_str().is_empty() && p.is_dir())
                    .map(Path::to_path_buf)
            };
            if let Some(f) = folder {
                d = d.initial_path(f);
            }
            if mode == Mode::Save {
                if let Some(name) = s.file_name().filter(|_| !s.is_dir()) {
                    d = d.default_filename(name.to_string_lossy().into_owned());
                }
            }
        }
        if !kind.is_folder() {
            d = d.show_files_filter(Box::new(move |p: &Path| kind.accepts(p)));
        }
        let mut d = d
            .title(title)
            .id(egui::Id::unique(("dtras_file_dialog", title)))
            .default_size(egui::vec2(620.0, 460.0))
            .show_rename(false)
            .keep_on_top(true);
        d.open();
        self.open = Some((d, purpose, kind, mode));
    }

    /// Whether a dialog is open.
    pub fn is_open(&self) -> bool {
        self.open.is_some()
    }

    /// Draw the open dialog; the picked path (once, with its purpose) when the user
    /// confirms. A save without the kind's extension gets its first one.
    pub fn show(&mut self, ctx: &egui::Context) -> Option<(P, PathBuf)> {
        let (d, purpose, kind, mode) = self.open.as_mut()?;
        d.show(ctx);
        if d.selected() {
            let picked = d.path().map(Path::to_path_buf);
            let (purpose, kind, mode) = (*purpose, *kind, *mode);
            self.open = None;
            let mut path = picked?;
            if mode == Mode::Save && !kind.accepts(&path) {
                if let Some(ext) = kind.extensions().first() {
                    let mut s = path.into_os_string();
                    s.push(".");
                    s.push(ext);
                    path = PathBuf::from(s);
                }
            }
            return Some((purpose, path));
        }
        if matches!(
            d.state(),
            egui_file::State::Cancelled | egui_file::State::Closed
        ) {
            self.open = None;
        }
        None
    }
}

/// A "Browse…" button beside a typed path: opens `picker` for `purpose` starting at the
/// typed path (or the kind's most recent file).
#[allow(clippy::too_many_arguments)]
pub fn browse_button<P: Copy>(
    ui: &mut egui::Ui,
    picker: &mut FilePicker<P>,
    purpose: P,
    kind: FileKind,
    mode: Mode,
    title: &str,
    typed: &str,
    recent: &RecentFiles,
) {
    if ui
        .button("Browse…")
        .on_hover_text(format!("{title}: choose in a file dialog"))
        .clicked()
    {
        let typed = PathBuf::from(typed.trim());
        let start = if typed.as_os_str().is_empty() {
            recent.of(kind).first().cloned()
        } else {
            Some(typed)
        };
        picker.open(purpose, kind, mode, title, start.as_deref());
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn recent_files_are_per_kind_newest_first_without_repeats_and_bounded() {
        let mut r = RecentFiles::default();
        r.push(FileKind::Scenario, Path::new("a.toml"));
        r.push(FileKind::Params, Path::new("p.toml"));
        r.push(FileKind::Scenario, Path::new("b.toml"));
        r.push(FileKind::Scenario, Path::new("a.toml"));
        assert_eq!(
            r.of(FileKind::Scenario),
            &[PathBuf::from("a.toml"), PathBuf::from("b.toml")]
        );
        assert_eq!(r.of(FileKind::Params), &[PathBuf::from("p.toml")]);
        assert!(r.of(FileKind::Recording).is_empty());
        for i in 0..20 {
            r.push(FileKind::Recording, Path::new(&format!("rec{i}")));
        }
        assert_eq!(r.of(FileKind::Recording).len(), RECENT_PER_KIND);
        assert_eq!(r.of(FileKind::Recording)[0], PathBuf::from("rec19"));
        r.remove(FileKind::Scenario, Path::new("a.toml"));
        assert_eq!(r.of(FileKind::Scenario), &[PathBuf::from("b.toml")]);
    }

    #[test]
    fn kinds_accept_their_extensions_only() {
        assert!(FileKind::Scenario.accepts(Path::new("x/default.TOML")));
        assert!(!FileKind::Scenario.accepts(Path::new("x/run.csv")));
        assert!(FileKind::ExportImage.accepts(Path::new("v.svg")));
        assert!(FileKind::ExportImage.accepts(Path::new("v.png")));
        assert!(!FileKind::TrajectoryCsv.accepts(Path::new("t")));
        assert!(FileKind::Recording.accepts(Path::new("recordings/run-1")));
    }
}
