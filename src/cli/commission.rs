//! `amb-hil commission`: the commissioning measurements against the controller under test
//! (`amb_studies::commission`: sensitivity, lift-off, land, drop), judged for CI by
//! `commission::verdict` (`--target`, `--expect`, `--junit`).

use std::path::PathBuf;

use clap::{Args, Subcommand};

use amb_rig::config::load_rig;
use amb_rig::Result;
use amb_studies::commission::drop::{BearingKill, DropPlan};
use amb_studies::commission::signal::ExcitationKind;
use amb_studies::commission::transient::{self, Manoeuvre, TransientPlan};
use amb_studies::commission::verdict::{self, Judge};
use amb_studies::commission::{self, Plan};

/// `amb-hil commission …`.
#[derive(Debug, Args)]
pub struct CommissionArgs {
    /// What to measure.
    #[command(subcommand)]
    pub what: What,
}

/// The measurements.
#[derive(Debug, Subcommand)]
pub enum What {
    /// Sensitivity function G_s per axis (ISO 14839-3), with Bode plots, coherence, CSV and
    /// report.md.
    Sensitivity(SensitivityArgs),
    /// Lift-off from rest on the touchdown bearings: peak displacement per sensor (ISO
    /// 14839-2 zone), settling time, contacts; report.md, lift-off.json, telemetry.csv.
    LiftOff(TransientArgs),
    /// Landing from centred levitation: peak displacement per sensor, settling time,
    /// contacts; report.md, land.json, telemetry.csv.
    Land(TransientArgs),
    /// Drop onto the touchdown bearings at speed: every bearing killed by the fault layer
    /// and the drive tripped; contact forces, whirl direction, energy, time to stop;
    /// report.md, drop.json, drop.csv, pictures, telemetry.csv.
    Drop(DropArgs),
}

/// How a measurement is judged for CI, and watched (every subcommand).
#[derive(Debug, Args)]
pub struct JudgeArgs {
    /// Expectations: a TOML file of `[[expect]]` tables, checked after the measurement (a
    /// failed one is exit 1; the README's "Testing your controller in CI" lists the kinds).
    #[arg(long, value_name = "FILE")]
    pub expect: Option<PathBuf>,
    /// Write a JUnit XML report: one suite, a case for the measurement, one per verdict and
    /// expectation.
    #[arg(long, value_name = "FILE")]
    pub junit: Option<PathBuf>,
    /// The live panel while it measures.
    #[command(flatten)]
    pub http: super::HttpArgs,
}

impl JudgeArgs {
    fn judge<'a>(&'a self, rig_file: &'a std::path::Path) -> Judge<'a> {
        Judge {
            rig_file,
            expect: self.expect.as_deref(),
            junit: self.junit.as_deref(),
        }
    }
}

/// `amb-hil commission drop`.
#[derive(Debug, Args)]
pub struct DropArgs {
    /// Rig file.
    #[arg(long)]
    pub rig: PathBuf,
    /// CAN interface of the controller under test (`loopback`: the built-in controller in
    /// this process; on a bus, the controller levitates the rotor and commands the speed —
    /// e.g. `amb-hil controller --speed-profile FILE` with `[speed] start_hz` = --speed-hz).
    #[arg(long)]
    pub iface: String,
    /// Virtual time: step when the controller has answered (exact, repeatable).
    #[arg(long)]
    pub lockstep: bool,
    /// Speed at the drop, Hz (the rotor starts levitated at it).
    #[arg(long)]
    pub speed_hz: f64,
    /// Levitated time at speed before the drop, s.
    #[arg(long, default_value_t = 0.5)]
    pub drop_at_s: f64,
    /// How the bearings are killed: `amplifier.dead` (every axis; the currents freewheel to
    /// zero) or `coil.open` (every coil; zero at once).
    #[arg(long, default_value = "amplifier.dead")]
    pub fault: String,
    /// Run length after the drop, s.
    #[arg(long, default_value_t = 2.0)]
    pub duration_s: f64,
    /// Override a rig value, e.g. `--set 'amplifier={ type = "ideal" }'` (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// Output directory.
    #[arg(long)]
    pub out: PathBuf,
    #[command(flatten)]
    pub judge: JudgeArgs,
}

/// `amb-hil commission lift-off|land`.
#[derive(Debug, Args)]
pub struct TransientArgs {
    /// Rig file.
    #[arg(long)]
    pub rig: PathBuf,
    /// CAN interface of the controller under test (`loopback`: the built-in controller in
    /// this process; on a bus, the controller lifts off or lands by itself — e.g.
    /// `amb-hil controller --lift-off` or `--land-at-s S`).
    #[arg(long)]
    pub iface: String,
    /// Virtual time: step when the controller has answered (exact, repeatable).
    #[arg(long)]
    pub lockstep: bool,
    /// `land`: levitated time before the controller lands, s (the start of the manoeuvre;
    /// give the controller under test the same time).
    #[arg(long, default_value_t = 0.5)]
    pub land_at_s: f64,
    /// Run length after the start of the manoeuvre, s (default: the rig's bias ramp, plus
    /// the 1 s longest bias hold of a landing, plus 1 s).
    #[arg(long)]
    pub duration_s: Option<f64>,
    /// Override a rig value, e.g. `--set 'amplifier={ type = "ideal" }'` (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// Output directory.
    #[arg(long)]
    pub out: PathBuf,
    #[command(flatten)]
    pub judge: JudgeArgs,
}

