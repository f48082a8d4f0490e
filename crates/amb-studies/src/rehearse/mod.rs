//! A commissioning rehearsal (`amb-hil rehearse`) — fault scenarios run one after the other
//! against the simulated controller (as `amb-hil demo` runs it: emulator and `Peer` on two
//! threads, over a CAN interface or the in-process loopback), each with its files, and one
//! report (`report.md`, `report.json`): per fault what was injected, what the supervision and
//! the controller did, touchdown contacts, peak displacements and the time to recover or
//! trip. `--minutes N` repeats the list for a soak and sums what every run handled.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Instant;

use amb_can::transport::iface_up;
use amb_emu::runtime::clock::OverrunPolicy;
use amb_emu::runtime::sim_controller::{PeerConfig, PeerStats};
use amb_emu::runtime::writer::Written;
use amb_emu::runtime::{LoopConfig, Pacing, Summary};
use amb_emu::session::{Bus, Host, PanelSetup, ServiceHost, Session};
use amb_emu::telemetry::read_columns;
use amb_rig::config::{load_rig, Override, Rig};
use amb_rig::scenario::Scenario;

use crate::expect::{self, Check, Evidence, Telemetry};
use crate::{junit, Error, Result};

mod analysis;
mod report;

pub use analysis::{analyse, events_of};
pub use report::{excerpt, markdown, soak_lines};

/// Recovery band: a sensor is back when within this many times its pre-fault peak …
pub const BAND_FACTOR: f64 = 3.0;
/// … and never tighter than this, m …
pub const BAND_FLOOR_M: f64 = 20e-6;
/// … nor wider than this fraction of the smallest touchdown clearance C_min: ISO 14839-2's
/// C/D limit (0.5·C_min, "damage possible" beyond it). A band as wide as the clearance would
/// call a rotor on its catchers "within the band".
pub const BAND_CAP_FRACTION: f64 = amb_rig::zones::VIBRATION_LIMITS[2];
/// The pre-fault peak is taken over this long before the fault starts, s.
pub const BASELINE_S: f64 = 0.2;

/// What a rehearsal is asked to do (`amb-hil rehearse`'s flags).
#[derive(Debug, Clone)]
pub struct Rehearsal {
    /// Rig file with a [can] section.
    pub rig: PathBuf,
    /// Scenario files, or folders whose `*.toml` files run in name order.
    pub scenarios: Vec<PathBuf>,
    /// `auto` (vcan0 if up, else loopback), `loopback` or a CAN interface.
    pub iface: String,
    /// Real time (absolute deadlines, the controller answering asynchronously) instead of
    /// lock-step.
    pub realtime: bool,
    /// Loop rate, Hz (default: the rig's); the substeps are raised so that the integration
    /// step stays no longer than the rig's.
    pub rate_hz: Option<f64>,
    /// Lock-step: step anyway after this long without an answer (counted), ms.
    pub lockstep_timeout_ms: f64,
    /// Soak: repeat the scenario list until this much wall time has passed (0: once), min.
    /// Each round overwrites the per-scenario files; the report sums every round.
    pub minutes: f64,
    /// Output folder: <scenario>/{summary.json,telemetry.csv,traffic.log}, report.md,
    /// report.json.
    pub out: PathBuf,
    /// Also write a JUnit XML report here: a suite per scenario, a case per expectation.
    pub junit: Option<PathBuf>,
    /// Judge the scenarios' `[[expect]]` (false: a soak under a flood, or another rate, where
    /// what they state was not asked of the controller).
    pub expectations: bool,
    /// The live panel, served for each run in turn (`--http`).
    pub panel: Option<PanelSetup>,
}

