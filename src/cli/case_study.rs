//! `amb-hil case-study`: section IV of the paper in one command
//! ([`amb_studies::case_study`]): the flags, then the study, then its lines.

use std::path::PathBuf;

use clap::Args;

use amb_rig::Result;
use amb_studies::case_study::{self, CaseStudy};
use amb_studies::progress::Mode;

/// Arguments of `amb-hil case-study`.
#[derive(Debug, Args)]
pub struct CaseStudyArgs {
    /// Rig file (TOML), normally `hil/rsm.toml`.
    #[arg(long)]
    pub rig: PathBuf,
    /// Output folder (created).
    #[arg(long)]
    pub out: PathBuf,
    /// Scale of the run-up duration (the ramp rate is 0.1/F Hz/s, so it still ends at
    /// 25 Hz); below 1 for quick looks, 1 for the paper's 250 s.
    #[arg(long, default_value_t = 1.0)]
    pub duration_scale: f64,
    /// Extra rig override for every run, e.g. `--set loop.rate_hz=10000` (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// Sensor whose displacement the figures show.
    #[arg(long, default_value = "upper")]
    pub sensor: String,
}

/// Runs the command.
pub fn run(args: &CaseStudyArgs) -> Result<()> {
    let outcome = case_study::run(&CaseStudy {
        rig: args.rig.clone(),
        out: args.out.clone(),
        duration_scale: args.duration_scale,
        set: args.set.clone(),
        sensor: args.sensor.clone(),
        progress: Mode::detect(super::quiet()),
    })?;
    super::print_stdout(&outcome.lines.join("\n"));
    outcome.result()
}
