//! Commissioning rehearsals: what a commissioning engineer measures on an AMB machine before
//! handing it over, done against the virtual rotor and the controller under test over CAN.
//!
//! `amb-hil commission sensitivity` ([`measure`]): with the controller levitating the rotor,
//! an excitation is added to the sensor signal the controller receives, one axis at a time
//! ([`amb_emu::runtime::excitation`]), and the sensitivity G_s(jω) = output / input of the
//! closed loop is estimated with its coherence ([`signal`]). Its peak gives the ISO 14839-3
//! zone ([`amb_rig::zones`]); the analytic G_s of the rig's built-in controller (the closed
//! loop [`crate::stability::LoopModel`] that the stability map uses) is the
//! reference the measurement is compared with. [`report`] writes the CSV, the Bode pictures
//! and report.md.
//!
//! `amb-hil commission lift-off` and `land` ([`transient`]): the controller lifts the rotor
//! off its touchdown bearings or lands it; peak displacement per sensor with its ISO 14839-2
//! zone, settling time and contacts from the emulator's telemetry. [`whirl`]: the whirl
//! direction of an orbit relative to the spin (for the drop onto the touchdown bearings).
//!
//! `amb-hil commission drop` ([`drop`]): at speed, the fault layer kills every bearing and
//! trips the drive; contact forces, whirl, the spin's energy and the coast-down.

pub mod drop;
pub mod report;
pub mod signal;
pub mod transient;
pub mod verdict;
pub mod whirl;

use nalgebra::Complex;

use crate::{Error, Result};
use amb_core::rotor::ModalModel;
use amb_emu::runtime::excitation::{Injection, Segment};
use amb_emu::runtime::sim_controller::{Misbehaviour, PeerConfig};
use amb_emu::runtime::{LoopConfig, Pacing, Summary};
use amb_emu::session::{Bus, Session};
use amb_rig::assembly::min_clearance_m;
use amb_rig::config::Rig;
use amb_rig::scenario::Scenario;
use amb_rig::zones;

use crate::stability::LoopModel;
use signal::{Design, ExcitationKind, Line};

/// What to measure.
#[derive(Debug, Clone)]
pub struct Plan {
    /// CAN interface, or `loopback` (the built-in controller in this process).
    pub iface: String,
    /// Lock-step (virtual time) or real time.
    pub lockstep: bool,
    /// AMB axes (bearing-major x/y indices), measured one after the other.
    pub axes: Vec<usize>,
    /// Band, Hz.
    pub band_hz: (f64, f64),
    /// Excitation.
    pub kind: ExcitationKind,
    /// Peak excitation, m.
    pub amplitude_m: f64,
    /// Lines (about).
    pub lines: usize,
    /// Periods skipped for the transient, then averaged, per axis.
    pub settle_periods: usize,
    /// Periods averaged.
    pub periods: usize,
    /// Levitated time before the first axis, s.
    pub settle_s: f64,
    /// The design target: the worst ISO 14839-3 zone accepted on any axis (None: none given;
    /// the report states each axis's zone and judges nothing).
    pub target: Option<zones::Zone>,
    /// The live panel (`--http`).
    pub panel: Option<amb_emu::session::PanelSetup>,
}

/// The default peak excitation as a fraction of the smallest touchdown clearance: the amplitude
/// rule. The rotor's own motion is (G_s − 1)·d, at most (|G_s| + 1)·|d| per line; with
/// |G_s| ≤ 5 (ISO 14839-3's C/D limit) and d = 0.05·C_min it stays below 0.3·C_min (the
/// ISO 14839-2 A/B limit) for a single line — a stepped sine's every frequency; a
/// multisine's lines share that peak.
pub const DEFAULT_AMPLITUDE_FRACTION: f64 = 0.05;

/// The least damping ratio of a closed-loop mode the stepped sine's settling time is made
/// for: a mode with ζ below it has a sensitivity peak near 1/(2ζ) > 5, ISO 14839-3 zone D,
/// whatever the measurement's accuracy.
pub const SETTLE_DAMPING_RATIO: f64 = 0.1;

/// What is left of a transient when a stepped-sine line's blocks start: 1 %.
pub const SETTLE_RESIDUE: f64 = 0.01;

