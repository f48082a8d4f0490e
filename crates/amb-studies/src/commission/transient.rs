//! `amb-hil commission lift-off` and `amb-hil commission land`: the two transients a
//! commissioning engineer watches first, done by the controller under test against the
//! virtual rotor, and judged from the emulator's telemetry (one row per step).
//!
//! * Lift-off: the emulator starts at rest on the touchdown bearings (the static equilibrium
//!   with the coils off) and the controller lifts the rotor (the built-in one: its bias ramp
//!   over `lift_off_ramp_s`, then centred levitation). The manoeuvre starts at t = 0.
//! * Landing: the emulator starts levitated and centred; at `land_at_s` the controller lands
//!   the rotor (the built-in one: [`amb_emu::runtime::sim_controller::Peer::land_at`] — control to zero,
//!   bias held until every touchdown bearing touches, then ramped to zero).
//!
//! Figures ([`analyse`]), all from the plant's own sensor readings (`sensor_*` columns, before
//! sensor faults):
//! * peak radial displacement r = √(x² + y²) per sensor — for a lift-off from the first
//!   sample after the start at which no touchdown bearing is in contact (the rotor has left
//!   its catchers; what the standstill position itself contributes is not an overshoot), for
//!   a landing from the start — as a fraction of C_min with its ISO 14839-2 zone;
//! * settling time: from the start of the manoeuvre to the first sample from which on every
//!   sensor stays within the band [`SETTLING_BAND_FRACTION`]·C_min (±10 % of the A/B limit
//!   0.3·C_min) of its position at the end of the run (not the centre: an amplifier's dead
//!   space leaves a levitated vertical rotor where its negative stiffness balances the
//!   smallest current the coils get, off centre) up to the end (None: it never does);
//! * contacts per touchdown bearing: new contacts (0 → 1 of its `touchdown` bit) after the
//!   start, time in contact, and whether it is in contact at the start and at the end.

use std::path::{Path, PathBuf};

use crate::{Error, Result};
use amb_emu::runtime::sim_controller::{Misbehaviour, PeerConfig, LAND_HOLD_S};
use amb_emu::runtime::{LoopConfig, Pacing, Summary};
use amb_emu::session::{Bus, ControllerSide, PanelSetup, Session, SimulatedController};
pub use amb_emu::telemetry::Table;
use amb_rig::config::Rig;
use amb_rig::scenario::Scenario;
use amb_rig::zones::{self, Zone};

/// Settling band, fraction of C_min: ±10 % of the ISO 14839-2 A/B limit 0.3·C_min.
pub const SETTLING_BAND_FRACTION: f64 = 0.1 * zones::VIBRATION_AB;

/// Which transient.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Manoeuvre {
    /// From rest on the touchdown bearings to centred levitation.
    LiftOff,
    /// From centred levitation to rest on the touchdown bearings.
    Land,
}

impl Manoeuvre {
    /// `lift-off` / `land`.
    pub fn name(self) -> &'static str {
        match self {
            Manoeuvre::LiftOff => "lift-off",
            Manoeuvre::Land => "land",
        }
    }
}

/// What to run.
#[derive(Debug, Clone)]
pub struct TransientPlan {
    /// CAN interface, or `loopback` (the built-in controller in this process).
    pub iface: String,
    /// Lock-step (virtual time) or real time.
    pub lockstep: bool,
    /// Which transient.
    pub manoeuvre: Manoeuvre,
    /// Landing: levitated time before the controller lands, s (ignored for a lift-off).
    pub land_at_s: f64,
    /// Run length after the start of the manoeuvre, s.
    pub duration_s: f64,
    /// The live panel (`--http`).
    pub panel: Option<PanelSetup>,
}

/// The run's telemetry as the analysis needs it.
#[derive(Debug, Clone, Default)]
pub struct Trace {
    /// Time of each row, s.
    pub time_s: Vec<f64>,
    /// Sensor names, in rig order.
    pub sensors: Vec<String>,
    /// Per sensor: x and y readings per row, m.
    pub xy_m: Vec<[Vec<f64>; 2]>,
    /// Touchdown contact bits per row.
    pub touchdown: Vec<u32>,
}