/// `amb-hil commission sensitivity`.
#[derive(Debug, Args)]
pub struct SensitivityArgs {
    /// Rig file.
    #[arg(long)]
    pub rig: PathBuf,
    /// CAN interface of the controller under test (`loopback`: the built-in controller in
    /// this process).
    #[arg(long)]
    pub iface: String,
    /// Virtual time: step when the controller has answered (exact, repeatable).
    #[arg(long)]
    pub lockstep: bool,
    /// Axes, e.g. `lower.x,upper.y`, or `all`.
    #[arg(long, default_value = "all")]
    pub axes: String,
    /// Band `LOW-HIGH`, Hz.
    #[arg(long, default_value = "1-2000")]
    pub band: String,
    /// Excitation signal: multisine, chirp or sine-sweep.
    #[arg(long, default_value = "multisine")]
    pub excitation: ExcitationKind,
    /// Peak excitation, m (default 0.05 × the smallest touchdown clearance).
    #[arg(long)]
    pub amplitude: Option<f64>,
    /// Lines over the band (about; log-spaced — on the period's frequency grid for a
    /// multisine or chirp, each fitted into whole periods of its block for a sine-sweep).
    /// Default 60, for `sine-sweep` 30 (each frequency has its own settling: on the RSM rig
    /// the stepped sine takes 52 s of loop time per axis over 1–2000 Hz; the log says how
    /// long before it starts, the report states it).
    #[arg(long)]
    pub lines: Option<usize>,
    /// Periods (sine-sweep: blocks of whole periods) averaged per axis and frequency.
    #[arg(long, default_value_t = 4)]
    pub periods: usize,
    /// Periods skipped per axis for the transient (sine-sweep: the least periods skipped per
    /// frequency, beside the settling time of the rule in the report).
    #[arg(long, default_value_t = 2)]
    pub settle_periods: usize,
    /// Levitated time before the first axis, s.
    #[arg(long, default_value_t = 0.5)]
    pub settle_s: f64,
    /// Override a rig value, e.g. `--set 'amplifier={ type = "ideal" }'` (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// Design target: the worst ISO 14839-3 zone accepted on any axis, A, B, C or D (an axis
    /// beyond it fails the command, exit 1, and its JUnit case; without it the report states
    /// the zones and judges nothing).
    #[arg(long)]
    pub target: Option<amb_rig::zones::Zone>,
    /// Output directory.
    #[arg(long)]
    pub out: PathBuf,
    #[command(flatten)]
    pub judge: JudgeArgs,
}

/// Runs `amb-hil commission …`.
pub fn run(args: &CommissionArgs) -> Result<()> {
    match &args.what {
        What::Sensitivity(a) => sensitivity(a),
        What::LiftOff(a) => transient(a, Manoeuvre::LiftOff),
        What::Land(a) => transient(a, Manoeuvre::Land),
        What::Drop(a) => drop_at_speed(a),
    }
}

fn drop_at_speed(a: &DropArgs) -> Result<()> {
    let rig = load_rig(&a.rig, &amb_rig::config::parse_sets(&a.set)?)?;
    let plan = DropPlan {
        iface: a.iface.clone(),
        lockstep: a.lockstep,
        speed_hz: a.speed_hz,
        drop_at_s: a.drop_at_s,
        fault: BearingKill::parse(&a.fault)?,
        duration_s: a.duration_s,
        panel: a.judge.http.setup(false)?,
    };
    verdict::drop_at_speed(&rig, &plan, &a.out, &a.judge.judge(&a.rig))
}

fn transient(a: &TransientArgs, manoeuvre: Manoeuvre) -> Result<()> {
    let rig = load_rig(&a.rig, &amb_rig::config::parse_sets(&a.set)?)?;
    let plan = TransientPlan {
        iface: a.iface.clone(),
        lockstep: a.lockstep,
        manoeuvre,
        land_at_s: a.land_at_s,
        duration_s: a
            .duration_s
            .unwrap_or_else(|| transient::default_duration_s(&rig, manoeuvre)),
        panel: a.judge.http.setup(false)?,
    };
    verdict::manoeuvre(&rig, &plan, &a.out, &a.judge.judge(&a.rig))
}

fn sensitivity(a: &SensitivityArgs) -> Result<()> {
    let rig = load_rig(&a.rig, &amb_rig::config::parse_sets(&a.set)?)?;
    let plan = Plan {
        iface: a.iface.clone(),
        lockstep: a.lockstep,
        axes: commission::parse_axes(&rig, &a.axes)?,
        band_hz: commission::parse_band(&a.band)?,
        kind: a.excitation,
        amplitude_m: match a.amplitude {
            Some(m) => m,
            None => commission::default_amplitude_m(&rig)?,
        },
        lines: a.lines.unwrap_or(a.excitation.default_lines()),
        settle_periods: a.settle_periods,
        periods: a.periods,
        settle_s: a.settle_s,
        target: a.target,
        panel: a.judge.http.setup(false)?,
    };
    verdict::sensitivity(&rig, &plan, &a.out, &a.judge.judge(&a.rig))
}
