//! `amb-hil commission … --expect FILE --junit FILE`: a commissioning measurement judged the
//! way CI judges it. The sensitivity's design target (`--target`) and a `--expect` file's
//! `sensitivity` expectations fail exactly the axes whose measured peak |G_s| (as
//! `sensitivity.json` states it) is beyond them, with exit 1 iff one does; a lift-off is
//! judged on its telemetry. The reports validate against `tests/data/junit.xsd` and read back
//! in junitparser; an ill-formed expectation file is exit 2 before anything runs.

mod common;

use std::path::Path;
use std::process::Command;

use common::cli::{amb, fresh_dir};

const EXPECT: &str = r#"
[[expect]]
kind = "sensitivity"
axis = "lower.x"
max_peak = 1.0

[[expect]]
kind = "sensitivity"
zone = "D"

[[expect]]
kind = "count"
counter = "lockstep_timeouts"
max = 0
"#;

/// `commission sensitivity` on two axes, a short multisine; returns (exit code, stderr).
fn sensitivity(extra: &[&str]) -> (i32, String) {
    let mut args = vec![
        "commission",
        "sensitivity",
        "--rig",
        "hil/rsm.toml",
        "--iface",
        "loopback",
        "--lockstep",
        "--axes",
        "lower.x,upper.y",
        "--band",
        "10-500",
        "--lines",
        "12",
    ];
    args.extend_from_slice(extra);
    let (code, _, err) = amb(&args);
    (code, err)
}

/// (name, failure message) of every case, read back by junitparser (None: no venv).
fn junitparser_cases(xml: &Path) -> Option<Vec<(String, String)>> {
    let python = common::tools::python_or_skip("commission_junit")?;
    let script = r#"
import sys
from junitparser import JUnitXml, Failure
for s in JUnitXml.fromfile(sys.argv[1]):
    props = {p.name: p.value for p in s.properties()}
    assert props["repeatable"] == "true" and props["seed"] == "1", props
    for c in s:
        f = [r for r in c.result if isinstance(r, Failure)]
        print(c.name + "\t" + (f[0].message if f else ""))
"#;
    let o = Command::new(python)
        .arg("-c")
        .arg(script)
        .arg(xml)
        .output()
        .unwrap();
    assert!(
        o.status.success(),
        "junitparser: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    Some(
        String::from_utf8_lossy(&o.stdout)
            .lines()
            .map(|l| {
                let (n, m) = l.split_once('\t').unwrap();
                (n.to_string(), m.to_string())
            })
            .collect(),
    )
}

#[test]
fn the_design_target_and_expectations_fail_exactly_the_axes_beyond_them() {
    let dir = fresh_dir("commission-junit", "sensitivity");
    let expect = dir.join("expect.toml");
    std::fs::write(&expect, EXPECT).unwrap();
    let out = dir.join("out");
    let xml = dir.join("report.xml");
    let (code, err) = sensitivity(&[
        "--target",
        "A",
        "--expect",
        expect.to_str().unwrap(),
        "--junit",
        xml.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    // What the measurement says, per axis.
    let j: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("sensitivity.json")).unwrap())
            .unwrap();
    let axes = j["axes"].as_array().unwrap();
    assert_eq!(axes.len(), 2);
    let beyond_a: Vec<&str> = axes
        .iter()
        .filter(|a| a["zone"] != "A")
        .map(|a| a["axis"].as_str().unwrap())
        .collect();
    for a in axes {
        assert_eq!(a["meets_target"], a["zone"] == "A", "{a}");
    }
    // max_peak = 1.0 fails lower.x (a sensitivity peak is at least 1) whatever the target.
    assert_eq!(code, 1, "{err}");
    assert!(
        err.contains("expectation(s) failed") || err.contains("ISO 14839-3 zone A"),
        "{err}"
    );
    common::tools::validate_junit(&xml);
    let text = std::fs::read_to_string(&xml).unwrap();
    // 1 measurement + 2 target + 1 + 2 (zone D on each axis) + 1 counter.
    assert!(text.contains("tests=\"7\""), "{text}");
    assert!(
        text.contains(&format!("failures=\"{}\"", 1 + beyond_a.len())),
        "{beyond_a:?}: {text}"
    );
    let Some(cases) = junitparser_cases(&xml) else {
        return;
    };
    let failed: Vec<&(String, String)> = cases.iter().filter(|c| !c.1.is_empty()).collect();
    for (name, msg) in &failed {
        assert!(msg.starts_with("measured peak |G_s| "), "{name}: {msg}");
    }
    for a in axes {
        let name = a["axis"].as_str().unwrap();
        let case = cases
            .iter()
            .find(|c| c.0 == format!("{name}: ISO 14839-3 zone A or better"))
            .unwrap();
        let peak = a["peak"].as_f64().unwrap();
        if beyond_a.contains(&name) {
            assert!(
                case.1.contains(&format!("measured peak |G_s| {peak:.2} "))
                    && case
                        .1
                        .ends_with("limit zone A or better (peak |G_s| < 3.00)"),
                "{case:?}"
            );
        } else {
            assert!(case.1.is_empty(), "{case:?}");
        }
    }
    let lower = cases
        .iter()
        .find(|c| c.0 == "lower.x: peak |G_s| ≤ 1.00")
        .unwrap();
    assert!(lower.1.ends_with("limit peak |G_s| ≤ 1.00"), "{lower:?}");
    assert_eq!(
        cases
            .iter()
            .filter(
                |c| c.0.ends_with("peak |G_s| in ISO 14839-3 zone D or better") && c.1.is_empty()
            )
            .count(),
        2,
        "{cases:?}"
    );
}

