//! The panel seam: every tool panel of the side bar is one type behind [`Panel`], in its own
//! file under `panels/`; adding a panel is one line in [`super::panels::all`].
//!
//! Must not: hold a reference to the loop or the simulation; panels change the session only
//! through [`Session`]'s validating methods.

use super::session::Session;

/// A tool panel shown as a tab of the side bar.
pub trait Panel {
    /// Tab label; also the key of the remembered tab.
    fn name(&self) -> &'static str;
    /// Draw the panel and apply what the user changed.
    fn ui(&mut self, ui: &mut egui::Ui, session: &mut Session);
}
