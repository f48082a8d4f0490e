//! The studies of amb-hil: what is learnt from runs. Offline simulation and sweeps
//! ([`sim`]), the paper's case study, rehearsals of fault scenarios, commissioning to ISO
//! 14839 ([`commission`]), stability maps and controller design ([`stability`]), benchmarks
//! ([`bench`]), the pictures ([`plot`]) and progress display ([`progress`]). Runs over a bus go
//! through `amb_emu::session`; nothing here knows the command line.

pub mod bench;
pub mod case_study;
pub mod check;
pub mod commission;
pub mod demo;
pub mod expect;
pub mod json;
pub mod junit;
pub mod plot;
pub mod progress;
pub mod rehearse;
pub mod sim;
pub mod stability;
pub mod words;

pub use amb_rig::{Error, Result};
