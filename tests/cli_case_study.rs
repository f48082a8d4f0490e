//! `amb-hil case-study` through the binary: at `--duration-scale 0.01` (a 2.5 s run-up at
//! 10 Hz/s, 0.6 s subcritical runs) a smoke test of the pipeline — figures 1–6 as PNG and
//! SVG, `report.md` with the four statements and the verdict table, `case_study.json`; at the
//! paper's rate the verdicts against their snapshot `tests/data/case_study_verdicts.json`.
//! The physics behind them is in `tests/case_study.rs`.

mod common;

use std::path::Path;

use common::cli::{amb, fresh_dir, DIVERGING_OVERRIDES};

/// `amb-hil -q case-study --rig hil/rsm.toml --out OUT EXTRA…`: (exit code, stdout, stderr).
fn case_study(out: &Path, extra: &[&str]) -> (i32, String, String) {
    let mut args = vec![
        "case-study",
        "--rig",
        "hil/rsm.toml",
        "--out",
        out.to_str().unwrap(),
    ];
    args.extend(extra);
    amb(&args)
}

#[test]
fn case_study_writes_figures_and_report() {
    let out = fresh_dir("case-study", "smoke");
    let (code, stdout, stderr) = case_study(&out, &["--duration-scale", "0.01"]);
    assert_eq!(code, 0, "{stdout}{stderr}");
    assert!(stdout.contains("run-up δ = 0.05: 12500 steps"), "{stdout}");
    for p in amb_studies::case_study::figure_paths(&out) {
        assert!(p.exists(), "{}", p.display());
        assert!(p.with_extension("svg").exists(), "{}", p.display());
    }
    let report = std::fs::read_to_string(out.join("report.md")).unwrap();
    for needle in [
        "## (a)",
        "## (b)",
        "## (c)",
        "## (d)",
        "## Verdicts",
        "| (b) larger",
        "### The closed-loop stability map",
        "criterion",
        "observed",
        "verdict",
    ] {
        assert!(report.contains(needle), "{needle}\n{report}");
    }
    // ISO 14839-2: a row per run-up and sensor, its zone the one of its fraction of C_min.
    let rows: Vec<&str> = report
        .lines()
        .skip_while(|l| !l.starts_with("## Vibration zones (ISO 14839-2)"))
        .filter(|l| l.starts_with("| δ = "))
        .collect();
    assert_eq!(rows.len(), 4, "2 run-ups × 2 sensors\n{report}");
    for row in rows {
        let cells: Vec<&str> = row.split('|').map(str::trim).collect();
        let f: f64 = cells[4].parse().unwrap();
        let zone = ["A", "B", "C", "D"][[0.3, 0.4, 0.5].iter().filter(|&&l| f >= l).count()];
        assert_eq!(cells[5], zone, "{row}");
    }
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("case_study.json")).unwrap())
            .unwrap();
    assert_eq!(json["runs"].as_array().unwrap().len(), 2);
    assert_eq!(json["subcritical"].as_array().unwrap().len(), 10);
    let _ = std::fs::remove_dir_all(&out);
}

/// The verdicts of the whole case study (250 s run-ups at the paper's 0.1 Hz/s) equal the
/// checked-in snapshot: a model, rig or criterion change that moves a verdict fails here and
/// must update `tests/data/case_study_verdicts.json` on purpose (`AMB_HIL_BLESS=1`), with
/// the reason in its commit. About 2 CPU-minutes in a debug build.
#[test]
fn case_study_verdicts_match_the_snapshot() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let out = fresh_dir("case-study", "full");
    let (code, _, stderr) = case_study(&out, &[]);
    assert_eq!(code, 0, "{stderr}");
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("case_study.json")).unwrap())
            .unwrap();
    let got: Vec<(String, bool)> = json["verdicts"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| (v[0].as_str().unwrap().to_string(), v[1].as_bool().unwrap()))
        .collect();
    common::readme::check_or_bless("case-study-figures", &readme_figures(&json["quoted"]));
    let file = root.join("tests/data/case_study_verdicts.json");
    let mut snap: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&file).unwrap()).unwrap();
    if std::env::var_os("AMB_HIL_BLESS").is_some() {
        snap["verdicts"] = got
            .iter()
            .map(|(s, v)| serde_json::json!({"statement": s, "reproduced": v}))
            .collect();
        std::fs::write(&file, serde_json::to_string_pretty(&snap).unwrap() + "\n").unwrap();
        return;
    }
    let want: Vec<(String, bool)> = snap["verdicts"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| {
            (
                v["statement"].as_str().unwrap().to_string(),
                v["reproduced"].as_bool().unwrap(),
            )
        })
        .collect();
    assert_eq!(
        got,
        want,
        "the case study's verdicts moved: if that is deliberate, rerun with AMB_HIL_BLESS=1 \
         and commit tests/data/case_study_verdicts.json with the reason (report: {})",
        out.join("report.md").display()
    );
    let _ = std::fs::remove_dir_all(&out);
}

