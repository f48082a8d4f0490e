//! `amb-hil commission drop`: a drop onto the touchdown bearings at speed. The controller
//! under test levitates the rotor spinning at F; at the drop time the fault layer kills every
//! bearing (`amplifier.dead` on every axis, or `coil.open` on every coil) and trips the drive
//! (`drive.trip`: a real machine's drive trips with its bearings), so the rotor falls onto its
//! catchers and coasts down under their friction. Judged from the emulator's telemetry (one
//! row per step).
//!
//! What the plant models (crates/amb-core/src/plant/faults.rs, "Drive trip"): the catcher is
//! a fixed ring with Coulomb friction μ from the rig (no inner-race spin-up inertia, no
//! windage), so the time to stop is that of a dry-friction coast-down, J_p·dΩ/dt = ΣT_k.
//!
//! Figures ([`analyse`]), after the drop:
//! * per touchdown bearing: peak normal contact force and its time, its RMS, and the
//!   contacts ([`transient::analyse`]'s: new contacts, time in contact, at the end);
//! * whirl per sensor ([`whirl`]) in windows — the first [`FIRST_WINDOW_S`] after the drop
//!   and the rest of the run — forward / backward / none relative to the spin with the net
//!   turns of the orbit about its mean, and the revolutions of the journal round the
//!   catcher's centre ([`revolutions`]): a direction only where both say at least
//!   [`whirl::MIN_TURNS`] the same way (a fall and a slide up the catcher, or a rocking at
//!   rest, sweep area about their mean but do not go round the catcher); and whether
//!   backward whirl (the rotor rolling round its catcher against the spin,
//!   the dangerous one) occurred anywhere;
//! * energy: the spin's kinetic energy ½·J_p·Ω² at the drop and at the end, the energy the
//!   friction dissipated (the plant's counter, and ∫−ΣT·Ω dt recomputed from the telemetry's
//!   torque columns), and the balance of both against the kinetic-energy loss;
//! * time to stop: the first sample below [`STOP_FRACTION`]·F, or "did not stop" with the
//!   speed reached and the mean deceleration; beside it the deceleration the contacts
//!   allow at most, Σμ_k·R_k·F̄_n,k/J_p (saturated Coulomb friction; less while the journal
//!   rolls).

use std::path::{Path, PathBuf};

use crate::commission::transient::{self, Contacts, Manoeuvre};
use crate::commission::whirl::{self, OrbitWhirl};
use crate::plot::{Chart, Curve, Stroke, PALETTE};
use crate::{Error, Result};
use amb_core::rotor::ModalModel;
use amb_emu::runtime::sim_controller::{Misbehaviour, PeerConfig};
use amb_emu::runtime::Summary;
use amb_rig::config::Rig;
use amb_rig::fault_spec::{FaultKind, FaultSpec, Trigger};
use amb_rig::scenario::Scenario;

/// The first whirl window after the drop, s.
pub const FIRST_WINDOW_S: f64 = 0.1;
/// Samples nearer the centre than this share of C_min do not count in the revolutions about
/// the catcher's centre (the angle of a point near the centre means nothing).
pub const REVOLUTION_RADIUS_FRACTION: f64 = 0.5;
/// Stopped: the speed below this share of the speed before the drop.
pub const STOP_FRACTION: f64 = 0.01;
/// Tolerance of the energy balance with the plant's friction counter (a midpoint quadrature
/// of the same substeps as the spin update: agreement to O(h²)), relative to the loss.
pub const BALANCE_TOLERANCE_PLANT: f64 = 1e-3;
/// Tolerance of the energy balance recomputed from the telemetry (the torque sampled once
/// per step, at the last substep's midpoint, where the plant integrates it per substep),
/// relative to the loss.
pub const BALANCE_TOLERANCE_TELEMETRY: f64 = 0.05;

/// How the bearings are killed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
pub enum BearingKill {
    /// `amplifier.dead` on every axis: the coil currents freewheel to zero through the bridge
    /// diodes.
    #[serde(rename = "amplifier.dead")]
    AmplifierDead,
    /// `coil.open` on every coil: every current is zero at once.
    #[serde(rename = "coil.open")]
    CoilOpen,
}

impl BearingKill {
    /// Parses `amplifier.dead` / `coil.open`.
    pub fn parse(text: &str) -> Result<BearingKill> {
        match text {
            "amplifier.dead" => Ok(BearingKill::AmplifierDead),
            "coil.open" => Ok(BearingKill::CoilOpen),
            other => Err(Error::Usage(format!(
                "--fault {other}: expected amplifier.dead or coil.open"
            ))),
        }
    }

    /// The fault kind's name.
    pub fn name(self) -> &'static str {
        match self {
            BearingKill::AmplifierDead => "amplifier.dead",
            BearingKill::CoilOpen => "coil.open",
        }
    }
}

/// What to run.
#[derive(Debug, Clone)]
pub struct DropPlan {
    /// CAN interface, or `loopback` (the built-in controller in this process).
    pub iface: String,
    /// Lock-step (virtual time) or real time.
    pub lockstep: bool,
    /// Speed before the drop, Hz (the rotor starts levitated at it; the controller commands
    /// it).
    pub speed_hz: f64,
    /// Levitated time at speed before the drop, s.
    pub drop_at_s: f64,
    /// How the bearings are killed.
    pub fault: BearingKill,
    /// Run length after the drop, s.
    pub duration_s: f64,
}

