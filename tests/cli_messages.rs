//! Messages of the binary that guide a person: clap's own rendering of usage errors (the
//! missing arguments by name, "a similar argument exists" tips, the subcommand's help
//! pointer), one-line errors, no colour when stderr is not a terminal, a CAN interface that
//! does not exist named as such with the ones that do, scenario names looked up in
//! `hil/scenarios/`, files written said once, `-q` and `--json` on stdout, rounded JSON,
//! progress lines of a sweep, and TOML quotes kept out of the sweep CSV.

mod common;

use std::path::{Path, PathBuf};
use std::process::Command;

struct Out {
    code: i32,
    stdout: String,
    stderr: String,
}

fn amb_env(args: &[&str], env: &[(&str, &Path)]) -> Out {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_amb-hil"));
    cmd.args(args).current_dir(env!("CARGO_MANIFEST_DIR"));
    for (k, v) in env {
        cmd.env(k, v);
    }
    let out = cmd.output().unwrap();
    Out {
        code: out.status.code().unwrap_or(-1),
        stdout: String::from_utf8_lossy(&out.stdout).into_owned(),
        stderr: String::from_utf8_lossy(&out.stderr).into_owned(),
    }
}

fn amb(args: &[&str]) -> Out {
    amb_env(args, &[])
}

fn tmp(name: &str) -> PathBuf {
    common::cli::fresh_dir("cli-msg", name)
}

fn short_scenario(dir: &Path) -> PathBuf {
    let p = dir.join("short.toml");
    std::fs::write(
        &p,
        "[scenario]\nname = \"short\"\nduration_s = 0.05\n[speed]\nstart_hz = 5.0\n",
    )
    .unwrap();
    p
}

/// `amb-hil modes` without `--rig`: clap names the missing argument and shows the
/// subcommand's usage; exit 2.
#[test]
fn a_missing_required_argument_is_named() {
    let o = amb(&["modes"]);
    assert_eq!(o.code, 2, "{}", o.stderr);
    assert!(
        o.stderr
            .contains("the following required arguments were not provided"),
        "{}",
        o.stderr
    );
    assert!(o.stderr.contains("--rig <RIG>"), "{}", o.stderr);
    assert!(o.stderr.contains("Usage: amb-hil modes"), "{}", o.stderr);
    assert!(
        o.stderr.contains("try 'amb-hil modes --help'"),
        "{}",
        o.stderr
    );
}

/// A misspelt flag gets clap's "similar argument" tip.
#[test]
fn a_misspelt_flag_gets_the_similar_argument_tip() {
    let o = amb(&["modes", "--rigg", "x"]);
    assert_eq!(o.code, 2, "{}", o.stderr);
    assert!(
        o.stderr.contains("unexpected argument '--rigg'"),
        "{}",
        o.stderr
    );
    assert!(
        o.stderr.contains("tip:") && o.stderr.contains("'--rig'"),
        "{}",
        o.stderr
    );
}

