//! A short soak over vcan0 (CI's version of `hil/soak`): one round of the five fault
//! scenarios in real time at 500 Hz while four `cangen` processes flood the bus with garbage
//! (random ids, lengths, data and kinds, and wrong-kind / wrong-length frames on the ids the
//! emulator and the controller listen to). Zero crashes and zero lost telemetry rows; the
//! flood reached the bus and the emulator counted the garbage it was sent, without trusting
//! any of it. Takes about 25 s of wall time; nothing depends on the machine's speed except
//! that the loop keeps 500 Hz (its overruns are printed, not asserted: UML is slow).

mod common;

use std::path::Path;
use std::process::Command;

#[test]
fn soak_under_a_garbage_flood_loses_nothing() {
    let Some(iface) = common::vcan::vcan_iface_or_skip("soak_under_a_garbage_flood_loses_nothing")
    else {
        return;
    };
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let cangen = Command::new("sh")
        .args(["-c", "command -v cangen"])
        .output()
        .unwrap();
    assert!(
        cangen.status.success(),
        "cangen is missing: hil/setup installs can-utils"
    );
    let out = std::env::temp_dir().join(format!("amb-hil-vcan-soak-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&out);
    // 0.25 min: no second round starts after the first (≈ 19 s of scenarios).
    let run = Command::new(root.join("hil/soak"))
        .args(["--inner", "--minutes", "0.25", "--rate-hz", "500", "--bin"])
        .arg(env!("CARGO_BIN_EXE_amb-hil"))
        .arg("--out")
        .arg(&out)
        .env("AMB_HIL_VCAN_IFACE", &iface)
        .current_dir(root)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&run.stdout);
    let stderr = String::from_utf8_lossy(&run.stderr);
    eprintln!("{stdout}\n{stderr}");
    assert!(run.status.success(), "soak failed:\n{stdout}\n{stderr}");
    assert!(stdout.contains("\ncrashes: 0\n"), "{stdout}");
    assert!(stdout.contains("\nlost telemetry rows: 0\n"), "{stdout}");
    let j: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("report.json")).unwrap()).unwrap();
    assert_eq!(j["runs"], 5, "one round of five scenarios");
    assert_eq!(
        (j["crashed"].as_u64(), j["rows_lost"].as_u64()),
        (Some(0), Some(0))
    );
    let t = &j["totals"];
    let n = |k: &str| t[k].as_u64().unwrap_or_else(|| panic!("no total {k}: {t}"));
    assert!(
        n("bus.foreign_frames") > 1000,
        "the flood reached the bus: {t}"
    );
    assert!(
        n("rx.wrong_kind") > 0,
        "classic DRIVE_CMD frames counted: {t}"
    );
    assert!(
        n("rx.wrong_length") > 0,
        "8-byte CTRL_LOOP frames counted: {t}"
    );
    assert!(
        n("controller.rejected") > 0,
        "classic EMU_LOOP frames rejected: {t}"
    );
    assert_eq!(
        n("faults.activations"),
        24,
        "every fault of the five scenarios: {t}"
    );
    for r in j["last_round"].as_array().unwrap() {
        assert_eq!(r["completed"], true, "{r}");
        assert_eq!(r["telemetry_rows"], r["steps_expected"], "{r}");
    }
    let _ = std::fs::remove_dir_all(&out);
}
