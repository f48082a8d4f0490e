//! The JUnit report of `amb-hil rehearse --junit FILE`, read the way CI servers read it: the
//! shipped controller scenario with one limit tightened (the trip within 19 ms; the 20 ms
//! watchdog trips at 20.2 ms) gives a report that validates against `tests/data/junit.xsd`
//! (`xmllint --schema`, installed by `hil/setup`) and that junitparser (PyPI, in the project
//! venv) reads back: one suite for the scenario with its rig, seed, version and whether the
//! run repeats, one case per expectation, the failed one saying "measured …, limit …".

mod common;

use std::path::Path;
use std::process::Command;

use common::cli::{amb, fresh_dir};

fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

#[test]
fn the_junit_report_validates_and_reads_back() {
    let dir = fresh_dir("junit", "rehearse");
    let shipped =
        std::fs::read_to_string(root().join("hil/scenarios/faults/controller.toml")).unwrap();
    let sc = dir.join("controller.toml");
    std::fs::write(
        &sc,
        shipped.replace("within_s = 0.021\n", "within_s = 0.019\n"),
    )
    .unwrap();
    let xml = dir.join("reports").join("junit.xml");
    let (code, _, err) = amb(&[
        "rehearse",
        "--rig",
        root().join("hil/rsm.toml").to_str().unwrap(),
        "--iface",
        "loopback",
        "--scenarios",
        sc.to_str().unwrap(),
        "--out",
        dir.join("out").to_str().unwrap(),
        "--junit",
        xml.to_str().unwrap(),
    ]);
    assert_eq!(code, 1, "{err}");
    let text = std::fs::read_to_string(&xml).unwrap();
    assert!(text.contains("failures=\"1\""), "{text}");
    common::tools::validate_junit(&xml);
    let Some(python) = common::tools::python_or_skip("junit_report") else {
        return;
    };
    let script = r#"
import sys
from junitparser import JUnitXml, Failure
x = JUnitXml.fromfile(sys.argv[1])
for s in x:
    props = {p.name: p.value for p in s.properties()}
    print("suite", s.name, s.tests, s.failures, props["rig"], props["seed"],
          props["version"], props["repeatable"])
    for c in s:
        f = [r for r in c.result if isinstance(r, Failure)]
        print("case", "FAIL" if f else "pass", f[0].message if f else "", "|", c.name)
"#;
    let o = Command::new(python)
        .arg("-c")
        .arg(script)
        .arg(&xml)
        .output()
        .unwrap();
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(
        o.status.success(),
        "junitparser: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    let lines: Vec<&str> = out.lines().collect();
    assert!(
        lines[0].starts_with("suite faults-controller 5 1 ")
            && lines[0].contains(" 1 amb-hil ")
            && lines[0].ends_with(" true"),
        "{out}"
    );
    let failed: Vec<&&str> = lines
        .iter()
        .filter(|l| l.starts_with("case FAIL"))
        .collect();
    assert_eq!(failed.len(), 1, "{out}");
    assert!(
        failed[0].contains("measured command_timeout trip 0.0202 s after")
            && failed[0].contains("limit a command_timeout trip ≤ 0.019 s"),
        "{out}"
    );
    assert_eq!(
        lines.iter().filter(|l| l.starts_with("case pass")).count(),
        4
    );
}
