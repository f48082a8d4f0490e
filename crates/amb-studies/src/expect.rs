//! Checking a scenario's expectations ([`amb_rig::expect`]) against what a run left: its
//! summary, its telemetry and, for the fault-related ones, the rehearsal's reading of each
//! fault ([`crate::rehearse::analyse`]). Every check says what it measured beside its limit,
//! in words a CI report can show ("measured 38.2 µm, limit 60.0 µm").

use amb_emu::runtime::Summary;
use amb_rig::expect::{length_text, Counter, DisplacementLimit, ExpectKind, Expectation, Window};
use amb_rig::zones::vibration_zone;

use crate::rehearse::FaultOutcome;
use crate::{Error, Result};

/// One expectation, checked.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Check {
    /// The expectation's name.
    pub name: String,
    /// Where it is stated: `file:line`.
    pub at: String,
    /// What the run showed.
    pub measured: String,
    /// What it had to be.
    pub limit: String,
    /// Met.
    pub passed: bool,
}

impl Check {
    /// "measured X, limit Y".
    pub fn message(&self) -> String {
        format!("measured {}, limit {}", self.measured, self.limit)
    }
}

/// A run's telemetry by column name (`time`, `sensor_<name>_x|y`, `touchdown<k>_normal`, …).
pub struct Telemetry<'a> {
    /// Column names.
    pub names: &'a [String],
    /// Columns, in the order of `names`.
    pub cols: &'a [Vec<f64>],
}

impl Telemetry<'_> {
    fn col(&self, name: &str) -> Option<&[f64]> {
        self.names
            .iter()
            .position(|n| n == name)
            .map(|i| &self.cols[i][..])
    }

    /// Rows whose time is in `w`.
    fn rows(&self, w: &Window) -> Vec<usize> {
        self.col("time").map_or_else(Vec::new, |t| {
            (0..t.len()).filter(|&k| w.contains(t[k])).collect()
        })
    }

    /// Largest √(x² + y²) of sensor `s` over `rows`, m (None: no such sensor).
    fn peak_radius_m(&self, s: &str, rows: &[usize]) -> Option<f64> {
        let x = self.col(&format!("sensor_{s}_x"))?;
        let y = self.col(&format!("sensor_{s}_y"))?;
        Some(rows.iter().fold(0.0f64, |m, &k| m.max(x[k].hypot(y[k]))))
    }

    /// Contact onsets over `rows`: per touchdown bearing, the rows at which its normal force
    /// turns positive (not the first row: a contact at the start is none), summed — the
    /// summary's `touchdown_contacts` rule, row by row.
    fn contact_onsets(&self, rows: &[usize]) -> u64 {
        let mut n = 0;
        let mut k = 0;
        while let Some(f) = self.col(&format!("touchdown{k}_normal")) {
            n += rows
                .iter()
                .filter(|&&r| r > 0 && f[r] > 0.0 && f[r - 1] <= 0.0)
                .count() as u64;
            k += 1;
        }
        n
    }
}

/// What an emulator run left for its expectations.
pub struct Evidence<'a> {
    /// The loop's summary.
    pub summary: &'a Summary,
    /// Its telemetry (None: not written; expectations on it are then an error).
    pub telemetry: Option<Telemetry<'a>>,
    /// The rehearsal's reading of each fault (recovery), in scenario order.
    pub faults: &'a [FaultOutcome],
}

/// Checks every expectation against an emulator run; an expectation the evidence cannot
/// answer (no telemetry, no such sensor) is an error naming it.
pub fn check(expectations: &[Expectation], ev: &Evidence) -> Result<Vec<Check>> {
    expectations.iter().map(|e| check_one(e, ev)).collect()
}

/// (measured, limit, passed) of one expectation.
type Outcome = (String, String, bool);

