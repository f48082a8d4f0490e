//! `amb-hil simulate` and the numeric flags of the offline commands through the binary: a
//! diverged plant is exit 1 with one line (as `run`), an override's error names the override
//! (exit 2), every flag number is range-checked (exit 2, one line naming the flag and unit).

mod common;

use common::cli::amb;

use std::path::{Path, PathBuf};

fn tmp(name: &str) -> PathBuf {
    common::cli::fresh_dir("cli-sim", name)
}

fn short_scenario(dir: &Path, extra: &str) -> PathBuf {
    let p = dir.join("short.toml");
    std::fs::write(
        &p,
        format!(
            "[scenario]\nname = \"short\"\nduration_s = 0.05\n[speed]\nstart_hz = 0.0\n{extra}"
        ),
    )
    .unwrap();
    p
}

/// A non-finite plant state ends `simulate` with exit 1 and one error line; the outputs up
/// to the fault are written.
#[test]
fn a_diverged_plant_is_exit_1() {
    let dir = tmp("diverged");
    let sc = short_scenario(&dir, "");
    let out = dir.join("out");
    let mut args = vec![
        "simulate",
        "--rig",
        "hil/rsm.toml",
        "--scenario",
        sc.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--no-plots",
    ];
    args.extend(common::cli::DIVERGING_OVERRIDES);
    let (code, stdout, stderr) = amb(&args);
    assert_eq!(code, 1, "{stdout}{stderr}");
    let errors: Vec<&str> = stderr.lines().filter(|l| l.contains("error")).collect();
    assert_eq!(errors.len(), 1, "{stderr}");
    assert!(errors[0].contains("plant state is not finite"), "{stderr}");
    let summary = std::fs::read_to_string(out.join("summary.json")).unwrap();
    assert!(summary.contains("not finite"), "{summary}");
    // The same run with a harmless stiffness succeeds.
    let (code, stdout, stderr) = amb(&[
        "simulate",
        "--rig",
        "hil/rsm.toml",
        "--scenario",
        sc.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--no-plots",
    ]);
    assert_eq!(code, 0, "{stdout}{stderr}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// Errors of overrides name the override — the flag, or the scenario's line — never a line
/// of hil/rsm.toml; exit 2, one line.
#[test]
fn override_errors_through_the_binary() {
    let dir = tmp("overrides");
    let sc = short_scenario(&dir, "\n[set]\n\"inner_damping.chi\" = 0.1\n");
    let out = dir.join("out");
    let o = out.to_str().unwrap();
    for (scenario, set, needle) in [
        (
            "hil/scenarios/constant-10hz.toml",
            Some("inner_damping.log_decrament=0.1"),
            "amb-hil: error: --set inner_damping.log_decrament=0.1: unknown field `log_decrament`",
        ),
        (
            sc.to_str().unwrap(),
            None,
            "short.toml:8: set.\"inner_damping.chi\": give log_decrement, or chi and alpha",
        ),
    ] {
        let mut a = vec![
            "simulate",
            "--rig",
            "hil/rsm.toml",
            "--scenario",
            scenario,
            "--out",
            o,
        ];
        if let Some(s) = set {
            a.extend(["--set", s]);
        }
        let (code, _, err) = amb(&a);
        assert_eq!(code, 2, "{err}");
        assert_eq!(err.trim_end().lines().count(), 1, "{err}");
        assert!(err.contains(needle), "{err}");
        assert!(!err.contains("rsm.toml"), "{err}");
    }
    // `check --scenario` finds the same error without running anything.
    let (code, _, err) = amb(&[
        "check",
        "--rig",
        "hil/rsm.toml",
        "--scenario",
        sc.to_str().unwrap(),
    ]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("set.\"inner_damping.chi\""), "{err}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// Numbers of the offline commands' flags: finite and in range, else exit 2 and one line
/// naming the flag, the value, the range and the unit.
#[test]
fn flag_numbers_are_range_checked() {
    let rig = ["--rig", "hil/rsm.toml"];
    let cases: Vec<(Vec<&str>, &str)> = vec![
        (
            vec!["modes", "--max-speed-hz", "nan"],
            "--max-speed-hz: nan Hz is not in 0.1 … 2000 Hz",
        ),
        (
            vec!["modes", "--max-speed-hz", "1e30"],
            "--max-speed-hz: 1e30 Hz is not in",
        ),
        (
            vec!["check", "--rate-hz", "inf"],
            "--rate-hz: inf Hz is not in 1 … 100000 Hz",
        ),
        (vec!["check", "--rate-hz", "0"], "--rate-hz: 0 Hz is not in"),
        (
            vec!["bench", "--rate-hz", "1e12"],
            "--rate-hz: 1e12 Hz is not in 1 … 100000 Hz",
        ),
        (
            vec!["bench", "--substeps", "0"],
            "--substeps: 0 is not in 1 … 1000",
        ),
        (
            vec!["bench", "--steps", "100000000000"],
            "--steps: 1e11 is not in 1 … 1e8",
        ),
        (
            vec!["bench", "--blocks", "0"],
            "--blocks: 0 is not in 1 … 1000",
        ),
        (
            vec![
                "case-study",
                "--out",
                "/nonexistent/x",
                "--duration-scale",
                "1e9",
            ],
            "--duration-scale: 1e9 is not in 0.001 … 10",
        ),
    ];
    for (mut args, needle) in cases {
        args.extend(rig);
        let (code, _, err) = amb(&args);
        assert_eq!(code, 2, "{args:?}: {err}");
        assert_eq!(err.trim_end().lines().count(), 1, "{args:?}: {err}");
        assert!(err.contains(needle), "{args:?}: {err}");
    }
}

/// A huge density made `modes` spin in the eigen-analysis; now it is refused at once.
#[test]
fn modes_refuses_a_huge_density_quickly() {
    let dir = tmp("density");
    let rig = std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("hil/rsm.toml"))
        .unwrap()
        .replace("density = 7850.0", "density = 1e30");
    let path = dir.join("dense.toml");
    std::fs::write(&path, rig).unwrap();
    let start = std::time::Instant::now();
    let (code, _, err) = amb(&["modes", "--rig", path.to_str().unwrap()]);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains(
            "dense.toml:17: rotor.material.density: 1e30 kg/m³ is not in 100 … 100000 kg/m³"
        ),
        "{err}"
    );
    assert!(start.elapsed().as_secs() < 10);
    let _ = std::fs::remove_dir_all(&dir);
}