#[test]
fn a_lenient_target_passes_and_mistakes_are_exit_2_before_the_run() {
    let dir = fresh_dir("commission-junit", "lenient");
    let expect = dir.join("expect.toml");
    std::fs::write(
        &expect,
        EXPECT.replace("max_peak = 1.0", "max_peak = 100.0"),
    )
    .unwrap();
    let out = dir.join("out");
    let (code, err) = sensitivity(&[
        "--target",
        "D",
        "--expect",
        expect.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{err}");

    let bad = [
        (
            "[[expect]]\nkind = \"contacts\"\nmax = 0\n",
            ":2: expect[0].kind: `contacts` is not an expectation of `commission sensitivity`",
        ),
        (
            "[[expect]]\nkind = \"sensitivity\"\naxis = \"upper.x\"\nzone = \"A\"\n",
            ":2: axis: `upper.x` is not measured (--axes: lower.x, upper.y)",
        ),
        (
            "[[expect]]\nkind = \"sensitivity\"\nmax_peek = 3.0\n",
            ":3: expect[0].max_peek: unknown field `max_peek`",
        ),
    ];
    for (i, (text, want)) in bad.iter().enumerate() {
        let f = dir.join(format!("bad{i}.toml"));
        std::fs::write(&f, text).unwrap();
        let never = dir.join(format!("never{i}"));
        let (code, err) = sensitivity(&[
            "--expect",
            f.to_str().unwrap(),
            "--out",
            never.to_str().unwrap(),
        ]);
        assert_eq!(code, 2, "{text}: {err}");
        assert!(
            err.contains(&format!("{}{want}", f.display())),
            "{text}: {err}"
        );
        assert!(!never.exists(), "the measurement ran: {}", never.display());
    }
}

#[test]
fn a_lift_off_is_judged_on_its_telemetry() {
    let dir = fresh_dir("commission-junit", "lift-off");
    let expect = dir.join("expect.toml");
    std::fs::write(
        &expect,
        "[[expect]]\nkind = \"peak_displacement\"\nsensor = \"upper\"\nmax_m = 1e-9\n\
         [[expect]]\nkind = \"count\"\ncounter = \"overruns\"\nmax = 0\n",
    )
    .unwrap();
    let xml = dir.join("report.xml");
    let (code, _, err) = amb(&[
        "commission",
        "lift-off",
        "--rig",
        "hil/rsm.toml",
        "--iface",
        "loopback",
        "--lockstep",
        "--expect",
        expect.to_str().unwrap(),
        "--junit",
        xml.to_str().unwrap(),
        "--out",
        dir.join("out").to_str().unwrap(),
    ]);
    // The rotor leaves its catchers: a peak of 1 nm at the upper sensor cannot hold.
    assert_eq!(code, 1, "{err}");
    assert!(
        err.contains("1 of 2 expectation(s) failed: `upper sensor's peak radius ≤ 1.0 nm"),
        "{err}"
    );
    common::tools::validate_junit(&xml);
    let Some(cases) = junitparser_cases(&xml) else {
        return;
    };
    assert_eq!(cases.len(), 3, "{cases:?}");
    assert_eq!(
        cases[0],
        (
            "the rotor is levitating centred at the end".to_string(),
            String::new()
        )
    );
    assert!(cases[1].1.starts_with("measured "), "{cases:?}");
    assert!(cases[2].1.is_empty(), "{cases:?}");
}
