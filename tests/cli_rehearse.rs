//! `amb-hil rehearse`: the recovery analysis on a telemetry of known shape, and the whole
//! command through the binary over the in-process loopback (lock-step) with a short scenario
//! of two faults — the report says what was injected and when, that the controller loss
//! tripped the watchdog and the controller re-armed, and that no row was lost; a run that
//! cannot complete is exit 1 and named in the report.

mod common;

use common::cli::amb;

use std::path::{Path, PathBuf};

use amb_emu::faults::{FaultEvent, FaultLog, FaultReport};
use amb_emu::runtime::Summary;
use amb_studies::rehearse::{analyse, BAND_FLOOR_M};

fn tmp(name: &str) -> PathBuf {
    common::cli::fresh_dir("rehearse", name)
}

fn fault(name: &str) -> FaultReport {
    FaultReport {
        name: name.into(),
        kind: "sensor.offset".into(),
        target: "sensor.upper.x".into(),
        activations: 1,
        active_steps: 0,
        frames_affected: 0,
        frames_ignored: 0,
    }
}

fn event(step: u64, fault: usize, active: bool) -> FaultEvent {
    FaultEvent {
        step,
        time_s: step as f64 / 1000.0,
        fault,
        active,
    }
}

/// Telemetry at 1 kHz, one reading: 5 µm before the fault (t < 0.3 s), 100 µm while it is
/// active (0.3 … 0.4 s), then 100 µm · exp(−(t − 0.4)/0.02). The band is max(3 · 5, 20) =
/// 20 µm, so the reading is back at t − 0.4 = 0.02 · ln 5 = 32.2 ms (to a row: ±1 ms); a
/// second fault at 0.7 s that never ends has nothing to recover from.
#[test]
fn recovery_is_the_first_time_the_readings_stay_in_their_band() {
    let n = 1000;
    let time: Vec<f64> = (1..=n).map(|k| k as f64 / 1000.0).collect();
    let x: Vec<f64> = time
        .iter()
        .map(|&t| {
            if t < 0.3 {
                5e-6 * if (t * 1000.0) as u64 % 2 == 0 {
                    1.0
                } else {
                    -1.0
                }
            } else if t < 0.4 {
                100e-6
            } else {
                100e-6 * (-(t - 0.4) / 0.02).exp()
            }
        })
        .collect();
    let touch: Vec<f64> = time
        .iter()
        .map(|&t| if (0.35..0.36).contains(&t) { 1.0 } else { 0.0 })
        .collect();
    let names: Vec<String> = ["time", "sensor_upper_x", "command_upper_x", "touchdown"]
        .map(String::from)
        .into();
    let cmd = vec![0.5; n];
    let s = Summary {
        rate_hz: 1000.0,
        steps: n as u64,
        faults: FaultLog {
            faults: vec![fault("offset"), fault("forever")],
            events: vec![
                event(300, 0, true),
                event(400, 0, false),
                event(700, 1, true),
            ],
            events_not_listed: 0,
        },
        ..Summary::default()
    };
    let out = analyse(&s, &names, &[time, x, cmd, touch]);
    assert_eq!(out.len(), 2);
    let f = &out[0];
    assert_eq!((f.start_step, f.end_step), (300, Some(400)));
    assert!((f.baseline_peak_m[0] - 5e-6).abs() < 1e-12, "{f:?}");
    assert_eq!(f.band_m[0], BAND_FLOOR_M, "3 × 5 µm < the 20 µm floor");
    assert!((f.peak_during_m[0] - 100e-6).abs() < 1e-12);
    assert_eq!(f.contacts, 1);
    let t = f.recovered_after_s.expect("recovered");
    assert!(
        (t - 0.02 * 5f64.ln()).abs() <= 1.5e-3,
        "recovered after {t} s"
    );
    assert!(
        f.outcome
            .starts_with("1 touchdown contact onset; recovered 3"),
        "{}",
        f.outcome
    );
    let g = &out[1];
    assert_eq!(g.end_step, None);
    assert_eq!(g.recovered_after_s, None);
    assert!(g.outcome.contains("active to the end"), "{}", g.outcome);
}

