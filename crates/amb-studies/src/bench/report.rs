//! The lines `amb-hil bench` prints: the inner-damping on/off figures of a rig (the default),
//! the step per kernel instance (`--kernels`) and README's plant-step rows (`--table`, the
//! same measurements as markdown). Every ratio is the median of the blocks' ratios, with the
//! smallest and largest beside it.

use super::targets::{self, at_most};
use super::{inner_damping_ratio, kernels_sweep, modes_sweep, with_bounded_substeps, Timing};
use crate::Result;
use amb_rig::config::Rig;

/// Mode counts of the `--table` sweep.
pub const TABLE_MODES: [usize; 4] = [5, 10, 20, 50];

/// The default: the rig's step with inner damping on and off and their ratio.
pub fn summary(rig: &Rig, relay: bool, blocks: usize, steps: u64) -> Result<Vec<String>> {
    let p = inner_damping_ratio(rig, relay, blocks, steps)?;
    let (on, off) = (p.on, p.off);
    let mut out = Vec::new();
    let period_us = 1e6 / rig.loop_rate_hz;
    out.push(format!(
        "rig {}: {}, {} Hz, {}, all forces, {} amplifier",
        rig.name,
        crate::words::count(rig.modes as u64, "mode"),
        rig.loop_rate_hz,
        crate::words::count(rig.substeps as u64, "substep"),
        if relay { "rig's" } else { "ideal" }
    ));
    let line = |t: &Timing| match t.us() {
        Some(us) => format!(
            "{:8.0} ns/step ({:.2}% of the {period_us:.0} µs period)",
            us * 1e3,
            100.0 * us / period_us
        ),
        None => t.text(),
    };
    out.push(format!("  inner damping on : {}", line(&on)));
    out.push(format!("  inner damping off: {}", line(&off)));
    out.push(format!(
        "  ratio on/off     : {}, the median of the blocks' ratios (target {})",
        p.ratio_text(),
        at_most(p.ratio(), targets::INNER_DAMPING_RATIO, "")
    ));
    if !(on.levitated && off.levitated) {
        out.push(
            "  (the bench's PD loop let the rotor touch down: the figures include contact)"
                .to_string(),
        );
    }
    if on.failed_at_step.is_some() || off.failed_at_step.is_some() {
        out.push("  (a plant diverged: its state went non-finite; see `--substeps`)".to_string());
    }
    Ok(out)
}

/// `--kernels`: ns per step on each instance, the rig's mode count and 50 modes.
pub fn kernels(rig: &Rig, relay: bool, blocks: usize, steps: u64) -> Result<Vec<String>> {
    let mut out = Vec::new();
    out.push(format!(
        "rig {}: {} Hz, {} substeps, all forces, {} amplifier; ns per step by kernel instance",
        rig.name,
        rig.loop_rate_hz,
        rig.substeps,
        if relay { "rig's" } else { "ideal" }
    ));
    for modes in [rig.modes, 50] {
        // At the fewest substeps from the rig's that keep this plant finite (a plant that
        // diverges has no step time; 50 modes need more than the RSM's 2).
        let max = 4 * rig.substeps;
        let r = match with_bounded_substeps(rig, modes, relay, blocks as u64 * steps, max)? {
            Some(r) => r,
            None => {
                out.push(format!(
                    "  {modes:2} modes: diverges with {} to {max} substeps",
                    rig.substeps
                ));
                rig.clone()
            }
        };
        if r.substeps != rig.substeps {
            out.push(format!("  {modes:2} modes at {} substeps:", r.substeps));
        }
        let sweep = kernels_sweep(&r, modes, relay, blocks, steps)?;
        let base = sweep.first().and_then(|s| s.1.us());
        for (k, t) in sweep {
            let figure = match (t.us(), base) {
                (Some(us), Some(base)) => {
                    format!("{:8.0} ns/step, {:.2}× baseline", us * 1e3, base / us)
                }
                _ => t.text(),
            };
            out.push(format!(
                "  {modes:2} modes, {:8} ({} lanes): {figure}{}",
                k.name(),
                k.lanes(),
                if t.levitated { "" } else { " (touched down)" }
            ));
        }
    }
    Ok(out)
}

/// The `--table` rows: one markdown row per figure (µs per step, median of the blocks) with
/// its target ([`amb_studies::bench::targets`]).
pub fn table(rig: &Rig, relay: bool, blocks: usize, steps: u64) -> Result<Vec<String>> {
    let mut out = Vec::new();
    let amp = if relay { "relay" } else { "ideal" };
    let fast = {
        let mut r = rig.with_loop_rate(10_000.0, "--table")?;
        r.substeps = 1;
        r
    };
    for (r, step_target) in [(rig, targets::RIG_STEP_US), (&fast, targets::FAST_STEP_US)] {
        let p = inner_damping_ratio(r, relay, blocks, steps)?;
        let (on, off, ratio) = (p.on, p.off, p.ratio());
        out.push(format!(
            "| `amb-hil bench`: plant step, {} ({} modes, {amp}, all forces, PD loop) at {} Hz, {} substep(s): inner damping on / off{} | {} / {}, ratio {} | step {}; ratio {} |",
            r.name,
            r.modes,
            r.loop_rate_hz,
            r.substeps,
            if on.levitated && off.levitated { "" } else { " (touched down)" },
            on.text(),
            off.text(),
            p.ratio_text(),
            at_most(on.us(), step_target, "µs"),
            at_most(ratio, targets::INNER_DAMPING_RATIO, ""),
        ));
    }
    let sweep = modes_sweep(rig, &TABLE_MODES, relay, blocks, steps)?;
    let counts: Vec<String> = sweep.iter().map(|(n, _)| n.to_string()).collect();
    let times: Vec<String> = sweep.iter().map(|(_, t)| t.text()).collect();
    out.push(format!(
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
    ));
    // 50 modes at the fewest substeps that keep the plant finite through the blocks: the
    // step there, and per substep times the rig's substeps, the figure the target is on.
    let fifty = 50;
    let max = 4 * rig.substeps;
    match with_bounded_substeps(rig, fifty, relay, blocks as u64 * steps, max)? {
        Some(r) => {
            let s = r.substeps;
            let t = modes_sweep(&r, &[fifty], relay, blocks, steps)?[0].1;
            let at_rig = t.us().map(|us| us * rig.substeps as f64 / s as f64);
            out.push(format!(
                "| `amb-hil bench`: plant step, {fifty} modes, {amp}, {} Hz, {s} substeps (the fewest from {} on that stay finite through the blocks){} | {}; per substep × {} = {} µs | {} |",
                rig.loop_rate_hz,
                rig.substeps,
                if t.levitated { "" } else { " (touched down)" },
                t.text(),
                rig.substeps,
                at_rig.map_or("none".into(), |us| format!("{us:.2}")),
                at_most(at_rig, targets::FIFTY_MODES_STEP_US, "µs"),
            ));
        }
        None => out.push(format!(
            "| `amb-hil bench`: plant step, {fifty} modes, {amp}, {} Hz | diverged with {} to {max} substeps | {} |",
            rig.loop_rate_hz,
            rig.substeps,
            at_most(None, targets::FIFTY_MODES_STEP_US, "µs"),
        )),
    }
    Ok(out)
}
