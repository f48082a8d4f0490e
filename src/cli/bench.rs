//! `amb-hil bench`: prints the cost of one plant step of a rig and the inner-damping overhead
//! (on/off, measured in alternating blocks of one run). Figures, not a pass/fail test.
//! `--table` prints the plant-step rows of README's performance table instead (markdown).

use std::path::PathBuf;

use clap::Args;

use amb_rig::config::range::{flag, flag_int, ranges, Range};
use amb_rig::Result;

/// A count flag as `i64` for the range check (saturating: larger is out of range anyway).
fn count(n: impl TryInto<i64>) -> i64 {
    n.try_into().unwrap_or(i64::MAX)
}

/// Arguments of `amb-hil bench`.
#[derive(Debug, Args)]
pub struct BenchArgs {
    /// Rig file (TOML).
    #[arg(long, default_value = "hil/rsm.toml")]
    pub rig: PathBuf,
    /// Alternating blocks per variant.
    #[arg(long, default_value_t = 11)]
    pub blocks: usize,
    /// Steps per block.
    #[arg(long, default_value_t = 100_000)]
    pub steps: u64,
    /// Polling rate override, Hz (the rig's `[loop] rate_hz` otherwise).
    #[arg(long)]
    pub rate_hz: Option<f64>,
    /// Substeps override (the rig's `[loop] substeps` otherwise).
    #[arg(long)]
    pub substeps: Option<usize>,
    /// Mode count override (the rig's `[model] modes` otherwise).
    #[arg(long)]
    pub modes: Option<usize>,
    /// Ideal amplifiers instead of the rig's.
    #[arg(long)]
    pub ideal: bool,
    /// Print README's plant-step rows (markdown): the rig at its rate and at 10 kHz with one
    /// substep (inner damping on/off) and 5, 10, 20, 50 modes, each set in alternating blocks.
    #[arg(long)]
    pub table: bool,
    /// Time the step on every instance of the plant's kernels this CPU runs (baseline, AVX2,
    /// AVX-512; bit-identical states) in alternating blocks, for the rig's mode count and 50
    /// (each at the fewest substeps from the rig's that keep its plant finite).
    #[arg(long, conflicts_with = "table")]
    pub kernels: bool,
}

/// Runs the command.
pub fn run(args: &BenchArgs) -> Result<()> {
    let blocks = flag_int("--blocks", count(args.blocks), Range::new(1.0, 1000.0, ""))? as usize;
    let steps = flag_int("--steps", count(args.steps), Range::new(1.0, 1e8, ""))? as u64;
    let rate = args
        .rate_hz
        .map(|r| flag("--rate-hz", r, ranges::LOOP_RATE_HZ))
        .transpose()?;
    let substeps = args
        .substeps
        .map(|s| flag_int("--substeps", count(s), ranges::SUBSTEPS))
        .transpose()?;
    let modes = args
        .modes
        .map(|n| flag_int("--modes", count(n), ranges::MODES))
        .transpose()?;
    let mut rig = amb_rig::builtin::load_rig_or_builtin(&args.rig)?;
    if let Some(modes) = modes {
        rig.modes = modes as usize;
    }
    if let Some(rate) = rate {
        rig = rig.with_loop_rate(rate, "--rate-hz")?;
    }
    if let Some(substeps) = substeps {
        rig.substeps = substeps as usize;
    }
    let relay = !args.ideal;
    use amb_studies::bench::report;
    if args.table {
        return print(report::table(&rig, relay, blocks, steps)?);
    }
    if args.kernels {
        return print(report::kernels(&rig, relay, blocks, steps)?);
    }
    print(report::summary(&rig, relay, blocks, steps)?)
}

fn print(lines: Vec<String>) -> Result<()> {
    for line in lines {
        println!("{line}");
    }
    Ok(())
}
