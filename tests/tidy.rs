//! Architecture invariants, checked rather than hoped for (see ARCHITECTURE.md):
//! the physics core (`src/rotor`, `src/plant`, `src/control`) imports no I/O, threads, clocks
//! or logging; every source file opens with a `//!` line saying what it is for; every path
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

/// Words that mean I/O, threads, wall clocks or logging in Rust source.
const FORBIDDEN_IN_CORE: [&str; 11] = [
    "socketcan",
    "tokio",
    "crossbeam",
    "std::fs",
    "std::net",
    "std::thread",
    "std::io",
    "Instant",
    "SystemTime",
    "tracing",
    "println!",
];

#[test]
fn physics_core_has_no_io() {
    for core in ["src/rotor", "src/plant", "src/control"] {
        let mut files = Vec::new();
        rust_files(Path::new(core), &mut files);
        assert!(!files.is_empty(), "{core} has no sources");
        for f in files {
            let text = std::fs::read_to_string(&f).unwrap();
            // Only code counts: skip comment lines.
            for (n, line) in text.lines().enumerate() {
                let code = line.trim_start();
                if code.starts_with("//") {
                    continue;
                }
                for word in FORBIDDEN_IN_CORE {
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
}

#[test]
fn every_source_file_says_what_it_is_for() {
    let mut files = Vec::new();
    rust_files(Path::new("src"), &mut files);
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
            "src/", "tests/", "hil/", "dbc/", "benches/", "systemd/", "tools/", ".ci/", "assets/",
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