/// The run's telemetry as the drop analysis needs it.
#[derive(Debug, Clone, Default)]
pub struct DropTrace {
    /// Sensors, touchdown bits and time ([`transient::read_trace`]).
    pub base: transient::Trace,
    /// Rotor speed per row, Hz.
    pub speed_hz: Vec<f64>,
    /// Per touchdown bearing: normal force per row, N.
    pub normal_n: Vec<Vec<f64>>,
    /// Per touchdown bearing: friction torque per row, N·m.
    pub torque_nm: Vec<Vec<f64>>,
    /// The plant's friction-work counter per row, J.
    pub friction_work_j: Vec<f64>,
}

/// Reads `telemetry.csv` of the emulator: [`transient::read_trace`]'s columns plus `speed`,
/// `touchdown<k>_normal`, `touchdown<k>_friction_torque` and `friction_work`.
pub fn read_trace(path: &Path) -> Result<DropTrace> {
    let table = transient::Table::read(path)?;
    let mut normal_n = Vec::new();
    let mut torque_nm = Vec::new();
    while let Ok(c) = table.col(&format!("touchdown{}_normal", normal_n.len())) {
        let t = table.col(&format!("touchdown{}_friction_torque", normal_n.len()))?;
        normal_n.push(table.column(c));
        torque_nm.push(table.column(t));
    }
    Ok(DropTrace {
        base: transient::trace_of(&table)?,
        speed_hz: table.column(table.col("speed")?),
        normal_n,
        torque_nm,
        friction_work_j: table.column(table.col("friction_work")?),
    })
}

/// One touchdown bearing's contact forces after the drop.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct ContactForces {
    /// Index k of the `[[touchdown]]`.
    pub touchdown: usize,
    /// Peak normal force, N.
    pub peak_n: f64,
    /// Its time, s.
    pub peak_time_s: f64,
    /// RMS of the normal force after the drop, N.
    pub rms_n: f64,
    /// Mean normal force after the drop, N.
    pub mean_n: f64,
    /// Contacts after the drop.
    pub contacts: Contacts,
}

/// The whirl at one sensor in one window.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct WhirlWindow {
    /// Sensor name.
    pub sensor: String,
    /// Window start and end, s.
    pub from_s: f64,
    /// End, s.
    pub to_s: f64,
    /// Mean speed in the window, Hz.
    pub speed_hz: f64,
    /// Net turns in the sense of the spin (negative: backward).
    pub net_turns: f64,
    /// RMS radius of the orbit about its mean, m.
    pub orbit_rms_m: f64,
    /// Revolutions of the sensor position about the catcher's centre in the sense of the spin
    /// ([`revolutions`] outside r = [`REVOLUTION_RADIUS_FRACTION`]·C_min): how far the
    /// journal travelled round its catcher.
    pub revolutions: f64,
    /// Direction.
    pub direction: OrbitWhirl,
}

/// The spin's energy.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Energy {
    /// Rotor polar moment of inertia J_p, kg·m².
    pub polar_inertia_kg_m2: f64,
    /// ½·J_p·Ω² at the drop, J.
    pub at_drop_j: f64,
    /// ½·J_p·Ω² at the end, J.
    pub at_end_j: f64,
    /// Kinetic-energy loss, J.
    pub loss_j: f64,
    /// Dissipated by the touchdown friction from the drop to the end, the plant's counter, J.
    pub dissipated_j: f64,
    /// The same recomputed from the telemetry, ∫−ΣT·Ω dt (trapezoid over the rows), J.
    pub dissipated_from_telemetry_j: f64,
    /// |dissipated − loss| / loss.
    pub balance_error: f64,
    /// |dissipated from telemetry − loss| / loss.
    pub balance_error_telemetry: f64,
    /// Both within their tolerances ([`BALANCE_TOLERANCE_PLANT`],
    /// [`BALANCE_TOLERANCE_TELEMETRY`]).
    pub balance_closes: bool,
}

/// The coast-down.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct CoastDown {
    /// Speed at the drop, Hz.
    pub speed_at_drop_hz: f64,
    /// Speed at the end, Hz.
    pub speed_at_end_hz: f64,
    /// Time from the drop to the first sample below [`STOP_FRACTION`] of the speed before
    /// the drop, s (None: did not stop within the run).
    pub time_to_stop_s: Option<f64>,
    /// Mean deceleration from the drop to the stop (or the end), rad/s².
    pub deceleration_rad_s2: f64,
    /// Mean deceleration the friction torques of the telemetry give, −ΣT̄/J_p, rad/s².
    pub deceleration_from_torque_rad_s2: f64,
    /// The most the contacts allow, Σμ_k·R_k·F̄_n,k/J_p (saturated Coulomb friction), rad/s².
    pub deceleration_bound_rad_s2: f64,
}

/// The figures of a drop.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct DropOutcome {
    /// Drop time, s.
    pub drop_s: f64,
    /// C_min, m.
    pub clearance_m: f64,
    /// Per touchdown bearing.
    pub contacts: Vec<ContactForces>,
    /// OrbitWhirl per sensor and window.
    pub whirl: Vec<WhirlWindow>,
    /// Backward whirl in some window at some sensor.
    pub backward_whirl: bool,
    /// The spin's energy.
    pub energy: Energy,
    /// The coast-down.
    pub coast: CoastDown,
    /// At the end every touchdown bearing touches or every sensor reads r ≥ 0.97·C_min
    /// (on the catchers; see [`transient::Outcome::succeeded`] for why not the bits alone).
    pub on_catchers_at_end: bool,
}

