//! `amb-hil check`: bus load of the shipped rigs against hand-computed frame times, and the
//! verdicts (fits / warns / fails with one line and exit 1).
//!
//! Hand arithmetic (worst-case stuffing, see `src/can/busload.rs`), 11-bit ids:
//!
//! * FD, 32 bytes, 1 + 8 Mbit/s: nominal 17 + floor(16/4) + 13 = 34 bits → 34 µs; data
//!   5 + 256 = 261, stuff floor((17 + 261 − 1)/4) − 4 = 65, CRC-21 field 4 + 21 + 7 = 32 →
//!   358 bits → 44.75 µs; frame 78.75 µs.
//! * FD, 12 bytes: data 5 + 96 = 101, stuff floor(117/4) − 4 = 25, CRC-17 field 4 + 17 + 6 =
//!   27 → 153 bits → 19.125 µs; frame 53.125 µs.
//! * FD, 8 bytes: data 69 + (floor(85/4) − 4 = 17) + 27 = 113 bits → 14.125 µs; 48.125 µs.
//! * RSM FD rig at 5 kHz: 5000 × (78.75 + 53.125) µs + 2 × 100 × 48.125 µs
//!   = 0.659375 + 0.009625 = 66.9 %; at 10 kHz 132.8 %. Highest rate:
//!   (1 − 0.009625) / 131.875 µs = 7510 Hz.
//! * Classic, 8 bytes, 1 Mbit/s: 135 bits = 135 µs. RSM classic rig at 1 kHz: 6 loop frames
//!   × 135 µs × 1000 + 2 × 100 × 135 µs = 0.81 + 0.027 = 83.7 % (warning); at 5 kHz 407.7 %.

use std::path::Path;
use std::process::Command;

