//! amb-core: the physics core of amb-hil — the rotor model, one step of the rotor on its
//! bearings with the paper's inner-damping algorithm, and the built-in AMB controller.
//!
//! Pure computation: no I/O, no threads, no clocks, no logging, and no allocation inside
//! [`plant::Plant::step`] or [`control::Controller::update`]. Everything is built and validated
//! once, at start-up, and errors are [`ModelError`]s. The I/O shell (`amb-hil`) depends on
//! this crate; this crate depends on numerics only, which the compiler enforces.
//!
//! The core uses `std` only for `f64` math (`sin`, `sqrt`, …) and `Vec`/`Box`; a `no_std` +
//! `alloc` build would swap those for `libm` and `alloc` and keep every other line.

pub mod control;
pub mod error;
pub mod plant;
pub mod rotor;

pub use error::{ModelError, Result};