/// Friction μ and journal radius R of each touchdown bearing.
pub type Catcher = (f64, f64);

/// The figures of `tr` (see the module doc): drop at `drop_s`, speed before it `speed_hz`,
/// C_min `clearance_m`, polar moment of inertia `polar_inertia_kg_m2`, catchers' (μ, R).
pub fn analyse(
    tr: &DropTrace,
    drop_s: f64,
    speed_hz: f64,
    clearance_m: f64,
    polar_inertia_kg_m2: f64,
    catchers: &[Catcher],
) -> DropOutcome {
    let t = &tr.base.time_s;
    let n = t.len();
    let first = t.iter().position(|&x| x >= drop_s).unwrap_or(n);
    let after = first..n;
    let span = |i: usize| {
        if i + 1 < n {
            t[i + 1] - t[i]
        } else {
            0.0
        }
    };
    let land = transient::analyse(
        &tr.base,
        Manoeuvre::Land,
        drop_s,
        clearance_m,
        catchers.len(),
    );
    let rows = after.len().max(1) as f64;
    let contacts = land
        .contacts
        .iter()
        .enumerate()
        .map(|(k, c)| {
            let f = &tr.normal_n[k];
            let (peak_n, at) = after.clone().map(|i| (f[i], i)).fold(
                (0.0, first.min(n.saturating_sub(1))),
                |p, x| {
                    if x.0 > p.0 {
                        x
                    } else {
                        p
                    }
                },
            );
            ContactForces {
                touchdown: k,
                peak_n,
                peak_time_s: t.get(at).copied().unwrap_or(0.0),
                rms_n: (after.clone().map(|i| f[i] * f[i]).sum::<f64>() / rows).sqrt(),
                mean_n: after.clone().map(|i| f[i]).sum::<f64>() / rows,
                contacts: c.clone(),
            }
        })
        .collect::<Vec<_>>();
    // OrbitWhirl windows: the first FIRST_WINDOW_S after the drop, then the rest.
    let split = t
        .iter()
        .position(|&x| x >= drop_s + FIRST_WINDOW_S)
        .unwrap_or(n);
    let windows = [(first, split), (split, n)];
    let mut whirl_out = Vec::new();
    for (s, name) in tr.base.sensors.iter().enumerate() {
        for &(a, b) in &windows {
            if b <= a + 1 {
                continue;
            }
            let speed = tr.speed_hz[a..b].iter().sum::<f64>() / (b - a) as f64;
            let (x, y) = (&tr.base.xy_m[s][0][a..b], &tr.base.xy_m[s][1][a..b]);
            let len = (b - a) as f64;
            let (mx, my) = (x.iter().sum::<f64>() / len, y.iter().sum::<f64>() / len);
            let orbit_rms_m = (x
                .iter()
                .zip(y)
                .map(|(x, y)| (x - mx).powi(2) + (y - my).powi(2))
                .sum::<f64>()
                / len)
                .sqrt();
            let revolutions = revolutions(x, y, REVOLUTION_RADIUS_FRACTION * clearance_m)
                * if speed < 0.0 { -1.0 } else { 1.0 };
            let direction = match whirl::direction(x, y, speed) {
                OrbitWhirl::Forward if revolutions >= whirl::MIN_TURNS => OrbitWhirl::Forward,
                OrbitWhirl::Backward if revolutions <= -whirl::MIN_TURNS => OrbitWhirl::Backward,
                _ => OrbitWhirl::None,
            };
            whirl_out.push(WhirlWindow {
                sensor: name.clone(),
                from_s: t[a],
                to_s: t[b - 1],
                speed_hz: speed,
                net_turns: whirl::net_turns(x, y, speed),
                orbit_rms_m,
                revolutions,
                direction,
            });
        }
    }
    let backward_whirl = whirl_out
        .iter()
        .any(|w| w.direction == OrbitWhirl::Backward);
    // Energy of the spin.
    let jp = polar_inertia_kg_m2;
    let omega = |i: usize| tr.speed_hz[i] * std::f64::consts::TAU;
    let ke = |i: usize| 0.5 * jp * omega(i).powi(2);
    let (at_drop_j, at_end_j) = if first < n {
        (ke(first), ke(n - 1))
    } else {
        (0.0, 0.0)
    };
    let loss_j = at_drop_j - at_end_j;
    let torque = |i: usize| tr.torque_nm.iter().map(|c| c[i]).sum::<f64>();
    let dissipated_j = if first < n {
        tr.friction_work_j[n - 1] - tr.friction_work_j[first]
    } else {
        0.0
    };
    let dissipated_from_telemetry_j = (first..n.saturating_sub(1))
        .map(|i| -0.5 * (torque(i) * omega(i) + torque(i + 1) * omega(i + 1)) * span(i))
        .sum::<f64>();
    let rel = |x: f64| {
        if loss_j > 0.0 {
            (x - loss_j).abs() / loss_j
        } else {
            0.0
        }
    };
    let energy = Energy {
        polar_inertia_kg_m2: jp,
        at_drop_j,
        at_end_j,
        loss_j,
        dissipated_j,
        dissipated_from_telemetry_j,
        balance_error: rel(dissipated_j),
        balance_error_telemetry: rel(dissipated_from_telemetry_j),
        balance_closes: rel(dissipated_j) <= BALANCE_TOLERANCE_PLANT
            && rel(dissipated_from_telemetry_j) <= BALANCE_TOLERANCE_TELEMETRY,
    };
    // The coast-down.
    let stop = after
        .clone()
        .find(|&i| tr.speed_hz[i] < STOP_FRACTION * speed_hz);
    let end = stop.unwrap_or(n.saturating_sub(1));
    let (speed_at_drop_hz, speed_at_end_hz) = if first < n {
        (tr.speed_hz[first], tr.speed_hz[n - 1])
    } else {
        (0.0, 0.0)
    };
    let elapsed = if first < n { t[end] - t[first] } else { 0.0 };
    let mean_over = |f: &dyn Fn(usize) -> f64| {
        if end > first {
            (first..end).map(|i| f(i) * span(i)).sum::<f64>() / elapsed
        } else {
            0.0
        }
    };
    let coast = CoastDown {
        speed_at_drop_hz,
        speed_at_end_hz,
        time_to_stop_s: stop.map(|i| t[i] - drop_s),
        deceleration_rad_s2: if elapsed > 0.0 {
            (omega(first) - omega(end)) / elapsed
        } else {
            0.0
        },
        deceleration_from_torque_rad_s2: -mean_over(&torque) / jp,
        deceleration_bound_rad_s2: mean_over(&|i| {
            catchers
                .iter()
                .enumerate()
                .map(|(k, &(mu, r))| mu * r * tr.normal_n[k][i])
                .sum::<f64>()
        }) / jp,
    };
    let on_catchers_at_end = n > 0
        && (land.contacts.iter().all(|c| c.at_end)
            || land
                .sensors
                .iter()
                .all(|s| s.end_m >= (1.0 - transient::SETTLING_BAND_FRACTION) * clearance_m));
    DropOutcome {
        drop_s,
        clearance_m,
        contacts,
        whirl: whirl_out,
        backward_whirl,
        energy,
        coast,
        on_catchers_at_end,
    }
}