/// One activation of one fault, and what followed it.
#[derive(Debug, Clone, serde::Serialize)]
pub struct FaultOutcome {
    /// The fault's name.
    pub name: String,
    /// Its kind (`sensor.stuck`, …).
    pub kind: String,
    /// Its target.
    pub target: String,
    /// Start, step and s.
    pub start_step: u64,
    /// Start, s.
    pub start_s: f64,
    /// End, step (None: active to the end of the run).
    pub end_step: Option<u64>,
    /// End, s.
    pub end_s: Option<f64>,
    /// Frames the fault dropped, delayed, duplicated, corrupted or added (bus faults).
    pub frames_affected: u64,
    /// Frames the emulator ignored (controller loss).
    pub frames_ignored: u64,
    /// Per sensor reading (`sensor_*`, the plant's): peak |x| over [`BASELINE_S`] before the
    /// start, m.
    pub baseline_peak_m: Vec<f64>,
    /// The recovery band per reading, m: max(BAND_FACTOR × baseline, BAND_FLOOR_M), at most
    /// BAND_CAP_FRACTION × C_min.
    pub band_m: Vec<f64>,
    /// Peak |x| while active, m.
    pub peak_during_m: Vec<f64>,
    /// Peak |x| from the end to the next fault's start (or the run's end), m; None: no such
    /// window (the fault lasts to the end, or the next starts at its end).
    pub peak_after_m: Option<Vec<f64>>,
    /// Peak |control-current command| over all axes while active, A.
    pub peak_command_during_a: f64,
    /// The same over the baseline window, A.
    pub peak_command_baseline_a: f64,
    /// Contact onsets in the telemetry (rows where a touchdown bit turns on) from the start
    /// to the next fault's start (or the end).
    pub contacts: u64,
    /// Trips from the start to the next fault's start (or the end): cause, s, release s.
    pub trips: Vec<TripOutcome>,
    /// Time from the end to the first moment from which every reading stays within its band
    /// up to the next fault's start (or the run's end), s. None: not recovered, no end, or
    /// not judged.
    pub recovered_after_s: Option<f64>,
    /// Whether the recovery can be judged: the band holds the state before the fault (a
    /// reading already beyond the capped band before it cannot come back into it).
    pub judged: bool,
    /// The verdict in words.
    pub outcome: String,
}

/// A trip attributed to a fault.
#[derive(Debug, Clone, serde::Serialize)]
pub struct TripOutcome {
    /// Why (`command_timeout`, …).
    pub cause: String,
    /// When, s.
    pub time_s: f64,
    /// Released at, s (None: still tripped at the end).
    pub released_s: Option<f64>,
    /// Time in the safe state, s.
    pub safe_s: f64,
}

/// One run of one scenario.
#[derive(Debug, Clone, serde::Serialize)]
pub struct ScenarioReport {
    /// Round of the soak (0: the first).
    pub round: u64,
    /// Scenario name.
    pub scenario: String,
    /// Its description.
    pub description: String,
    /// Its file.
    pub file: String,
    /// The run's folder.
    pub dir: String,
    /// Completed: the loop ran every step, no thread panicked, the plant stayed finite.
    pub completed: bool,
    /// Why it did not complete.
    pub error: Option<String>,
    /// Steps done and expected.
    pub steps: u64,
    /// Steps the scenario asks for.
    pub steps_expected: u64,
    /// Telemetry rows written.
    pub telemetry_rows: u64,
    /// Rows lost: expected (one per step) minus written, plus rows the loop or the writer
    /// dropped.
    pub rows_lost: u64,
    /// Wall time, s.
    pub wall_s: f64,
    /// Trips over the run.
    pub trips: u64,
    /// Touchdown contacts begun over the run.
    pub touchdown_contacts: u64,
    /// What the controller did: sensor frames answered, re-arm sequences run, frames it
    /// rejected.
    pub controller_answered: u64,
    /// Re-arm sequences the controller ran (state `init` after a trip, then a lift-off).
    pub controller_rearms: u64,
    /// Frames the controller rejected (CRC, length, kind) or did not know.
    pub controller_rejected: u64,
    /// Frames seen on the interface from other senders (the flood), from the interface's
    /// transmit counter minus our own frames; None on the loopback.
    pub foreign_frames: Option<u64>,
    /// The readings of the per-fault peaks and bands, in order (`sensor_*` columns).
    pub readings: Vec<String>,
    /// Per-fault outcomes.
    pub faults: Vec<FaultOutcome>,
    /// Counts of what the run handled (rx.*, supervision.*, faults.*, loop.*).
    pub events: BTreeMap<String, u64>,
    /// The scenario's expectations, checked.
    pub expectations: Vec<Check>,
    /// The loop's figures (None when it did not return a summary).
    #[serde(skip)]
    pub summary: Option<Summary>,
}

