//! The wgpu renderer (front tier, feature `app`): the 3D rig view and the fuzzy control-surface
//! view, drawn inside egui through an `egui_wgpu` paint callback, and the same views rendered
//! off-screen to an RGBA image.
//!
//! ```text
//! LoopRecord ──► RigPose ──► mesh::build_rig_scene ──► SceneFrame (vertices, camera) ─┐
//! FuzzySurface ──────────► surface::build_surface_scene ──────────────────────────────┤
//!                                                                                      ▼
//!   egui paint callback: prepare = draw the scene into our own MSAA colour + depth
//!   targets with egui's encoder; paint = blit the resolved texture into the callback rect
//! ```
//!
//! Embedding (one call per view, after [`register`] once at start-up):
//! `rig_view_ui(ui, &pose, &mut rig_state)` and `surface_view_ui(ui, &surface, op, &mut state)`.
//!
//! Must not: own widgets beyond the two views, run the simulation, or read files other than
//! what a caller hands in.

pub mod camera;
mod gpu;
pub mod hud;
pub mod mesh;
pub mod offscreen;
pub mod pose;
pub mod publication;
pub mod rig_view;
pub mod surface;

pub use camera::OrbitCamera;
pub use gpu::{register, register_with_egui_msaa};
pub use offscreen::OffscreenRenderer;
pub use pose::{RigPose, RigTrail};
pub use rig_view::{rig_view_options_ui, rig_view_ui, RigViewOptions, RigViewState};
pub use surface::{
    surface_view_ui, FuzzySurface, OperatingPoint, SurfaceMode, SurfaceMotor, SurfaceViewState,
};

/// Errors of the renderer.
#[derive(Debug, thiserror::Error)]
pub enum RenderError {
    /// No wgpu adapter could be created (no GPU and no software renderer installed).
    #[error(
        "no usable graphics adapter: {reason} (install a software renderer: Debian packages \
         mesa-vulkan-drivers, or libegl1 libegl-mesa0 libgl1-mesa-dri for GL)"
    )]
    NoAdapter {
        /// What wgpu reported.
        reason: String,
    },
    /// Waiting for the GPU failed.
    #[error("GPU wait failed: {reason}")]
    Gpu {
        /// What wgpu reported.
        reason: String,
    },
    /// The requested image size is unusable.
    #[error("image size {width}×{height} px is outside 1…{max} px")]
    BadSize {
        /// Requested width [px].
        width: u32,
        /// Requested height [px].
        height: u32,
        /// Largest side the device supports [px].
        max: u32,
    },
    /// A rule table or surface grid is malformed.
    #[error("surface data: {reason}")]
    Surface {
        /// What is wrong.
        reason: String,
    },
}