/// The stepped sine's least settling time per line, s: a closed-loop mode at frequency f with
/// damping ζ decays as e^{−ζ·2πf·t}, below [`SETTLE_RESIDUE`] after ln(1/residue)/(2π·ζ·f).
/// The slowest mode of a levitated rotor is a rigid-body one, near the lowest natural
/// frequency of the rotor on the assigned stiffness (the modal model's first, `f_1_hz`; a
/// controller whose stiffness is the assigned one, as the RSM rig's, puts its rigid-body modes
/// there — known before the measurement, unlike the controller under test); with
/// ζ = [`SETTLE_DAMPING_RATIO`] this is
/// 0.98 s for the RSM rig's 7.5 Hz. A mode slower than that, or a flexural mode with
/// ζ·f below 0.1·f_1, shows as coherence below 1 at the lines near it.
pub fn line_settle_s(f_1_hz: f64) -> f64 {
    (1.0 / SETTLE_RESIDUE).ln() / (2.0 * std::f64::consts::PI * SETTLE_DAMPING_RATIO * f_1_hz)
}

/// The validity figures of one step of one axis (a frequency of a stepped sine; the whole
/// excitation otherwise).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepCheck {
    /// The step's first line, Hz.
    pub frequency_hz: f64,
    /// Largest rotor displacement at a sensor during the step (excitation excluded), m.
    pub peak_displacement_m: f64,
    /// Largest control current commanded during the step, A.
    pub peak_control_a: f64,
}

/// One axis's result.
#[derive(Debug, Clone)]
pub struct AxisResult {
    /// Axis index (bearing-major x/y).
    pub axis: usize,
    /// `lower.x`, … .
    pub name: String,
    /// The measured lines.
    pub lines: Vec<Line>,
    /// The analytic G_s at the same frequencies (rig with a built-in controller).
    pub model: Option<Vec<Complex<f64>>>,
    /// The analytic peak |G_s| on a fine grid over the band: (value, frequency Hz).
    pub model_peak: Option<(f64, f64)>,
    /// Per step of the design: the displacement and current peaks.
    pub checks: Vec<StepCheck>,
}

impl AxisResult {
    /// Peak |G_s| over lines with coherence ≥ `min_coherence`: (value, frequency Hz).
    pub fn peak(&self, min_coherence: f64) -> Option<(f64, f64)> {
        self.lines
            .iter()
            .filter(|l| l.coherence >= min_coherence)
            .map(|l| (l.g.norm(), l.frequency_hz))
            .fold(None, |m: Option<(f64, f64)>, x| match m {
                Some(p) if p.0 >= x.0 => Some(p),
                _ => Some(x),
            })
    }

    /// Its ISO 14839-3 zone: that of [`AxisResult::peak`] over the lines with coherence ≥
    /// [`report::MIN_COHERENCE`] (None: no such line).
    pub fn zone(&self) -> Option<zones::Zone> {
        self.peak(report::MIN_COHERENCE)
            .map(|p| zones::Zone::of(p.0, &zones::SENSITIVITY_LIMITS))
    }

    /// Peak of the analytic |G_s| at the measured lines: (value, frequency Hz) — what a
    /// perfect measurement on this grid would give.
    pub fn model_peak_on_lines(&self) -> Option<(f64, f64)> {
        let m = self.model.as_ref()?;
        m.iter()
            .zip(&self.lines)
            .map(|(g, l)| (g.norm(), l.frequency_hz))
            .fold(None, |acc: Option<(f64, f64)>, x| match acc {
                Some(p) if p.0 >= x.0 => Some(p),
                _ => Some(x),
            })
    }
}

/// A finished measurement.
#[derive(Debug, Clone)]
pub struct Measurement {
    /// Rig name.
    pub rig: String,
    /// The plan it followed.
    pub plan: Plan,
    /// The excitation's steps and lines.
    pub design: Design,
    /// The stepped sine's least settling time per line, s (the rule: [`line_settle_s`]).
    pub line_settle_s: f64,
    /// Per measured axis.
    pub axes: Vec<AxisResult>,
    /// The emulator's summary of the run (loop delay τ, trips, contacts).
    pub summary: Summary,
    /// Largest rotor displacement at a sensor while exciting (excitation excluded), m.
    pub peak_displacement_m: f64,
    /// Largest control current commanded while exciting, A.
    pub peak_control_a: f64,
    /// Smallest touchdown clearance C_min, m.
    pub clearance_m: f64,
    /// Bias current (linear range of the control current), A.
    pub bias_a: f64,
    /// What the analytic model leaves out for this rig.
    pub model_notes: Vec<String>,
}

