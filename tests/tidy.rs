//! Architecture invariants, checked rather than hoped for (see ARCHITECTURE.md):
//! the physics core (the crate `crates/amb-core`) depends on no I/O crate and uses no OS
//! service; every source file opens with a `//!` line saying what it is for; every path
//! that ARCHITECTURE.md names exists.

use std::path::{Path, PathBuf};

fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    for entry in std::fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        if path.is_dir() {
            rust_files(&path, out);
        } else if path.extension().is_some_and(|e| e == "rs") {
            out.push(path);
        }
    }
}

/// Crates that mean I/O, threads, async, CAN, logging or pictures: none may reach the core.
const FORBIDDEN_IN_CORE: [&str; 12] = [
    "tokio",
    "socketcan",
    "crossbeam-channel",
    "tracing",
    "tracing-subscriber",
    "plotters",
    "libc",
    "can-dbc",
    "toml",
    "serde_json",
    "clap",
    "rustfft",
];

/// The layering is the compiler's: `amb-core` is its own crate, so it cannot name the shell.
/// What it may not do is pull an I/O crate in; `cargo tree` shows every crate that reaches it
/// (the rust-analyzer way of guarding a layer).
#[test]
fn physics_core_depends_on_no_io_crate() {
    let out = std::process::Command::new(env!("CARGO"))
        .args([
            "tree",
            "--offline",
            "-p",
            "amb-core",
            "-e",
            "normal",
            "--prefix",
            "none",
        ])
        .args(["--format", "{p}"])
        .output()
        .expect("cargo tree runs");
    assert!(
        out.status.success(),
        "cargo tree failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let tree = String::from_utf8(out.stdout).unwrap();
    let crates: Vec<&str> = tree
        .lines()
        .filter_map(|l| l.split_whitespace().next())
        .collect();
    assert!(
        crates.contains(&"amb-core") && crates.contains(&"nalgebra"),
        "{tree}"
    );
    for c in FORBIDDEN_IN_CORE {
        assert!(
            !crates.contains(&c),
            "the physics core depends on `{c}`:\n{tree}"
        );
    }
}

/// Inside the core, no source reaches for the operating system through `std` either.
#[test]
fn physics_core_sources_use_no_os_service() {
    const OS: [&str; 7] = [
        "std::fs",
        "std::net",
        "std::thread",
        "std::io",
        "std::time",
        "std::sync",
        "println!",
    ];
    let mut files = Vec::new();
    rust_files(Path::new("crates/amb-core/src"), &mut files);
    assert!(files.len() > 10, "crates/amb-core/src has too few sources");
    for f in files {
        let text = std::fs::read_to_string(&f).unwrap();
        for (n, line) in text.lines().enumerate() {
            let code = line.trim_start();
            if code.starts_with("//") {
                continue;
            }
            for word in OS {
                assert!(
                    !code.contains(word),
                    "{}:{}: the physics core uses `{word}`",
                    f.display(),
                    n + 1
                );
            }
        }
    }
}

#[test]
fn every_source_file_says_what_it_is_for() {
    let mut files = Vec::new();
    rust_files(Path::new("src"), &mut files);
    rust_files(Path::new("crates/amb-core/src"), &mut files);
    rust_files(Path::new("tests"), &mut files);
    rust_files(Path::new("benches"), &mut files);
    for f in files {
        let text = std::fs::read_to_string(&f).unwrap();
        assert!(
            text.starts_with("//!"),
            "{} does not start with a `//!` purpose line",
            f.display()
        );
    }
}

#[test]
fn architecture_names_only_paths_that_exist() {
    let text = std::fs::read_to_string("ARCHITECTURE.md").unwrap();
    let mut checked = 0;
    for piece in text.split('`').skip(1).step_by(2) {
        let looks_like_path = [
            "src/", "crates/", "tests/", "hil/", "dbc/", "benches/", "systemd/", "tools/", ".ci/",
            "assets/",
        ]
        .iter()
        .any(|p| piece.starts_with(p))
            && !piece.contains(' ')
            && !piece.contains('*')
            && !piece.contains('<');
        if looks_like_path {
            let path = piece.trim_end_matches(['/', ':', ',', '.']);
            assert!(
                Path::new(path).exists(),
                "ARCHITECTURE.md names `{piece}`, which does not exist"
            );
            checked += 1;
        }
    }
    assert!(
        checked > 20,
        "only {checked} paths found: is the code map still there?"
    );
}
