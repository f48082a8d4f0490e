//! Running the `amb-hil` binary from the CLI tests, and their scratch folders.

use std::path::PathBuf;
use std::process::Command;

/// `amb-hil ARGS…` without `-q`, as [`amb`]: the lines for people on stdout too.
pub fn amb_lines(args: &[&str]) -> (i32, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_amb-hil"))
        .args(args)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .unwrap();
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

/// `amb-hil -q ARGS` in the crate's folder: (exit code, stdout, stderr); -1 for a signal.
pub fn amb(args: &[&str]) -> (i32, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_amb-hil"))
        .arg("-q")
        .args(args)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .unwrap();
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

/// `--set` overrides that make any run of `hil/rsm.toml` diverge within a few hundred
/// steps: a linear bearing far too stiff for one substep. The rig's dead space on the command
/// eats the small noise-driven currents and holds the rotor exactly at rest, where nothing
/// can diverge: the explicit instability needs them to seed it, so it goes too.
pub const DIVERGING_OVERRIDES: [&str; 8] = [
    "--set",
    "bearing[0].type=\"linear\"",
    "--set",
    "bearing[0].stiffness=1e11",
    "--set",
    "loop.substeps=1",
    "--set",
    "amplifier.input_dead_zone=0.0",
];

/// An empty folder `amb-hil-PREFIX-PID-NAME` in the temporary directory (emptied if there).
pub fn fresh_dir(prefix: &str, name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("amb-hil-{prefix}-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}