/// The whole rehearsal (`report.json`).
#[derive(Debug, Clone, serde::Serialize)]
pub struct Report {
    /// Rig file.
    pub rig: String,
    /// Interface used.
    pub iface: String,
    /// `lock-step` or `real time`.
    pub pacing: String,
    /// Loop rate, Hz.
    pub rate_hz: f64,
    /// How recovery is judged, in words.
    pub criteria: String,
    /// Rounds run (a soak repeats the list).
    pub rounds: u64,
    /// Runs in all.
    pub runs: u64,
    /// Runs that did not complete.
    pub crashed: u64,
    /// Telemetry rows lost over all runs.
    pub rows_lost: u64,
    /// Wall time of the whole rehearsal, s.
    pub wall_s: f64,
    /// Every event count summed over all runs.
    pub totals: BTreeMap<String, u64>,
    /// Largest per-run figures: overruns, compute time, wake-up latency, loop delay.
    pub worst: BTreeMap<String, f64>,
    /// The runs of the last round, in full.
    pub last_round: Vec<ScenarioReport>,
}

/// The recovery criterion, as the report states it.
pub fn criteria() -> String {
    format!(
        "Displacements are the plant's sensor readings (`sensor_*`: before any sensor fault). \
         Baseline: peak |x| per reading over the {BASELINE_S} s before the fault. Band: \
         max({BAND_FACTOR} × baseline, {:.0} µm) per reading, at most {BAND_CAP_FRACTION}·C_min \
         (ISO 14839-2's C/D limit: a rotor on its catchers is never within it). Recovered: the first time after \
         the fault's end from which every reading stays within its band up to the next \
         fault's start (or the run's end); the time to recover counts from the fault's end. \
         Contacts and trips count from the fault's start to the next fault's start. A trip \
         is a finding, not a failure; a run fails when it crashes or loses telemetry rows.",
        BAND_FLOOR_M * 1e6
    )
}

/// The scenario files of `paths`: files as given, folders' `*.toml` in name order.
pub fn scenario_files(paths: &[PathBuf]) -> Result<Vec<PathBuf>> {
    let mut out = Vec::new();
    for p in paths {
        if p.is_dir() {
            let mut v: Vec<PathBuf> = std::fs::read_dir(p)
                .map_err(|e| Error::io(p, e))?
                .filter_map(|e| e.ok().map(|e| e.path()))
                .filter(|f| f.extension().is_some_and(|x| x == "toml"))
                .collect();
            v.sort();
            if v.is_empty() {
                return Err(Error::Usage(format!(
                    "--scenarios {}: no *.toml in this folder",
                    p.display()
                )));
            }
            out.extend(v);
        } else {
            out.push(p.clone());
        }
    }
    Ok(out)
}

/// Reads `/sys/class/net/<iface>/statistics/tx_packets` (None where there is none).
fn tx_packets(iface: &str) -> Option<u64> {
    std::fs::read_to_string(format!("/sys/class/net/{iface}/statistics/tx_packets"))
        .ok()?
        .trim()
        .parse()
        .ok()
}

/// How one run is set up.
struct Setup<'a> {
    rig_path: &'a Path,
    iface: &'a str,
    rate: Option<(f64, usize)>,
    realtime: bool,
    lockstep_timeout_ns: u64,
    expectations: bool,
    panel: Option<PanelSetup>,
}