/// Revolutions of (x, y) about the origin, positive from x toward y: the sum of the angle
/// steps (each in (−π, π]) from one sample at r ≥ `min_radius_m` to the next such sample
/// (samples nearer the origin are passed over, so the path is taken round the disc of that
/// radius the short way: the angle of a point near the centre means nothing, and a loop that
/// dips into the disc and out again does not count a turn).
pub fn revolutions(x: &[f64], y: &[f64], min_radius_m: f64) -> f64 {
    let mut last: Option<f64> = None;
    let mut total = 0.0;
    for (&x, &y) in x.iter().zip(y) {
        if x.hypot(y) < min_radius_m {
            continue;
        }
        let a = y.atan2(x);
        if let Some(l) = last {
            let mut d = a - l;
            if d > std::f64::consts::PI {
                d -= std::f64::consts::TAU;
            } else if d <= -std::f64::consts::PI {
                d += std::f64::consts::TAU;
            }
            total += d;
        }
        last = Some(a);
    }
    total / std::f64::consts::TAU
}

/// A finished drop.
#[derive(Debug, Clone)]
pub struct DropRun {
    /// Rig name.
    pub rig: String,
    /// The plan.
    pub plan: DropPlan,
    /// The figures.
    pub outcome: DropOutcome,
    /// The emulator's summary.
    pub summary: Summary,
    /// The telemetry file.
    pub telemetry: PathBuf,
    /// The telemetry as read.
    pub trace: DropTrace,
}

/// The `[[fault]]`s of the drop: the bearings killed and the drive tripped at `plan.drop_at_s`.
pub fn faults(rig: &Rig, plan: &DropPlan) -> Vec<FaultSpec> {
    let at = |kind: FaultKind, target: String, i: usize| FaultSpec {
        name: format!("drop: {} {target}", kind.name()).trim().to_string(),
        kind,
        target,
        trigger: Trigger::AtTime(plan.drop_at_s),
        duration_s: None,
        seed: 0x5EED_0000 + i as u64,
        file: rig.path.clone(),
        line: 0,
    };
    let mut out = match plan.fault {
        BearingKill::AmplifierDead => vec![at(FaultKind::AmplifierDead, "all".into(), 0)],
        BearingKill::CoilOpen => rig
            .bearings
            .iter()
            .flat_map(|b| {
                ["x", "y"].into_iter().flat_map(move |xy| {
                    ["plus", "minus"]
                        .into_iter()
                        .map(move |pm| format!("coil.{}.{xy}.{pm}", b.name))
                })
            })
            .enumerate()
            .map(|(i, target)| at(FaultKind::CoilOpen, target, i))
            .collect(),
    };
    out.push(at(FaultKind::DriveTrip, String::new(), out.len()));
    out
}