fn scenario(dir: &Path, name: &str, extra: &str) -> PathBuf {
    let p = dir.join(format!("{name}.toml"));
    std::fs::write(
        &p,
        format!(
            "[scenario]\nname = \"{name}\"\nduration_s = 0.6\n[speed]\nstart_hz = 10.0\n\
             [initial]\nlevitated = true\n{extra}"
        ),
    )
    .unwrap();
    p
}

/// Two faults at 5 kHz, lock-step over the loopback: a 20 % gain error (0.10 … 0.20 s) and
/// a 50 ms controller loss (0.30 … 0.35 s) that the 20 ms watchdog trips on.
#[test]
fn the_report_says_what_was_injected_and_what_followed() {
    let dir = tmp("report");
    let sc = scenario(
        &dir,
        "two-faults",
        "[[fault]]\nname = \"gain\"\nkind = \"sensor.gain\"\ntarget = \"sensor.upper.x\"\n\
         start_s = 0.1\nduration_s = 0.1\ngain = 0.8\n\
         [[fault]]\nname = \"silent\"\nkind = \"controller.loss\"\nstart_s = 0.3\n\
         duration_s = 0.05\n",
    );
    let out = dir.join("out");
    let (code, stdout, stderr) = amb(&[
        "rehearse",
        "--rig",
        "hil/rsm.toml",
        "--scenarios",
        sc.to_str().unwrap(),
        "--iface",
        "loopback",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{stdout}\n{stderr}");
    assert!(
        stdout.contains("crashes: 0\nlost telemetry rows: 0"),
        "{stdout}"
    );
    let j: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("report.json")).unwrap()).unwrap();
    assert_eq!(
        (j["runs"].as_u64(), j["crashed"].as_u64()),
        (Some(1), Some(0))
    );
    assert_eq!(j["rows_lost"], 0);
    let run = &j["last_round"][0];
    assert_eq!(run["completed"], true, "{run}");
    assert_eq!(run["steps"], 3000);
    assert_eq!(run["telemetry_rows"], 3000);
    for f in ["summary.json", "telemetry.csv", "traffic.log"] {
        assert!(out.join("two-faults").join(f).is_file(), "{f}");
    }
    let faults = run["faults"].as_array().unwrap();
    assert_eq!(faults.len(), 2);
    assert_eq!(faults[0]["kind"], "sensor.gain");
    assert_eq!(
        (
            faults[0]["start_step"].as_u64(),
            faults[0]["end_step"].as_u64()
        ),
        (Some(500), Some(1000))
    );
    assert_eq!(
        faults[0]["trips"].as_array().unwrap().len(),
        0,
        "{}",
        faults[0]
    );
    let loss = &faults[1];
    assert_eq!(loss["kind"], "controller.loss");
    assert!(loss["frames_ignored"].as_u64().unwrap() > 0);
    let trip = &loss["trips"][0];
    assert_eq!(trip["cause"], "command_timeout", "{loss}");
    let t = trip["time_s"].as_f64().unwrap();
    assert!(
        (0.315..0.33).contains(&t),
        "the 20 ms watchdog trips 20 ms in: {t}"
    );
    assert!(loss["outcome"]
        .as_str()
        .unwrap()
        .starts_with("tripped (command_timeout)"));
    assert!(run["controller_rearms"].as_u64().unwrap() >= 1, "{run}");
    let md = std::fs::read_to_string(out.join("report.md")).unwrap();
    assert!(
        md.contains("## two-faults") && md.contains("| silent | controller.loss"),
        "{md}"
    );
    assert!(md.contains("Criteria."));
}