pub(crate) fn check_one(e: &Expectation, ev: &Evidence) -> Result<Check> {
    let at = format!("{}:{}", e.file.display(), e.line);
    let unanswerable = |why: String| Error::Usage(format!("{at}: expectation `{}`: {why}", e.name));
    let telemetry = || {
        ev.telemetry
            .as_ref()
            .ok_or_else(|| unanswerable("needs the run's telemetry (`--log DIR`)".into()))
    };
    let (measured, limit, passed) = match &e.kind {
        ExpectKind::NoTrip { window } => no_trip(ev.summary, window),
        ExpectKind::Trip {
            fault,
            cause,
            within_s,
            released_within_s,
        } => trip(
            ev,
            fault.as_deref(),
            cause.as_deref(),
            *within_s,
            *released_within_s,
        ),
        ExpectKind::PeakDisplacement {
            sensor,
            limit,
            window,
        } => {
            let t = telemetry()?;
            let peak = t
                .peak_radius_m(sensor, &t.rows(window))
                .ok_or_else(|| unanswerable(format!("the telemetry has no sensor `{sensor}`")))?;
            match limit {
                DisplacementLimit::MaxM(m) => (
                    length_text(peak),
                    format!("{} ({})", length_text(*m), window.text()),
                    peak <= *m,
                ),
                DisplacementLimit::Zone(z) => {
                    let c = ev.summary.clearance_m.ok_or_else(|| {
                        unanswerable("the rig has no touchdown bearings: no zone".into())
                    })?;
                    let v = vibration_zone(peak, c);
                    (
                        format!(
                            "{:.1} µm = {:.3}·C_min, zone {}",
                            peak * 1e6,
                            v.fraction_of_clearance,
                            v.zone.letter()
                        ),
                        format!("zone {} or better ({})", z.letter(), window.text()),
                        v.zone <= *z,
                    )
                }
            }
        }
        ExpectKind::Contacts { max, window } => {
            let t = telemetry()?;
            let n = t.contact_onsets(&t.rows(window));
            (
                format!("{n} onsets"),
                format!("≤ {max} ({})", window.text()),
                n <= *max,
            )
        }
        ExpectKind::Recovery { fault, within_s } => {
            let f = ev.faults.iter().find(|f| &f.name == fault).ok_or_else(|| {
                unanswerable(format!("no reading of fault `{fault}` (it never started?)"))
            })?;
            recovery(f, *within_s)
        }
        ExpectKind::Count { counter, max } => {
            let n = count(ev.summary, counter);
            (format!("{n}"), format!("≤ {max}"), n <= *max)
        }
        ExpectKind::Sensitivity { .. } => {
            // The parser keeps this kind out of scenarios; the sensitivity measurement checks
            // it itself (`commission::verdict`).
            return Err(unanswerable(
                "only `commission sensitivity` measures the sensitivity".into(),
            ));
        }
    };
    Ok(Check {
        name: e.name.clone(),
        at,
        measured,
        limit,
        passed,
    })
}

/// No trip in `window`.
fn no_trip(s: &Summary, window: &Window) -> Outcome {
    let trips: Vec<_> = s
        .supervision
        .trips
        .iter()
        .filter(|t| window.contains(t.time_s))
        .collect();
    (
        match trips.first() {
            None => "no trip".to_string(),
            Some(t) => format!(
                "{} trip(s), the first {} at {:.4} s",
                trips.len(),
                cause_name(t),
                t.time_s
            ),
        },
        format!("no trip ({})", window.text()),
        trips.is_empty(),
    )
}

/// When fault `name` first started and ended, s: the rehearsal's reading of it, else the
/// summary's fault log.
fn fault_times(ev: &Evidence, name: &str) -> Option<(f64, Option<f64>)> {
    if let Some(f) = ev.faults.iter().find(|f| f.name == name) {
        return Some((f.start_s, f.end_s));
    }
    let log = &ev.summary.faults;
    let i = log.faults.iter().position(|f| f.name == name)?;
    let first = log.events.iter().find(|x| x.fault == i && x.active)?;
    let end = log
        .events
        .iter()
        .find(|x| x.fault == i && !x.active && x.step >= first.step)
        .map(|x| x.time_s);
    Some((first.time_s, end))
}