/// Runs the drop with the controller on `plan.iface` (for `loopback`: the built-in
/// controller on a thread of this process, commanding `speed_hz`; on a bus the controller
/// under test levitates the rotor and commands the speed — e.g. `amb-hil controller
/// --speed-profile FILE` with `[speed] start_hz = F`), writes the telemetry to
/// `out/telemetry.csv` and analyses it.
pub fn run(rig: &Rig, plan: &DropPlan, out: &Path) -> Result<DropRun> {
    let clearance_m = amb_rig::assembly::min_clearance_m(rig)?.ok_or_else(|| {
        Error::Usage("the rig has no [[touchdown]] bearings: nothing to drop onto".into())
    })?;
    if !(plan.speed_hz.is_finite() && plan.speed_hz > 0.0 && plan.speed_hz <= 1000.0) {
        return Err(Error::Usage(format!(
            "--speed-hz {}: not in (0, 1000] Hz",
            plan.speed_hz
        )));
    }
    if !(plan.drop_at_s.is_finite() && (0.0..=600.0).contains(&plan.drop_at_s)) {
        return Err(Error::Usage(format!(
            "--drop-at-s {}: not in 0 … 600 s",
            plan.drop_at_s
        )));
    }
    if !(plan.duration_s.is_finite() && plan.duration_s > 0.0 && plan.duration_s <= 600.0) {
        return Err(Error::Usage(format!(
            "--duration-s {}: not in (0, 600] s",
            plan.duration_s
        )));
    }
    let catchers: Vec<Catcher> = rig
        .plant_config()?
        .touchdowns
        .iter()
        .map(|t| (t.element.friction_coefficient, t.element.journal_radius_m))
        .collect();
    let specs = faults(rig, plan);
    if specs.len() > amb_rig::fault_spec::MAX_FAULTS {
        return Err(Error::Usage(format!(
            "--fault coil.open: {} coils need {} faults, at most {}; use amplifier.dead",
            specs.len() - 1,
            specs.len(),
            amb_rig::fault_spec::MAX_FAULTS
        )));
    }
    let total_s = plan.drop_at_s + plan.duration_s;
    let mut scenario = Scenario::constant("commission drop", plan.speed_hz, total_s);
    scenario.levitated = true;
    scenario.faults = specs;
    let peer = PeerConfig {
        compute_delay_ns: 0,
        jitter_ns: 0,
        lift_off: false,
        speed_profile: Some(Scenario::constant("drive", plan.speed_hz, total_s)),
        no_rearm: false,
        misbehave: Misbehaviour::default(),
    };
    let (summary, telemetry) =
        transient::run_emulator(rig, &scenario, &plan.iface, plan.lockstep, peer, None, out)?;
    let trace = read_trace(&telemetry)?;
    if trace.normal_n.len() != catchers.len() {
        return Err(Error::Run(format!(
            "{}: {} touchdown columns for {} touchdown bearings",
            telemetry.display(),
            trace.normal_n.len(),
            catchers.len()
        )));
    }
    let jp = ModalModel::build(&rig.rotor, rig.modes)?.polar_inertia_kg_m2;
    let outcome = analyse(
        &trace,
        plan.drop_at_s,
        plan.speed_hz,
        clearance_m,
        jp,
        &catchers,
    );
    Ok(DropRun {
        rig: rig.name.clone(),
        plan: plan.clone(),
        outcome,
        summary,
        telemetry,
        trace,
    })
}

/// The JSON of a run.
pub fn json(r: &DropRun) -> serde_json::Value {
    serde_json::json!({
        "rig": r.rig,
        "iface": r.plan.iface,
        "lockstep": r.plan.lockstep,
        "speed_hz": r.plan.speed_hz,
        "drop_at_s": r.plan.drop_at_s,
        "duration_s": r.plan.duration_s,
        "fault": r.plan.fault,
        "outcome": r.outcome,
        "first_whirl_window_s": FIRST_WINDOW_S,
        "revolution_radius_fraction_of_clearance": REVOLUTION_RADIUS_FRACTION,
        "stop_fraction": STOP_FRACTION,
        "balance_tolerance_plant": BALANCE_TOLERANCE_PLANT,
        "balance_tolerance_telemetry": BALANCE_TOLERANCE_TELEMETRY,
        "trips": r.summary.watchdog_trips,
        "lockstep_timeouts": r.summary.lockstep_timeouts,
        "steps": r.summary.steps,
        "plant_fault": r.summary.fault.as_ref().map(|f| f.to_string()),
    })
}

fn whirl_name(w: OrbitWhirl) -> &'static str {
    match w {
        OrbitWhirl::Forward => "forward",
        OrbitWhirl::Backward => "BACKWARD",
        OrbitWhirl::None => "none",
    }
}

