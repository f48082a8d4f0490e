//! Architecture invariants, checked rather than hoped for (see ARCHITECTURE.md): the crates
//! are layers whose workspace dependencies point one way, as ARCHITECTURE.md's crate table
//! says; only the binary knows clap and tracing-subscriber; the physics core (the crate
//! `crates/amb-core`) depends on no I/O crate and uses no OS service; the command line is
//! thin and named nowhere else; the emulator is built in one place, the session; every source
//! file opens with a `//!` line saying what it is for; every path that ARCHITECTURE.md names
//! exists, and the file stays short.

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
    rust_files(Path::new("crates"), &mut files);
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

/// The layers, lowest first: each crate and the workspace crates it may depend on (normal
/// dependencies). ARCHITECTURE.md's crate table says the same (checked below).
const LAYERS: [(&str, &[&str]); 7] = [
    ("amb-core", &[]),
    ("amb-can", &["amb-core"]),
    ("amb-rig", &["amb-core", "amb-can"]),
    ("amb-emu", &["amb-core", "amb-can", "amb-rig"]),
    (
        "amb-studies",
        &["amb-core", "amb-can", "amb-rig", "amb-emu"],
    ),
    ("amb-fmu", &["amb-core", "amb-rig"]),
    (
        "amb-hil",
        &[
            "amb-core",
            "amb-can",
            "amb-rig",
            "amb-emu",
            "amb-studies",
            "amb-fmu",
        ],
    ),
];

/// Crates only the binary may use: the command line and the log output's set-up.
const BINARY_ONLY: [&str; 2] = ["clap", "tracing-subscriber"];

/// Each workspace package's normal dependencies, from `cargo metadata`.
fn workspace_dependencies() -> Vec<(String, Vec<String>)> {
    let out = std::process::Command::new(env!("CARGO"))
        .args([
            "metadata",
            "--offline",
            "--no-deps",
            "--format-version",
            "1",
        ])
        .output()
        .expect("cargo metadata runs");
    assert!(
        out.status.success(),
        "cargo metadata failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let doc: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    doc["packages"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| {
            let deps = p["dependencies"]
                .as_array()
                .unwrap()
                .iter()
                .filter(|d| d["kind"].is_null())
                .map(|d| d["name"].as_str().unwrap().to_string())
                .collect();
            (p["name"].as_str().unwrap().to_string(), deps)
        })
        .collect()
}

/// The shell is layered as the core is: a crate depends only on the crates below it (the
/// compiler then refuses any import upwards), and only the binary knows clap and
/// tracing-subscriber.
#[test]
fn crates_depend_only_on_the_layers_below() {
    let packages = workspace_dependencies();
    let names: Vec<&str> = packages.iter().map(|(n, _)| n.as_str()).collect();
    for (name, _) in LAYERS {
        assert!(
            names.contains(&name),
            "no workspace crate {name}: {names:?}"
        );
    }
    for (name, deps) in &packages {
        let allowed = LAYERS
            .iter()
            .find(|(n, _)| n == name)
            .unwrap_or_else(|| panic!("crate {name} is not in the LAYERS table"))
            .1;
        for d in deps.iter().filter(|d| d.starts_with("amb-")) {
            assert!(
                allowed.contains(&d.as_str()),
                "{name} depends on {d}; its layer allows {allowed:?}"
            );
        }
        if name != "amb-hil" {
            for d in BINARY_ONLY {
                assert!(
                    !deps.iter().any(|x| x == d),
                    "{name} depends on {d}: only the binary (amb-hil) may"
                );
            }
        }
    }
}

/// ARCHITECTURE.md's crate table (`| crate | may use | … |`) is the table above.
#[test]
fn architecture_states_the_layers_that_are_checked() {
    let text = std::fs::read_to_string("ARCHITECTURE.md").unwrap();
    let mut rows = Vec::new();
    for line in text.lines() {
        let cells: Vec<&str> = line.split('|').map(str::trim).collect();
        if cells.len() > 3 && cells[1].starts_with("`amb-") {
            let name = cells[1].trim_matches('`').to_string();
            let uses: Vec<String> = cells[2]
                .split(',')
                .map(|c| c.trim().trim_matches('`').to_string())
                .filter(|c| !c.is_empty() && c != "—")
                .collect();
            rows.push((name, uses));
        }
    }
    let expected: Vec<(String, Vec<String>)> = LAYERS
        .iter()
        .map(|(n, d)| (n.to_string(), d.iter().map(|s| s.to_string()).collect()))
        .collect();
    assert_eq!(rows, expected, "ARCHITECTURE.md's crate table");
}

/// ARCHITECTURE.md is for reading in ten minutes: detail goes into module docs.
#[test]
fn architecture_stays_short() {
    let n = std::fs::metadata("ARCHITECTURE.md").unwrap().len();
    assert!(n <= 15_000, "ARCHITECTURE.md is {n} bytes; at most 15000");
}

/// The command line only parses, calls one library function and prints: it stays small,
/// and nothing below the binary names it.
#[test]
fn the_command_line_is_thin_and_named_nowhere_else() {
    let mut cli = Vec::new();
    rust_files(Path::new("src"), &mut cli);
    let lines: usize = cli
        .iter()
        .map(|f| std::fs::read_to_string(f).unwrap().lines().count())
        .sum();
    assert!(
        lines <= 2000,
        "the command line (src/) is {lines} lines; at most 2000"
    );
    let mut below = Vec::new();
    rust_files(Path::new("crates"), &mut below);
    for f in below {
        let text = std::fs::read_to_string(&f).unwrap();
        for (n, line) in text.lines().enumerate() {
            let code = line.trim_start();
            let prints = code.contains("stdout()")
                || code.replace("eprintln!", "").contains("println!")
                || code.replace("eprint!", "").contains("print!(");
            assert!(
                code.starts_with("//") || (!code.contains("cli::") && !prints),
                "{}:{}: below the binary, a library names the command line or prints to \
                 stdout",
                f.display(),
                n + 1
            );
        }
    }
}

/// One wiring of a run: the emulator is built by the session and nowhere else in the
/// sources (tests of the loop itself build it directly).
#[test]
fn the_emulator_is_built_only_by_the_session() {
    let mut files = Vec::new();
    rust_files(Path::new("src"), &mut files);
    rust_files(Path::new("crates"), &mut files);
    let sites: Vec<String> = files
        .iter()
        .flat_map(|f| {
            let text = std::fs::read_to_string(f).unwrap();
            text.lines()
                .enumerate()
                .filter(|(_, l)| l.contains("Emulator::new(") && !l.trim_start().starts_with("//"))
                .map(|(n, _)| format!("{}:{}", f.display(), n + 1))
                .collect::<Vec<_>>()
        })
        .collect();
    assert_eq!(
        sites.len(),
        1,
        "Emulator::new( outside the session: {sites:?}"
    );
    assert!(
        sites[0].starts_with("crates/amb-emu/src/session.rs"),
        "{sites:?}"
    );
}
