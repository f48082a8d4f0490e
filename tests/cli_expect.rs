//! Expectations after `run` and `simulate` (`rehearse`'s are in `tests/cli_rehearse.rs`): a
//! run checks the scenario's `[[expect]]`, says each one measured beside its limit, writes
//! them into its `--junit` report, exits 1 when one fails; one it cannot answer is refused
//! before anything runs (exit 2): a trip offline, the telemetry without `--log`.

mod common;

use std::path::{Path, PathBuf};

use common::cli::{amb, fresh_dir};

fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

fn rig() -> String {
    root().join("hil/rsm.toml").display().to_string()
}

fn scenario(dir: &Path, name: &str, text: &str) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

/// `simulate` of 0.3 s levitated at 5 Hz: the peak radius is a few µm; at most 60 µm and zone
/// A pass, at most 0.1 µm fails (exit 1, the expectation named with its measured value), and
/// every case is in the JUnit report.
#[test]
fn simulate_checks_its_expectations() {
    let dir = fresh_dir("expect", "simulate");
    let head = "[scenario]\nname = \"hold\"\nduration_s = 0.3\n[speed]\nstart_hz = 5.0\n";
    let ok = scenario(
        &dir,
        "ok.toml",
        &format!(
            "{head}[[expect]]\nkind = \"peak_displacement\"\nsensor = \"upper\"\nmax_m = 60e-6\n\
             [[expect]]\nkind = \"peak_displacement\"\nsensor = \"lower\"\nzone = \"A\"\n\
             [[expect]]\nkind = \"contacts\"\nmax = 0\n"
        ),
    );
    let junit = dir.join("ok.xml");
    let (code, _, err) = amb(&[
        "simulate",
        "--rig",
        &rig(),
        "--scenario",
        ok.to_str().unwrap(),
        "--out",
        dir.join("ok").to_str().unwrap(),
        "--no-plots",
        "--junit",
        junit.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{err}");
    let xml = std::fs::read_to_string(&junit).unwrap();
    assert!(xml.contains("tests=\"4\" failures=\"0\""), "{xml}");
    assert!(
        xml.contains("<property name=\"repeatable\" value=\"true\"/>"),
        "{xml}"
    );
    let tight = scenario(
        &dir,
        "tight.toml",
        &format!(
            "{head}[[expect]]\nname = \"still\"\nkind = \"peak_displacement\"\n\
             sensor = \"upper\"\nmax_m = 1e-7\n"
        ),
    );
    let (code, _, err) = amb(&[
        "simulate",
        "--rig",
        &rig(),
        "--scenario",
        tight.to_str().unwrap(),
        "--out",
        dir.join("tight").to_str().unwrap(),
        "--no-plots",
    ]);
    assert_eq!(code, 1, "{err}");
    let line = err.lines().last().unwrap();
    assert!(
        line.contains("hold: 1 of 1 expectation(s) failed: `still` (measured ")
            && line.contains("µm, limit 0.1 µm (the whole run))")
            && line.contains("tight.toml:8"),
        "{line}"
    );
}

/// An offline run has no supervision: a trip expectation is refused before the run (exit 2,
/// naming the file and the line).
#[test]
fn simulate_refuses_what_only_the_emulator_can_answer() {
    let dir = fresh_dir("expect", "offline-trip");
    let sc = scenario(
        &dir,
        "trip.toml",
        "[scenario]\nname = \"t\"\nduration_s = 0.1\n[[expect]]\nkind = \"no_trip\"\n",
    );
    let (code, _, err) = amb(&[
        "simulate",
        "--rig",
        &rig(),
        "--scenario",
        sc.to_str().unwrap(),
        "--out",
        dir.join("out").to_str().unwrap(),
    ]);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("trip.toml:5: expect: `no trip (the whole run)`: an offline run has no bus"),
        "{err}"
    );
    assert!(!dir.join("out").join("telemetry.csv").exists());
}

/// `run` in real time over the loopback with nobody answering: the start-up grace (0.1 s)
/// trips `no_controller`; the scenario expects exactly that and passes, with the JUnit report
/// saying so; an expectation on the telemetry without `--log` is refused up front (exit 2).
#[test]
fn run_checks_its_expectations() {
    let dir = fresh_dir("expect", "run");
    let sc = scenario(
        &dir,
        "silent.toml",
        "[scenario]\nname = \"silent\"\nduration_s = 0.3\n\
         [[expect]]\nkind = \"trip\"\ncause = \"no_controller\"\nwithin_s = 0.11\n",
    );
    let junit = dir.join("run.xml");
    let (code, _, err) = amb(&[
        "run",
        "--rig",
        &rig(),
        "--iface",
        "loopback",
        "--scenario",
        sc.to_str().unwrap(),
        "--startup-grace-s",
        "0.1",
        "--junit",
        junit.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{err}");
    let xml = std::fs::read_to_string(&junit).unwrap();
    assert!(xml.contains("tests=\"2\" failures=\"0\""), "{xml}");
    assert!(
        xml.contains("a no_controller trip within 0.11 s of the start"),
        "{xml}"
    );
    let logged = scenario(
        &dir,
        "logged.toml",
        "[scenario]\nname = \"l\"\nduration_s = 0.1\n[[expect]]\nkind = \"contacts\"\nmax = 0\n",
    );
    let (code, _, err) = amb(&[
        "run",
        "--rig",
        &rig(),
        "--iface",
        "loopback",
        "--scenario",
        logged.to_str().unwrap(),
    ]);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("logged.toml:5: expectation `at most 0 touchdown contact onsets (the whole run)` reads the telemetry: give `--log DIR`"),
        "{err}"
    );
}
