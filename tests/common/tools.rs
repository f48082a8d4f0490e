//! External tools the tests run for real, installed by `hil/setup`.

use std::path::PathBuf;

/// Environment variable with the Python interpreter of the project venv that has `cantools`
/// (`hil/test` sets it to `$CACHE/venv/bin/python`).
pub const PYTHON_ENV: &str = "AMB_HIL_PYTHON";

/// The venv's Python: `AMB_HIL_PYTHON`, else `hil/setup`'s default location if it exists.
/// `None` (with a loud `SKIPPED` line) when there is none, except under `CI=true`, where it
/// panics.
pub fn python_or_skip(test: &str) -> Option<PathBuf> {
    let path = match std::env::var_os(PYTHON_ENV) {
        Some(p) if !p.is_empty() => Some(PathBuf::from(p)),
        _ => default_venv_python(),
    };
    match path {
        Some(p) if p.exists() => Some(p),
        other => {
            let why = match other {
                Some(p) => format!("{PYTHON_ENV} names {}, which does not exist", p.display()),
                None => format!("{PYTHON_ENV} is not set and there is no venv from hil/setup"),
            };
            if std::env::var("CI").is_ok_and(|v| v == "true") {
                panic!("{test}: {why}; run `hil/setup` (or the whole suite with `hil/test`)");
            }
            use std::io::Write;
            let _ = writeln!(
                std::io::stderr(),
                "SKIPPED: {test}: {why}. Run `hil/setup`, or the suite with `hil/test`"
            );
            None
        }
    }
}

/// `$AMB_HIL_CACHE/venv/bin/python`, else `${XDG_CACHE_HOME:-$HOME/.cache}/amb-hil/venv/...`.
fn default_venv_python() -> Option<PathBuf> {
    let cache = match std::env::var_os("AMB_HIL_CACHE") {
        Some(c) if !c.is_empty() => PathBuf::from(c),
        _ => match std::env::var_os("XDG_CACHE_HOME") {
            Some(x) if !x.is_empty() => PathBuf::from(x).join("amb-hil"),
            _ => PathBuf::from(std::env::var_os("HOME")?).join(".cache/amb-hil"),
        },
    };
    let python = cache.join("venv/bin/python");
    python.exists().then_some(python)
}

/// Runs `python -m cantools decode --single-line DBC` on a candump `log` and returns its
/// standard output; panics (with cantools' stderr) if it fails.
pub fn cantools_decode(python: &std::path::Path, dbc: &std::path::Path, log: &[u8]) -> String {
    use std::io::Write;
    use std::process::{Command, Stdio};
    let mut child = Command::new(python)
        .args(["-m", "cantools", "decode", "--single-line"])
        .arg(dbc)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap_or_else(|e| panic!("run {}: {e}", python.display()));
    child.stdin.take().unwrap().write_all(log).unwrap();
    let out = child.wait_with_output().unwrap();
    assert!(
        out.status.success(),
        "cantools decode: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).into_owned()
}

/// Validates a JUnit report against `tests/data/junit.xsd` with `xmllint --schema` (Debian's
/// libxml2-utils, installed by `hil/setup`); a missing xmllint is a loud skip, a failure under
/// `CI=true`.
pub fn validate_junit(xml: &std::path::Path) {
    use std::process::Command;
    if Command::new("xmllint").arg("--version").output().is_err() {
        assert!(
            !std::env::var("CI").is_ok_and(|v| v == "true"),
            "xmllint is missing: run hil/setup (Debian package libxml2-utils)"
        );
        eprintln!("SKIPPED: the JUnit schema check: xmllint is missing; run hil/setup");
        return;
    }
    let xsd = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/junit.xsd");
    let o = Command::new("xmllint")
        .args(["--noout", "--schema"])
        .arg(xsd)
        .arg(xml)
        .output()
        .unwrap();
    assert!(
        o.status.success(),
        "xmllint {}: {}",
        xml.display(),
        String::from_utf8_lossy(&o.stderr)
    );
}
