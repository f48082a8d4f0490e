//! `amb-hil sweep` through the binary: a 2 × 2 product of a 0.1 s scenario run whole and in
//! two shards, `sweep merge` of the shards equal to the whole bit for bit (simulation is
//! deterministic: seeded noise), an empty shard, the sweep identified by content (the rig
//! given as `./hil/rsm.toml` is the same sweep; an edited rig at the same path is not), the
//! refusals (duplicate shard, missing shard, another sweep) and the outcome of each variant.

mod common;

use common::cli::{amb, amb_lines};

use std::path::{Path, PathBuf};

/// `amb-hil sweep merge DIRS… --out OUT`: (exit code, stderr).
fn merge(dirs: &[&Path], out: &Path) -> (i32, String) {
    let mut a = vec!["sweep", "merge"];
    a.extend(dirs.iter().map(|d| d.to_str().unwrap()));
    a.extend(["--out", out.to_str().unwrap()]);
    let (code, stdout, stderr) = amb(&a);
    (code, stdout + &stderr)
}

fn tmp(name: &str) -> PathBuf {
    common::cli::fresh_dir("cli-sweep", name)
}

fn rows(dir: &Path) -> Vec<serde_json::Value> {
    let text = std::fs::read_to_string(dir.join("sweep.json")).unwrap();
    let v: serde_json::Value = serde_json::from_str(&text).unwrap();
    v["rows"].as_array().unwrap().clone()
}

/// Row fields that do not depend on the machine's speed, the peaks as their bit patterns.
fn physics(r: &serde_json::Value) -> (u64, String, Vec<(String, u64)>, u64, String) {
    let peaks = r["peak_displacement_m"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| {
            (
                p[0].as_str().unwrap().to_string(),
                p[1].as_f64().unwrap().to_bits(),
            )
        })
        .collect();
    (
        r["variant"].as_u64().unwrap(),
        r["values"].to_string(),
        peaks,
        r["steps"].as_u64().unwrap(),
        r["outcome"].to_string(),
    )
}

