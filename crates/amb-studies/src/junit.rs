//! JUnit XML reports (`--junit FILE`), the report CI servers read: one `testsuite` per scenario
//! or measurement, one `testcase` per expectation or verdict, a failure saying "measured X,
//! limit Y", the suite's properties (rig, seed, version, whether the run repeats) and a
//! `system-out` pointing to the summary. The layout is that of Ant's JUnit formatter, which
//! GitLab, Jenkins and GitHub's report actions read; `tests/data/junit.xsd` states it.
//!
//! Written by hand: the document is a few fixed elements, and what needs care — escaping text
//! and attributes, and keeping out the characters XML 1.0 forbids — is [`escape`], tested
//! below; an XML crate would bring far more than it.

use std::fmt::Write as _;
use std::path::Path;

use crate::expect::Check;
use crate::{Error, Result};

/// One test case.
#[derive(Debug, Clone, PartialEq)]
pub struct Case {
    /// What it checks.
    pub name: String,
    /// Where it comes from (the scenario file and line, or the command).
    pub classname: String,
    /// Why it failed (None: it passed).
    pub failure: Option<String>,
}

impl From<&Check> for Case {
    fn from(c: &Check) -> Case {
        Case {
            name: c.name.clone(),
            classname: c.at.clone(),
            failure: (!c.passed).then(|| c.message()),
        }
    }
}

/// One test suite: a scenario, or a measurement.
#[derive(Debug, Clone, PartialEq)]
pub struct Suite {
    /// Its name.
    pub name: String,
    /// Wall time, s.
    pub time_s: f64,
    /// (name, value) properties.
    pub properties: Vec<(String, String)>,
    /// The cases.
    pub cases: Vec<Case>,
    /// Free text (where the summary is).
    pub system_out: String,
}

/// `text` for XML text or an attribute value: `& < > " '` as entities, the characters XML
/// 1.0 forbids (controls other than tab, newline and carriage return; U+FFFE, U+FFFF) as `?`.
pub fn escape(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    for ch in text.chars() {
        match ch {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&apos;"),
            '\t' | '\n' | '\r' => out.push(ch),
            c if (c as u32) < 0x20 || c == '\u{FFFE}' || c == '\u{FFFF}' => out.push('?'),
            c => out.push(c),
        }
    }
    out
}

/// The document of `suites`.
pub fn document(suites: &[Suite]) -> String {
    let mut x = String::from("<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n");
    let tests: usize = suites.iter().map(|s| s.cases.len()).sum();
    let failures: usize = suites
        .iter()
        .map(|s| s.cases.iter().filter(|c| c.failure.is_some()).count())
        .sum();
    let time: f64 = suites.iter().map(|s| s.time_s).sum();
    let _ = writeln!(
        x,
        "<testsuites name=\"amb-hil\" tests=\"{tests}\" failures=\"{failures}\" errors=\"0\" \
         time=\"{time:.3}\">"
    );
    for (id, s) in suites.iter().enumerate() {
        let failures = s.cases.iter().filter(|c| c.failure.is_some()).count();
        let _ = writeln!(
            x,
            "  <testsuite name=\"{}\" id=\"{id}\" tests=\"{}\" failures=\"{failures}\" \
             errors=\"0\" skipped=\"0\" time=\"{:.3}\">",
            escape(&s.name),
            s.cases.len(),
            s.time_s
        );
        x.push_str("    <properties>\n");
        for (k, v) in &s.properties {
            let _ = writeln!(
                x,
                "      <property name=\"{}\" value=\"{}\"/>",
                escape(k),
                escape(v)
            );
        }
        x.push_str("    </properties>\n");
        for c in &s.cases {
            let head = format!(
                "    <testcase name=\"{}\" classname=\"{}\" time=\"0\"",
                escape(&c.name),
                escape(&c.classname)
            );
            match &c.failure {
                None => {
                    let _ = writeln!(x, "{head}/>");
                }
                Some(m) => {
                    let _ = writeln!(
                        x,
                        "{head}>\n      <failure message=\"{}\" type=\"expectation\">{}</failure>\n    </testcase>",
                        escape(m),
                        escape(m)
                    );
                }
            }
        }
        let _ = writeln!(
            x,
            "    <system-out>{}</system-out>\n  </testsuite>",
            escape(&s.system_out)
        );
    }
    x.push_str("</testsuites>\n");
    x
}

