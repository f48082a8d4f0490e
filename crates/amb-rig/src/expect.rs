//! Expectations of a scenario (`[[expect]]`): what a run must show, stated in the scenario and
//! checked after `run`, `rehearse` and `simulate` (`amb_studies::expect`). Each names its
//! measured quantity and its limit; a failed one fails the command (exit 1), a misspelled or
//! ill-formed one is a configuration error naming the file, the line and the key (exit 2).
//!
//! ```toml
//! [[expect]]
//! kind = "trip"                        # a trip …
//! fault = "controller silent 100 ms"   # … within `within_s` of this fault's start
//! cause = "command_timeout"            # of this cause (optional)
//! within_s = 0.03
//! released_within_s = 0.3              # and released this soon after it (optional)
//!
//! [[expect]]
//! kind = "no_trip"                     # no trip at all (or in from_s … to_s)
//!
//! [[expect]]
//! kind = "peak_displacement"           # the largest radius at a sensor, in a window:
//! sensor = "upper"
//! max_m = 60e-6                        # at most this, or
//! # zone = "B"                         # at worst this ISO 14839-2 zone
//! from_s = 0.5                         # window (optional; default the whole run)
//! to_s = 1.0
//!
//! [[expect]]
//! kind = "contacts"                    # at most `max` touchdown contact onsets in a window
//! max = 0
//!
//! [[expect]]
//! kind = "recovery"                    # every sensor back within the rehearsal's band
//! fault = "upper x stuck"              # (3 × its pre-fault peak, at least 20 µm)
//! within_s = 0.5                       # this soon after the fault's end
//!
//! [[expect]]
//! kind = "count"                       # at most `max` of a counter of the summary:
//! counter = "overruns"                 # overruns, kernel_drops, lockstep_timeouts,
//! max = 0                              # e2e.<ok|repeated|wrong_sequence|wrong_crc|…>
//! ```
//!
//! `amb-hil commission` reads expectations from a file of `[[expect]]` tables alone
//! (`--expect FILE`, [`load`]); what each measurement can answer is its [`Subject`]. The
//! sensitivity measurement adds one kind:
//!
//! ```toml
//! [[expect]]
//! kind = "sensitivity"                 # peak |G_s| of an axis (default: each measured axis)
//! axis = "lower.x"
//! max_peak = 3.0                       # at most this, or
//! # zone = "A"                         # at worst this ISO 14839-3 zone
//! ```

use std::path::{Path, PathBuf};

use serde::Deserialize;
use toml::Spanned;

use crate::config::Source;
use crate::zones::Zone;
use crate::Result;

/// The `[[expect]]` table as read, every key it may hold.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawExpect {
    kind: Spanned<String>,
    name: Option<String>,
    fault: Option<Spanned<String>>,
    cause: Option<Spanned<String>>,
    within_s: Option<Spanned<f64>>,
    released_within_s: Option<Spanned<f64>>,
    sensor: Option<Spanned<String>>,
    max_m: Option<Spanned<f64>>,
    zone: Option<Spanned<String>>,
    from_s: Option<Spanned<f64>>,
    to_s: Option<Spanned<f64>>,
    max: Option<Spanned<i64>>,
    counter: Option<Spanned<String>>,
    axis: Option<Spanned<String>>,
    max_peak: Option<Spanned<f64>>,
}

/// Trip causes an expectation may name, as the summary names them (`amb_emu`'s `TripCause`;
/// a test there checks that the two lists agree).
pub const TRIP_CAUSES: [&str; 6] = [
    "no_controller",
    "command_timeout",
    "link_invalid",
    "heartbeat_lost",
    "operator",
    "interface_mismatch",
];

/// The E2E statuses a `count` expectation may name (`e2e.<status>`).
pub const E2E_STATUSES: [&str; 6] = [
    "ok",
    "ok_some_lost",
    "repeated",
    "wrong_sequence",
    "wrong_crc",
    "no_new_data",
];

/// A part of the run, s of loop time (`to_s` None: to the end).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Window {
    /// Start, s.
    pub from_s: f64,
    /// End, s (None: the end of the run).
    pub to_s: Option<f64>,
}

impl Window {
    /// The whole run.
    pub const ALL: Window = Window {
        from_s: 0.0,
        to_s: None,
    };

