//! `amb-hil bench`: prints the cost of one plant step of a rig and the inner-damping overhead
//! (on/off, measured in alternating blocks of one run). Figures, not a pass/fail test.
//! `--table` prints the plant-step rows of README's performance table instead (markdown).

use std::path::PathBuf;

use clap::Args;

use crate::config::range::{flag, flag_int, ranges, Range};
use crate::config::Rig;
use crate::Result;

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
    /// AVX-512; bit-identical states) in alternating blocks, for the rig's mode count and 50.
    #[arg(long, conflicts_with = "table")]
    pub kernels: bool,
}

/// Mode counts of the `--table` sweep.
const TABLE_MODES: [usize; 4] = [5, 10, 20, 50];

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
    let mut rig = Rig::load(&args.rig)?;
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
    if args.table {
        return table(&rig, relay, blocks, steps);
    }
    if args.kernels {
        return kernels(&rig, relay, blocks, steps);
    }
    let (on, off, levitated) = crate::bench::inner_damping_ratio(&rig, relay, blocks, steps)?;
    let period_ns = 1e9 / rig.loop_rate_hz;
    println!(
        "rig {}: {} modes, {} Hz, {} substeps, all forces, {} amplifier",
        rig.name,
        rig.modes,
        rig.loop_rate_hz,
        rig.substeps,
        if relay { "rig's" } else { "ideal" }
    );
    println!(
        "  inner damping on : {on:8.0} ns/step ({:.2}% of the {:.0} µs period)",
        100.0 * on / period_ns,
        period_ns / 1e3
    );
    println!("  inner damping off: {off:8.0} ns/step");
    println!(
        "  ratio on/off     : {:.3} (target {})",
        on / off,
        crate::bench::targets::at_most(on / off, crate::bench::targets::INNER_DAMPING_RATIO)
    );
    if !levitated {
        println!("  (the bench's PD loop let the rotor touch down: the figures include contact)");
    }
    Ok(())
}

/// `--kernels`: ns per step on each instance, the rig's mode count and 50 modes.
fn kernels(rig: &Rig, relay: bool, blocks: usize, steps: u64) -> Result<()> {
    println!(
        "rig {}: {} Hz, {} substeps, all forces, {} amplifier; ns per step by kernel instance",
        rig.name,
        rig.loop_rate_hz,
        rig.substeps,
        if relay { "rig's" } else { "ideal" }
    );
    for modes in [rig.modes, 50] {
        let sweep = crate::bench::kernels_sweep(rig, modes, relay, blocks, steps)?;
        let base = sweep.first().map_or(f64::NAN, |s| s.1);
        for (k, ns, lev) in sweep {
            println!(
                "  {modes:2} modes, {:8} ({} lanes): {ns:8.0} ns/step, {:.2}× baseline{}",
                k.name(),
                k.lanes(),
                base / ns,
                if lev { "" } else { " (touched down)" }
            );
        }
    }
    Ok(())
}

/// The `--table` rows: one markdown row per figure (µs per step, median of the blocks) with
/// its target ([`crate::bench::targets`]).
fn table(rig: &Rig, relay: bool, blocks: usize, steps: u64) -> Result<()> {
    use crate::bench::targets::{self, at_most};
    let amp = if relay { "relay" } else { "ideal" };
    let us = |ns: f64| format!("{:.2}", ns / 1e3);
    let fast = {
        let mut r = rig.with_loop_rate(10_000.0, "--table")?;
        r.substeps = 1;
        r
    };
    for (r, step_target) in [(rig, targets::RIG_STEP_US), (&fast, targets::FAST_STEP_US)] {
        let (on, off, lev) = crate::bench::inner_damping_ratio(r, relay, blocks, steps)?;
        println!(
            "| `amb-hil bench`: plant step, {} ({} modes, {amp}, all forces, PD loop) at {} Hz, {} substep(s): inner damping on / off{} | {} / {} µs, ratio {:.3} | step {} µs; ratio {} |",
            r.name,
            r.modes,
            r.loop_rate_hz,
            r.substeps,
            if lev { "" } else { " (touched down)" },
            us(on),
            us(off),
            on / off,
            at_most(on / 1e3, step_target),
            at_most(on / off, targets::INNER_DAMPING_RATIO),
        );
    }
    let sweep = crate::bench::modes_sweep(rig, &TABLE_MODES, relay, blocks, steps)?;
    let counts: Vec<String> = sweep.iter().map(|(n, _, _)| n.to_string()).collect();
    let times: Vec<String> = sweep.iter().map(|(_, t, _)| us(*t)).collect();
    let fifty = sweep.iter().find(|s| s.0 == 50).map_or(f64::NAN, |s| s.1);
    println!(
        "| `amb-hil bench`: plant step vs modes, {amp}, {} Hz, {} substep(s), n = {}{} | {} µs | 50 modes {} µs |",
        rig.loop_rate_hz,
        rig.substeps,
        counts.join(" / "),
        if sweep.iter().all(|s| s.2) {
            ""
        } else {
            " (some touched down)"
        },
        times.join(" / "),
        at_most(fifty / 1e3, targets::FIFTY_MODES_STEP_US),
    );
    Ok(())
}
