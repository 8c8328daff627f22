//! The real rig over serial (SPEC §10): byte transports, the rig emulator behind a
//! pseudo-terminal, the safety supervisor, the hardware control loop and its headless runs
//! (`rig_run`, behind `dtras rig`). The link codec is in
//! [`crate::link`]; estimators and controllers are the same ones the simulation runs.
//!
//! Must not: contain control maths or protocol parsing (those live in the core).

pub mod emulator;
pub mod hw_loop;
pub mod plant_channel;
#[cfg(all(unix, feature = "hardware"))]
pub mod pty_rig;
#[cfg(feature = "hardware")]
pub mod rig_run;
pub mod supervisor;
pub mod transport;
#[cfg(all(unix, feature = "hardware"))]
pub mod um7_pty;

pub use emulator::{EmulatorConfig, FaultInjection, RigEmulator};
pub use hw_loop::{
    HardwareLoop, HwCommand, HwLoopConfig, ImuSourceChoice, Um7Command, Um7CommandError,
    Um7CommandReport, Um7Status,
};
#[cfg(all(unix, feature = "hardware"))]
pub use pty_rig::PtyRig;
pub use supervisor::{ArmError, Supervisor, SupervisorState};
pub use transport::{MemoryTransport, Transport, TransportError};
#[cfg(all(unix, feature = "hardware"))]
pub use um7_pty::{Um7Pty, Um7View};