/// Reads the emulator's `telemetry.csv` (header `name [unit]`): time, the `sensor_*_x/_y`
/// pairs in rig order, and the `touchdown` bits.
pub fn read_trace(path: &Path) -> Result<Trace> {
    trace_of(&Table::read(path)?)
}

/// [`read_trace`] of a table already read.
pub fn trace_of(table: &Table) -> Result<Trace> {
    let t = table.col("time")?;
    let td = table.col("touchdown")?;
    let mut sensors = Vec::new();
    let mut xy_m = Vec::new();
    for (i, h) in table.header.iter().enumerate() {
        if let Some(n) = h.strip_prefix("sensor_").and_then(|n| n.strip_suffix("_x")) {
            let y = table.col(&format!("sensor_{n}_y"))?;
            sensors.push(n.to_string());
            xy_m.push([table.column(i), table.column(y)]);
        }
    }
    Ok(Trace {
        time_s: table.column(t),
        sensors,
        xy_m,
        touchdown: table.rows.iter().map(|r| r[td] as u32).collect(),
    })
}

/// One sensor's figures.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct SensorPeak {
    /// Sensor name.
    pub sensor: String,
    /// Peak radial displacement in the window, m (0 when there is no window: a lift-off
    /// that never left the catchers).
    pub peak_m: f64,
    /// Its time, s.
    pub peak_time_s: f64,
    /// peak_m / C_min.
    pub fraction_of_clearance: f64,
    /// ISO 14839-2 zone of that fraction.
    pub zone: Zone,
    /// Radial displacement at the end of the run, m.
    pub end_m: f64,
}

/// One touchdown bearing's contacts.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Contacts {
    /// Index k of the `[[touchdown]]` (bit k).
    pub touchdown: usize,
    /// New contacts (0 → 1) after the start.
    pub new_contacts: u64,
    /// Time in contact after the start, s.
    pub in_contact_s: f64,
    /// In contact at the start.
    pub at_start: bool,
    /// In contact at the end.
    pub at_end: bool,
}

/// The figures of one transient.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Outcome {
    /// Which transient.
    pub manoeuvre: Manoeuvre,
    /// Start of the manoeuvre, s.
    pub start_s: f64,
    /// Start of the peak window, s (None: a lift-off that never left the catchers).
    pub window_start_s: Option<f64>,
    /// C_min, m.
    pub clearance_m: f64,
    /// Settling band (half-width), m.
    pub band_m: f64,
    /// Settling time from the start, s (None: not settled by the end of the run).
    pub settling_s: Option<f64>,
    /// Per sensor.
    pub sensors: Vec<SensorPeak>,
    /// Per touchdown bearing.
    pub contacts: Vec<Contacts>,
    /// Lift-off: levitated at the end (no contact, settled, every sensor in ISO 14839-2
    /// zone A, r < 0.3·C_min). Landing: landed — every touchdown bearing touched, the rotor settled, and
    /// every sensor at r ≥ (1 − 0.03)·C_min at the end (on the catchers: r = C_min at a
    /// sensor for a translated rotor, more for a tilted one). Not the contact bits at the
    /// end: a vertical rotor with the coils off has no radial load and may lie a few nm off
    /// its catchers.
    pub succeeded: bool,
}