/// Writes the document of `suites` to `path`.
pub fn write(path: &Path, suites: &[Suite]) -> Result<()> {
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
    }
    std::fs::write(path, document(suites)).map_err(|e| Error::io(path, e))
}

/// The suite of one run (`run`, `simulate`): a case for the run having completed (`failure`:
/// why not) and one per checked expectation.
pub struct RunSuite<'a> {
    /// The scenario's name.
    pub scenario: &'a str,
    /// The scenario file (the cases' class name where they have no line).
    pub scenario_file: &'a str,
    /// The rig file.
    pub rig: &'a str,
    /// The plant's seed.
    pub seed: u64,
    /// Whether the run repeats bit for bit (offline; lock-step with no wait timed out).
    pub repeatable: bool,
    /// The first case's name: what the run itself must do ("the run completes").
    pub completes: &'a str,
    /// Why the run did not do it (None: it did).
    pub failure: Option<String>,
    /// The expectations (and verdicts), checked.
    pub checks: &'a [Check],
    /// The suite's `system-out`: where the summary and the report are.
    pub system_out: String,
    /// Wall time, s.
    pub time_s: f64,
}

impl RunSuite<'_> {
    /// As a suite.
    pub fn suite(&self) -> Suite {
        let mut cases = vec![Case {
            name: self.completes.into(),
            classname: self.scenario_file.into(),
            failure: self.failure.clone(),
        }];
        cases.extend(self.checks.iter().map(Case::from));
        Suite {
            name: self.scenario.into(),
            time_s: self.time_s,
            properties: vec![
                ("rig".into(), self.rig.into()),
                ("seed".into(), self.seed.to_string()),
                ("version".into(), version()),
                ("repeatable".into(), self.repeatable.to_string()),
            ],
            cases,
            system_out: self.system_out.clone(),
        }
    }
}

/// The version property of every suite: the tool that wrote it.
pub fn version() -> String {
    format!("amb-hil {}", env!("CARGO_PKG_VERSION"))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Markup and forbidden characters never reach the document raw.
    #[test]
    fn text_is_escaped() {
        assert_eq!(
            escape("a<b & \"c\" 'd' >\u{1}\u{FFFF}\té"),
            "a&lt;b &amp; &quot;c&quot; &apos;d&apos; &gt;??\té"
        );
    }

    /// Counts add up per suite and overall; a failure carries its message.
    #[test]
    fn counts_and_failures() {
        let s = Suite {
            name: "faults-<bus>".into(),
            time_s: 1.5,
            properties: vec![("rig".into(), "rsm".into())],
            cases: vec![
                Case {
                    name: "ok".into(),
                    classname: "bus.toml:3".into(),
                    failure: None,
                },
                Case {
                    name: "late".into(),
                    classname: "bus.toml:9".into(),
                    failure: Some("measured 0.0202 s, limit 0.019 s".into()),
                },
            ],
            system_out: "summary: out/summary.json".into(),
        };
        let d = document(&[s]);
        assert!(
            d.contains("<testsuites name=\"amb-hil\" tests=\"2\" failures=\"1\""),
            "{d}"
        );
        assert!(d.contains(
            "<testsuite name=\"faults-&lt;bus&gt;\" id=\"0\" tests=\"2\" failures=\"1\""
        ));
        assert!(d.contains("<failure message=\"measured 0.0202 s, limit 0.019 s\""));
        assert!(d.contains("<property name=\"rig\" value=\"rsm\"/>"));
    }
}