    /// Whether time `t_s` is inside.
    pub fn contains(&self, t_s: f64) -> bool {
        t_s >= self.from_s && self.to_s.is_none_or(|e| t_s <= e)
    }

    /// "0.5 … 1 s", "the whole run", "from 2 s".
    pub fn text(&self) -> String {
        match (self.from_s, self.to_s) {
            (0.0, None) => "the whole run".into(),
            (f, None) => format!("from {f} s"),
            (f, Some(t)) => format!("{f} … {t} s"),
        }
    }
}

/// A limit on a displacement: a length or an ISO 14839-2 zone.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum DisplacementLimit {
    /// At most this radius, m.
    MaxM(f64),
    /// At worst this zone.
    Zone(Zone),
}

/// A limit on the peak of a sensitivity function: a value or an ISO 14839-3 zone.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum SensitivityLimit {
    /// At most this peak |G_s| (a ratio, 1).
    MaxPeak(f64),
    /// At worst this zone.
    Zone(Zone),
}

/// A counter of the run's summary.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Counter {
    /// Real-time overruns.
    Overruns,
    /// Frames the kernel dropped from the receive queue.
    KernelDrops,
    /// Lock-step answers that did not come within the timeout.
    LockstepTimeouts,
    /// Command frames of one E2E status (one of [`E2E_STATUSES`]).
    E2e(String),
}

impl Counter {
    /// Its name in a scenario.
    pub fn name(&self) -> String {
        match self {
            Counter::Overruns => "overruns".into(),
            Counter::KernelDrops => "kernel_drops".into(),
            Counter::LockstepTimeouts => "lockstep_timeouts".into(),
            Counter::E2e(s) => format!("e2e.{s}"),
        }
    }
}

/// What is expected.
#[derive(Debug, Clone, PartialEq)]
pub enum ExpectKind {
    /// No trip in the window.
    NoTrip {
        /// Where.
        window: Window,
    },
    /// A trip within `within_s` of the fault's start, of the cause if given, released within
    /// `released_within_s` if given.
    Trip {
        /// The fault whose start the time counts from (None: the start of the run).
        fault: Option<String>,
        /// The cause (one of [`TRIP_CAUSES`]).
        cause: Option<String>,
        /// Latest time after the start, s.
        within_s: f64,
        /// Latest release after the trip, s.
        released_within_s: Option<f64>,
    },
    /// The largest radius at a sensor in a window.
    PeakDisplacement {
        /// The sensor.
        sensor: String,
        /// Its limit.
        limit: DisplacementLimit,
        /// Where.
        window: Window,
    },
    /// Touchdown contact onsets in a window.
    Contacts {
        /// At most this many.
        max: u64,
        /// Where.
        window: Window,
    },
    /// Every sensor back within its band this soon after the fault's end.
    Recovery {
        /// The fault.
        fault: String,
        /// Latest time after its end, s.
        within_s: f64,
    },
    /// At most `max` of a summary counter.
    Count {
        /// The counter.
        counter: Counter,
        /// At most this many.
        max: u64,
    },
    /// The peak |G_s| of a measured axis (`commission sensitivity`).
    Sensitivity {
        /// The axis, `lower.x` (None: each measured axis).
        axis: Option<String>,
        /// Its limit.
        limit: SensitivityLimit,
    },
}

impl ExpectKind {
    /// Whether checking it needs the bus, the supervision or faults (not an offline run).
    pub fn needs_the_emulator(&self) -> bool {
        matches!(
            self,
            ExpectKind::NoTrip { .. }
                | ExpectKind::Trip { .. }
                | ExpectKind::Recovery { .. }
                | ExpectKind::Count { .. }
                | ExpectKind::Sensitivity { .. }
        )
    }
}

/// What a set of expectations is stated for, which decides the kinds they may be.
#[derive(Debug, Clone, Copy)]
pub enum Subject<'a> {
    /// A scenario with these faults (`run`, `rehearse`, `simulate`).
    Scenario {
        /// The names of its faults, which `fault` keys must name.
        faults: &'a [String],
    },
    /// `commission sensitivity --expect FILE`: the sensitivity per axis and the run's summary.
    Sensitivity,
    /// `commission lift-off|land|drop --expect FILE`: the manoeuvre's telemetry and summary
    /// (no scheduled fault to name).
    Manoeuvre,
}

