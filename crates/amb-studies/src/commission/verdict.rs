//! What a commissioning command is judged by, for a person and for CI: its own verdicts (the
//! design target per axis of a sensitivity measurement, a manoeuvre's success), the
//! expectations of `--expect FILE` ([`amb_rig::expect::load`]) and the JUnit suite of
//! `--junit FILE`. A failed verdict or expectation fails the command (exit 1), as a failed
//! case fails the report.

use std::path::Path;
use std::time::Instant;

use amb_rig::config::Rig;
use amb_rig::expect::{self, ExpectKind, Expectation, SensitivityLimit, Subject};
use amb_rig::zones::{db, Zone, SENSITIVITY_LIMITS};

use super::drop::{self, DropPlan};
use super::report::{self, MIN_COHERENCE};
use super::transient::{self, TransientPlan};
use super::{Measurement, Plan};
use crate::expect::{check_one, check_run, Check, Evidence};
use crate::junit::RunSuite;
use crate::{Error, Result};

/// How a commissioning command is judged besides its own verdicts.
#[derive(Debug, Clone, Copy)]
pub struct Judge<'a> {
    /// The rig file (the report's `rig` property).
    pub rig_file: &'a Path,
    /// `--expect FILE`: a file of `[[expect]]` tables.
    pub expect: Option<&'a Path>,
    /// `--junit FILE`: where the JUnit report goes.
    pub junit: Option<&'a Path>,
}

impl Judge<'_> {
    fn expectations(&self, subject: Subject) -> Result<Vec<Expectation>> {
        self.expect
            .map_or(Ok(Vec::new()), |p| expect::load(p, subject))
    }

    /// Logs the checks, writes the report if asked, and gives the command's error: the
    /// measurement's own failure first, else the first failed check.
    fn conclude(&self, v: Verdict, rig: &Rig, out: &Path, started: Instant) -> Result<()> {
        crate::expect::conclude(
            &RunSuite {
                scenario: v.command,
                scenario_file: v.command,
                rig: &self.rig_file.display().to_string(),
                seed: rig.plant_config().map_or(0, |p| p.seed),
                repeatable: v.repeatable,
                completes: v.completes,
                failure: v.failure,
                checks: &v.checks,
                system_out: format!("report: {}", out.join("report.md").display()),
                time_s: started.elapsed().as_secs_f64(),
            },
            self.junit,
        )
    }
}

/// What a finished measurement gives its judgement.
struct Verdict<'a> {
    /// `commission sensitivity`, … (the suite's name).
    command: &'a str,
    /// What the measurement itself must do (the first case).
    completes: &'a str,
    /// Whether the run repeats bit for bit.
    repeatable: bool,
    /// Why it did not (None: it did).
    failure: Option<String>,
    /// Its verdicts and expectations, checked.
    checks: Vec<Check>,
}

/// `amb-hil commission sensitivity`: the measurement, its files, and its judgement.
pub fn sensitivity(rig: &Rig, plan: &Plan, out: &Path, judge: &Judge) -> Result<()> {
    let expectations = judge.expectations(Subject::Sensitivity)?;
    refuse_unmeasured_axes(rig, plan, &expectations)?;
    let started = Instant::now();
    let m = super::measure(rig, plan)?;
    let files = report::write(&m, out)?;
    report::announce(&m, &files);
    let v = Verdict {
        command: "commission sensitivity",
        completes: "the measurement is valid (the rotor in ISO 14839-2 zone A while exciting)",
        repeatable: m.summary.repeatable(),
        failure: report::invalid(&m, out),
        checks: sensitivity_checks(&m, &expectations)?,
    };
    judge.conclude(v, rig, out, started)
}

/// `amb-hil commission lift-off|land`.
pub fn manoeuvre(rig: &Rig, plan: &TransientPlan, out: &Path, judge: &Judge) -> Result<()> {
    let expectations = judge.expectations(Subject::Manoeuvre)?;
    let started = Instant::now();
    let r = transient::run(rig, plan, out)?;
    let files = transient::write(&r, out)?;
    transient::announce(&r, &files);
    let v = Verdict {
        command: &format!("commission {}", plan.manoeuvre.name()),
        completes: match plan.manoeuvre {
            transient::Manoeuvre::LiftOff => "the rotor is levitating centred at the end",
            transient::Manoeuvre::Land => "the rotor rests on every touchdown bearing at the end",
        },
        repeatable: r.summary.repeatable(),
        failure: transient::failure(&r, out),
        checks: check_run(&expectations, &r.summary, Some(out))?,
    };
    judge.conclude(v, rig, out, started)
}