/// The figures of `tr` (see the module doc); `touchdowns` bearings, C_min `clearance_m`.
pub fn analyse(
    tr: &Trace,
    manoeuvre: Manoeuvre,
    start_s: f64,
    clearance_m: f64,
    touchdowns: usize,
) -> Outcome {
    let n = tr.time_s.len();
    let first = tr.time_s.iter().position(|&t| t >= start_s).unwrap_or(n);
    let window = match manoeuvre {
        Manoeuvre::LiftOff => (first..n).find(|&i| tr.touchdown[i] == 0),
        Manoeuvre::Land => (first < n).then_some(first),
    };
    let r = |s: usize, i: usize| tr.xy_m[s][0][i].hypot(tr.xy_m[s][1][i]);
    let band_m = SETTLING_BAND_FRACTION * clearance_m;
    let sensors = (0..tr.sensors.len())
        .map(|s| {
            let (peak_m, at) = window
                .map(|w| {
                    (w..n)
                        .map(|i| (r(s, i), i))
                        .fold((0.0, w), |p, x| if x.0 > p.0 { x } else { p })
                })
                .unwrap_or((0.0, first.min(n.saturating_sub(1))));
            let fraction = peak_m / clearance_m;
            SensorPeak {
                sensor: tr.sensors[s].clone(),
                peak_m,
                peak_time_s: tr.time_s.get(at).copied().unwrap_or(0.0),
                fraction_of_clearance: fraction,
                zone: Zone::of(fraction, &zones::VIBRATION_LIMITS),
                end_m: if n > 0 { r(s, n - 1) } else { 0.0 },
            }
        })
        .collect::<Vec<_>>();
    // Distance of sensor s at row i from its target.
    let off = |s: usize, i: usize| {
        (tr.xy_m[s][0][i] - tr.xy_m[s][0][n - 1]).hypot(tr.xy_m[s][1][i] - tr.xy_m[s][1][n - 1])
    };
    let outside = |i: usize| (0..tr.sensors.len()).any(|s| off(s, i) > band_m);
    let settling_s = if first >= n || outside(n - 1) {
        None
    } else {
        let last_out = (first..n).rev().find(|&i| outside(i));
        Some(match last_out {
            None => 0.0,
            Some(i) => tr.time_s[i + 1] - start_s,
        })
    };
    let dt = |i: usize| {
        if i + 1 < n {
            tr.time_s[i + 1] - tr.time_s[i]
        } else {
            0.0
        }
    };
    let contacts = (0..touchdowns)
        .map(|k| {
            let on = |i: usize| tr.touchdown[i] >> k & 1 == 1;
            Contacts {
                touchdown: k,
                new_contacts: (first.max(1)..n).filter(|&i| on(i) && !on(i - 1)).count() as u64,
                in_contact_s: (first..n)
                    .filter(|&i| on(i))
                    .map(dt)
                    .fold(0.0, |a, b| a + b),
                at_start: first < n && on(first),
                at_end: n > 0 && on(n - 1),
            }
        })
        .collect::<Vec<_>>();
    let succeeded = n > 0
        && match manoeuvre {
            Manoeuvre::LiftOff => {
                tr.touchdown[n - 1] == 0
                    && settling_s.is_some()
                    && sensors
                        .iter()
                        .all(|s| s.end_m < zones::VIBRATION_AB * clearance_m)
            }
            Manoeuvre::Land => {
                contacts.iter().all(|c| c.new_contacts > 0 || c.at_start)
                    && settling_s.is_some()
                    && sensors
                        .iter()
                        .all(|s| s.end_m >= (1.0 - SETTLING_BAND_FRACTION) * clearance_m)
            }
        };
    Outcome {
        manoeuvre,
        start_s,
        window_start_s: window.map(|w| tr.time_s[w]),
        clearance_m,
        band_m,
        settling_s,
        sensors,
        contacts,
        succeeded,
    }
}

/// The report's verdict sentence, from the figures the report prints beside it: for a
/// landing, which catchers are in contact at the end is said as the contact table has it.
pub fn verdict(o: &Outcome) -> String {
    match (o.manoeuvre, o.succeeded) {
        (Manoeuvre::LiftOff, true) => {
            "Levitated at the end (no contact, settled, every sensor in zone A).".into()
        }
        (Manoeuvre::LiftOff, false) => "NOT levitated at the end.".into(),
        (Manoeuvre::Land, true) if o.contacts.iter().all(|c| c.at_end) => {
            "Landed: every touchdown bearing touched, settled, and the rotor rests on every \
             catcher at the end."
                .into()
        }
        (Manoeuvre::Land, true) => format!(
            "Landed: every touchdown bearing touched and the rotor settled within {:.0} % of \
             C_min of its catchers at every sensor; in contact at the end: {} of {} catchers \
             (with its coils off a vertical rotor has no radial load and may lie a little off \
             them).",
            100.0 * SETTLING_BAND_FRACTION,
            o.contacts.iter().filter(|c| c.at_end).count(),
            o.contacts.len()
        ),
        (Manoeuvre::Land, false) => "NOT landed on every touchdown bearing.".into(),
    }
}