/// The first trip (of `cause`) from the fault's start on, within `within_s`, released within
/// `released_within_s` if given.
fn trip(
    ev: &Evidence,
    fault: Option<&str>,
    cause: Option<&str>,
    within_s: f64,
    released_within_s: Option<f64>,
) -> Outcome {
    let s = ev.summary;
    let start = match fault {
        None => 0.0,
        Some(f) => match fault_times(ev, f) {
            Some((t, _)) => t,
            None => {
                return (
                    format!("`{f}` never started"),
                    format!("a trip within {within_s} s of its start"),
                    false,
                )
            }
        },
    };
    let limit = format!(
        "a {}trip ≤ {within_s} s after {start:.4} s{}",
        cause.map_or(String::new(), |c| format!("{c} ")),
        released_within_s.map_or(String::new(), |r| format!(", released ≤ {r} s after it"))
    );
    let found = s
        .supervision
        .trips
        .iter()
        .find(|t| t.time_s >= start - 1e-9 && cause.is_none_or(|c| cause_name(t) == c));
    let Some(t) = found else {
        return ("no such trip".to_string(), limit, false);
    };
    let after = t.time_s - start;
    let released_after = t.released_step.map(|r| r as f64 / s.rate_hz - t.time_s);
    let ok_release = match (released_within_s, released_after) {
        (None, _) => true,
        (Some(lim), Some(r)) => r <= lim + 1e-9,
        (Some(_), None) => false,
    };
    (
        format!(
            "{} trip {:.4} s after{}",
            cause_name(t),
            after,
            match released_after {
                Some(r) => format!(", released {r:.4} s after it"),
                None => ", not released".to_string(),
            }
        ),
        limit,
        after <= within_s + 1e-9 && ok_release,
    )
}

/// Every reading back within its band `within_s` after the fault's end.
fn recovery(f: &FaultOutcome, within_s: f64) -> Outcome {
    (
        match (f.end_s, f.recovered_after_s) {
            (None, _) => "the fault did not end".to_string(),
            _ if !f.judged => "not judged: the rotor was beyond the band's cap before it".into(),
            (_, None) => "not back within the band".to_string(),
            (_, Some(r)) => format!("back {r:.4} s after its end"),
        },
        format!("back ≤ {within_s} s after its end"),
        f.recovered_after_s.is_some_and(|r| r <= within_s + 1e-9),
    )
}

/// The summary's value of `counter`.
fn count(s: &Summary, counter: &Counter) -> u64 {
    let st = &s.supervision.statuses;
    match counter {
        Counter::Overruns => s.overruns,
        Counter::KernelDrops => s.rx.kernel_drops,
        Counter::LockstepTimeouts => s.lockstep_timeouts,
        Counter::E2e(k) => match k.as_str() {
            "ok" => st.ok,
            "ok_some_lost" => st.ok_some_lost,
            "repeated" => st.repeated,
            "wrong_sequence" => st.wrong_sequence,
            "wrong_crc" => st.wrong_crc,
            _ => st.no_new_data,
        },
    }
}

/// A trip's cause as the summary names it.
fn cause_name(t: &amb_emu::runtime::TripReport) -> String {
    serde_json::to_value(t.cause)
        .ok()
        .and_then(|v| v.as_str().map(str::to_owned))
        .unwrap_or_default()
}

/// Refuses, before anything runs, the expectations an offline run cannot answer (trips,
/// recovery, counters: no bus, supervision or faults there).
pub fn refuse_emulator_only(expectations: &[Expectation]) -> Result<()> {
    match expectations.iter().find(|e| e.kind.needs_the_emulator()) {
        None => Ok(()),
        Some(e) => Err(Error::Config {
            file: e.file.clone(),
            line: e.line,
            key: "expect".into(),
            message: format!(
                "`{}`: an offline run has no bus, supervision or faults; this expectation \
                 needs `run` or `rehearse`",
                e.name
            ),
        }),
    }
}

