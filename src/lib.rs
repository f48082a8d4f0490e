//! amb-hil: a real-time hardware-in-the-loop emulator of a flexible rotor on active magnetic
//! bearings (AMB), exchanging frames with AMB controllers over Linux SocketCAN.
//!
//! The crate is split in two layers with one direction of dependency (see `ARCHITECTURE.md`):
//!
//! * the **physics core** — the rotor model and the plant step — pure computation, no I/O;
//! * the **I/O shell** — rig files, CLI, CAN codec, transport and real-time runtime — which may
//!   use the core, never the reverse.

pub mod bench;
pub mod can;
pub mod cli;
pub mod config;
pub mod control;
pub mod error;
pub mod plant;
pub mod plot;
pub mod rotor;
pub mod runtime;
pub mod sim;

pub use error::{Error, Result};