/// Writes `drop.json`, `drop.csv` (per touchdown bearing), `report.md` and the pictures
/// (`drop-speed`, `drop-contact`, `drop-orbit`, PNG and SVG) into `dir`; returns the files.
pub fn write(r: &DropRun, dir: &Path) -> Result<Vec<PathBuf>> {
    let o = &r.outcome;
    let mut files = Vec::new();
    let jp = dir.join("drop.json");
    let text = serde_json::to_string_pretty(&json(r)).map_err(|e| Error::json("drop", e))?;
    std::fs::write(&jp, text).map_err(|e| Error::io(&jp, e))?;
    files.push(jp);
    let cp = dir.join("drop.csv");
    let mut csv = String::from(
        "touchdown,peak_normal_n,peak_time_s,rms_normal_n,mean_normal_n,new_contacts,\
         in_contact_s,in_contact_at_end\n",
    );
    for c in &o.contacts {
        csv += &format!(
            "{},{:.6e},{:.6},{:.6e},{:.6e},{},{:.6},{}\n",
            c.touchdown,
            c.peak_n,
            c.peak_time_s,
            c.rms_n,
            c.mean_n,
            c.contacts.new_contacts,
            c.contacts.in_contact_s,
            u8::from(c.contacts.at_end)
        );
    }
    std::fs::write(&cp, csv).map_err(|e| Error::io(&cp, e))?;
    files.push(cp);
    let e = &o.energy;
    let c = &o.coast;
    let mut md = format!(
        "# Commissioning rehearsal: drop onto the touchdown bearings — {}\n\n\
         Controller on `{}`, {}. Levitated at {:.2} Hz; at t = {:.3} s `{}` on every {} and \
         `drive.trip` (the drive lets go of the rotor); run to t = {:.3} s ({} steps). \
         Supervision trips: {}.\n\n\
         Modelled: the catchers are fixed rings with Coulomb friction (μ from the rig, no \
         inner-race spin-up, no windage): the coast-down is a dry-friction one, \
         J_p·dΩ/dt = ΣT_k.\n\n",
        r.rig,
        r.plan.iface,
        if r.plan.lockstep {
            "lock-step (virtual time: exact and repeatable)"
        } else {
            "real time (includes the bus's and the controller's own timing)"
        },
        r.plan.speed_hz,
        o.drop_s,
        r.plan.fault.name(),
        match r.plan.fault {
            BearingKill::AmplifierDead => "axis",
            BearingKill::CoilOpen => "coil",
        },
        o.drop_s + r.plan.duration_s,
        r.summary.steps,
        r.summary.watchdog_trips,
    );
    md += &format!(
        "**{}** {}\n\n",
        if o.backward_whirl {
            "BACKWARD WHIRL after the drop."
        } else {
            "No backward whirl after the drop."
        },
        if o.on_catchers_at_end {
            "The rotor is on its catchers at the end."
        } else {
            "The rotor is NOT on its catchers at the end."
        }
    );
    md += &format!(
        "## Contact forces (after the drop)\n\n\
         | touchdown | peak F_n, N | at t, s | RMS F_n, N | mean F_n, N | new contacts | in \
         contact, s | at the end |\n|---|---|---|---|---|---|---|---|\n{}",
        o.contacts
            .iter()
            .map(|c| format!(
                "| {} | {:.1} | {:.4} | {:.1} | {:.1} | {} | {:.3} | {} |\n",
                c.touchdown,
                c.peak_n,
                c.peak_time_s,
                c.rms_n,
                c.mean_n,
                c.contacts.new_contacts,
                c.contacts.in_contact_s,
                if c.contacts.at_end { "yes" } else { "no" }
            ))
            .collect::<String>()
    );
    md += &format!(
        "\n## OrbitWhirl (relative to the spin; backward = rolling round the catcher against the \
         spin, the dangerous one)\n\n\
         Net turns of the orbit about its mean in the sense of the spin (src/commission/whirl.rs), \
         and revolutions of the sensor position round the catcher's centre (at r ≥ {} × C_min); \
         a direction where both are ±{} or more the same way (less than one: a partial rub, \
         not a sustained whirl). Windows: the first {:.0} ms after the drop, then the rest.\n\n\
         | sensor | from t, s | to t, s | mean speed, Hz | orbit RMS, µm | net turns | \
         revolutions | whirl |\n|---|---|---|---|---|---|---|---|\n{}",
        REVOLUTION_RADIUS_FRACTION,
        whirl::MIN_TURNS,
        FIRST_WINDOW_S * 1e3,
        o.whirl
            .iter()
            .map(|w| format!(
                "| {} | {:.3} | {:.3} | {:.2} | {:.1} | {:+.1} | {:+.2} | {} |\n",
                w.sensor,
                w.from_s,
                w.to_s,
                w.speed_hz,
                w.orbit_rms_m * 1e6,
                w.net_turns,
                w.revolutions,
                whirl_name(w.direction)
            ))
            .collect::<String>()
    );
    md += &format!(
        "\n## Energy of the spin\n\n\
         J_p = {:.4} kg·m² (shaft elements and disks). ½·J_p·Ω² at the drop {:.1} J, at the \
         end {:.1} J: loss {:.1} J. Dissipated by the touchdown friction: {:.1} J (the plant's \
         counter; balance error {:.2e}, tolerance {:.0e}), {:.1} J recomputed from the \
         telemetry's torques, ∫−ΣT·Ω dt (error {:.2e}, tolerance {:.0e}): the balance \
         **{}**.\n\n",
        e.polar_inertia_kg_m2,
        e.at_drop_j,
        e.at_end_j,
        e.loss_j,
        e.dissipated_j,
        e.balance_error,
        BALANCE_TOLERANCE_PLANT,
        e.dissipated_from_telemetry_j,
        e.balance_error_telemetry,
        BALANCE_TOLERANCE_TELEMETRY,
        if e.balance_closes {
            "closes"
        } else {
            "does NOT close"
        }
    );
    md += &format!(
        "## Coast-down\n\n{}. Mean deceleration {:.3} rad/s² ({:.3} Hz/s); from the telemetry's \
         friction torques −ΣT̄/J_p = {:.3} rad/s²; the most the contacts allow, \
         Σμ·R·F̄_n/J_p = {:.3} rad/s² (saturated sliding friction; less while a journal \
         rolls).\n\n",
        match c.time_to_stop_s {
            Some(s) => format!(
                "Stopped (below {:.0} % of {:.2} Hz) **{s:.3} s** after the drop",
                STOP_FRACTION * 100.0,
                r.plan.speed_hz
            ),
            None => format!(
                "**Did not stop within {:.3} s**: {:.3} Hz at the end (from {:.3} Hz at the drop)",
                r.plan.duration_s, c.speed_at_end_hz, c.speed_at_drop_hz
            ),
        },
        c.deceleration_rad_s2,
        c.deceleration_rad_s2 / std::f64::consts::TAU,
        c.deceleration_from_torque_rad_s2,
        c.deceleration_bound_rad_s2,
    );
    md += "Pictures: drop-speed.png (speed), drop-contact.png (normal forces), drop-orbit.png \
           (orbits at the sensors after the drop, with the clearance circle). The telemetry (one \
           row per step) is telemetry.csv; the per-catcher figures are in drop.csv.\n";
    let mp = dir.join("report.md");
    std::fs::write(&mp, md).map_err(|e| Error::io(&mp, e))?;
    files.push(mp);
    files.extend(pictures(r, dir)?);
    files.push(r.telemetry.clone());
    Ok(files)
}

