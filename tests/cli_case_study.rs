//! `amb-hil case-study` through the binary at `--duration-scale 0.01` (a 2.5 s run-up at
//! 10 Hz/s, 0.6 s subcritical runs): a smoke test of the pipeline — figures 1–6 as PNG and
//! SVG, `report.md` with the four statements and the verdict table, `case_study.json`. The
//! physics at the paper's rate is in `tests/case_study.rs`.

use std::process::Command;

#[test]
fn case_study_writes_figures_and_report() {
    let out = std::env::temp_dir().join(format!("amb-hil-case-study-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&out);
    let o = Command::new(env!("CARGO_BIN_EXE_amb-hil"))
        .args([
            "-q",
            "case-study",
            "--rig",
            "hil/rsm.toml",
            "--duration-scale",
            "0.01",
        ])
        .arg("--out")
        .arg(&out)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(
        o.status.success(),
        "{stdout}{}",
        String::from_utf8_lossy(&o.stderr)
    );
    assert!(stdout.contains("run-up δ = 0.05: 12500 steps"), "{stdout}");
    for p in amb_hil::cli::case_study::figure_paths(&out) {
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
    ] {
        assert!(report.contains(needle), "{needle}\n{report}");
    }
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("case_study.json")).unwrap())
            .unwrap();
    assert_eq!(json["runs"].as_array().unwrap().len(), 2);
    assert_eq!(json["subcritical"].as_array().unwrap().len(), 10);
    let _ = std::fs::remove_dir_all(&out);
}
