//! Access to the virtual CAN interface for the `tests/vcan_*.rs` integration tests.
//!
//! The tests need a `vcan` interface that is up (CAN FD MTU 72). `hil/test` runs them through
//! `hil/vcan-test`, which provides one natively or inside a user-mode Linux kernel. The plain
//! `cargo test` run skips them, loudly, when there is no interface — except under `CI=true`,
//! where a missing interface is a failure: CI never passes with the CAN tests silently skipped.

use std::path::Path;

/// Environment variable naming the interface to use (default [`DEFAULT_IFACE`]).
pub const IFACE_ENV: &str = "AMB_HIL_VCAN_IFACE";
/// Interface used when [`IFACE_ENV`] is unset or empty.
pub const DEFAULT_IFACE: &str = "vcan0";
/// Set to `1` by `hil/test` for its native `cargo test` pass: the vcan tests run later, through
/// `hil/vcan-test`, so here they only print a note.
pub const DEFERRED_ENV: &str = "AMB_HIL_VCAN_DEFERRED";

/// `IFF_UP` from `<net/if.h>`.
const IFF_UP: u32 = 0x1;

/// The name of the CAN interface the test `test` should use, or `None` when it must skip.
///
/// * `AMB_HIL_VCAN_DEFERRED=1`: prints "deferred to hil/vcan-test" and returns `None`;
/// * the interface exists and is up: returns its name;
/// * otherwise, with `CI=true`: panics;
/// * otherwise: prints a loud `SKIPPED` line and returns `None`.
pub fn vcan_iface_or_skip(test: &str) -> Option<String> {
    if std::env::var(DEFERRED_ENV).is_ok_and(|v| v == "1") {
        note(&format!(
            "{test}: deferred to hil/vcan-test ({DEFERRED_ENV}=1)"
        ));
        return None;
    }
    let iface = iface_name();
    match iface_state(&iface) {
        IfaceState::Up => Some(iface),
        state => {
            let why = match state {
                IfaceState::Missing => format!("CAN interface {iface} does not exist"),
                _ => format!("CAN interface {iface} exists but is down"),
            };
            if std::env::var("CI").is_ok_and(|v| v == "true") {
                panic!(
                    "{test}: {why}; CI must run the CAN tests: run them through \
                     `hil/vcan-test -- <test binary>` (or `hil/test`)"
                );
            }
            note(&format!(
                "SKIPPED: {test}: {why}. Run the suite with `hil/test`, or this test with \
                 `hil/vcan-test -- <its test binary>`"
            ));
            None
        }
    }
}

/// Writes one line straight to the process's stderr: unlike `eprintln!`, libtest does not
/// capture it, so the note shows even for a passing test.
fn note(line: &str) {
    use std::io::Write;
    let _ = writeln!(std::io::stderr(), "{line}");
}

/// The interface name from [`IFACE_ENV`], or [`DEFAULT_IFACE`].
pub fn iface_name() -> String {
    match std::env::var(IFACE_ENV) {
        Ok(name) if !name.is_empty() => name,
        _ => DEFAULT_IFACE.to_owned(),
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum IfaceState {
    Missing,
    Down,
    Up,
}

/// Reads the interface flags from sysfs (no netlink, no extra dependency).
fn iface_state(iface: &str) -> IfaceState {
    let dir = Path::new("/sys/class/net").join(iface);
    if !dir.exists() {
        return IfaceState::Missing;
    }
    let flags = std::fs::read_to_string(dir.join("flags"))
        .ok()
        .and_then(|s| u32::from_str_radix(s.trim().trim_start_matches("0x"), 16).ok());
    match flags {
        Some(f) if f & IFF_UP != 0 => IfaceState::Up,
        _ => IfaceState::Down,
    }
}