/// The rig with the scenario's overrides and, with `--rate-hz`, the rate and substeps.
fn rig_for(setup: &Setup, sc: &Scenario) -> Result<Rig> {
    let mut ov = sc.overrides.clone();
    if let Some((rate, substeps)) = setup.rate {
        ov.push(Override::builtin(
            "--rate-hz",
            "loop.rate_hz",
            &toml::Value::Float(rate),
        ));
        ov.push(Override::builtin(
            "--rate-hz",
            "loop.substeps",
            &toml::Value::Integer(substeps as i64),
        ));
    }
    load_rig(setup.rig_path, &ov)
}

/// What a finished run left behind.
struct Ran {
    summary: Summary,
    written: Written,
    peer: PeerStats,
    foreign: Option<u64>,
}

/// Runs `sc` once into `dir`: emulator on a loop thread under the service supervisor
/// (signals stop it), the simulated controller on its own thread.
fn run_once(setup: &Setup, sc: &Scenario, dir: &Path, stop: &Arc<AtomicBool>) -> Result<Ran> {
    let rig = rig_for(setup, sc)?;
    let rate = rig.loop_rate_hz;
    let mut cfg = LoopConfig::new(rate);
    cfg.steps = (sc.duration_s * rate).round() as u64;
    cfg.pacing = if setup.realtime {
        Pacing::RealTime {
            overrun: OverrunPolicy::Count,
        }
    } else {
        Pacing::lockstep_with_timeout(setup.lockstep_timeout_ns)
    };
    // As in `amb-hil demo`: the controller commands the speed (DRIVE_CMD, from the profile),
    // so after a trip the drive coasts down and the controller runs it up again.
    let mut session = Session::new(&rig, sc, cfg, Bus::named(setup.iface));
    session.controller = PeerConfig {
        lift_off: !sc.levitated,
        speed_profile: Some(sc.clone()),
        ..PeerConfig::default()
    }
    .into();
    session.log = Some(dir.to_path_buf());
    // Under the service supervisor, as `amb-hil run`: a signal stops the run (and, through
    // the shared flag, the rehearsal).
    session.host = Host::Service(ServiceHost::default());
    session.stop = stop.clone();
    session.panel = setup.panel.clone();
    let tx0 = tx_packets(setup.iface);
    let outcome = session.run()?;
    let summary = outcome.summary;
    let written = outcome
        .written
        .ok_or_else(|| Error::Run("the telemetry was not written".into()))?;
    let peer = outcome
        .sim_controller
        .ok_or_else(|| Error::Run("the simulated controller did not report".into()))?;
    let path = dir.join("summary.json");
    let text = serde_json::to_string_pretty(&summary).map_err(|e| Error::json("summary", e))?;
    std::fs::write(&path, format!("{text}\n")).map_err(|e| Error::io(&path, e))?;
    let foreign = tx0
        .zip(tx_packets(setup.iface))
        .map(|(a, b)| (b - a).saturating_sub(summary.frames_out + peer.sent));
    Ok(Ran {
        summary,
        written,
        peer,
        foreign,
    })
}