impl Measurement {
    /// Whether the rotor stayed in ISO 14839-2 zone A (< 0.3·C_min) while exciting.
    pub fn in_zone_a(&self) -> bool {
        self.peak_displacement_m < zones::VIBRATION_AB * self.clearance_m
    }

    /// Whether both coils of every axis kept current (|i_c| < i₀): the linear range.
    pub fn in_linear_range(&self) -> bool {
        self.peak_control_a < self.bias_a
    }

    /// The step with the largest displacement (the worst for zone A): (axis, check).
    pub fn worst_displacement(&self) -> Option<(&str, StepCheck)> {
        self.worst(|c| c.peak_displacement_m)
    }

    /// The step with the largest control current (the worst for the linear range).
    pub fn worst_current(&self) -> Option<(&str, StepCheck)> {
        self.worst(|c| c.peak_control_a)
    }

    fn worst(&self, by: impl Fn(&StepCheck) -> f64) -> Option<(&str, StepCheck)> {
        self.axes
            .iter()
            .flat_map(|a| a.checks.iter().map(move |c| (a.name.as_str(), *c)))
            .fold(None, |m: Option<(&str, StepCheck)>, x| match m {
                Some(p) if by(&p.1) >= by(&x.1) => Some(p),
                _ => Some(x),
            })
    }

    /// The measurement's length in loop time: the levitated start plus every axis, s.
    pub fn duration_s(&self) -> f64 {
        self.plan.settle_s + self.axes.len() as f64 * self.design.duration_per_axis_s()
    }
}

/// Designs the excitation of `plan` for `rig` (the settling rule from the rig's modal
/// model): what [`measure`] plays, and how long it takes.
pub fn plan_design(rig: &Rig, plan: &Plan) -> Result<(Design, f64)> {
    let built = ModalModel::build(&rig.rotor, rig.modes)?;
    let f_1 = (0..built.modes())
        .map(|k| built.frequency_hz(k))
        .fold(f64::INFINITY, f64::min);
    let settle_s = line_settle_s(f_1);
    let timing = signal::Timing {
        settle_periods: plan.settle_periods,
        blocks: plan.periods.max(1),
        line_settle_s: settle_s,
    };
    let design = signal::design(
        plan.kind,
        plan.band_hz,
        rig.loop_rate_hz,
        plan.lines,
        plan.amplitude_m,
        &timing,
    );
    Ok((design, settle_s))
}

/// The analytic model of the sensitivity: the rig's linear closed loop ([`LoopModel`], the
/// one the stability map uses), on AMB axes only.
fn analytic_model(rig: &Rig, model: &ModalModel) -> Result<LoopModel> {
    let plant = rig.plant_config()?;
    if let Some(b) = plant
        .bearings
        .iter()
        .find(|b| !matches!(b.kind, amb_core::plant::bearing::BearingKind::Amb(_)))
    {
        return Err(Error::Usage(format!(
            "bearing `{}` is not an AMB: the sensitivity is measured on AMB axes",
            b.name
        )));
    }
    LoopModel::new(rig, model, None)
}

/// Points per decade of the analytic peak search.
pub const FINE_POINTS_PER_DECADE: usize = 200;

/// The analytic peak |G_s| of bearing `j` over `band_hz` on a log grid of
/// [`FINE_POINTS_PER_DECADE`]: (value, frequency Hz).
pub fn fine_peak(m: &LoopModel, j: usize, band_hz: (f64, f64)) -> (f64, f64) {
    let (lo, hi) = band_hz;
    let n = ((hi / lo).log10() * FINE_POINTS_PER_DECADE as f64)
        .ceil()
        .max(2.0) as usize;
    (0..=n)
        .map(|i| {
            let f = lo * (hi / lo).powf(i as f64 / n as f64);
            (m.sensitivity(f)[j].norm(), f)
        })
        .fold((0.0, lo), |p, x| if x.0 > p.0 { x } else { p })
}

/// `lower.x` for axis 0 of a rig whose first AMB is `lower`.
pub fn axis_name(rig: &Rig, axis: usize) -> String {
    let b = rig.bearings.get(axis / 2).map_or("?", |b| b.name.as_str());
    format!("{b}.{}", if axis % 2 == 0 { "x" } else { "y" })
}

