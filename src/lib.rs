//! amb-hil: a real-time hardware-in-the-loop emulator of a flexible rotor on active magnetic
//! bearings (AMB), exchanging frames with AMB controllers over Linux SocketCAN.
//!
//! Two layers with one direction of dependency (see `ARCHITECTURE.md`):
//!
//! * the **physics core** — the crate `amb-core` (rotor model, plant step, built-in
//!   controller) — pure computation, no I/O, re-exported here as [`rotor`], [`plant`] and
//!   [`control`];
//! * the **I/O shell** — this crate: rig files, CLI, CAN codec, transport and real-time
//!   runtime — which uses the core; the compiler keeps the core from using it.

pub mod bench;
pub mod can;
pub mod cli;
pub mod commission;
pub mod config;
pub mod error;
pub mod faults;
pub mod plot;
pub mod progress;
pub mod runtime;
pub mod sim;
pub mod stability;
pub mod supervision;
pub mod telemetry;

pub use amb_core::{control, plant, rotor, ModelError};
pub use error::{Error, Result};