/// README "Case study"'s figures from the `quoted` record of `case_study.json`.
fn readme_figures(q: &serde_json::Value) -> String {
    let um = |v: &serde_json::Value| v.as_f64().map_or(f64::NAN, |m| m * 1e6);
    let pairs = |key: &str| -> Vec<(String, serde_json::Value)> {
        q[key]
            .as_array()
            .unwrap()
            .iter()
            .map(|p| (p[0].as_str().unwrap().to_string(), p[1].clone()))
            .collect()
    };
    let offsets = pairs("dead_space_offset_m")
        .iter()
        .map(|(b, m)| format!("{:.1} µm at the {b} bearing", um(m)))
        .collect::<Vec<_>>()
        .join(" and ");
    let sub = pairs("subcritical_5hz_m");
    let flex = pairs("flex_line_23hz")
        .iter()
        .map(|(sensor, hz)| match hz.as_f64() {
            Some(f) => format!("{f:.2} Hz at the {sensor} sensor"),
            None => format!("none at the {sensor} sensor"),
        })
        .collect::<Vec<_>>()
        .join(", ");
    let f = |key: &str| q[key].as_f64().unwrap_or(f64::NAN);
    let hand = q["hand_picked_log_decrement_23hz"]
        .as_f64()
        .map_or("(the rig's law has no linear damping)".to_string(), |l| {
            format!("{l:.2}")
        });
    format!(
        "Figures of this build (`tests/cli_case_study.rs` checks them against the full case \
         study; `hil/readme-figures` writes them): (a) the dead-space offset |x*| = k_i·D/k is \
         {offsets}; the largest radius at 5 Hz is {:.0} µm with the ideal amplifier and {:.0} / \
         {:.0} / {:.0} / {:.0} µm with the relay and no dead space / D/2 / D / 2·D. (c) The \
         first-flexural line at 23 Hz: {flex}; the map's closed-loop forward whirl of that mode \
         there: {:.2} Hz. (b, d) Its log decrement Λ at 23 Hz is {:.2} for δ = 0.05, and \
         δ = 0.05 more takes {:.3} off it; with the earlier hand-picked 3000 N·s/m its Λ there \
         is {hand}.\n",
        um(&sub[0].1),
        um(&sub[1].1),
        um(&sub[2].1),
        um(&sub[3].1),
        um(&sub[4].1),
        f("flex_whirl_23hz"),
        f("flex_log_decrement_23hz"),
        f("flex_log_decrement_drop_23hz"),
    )
}

/// Regression: a run whose plant state diverged (and so stopped early) left the case study
/// at exit 0 with verdicts drawn from it. Now the command still writes the report, the JSON
/// and the figures of what ran, lists the diverged runs in `report.md`, and exits 1 with one
/// error line naming the first of them. [`DIVERGING_OVERRIDES`] make every run diverge
/// within a few hundred steps.
#[test]
fn a_diverged_run_fails_the_case_study_after_writing_what_it_can() {
    let out = fresh_dir("case-study", "diverged");
    let mut extra = vec!["--duration-scale", "0.01"];
    extra.extend(DIVERGING_OVERRIDES);
    let (code, _, stderr) = case_study(&out, &extra);
    assert_eq!(code, 1, "{stderr}");
    let errors: Vec<&str> = stderr.lines().filter(|l| l.contains("error")).collect();
    assert_eq!(errors.len(), 1, "{stderr}");
    assert!(
        errors[0].contains("case study: run-up δ = 0.05 stopped at")
            && errors[0].contains("plant state is not finite")
            && errors[0].contains("more diverged runs"),
        "{stderr}"
    );
    let report = std::fs::read_to_string(out.join("report.md")).unwrap();
    assert!(report.contains("## Diverged runs"), "{report}");
    assert!(report.contains("12 of 12 runs stopped early"), "{report}");
    assert!(report.contains("* 5 Hz, relay, no dead space: plant state is not finite"));
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("case_study.json")).unwrap())
            .unwrap();
    assert!(json["runs"][1]["fault"].is_string(), "{}", json["runs"]);
    assert!(json["subcritical"]
        .as_array()
        .unwrap()
        .iter()
        .all(|s| s["fault"].is_string()));
    for p in amb_studies::case_study::figure_paths(&out) {
        assert!(p.exists(), "{}", p.display());
    }
    let _ = std::fs::remove_dir_all(&out);
}

/// The README's case-study verdicts are the snapshot's: a claim all of whose verdicts are
/// reproduced is listed under "Reproduced" only, one none of whose are under "Not
/// reproduced" only, and a mixed one under both.
#[test]
fn the_readme_states_the_snapshots_verdicts() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let snap: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(root.join("tests/data/case_study_verdicts.json")).unwrap(),
    )
    .unwrap();
    let readme = std::fs::read_to_string(root.join("README.md")).unwrap();
    let para = |head: &str| -> String {
        let from = readme
            .find(head)
            .unwrap_or_else(|| panic!("README: no `{head}`"));
        let rest = &readme[from + head.len()..];
        // The list item ends at the next item or at the blank line after the list.
        let end = [rest.find("\n* "), rest.find("\n\n")]
            .into_iter()
            .flatten()
            .min()
            .unwrap();
        rest[..end].to_string()
    };
    let (yes, no) = (para("* Reproduced:"), para("* Not reproduced:"));
    let mut claims: std::collections::BTreeMap<String, (usize, usize)> = Default::default();
    for v in snap["verdicts"].as_array().unwrap() {
        let letter = v["statement"].as_str().unwrap()[..3].to_string();
        let e = claims.entry(letter).or_default();
        if v["reproduced"].as_bool().unwrap() {
            e.0 += 1;
        } else {
            e.1 += 1;
        }
    }
    for (letter, (reproduced, not)) in claims {
        assert_eq!(
            yes.contains(&letter),
            reproduced > 0,
            "{letter} under Reproduced"
        );
        assert_eq!(
            no.contains(&letter),
            not > 0,
            "{letter} under Not reproduced"
        );
    }
}