/// Parses `lower.x,upper.y` (or `all`) into axis indices.
pub fn parse_axes(rig: &Rig, text: &str) -> Result<Vec<usize>> {
    let n = 2 * rig.bearings.len();
    if text == "all" {
        return Ok((0..n).collect());
    }
    text.split(',')
        .map(|name| {
            (0..n)
                .find(|&a| axis_name(rig, a) == name.trim())
                .ok_or_else(|| {
                    Error::Usage(format!(
                        "--axes: no axis `{name}` (the rig has {})",
                        (0..n)
                            .map(|a| axis_name(rig, a))
                            .collect::<Vec<_>>()
                            .join(", ")
                    ))
                })
        })
        .collect()
}

/// The default peak excitation of `rig`: [`DEFAULT_AMPLITUDE_FRACTION`] × C_min, m.
pub fn default_amplitude_m(rig: &Rig) -> Result<f64> {
    let c = min_clearance_m(rig)?.ok_or_else(|| {
        Error::Usage("the rig has no [[touchdown]] bearings: no clearance to judge by".into())
    })?;
    Ok(DEFAULT_AMPLITUDE_FRACTION * c)
}

impl Plan {
    /// Refuses counts and times outside what a measurement can use, naming the flag.
    pub fn check(&self) -> Result<()> {
        if !(1..=100).contains(&self.periods)
            || self.settle_periods > 100
            || !(2..=1000).contains(&self.lines)
        {
            return Err(Error::Usage(
                "--periods 1…100, --settle-periods 0…100, --lines 2…1000".into(),
            ));
        }
        if !(self.settle_s.is_finite() && (0.0..=600.0).contains(&self.settle_s)) {
            return Err(Error::Usage(format!(
                "--settle-s {}: not in 0 … 600 s",
                self.settle_s
            )));
        }
        Ok(())
    }
}

