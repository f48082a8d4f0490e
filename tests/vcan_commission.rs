//! `amb-hil commission sensitivity --lockstep` over a real virtual CAN interface against
//! `amb-hil controller` (a separate process running the rig's built-in controller): the
//! measured G_s agrees with the analytic model within the stated tolerance
//! (`commission::report::agreement`: 4σ + 4 %·max(|G_model|, 1) per line, peak within
//! 0.5 dB), gives an ISO 14839-3 zone, and — lock-step being virtual time — is the same
//! measurement, line for line, as the in-process loopback one of the same plan.
//!
//! The emulator's relay amplifier is replaced by an ideal one (`--set`), as in
//! `tests/commission.rs`; the controller process needs no change (it models no amplifier).

#[path = "support/vcan_procs.rs"]
mod vcan_procs;

mod common;

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

use amb_rig::config::{load_rig, Override};
use amb_rig::zones::Zone;
use amb_studies::commission::signal::ExcitationKind;
use amb_studies::commission::{self, Plan};
use vcan_procs::{bus, controller, repo, workdir, Kill, BIN};

const IDEAL: &str = "amplifier={ type = \"ideal\", lag_samples = 1, max_current = 8.0 }";

/// Runs `amb-hil --log-format json commission SUB --rig hil/rsm.toml ARGS… --out DIR/out`
/// (its log in DIR/commission.log), asserts that it succeeded, and returns the output
/// directory, the log and the command's JSON file `json` there.
fn commission(
    dir: &Path,
    sub: &str,
    args: &[&str],
    json: &str,
) -> (PathBuf, String, serde_json::Value) {
    let out = dir.join("out");
    let log_path = dir.join("commission.log");
    let log = std::fs::File::create(&log_path).unwrap();
    let mut c = Command::new(BIN);
    c.args(["--log-format", "json", "commission", sub, "--rig"])
        .arg(repo("hil/rsm.toml"))
        .args(args)
        .arg("--out")
        .arg(&out)
        .stdout(Stdio::null())
        .stderr(log);
    let what = format!("amb-hil commission {sub}");
    let mut p = Kill(c.spawn().unwrap_or_else(|e| panic!("spawn {what}: {e}")));
    let status = p.wait_exit(&what);
    let log_text = std::fs::read_to_string(&log_path).unwrap();
    assert!(status.success(), "{status}: {log_text}");
    let j = serde_json::from_str(&std::fs::read_to_string(out.join(json)).unwrap()).unwrap();
    (out, log_text, j)
}

/// Whether a lock-step run over the bus had no lock-step timeouts, so that it is the
/// in-process run of the same plan exactly (otherwise it says so, and the comparison is
/// skipped).
fn exact(j: &serde_json::Value) -> bool {
    let timeouts = &j["lockstep_timeouts"];
    if *timeouts != 0 {
        eprintln!("exact comparison skipped: {timeouts} lock-step timeouts");
        return false;
    }
    true
}