/// `amb-hil commission drop`.
pub fn drop_at_speed(rig: &Rig, plan: &DropPlan, out: &Path, judge: &Judge) -> Result<()> {
    let expectations = judge.expectations(Subject::Manoeuvre)?;
    let started = Instant::now();
    let r = drop::run(rig, plan, out)?;
    let files = drop::write(&r, out)?;
    drop::announce(&r, &files, out);
    let v = Verdict {
        command: "commission drop",
        completes: "the drop run completes",
        repeatable: r.summary.repeatable(),
        failure: None,
        checks: check_run(&expectations, &r.summary, Some(out))?,
    };
    judge.conclude(v, rig, out, started)
}

/// Refuses, before the measurement, a `sensitivity` expectation on an axis the plan does not
/// measure.
fn refuse_unmeasured_axes(rig: &Rig, plan: &Plan, expectations: &[Expectation]) -> Result<()> {
    let measured: Vec<String> = plan
        .axes
        .iter()
        .map(|&a| super::axis_name(rig, a))
        .collect();
    for e in expectations {
        if let ExpectKind::Sensitivity { axis: Some(n), .. } = &e.kind {
            if !measured.contains(n) {
                return Err(Error::Config {
                    file: e.file.clone(),
                    line: e.line,
                    key: "axis".into(),
                    message: format!("`{n}` is not measured (--axes: {})", measured.join(", ")),
                });
            }
        }
    }
    Ok(())
}

/// The sensitivity measurement's checks: the design target on each axis (with `--target`),
/// then each expectation — a `sensitivity` one once per axis it names, the others (trips,
/// counters) against the run's summary.
pub fn sensitivity_checks(m: &Measurement, expectations: &[Expectation]) -> Result<Vec<Check>> {
    let mut checks = Vec::new();
    if let Some(target) = m.plan.target {
        for a in &m.axes {
            checks.push(axis_check(
                a,
                &format!("{}: ISO 14839-3 zone {} or better", a.name, target.letter()),
                "--target".into(),
                &SensitivityLimit::Zone(target),
            ));
        }
    }
    let ev = Evidence {
        summary: &m.summary,
        telemetry: None,
        faults: &[],
    };
    for e in expectations {
        let ExpectKind::Sensitivity { axis, limit } = &e.kind else {
            checks.push(check_one(e, &ev)?);
            continue;
        };
        let at = format!("{}:{}", e.file.display(), e.line);
        let axes: Vec<_> = match axis {
            None => m.axes.iter().collect(),
            Some(n) => match m.axes.iter().find(|a| &a.name == n) {
                Some(a) => vec![a],
                None => {
                    return Err(Error::Usage(format!(
                        "{at}: expectation `{}`: axis `{n}` was not measured (measured: {})",
                        e.name,
                        m.axes
                            .iter()
                            .map(|a| a.name.as_str())
                            .collect::<Vec<_>>()
                            .join(", ")
                    )))
                }
            },
        };
        for a in axes {
            let name = if axis.is_some() {
                e.name.clone()
            } else {
                format!("{}: {}", a.name, e.name)
            };
            checks.push(axis_check(a, &name, at.clone(), limit));
        }
    }
    Ok(checks)
}

/// One axis's peak |G_s| (over lines with coherence ≥ [`MIN_COHERENCE`]) against `limit`.
fn axis_check(a: &super::AxisResult, name: &str, at: String, limit: &SensitivityLimit) -> Check {
    let limit_text = match limit {
        SensitivityLimit::MaxPeak(p) => format!("peak |G_s| ≤ {p:.2}"),
        SensitivityLimit::Zone(z) => format!(
            "zone {} or better{}",
            z.letter(),
            match SENSITIVITY_LIMITS.get(*z as usize) {
                Some(l) => format!(" (peak |G_s| < {l:.2})"),
                None => String::new(),
            }
        ),
    };
    let (measured, passed) = match a.peak(MIN_COHERENCE) {
        None => (format!("no line with coherence ≥ {MIN_COHERENCE}"), false),
        Some((g, f)) => {
            let zone = Zone::of(g, &SENSITIVITY_LIMITS);
            (
                format!(
                    "peak |G_s| {g:.2} ({:.1} dB) at {f:.1} Hz, zone {}",
                    db(g),
                    zone.letter()
                ),
                match limit {
                    SensitivityLimit::MaxPeak(p) => g <= *p,
                    SensitivityLimit::Zone(z) => zone <= *z,
                },
            )
        }
    };
    Check {
        name: name.to_string(),
        at,
        measured,
        limit: limit_text,
        passed,
    }
}
