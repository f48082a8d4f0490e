//! `amb-hil stability` (the closed-loop damped Campbell diagram of a rig, from
//! [`crate::stability`]) and `amb-hil design` (the linear law's damping derived from a stated
//! damping-ratio target for the rigid-body modes, printed with the map it gives).

use std::fmt::Write as _;
use std::path::PathBuf;

use clap::Args;
use serde::Serialize;

use crate::config::range::{flag, Range};
use crate::config::{load_rig, Rig};
use crate::control::{ControllerConfig, Law};
use crate::plot::{LineChart, Series, PALETTE};
use crate::rotor::{ModalModel, ModeKind};
use crate::stability::{crossings, parse_speeds, Crossing, LoopModel, SpeedPoint, Whirl};
use crate::{Error, Result};

/// Arguments of `amb-hil stability`.
#[derive(Debug, Args)]
pub struct StabilityArgs {
    /// Rig file (TOML).
    #[arg(long)]
    pub rig: PathBuf,
    /// Spin speeds FROM:TO:STEP, Hz.
    #[arg(long, default_value = "0:30:0.5")]
    pub speeds: String,
    /// Print one JSON object on stdout instead of the table.
    #[arg(long)]
    pub json: bool,
    /// Write the frequency and log-decrement charts (PNG and SVG) into this folder.
    #[arg(long, value_name = "DIR")]
    pub plot: Option<PathBuf>,
    /// Rig override, e.g. `--set controller.linear.damping=5000` (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
}

/// The map of a rig with its description, as `--json` prints it.
#[derive(Debug, Serialize)]
pub struct StabilityMap {
    /// Rig name.
    pub rig: String,
    /// Modal-basis frequencies on the assigned stiffness, Hz, and kinds.
    pub basis: Vec<(f64, ModeKind)>,
    /// "sampled at … Hz, … samples of delay" or "continuous".
    pub model: String,
    /// The amplifier as the map models it.
    pub amplifier: String,
    /// Eigenvalues per speed.
    pub points: Vec<SpeedPoint>,
    /// Zero-damping crossings.
    pub crossings: Vec<Crossing>,
}

/// Builds the map of `rig` over `speeds_hz`.
pub fn stability_map(rig: &Rig, speeds_hz: &[f64]) -> Result<StabilityMap> {
    let model = ModalModel::build(&rig.rotor, rig.modes)?;
    let lm = LoopModel::new(rig, &model, None)?;
    let points = lm.map(speeds_hz);
    let crossings = crossings(&points);
    Ok(StabilityMap {
        rig: rig.name.clone(),
        basis: (0..model.modes())
            .map(|k| (model.frequency_hz(k), model.kind(k)))
            .collect(),
        model: describe_model(rig, &lm),
        amplifier: lm.amplifier_note.clone(),
        points,
        crossings,
    })
}

fn describe_model(rig: &Rig, lm: &LoopModel) -> String {
    if lm.is_sampled() {
        format!(
            "discrete time at the polling rate {} Hz (zero-order hold, exact), {} sample(s) of \
             delay from reading to held current",
            rig.loop_rate_hz,
            lm.delay_samples()
        )
    } else {
        "continuous time (no AMB: linear bearings only)".into()
    }
}

fn whirl_name(w: Whirl) -> &'static str {
    match w {
        Whirl::Forward => "fwd",
        Whirl::Backward => "bwd",
    }
}

/// The map as text.
pub fn format_map(map: &StabilityMap) -> String {
    let mut w = String::new();
    let _ = writeln!(w, "rig {}: {}", map.rig, map.model);
    let _ = writeln!(w, "amplifier: {}", map.amplifier);
    let basis: Vec<String> = map
        .basis
        .iter()
        .enumerate()
        .map(|(k, (f, kind))| format!("{} {:.2} Hz {:?}", k + 1, f, kind))
        .collect();
    let _ = writeln!(w, "basis: {}", basis.join(", "));
    let _ = writeln!(
        w,
        "per speed and mode: forward | backward whirl — frequency, damping ratio ζ, log decrement Λ"
    );
    for p in &map.points {
        let _ = writeln!(w, "{:7.2} Hz", p.speed_hz);
        let modes = map.basis.len();
        for k in 0..modes {
            let cell = |whirl| {
                p.modes
                    .iter()
                    .find(|m| m.mode == k && m.whirl == whirl)
                    .map_or("            –            ".to_string(), |m| {
                        format!(
                            "{:8.3} Hz ζ {:+.4} Λ {:+.4}",
                            m.frequency_hz, m.damping_ratio, m.log_decrement
                        )
                    })
            };
            let _ = writeln!(
                w,
                "   mode {}  {} | {}",
                k + 1,
                cell(Whirl::Forward),
                cell(Whirl::Backward)
            );
        }
        for (re, f) in &p.other_unstable {
            let _ = writeln!(
                w,
                "   UNSTABLE eigenvalue of no rotor mode: Re s = {re:+.3}/s at {f:+.2} Hz"
            );
        }
    }
    if map.crossings.is_empty() {
        let _ = writeln!(w, "no mode crosses zero damping in this speed range");
    }
    for c in &map.crossings {
        let _ = writeln!(
            w,
            "zero damping: mode {} {} at {:.2} Hz ({})",
            c.mode + 1,
            whirl_name(c.whirl),
            c.speed_hz,
            if c.destabilizes {
                "becomes unstable"
            } else {
                "becomes stable"
            }
        );
    }
    w
}

