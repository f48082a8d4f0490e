//! `amb-hil stability` (the closed-loop damped Campbell diagram of a rig, from
//! [`amb_studies::stability`]) and `amb-hil design` (the linear law's damping derived from a stated
//! damping-ratio target for the rigid-body modes, printed with the map it gives).

use std::path::PathBuf;

use clap::Args;

use amb_core::control::Law;
use amb_rig::config::range::flag;
use amb_rig::config::{load_rig, parse_sets};
use amb_rig::{Error, Result};
use amb_studies::stability::design::{design, TARGET_ZETA};
use amb_studies::stability::map::{format_map, plot_map, stability_map};
use amb_studies::stability::parse_speeds;
use amb_studies::stability::sensitivity_design::{
    bode_chart, design_for_sensitivity, format_design, TARGET_PEAK,
};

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

/// Runs `amb-hil stability`.
pub fn run(args: &StabilityArgs) -> Result<()> {
    let speeds = parse_speeds(&args.speeds)?;
    let sets = parse_sets(&args.set)?;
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
    /// What to design for: `rigid-damping` (the linear law's damping for
    /// --rigid-damping-ratio) or `sensitivity` (k, c and the velocity cutoff for the smallest
    /// ISO 14839-3 peak |G_s|, against --max-sensitivity).
    #[arg(long, default_value = "rigid-damping")]
    pub target: DesignTarget,
    /// Target peak |G_s| on every AMB axis (`--target sensitivity`; zone A is below 3).
    #[arg(long, default_value_t = 3.0)]
    pub max_sensitivity: f64,
    /// Band of the sensitivity, LOW-HIGH Hz (`--target sensitivity`; the commissioning's).
    #[arg(long, default_value = "1-2000")]
    pub band: String,
    /// Write the before/after Bode chart `design-bode.png/svg` into this folder
    /// (`--target sensitivity`).
    #[arg(long, value_name = "DIR")]
    pub plot: Option<PathBuf>,
}

/// What `amb-hil design` designs for.
#[derive(Debug, Clone, Copy, clap::ValueEnum)]
pub enum DesignTarget {
    /// A rigid-body damping ratio.
    RigidDamping,
    /// An ISO 14839-3 sensitivity peak.
    Sensitivity,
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
    if let DesignTarget::Sensitivity = args.target {
        flag("--max-sensitivity", args.max_sensitivity, TARGET_PEAK)?;
        let band = amb_studies::commission::parse_band(&args.band)?;
        let d = design_for_sensitivity(&rig, args.max_sensitivity, &speeds, band, 150)?;
        print!("{}", format_design(&d));
        let designed = d.rig_with(&rig);
        print!("{}", format_map(&stability_map(&designed, &speeds)?));
        if let Some(dir) = &args.plot {
            bode_chart(&rig, &designed, band)?.write(dir, "design-bode")?;
        }
        return Ok(());
    }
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
