//! `amb-hil bench`: prints the cost of one plant step of a rig and the inner-damping overhead
//! (on/off, measured in alternating blocks of one run). Figures, not a pass/fail test.
//! `--table` prints the plant-step rows of README's performance table instead (markdown).

use std::path::PathBuf;

use clap::Args;

use amb_rig::config::range::{flag, flag_int, ranges, Range};
use amb_rig::config::Rig;
use amb_rig::Result;
use amb_studies::bench::targets::{self, at_most};
use amb_studies::bench::{ratio, with_bounded_substeps, Timing};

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
    let (on, off) = amb_studies::bench::inner_damping_ratio(&rig, relay, blocks, steps)?;
    let period_us = 1e6 / rig.loop_rate_hz;
    println!(
        "rig {}: {}, {} Hz, {}, all forces, {} amplifier",
        rig.name,
        amb_studies::words::count(rig.modes as u64, "mode"),
        rig.loop_rate_hz,
        amb_studies::words::count(rig.substeps as u64, "substep"),
        if relay { "rig's" } else { "ideal" }
    );
    let line = |t: &Timing| match t.us() {
        Some(us) => format!(
            "{:8.0} ns/step ({:.2}% of the {period_us:.0} µs period)",
            us * 1e3,
            100.0 * us / period_us
        ),
        None => t.text(),
    };
    println!("  inner damping on : {}", line(&on));
    println!("  inner damping off: {}", line(&off));
    let r = ratio(&on, &off);
    println!(
        "  ratio on/off     : {} (target {})",
        r.map_or("none".into(), |r| format!("{r:.3}")),
        at_most(r, targets::INNER_DAMPING_RATIO, "")
    );
    if !(on.levitated && off.levitated) {
        println!("  (the bench's PD loop let the rotor touch down: the figures include contact)");
    }
    if on.failed_at_step.is_some() || off.failed_at_step.is_some() {
        println!("  (a plant diverged: its state went non-finite; see `--substeps`)");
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
        // At the fewest substeps from the rig's that keep this plant finite (a plant that
        // diverges has no step time; 50 modes need more than the RSM's 2).
        let max = 4 * rig.substeps;
        let r = match with_bounded_substeps(rig, modes, relay, blocks as u64 * steps, max)? {
            Some(r) => r,
            None => {
                println!(
                    "  {modes:2} modes: diverges with {} to {max} substeps",
                    rig.substeps
                );
                rig.clone()
            }
        };
        if r.substeps != rig.substeps {
            println!("  {modes:2} modes at {} substeps:", r.substeps);
        }
        let sweep = amb_studies::bench::kernels_sweep(&r, modes, relay, blocks, steps)?;
        let base = sweep.first().and_then(|s| s.1.us());
        for (k, t) in sweep {
            let figure = match (t.us(), base) {
                (Some(us), Some(base)) => {
                    format!("{:8.0} ns/step, {:.2}× baseline", us * 1e3, base / us)
                }
                _ => t.text(),
            };
            println!(
                "  {modes:2} modes, {:8} ({} lanes): {figure}{}",
                k.name(),
                k.lanes(),
                if t.levitated { "" } else { " (touched down)" }
            );
        }
    }
    Ok(())
}

/// The `--table` rows: one markdown row per figure (µs per step, median of the blocks) with
/// its target ([`amb_studies::bench::targets`]).
fn table(rig: &Rig, relay: bool, blocks: usize, steps: u64) -> Result<()> {
    let amp = if relay { "relay" } else { "ideal" };
    let fast = {
        let mut r = rig.with_loop_rate(10_000.0, "--table")?;
        r.substeps = 1;
        r
    };
    for (r, step_target) in [(rig, targets::RIG_STEP_US), (&fast, targets::FAST_STEP_US)] {
        let (on, off) = amb_studies::bench::inner_damping_ratio(r, relay, blocks, steps)?;
        let ratio = ratio(&on, &off);
        println!(
            "| `amb-hil bench`: plant step, {} ({} modes, {amp}, all forces, PD loop) at {} Hz, {} substep(s): inner damping on / off{} | {} / {}, ratio {} | step {}; ratio {} |",
            r.name,
            r.modes,
            r.loop_rate_hz,
            r.substeps,
            if on.levitated && off.levitated { "" } else { " (touched down)" },
            on.text(),
            off.text(),
            ratio.map_or("none".into(), |r| format!("{r:.3}")),
            at_most(on.us(), step_target, "µs"),
            at_most(ratio, targets::INNER_DAMPING_RATIO, ""),
        );
    }
    let sweep = amb_studies::bench::modes_sweep(rig, &TABLE_MODES, relay, blocks, steps)?;
    let counts: Vec<String> = sweep.iter().map(|(n, _)| n.to_string()).collect();
    let times: Vec<String> = sweep.iter().map(|(_, t)| t.text()).collect();
    println!(
        "| `amb-hil bench`: plant step vs modes, {amp}, {} Hz, {} substep(s), n = {}{} | {} | |",
        rig.loop_rate_hz,
        rig.substeps,
        counts.join(" / "),
        if sweep.iter().all(|s| s.1.levitated) {
            ""
        } else {
            " (some touched down)"
        },
        times.join(" / "),
    );
    // 50 modes at the fewest substeps that keep the plant finite through the blocks: the
    // step there, and per substep times the rig's substeps, the figure the target is on.
    let fifty = 50;
    let max = 4 * rig.substeps;
    match with_bounded_substeps(rig, fifty, relay, blocks as u64 * steps, max)? {
        Some(r) => {
            let s = r.substeps;
            let t = amb_studies::bench::modes_sweep(&r, &[fifty], relay, blocks, steps)?[0].1;
            let at_rig = t.us().map(|us| us * rig.substeps as f64 / s as f64);
            println!(
                "| `amb-hil bench`: plant step, {fifty} modes, {amp}, {} Hz, {s} substeps (the fewest from {} on that stay finite through the blocks){} | {}; per substep × {} = {} µs | {} |",
                rig.loop_rate_hz,
                rig.substeps,
                if t.levitated { "" } else { " (touched down)" },
                t.text(),
                rig.substeps,
                at_rig.map_or("none".into(), |us| format!("{us:.2}")),
                at_most(at_rig, targets::FIFTY_MODES_STEP_US, "µs"),
            );
        }
        None => println!(
            "| `amb-hil bench`: plant step, {fifty} modes, {amp}, {} Hz | diverged with {} to {max} substeps | {} |",
            rig.loop_rate_hz,
            rig.substeps,
            at_most(None, targets::FIFTY_MODES_STEP_US, "µs"),
        ),
    }
    Ok(())
}