/// Runs the command.
pub fn run(args: &Rehearsal) -> Result<Outcome> {
    let wall = Instant::now();
    if !(args.minutes.is_finite() && (0.0..=10_080.0).contains(&args.minutes)) {
        return Err(Error::Usage(format!(
            "--minutes {}: not in 0 … 10080 min",
            args.minutes
        )));
    }
    let timeout_ms = args.lockstep_timeout_ms;
    if !(timeout_ms.is_finite() && (0.01..=600_000.0).contains(&timeout_ms)) {
        return Err(Error::Usage(format!(
            "--lockstep-timeout-ms {timeout_ms}: not in 0.01 … 600000 ms"
        )));
    }
    // Outside a clone the defaults are the built-in rig and scenarios, written to the output.
    let builtin = args.out.join("builtin");
    let rig_path = amb_rig::builtin::or_builtin(&args.rig, &builtin)?;
    let scenario_paths = args
        .scenarios
        .iter()
        .map(|p| amb_rig::builtin::or_builtin(p, &builtin))
        .collect::<Result<Vec<_>>>()?;
    let files = scenario_files(&scenario_paths)?;
    let scenarios: Vec<(PathBuf, Scenario)> = files
        .iter()
        .map(|f| Scenario::load(f).map(|s| (f.clone(), s)))
        .collect::<Result<_>>()?;
    let base = load_rig(&rig_path, &[])?;
    let rate = match args.rate_hz {
        None => None,
        Some(r) => {
            let r = amb_rig::config::range::flag(
                "--rate-hz",
                r,
                amb_rig::config::range::ranges::LOOP_RATE_HZ,
            )?;
            let h = 1.0 / (base.loop_rate_hz * base.substeps as f64);
            Some((r, ((1.0 / r) / h).ceil().max(1.0) as usize))
        }
    };
    let iface = match args.iface.as_str() {
        "auto" if iface_up("vcan0") => "vcan0".to_string(),
        "auto" => "loopback".to_string(),
        other => other.to_string(),
    };
    let setup = Setup {
        rig_path: &rig_path,
        iface: &iface,
        rate,
        realtime: args.realtime,
        lockstep_timeout_ns: (timeout_ms * 1e6) as u64,
        expectations: args.expectations,
        panel: args.panel.clone(),
    };
    let pacing = if args.realtime {
        "real time"
    } else {
        "lock-step"
    };
    let rate_hz = rate.map_or(base.loop_rate_hz, |r| r.0);
    tracing::info!(
        iface,
        "rehearsal: {} scenarios, {pacing} at {rate_hz} Hz{}",
        scenarios.len(),
        if args.minutes > 0.0 {
            format!(", repeated for {} min", args.minutes)
        } else {
            String::new()
        }
    );
    std::fs::create_dir_all(&args.out).map_err(|e| Error::io(&args.out, e))?;
    let stop = Arc::new(AtomicBool::new(false));
    let mut tally = Tally::default();
    let mut round = 0u64;
    let mut last_round = Vec::new();
    loop {
        let mut this_round = Vec::new();
        for (file, sc) in &scenarios {
            if stop.load(Ordering::Relaxed) {
                break;
            }
            let dir = args.out.join(&sc.name);
            let r = rehearse_one(&setup, file, sc, &dir, &stop, round);
            tally.add(&r);
            tracing::info!(
                "{} (round {}): {}",
                r.scenario,
                round + 1,
                if r.completed {
                    format!(
                        "{}, {}, {}, {} lost",
                        crate::words::count(r.steps, "step"),
                        crate::words::count(r.trips, "trip"),
                        crate::words::count(r.touchdown_contacts, "contact"),
                        crate::words::count(r.rows_lost, "row")
                    )
                } else {
                    format!("did not complete: {}", r.error.as_deref().unwrap_or(""))
                }
            );
            this_round.push(r);
        }
        round += 1;
        if !this_round.is_empty() {
            last_round = this_round;
        }
        let elapsed_min = wall.elapsed().as_secs_f64() / 60.0;
        if stop.load(Ordering::Relaxed) || elapsed_min >= args.minutes {
            break;
        }
    }
    let report = Report {
        rig: rig_path.display().to_string(),
        iface: iface.clone(),
        pacing: pacing.into(),
        rate_hz,
        criteria: criteria(),
        rounds: round,
        runs: tally.runs,
        crashed: tally.crashed,
        rows_lost: tally.rows_lost,
        wall_s: wall.elapsed().as_secs_f64(),
        totals: tally.totals,
        worst: tally.worst,
        last_round,
    };
    let json = serde_json::to_string_pretty(&report).map_err(|e| Error::json("report", e))?;
    let jpath = args.out.join("report.json");
    std::fs::write(&jpath, format!("{json}\n")).map_err(|e| Error::io(&jpath, e))?;
    let md = markdown(&report);
    let mpath = args.out.join("report.md");
    std::fs::write(&mpath, &md).map_err(|e| Error::io(&mpath, e))?;
    if let Some(path) = &args.junit {
        junit::write(path, &junit_suites(&report, &mpath, &base))?;
    }
    Ok(Outcome {
        report,
        report_md: mpath,
    })
}

