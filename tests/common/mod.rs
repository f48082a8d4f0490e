//! Helpers shared by the integration tests. Each test file includes this with `mod common;`
//! and uses only what it needs, hence the `dead_code` allowance.
#![allow(dead_code)]

pub mod cli;
pub mod http;
pub mod notify;
pub mod readme;
pub mod rig;
pub mod tools;
pub mod vcan;
