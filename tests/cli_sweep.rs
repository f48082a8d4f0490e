//! `amb-hil sweep` through the binary: a 2 × 2 product of a 0.1 s scenario run whole and in
//! two shards, `sweep merge` of the shards equal to the whole (simulation is deterministic:
//! seeded noise), and the refusals (duplicate shard, missing shard, another sweep).

use std::path::{Path, PathBuf};
use std::process::Command;

fn amb(args: &[&str]) -> (i32, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_amb-hil"))
        .arg("-q")
        .args(args)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .unwrap();
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

/// `amb-hil sweep merge DIRS… --out OUT`: (exit code, stderr).
fn merge(dirs: &[&Path], out: &Path) -> (i32, String) {
    let mut a = vec!["sweep", "merge"];
    a.extend(dirs.iter().map(|d| d.to_str().unwrap()));
    a.extend(["--out", out.to_str().unwrap()]);
    let (code, stdout, stderr) = amb(&a);
    (code, stdout + &stderr)
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("amb-hil-cli-sweep-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn rows(dir: &Path) -> Vec<serde_json::Value> {
    let text = std::fs::read_to_string(dir.join("sweep.json")).unwrap();
    let v: serde_json::Value = serde_json::from_str(&text).unwrap();
    v["rows"].as_array().unwrap().clone()
}

/// Row fields that do not depend on the machine's speed.
fn physics(r: &serde_json::Value) -> (u64, String, String, u64) {
    (
        r["variant"].as_u64().unwrap(),
        r["values"].to_string(),
        r["peak_displacement_m"].to_string(),
        r["steps"].as_u64().unwrap(),
    )
}

#[test]
fn sweep_shards_and_merge() {
    let base = tmp("base");
    let scenario = base.join("tiny.toml");
    std::fs::write(
        &scenario,
        "[scenario]\nname = \"tiny\"\nduration_s = 0.1\n[speed]\nstart_hz = 10.0\n",
    )
    .unwrap();
    let sc = scenario.to_str().unwrap();
    let common = [
        "sweep",
        "--rig",
        "hil/rsm.toml",
        "--scenario",
        sc,
        "--set",
        "inner_damping.log_decrement=0.05,0.1",
        "--set",
        "amplifier.dead_zone=0.05,0.2",
        "--jobs",
        "2",
    ];
    let run = |out: &Path, shard: Option<&str>| {
        let mut a: Vec<&str> = common.to_vec();
        a.extend(["--out", out.to_str().unwrap()]);
        if let Some(s) = shard {
            a.extend(["--shard", s]);
        }
        let (code, stdout, stderr) = amb(&a);
        assert_eq!(code, 0, "{stdout}{stderr}");
    };
    let whole = base.join("whole");
    let (s1, s2) = (base.join("s1"), base.join("s2"));
    run(&whole, None);
    run(&s1, Some("1/2"));
    run(&s2, Some("2/2"));

    let all = rows(&whole);
    assert_eq!(all.len(), 4);
    let idx: Vec<u64> = rows(&s1).iter().map(|r| physics(r).0).collect();
    assert_eq!(idx, vec![0, 2]);
    let idx: Vec<u64> = rows(&s2).iter().map(|r| physics(r).0).collect();
    assert_eq!(idx, vec![1, 3]);
    // Variant 3 = (0.1, 0.2): the second value of each list.
    assert_eq!(all[3]["values"], serde_json::json!(["0.1", "0.2"]));
    assert!(all
        .iter()
        .all(|r| r["fault"].is_null() && r["steps"] == 500));

    let csv = std::fs::read_to_string(whole.join("sweep.csv")).unwrap();
    let mut lines = csv.lines();
    assert_eq!(
        lines.next().unwrap(),
        "variant,inner_damping.log_decrement,amplifier.dead_zone,steps,wall_s,\
         real_time_factor,peak_lower_m,peak_upper_m,contact_events,fault"
    );
    assert_eq!(lines.count(), 4);

    let merged = base.join("merged");
    let (code, err) = merge(&[&s2, &s1], &merged);
    assert_eq!(code, 0, "{err}");
    let m: Vec<_> = rows(&merged).iter().map(physics).collect();
    let w: Vec<_> = all.iter().map(physics).collect();
    assert_eq!(m, w);

    for (dirs, needle) in [
        (vec![&s1, &s1], "appears twice"),
        (vec![&s1], "2 variant(s) missing: 1, 3"),
        (vec![&whole, &s1], "appears twice"),
    ] {
        let (code, err) = merge(
            &dirs.iter().map(|d| d.as_path()).collect::<Vec<_>>(),
            &merged,
        );
        assert_eq!(code, 2, "{err}");
        assert!(err.contains(needle), "{err}");
    }
    let _ = std::fs::remove_dir_all(&base);
}

#[test]
fn sweep_refuses_bad_shards_and_sets() {
    for (args, needle) in [
        (vec!["--shard", "3/2"], "--shard `3/2`"),
        (
            vec!["--set", "inner_damping.log_decrement"],
            "expected KEY=V1",
        ),
        (vec!["--jobs", "0"], "--jobs"),
        // The same key twice would run one value and label another.
        (
            vec!["--set", "model.seed=1,2", "--set", "model.seed=3"],
            "--set model.seed: the key is given twice",
        ),
        // A misspelled key is refused before anything runs, naming the flag.
        (
            vec!["--set", "inner_damping.log_decrament=0.05,0.1"],
            "--set inner_damping.log_decrament=0.05: unknown field `log_decrament`",
        ),
        // A value out of its range, in any variant.
        (
            vec!["--set", "loop.rate_hz=5000,1e9"],
            "--set loop.rate_hz=1e9: 1e9 Hz is not in 1 … 100000 Hz",
        ),
    ] {
        let mut a = vec![
            "sweep",
            "--rig",
            "hil/rsm.toml",
            "--scenario",
            "hil/scenarios/constant-10hz.toml",
            "--out",
            "/nonexistent/never-written",
        ];
        a.extend(args);
        let (code, _, err) = amb(&a);
        assert_eq!(code, 2, "{err}");
        assert_eq!(err.trim_end().lines().count(), 1, "{err}");
        assert!(err.contains(needle), "{err}");
    }
}

/// A variant whose plant state diverged is reported as such in its row, and the sweep exits
/// 1 (after writing its table) instead of looking like a success.
#[test]
fn sweep_with_a_diverged_variant_exits_1() {
    let base = tmp("diverged");
    let scenario = base.join("short.toml");
    std::fs::write(
        &scenario,
        "[scenario]\nname = \"short\"\nduration_s = 0.05\n[speed]\nstart_hz = 0.0\n",
    )
    .unwrap();
    let out = base.join("out");
    // A linear lower bearing of 1e11 N/m at one substep: ω·h ≈ 4.5, the explicit step
    // diverges; 1e6 N/m is harmless.
    let (code, stdout, stderr) = amb(&[
        "sweep",
        "--rig",
        "hil/rsm.toml",
        "--scenario",
        scenario.to_str().unwrap(),
        "--set",
        "bearing[0].type=\"linear\"",
        "--set",
        "bearing[0].stiffness=1e6,1e11",
        "--set",
        "loop.substeps=1",
        // The rig's dead space on the command eats the small noise-driven currents and
        // holds the rotor exactly at rest, where nothing can diverge: the explicit
        // instability needs them to seed it.
        "--set",
        "amplifier.input_dead_zone=0.0",
        "--jobs",
        "1",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(code, 1, "{stdout}{stderr}");
    assert!(
        stderr.contains("sweep: 1 of 2 variant(s) failed or did not run"),
        "{stderr}"
    );
    let r = rows(&out);
    assert!(r[0]["fault"].is_null(), "{:?}", r[0]);
    assert!(
        r[1]["fault"]
            .as_str()
            .unwrap()
            .contains("plant state is not finite"),
        "{:?}",
        r[1]
    );
    let _ = std::fs::remove_dir_all(&base);
}