/// What the runs of a rehearsal add up to: counts over every run, and the worst figures.
#[derive(Default)]
struct Tally {
    runs: u64,
    crashed: u64,
    rows_lost: u64,
    totals: BTreeMap<String, u64>,
    worst: BTreeMap<String, f64>,
}

impl Tally {
    fn add(&mut self, r: &ScenarioReport) {
        self.runs += 1;
        self.crashed += u64::from(!r.completed);
        self.rows_lost += r.rows_lost;
        for (k, v) in &r.events {
            *self.totals.entry(k.clone()).or_default() += v;
        }
        *self.totals.entry("bus.foreign_frames".into()).or_default() +=
            r.foreign_frames.unwrap_or(0);
        if let Some(s) = &r.summary {
            for (k, v) in [
                ("overruns per run", s.overruns as f64),
                ("compute p99.9, µs", s.compute_us.p999),
                ("compute max, µs", s.compute_us.max),
                ("wake-up latency p99, µs", s.latency_us.p99),
                ("wake-up latency max, µs", s.latency_us.max),
                ("loop delay τ p99, µs", s.loop_delay.tau_us.p99),
                // Percentiles above the histograms' range read the maximum: counted.
                (
                    "wake-up latency samples above its range",
                    s.latency_us.above_range as f64,
                ),
                (
                    "compute samples above its range",
                    s.compute_us.above_range as f64,
                ),
                ("kernel drops per run", s.rx.kernel_drops as f64),
            ] {
                let w = self.worst.entry(k.into()).or_insert(0.0);
                *w = w.max(v);
            }
        }
    }
}

/// The JUnit suites of a rehearsal: per scenario of the last round, a case for the run having
/// completed and one per expectation; its properties say whether the run repeats bit for bit
/// (lock-step with no wait timed out).
fn junit_suites(r: &Report, report_md: &Path, rig: &Rig) -> Vec<junit::Suite> {
    let seed = rig.plant_config().map_or(0, |p| p.seed);
    r.last_round
        .iter()
        .map(|x| {
            let repeatable = x.summary.as_ref().is_some_and(Summary::repeatable);
            let mut cases = vec![junit::Case {
                name: "the run completes".into(),
                classname: x.file.clone(),
                failure: x.error.clone().or_else(|| {
                    (!x.completed).then(|| format!("{} of {} steps", x.steps, x.steps_expected))
                }),
            }];
            cases.extend(x.expectations.iter().map(junit::Case::from));
            junit::Suite {
                name: x.scenario.clone(),
                time_s: x.wall_s,
                properties: vec![
                    ("rig".into(), r.rig.clone()),
                    ("seed".into(), seed.to_string()),
                    ("version".into(), junit::version()),
                    ("iface".into(), r.iface.clone()),
                    ("pacing".into(), r.pacing.clone()),
                    ("repeatable".into(), repeatable.to_string()),
                ],
                cases,
                system_out: format!(
                    "summary: {}\nreport: {}",
                    Path::new(&x.dir).join("summary.json").display(),
                    report_md.display()
                ),
            }
        })
        .collect()
}

/// What a rehearsal leaves besides its files.
#[derive(Debug)]
pub struct Outcome {
    /// The report (also in `report.json` and `report.md`).
    pub report: Report,
    /// `report.md`.
    pub report_md: PathBuf,
}