impl Subject<'_> {
    /// The kinds it takes.
    fn kinds(&self) -> &'static [&'static str] {
        match self {
            Subject::Scenario { .. } => &[
                "no_trip",
                "trip",
                "peak_displacement",
                "contacts",
                "recovery",
                "count",
            ],
            Subject::Sensitivity => &["sensitivity", "no_trip", "count"],
            Subject::Manoeuvre => &["no_trip", "trip", "peak_displacement", "contacts", "count"],
        }
    }

    /// Its name in a message.
    fn name(&self) -> &'static str {
        match self {
            Subject::Scenario { .. } => "a scenario",
            Subject::Sensitivity => "`commission sensitivity`",
            Subject::Manoeuvre => "`commission lift-off`, `land` and `drop`",
        }
    }

    fn faults(&self) -> &[String] {
        match self {
            Subject::Scenario { faults } => faults,
            _ => &[],
        }
    }
}

/// A file of `[[expect]]` tables alone (`commission … --expect FILE`).
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct ExpectFile {
    #[serde(default)]
    expect: Vec<RawExpect>,
}

/// Reads and validates the expectations of a file of `[[expect]]` tables for `subject`.
pub fn load(path: &Path, subject: Subject) -> Result<Vec<Expectation>> {
    let src = Source::read(path)?;
    let raw: ExpectFile = src.parse()?;
    parse(&src, &raw.expect, subject)
}

/// One validated `[[expect]]`.
#[derive(Debug, Clone, PartialEq)]
pub struct Expectation {
    /// Its name (`name`, or made from what it says).
    pub name: String,
    /// What it expects.
    pub kind: ExpectKind,
    /// The scenario file and the line of its `kind`.
    pub file: PathBuf,
    /// 1-based line.
    pub line: usize,
}

/// Expectations of one scenario at most.
pub const MAX_EXPECTATIONS: usize = 256;

/// Validates the `[[expect]]` tables of `src`, stated for `subject`.
pub fn parse(src: &Source, raw: &[RawExpect], subject: Subject) -> Result<Vec<Expectation>> {
    if raw.len() > MAX_EXPECTATIONS {
        return Err(crate::Error::Config {
            file: src.path.clone(),
            line: 0,
            key: "expect".into(),
            message: format!(
                "{} expectations; at most {MAX_EXPECTATIONS} in a file",
                raw.len()
            ),
        });
    }
    raw.iter()
        .enumerate()
        .map(|(i, e)| parse_one(src, i, e, subject))
        .collect()
}

/// Keys each kind takes besides `kind` and `name`.
fn allowed(kind: &str) -> Option<&'static [&'static str]> {
    Some(match kind {
        "no_trip" => &["from_s", "to_s"],
        "trip" => &["fault", "cause", "within_s", "released_within_s"],
        "peak_displacement" => &["sensor", "max_m", "zone", "from_s", "to_s"],
        "contacts" => &["max", "from_s", "to_s"],
        "recovery" => &["fault", "within_s"],
        "count" => &["counter", "max"],
        "sensitivity" => &["axis", "max_peak", "zone"],
        _ => return None,
    })
}

/// One `[[expect]]` table being read: its source, its index and the scenario's faults.
struct Entry<'a> {
    src: &'a Source,
    i: usize,
    e: &'a RawExpect,
    subject: Subject<'a>,
}