fn check(rig: &str, extra: &[&str]) -> (i32, String, String) {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let out = Command::new(env!("CARGO_BIN_EXE_amb-hil"))
        .args(["-q", "check", "--rig"])
        .arg(root.join(rig))
        .args(extra)
        .output()
        .unwrap();
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

fn json(rig: &str, extra: &[&str]) -> (i32, serde_json::Value) {
    let mut args = vec!["--json"];
    args.extend_from_slice(extra);
    let (code, out, _) = check(rig, &args);
    (code, serde_json::from_str(&out).unwrap())
}

fn close(a: &serde_json::Value, b: f64) {
    let a = a.as_f64().unwrap();
    assert!((a - b).abs() < 1e-9 * b.abs().max(1.0), "{a} vs {b}");
}

#[test]
fn rsm_fd_rig_fits_at_5_khz() {
    let (code, r) = json("hil/rsm.toml", &[]);
    assert_eq!(code, 0);
    assert_eq!(r["verdict"], "ok");
    let msgs = r["messages"].as_array().unwrap();
    let time = |name: &str| &msgs.iter().find(|m| m["message"] == name).unwrap()["frame_time_us"];
    close(time("EMU_LOOP"), 78.75);
    close(time("CTRL_LOOP"), 53.125);
    close(time("DRIVE_CMD"), 48.125);
    close(time("EMU_STATUS"), 48.125);
    // Loop frames at 5 kHz plus three 10 ms frames (EMU_STATUS, DRIVE_CMD, CTRL_HEARTBEAT).
    close(&r["tx_load"], 0.39375 + 0.0048125);
    close(&r["rx_load"], 0.265625 + 0.009625);
    close(&r["total_load"], 0.669 + 0.0048125);
    close(&r["max_rate_hz"], (1.0 - 3.0 * 0.0048125) / 131.875e-6);
    let (code, table, _) = check("hil/rsm.toml", &[]);
    assert_eq!(code, 0);
    assert!(table.contains("total 67.4 % (ok)"), "{table}");
}

#[test]
fn rsm_fd_rig_does_not_fit_at_10_khz() {
    let (code, out, err) = check("hil/rsm.toml", &["--rate-hz", "10000"]);
    assert_eq!(code, 1, "{out}{err}");
    let lines: Vec<&str> = err.lines().collect();
    assert_eq!(lines.len(), 1, "{err}");
    assert!(
        lines[0].contains("133.3 %") && lines[0].contains("7473 Hz"),
        "{err}"
    );
    assert!(out.contains("only 1 of the 2 loop frames"), "{out}");
}

#[test]
fn classic_rig_warns_at_1_khz_and_fails_at_5_khz() {
    let (code, r) = json("hil/rsm-classic.toml", &[]);
    assert_eq!(code, 0);
    assert_eq!(r["verdict"], "warning");
    // Six 135 µs loop frames at 1 kHz plus three 10 ms ones.
    close(&r["total_load"], 0.81 + 3.0 * 0.0135);
    assert!(r["load_as_fd"].as_f64().unwrap() < 0.35);
    let (code, r) = json("hil/rsm-classic.toml", &["--rate-hz", "5000"]);
    assert_eq!(code, 1);
    assert_eq!(r["verdict"], "overload");
    close(&r["total_load"], 4.05 + 3.0 * 0.0135);
    let advice = r["advice"].to_string();
    assert!(advice.contains("CAN FD"), "{advice}");
}

#[test]
fn bad_rig_is_exit_2_with_one_line() {
    let dir = std::env::temp_dir().join(format!("amb-hil-check-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let text = std::fs::read_to_string(root.join("hil/rsm.toml"))
        .unwrap()
        .replace(
            "../dbc/amb-hil-fd.dbc",
            &root.join("dbc/amb-hil-fd.dbc").to_string_lossy(),
        )
        .replace("EMU_LOOP.LowerDispY", "EMU_LOOP.Nope");
    let rig = dir.join("bad.toml");
    std::fs::write(&rig, text).unwrap();
    let (code, _, err) = check(rig.to_str().unwrap(), &[]);
    std::fs::remove_dir_all(&dir).unwrap();
    assert_eq!(code, 2);
    assert_eq!(err.lines().count(), 1, "{err}");
    assert!(err.contains("can.map.sensor.lower.y"), "{err}");
}

/// `check --scenario` validates a scenario's faults against the rig as `run` will: a bad
/// target or kind is one line naming the scenario file, the line and the key, exit 2; the
/// shipped fault scenarios pass.
#[test]
fn fault_scenarios_are_checked_against_the_rig() {
    let dir = std::env::temp_dir().join(format!("amb-hil-check-faults-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    for (body, says) in [
        (
            "kind = \"sensor.stuck\"\ntarget = \"sensor.middle.x\"\nvalue_m = 0.0\n",
            "no [[sensor]] named `middle`",
        ),
        ("kind = \"sensor.melt\"\n", "is not a fault kind"),
        ("kind = \"bus.delay\"\nperiods = 65\n", "not in 1 … 64"),
        (
            "kind = \"rotor.unbalance\"\ntarget = \"disk.nope\"\nmagnitude_kg_m = 0.01\n",
            "no Disk station `nope`",
        ),
        (
            "kind = \"touchdown.rub\"\ntarget = \"touchdown.7\"\noffset_m = 1e-4\n",
            "touchdown.<k>",
        ),
    ] {
        let sc = dir.join("bad.toml");
        std::fs::write(
            &sc,
            format!("[scenario]\nduration_s = 1.0\n\n[[fault]]\n{body}"),
        )
        .unwrap();
        let (code, _, err) = check("hil/rsm.toml", &["--scenario", sc.to_str().unwrap()]);
        assert_eq!(code, 2, "{body}: {err}");
        assert_eq!(err.lines().count(), 1, "{err}");
        assert!(err.contains("bad.toml:") && err.contains("fault"), "{err}");
        assert!(err.contains(says), "{body}: {err}");
    }
    let _ = std::fs::remove_dir_all(&dir);
    for f in ["sensors", "bus", "amplifiers", "mechanics", "controller"] {
        let (code, _, err) = check(
            "hil/rsm.toml",
            &["--scenario", &format!("hil/scenarios/faults/{f}.toml")],
        );
        assert_eq!(code, 0, "{f}: {err}");
    }
}
