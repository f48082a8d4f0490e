//! Every shipped rig (`hil/*.toml`) runs every command it is meant for, through the binary:
//! `check` (valid, bus load within the bus, the message timeline printed), `modes`,
//! `simulate` (a short levitated run with the built-in controller), and `run` on the in-process loopback (the loop and its
//! interface announcement, no controller). The classic rig's run against `amb-hil controller`
//! over vcan0 is `tests/vcan_classic.rs`. A rig added to `hil/` is tested here without a
//! line changed.

mod common;

use std::path::{Path, PathBuf};
use std::process::Command;

const BIN: &str = env!("CARGO_BIN_EXE_amb-hil");

fn repo(rel: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(rel)
}

/// The rig files under `hil/`.
fn rigs() -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(repo("hil"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "toml"))
        .collect();
    v.sort();
    assert!(v.len() >= 2, "{v:?}");
    v
}

fn tmp(name: &str) -> PathBuf {
    common::cli::fresh_dir("rigs", name)
}

/// Runs `amb-hil ARGS`, asserts success, returns (stdout, stderr).
fn ok(args: &[&str]) -> (String, String) {
    let out = Command::new(BIN).args(args).output().unwrap();
    let (o, e) = (
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    );
    assert!(
        out.status.success(),
        "amb-hil {args:?}: {}\n{o}\n{e}",
        out.status
    );
    (o, e)
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// `check` passes every rig and prints its message timeline: every message of the bus-load
/// table in the timeline, the emulator's loop frames first.
#[test]
fn every_rig_passes_check_and_prints_its_message_timeline() {
    for rig in rigs() {
        let (o, _) = ok(&["check", "--rig", s(&rig)]);
        let (_, timeline) = o
            .split_once("timeline of one period")
            .unwrap_or_else(|| panic!("{}: no timeline:\n{o}", rig.display()));
        let first = timeline.lines().nth(1).unwrap_or_default();
        assert!(
            first.contains("EMU ") && first.contains("every period"),
            "{first}"
        );
        assert!(timeline.contains("CTRL"), "{timeline}");
        // The loop-only figure is the sum of the loop frames' worst-case wire times, the
        // other the sum of every frame's (`check --json` gives them per message).
        let (j, _) = ok(&["check", "--rig", s(&rig), "--json"]);
        let v: serde_json::Value = serde_json::from_str(&j).unwrap();
        let sum = |all: bool| -> f64 {
            v["messages"]
                .as_array()
                .unwrap()
                .iter()
                .filter(|m| all || m["cycle_time_ms"].is_null())
                .map(|m| m["frame_time_us"].as_f64().unwrap())
                .sum()
        };
        let busy = format!(
            "bus busy {:.1} µs of {:.1} µs",
            sum(false),
            1e6 / v["rate_hz"].as_f64().unwrap()
        );
        assert!(timeline.contains(&busy), "{busy:?} in {timeline}");
        let all = format!("{:.1} µs when every cyclic frame", sum(true));
        assert!(timeline.contains(&all), "{all:?} in {timeline}");
    }
}

/// `modes` on every rig.
#[test]
fn every_rig_runs_modes() {
    for rig in rigs() {
        let (o, _) = ok(&["modes", "--rig", s(&rig), "--json"]);
        let v: serde_json::Value = serde_json::from_str(&o).unwrap();
        assert!(v.is_object(), "{}", rig.display());
    }
}

/// `simulate` on every rig: a 1.5 s lift-off from rest at 5 Hz with the rig's built-in
/// controller at the rig's rate; the run succeeds and the rotor is held: every sensor within
/// ±(10 µm + 2·x*) over the last 0.5 s (the touchdown clearance is 250 µm; x* the offset the
/// rig's amplifier dead space allows, `common::rig::dead_space_offset_m`), no contact then.
/// The classic rig at 1 kHz failed this with the 5 kHz rig's damping (3000 N·s/m).
#[test]
fn every_rig_runs_simulate_and_holds_the_rotor_after_a_lift_off() {
    for rig in rigs() {
        let dir = tmp(rig.file_stem().unwrap().to_str().unwrap());
        let sc = dir.join("scenario.toml");
        std::fs::write(
            &sc,
            "[scenario]\nname = \"t\"\nduration_s = 1.5\n[speed]\nstart_hz = 5.0\n\
             [initial]\nlevitated = false\n",
        )
        .unwrap();
        let out = dir.join("out");
        ok(&[
            "simulate",
            "--rig",
            s(&rig),
            "--scenario",
            s(&sc),
            "--out",
            s(&out),
            "--no-plots",
        ]);
        let (names, cols) = amb_emu::telemetry::read_columns(&out.join("telemetry.csv")).unwrap();
        let col = |n: &str| &cols[names.iter().position(|x| x == n).unwrap()];
        let time = col("time");
        let late: Vec<usize> = (0..time.len()).filter(|&k| time[k] > 1.0).collect();
        assert!(!late.is_empty());
        for (n, c) in names.iter().zip(&cols) {
            if n.starts_with("sensor_") {
                let peak = late.iter().map(|&k| c[k].abs()).fold(0.0, f64::max);
                let bound = 10e-6 + 2.0 * common::rig::dead_space_offset_m(&rig);
                assert!(
                    peak <= bound,
                    "{}: {n} {:.1} µm over the last 0.5 s (bound {:.1} µm)",
                    rig.display(),
                    peak * 1e6,
                    bound * 1e6
                );
            }
        }
        for (n, c) in names.iter().zip(&cols) {
            if n.starts_with("touchdown") {
                assert!(late.iter().all(|&k| c[k] == 0.0), "{}: {n}", rig.display());
            }
        }
        let _ = std::fs::remove_dir_all(&dir);
    }
}

/// `run` on every rig over the in-process loopback in real time (no controller answers; the
/// run is shorter than the start-up grace): the loop runs and announces the interface a
/// client needs.
#[test]
fn every_rig_runs_run_on_the_loopback_and_announces_its_interface() {
    for rig in rigs() {
        let (_, e) = ok(&[
            "run",
            "--rig",
            s(&rig),
            "--iface",
            "loopback",
            "--duration",
            "0.05",
        ]);
        let line = e
            .lines()
            .find(|l| l.contains("interface: loop"))
            .unwrap_or_else(|| panic!("{}: no interface line:\n{e}", rig.display()));
        assert!(line.contains(" Hz"), "{line}");
        assert!(line.contains("real time"), "{line}");
        assert!(line.contains("every period"), "{line}");
    }
}

/// `run --rate` other than the rig's warns that the rig's controller assumes the rig's rate.
#[test]
fn run_at_another_rate_than_the_rigs_warns() {
    let rig = repo("hil/rsm.toml");
    let (_, e) = ok(&[
        "run",
        "--rig",
        s(&rig),
        "--iface",
        "loopback",
        "--rate",
        "2500",
        "--duration",
        "0.02",
    ]);
    assert!(
        e.contains("--rate 2500 Hz differs from the rig's 5000 Hz"),
        "{e}"
    );
    assert!(e.contains("assumes 5000 Hz"), "{e}");
}

/// Outside a clone (an installed binary, another folder) the default rig is the built-in one:
/// `amb-hil bench` from an empty folder runs the RSM rig.
#[test]
fn bench_outside_a_clone_runs_the_built_in_rig() {
    let dir = std::env::temp_dir().join(format!("amb-hil-elsewhere-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_amb-hil"))
        .args(["-q", "bench", "--blocks", "1", "--steps", "10"])
        .current_dir(&dir)
        .output()
        .unwrap();
    let _ = std::fs::remove_dir_all(&dir);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(stdout.starts_with("rig rsm: 8 modes"), "{stdout}");
}