impl Entry<'_> {
    /// `expect[i].k`.
    fn key(&self, k: &str) -> String {
        format!("expect[{}].{k}", self.i)
    }

    fn kind(&self) -> &str {
        self.e.kind.get_ref()
    }

    /// An error at the `kind` key's line (for a key that is missing).
    fn missing(&self, k: &str, what: &str) -> crate::Error {
        self.src
            .error_at(&self.e.kind, &self.key(k), what.to_string())
    }

    /// A required time > 0 s.
    fn need_time(&self, v: Option<&Spanned<f64>>, k: &str) -> Result<f64> {
        let v = v.ok_or_else(|| {
            self.missing(k, &format!("a `{}` expectation needs `{k}`", self.kind()))
        })?;
        positive_time(self.src, v, &self.key(k))
    }

    /// `from_s` … `to_s` (defaults: the start, the end).
    fn window(&self) -> Result<Window> {
        let e = self.e;
        let from_s = match &e.from_s {
            Some(v) => time(self.src, v, &self.key("from_s"))?,
            None => 0.0,
        };
        let to_s = match &e.to_s {
            Some(v) => Some(time(self.src, v, &self.key("to_s"))?),
            None => None,
        };
        if let (Some(t), Some(v)) = (to_s, &e.to_s) {
            if t <= from_s {
                return Err(self
                    .src
                    .error_at(v, &self.key("to_s"), "must be after `from_s`"));
            }
        }
        Ok(Window { from_s, to_s })
    }

    /// A fault of the scenario, by name.
    fn fault(&self, v: &Spanned<String>) -> Result<String> {
        let n = v.get_ref();
        let faults = self.subject.faults();
        if faults.iter().any(|f| f == n) {
            return Ok(n.clone());
        }
        Err(self.src.error_at(
            v,
            &self.key("fault"),
            match self.subject {
                Subject::Scenario { .. } => format!(
                    "the scenario has no fault named `{n}` (its faults: {})",
                    if faults.is_empty() {
                        "none".to_string()
                    } else {
                        faults.join(", ")
                    }
                ),
                _ => format!(
                    "no fault named `{n}`: a commissioning manoeuvre schedules no faults of a \
                     scenario (without `fault`, a trip counts from the start)"
                ),
            },
        ))
    }

    /// The required count `max`.
    fn max(&self) -> Result<u64> {
        let v = self.e.max.as_ref().ok_or_else(|| {
            self.missing(
                "max",
                &format!("a `{}` expectation needs `max`", self.kind()),
            )
        })?;
        u64::try_from(*v.get_ref()).map_err(|_| {
            self.src
                .error_at(v, &self.key("max"), "must be a count ≥ 0")
        })
    }

    /// A key the kind does not take is a mistake, not something to ignore.
    fn refuse_foreign_keys(&self, keys: &[&str]) -> Result<()> {
        let e = self.e;
        let given: [(&str, Option<usize>); 13] = [
            ("fault", e.fault.as_ref().map(|v| v.span().start)),
            ("cause", e.cause.as_ref().map(|v| v.span().start)),
            ("within_s", e.within_s.as_ref().map(|v| v.span().start)),
            (
                "released_within_s",
                e.released_within_s.as_ref().map(|v| v.span().start),
            ),
            ("sensor", e.sensor.as_ref().map(|v| v.span().start)),
            ("max_m", e.max_m.as_ref().map(|v| v.span().start)),
            ("zone", e.zone.as_ref().map(|v| v.span().start)),
            ("from_s", e.from_s.as_ref().map(|v| v.span().start)),
            ("to_s", e.to_s.as_ref().map(|v| v.span().start)),
            ("max", e.max.as_ref().map(|v| v.span().start)),
            ("counter", e.counter.as_ref().map(|v| v.span().start)),
            ("axis", e.axis.as_ref().map(|v| v.span().start)),
            ("max_peak", e.max_peak.as_ref().map(|v| v.span().start)),
        ];
        for (k, at) in given {
            if let Some(at) = at.filter(|_| !keys.contains(&k)) {
                return Err(self.src.error_at_offset(
                    at,
                    &self.key(k),
                    format!(
                        "a `{}` expectation takes no `{k}` (it takes {})",
                        self.kind(),
                        keys.join(", ")
                    ),
                ));
            }
        }
        Ok(())
    }

    /// `kind = "trip"`.
    fn trip(&self) -> Result<ExpectKind> {
        let e = self.e;
        let cause = match &e.cause {
            None => None,
            Some(c) if TRIP_CAUSES.contains(&c.get_ref().as_str()) => Some(c.get_ref().clone()),
            Some(c) => {
                return Err(self.src.error_at(
                    c,
                    &self.key("cause"),
                    format!(
                        "`{}` is not a trip cause ({})",
                        c.get_ref(),
                        TRIP_CAUSES.join(", ")
                    ),
                ))
            }
        };
        Ok(ExpectKind::Trip {
            fault: e.fault.as_ref().map(|f| self.fault(f)).transpose()?,
            cause,
            within_s: self.need_time(e.within_s.as_ref(), "within_s")?,
            released_within_s: match &e.released_within_s {
                Some(v) => Some(positive_time(self.src, v, &self.key("released_within_s"))?),
                None => None,
            },
        })
    }

    /// `kind = "peak_displacement"`.
    fn peak_displacement(&self) -> Result<ExpectKind> {
        let e = self.e;
        let sensor = e.sensor.as_ref().ok_or_else(|| {
            self.missing("sensor", "a `peak_displacement` expectation needs `sensor`")
        })?;
        let limit = match (&e.max_m, &e.zone) {
            (Some(m), None) => {
                let x = *m.get_ref();
                if !(x.is_finite() && x > 0.0 && x < 1.0) {
                    return Err(self
                        .src
                        .error_at(m, &self.key("max_m"), "must be in (0, 1) m"));
                }
                DisplacementLimit::MaxM(x)
            }
            (None, Some(z)) => DisplacementLimit::Zone(
                z.get_ref()
                    .parse::<Zone>()
                    .map_err(|m| self.src.error_at(z, &self.key("zone"), m))?,
            ),
            _ => {
                return Err(self.missing(
                    "max_m",
                    "a `peak_displacement` expectation needs one of `max_m` and `zone`",
                ))
            }
        };
        Ok(ExpectKind::PeakDisplacement {
            sensor: sensor.get_ref().clone(),
            limit,
            window: self.window()?,
        })
    }

    /// `kind = "sensitivity"`.
    fn sensitivity(&self) -> Result<ExpectKind> {
        let e = self.e;
        let limit = match (&e.max_peak, &e.zone) {
            (Some(m), None) => {
                let x = *m.get_ref();
                // A stable loop's sensitivity peaks at 1 or more (Bode's integral); 100 is
                // far beyond ISO 14839-3's zone D limit of 5.
                if !(x.is_finite() && (1.0..=100.0).contains(&x)) {
                    return Err(self.src.error_at(
                        m,
                        &self.key("max_peak"),
                        format!("{x}: not in 1 … 100 (|G_s|, a ratio)"),
                    ));
                }
                SensitivityLimit::MaxPeak(x)
            }
            (None, Some(z)) => SensitivityLimit::Zone(
                z.get_ref()
                    .parse::<Zone>()
                    .map_err(|m| self.src.error_at(z, &self.key("zone"), m))?,
            ),
            _ => {
                return Err(self.missing(
                    "max_peak",
                    "a `sensitivity` expectation needs one of `max_peak` and `zone`",
                ))
            }
        };
        Ok(ExpectKind::Sensitivity {
            axis: e.axis.as_ref().map(|a| a.get_ref().clone()),
            limit,
        })
    }

    /// `kind = "recovery"`.
    fn recovery(&self) -> Result<ExpectKind> {
        let f = self
            .e
            .fault
            .as_ref()
            .ok_or_else(|| self.missing("fault", "a `recovery` expectation needs `fault`"))?;
        Ok(ExpectKind::Recovery {
            fault: self.fault(f)?,
            within_s: self.need_time(self.e.within_s.as_ref(), "within_s")?,
        })
    }

    /// `kind = "count"`.
    fn count(&self) -> Result<ExpectKind> {
        let c = self
            .e
            .counter
            .as_ref()
            .ok_or_else(|| self.missing("counter", "a `count` expectation needs `counter`"))?;
        let counter = match c.get_ref().as_str() {
            "overruns" => Counter::Overruns,
            "kernel_drops" => Counter::KernelDrops,
            "lockstep_timeouts" => Counter::LockstepTimeouts,
            s => match s.strip_prefix("e2e.") {
                Some(st) if E2E_STATUSES.contains(&st) => Counter::E2e(st.to_string()),
                _ => {
                    return Err(self.src.error_at(
                        c,
                        &self.key("counter"),
                        format!(
                            "`{s}` is not a counter (overruns, kernel_drops, lockstep_timeouts, \
                             e2e.{})",
                            E2E_STATUSES.join("|")
                        ),
                    ))
                }
            },
        };
        Ok(ExpectKind::Count {
            counter,
            max: self.max()?,
        })
    }
}

