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

mod analysis;
mod report;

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
    /// The live panel (`--http`).
    pub panel: Option<amb_emu::session::PanelSetup>,
}

pub use analysis::{
    analyse, read_trace, revolutions, Catcher, CoastDown, ContactForces, DropOutcome, DropTrace,
    Energy, WhirlWindow,
};
pub use report::{announce, speed_chart, write};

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
    let (summary, telemetry) = transient::run_emulator(
        rig,
        &scenario,
        &plan.iface,
        plan.lockstep,
        peer,
        None,
        out,
        plan.panel.clone(),
    )?;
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