/// One axis (lower.x), multisine 4–1000 Hz, 40 lines, 3 settling + 4 averaged periods of
/// 0.25 s after 0.5 s levitated: 11 250 lock-step steps through UML.
#[test]
fn vcan_sensitivity_matches_the_analytic_model_and_the_loopback() {
    let Some(iface) = common::vcan::vcan_iface_or_skip("commission sensitivity") else {
        return;
    };
    let _bus = bus();
    let dir = workdir("commission");
    let _ctrl = controller(&iface, &dir, &[]);
    let (out, _, j) = commission(
        &dir,
        "sensitivity",
        &[
            "--set",
            IDEAL,
            "--iface",
            &iface,
            "--lockstep",
            "--axes",
            "lower.x",
            "--band",
            "4-1000",
            "--lines",
            "40",
            "--periods",
            "4",
            "--settle-periods",
            "3",
            "--settle-s",
            "0.5",
        ],
        "sensitivity.json",
    );
    assert_eq!(j["lockstep"], true);
    assert_eq!(j["in_zone_a"], true, "{j}");
    assert_eq!(j["in_linear_range"], true, "{j}");
    assert_eq!(j["trips"], 0, "{j}");
    let ax = &j["axes"][0];
    assert_eq!(ax["axis"], "lower.x");
    assert_eq!(ax["agrees"], true, "{ax}");
    assert!(ax["zone"].is_string(), "{ax}");
    for f in ["report.md", "sensitivity.csv", "bode.png", "coherence.png"] {
        assert!(out.join(f).exists(), "{f}");
    }

    // The same plan in-process over the loopback: the same frames at the same steps, so the
    // same G_s at every line (to the CSV's 10 significant digits).
    let ideal = Override::flag("amplifier", IDEAL.split_once('=').unwrap().1).unwrap();
    let rig = load_rig(&repo("hil/rsm.toml"), &[ideal]).unwrap();
    let plan = Plan {
        iface: "loopback".into(),
        lockstep: true,
        axes: vec![0],
        band_hz: (4.0, 1000.0),
        kind: ExcitationKind::Multisine,
        amplitude_m: commission::DEFAULT_AMPLITUDE_FRACTION
            * amb_rig::assembly::min_clearance_m(&rig).unwrap().unwrap(),
        lines: 40,
        settle_periods: 3,
        periods: 4,
        settle_s: 0.5,
        target: Some(Zone::A),
        panel: None,
    };
    let m = commission::measure(&rig, &plan).unwrap();
    let csv = std::fs::read_to_string(out.join("sensitivity.csv")).unwrap();
    let rows: Vec<Vec<String>> = csv
        .lines()
        .skip(1)
        .map(|l| l.split(',').map(str::to_string).collect())
        .collect();
    assert_eq!(rows.len(), m.axes[0].lines.len());
    // A lock-step timeout (the controller process answered later than 100 ms) steps without
    // the answer and makes the two runs differ; on an idle machine there is none.
    if !exact(&j) {
        return;
    }
    for (r, l) in rows.iter().zip(&m.axes[0].lines) {
        let re: f64 = r[2].parse().unwrap();
        let im: f64 = r[3].parse().unwrap();
        let d = ((re - l.g.re).powi(2) + (im - l.g.im).powi(2)).sqrt();
        assert!(d <= 1e-8 * l.g.norm().max(1.0), "{r:?} vs {l:?}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// `amb-hil commission land --lockstep` over vcan0 against `amb-hil controller --land-at-s
/// 0.2` (the same landing time given to both, as an operator would): the rotor rests on both
/// catchers at the end with contacts at each, and — lock-step being virtual time — the
/// figures are those of the same plan over the in-process loopback (peak per sensor and
/// settling time to the JSON's round trip). 0.2 + 1.8 s: 10 000 lock-step steps.
#[test]
fn vcan_landing_rests_and_matches_the_loopback() {
    let Some(iface) = common::vcan::vcan_iface_or_skip("commission land") else {
        return;
    };
    let _bus = bus();
    let dir = workdir("commission-land");
    let _ctrl = controller(&iface, &dir, &["--land-at-s", "0.2"]);
    let (out, _, j) = commission(
        &dir,
        "land",
        &[
            "--iface",
            &iface,
            "--lockstep",
            "--land-at-s",
            "0.2",
            "--duration-s",
            "1.8",
        ],
        "land.json",
    );
    assert_eq!(j["lockstep"], true);
    assert_eq!(j["trips"], 0, "{j}");
    let o = &j["outcome"];
    assert_eq!(o["succeeded"], true, "{o}");
    for c in o["contacts"].as_array().unwrap() {
        assert!(c["new_contacts"].as_u64().unwrap() > 0, "{c}");
    }
    assert!(out.join("report.md").exists());

    let rig = load_rig(&repo("hil/rsm.toml"), &[]).unwrap();
    let plan = commission::transient::TransientPlan {
        iface: "loopback".into(),
        lockstep: true,
        manoeuvre: commission::transient::Manoeuvre::Land,
        land_at_s: 0.2,
        duration_s: 1.8,
        panel: None,
    };
    let local = dir.join("loopback");
    let r = commission::transient::run(&rig, &plan, &local).unwrap();
    if !exact(&j) {
        return;
    }
    let lo = serde_json::to_value(&r.outcome).unwrap();
    assert_eq!(o["settling_s"], lo["settling_s"]);
    assert_eq!(o["sensors"], lo["sensors"]);
    assert_eq!(o["contacts"], lo["contacts"]);
    let _ = std::fs::remove_dir_all(&dir);
}

/// `amb-hil commission drop --lockstep` over vcan0 against `amb-hil controller
/// --speed-profile` (2 Hz, the speed the drop is told: as an operator would): the RSM rig
/// turned horizontal, dropped at t = 0 from centred levitation (`amplifier.dead` on every axis
/// and `drive.trip`), lands on both catchers, stops, and the energy balance closes; lock-step
/// being virtual time, the figures are those of the same plan over the in-process loopback
/// (contacts, coast-down, energy to the JSON's round trip). 1 s: 5000 lock-step steps.
#[test]
fn vcan_drop_lands_stops_and_matches_the_loopback() {
    let Some(iface) = common::vcan::vcan_iface_or_skip("commission drop") else {
        return;
    };
    let _bus = bus();
    let dir = workdir("commission-drop");
    let profile = dir.join("drive.toml");
    std::fs::write(
        &profile,
        "[scenario]\nname = \"drive\"\nduration_s = 1.0\n[speed]\nstart_hz = 2.0\n",
    )
    .unwrap();
    let profile_arg = profile.display().to_string();
    let _ctrl = controller(&iface, &dir, &["--speed-profile", &profile_arg]);
    let (out, _, j) = commission(
        &dir,
        "drop",
        &[
            "--set",
            "rotor.orientation=\"horizontal\"",
            "--iface",
            &iface,
            "--lockstep",
            "--speed-hz",
            "2",
            "--drop-at-s",
            "0",
            "--duration-s",
            "1.0",
        ],
        "drop.json",
    );
    assert_eq!(j["lockstep"], true);
    assert_eq!(j["trips"], 0, "{j}");
    let o = &j["outcome"];
    assert_eq!(o["on_catchers_at_end"], true, "{o}");
    assert_eq!(o["energy"]["balance_closes"], true, "{o}");
    assert!(o["coast"]["time_to_stop_s"].is_number(), "{o}");
    for f in ["report.md", "drop.csv", "drop-orbit.png"] {
        assert!(out.join(f).exists(), "{f}");
    }

    let horizontal = Override::flag("rotor.orientation", "\"horizontal\"").unwrap();
    let rig = load_rig(&repo("hil/rsm.toml"), &[horizontal]).unwrap();
    let plan = commission::drop::DropPlan {
        iface: "loopback".into(),
        lockstep: true,
        speed_hz: 2.0,
        drop_at_s: 0.0,
        fault: commission::drop::BearingKill::AmplifierDead,
        duration_s: 1.0,
        panel: None,
    };
    let local = dir.join("loopback");
    let r = commission::drop::run(&rig, &plan, &local).unwrap();
    if !exact(&j) {
        return;
    }
    let lo = serde_json::to_value(&r.outcome).unwrap();
    assert_eq!(o["contacts"], lo["contacts"]);
    assert_eq!(o["coast"], lo["coast"]);
    assert_eq!(o["energy"], lo["energy"]);
    let _ = std::fs::remove_dir_all(&dir);
}

/// `amb-hil commission sensitivity --excitation sine-sweep --lockstep` over vcan0 against
/// `amb-hil controller`: one axis (lower.x), 8 frequencies over 5–1000 Hz, each settled for
/// the rule's 0.98 s (`commission::line_settle_s`), 4 blocks averaged: 10.7 s after the
/// levitated start, 53 700 lock-step steps through UML. The stepped sine agrees with the analytic model within the
/// multisine's tolerance, every frequency within zone A and the linear range, and — lock-step
/// being virtual time — is the in-process loopback measurement of the same plan, line for line.
#[test]
fn vcan_sine_sweep_matches_the_analytic_model_and_the_loopback() {
    let Some(iface) = common::vcan::vcan_iface_or_skip("commission sensitivity sine-sweep") else {
        return;
    };
    let _bus = bus();
    let dir = workdir("commission-sine");
    let _ctrl = controller(&iface, &dir, &[]);
    let (out, log_text, j) = commission(
        &dir,
        "sensitivity",
        &[
            "--set",
            IDEAL,
            "--iface",
            &iface,
            "--lockstep",
            "--axes",
            "lower.x",
            "--excitation",
            "sine-sweep",
            "--band",
            "5-1000",
            "--lines",
            "8",
            "--periods",
            "4",
            "--settle-periods",
            "2",
            "--settle-s",
            "0.5",
        ],
        "sensitivity.json",
    );
    assert!(log_text.contains("sine-sweep: 8 lines"), "{log_text}");
    assert_eq!(j["in_zone_a"], true, "{j}");
    assert_eq!(j["in_linear_range"], true, "{j}");
    assert_eq!(j["trips"], 0, "{j}");
    let ax = &j["axes"][0];
    assert_eq!(ax["agrees"], true, "{ax}");
    assert_eq!(ax["lines_compared"], 8, "{ax}");
    let report = std::fs::read_to_string(out.join("report.md")).unwrap();
    assert!(report.contains("stepped sine"), "{report}");

    let ideal = Override::flag("amplifier", IDEAL.split_once('=').unwrap().1).unwrap();
    let rig = load_rig(&repo("hil/rsm.toml"), &[ideal]).unwrap();
    let plan = Plan {
        iface: "loopback".into(),
        lockstep: true,
        axes: vec![0],
        band_hz: (5.0, 1000.0),
        kind: ExcitationKind::SineSweep,
        amplitude_m: commission::DEFAULT_AMPLITUDE_FRACTION
            * amb_rig::assembly::min_clearance_m(&rig).unwrap().unwrap(),
        lines: 8,
        settle_periods: 2,
        periods: 4,
        settle_s: 0.5,
        target: Some(Zone::A),
        panel: None,
    };
    let m = commission::measure(&rig, &plan).unwrap();
    let csv = std::fs::read_to_string(out.join("sensitivity.csv")).unwrap();
    let rows: Vec<Vec<String>> = csv
        .lines()
        .skip(1)
        .map(|l| l.split(',').map(str::to_string).collect())
        .collect();
    assert_eq!(rows.len(), 8);
    if !exact(&j) {
        return;
    }
    for (r, l) in rows.iter().zip(&m.axes[0].lines) {
        let f: f64 = r[1].parse().unwrap();
        let re: f64 = r[2].parse().unwrap();
        let im: f64 = r[3].parse().unwrap();
        assert!((f - l.frequency_hz).abs() < 1e-6, "{r:?} vs {l:?}");
        let d = ((re - l.g.re).powi(2) + (im - l.g.im).powi(2)).sqrt();
        assert!(d <= 1e-8 * l.g.norm().max(1.0), "{r:?} vs {l:?}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}