fn parse_one(src: &Source, i: usize, e: &RawExpect, subject: Subject) -> Result<Expectation> {
    let entry = Entry { src, i, e, subject };
    let kind = entry.kind();
    let kinds = subject.kinds();
    let keys = match allowed(kind) {
        Some(keys) if kinds.contains(&kind) => keys,
        known => {
            return Err(src.error_at(
                &e.kind,
                &entry.key("kind"),
                format!(
                    "`{kind}` is not an expectation {} ({}){}",
                    if known.is_some() {
                        format!("of {}", subject.name())
                    } else {
                        "at all".into()
                    },
                    kinds.join(", "),
                    match (kind, subject) {
                        ("sensitivity", _) => {
                            "; `commission sensitivity --expect FILE` checks it"
                        }
                        (_, Subject::Scenario { .. }) => "",
                        _ => "; a scenario's run or rehearsal checks it",
                    }
                ),
            ));
        }
    };
    entry.refuse_foreign_keys(keys)?;
    let kind = match kind {
        "no_trip" => ExpectKind::NoTrip {
            window: entry.window()?,
        },
        "trip" => entry.trip()?,
        "peak_displacement" => entry.peak_displacement()?,
        "contacts" => ExpectKind::Contacts {
            max: entry.max()?,
            window: entry.window()?,
        },
        "recovery" => entry.recovery()?,
        "sensitivity" => entry.sensitivity()?,
        _ => entry.count()?,
    };
    Ok(Expectation {
        name: e.name.clone().unwrap_or_else(|| describe(&kind)),
        kind,
        file: src.path.clone(),
        line: src.line_of(e.kind.span().start),
    })
}