impl Outcome {
    /// A run that did not complete, a telemetry row lost, or an expectation not met fails the
    /// rehearsal.
    pub fn result(&self) -> Result<()> {
        let r = &self.report;
        let checks: Vec<Check> = r
            .last_round
            .iter()
            .flat_map(|x| x.expectations.iter().cloned())
            .collect();
        if r.crashed > 0 || r.rows_lost > 0 {
            return Err(Error::Run(format!(
                "rehearsal: {} of {} runs did not complete, {} telemetry rows lost (see {})",
                r.crashed,
                r.runs,
                r.rows_lost,
                self.report_md.display()
            )));
        }
        match expect::failure("rehearsal", &checks) {
            Some(e) => Err(e),
            None => Ok(()),
        }
    }
}

/// Runs one scenario and analyses it; a failure is recorded in the report, not returned.
fn rehearse_one(
    setup: &Setup,
    file: &Path,
    sc: &Scenario,
    dir: &Path,
    stop: &Arc<AtomicBool>,
    round: u64,
) -> ScenarioReport {
    let t0 = Instant::now();
    let rate = setup.rate.map_or(0.0, |r| r.0);
    let mut rep = ScenarioReport {
        round,
        scenario: sc.name.clone(),
        description: sc.description.clone(),
        file: file.display().to_string(),
        dir: dir.display().to_string(),
        completed: false,
        error: None,
        steps: 0,
        steps_expected: 0,
        telemetry_rows: 0,
        rows_lost: 0,
        wall_s: 0.0,
        trips: 0,
        touchdown_contacts: 0,
        controller_answered: 0,
        controller_rearms: 0,
        controller_rejected: 0,
        foreign_frames: None,
        readings: vec![],
        faults: vec![],
        events: BTreeMap::new(),
        expectations: Vec::new(),
        summary: None,
    };
    let _ = std::fs::remove_dir_all(dir);
    let ran = match run_once(setup, sc, dir, stop) {
        Ok(r) => r,
        Err(e) => {
            rep.error = Some(e.to_string());
            rep.wall_s = t0.elapsed().as_secs_f64();
            return rep;
        }
    };
    let s = &ran.summary;
    let rate = if rate > 0.0 { rate } else { s.rate_hz };
    rep.steps_expected = (sc.duration_s * rate).round() as u64;
    rep.steps = s.steps;
    rep.telemetry_rows = ran.written.telemetry_rows;
    rep.rows_lost = s.steps.saturating_sub(ran.written.telemetry_rows)
        + s.telemetry_dropped
        + ran.written.telemetry_lost;
    rep.trips = s.watchdog_trips;
    rep.touchdown_contacts = s.touchdown_contacts;
    rep.controller_answered = ran.peer.answered;
    rep.controller_rearms = ran.peer.rearms;
    rep.controller_rejected = ran.peer.rejected;
    rep.foreign_frames = ran.foreign;
    rep.events = events_of(s, &ran.peer);
    rep.error = match (&s.fault, s.ended_by.as_str(), &ran.written.error) {
        (Some(f), _, _) => Some(format!("plant fault: {f}")),
        (_, "duration", None) => None,
        (_, "duration", Some(e)) => Some(format!("telemetry: {e}")),
        (_, other, _) => Some(format!("ended by {other} after {} steps", s.steps)),
    };
    rep.completed = rep.error.is_none() && s.steps == rep.steps_expected;
    match read_columns(&dir.join("telemetry.csv")) {
        Ok((names, cols)) => {
            rep.faults = analyse(s, &names, &cols);
            rep.readings = names
                .iter()
                .filter_map(|n| n.strip_prefix("sensor_").map(str::to_owned))
                .collect();
            let ev = Evidence {
                summary: s,
                telemetry: Some(Telemetry {
                    names: &names,
                    cols: &cols,
                }),
                faults: &rep.faults,
            };
            let stated: &[amb_rig::expect::Expectation] = if setup.expectations {
                &sc.expectations
            } else {
                &[]
            };
            match expect::check(stated, &ev) {
                Ok(c) => rep.expectations = c,
                Err(e) => rep.error = Some(e.to_string()),
            }
        }
        Err(e) => rep.error = Some(e.to_string()),
    }
    rep.wall_s = t0.elapsed().as_secs_f64();
    rep.summary = Some(ran.summary);
    rep
}
