//! `amb-hil sweep`: many offline runs of one rig and scenario, the cartesian product of
//! `--set KEY=V1,V2,…` lists, on `--jobs` worker threads; `--shard K/N` runs one slice so a
//! cluster scheduler (Slurm arrays, Kubernetes indexed Jobs) can spread it over machines, and
//! `amb-hil sweep merge` joins the slices. Output: `sweep.csv` and `sweep.json` per folder.

use std::path::PathBuf;

use clap::{Args, Subcommand};

use amb_rig::{Error, Result};
use amb_studies::progress::Mode;
use amb_studies::sim::sweep::run::{read, write, Sweep};
use amb_studies::sim::sweep::{self};

/// Arguments of `amb-hil sweep`.
#[derive(Debug, Args)]
#[command(args_conflicts_with_subcommands = true, subcommand_negates_reqs = true)]
pub struct SweepArgs {
    /// `merge`: join shard outputs.
    #[command(subcommand)]
    pub command: Option<SweepCommand>,
    /// Rig file (TOML).
    #[arg(long, required = true)]
    pub rig: Option<PathBuf>,
    /// Scenario file (TOML).
    #[arg(long, required = true)]
    pub scenario: Option<PathBuf>,
    /// Swept rig value, `KEY=V1,V2,…` (repeatable; the first varies slowest). Strings need
    /// TOML quotes: `--set 'amplifier.type="ideal","relay"'`.
    #[arg(long = "set", value_name = "KEY=V1,V2,…")]
    pub set: Vec<String>,
    /// Worker threads (default: the machine's cores).
    #[arg(long)]
    pub jobs: Option<usize>,
    /// Run only the K-th of N slices: variants i with i mod N = K−1.
    #[arg(long, value_name = "K/N")]
    pub shard: Option<String>,
    /// Output folder (created).
    #[arg(long, required = true)]
    pub out: Option<PathBuf>,
}

/// Subcommands of `amb-hil sweep`.
#[derive(Debug, Subcommand)]
pub enum SweepCommand {
    /// Join the outputs of the shards of one sweep (checks: same sweep, no duplicate or
    /// missing variant).
    Merge(MergeArgs),
}

/// Arguments of `amb-hil sweep merge`.
#[derive(Debug, Args)]
pub struct MergeArgs {
    /// Shard output folders (each with a `sweep.json`).
    #[arg(required = true)]
    pub dirs: Vec<PathBuf>,
    /// Output folder of the merged sweep.
    #[arg(long)]
    pub out: PathBuf,
}

/// Runs the command.
pub fn run(args: &SweepArgs) -> Result<()> {
    if let Some(SweepCommand::Merge(m)) = &args.command {
        let parts = m.dirs.iter().map(|d| read(d)).collect::<Result<Vec<_>>>()?;
        let merged = sweep::merge(&parts)?;
        write(&m.out, &merged)?;
        println!(
            "merged {} shard output(s): {} variants, wrote {}",
            parts.len(),
            merged.rows.len(),
            m.out.display()
        );
        return Ok(());
    }
    let missing = || Error::Usage("sweep: --rig, --scenario and --out are required".into());
    let swept = sweep::run::run(&Sweep {
        rig: args.rig.clone().ok_or_else(missing)?,
        scenario: args.scenario.clone().ok_or_else(missing)?,
        set: args.set.clone(),
        jobs: args.jobs,
        shard: args.shard.clone(),
        out: args.out.clone().ok_or_else(missing)?,
        progress: Mode::detect(super::quiet()),
    })?;
    if !super::quiet() {
        println!("{}", swept.line);
    }
    swept.result()
}