/// Refuses, before anything runs, expectations on the telemetry of a run that writes none.
pub fn require_telemetry(expectations: &[Expectation], logged: bool) -> Result<()> {
    let on_telemetry = |e: &&Expectation| {
        matches!(
            e.kind,
            ExpectKind::PeakDisplacement { .. }
                | ExpectKind::Contacts { .. }
                | ExpectKind::Recovery { .. }
        )
    };
    match expectations.iter().find(on_telemetry) {
        Some(e) if !logged => Err(Error::Usage(format!(
            "{}:{}: expectation `{}` reads the telemetry: give `--log DIR`",
            e.file.display(),
            e.line,
            e.name
        ))),
        _ => Ok(()),
    }
}

/// The scenario's expectations checked after an emulator run (`amb-hil run`): the summary,
/// and with `log` its telemetry and the rehearsal's reading of each fault.
pub fn check_run(
    expectations: &[Expectation],
    summary: &Summary,
    log: Option<&std::path::Path>,
) -> Result<Vec<Check>> {
    if expectations.is_empty() {
        return Ok(Vec::new());
    }
    let table = match log {
        Some(dir) => Some(amb_emu::telemetry::read_columns(
            &dir.join("telemetry.csv"),
        )?),
        None => None,
    };
    let faults = table
        .as_ref()
        .map_or_else(Vec::new, |(n, c)| crate::rehearse::analyse(summary, n, c));
    check(
        expectations,
        &Evidence {
            summary,
            telemetry: table
                .as_ref()
                .map(|(names, cols)| Telemetry { names, cols }),
            faults: &faults,
        },
    )
}

/// Checks the expectations an offline run can answer (peak displacement, contacts) against
/// its telemetry; `clearance_m` for zones.
pub fn check_offline(
    expectations: &[Expectation],
    telemetry: &Telemetry,
    clearance_m: Option<f64>,
) -> Result<Vec<Check>> {
    let summary = Summary {
        clearance_m,
        ..Summary::default()
    };
    let ev = Evidence {
        summary: &summary,
        telemetry: Some(Telemetry {
            names: telemetry.names,
            cols: telemetry.cols,
        }),
        faults: &[],
    };
    expectations
        .iter()
        .map(|e| {
            if e.kind.needs_the_emulator() {
                Err(Error::Config {
                    file: e.file.clone(),
                    line: e.line,
                    key: "expect".into(),
                    message: format!(
                        "`{}`: an offline run has no bus, supervision or faults; this \
                         expectation needs `run` or `rehearse`",
                        e.name
                    ),
                })
            } else {
                check_one(e, &ev)
            }
        })
        .collect()
}

/// The lines of a list of checks for people: one per check, ✓ or ✗, measured and limit.
pub fn lines(checks: &[Check]) -> Vec<String> {
    checks
        .iter()
        .map(|c| {
            format!(
                "{} {}: {}",
                if c.passed { "pass" } else { "FAIL" },
                c.name,
                c.message()
            )
        })
        .collect()
}

/// The one-line error of failed checks (None: every one passed).
pub fn failure(context: &str, checks: &[Check]) -> Option<Error> {
    let failed: Vec<&Check> = checks.iter().filter(|c| !c.passed).collect();
    let first = failed.first()?;
    Some(Error::Run(format!(
        "{context}: {} of {} expectation(s) failed: `{}` ({}) at {}{}",
        failed.len(),
        checks.len(),
        first.name,
        first.message(),
        first.at,
        if failed.len() > 1 { "; …" } else { "" }
    )))
}

/// After a run: logs each check (stderr), writes the JUnit report of `suite` to `junit` if
/// asked, then gives the run's own failure (`suite.failure`) or else the first failed
/// expectation as the command's error.
pub fn conclude(suite: &crate::junit::RunSuite, junit: Option<&std::path::Path>) -> Result<()> {
    for l in lines(suite.checks) {
        tracing::info!("expectation: {l}");
    }
    if let Some(path) = junit {
        crate::junit::write(path, &[suite.suite()])?;
    }
    if let Some(f) = &suite.failure {
        return Err(Error::Run(f.clone()));
    }
    match failure(suite.scenario, suite.checks) {
        Some(e) => Err(e),
        None => Ok(()),
    }
}
