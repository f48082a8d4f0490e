//! The emulator layer of amb-hil: the loop that plays the rotor for a controller on a bus.
//!
//! The real-time loop and its pacing ([`runtime`]), the supervision of the controller
//! ([`supervision`]), fault injection ([`faults`]), the telemetry columns and their writer,
//! the simulated controller, operator commands, the service host, and the [`session`] that
//! wires every run. It knows no command line and prints nothing to stdout.

pub mod faults;
pub mod panel;
pub mod runtime;
pub mod session;
pub mod supervision;
pub mod telemetry;

pub use amb_rig::{Error, Result};