/// Writes `stability_frequency` and `stability_log_decrement` charts into `dir`.
pub fn plot_map(map: &StabilityMap, dir: &std::path::Path) -> Result<()> {
    std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
    let curves = |value: &dyn Fn(&crate::stability::ModeEigen) -> f64| -> Vec<Series> {
        let mut out = Vec::new();
        for (k, &color) in PALETTE.iter().enumerate().take(map.basis.len()) {
            for whirl in [Whirl::Forward, Whirl::Backward] {
                let points: Vec<(f64, f64)> = map
                    .points
                    .iter()
                    .filter_map(|p| {
                        p.modes
                            .iter()
                            .find(|m| m.mode == k && m.whirl == whirl)
                            .map(|m| (p.speed_hz, value(m)))
                    })
                    .filter(|p| p.1.is_finite())
                    .collect();
                out.push(Series {
                    name: format!("mode {} {}", k + 1, whirl_name(whirl)),
                    points,
                    color,
                    markers: whirl == Whirl::Backward,
                });
            }
        }
        out
    };
    LineChart {
        title: format!(
            "{}: closed-loop whirl frequencies (damped Campbell)",
            map.rig
        ),
        x_label: "spin speed [Hz]".into(),
        y_label: "whirl frequency [Hz]".into(),
        series: curves(&|m| m.frequency_hz),
    }
    .write(dir, "stability_frequency")?;
    LineChart {
        title: format!("{}: log decrement of every mode (< 0: unstable)", map.rig),
        x_label: "spin speed [Hz]".into(),
        y_label: "log decrement Λ".into(),
        series: curves(&|m| m.log_decrement.clamp(-2.0, 5.0)),
    }
    .write(dir, "stability_log_decrement")?;
    Ok(())
}

/// Runs `amb-hil stability`.
pub fn run(args: &StabilityArgs) -> Result<()> {
    let speeds = parse_speeds(&args.speeds)?;
    let sets = crate::cli::simulate::parse_sets(&args.set)?;
    let rig = load_rig(&args.rig, &sets)?;
    let map = stability_map(&rig, &speeds)?;
    if args.json {
        let text =
            serde_json::to_string_pretty(&map).map_err(|e| Error::Run(format!("JSON: {e}")))?;
        println!("{text}");
    } else {
        print!("{}", format_map(&map));
    }
    if let Some(dir) = &args.plot {
        plot_map(&map, dir)?;
    }
    Ok(())
}

/// Arguments of `amb-hil design`.
#[derive(Debug, Args)]
pub struct DesignArgs {
    /// Rig file (TOML) with a `[controller]` of the linear law.
    #[arg(long)]
    pub rig: PathBuf,
    /// Target: the least damping ratio of the rigid-body modes (forward and backward, over
    /// the speeds), ζ. 0.2 is the amplification factor 1/(2ζ) = 2.5 of API 684, below which a
    /// resonance needs no separation margin.
    #[arg(long, default_value_t = 0.2)]
    pub rigid_damping_ratio: f64,
    /// Speeds over which the target must hold, FROM:TO:STEP Hz (the case study's run-up).
    #[arg(long, default_value = "0:25:1")]
    pub speeds: String,
}

/// Range of `--rigid-damping-ratio`.
pub const TARGET_ZETA: Range = Range::new(0.01, 0.9, "");

/// Result of a design: the damping and what it gives.
#[derive(Debug, Clone)]
pub struct Design {
    /// The linear law's damping c, N·s/m.
    pub damping_n_s_per_m: f64,
    /// The least rigid-body damping ratio at that c over the speeds.
    pub rigid_min_zeta: f64,
    /// The least damping ratio of every mode at that c.
    pub min_zeta: f64,
    /// The scan: (c, least rigid-body ζ, least ζ of all modes).
    pub scan: Vec<(f64, f64, f64)>,
}