/// A `--set` value of the wrong type is one line naming the override; exit 2.
#[test]
fn a_bad_override_is_one_line() {
    let dir = tmp("bad-set");
    let sc = short_scenario(&dir);
    let o = amb(&[
        "simulate",
        "--rig",
        "hil/rsm.toml",
        "--scenario",
        sc.to_str().unwrap(),
        "--out",
        dir.to_str().unwrap(),
        "--set",
        "loop.rate_hz=fast",
    ]);
    assert_eq!(o.code, 2, "{}", o.stderr);
    assert_eq!(o.stderr.trim_end().lines().count(), 1, "{}", o.stderr);
    // A bare word is a string (`--set amplifier.type=ideal`), here of the wrong type.
    assert!(
        o.stderr
            .contains("--set loop.rate_hz=\"fast\": invalid type: string \"fast\", expected f64"),
        "{}",
        o.stderr
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// Log lines on a stderr that is not a terminal carry no escape codes (here a pipe), and
/// `modes --plot DIR` says once where it wrote its pictures.
#[test]
fn no_colour_off_a_terminal_and_files_written_said_once() {
    let dir = tmp("modes-plot");
    let o = amb(&[
        "modes",
        "--rig",
        "hil/rsm.toml",
        "--plot",
        dir.to_str().unwrap(),
    ]);
    assert_eq!(o.code, 0, "{}", o.stderr);
    assert!(!o.stderr.contains('\x1b'), "{:?}", o.stderr);
    let said: Vec<&str> = o.stderr.lines().filter(|l| l.contains("wrote")).collect();
    assert_eq!(said.len(), 1, "{}", o.stderr);
    assert!(said[0].contains(dir.to_str().unwrap()), "{}", said[0]);
    for f in [
        "mode_shapes.png",
        "mode_shapes.svg",
        "campbell.png",
        "campbell.svg",
    ] {
        assert!(dir.join(f).is_file(), "{f}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// `modes --json` rounds its numbers to 6 significant digits: the RSM rotor is 5.4 m long,
/// not 5.3999999999999995.
#[test]
fn modes_json_is_rounded() {
    let o = amb(&["modes", "--rig", "hil/rsm.toml", "--json"]);
    assert_eq!(o.code, 0, "{}", o.stderr);
    assert!(
        o.stdout.contains("\"length_m\": 5.4,"),
        "{}",
        &o.stdout[..300.min(o.stdout.len())]
    );
    let v: serde_json::Value = serde_json::from_str(&o.stdout).unwrap();
    let f = v["modes"][0]["frequency_hz"].as_f64().unwrap();
    let digits = format!("{f}")
        .trim_start_matches("0.")
        .replace('.', "")
        .len();
    assert!(digits <= 6, "{f}");
}

/// `run` and `controller` on an interface that does not exist: one line saying so and
/// listing the CAN interfaces there are; exit 1.
#[test]
fn a_missing_can_interface_is_said_with_the_ones_there_are() {
    for cmd in [
        &[
            "run",
            "--rig",
            "hil/rsm.toml",
            "--iface",
            "can9",
            "--duration",
            "0.01",
        ][..],
        &["controller", "--rig", "hil/rsm.toml", "--iface", "can9"][..],
    ] {
        let o = amb(cmd);
        assert_eq!(o.code, 1, "{cmd:?}: {}", o.stderr);
        let err = o.stderr.trim_end();
        assert!(
            err.contains("CAN interface can9: does not exist; CAN interfaces here: "),
            "{cmd:?}: {err}"
        );
        assert!(!err.contains("is it up"), "{err}");
        assert_eq!(
            err.lines().last().unwrap().matches("error").count(),
            1,
            "{err}"
        );
    }
}

/// `--scenario NAME` finds `hil/scenarios/NAME.toml`; an unknown name lists the scenarios.
#[test]
fn scenario_names_are_looked_up() {
    let o = amb(&[
        "check",
        "--rig",
        "hil/rsm.toml",
        "--scenario",
        "constant-22hz",
    ]);
    assert_eq!(o.code, 0, "{}", o.stderr);
    let o = amb(&[
        "check",
        "--rig",
        "hil/rsm.toml",
        "--scenario",
        "runup-0.2hz",
    ]);
    // Not there: a configuration error (exit 2), naming what there is.
    assert_eq!(o.code, 2, "{}", o.stderr);
    let err = o.stderr.trim_end();
    assert_eq!(err.lines().count(), 1, "{err}");
    assert!(err.contains("runup-0.2hz: no such scenario file"), "{err}");
    assert!(
        err.contains("constant-22hz") && err.contains("runup-0.1hz"),
        "{err}"
    );
    // Regression: a name with a dot lost what followed it (`runup-0.1hz` looked for
    // `runup-0.toml`), so the name the error offered was refused.
    let o = amb(&[
        "check",
        "--rig",
        "hil/rsm.toml",
        "--scenario",
        "runup-0.1hz",
    ]);
    assert_eq!(o.code, 0, "{}", o.stderr);
}

/// `simulate`: the lines for people on stdout by default, nothing there with `-q`, the
/// summary as JSON (and only that) with `--json`.
#[test]
fn simulate_stdout_quiet_and_json() {
    let dir = tmp("sim-out");
    let sc = short_scenario(&dir);
    let base = [
        "simulate",
        "--rig",
        "hil/rsm.toml",
        "--scenario",
        sc.to_str().unwrap(),
        "--no-plots",
        "--out",
    ];
    let mut args: Vec<&str> = base.to_vec();
    args.push(dir.to_str().unwrap());
    let o = amb(&args);
    assert_eq!(o.code, 0, "{}", o.stderr);
    assert!(
        o.stdout.contains("lower sensor: peak radius"),
        "{}",
        o.stdout
    );
    assert!(o.stdout.contains("wrote"), "{}", o.stdout);
    assert!(!o.stdout.contains('{'), "{}", o.stdout);
    let mut q = vec!["-q"];
    q.extend(&args);
    let o = amb(&q);
    assert_eq!(o.code, 0, "{}", o.stderr);
    assert_eq!(o.stdout, "", "-q: nothing on stdout");
    let mut j = args.clone();
    j.push("--json");
    let o = amb(&j);
    assert_eq!(o.code, 0, "{}", o.stderr);
    let v: serde_json::Value = serde_json::from_str(&o.stdout).expect("stdout is one JSON value");
    assert_eq!(v["scenario"], "short");
    let _ = std::fs::remove_dir_all(&dir);
}

/// A sweep over string values writes them bare in the CSV (no TOML quotes), and says its
/// progress in plain lines when stderr is not a terminal (the last: k = N).
#[test]
fn sweep_csv_has_bare_strings_and_progress_lines() {
    let dir = tmp("sweep-strings");
    let sc = short_scenario(&dir);
    let out = dir.join("out");
    let o = amb(&[
        "sweep",
        "--rig",
        "hil/rsm.toml",
        "--scenario",
        sc.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--jobs",
        "2",
        "--set",
        "amplifier.type=\"ideal\",\"relay\"",
    ]);
    assert_eq!(o.code, 0, "{}", o.stderr);
    let csv = std::fs::read_to_string(out.join("sweep.csv")).unwrap();
    let rows: Vec<&str> = csv.lines().collect();
    assert!(rows[1].starts_with("0,ideal,"), "{csv}");
    assert!(rows[2].starts_with("1,relay,"), "{csv}");
    assert!(!csv.contains('"'), "{csv}");
    assert!(
        o.stderr.contains("sweep: 2/2 variants done,"),
        "{}",
        o.stderr
    );
    assert!(!o.stderr.contains('\x1b'), "{:?}", o.stderr);
    let _ = std::fs::remove_dir_all(&dir);
}

/// `demo` without `--out` writes into `$TMPDIR/amb-hil-demo` (outside the clone), prints a
/// short summary naming that folder, and keeps the JSON in its file.
#[test]
fn demo_writes_outside_the_clone_and_prints_a_short_summary() {
    let dir = tmp("demo-tmpdir");
    let o = amb_env(&["demo", "--iface", "loopback"], &[("TMPDIR", &dir)]);
    assert_eq!(o.code, 0, "{}", o.stderr);
    let out = dir.join("amb-hil-demo");
    assert!(o.stdout.lines().count() <= 3, "{}", o.stdout);
    assert!(!o.stdout.contains('{'), "no JSON on stdout: {}", o.stdout);
    assert!(o.stdout.contains(out.to_str().unwrap()), "{}", o.stdout);
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert!(summary["steps"].as_u64().unwrap() > 0);
    for f in [
        "telemetry.csv",
        "displacement.png",
        "currents.png",
        "speed.png",
    ] {
        assert!(out.join(f).is_file(), "{f}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// Regression: `case-study --sensor middle` ran all 12 runs, then failed on a missing
/// telemetry column. The sensor is checked first: exit 2 at once, naming the rig's sensors.
#[test]
fn case_study_checks_its_sensor_before_running() {
    let out = std::env::temp_dir().join(format!("amb-hil-cs-sensor-{}", std::process::id()));
    let o = amb(&[
        "case-study",
        "--rig",
        "hil/rsm.toml",
        "--out",
        out.to_str().unwrap(),
        "--sensor",
        "middle",
    ]);
    assert_eq!(o.code, 2, "{}", o.stderr);
    assert!(
        o.stderr
            .contains("--sensor middle: the rig has no such sensor (lower, upper)"),
        "{}",
        o.stderr
    );
    assert!(!out.join("report.md").exists());
}