/// `sweep.csv` without its wall-clock columns (`wall_s`, `real_time_factor`): every figure
/// as the binary printed it, the shortest decimal that reads back to the same bits, so a
/// 1-ulp change shows as another text whatever a JSON reader makes of it.
fn csv_without_timing(dir: &Path) -> Vec<String> {
    let csv = std::fs::read_to_string(dir.join("sweep.csv")).unwrap();
    let header: Vec<&str> = csv.lines().next().unwrap().split(',').collect();
    let keep: Vec<usize> = (0..header.len())
        .filter(|&i| header[i] != "wall_s" && header[i] != "real_time_factor")
        .collect();
    csv.lines()
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            keep.iter().map(|&i| f[i]).collect::<Vec<_>>().join(",")
        })
        .collect()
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
    let run = |out: &Path, shard: Option<&str>, rig: &str| -> String {
        let mut a: Vec<&str> = common.to_vec();
        a[2] = rig;
        a.extend(["--out", out.to_str().unwrap()]);
        if let Some(s) = shard {
            a.extend(["--shard", s]);
        }
        let (code, stdout, stderr) = amb(&a);
        assert_eq!(code, 0, "{stdout}{stderr}");
        stdout
    };
    let whole = base.join("whole");
    let (s1, s2, s3) = (base.join("s1"), base.join("s2"), base.join("s3"));
    run(&whole, None, "hil/rsm.toml");
    run(&s1, Some("1/3"), "hil/rsm.toml");
    // The same rig by another path: the same sweep.
    run(&s2, Some("2/3"), "./hil/rsm.toml");
    run(&s3, Some("3/3"), "hil/../hil/rsm.toml");

    let all = rows(&whole);
    assert_eq!(all.len(), 4);
    let idx: Vec<u64> = rows(&s1).iter().map(|r| physics(r).0).collect();
    assert_eq!(idx, vec![0, 3]);
    let idx: Vec<u64> = rows(&s2).iter().map(|r| physics(r).0).collect();
    assert_eq!(idx, vec![1]);
    // Variant 3 = (0.1, 0.2): the second value of each list.
    assert_eq!(all[3]["values"], serde_json::json!(["0.1", "0.2"]));
    assert!(all
        .iter()
        .all(|r| r["fault"].is_null() && r["steps"] == 500 && r["outcome"] == "ok"));

    let csv = std::fs::read_to_string(whole.join("sweep.csv")).unwrap();
    let mut lines = csv.lines();
    assert_eq!(
        lines.next().unwrap(),
        "variant,inner_damping.log_decrement,amplifier.dead_zone,steps,wall_s,\
         real_time_factor,peak_lower_m,peak_upper_m,contact_events,outcome,fault"
    );
    assert_eq!(lines.count(), 4);

    let merged = base.join("merged");
    let (code, err) = merge(&[&s2, &s3, &s1], &merged);
    assert_eq!(code, 0, "{err}");
    // Bit for bit, timings aside: the parsed peaks' bit patterns and the printed table.
    let m: Vec<_> = rows(&merged).iter().map(physics).collect();
    let w: Vec<_> = all.iter().map(physics).collect();
    assert_eq!(m, w);
    assert_eq!(csv_without_timing(&merged), csv_without_timing(&whole));

    for (dirs, needle) in [
        (vec![&s1, &s1], "appears twice"),
        (vec![&s1], "2 variant(s) missing: 1, 2"),
        (vec![&whole, &s1], "appears twice"),
    ] {
        let (code, err) = merge(
            &dirs.iter().map(|d| d.as_path()).collect::<Vec<_>>(),
            &merged,
        );
        assert_eq!(code, 2, "{err}");
        assert!(err.contains(needle), "{err}");
    }

    // More shards than variants: shard 5/5 of 4 is empty, says so, and merges as nothing.
    let s5 = base.join("s5");
    let mut a: Vec<&str> = common.to_vec();
    a.extend(["--shard", "5/5", "--out", s5.to_str().unwrap()]);
    let (code, stdout, stderr) = amb_lines(&a);
    assert_eq!(code, 0, "{stdout}{stderr}");
    assert!(
        stdout.contains("shard 5/5 has no variants (the sweep has 4;"),
        "{stdout}"
    );
    assert!(!stdout.contains("-0.00"), "{stdout}");
    assert!(rows(&s5).is_empty());
    let (code, err) = merge(&[&whole, &s5], &base.join("merged5"));
    assert_eq!(code, 0, "{err}");
    assert_eq!(rows(&base.join("merged5")).len(), 4);
    let _ = std::fs::remove_dir_all(&base);
}

/// A sweep is its content: the same rig file edited between two shards (one value changed,
/// same path) gives shards of two sweeps, which `sweep merge` refuses.
#[test]
fn merge_refuses_shards_of_an_edited_rig() {
    let base = tmp("edited");
    let scenario = base.join("tiny.toml");
    std::fs::write(
        &scenario,
        "[scenario]\nname = \"tiny\"\nduration_s = 0.02\n[speed]\nstart_hz = 10.0\n",
    )
    .unwrap();
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let text = std::fs::read_to_string(root.join("hil/rsm.toml"))
        .unwrap()
        .replace(
            "dbc = \"../dbc/amb-hil-fd.dbc\"",
            &format!("dbc = {:?}", root.join("dbc/amb-hil-fd.dbc")),
        );
    let rig = base.join("rig.toml");
    let shard = |k: &str, rig_text: &str| -> PathBuf {
        std::fs::write(&rig, rig_text).unwrap();
        let out = base.join(format!("s{}", &k[..1]));
        let (code, stdout, stderr) = amb(&[
            "sweep",
            "--rig",
            rig.to_str().unwrap(),
            "--scenario",
            scenario.to_str().unwrap(),
            "--set",
            "model.seed=1,2",
            "--jobs",
            "1",
            "--shard",
            k,
            "--out",
            out.to_str().unwrap(),
        ]);
        assert_eq!(code, 0, "{stdout}{stderr}");
        out
    };
    let s1 = shard("1/2", &text);
    // Comments and layout are not content.
    let s2 = shard("2/2", &format!("# a comment\n{text}\n\n"));
    let (code, err) = merge(&[&s1, &s2], &base.join("ok"));
    assert_eq!(code, 0, "{err}");
    let edited = text.replace("clearance = 2.5e-4           # m", "clearance = 2.4e-4");
    assert_ne!(edited, text);
    let s2 = shard("2/2", &edited);
    let (code, err) = merge(&[&s1, &s2], &base.join("refused"));
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("input 2 is of another sweep (id "), "{err}");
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
        stderr.contains(&format!(
            "sweep: 1 of 2 variant(s) failed (see {}): variant 1 (\"linear\", 1e11, 1, 0.0): \
             non-finite: plant state is not finite at step",
            out.join("sweep.csv").display()
        )),
        "{stderr}"
    );
    let r = rows(&out);
    assert!(r[0]["fault"].is_null(), "{:?}", r[0]);
    assert_eq!(r[0]["outcome"], "ok");
    assert_eq!(r[1]["outcome"], "non-finite");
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