/// Least damping ratio over `points` of the modes where `pick(mode)` holds.
fn least_zeta(points: &[SpeedPoint], pick: &dyn Fn(usize) -> bool) -> f64 {
    points
        .iter()
        .flat_map(|p| p.modes.iter())
        .filter(|m| pick(m.mode))
        .map(|m| m.damping_ratio)
        .fold(f64::INFINITY, f64::min)
}

/// The smallest damping c of the linear law (k left as the rig has it) for which every
/// rigid-body mode has ζ ≥ `target` at every speed of `speeds_hz`: a logarithmic scan of c
/// over 200 … 2·10⁵ N·s/m, then bisection to 0.1 % between the last c below the target and
/// the first above it. The smallest such c, because more damping raises the gain at high
/// frequency (noise, and the phase-lagged flexural modes).
pub fn design(rig: &Rig, target: f64, speeds_hz: &[f64]) -> Result<Design> {
    let model = ModalModel::build(&rig.rotor, rig.modes)?;
    let base = rig
        .controller
        .clone()
        .ok_or_else(|| Error::Check("the rig has no [controller] section".into()))?;
    let Law::Linear {
        stiffness_n_per_m,
        integral_n_per_m_s,
        ..
    } = base.law
    else {
        return Err(Error::Check(
            "design derives the linear law's damping; the rig's law is pid".into(),
        ));
    };
    let rigid = |k: usize| model.kind(k) == ModeKind::RigidBody;
    let eval = |c: f64| -> Result<(f64, f64)> {
        let cfg = ControllerConfig {
            law: Law::Linear {
                stiffness_n_per_m,
                damping_n_s_per_m: c,
                integral_n_per_m_s,
            },
            ..base.clone()
        };
        let lm = LoopModel::new(rig, &model, Some(&cfg))?;
        let pts = lm.map(speeds_hz);
        Ok((least_zeta(&pts, &rigid), least_zeta(&pts, &|_| true)))
    };
    let mut scan = Vec::new();
    let mut bracket = None;
    let mut prev: Option<f64> = None;
    for i in 0..=30 {
        let c = 200.0 * 1000f64.powf(i as f64 / 30.0);
        let (zr, za) = eval(c)?;
        scan.push((c, zr, za));
        if zr >= target {
            bracket = Some((prev.unwrap_or(c), c));
            break;
        }
        prev = Some(c);
    }
    let Some((mut lo, mut hi)) = bracket else {
        let best = scan.iter().map(|s| s.1).fold(f64::NEG_INFINITY, f64::max);
        return Err(Error::Check(format!(
            "no damping in 200 … 2e5 N·s/m gives the rigid-body modes ζ ≥ {target} (best {best:.3})"
        )));
    };
    while hi - lo > 1e-3 * hi {
        let mid = 0.5 * (lo + hi);
        if eval(mid)?.0 >= target {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    let (zr, za) = eval(hi)?;
    Ok(Design {
        damping_n_s_per_m: hi,
        rigid_min_zeta: zr,
        min_zeta: za,
        scan,
    })
}

/// Runs `amb-hil design`.
pub fn run_design(args: &DesignArgs) -> Result<()> {
    flag(
        "--rigid-damping-ratio",
        args.rigid_damping_ratio,
        TARGET_ZETA,
    )?;
    let speeds = parse_speeds(&args.speeds)?;
    let rig = load_rig(&args.rig, &[])?;
    let d = design(&rig, args.rigid_damping_ratio, &speeds)?;
    println!(
        "design of the linear law for rig {}: target ζ ≥ {} for every rigid-body mode, \
         forward and backward, at {} … {} Hz",
        rig.name,
        args.rigid_damping_ratio,
        speeds.first().copied().unwrap_or(0.0),
        speeds.last().copied().unwrap_or(0.0)
    );
    println!("stiffness k: as the rig has it (default: each bearing's assigned stiffness)");
    println!("scan of c [N·s/m]: least rigid-body ζ, least ζ of all modes");
    for (c, zr, za) in &d.scan {
        println!("  {c:10.1}  {zr:+.4}  {za:+.4}");
    }
    println!(
        "result: damping = {:.0} N·s/m (least rigid-body ζ {:.4}; least ζ of all modes {:.4})",
        d.damping_n_s_per_m, d.rigid_min_zeta, d.min_zeta
    );
    println!("[controller.linear]\ndamping = {:.0}", d.damping_n_s_per_m);
    let mut designed = rig.clone();
    if let Some(c) = designed.controller.as_mut() {
        if let Law::Linear {
            damping_n_s_per_m, ..
        } = &mut c.law
        {
            *damping_n_s_per_m = d.damping_n_s_per_m.round();
        }
    }
    let map = stability_map(&designed, &speeds)?;
    print!("{}", format_map(&map));
    Ok(())
}