fn pictures(r: &DropRun, dir: &Path) -> Result<Vec<PathBuf>> {
    let tr = &r.trace;
    let t = &tr.base.time_s;
    let o = &r.outcome;
    let mut files = Vec::new();
    let speed = Chart {
        title: format!("{}: speed, drop at t = {:.3} s", r.rig, o.drop_s),
        x_label: "time [s]".into(),
        y_label: "speed [Hz]".into(),
        curves: vec![Curve::line(
            "rotor speed",
            PALETTE[2],
            t.iter().copied().zip(tr.speed_hz.iter().copied()).collect(),
        )],
        ..Chart::default()
    };
    files.extend(speed.write(dir, "drop-speed")?);
    let contact = Chart {
        title: format!("{}: touchdown normal forces", r.rig),
        x_label: "time [s]".into(),
        y_label: "normal force [N]".into(),
        curves: tr
            .normal_n
            .iter()
            .enumerate()
            .map(|(k, f)| {
                Curve::line(
                    format!("touchdown {k}"),
                    PALETTE[(2 + k) % PALETTE.len()],
                    t.iter().copied().zip(f.iter().copied()).collect(),
                )
            })
            .collect(),
        ..Chart::default()
    };
    files.extend(contact.write(dir, "drop-contact")?);
    let first = t.iter().position(|&x| x >= o.drop_s).unwrap_or(t.len());
    let c_um = o.clearance_m * 1e6;
    let mut curves: Vec<Curve> = tr
        .base
        .sensors
        .iter()
        .enumerate()
        .map(|(s, name)| {
            Curve::line(
                format!("sensor {name}"),
                PALETTE[(2 + s) % PALETTE.len()],
                (first..t.len())
                    .map(|i| (tr.base.xy_m[s][0][i] * 1e6, tr.base.xy_m[s][1][i] * 1e6))
                    .collect(),
            )
        })
        .collect();
    curves.push(
        Curve::line(
            "C_min",
            PALETTE[1],
            (0..=360)
                .map(|d| {
                    let a = f64::from(d).to_radians();
                    (c_um * a.cos(), c_um * a.sin())
                })
                .collect(),
        )
        .with_stroke(Stroke::Dashed),
    );
    let orbit = Chart {
        title: format!("{}: orbits after the drop", r.rig),
        x_label: "x [µm]".into(),
        y_label: "y [µm]".into(),
        curves,
        equal_aspect: true,
        ..Chart::default()
    };
    files.extend(orbit.write(dir, "drop-orbit")?);
    Ok(files)
}