/// A run that cannot complete (its rig override makes a bearing linear, which a run over CAN
/// refuses) is exit 1, and the report names it; the other scenario still runs.
#[test]
fn a_run_that_does_not_complete_is_exit_1() {
    let dir = tmp("fails");
    let good = scenario(&dir, "a-good", "");
    let bad = scenario(
        &dir,
        "b-bad",
        "[set]\n\"bearing[0].type\" = \"linear\"\n\"bearing[0].stiffness\" = 1e7\n",
    );
    let out = dir.join("out");
    let (code, stdout, stderr) = amb(&[
        "rehearse",
        "--scenarios",
        good.to_str().unwrap(),
        bad.to_str().unwrap(),
        "--iface",
        "loopback",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(code, 1, "{stdout}\n{stderr}");
    assert_eq!(
        stderr
            .trim()
            .lines()
            .last()
            .unwrap()
            .matches("did not complete")
            .count(),
        1,
        "{stderr}"
    );
    let j: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("report.json")).unwrap()).unwrap();
    assert_eq!(
        (j["runs"].as_u64(), j["crashed"].as_u64()),
        (Some(2), Some(1))
    );
    assert_eq!(j["last_round"][0]["completed"], true);
    assert_eq!(j["last_round"][1]["completed"], false);
    assert!(
        j["last_round"][1]["error"]
            .as_str()
            .unwrap()
            .contains("AMB"),
        "{j}"
    );
}

/// The shipped controller scenario with one limit changed: the trip must come within 19 ms
/// of the silence, but the 20 ms watchdog trips at 20.2 ms. The rehearsal runs, writes its
/// report with the failed expectation, and exits 1 naming it, measured beside its limit; the
/// shipped limit (21 ms) passes.
#[test]
fn a_failed_expectation_fails_the_rehearsal_and_names_itself() {
    let dir = tmp("expect-fail");
    let shipped = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("hil/scenarios/faults/controller.toml"),
    )
    .unwrap();
    assert!(shipped.contains("within_s = 0.021\n"));
    let sc = dir.join("controller.toml");
    std::fs::write(
        &sc,
        shipped.replace("within_s = 0.021\n", "within_s = 0.019\n"),
    )
    .unwrap();
    let rig = Path::new(env!("CARGO_MANIFEST_DIR")).join("hil/rsm.toml");
    let out = dir.join("out");
    let (code, _, err) = amb(&[
        "rehearse",
        "--rig",
        rig.to_str().unwrap(),
        "--iface",
        "loopback",
        "--scenarios",
        sc.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(code, 1, "{err}");
    let line = err.lines().last().unwrap();
    assert!(
        line.contains("1 of 4 expectation(s) failed")
            && line.contains("command_timeout trip within 0.019 s")
            && line.contains("measured command_timeout trip 0.0202 s after")
            && line.contains("controller.toml:"),
        "{line}"
    );
    let md = std::fs::read_to_string(out.join("report.md")).unwrap();
    assert!(md.contains("| **FAIL** |"), "{md}");
    assert_eq!(md.matches("| pass |").count(), 3, "{md}");
}

/// A misspelled expectation is a configuration error before anything runs: exit 2, one line
/// naming the scenario file, the line and the key.
#[test]
fn a_misspelled_expectation_is_exit_2_with_file_line_and_key() {
    let dir = tmp("expect-typo");
    let sc = dir.join("typo.toml");
    std::fs::write(
        &sc,
        "[scenario]\nname = \"typo\"\nduration_s = 0.1\n[[expect]]\nkind = \"no_trip\"\n\
         to = 0.05\n",
    )
    .unwrap();
    let (code, _, err) = amb(&[
        "rehearse",
        "--iface",
        "loopback",
        "--scenarios",
        sc.to_str().unwrap(),
        "--out",
        dir.join("out").to_str().unwrap(),
    ]);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("typo.toml:6: expect[0].to: unknown field `to`"),
        "{err}"
    );
    assert!(!dir.join("out").join("typo").exists(), "nothing ran");
}