/// Runs the measurement: the emulator levitated at standstill, the excitation scheduled axis
/// after axis, the controller on `plan.iface` (for `loopback`: the built-in controller, the
/// simulated peer, on a thread of this process).
pub fn measure(rig: &Rig, plan: &Plan) -> Result<Measurement> {
    plan.check()?;
    let rate = rig.loop_rate_hz;
    let (lo, hi) = plan.band_hz;
    if !(lo > 0.0 && hi > lo && hi < 0.5 * rate) {
        return Err(Error::Usage(format!(
            "--band {lo}-{hi}: needs 0 < low < high < the Nyquist frequency {} Hz",
            0.5 * rate
        )));
    }
    let clearance_m = min_clearance_m(rig)?.ok_or_else(|| {
        Error::Usage("the rig has no [[touchdown]] bearings: no clearance to judge by".into())
    })?;
    if !(plan.amplitude_m > 0.0 && plan.amplitude_m < zones::VIBRATION_AB * clearance_m) {
        return Err(Error::Usage(format!(
            "--amplitude {:.3e} m: must be positive and below 0.3·C_min = {:.3e} m",
            plan.amplitude_m,
            zones::VIBRATION_AB * clearance_m
        )));
    }
    let (design, settle_s) = plan_design(rig, plan)?;
    let steps = design.steps.len();
    let mut start = (plan.settle_s * rate).round() as u64;
    let mut segments: Vec<Segment> = Vec::with_capacity(plan.axes.len() * steps);
    for &a in &plan.axes {
        let sensor = rig
            .sensors
            .iter()
            .position(|s| s.bearing == a / 2)
            .unwrap_or(0);
        for s in 0..steps {
            let len = design.step_len(s);
            segments.push(Segment {
                reading: 2 * sensor + a % 2,
                start_step: start,
                len,
                table: s,
            });
            start += len as u64;
        }
    }
    let tables = design.steps.iter().map(|s| s.table_m.clone()).collect();
    let injection = Injection::new(tables, segments)
        .ok_or_else(|| Error::Usage("no axis to measure".into()))?;
    tracing::info!(
        "{}: {} lines over {:.2}–{:.1} Hz, {:.1} s per axis, {:.1} s in all (loop time)",
        plan.kind.name(),
        design.lines(),
        design.frequencies_hz().first().copied().unwrap_or(0.0),
        design.frequencies_hz().last().copied().unwrap_or(0.0),
        design.duration_per_axis_s(),
        plan.settle_s + plan.axes.len() as f64 * design.duration_per_axis_s()
    );
    let scenario = Scenario::constant("commission", 0.0, injection.end_step() as f64 / rate);
    let mut cfg = LoopConfig::new(rate);
    cfg.steps = injection.end_step();
    cfg.telemetry_every = 1;
    if plan.lockstep {
        cfg.pacing = Pacing::LOCKSTEP;
    }
    let bus = Bus::named(&plan.iface);
    let mut session = Session::new(rig, &scenario, cfg, bus.clone());
    session.injection = Some(injection);
    session.panel = plan.panel.clone();
    if bus == Bus::Loopback {
        // The built-in controller answers at once: G_s of the controller's law and delay,
        // without the jitter of a thread's wake-up.
        session.controller = PeerConfig {
            compute_delay_ns: 0,
            jitter_ns: 0,
            lift_off: false,
            speed_profile: None,
            no_rearm: false,
            misbehave: Misbehaviour::default(),
        }
        .into();
    }
    let outcome = session.run()?;
    let summary = outcome.summary;
    if let Some(f) = &summary.fault {
        return Err(Error::Run(format!(
            "the measurement stopped on a plant fault: {f}"
        )));
    }
    if summary.watchdog_trips > 0 {
        return Err(Error::Run(format!(
            "the supervision tripped {} time(s) during the measurement (first at step {:?}): \
             G_s is not that of the levitating loop",
            summary.watchdog_trips, summary.watchdog_first_trip_step
        )));
    }
    let inj = outcome
        .injection
        .ok_or_else(|| Error::Run("the excitation was lost".into()))?;
    let built = ModalModel::build(&rig.rotor, rig.modes)?;
    let linear = match rig.controller {
        Some(_) => Some(analytic_model(rig, &built)?),
        None => None,
    };
    let axes = plan
        .axes
        .iter()
        .enumerate()
        .map(|(j, &a)| {
            let lines: Vec<Line> = (0..steps)
                .flat_map(|s| signal::estimate(&design, s, inj.sent_m(j * steps + s)))
                .collect();
            let checks = (0..steps)
                .map(|s| StepCheck {
                    frequency_hz: design.frequency_hz(s, design.steps[s].bins[0]),
                    peak_displacement_m: inj.segment_peak_plant_m(j * steps + s),
                    peak_control_a: inj.segment_peak_control_a(j * steps + s),
                })
                .collect();
            let model = linear.as_ref().map(|m| {
                lines
                    .iter()
                    .map(|l| m.sensitivity(l.frequency_hz)[a / 2])
                    .collect()
            });
            let model_peak = linear.as_ref().map(|m| fine_peak(m, a / 2, plan.band_hz));
            AxisResult {
                axis: a,
                name: axis_name(rig, a),
                lines,
                model,
                model_peak,
                checks,
            }
        })
        .collect();
    let bias_a = rig
        .plant_config()?
        .bearings
        .iter()
        .filter_map(|b| match b.kind {
            amb_core::plant::bearing::BearingKind::Amb(m) => Some(m.bias_current_a),
            amb_core::plant::bearing::BearingKind::Linear { .. } => None,
        })
        .fold(f64::INFINITY, f64::min);
    Ok(Measurement {
        rig: rig.name.clone(),
        plan: plan.clone(),
        design,
        line_settle_s: settle_s,
        axes,
        summary,
        peak_displacement_m: inj.peak_plant_m(),
        peak_control_a: inj.peak_control_a(),
        clearance_m,
        bias_a,
        model_notes: linear.map(|m| m.notes().to_vec()).unwrap_or_default(),
    })
}

/// Parses `LOW-HIGH`.
pub fn parse_band(text: &str) -> Result<(f64, f64)> {
    let bad = || {
        Error::Usage(format!(
            "--band {text}: expected LOW-HIGH in Hz, e.g. 1-2000"
        ))
    };
    let (lo, hi) = text.split_once('-').ok_or_else(bad)?;
    let lo: f64 = lo.trim().parse().map_err(|_| bad())?;
    let hi: f64 = hi.trim().parse().map_err(|_| bad())?;
    Ok((lo, hi))
}