/// Logs what a drop gave: each contact's peak force, the whirl, the energy balance and the
/// coast-down, the files; warns when the energy balance does not close.
pub fn announce(r: &DropRun, files: &[PathBuf], out: &Path) {
    let o = &r.outcome;
    for c in &o.contacts {
        tracing::info!(
            "touchdown {}: peak normal force {:.1} N at t = {:.4} s, RMS {:.1} N",
            c.touchdown,
            c.peak_n,
            c.peak_time_s,
            c.rms_n
        );
    }
    tracing::info!(
        "whirl: {}; energy at the drop {:.1} J, dissipated {:.1} J (balance {}); {}; wrote {}",
        if o.backward_whirl {
            "BACKWARD whirl after the drop"
        } else {
            "no backward whirl"
        },
        o.energy.at_drop_j,
        o.energy.dissipated_j,
        if o.energy.balance_closes {
            "closes"
        } else {
            "does not close"
        },
        match o.coast.time_to_stop_s {
            Some(s) => format!("stopped {s:.3} s after the drop"),
            None => format!(
                "did not stop: {:.2} Hz at the end, {:.3} rad/s²",
                o.coast.speed_at_end_hz, o.coast.deceleration_rad_s2
            ),
        },
        files
            .iter()
            .map(|p| p.display().to_string())
            .collect::<Vec<_>>()
            .join(", ")
    );
    if !o.energy.balance_closes {
        tracing::warn!(
            "the energy balance does not close (plant counter {:.2e}, telemetry {:.2e} of the \
             loss): see {}",
            o.energy.balance_error,
            o.energy.balance_error_telemetry,
            out.join("report.md").display()
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Revolutions about the origin: a circle twice forward, once backward; a fall from the
    /// centre to the bottom and a slide of 0.09 rad: the samples near the centre do not
    /// count; a loop beside the origin that dips into the disc: none.
    #[test]
    fn revolutions_round_the_centre() {
        let circle = |turns: f64, n: usize| -> (Vec<f64>, Vec<f64>) {
            (0..=n)
                .map(|i| {
                    let a = std::f64::consts::TAU * turns * i as f64 / n as f64;
                    (a.cos(), a.sin())
                })
                .unzip()
        };
        let (x, y) = circle(2.0, 100);
        assert!((revolutions(&x, &y, 0.5) - 2.0).abs() < 1e-12);
        let (x, y) = circle(-1.0, 100);
        assert!((revolutions(&x, &y, 0.5) + 1.0).abs() < 1e-12);
        let (mut x, mut y): (Vec<f64>, Vec<f64>) = (0..10).map(|i| (0.0, -0.1 * i as f64)).unzip();
        for i in 0..10 {
            let a = -std::f64::consts::FRAC_PI_2 - 0.01 * i as f64;
            x.push(a.cos());
            y.push(a.sin());
        }
        let r = revolutions(&x, &y, 0.5);
        assert!((r + 0.09 / std::f64::consts::TAU).abs() < 1e-12, "{r}");
        // A loop of radius 0.8 about (0, −1), ten times: it dips into the disc r < 0.5 at
        // its top and does not go round the origin.
        let (x, y): (Vec<f64>, Vec<f64>) = (0..=1000)
            .map(|i| {
                let a = std::f64::consts::TAU * 10.0 * i as f64 / 1000.0;
                (0.8 * a.cos(), -1.0 + 0.8 * a.sin())
            })
            .unzip();
        let r = revolutions(&x, &y, 0.5);
        assert!(r.abs() < 1e-12, "{r}");
    }

    /// A synthetic trace at 1 kHz, C_min = 0.15 mm: drop at 0.01 s; one catcher (μ = 0.1, R = 0.1 m) with a
    /// constant 100 N from the drop on and the torque −μ·F_n·R = −1 N·m; J_p = 1 kg·m², so
    /// Ω falls at 1 rad/s² from 10 Hz; the orbit turns backward (clockwise) once per 10 ms.
    /// Checked: the peak and RMS force, the whirl backward in both windows, the kinetic
    /// energy loss equal to ∫T·Ω dt, the deceleration and its bound 1 rad/s², no stop.
    #[test]
    fn figures_of_a_synthetic_drop() {
        let n = 300;
        let dt = 1e-3;
        let t: Vec<f64> = (0..n).map(|i| i as f64 * dt).collect();
        let on = |i: usize| t[i] >= 0.01;
        let w0 = 10.0 * std::f64::consts::TAU;
        let omega: Vec<f64> = (0..n)
            .map(|i| if on(i) { w0 - (t[i] - 0.01) } else { w0 })
            .collect();
        let (x, y): (Vec<f64>, Vec<f64>) = (0..n)
            .map(|i| {
                let a = -std::f64::consts::TAU * t[i] / 0.01;
                (1e-4 * a.cos(), 1e-4 * a.sin())
            })
            .unzip();
        let normal: Vec<f64> = (0..n).map(|i| if on(i) { 100.0 } else { 0.0 }).collect();
        let torque: Vec<f64> = normal.iter().map(|f| -0.1 * f * 0.1).collect();
        // The plant's counter: the exact integral −∫T·Ω dt (T constant, Ω linear).
        let work: Vec<f64> = (0..n)
            .map(|i| {
                if on(i) {
                    let s = t[i] - 0.01;
                    w0 * s - 0.5 * s * s
                } else {
                    0.0
                }
            })
            .collect();
        let tr = DropTrace {
            base: transient::Trace {
                time_s: t.clone(),
                sensors: vec!["s".into()],
                xy_m: vec![[x, y]],
                touchdown: normal.iter().map(|&f| u32::from(f > 0.0)).collect(),
            },
            speed_hz: omega.iter().map(|w| w / std::f64::consts::TAU).collect(),
            normal_n: vec![normal],
            torque_nm: vec![torque],
            friction_work_j: work,
        };
        let o = analyse(&tr, 0.01, 10.0, 1.5e-4, 1.0, &[(0.1, 0.1)]);
        let c = &o.contacts[0];
        assert_eq!(c.peak_n, 100.0);
        assert!((c.peak_time_s - 0.01).abs() < 1e-12);
        assert!((c.rms_n - 100.0).abs() < 1e-9);
        assert_eq!(c.contacts.new_contacts, 1);
        assert!(o.backward_whirl);
        assert_eq!(o.whirl.len(), 2);
        assert!(o.whirl.iter().all(|w| w.direction == OrbitWhirl::Backward));
        assert!(o.whirl[0].net_turns < -8.0, "{:?}", o.whirl);
        // 99 sample steps of the first window, 0.1 turn each, backward (r = 1e-4 m ≥
        // 0.5·C_min = 0.75e-4 m).
        assert!((o.whirl[0].revolutions + 9.9).abs() < 1e-9, "{:?}", o.whirl);
        let e = &o.energy;
        let (w_end, s_end) = (omega[n - 1], t[n - 1] - 0.01);
        assert!((e.loss_j - 0.5 * (w0 * w0 - w_end * w_end)).abs() < 1e-9);
        assert!((e.dissipated_j - (w0 * s_end - 0.5 * s_end * s_end)).abs() < 1e-9);
        assert!(e.balance_error < 1e-9, "{e:?}");
        assert!(e.balance_error_telemetry < 1e-6, "{e:?}");
        assert!(e.balance_closes);
        assert_eq!(o.coast.time_to_stop_s, None);
        assert!((o.coast.deceleration_rad_s2 - 1.0).abs() < 1e-9);
        assert!((o.coast.deceleration_from_torque_rad_s2 - 1.0).abs() < 1e-9);
        assert!((o.coast.deceleration_bound_rad_s2 - 1.0).abs() < 1e-9);
    }
}