/// A time ≥ 0 s, at most a day.
fn time(src: &Source, v: &Spanned<f64>, key: &str) -> Result<f64> {
    let x = *v.get_ref();
    if x.is_finite() && (0.0..=86_400.0).contains(&x) {
        Ok(x)
    } else {
        Err(src.error_at(v, key, format!("{x}: not in 0 … 86400 s")))
    }
}

/// A time > 0 s, at most a day.
fn positive_time(src: &Source, v: &Spanned<f64>, key: &str) -> Result<f64> {
    let x = time(src, v, key)?;
    if x > 0.0 {
        Ok(x)
    } else {
        Err(src.error_at(v, key, "must be longer than 0 s"))
    }
}

/// A name for an expectation that has none: what it says.
pub fn describe(k: &ExpectKind) -> String {
    match k {
        ExpectKind::NoTrip { window } => format!("no trip ({})", window.text()),
        ExpectKind::Trip {
            fault,
            cause,
            within_s,
            released_within_s,
        } => format!(
            "a {}trip within {within_s} s of {}{}",
            cause.as_deref().map_or(String::new(), |c| format!("{c} ")),
            fault
                .as_deref()
                .map_or("the start".to_string(), |f| format!("`{f}`'s start")),
            released_within_s.map_or(String::new(), |r| format!(", released within {r} s"))
        ),
        ExpectKind::PeakDisplacement {
            sensor,
            limit,
            window,
        } => format!(
            "{sensor} sensor's peak radius {} ({})",
            match limit {
                DisplacementLimit::MaxM(m) => format!("≤ {}", length_text(*m)),
                DisplacementLimit::Zone(z) =>
                    format!("in ISO 14839-2 zone {} or better", z.letter()),
            },
            window.text()
        ),
        ExpectKind::Contacts { max, window } => {
            format!("at most {max} touchdown contact onsets ({})", window.text())
        }
        ExpectKind::Recovery { fault, within_s } => {
            format!("back within the band {within_s} s after `{fault}` ends")
        }
        ExpectKind::Count { counter, max } => format!("{} ≤ {max}", counter.name()),
        // Without an axis, it is checked on each measured one, its name after the axis's.
        ExpectKind::Sensitivity { axis, limit } => format!(
            "{}peak |G_s| {}",
            axis.as_deref().map_or(String::new(), |a| format!("{a}: ")),
            sensitivity_limit_text(limit)
        ),
    }
}

/// A displacement for a person: "38.2 µm", below 0.1 µm "1.0 nm" (a limit of 1e-9 m is not
/// "0.0 µm").
pub fn length_text(m: f64) -> String {
    if m.abs() >= 1e-7 || m == 0.0 {
        format!("{:.1} µm", m * 1e6)
    } else {
        format!("{:.1} nm", m * 1e9)
    }
}

