//! The Python `cantools` that later tests use to check candump logs and DBC files is installed
//! (by `hil/setup`) and runs, through the interpreter named by `AMB_HIL_PYTHON`.

mod common;

use std::process::Command;

#[test]
fn cantools_runs_from_the_project_venv() {
    let Some(python) = common::tools::python_or_skip("tools_cantools") else {
        return;
    };
    let out = Command::new(&python)
        .args(["-m", "cantools", "--version"])
        .output()
        .unwrap_or_else(|e| panic!("running {} -m cantools: {e}", python.display()));
    assert!(
        out.status.success(),
        "{} -m cantools --version failed: {}",
        python.display(),
        String::from_utf8_lossy(&out.stderr)
    );
    let version = String::from_utf8_lossy(&out.stdout);
    assert!(
        version
            .trim()
            .chars()
            .next()
            .is_some_and(|c| c.is_ascii_digit()),
        "unexpected cantools --version output: {version:?}"
    );
}