/// A finished transient.
#[derive(Debug, Clone)]
pub struct TransientRun {
    /// Rig name.
    pub rig: String,
    /// The plan.
    pub plan: TransientPlan,
    /// The figures.
    pub outcome: Outcome,
    /// The emulator's summary.
    pub summary: Summary,
    /// The telemetry file.
    pub telemetry: PathBuf,
}

/// Runs the transient with the controller on `plan.iface` (for `loopback`: the built-in
/// controller, the simulated peer, on a thread of this process, told to lift off or to land
/// at `land_at_s`; on a bus the controller under test is told by its operator), writes the
/// telemetry to `out/telemetry.csv` and analyses it.
pub fn run(rig: &Rig, plan: &TransientPlan, out: &Path) -> Result<TransientRun> {
    let rate = rig.loop_rate_hz;
    let clearance_m = amb_rig::assembly::min_clearance_m(rig)?.ok_or_else(|| {
        Error::Usage("the rig has no [[touchdown]] bearings: no clearance to judge by".into())
    })?;
    let touchdowns = rig.plant_config()?.touchdowns.len();
    if !(plan.duration_s.is_finite() && plan.duration_s > 0.0 && plan.duration_s <= 600.0) {
        return Err(Error::Usage(format!(
            "--duration-s {}: not in (0, 600] s",
            plan.duration_s
        )));
    }
    let start_s = match plan.manoeuvre {
        Manoeuvre::LiftOff => 0.0,
        Manoeuvre::Land => plan.land_at_s,
    };
    if !(start_s.is_finite() && (0.0..=600.0).contains(&start_s)) {
        return Err(Error::Usage(format!(
            "--land-at-s {start_s}: not in 0 … 600 s"
        )));
    }
    let mut scenario = Scenario::constant(
        &format!("commission {}", plan.manoeuvre.name()),
        0.0,
        start_s + plan.duration_s,
    );
    scenario.levitated = plan.manoeuvre == Manoeuvre::Land;
    let peer = PeerConfig {
        compute_delay_ns: 0,
        jitter_ns: 0,
        lift_off: plan.manoeuvre == Manoeuvre::LiftOff,
        speed_profile: None,
        no_rearm: false,
        misbehave: Misbehaviour::default(),
    };
    let land_at_step = (plan.manoeuvre == Manoeuvre::Land).then(|| (start_s * rate).round() as u64);
    let (summary, telemetry) = run_emulator(
        rig,
        &scenario,
        &plan.iface,
        plan.lockstep,
        peer,
        land_at_step,
        out,
        plan.panel.clone(),
    )?;
    let trace = read_trace(&telemetry)?;
    let outcome = analyse(&trace, plan.manoeuvre, start_s, clearance_m, touchdowns);
    Ok(TransientRun {
        rig: rig.name.clone(),
        plan: plan.clone(),
        outcome,
        summary,
        telemetry,
    })
}

