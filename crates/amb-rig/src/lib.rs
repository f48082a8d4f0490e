//! The rig layer of amb-hil: what the files say. Rig files (`[rotor]`, `[[bearing]]`, `[can]`,
//! `[controller]`, …) and their overrides, scenario files and their fault specs, the ISO
//! 14839-2 zones, and the assembly of the plant and the built-in controller from a rig.
//!
//! It owns the shell's error type ([`Error`]): every error a user can cause from here up is
//! one line naming the file, the line and the key, or the override that caused it. It opens no
//! socket, starts no thread and runs no loop.

pub mod assembly;
pub mod builtin;
pub mod config;
pub mod error;
pub mod expect;
pub mod fault_spec;
pub mod scenario;
pub mod zones;

pub use config::{load_rig, Rig};
pub use error::{Error, Result};
pub use scenario::Scenario;