/// "≤ 3.00", "in ISO 14839-3 zone A or better".
pub fn sensitivity_limit_text(limit: &SensitivityLimit) -> String {
    match limit {
        SensitivityLimit::MaxPeak(m) => format!("≤ {m:.2}"),
        SensitivityLimit::Zone(z) => format!("in ISO 14839-3 zone {} or better", z.letter()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario::Scenario;

    const HEAD: &str = "[scenario]\nname = \"x\"\nduration_s = 1.0\n\
                        [[fault]]\nname = \"loss\"\nkind = \"controller.loss\"\nstart_s = 0.5\n\
                        duration_s = 0.1\n";

    fn parse(expect: &str) -> crate::Result<Scenario> {
        Scenario::from_source(&Source::inline("s.toml", &format!("{HEAD}{expect}")))
    }

    fn error(expect: &str) -> String {
        parse(expect).unwrap_err().to_string()
    }

    /// Every kind reads, with its defaults; a missing name is made from what it says.
    #[test]
    fn every_kind_reads() {
        let s = parse(
            "[[expect]]\nkind = \"no_trip\"\nto_s = 0.4\n\
             [[expect]]\nkind = \"trip\"\nfault = \"loss\"\ncause = \"command_timeout\"\n\
             within_s = 0.021\nreleased_within_s = 0.5\n\
             [[expect]]\nkind = \"peak_displacement\"\nsensor = \"upper\"\nzone = \"B\"\n\
             [[expect]]\nname = \"quiet\"\nkind = \"contacts\"\nmax = 0\nfrom_s = 0.2\n\
             [[expect]]\nkind = \"recovery\"\nfault = \"loss\"\nwithin_s = 0.5\n\
             [[expect]]\nkind = \"count\"\ncounter = \"e2e.wrong_crc\"\nmax = 3\n",
        )
        .unwrap();
        let e = &s.expectations;
        assert_eq!(e.len(), 6);
        assert_eq!(
            e[0].kind,
            ExpectKind::NoTrip {
                window: Window {
                    from_s: 0.0,
                    to_s: Some(0.4)
                }
            }
        );
        assert_eq!(e[0].name, "no trip (0 … 0.4 s)");
        assert_eq!(e[0].line, 10);
        assert!(matches!(
            &e[1].kind,
            ExpectKind::Trip { fault: Some(f), cause: Some(c), within_s, released_within_s: Some(r) }
                if f == "loss" && c == "command_timeout" && *within_s == 0.021 && *r == 0.5
        ));
        assert!(matches!(
            &e[2].kind,
            ExpectKind::PeakDisplacement { limit: DisplacementLimit::Zone(Zone::B), window, .. }
                if *window == Window::ALL
        ));
        assert_eq!(e[3].name, "quiet");
        assert_eq!(
            e[5].kind,
            ExpectKind::Count {
                counter: Counter::E2e("wrong_crc".into()),
                max: 3
            }
        );
    }

    /// A misspelled or ill-formed expectation names the file, the line and the key.
    #[test]
    fn mistakes_name_file_line_and_key() {
        let cases: [(&str, &str); 9] = [
            ("kind = \"notrip\"", "s.toml:10: expect[0].kind: `notrip` is not an expectation"),
            ("kind = \"trip\"\nwithin = 0.1", "s.toml:11: expect[0].within: unknown field `within`"),
            ("kind = \"trip\"", "s.toml:10: expect[0].within_s: a `trip` expectation needs `within_s`"),
            ("kind = \"trip\"\nwithin_s = 0.1\nfault = \"los\"", "s.toml:12: expect[0].fault: the scenario has no fault named `los` (its faults: loss)"),
            ("kind = \"trip\"\nwithin_s = 0.1\ncause = \"timeout\"", "s.toml:12: expect[0].cause: `timeout` is not a trip cause"),
            ("kind = \"no_trip\"\nmax = 1", "s.toml:11: expect[0].max: a `no_trip` expectation takes no `max`"),
            ("kind = \"peak_displacement\"\nsensor = \"upper\"\nzone = \"E\"", "s.toml:12: expect[0].zone: `E` is not an ISO 14839 zone"),
            ("kind = \"contacts\"\nmax = -1", "s.toml:11: expect[0].max: must be a count ≥ 0"),
            ("kind = \"count\"\ncounter = \"e2e.late\"\nmax = 0", "s.toml:11: expect[0].counter: `e2e.late` is not a counter"),
        ];
        for (body, want) in cases {
            let e = error(&format!("[[expect]]\n{body}\n"));
            assert!(e.starts_with(want), "{body:?}: {e}");
        }
    }

    /// The windows and limits are checked: an end before its start, a negative time.
    #[test]
    fn windows_are_checked() {
        let e = error("[[expect]]\nkind = \"contacts\"\nmax = 0\nfrom_s = 0.5\nto_s = 0.2\n");
        assert!(e.contains("expect[0].to_s: must be after `from_s`"), "{e}");
        let e = error("[[expect]]\nkind = \"no_trip\"\nfrom_s = -1.0\n");
        assert!(
            e.contains("expect[0].from_s: -1: not in 0 … 86400 s"),
            "{e}"
        );
        let w = Window {
            from_s: 0.5,
            to_s: Some(1.0),
        };
        assert!(w.contains(0.5) && w.contains(1.0) && !w.contains(1.01) && !w.contains(0.4));
    }

    fn load_text(text: &str, subject: Subject) -> crate::Result<Vec<Expectation>> {
        let dir = std::env::temp_dir().join(format!("amb-expect-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join(format!("e{}.toml", text.len()));
        std::fs::write(&path, text).unwrap();
        let r = load(&path, subject);
        let _ = std::fs::remove_file(&path);
        r.map_err(|e| {
            // The file name is the temporary one; keep the line and the key.
            crate::Error::Usage(e.to_string().replace(&path.display().to_string(), "e.toml"))
        })
    }

    /// A `--expect` file reads the sensitivity kind with either limit, and each subject takes
    /// only the kinds it can answer, saying which.
    #[test]
    fn each_subject_takes_its_kinds() {
        let e = load_text(
            "[[expect]]\nkind = \"sensitivity\"\naxis = \"lower.x\"\nmax_peak = 3.0\n\
             [[expect]]\nkind = \"sensitivity\"\nzone = \"B\"\n\
             [[expect]]\nkind = \"count\"\ncounter = \"lockstep_timeouts\"\nmax = 0\n",
            Subject::Sensitivity,
        )
        .unwrap();
        assert_eq!(
            e[0].kind,
            ExpectKind::Sensitivity {
                axis: Some("lower.x".into()),
                limit: SensitivityLimit::MaxPeak(3.0)
            }
        );
        assert_eq!(e[0].name, "lower.x: peak |G_s| ≤ 3.00");
        assert_eq!(e[1].name, "peak |G_s| in ISO 14839-3 zone B or better");
        assert_eq!(e[2].line, 9);

        let err = |text: &str, subject| load_text(text, subject).unwrap_err().to_string();
        let m = err(
            "[[expect]]\nkind = \"contacts\"\nmax = 0\n",
            Subject::Sensitivity,
        );
        assert!(
            m.contains(
                "e.toml:2: expect[0].kind: `contacts` is not an expectation of \
                        `commission sensitivity` (sensitivity, no_trip, count)"
            ),
            "{m}"
        );
        let m = err(
            "[[expect]]\nkind = \"sensitivity\"\nzone = \"A\"\n",
            Subject::Manoeuvre,
        );
        assert!(
            m.contains("`commission sensitivity --expect FILE` checks it"),
            "{m}"
        );
        let m = err(
            "[[expect]]\nkind = \"recovery\"\nfault = \"x\"\nwithin_s = 1.0\n",
            Subject::Manoeuvre,
        );
        assert!(m.contains("a scenario's run or rehearsal checks it"), "{m}");
        let m = err(
            "[[expect]]\nkind = \"trip\"\nfault = \"x\"\nwithin_s = 1.0\n",
            Subject::Manoeuvre,
        );
        assert!(
            m.contains("e.toml:3: expect[0].fault: no fault named `x`"),
            "{m}"
        );
        let m = err(
            "[[expect]]\nkind = \"sensitivity\"\nmax_peak = 0.5\n",
            Subject::Sensitivity,
        );
        assert!(
            m.contains("e.toml:3: expect[0].max_peak: 0.5: not in 1 … 100"),
            "{m}"
        );
        let m = err("[[expect]]\nkind = \"sensitivity\"\n", Subject::Sensitivity);
        assert!(m.contains("needs one of `max_peak` and `zone`"), "{m}");
        let m = err("[scenario]\nname = \"x\"\n", Subject::Sensitivity);
        assert!(
            m.contains("e.toml:1: scenario: unknown field `scenario`"),
            "{m}"
        );
        // In a scenario, the sensitivity is not a run's to answer.
        let m = error("[[expect]]\nkind = \"sensitivity\"\nzone = \"A\"\n");
        assert!(
            m.contains("`sensitivity` is not an expectation of a scenario"),
            "{m}"
        );
    }
}