/// Runs the emulator for the scenario's duration against the controller on `iface`, with one
/// telemetry row per step into `out/telemetry.csv`; returns its summary and that file. For
/// `loopback`, the built-in controller (the simulated peer, configured by `peer`, landing
/// from `land_at_step` if given) runs on a thread of this process; on a bus the controller
/// under test is told by its operator. Refuses a run whose telemetry lost rows.
#[allow(clippy::too_many_arguments)]
pub fn run_emulator(
    rig: &Rig,
    scenario: &Scenario,
    iface: &str,
    lockstep: bool,
    peer: PeerConfig,
    land_at_step: Option<u64>,
    out: &Path,
    panel: Option<PanelSetup>,
) -> Result<(Summary, PathBuf)> {
    let rate = rig.loop_rate_hz;
    let mut cfg = LoopConfig::new(rate);
    cfg.steps = (scenario.duration_s * rate).round() as u64;
    cfg.telemetry_every = 1;
    if lockstep {
        cfg.pacing = Pacing::LOCKSTEP;
    }
    let bus = Bus::named(iface);
    let mut session = Session::new(rig, scenario, cfg, bus.clone());
    session.log = Some(out.to_path_buf());
    session.panel = panel;
    if bus == Bus::Loopback {
        session.controller = ControllerSide::Simulated(Box::new(SimulatedController {
            config: peer,
            land_at_step,
        }));
    }
    let outcome = session.run()?;
    let summary = outcome.summary;
    let written = outcome
        .written
        .ok_or_else(|| Error::Run("the telemetry was not written".into()))?;
    if let Some(e) = written.error {
        return Err(Error::Run(format!("telemetry: {e}")));
    }
    if summary.telemetry_dropped > 0 {
        return Err(Error::Run(format!(
            "{} telemetry rows were dropped (the writer fell behind): the figures would miss \
             them",
            summary.telemetry_dropped
        )));
    }
    Ok((summary, out.join("telemetry.csv")))
}

/// The default run length after the start: the rig's bias ramp, plus (landing) the longest
/// bias hold, plus 1 s to settle.
pub fn default_duration_s(rig: &Rig, manoeuvre: Manoeuvre) -> f64 {
    let ramp = rig.controller.as_ref().map_or(1.0, |c| c.lift_off_ramp_s);
    match manoeuvre {
        Manoeuvre::LiftOff => ramp + 1.0,
        Manoeuvre::Land => LAND_HOLD_S + ramp + 1.0,
    }
}

/// The JSON of a run.
pub fn json(r: &TransientRun) -> serde_json::Value {
    serde_json::json!({
        "rig": r.rig,
        "iface": r.plan.iface,
        "lockstep": r.plan.lockstep,
        "outcome": r.outcome,
        "settling_band_fraction_of_clearance": SETTLING_BAND_FRACTION,
        "trips": r.summary.watchdog_trips,
        "lockstep_timeouts": r.summary.lockstep_timeouts,
        "steps": r.summary.steps,
        "fault": r.summary.fault.as_ref().map(|f| f.to_string()),
    })
}