/// A variant whose rotor reaches a catcher bearing says so in its row (`outcome` touchdown,
/// its contacts counted) and is a result, not a failure: exit 0. At 10 Hz the lower sensor's
/// orbit reaches about 11 µm, far inside the rig's 250 µm clearance and beyond a 5 µm one.
#[test]
fn sweep_rows_say_touchdown() {
    let base = tmp("touchdown");
    let scenario = base.join("tiny.toml");
    std::fs::write(
        &scenario,
        "[scenario]\nname = \"tiny\"\nduration_s = 0.1\n[speed]\nstart_hz = 10.0\n",
    )
    .unwrap();
    let out = base.join("out");
    let (code, stdout, stderr) = amb_lines(&[
        "sweep",
        "--rig",
        "hil/rsm.toml",
        "--scenario",
        scenario.to_str().unwrap(),
        "--set",
        "touchdown[0].clearance=2.5e-4,5e-6",
        "--jobs",
        "2",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{stdout}{stderr}");
    assert!(stdout.contains(": 1 ok, 1 touchdown; wrote"), "{stdout}");
    let r = rows(&out);
    let lower = |row: &serde_json::Value| row["peak_displacement_m"][0][1].as_f64().unwrap();
    assert_eq!(r[0]["peak_displacement_m"][0][0], "lower");
    assert_eq!(
        (r[0]["outcome"].as_str(), r[0]["contact_events"].as_u64()),
        (Some("ok"), Some(0))
    );
    assert!(lower(&r[0]) < 2.5e-4 && lower(&r[0]) > 5e-6, "{:?}", r[0]);
    assert_eq!(r[1]["outcome"], "touchdown");
    assert!(r[1]["contact_events"].as_u64().unwrap() > 0, "{:?}", r[1]);
    assert!(r[1]["fault"].is_null());
    let csv = std::fs::read_to_string(out.join("sweep.csv")).unwrap();
    assert!(csv.lines().nth(2).unwrap().contains(",touchdown,"), "{csv}");
    let _ = std::fs::remove_dir_all(&base);
}

/// Regressions: a scenario given by name (`constant-10hz`) ran its variants and then failed
/// reading the name as a file; a fault scenario ran every variant and reported them
/// `not-run` (exit 1). Now the name resolves once, before any work, and a scenario an
/// offline run cannot play is refused before anything runs (exit 2, naming its file).
#[test]
fn sweep_resolves_names_and_refuses_fault_scenarios_before_running() {
    let out = tmp("by-name");
    let (code, _, err) = amb(&[
        "sweep",
        "--rig",
        "hil/rsm.toml",
        "--scenario",
        "constant-10hz",
        "--set",
        "model.seed=1,2",
        "--out",
        out.to_str().unwrap(),
        "--jobs",
        "1",
    ]);
    assert_eq!(code, 0, "{err}");
    assert_eq!(rows(&out).len(), 2);
    let never = tmp("faults");
    let (code, _, err) = amb(&[
        "sweep",
        "--rig",
        "hil/rsm.toml",
        "--scenario",
        "hil/scenarios/faults/sensors.toml",
        "--set",
        "model.seed=1,2",
        "--out",
        never.to_str().unwrap(),
    ]);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("sensors.toml:") && err.contains("faults are played by the emulator"),
        "{err}"
    );
    assert!(!never.join("sweep.csv").exists(), "nothing ran");
}