/// Writes `<manoeuvre>.json` and `report.md` into `dir`; returns the files.
pub fn write(r: &TransientRun, dir: &Path) -> Result<Vec<PathBuf>> {
    let o = &r.outcome;
    let name = o.manoeuvre.name();
    let jp = dir.join(format!("{name}.json"));
    let text = serde_json::to_string_pretty(&json(r)).map_err(|e| Error::json(name, e))?;
    std::fs::write(&jp, text).map_err(|e| Error::io(&jp, e))?;
    let mut md = format!(
        "# Commissioning rehearsal: {name} — {}\n\n\
         Controller on `{}`, {}. Start of the manoeuvre t = {:.3} s; run to t = {:.3} s \
         ({} steps). Supervision trips: {}.\n\n",
        r.rig,
        r.plan.iface,
        if r.plan.lockstep {
            "lock-step (virtual time: exact and repeatable)"
        } else {
            "real time (includes the bus's and the controller's own timing)"
        },
        o.start_s,
        o.start_s + r.plan.duration_s,
        r.summary.steps,
        r.summary.watchdog_trips,
    );
    md += &format!("**{}**\n\n", verdict(o));
    md += &format!(
        "## Peak displacement (ISO 14839-2 zones: A/B 0.3, B/C 0.4, C/D 0.5 × C_min)\n\n\
         C_min = {:.1} µm. Radial r = √(x² + y²) at each sensor, {}.\n\n\
         | sensor | peak r, µm | at t, s | r / C_min | zone | r at the end, µm |\n\
         |---|---|---|---|---|---|\n",
        o.clearance_m * 1e6,
        match (o.manoeuvre, o.window_start_s) {
            (Manoeuvre::LiftOff, Some(w)) => format!(
                "from t = {w:.4} s, the first sample without contact (the standstill position \
                 is not an overshoot)"
            ),
            (Manoeuvre::LiftOff, None) => "— the rotor never left its catchers".into(),
            (Manoeuvre::Land, _) => "from the start of the landing (on its catchers the \
                 rotor reads r ≈ C_min at a sensor, more when it is tilted and the sensor lies \
                 outside the catchers; beyond that it presses into them)"
                .into(),
        }
    );
    for s in &o.sensors {
        md += &match o.window_start_s {
            Some(_) => format!(
                "| {} | {:.2} | {:.4} | {:.3} | {} | {:.2} |\n",
                s.sensor,
                s.peak_m * 1e6,
                s.peak_time_s,
                s.fraction_of_clearance,
                s.zone.letter(),
                s.end_m * 1e6
            ),
            None => format!("| {} | — | — | — | — | {:.2} |\n", s.sensor, s.end_m * 1e6),
        };
    }
    md += &format!(
        "\n## Settling\n\nBand ±{:.2} µm (±10 % of 0.3·C_min) around each sensor's position at \
         the end of the run; settling time = from the start to the first sample from which on \
         every sensor stays in the band to the end of the run: **{}**.\n\n",
        o.band_m * 1e6,
        o.settling_s
            .map_or("not settled by the end of the run".into(), |s| format!(
                "{:.1} ms",
                s * 1e3
            ))
    );
    md += "## Touchdown contacts (after the start)\n\n\
           | touchdown | new contacts | in contact, s | at the start | at the end |\n\
           |---|---|---|---|---|\n";
    for c in &o.contacts {
        md += &format!(
            "| {} | {} | {:.4} | {} | {} |\n",
            c.touchdown,
            c.new_contacts,
            c.in_contact_s,
            if c.at_start { "yes" } else { "no" },
            if c.at_end { "yes" } else { "no" }
        );
    }
    md += &format!(
        "\n{}\n\nThe telemetry (one row per step) is telemetry.csv.\n",
        zones::VIBRATION_SOURCE
    );
    let mp = dir.join("report.md");
    std::fs::write(&mp, md).map_err(|e| Error::io(&mp, e))?;
    Ok(vec![jp, mp, r.telemetry.clone()])
}

/// Logs what a manoeuvre gave: each sensor's peak and zone, the settling, the contacts, the
/// files.
pub fn announce(r: &TransientRun, files: &[PathBuf]) {
    let o = &r.outcome;
    for s in &o.sensors {
        tracing::info!(
            "{}: peak {:.1} µm = {:.2}·C_min (ISO 14839-2 zone {})",
            s.sensor,
            s.peak_m * 1e6,
            s.fraction_of_clearance,
            s.zone.letter()
        );
    }
    tracing::info!(
        "{}: settling {}, new contacts {:?}; wrote {}",
        r.plan.manoeuvre.name(),
        o.settling_s
            .map_or("none by the end of the run".into(), |s| format!(
                "{:.1} ms",
                s * 1e3
            )),
        o.contacts
            .iter()
            .map(|c| c.new_contacts)
            .collect::<Vec<_>>(),
        files
            .iter()
            .map(|p| p.display().to_string())
            .collect::<Vec<_>>()
            .join(", ")
    );
}

/// Why the manoeuvre failed (None: it succeeded): the rotor's state at the end of the run.
pub fn failure(r: &TransientRun, out: &Path) -> Option<String> {
    (!r.outcome.succeeded).then(|| {
        format!(
            "{}: {} at the end of the run (see {})",
            r.plan.manoeuvre.name(),
            match r.plan.manoeuvre {
                Manoeuvre::LiftOff => "the rotor is not levitating centred",
                Manoeuvre::Land => "the rotor has not landed on every touchdown bearing",
            },
            out.join("report.md").display()
        )
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn trace(x: &[f64], td: &[u32]) -> Trace {
        Trace {
            time_s: (0..x.len()).map(|i| i as f64 * 0.001).collect(),
            sensors: vec!["s".into()],
            xy_m: vec![[x.to_vec(), vec![0.0; x.len()]]],
            touchdown: td.to_vec(),
        }
    }

    /// C_min = 1 m, band 0.03 m. A lift-off that leaves the catcher at row 2, overshoots to
    /// 0.35 (zone B) at row 3 and is within 0.03 of where it ends (the centre) from row 5 on: window from
    /// t = 2 ms, peak 0.35 at 3 ms, settled at 5 ms, no new contact.
    #[test]
    fn lift_off_figures() {
        let tr = trace(
            &[-1.0, -1.0, -0.5, 0.35, 0.1, 0.02, -0.01, 0.0],
            &[1, 1, 0, 0, 0, 0, 0, 0],
        );
        let o = analyse(&tr, Manoeuvre::LiftOff, 0.0, 1.0, 1);
        assert_eq!(o.window_start_s, Some(0.002));
        assert!((o.sensors[0].peak_m - 0.5).abs() < 1e-12, "{o:?}");
        let tr = trace(
            &[-1.0, -1.0, -0.2, 0.35, 0.1, 0.02, -0.01, 0.0],
            &[1, 1, 0, 0, 0, 0, 0, 0],
        );
        let o = analyse(&tr, Manoeuvre::LiftOff, 0.0, 1.0, 1);
        assert!((o.sensors[0].peak_m - 0.35).abs() < 1e-12, "{o:?}");
        assert_eq!(o.sensors[0].zone, Zone::B);
        assert!((o.settling_s.unwrap() - 0.005).abs() < 1e-12);
        assert_eq!(o.contacts[0].new_contacts, 0);
        assert!(o.contacts[0].at_start && !o.contacts[0].at_end && o.succeeded);
    }

    /// A landing starting at row 1 that touches at row 3, bounces off at 4, touches again at
    /// 5 and rests at 1.0: two new contacts, settled at row 5 (|x − 1| ≤ 0.03 from there),
    /// landed.
    #[test]
    fn landing_figures() {
        let tr = trace(
            &[0.0, 0.0, 0.6, 1.0, 0.9, 1.01, 1.0, 1.0],
            &[0, 0, 0, 1, 0, 1, 1, 1],
        );
        let o = analyse(&tr, Manoeuvre::Land, 0.001, 1.0, 1);
        assert_eq!(o.contacts[0].new_contacts, 2);
        assert!((o.settling_s.unwrap() - 0.004).abs() < 1e-12, "{o:?}");
        assert!((o.sensors[0].peak_m - 1.01).abs() < 1e-12);
        assert_eq!(o.sensors[0].zone, Zone::D);
        assert!(o.succeeded);
        assert_eq!(
            verdict(&o),
            "Landed: every touchdown bearing touched, settled, and the rotor rests on every \
             catcher at the end."
        );
        // Landed and settled at 0.98·C_min, but off the catcher at the end: the verdict
        // says so, as the contact table does.
        let tr = trace(
            &[0.0, 0.0, 0.6, 1.0, 0.98, 0.98, 0.98, 0.98],
            &[0, 0, 0, 1, 0, 0, 0, 0],
        );
        let o = analyse(&tr, Manoeuvre::Land, 0.001, 1.0, 1);
        assert!(o.succeeded && !o.contacts[0].at_end, "{o:?}");
        assert!(
            verdict(&o).contains("in contact at the end: 0 of 1 catchers"),
            "{}",
            verdict(&o)
        );
        // Off the catcher at the end: not landed; in the band of the end only at the last row.
        let tr = trace(&[0.0, 0.5, 1.0, 0.5], &[0, 0, 1, 0]);
        let o = analyse(&tr, Manoeuvre::Land, 0.0, 1.0, 1);
        assert!((o.settling_s.unwrap() - 0.003).abs() < 1e-12, "{o:?}");
        assert!(!o.succeeded);
    }
}
