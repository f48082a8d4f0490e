//! Workloads for timing the plant step, shared by `cargo bench --bench plant_step` and
//! `amb-hil bench` (which prints ns per step and the inner-damping on/off ratio of one run).
//!
//! The rotor is levitated at 25 Hz by a plain decentralized PD law on the sensor readings
//! (the bench's own loop, not the built-in controller), so that every variant runs the same
//! steady state: every force element (AMB, gyroscopic, gravity — zero lateral for the
//! vertical RSM, added all the same —, unbalance, cross-coupling, touchdown check, inner
//! damping) and the amplifiers run every step.

pub mod report;

use std::time::Instant;

use amb_core::plant::amplifier::AmplifierKind;
use amb_core::plant::cross_coupling::CrossCoupling;
use amb_core::plant::kernels::Kernels;
use amb_core::plant::{AtStation, AxisCommand, Plant, PlantConfig, PlantInput};
use amb_rig::config::Rig;

/// Largest sensor reading seen means the rotor touched down; the bench reports it.
pub fn levitated(plant: &Plant) -> bool {
    plant.contacts_started() == 0
}
use crate::Result;
use amb_core::rotor::{ModalModel, StationKind};

/// The speed targets the figures of `amb-hil bench --table` are held against (README,
/// "Performance"): one place for them, printed beside what was measured.
pub mod targets {
    /// RSM rig at its own 5 kHz with 2 substeps (8 modes, relay, all forces): µs per step.
    pub const RIG_STEP_US: f64 = 0.5;
    /// The same at 10 kHz with 1 substep: µs per step.
    pub const FAST_STEP_US: f64 = 0.3;
    /// Inner damping on / off, same-run ratio of alternating blocks.
    pub const INNER_DAMPING_RATIO: f64 = 1.05;
    /// The rig with 50 modes at its own rate: µs per step.
    pub const FIFTY_MODES_STEP_US: f64 = 4.0;

    /// `≤ 0.5 µs: met` or `≤ 0.5 µs: not met` for a figure that should stay at or under
    /// its target (`unit` empty for a ratio); `no figure` when there is none (the workload
    /// faulted).
    pub fn at_most(value: Option<f64>, target: f64, unit: &str) -> String {
        let unit = if unit.is_empty() {
            String::new()
        } else {
            format!(" {unit}")
        };
        let verdict = match value {
            Some(v) if v <= target => "met",
            Some(_) => "not met",
            None => "no figure",
        };
        format!("≤ {target}{unit}: {verdict}")
    }
}

/// Spin speed of the workloads, rad/s (25 Hz, the top of the paper's run-up).
pub const SPEED_RAD_S: f64 = 2.0 * std::f64::consts::PI * 25.0;

/// A plant of `rig` with `modes` modes, everything on; `relay` false swaps in ideal amplifiers.
pub fn workload(
    rig: &Rig,
    modes: usize,
    relay: bool,
    inner_damping: bool,
) -> Result<(Plant, PdLoop)> {
    let model = ModalModel::build(&rig.rotor, modes)?;
    let mut cfg: PlantConfig = rig.plant_config()?;
    cfg.cross_couplings = vec![AtStation {
        kind: StationKind::Bearing,
        station: rig.bearings[0].name.clone(),
        element: CrossCoupling {
            stiffness_n_per_m: 1e4,
        },
    }];
    if !relay {
        cfg.amplifier.kind = AmplifierKind::Ideal;
    }
    let bias = rig
        .plant_config()?
        .bearings
        .iter()
        .filter_map(|b| match b.kind {
            amb_core::plant::bearing::BearingKind::Amb(m) => Some(m.bias_current_a),
            _ => None,
        })
        .next()
        .unwrap_or(1.0);
    let mut plant = Plant::new(&model, &cfg)?;
    plant.set_inner_damping(inner_damping);
    plant.set_spin(0.0, SPEED_RAD_S);
    let axes = vec![
        AxisCommand {
            bias_a: bias,
            control_a: 0.0
        };
        plant.axes()
    ];
    let mut pd = PdLoop::new(axes);
    // Settle into the levitated steady state before anyone times it.
    run(&mut plant, &mut pd, (0.5 * rig.loop_rate_hz) as u64);
    Ok((plant, pd))
}

/// PD gains of the bench loop: K_p = 2·k_s/k_i and K_d for ≈ 4.5 kN·s/m at k_i = 300 N/A.
const KP_A_PER_M: f64 = 12_000.0;
const KD_A_S_PER_M: f64 = 15.0;

/// The bench's PD loop: sensor j drives AMB axes 2j (x) and 2j+1 (y).
#[derive(Clone)]
pub struct PdLoop {
    previous_m: Vec<f64>,
    axes: Vec<AxisCommand>,
}

impl PdLoop {
    fn new(axes: Vec<AxisCommand>) -> Self {
        PdLoop {
            previous_m: vec![0.0; axes.len()],
            axes,
        }
    }

    /// One sample: reads the plant's sensors, writes the next commands, steps the plant.
    #[inline]
    pub fn step(&mut self, plant: &mut Plant) -> bool {
        let h = plant.step_s();
        for (a, cmd) in self.axes.iter_mut().enumerate() {
            let x = plant.outputs().displacement.get(a).map_or(0.0, |r| r.value);
            let v = (x - self.previous_m[a]) / h;
            self.previous_m[a] = x;
            cmd.control_a = -(KP_A_PER_M * x + KD_A_S_PER_M * v);
        }
        let input = PlantInput {
            axes: &self.axes,
            speed_command_rad_s: SPEED_RAD_S,
        };
        plant.step(&input).is_ok()
    }
}

/// Runs `steps` samples; returns the wall time per step, ns (the PD law included; it is a
/// few multiplications per axis), or None when the plant faulted (its state went
/// non-finite) within them: the time of a run cut short is no figure.
pub fn run(plant: &mut Plant, pd: &mut PdLoop, steps: u64) -> Option<f64> {
    let start = Instant::now();
    for _ in 0..steps {
        if !pd.step(plant) {
            return None;
        }
    }
    Some(start.elapsed().as_nanos() as f64 / steps.max(1) as f64)
}

/// What one workload gave over the blocks of a run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Timing {
    /// Median wall time per step over the blocks, ns; NaN when the plant faulted.
    pub ns_per_step: f64,
    /// No touchdown contact began.
    pub levitated: bool,
    /// The plant faulted at this step (1-based, counted from its construction with the
    /// settling included): the workload has no figure, and later blocks skip it.
    pub failed_at_step: Option<u64>,
}

impl Timing {
    /// µs per step, None when the plant faulted.
    pub fn us(&self) -> Option<f64> {
        match self.failed_at_step {
            None => Some(self.ns_per_step / 1e3),
            Some(_) => None,
        }
    }

    /// `1.23 µs` (two decimals) or `diverged at step N` when the plant faulted.
    pub fn text(&self) -> String {
        match self.failed_at_step {
            None => format!("{:.2} µs", self.ns_per_step / 1e3),
            Some(step) => format!("diverged at step {step}"),
        }
    }
}

/// `on / off` of two timings, None when either faulted.
pub fn ratio(on: &Timing, off: &Timing) -> Option<f64> {
    Some(on.us()? / off.us()?)
}

/// Runs each workload for `steps_per_block` steps in turn, `blocks` rounds, so that machine
/// noise falls on all of them alike; returns each one's median over its blocks. A workload
/// whose plant faults has no figure and is not run again.
pub fn alternating(
    workloads: &mut [(Plant, PdLoop)],
    blocks: usize,
    steps_per_block: u64,
) -> Vec<Timing> {
    let mut times = vec![Vec::with_capacity(blocks); workloads.len()];
    let mut failed = vec![None; workloads.len()];
    for _ in 0..blocks {
        for (((plant, pd), t), f) in workloads.iter_mut().zip(times.iter_mut()).zip(&mut failed) {
            if f.is_some() {
                continue;
            }
            match run(plant, pd, steps_per_block) {
                Some(ns) => t.push(ns),
                None => *f = Some(plant.step_count()),
            }
        }
    }
    times
        .into_iter()
        .zip(failed)
        .zip(workloads.iter())
        .map(|((mut v, failed_at_step), (plant, _))| {
            v.sort_by(f64::total_cmp);
            let median = v.get(v.len() / 2).copied().unwrap_or(f64::NAN);
            Timing {
                ns_per_step: if failed_at_step.is_some() {
                    f64::NAN
                } else {
                    median
                },
                levitated: levitated(plant),
                failed_at_step,
            }
        })
        .collect()
}

/// Inner damping on against off: each variant's timing, and the on/off ratio per block.
#[derive(Debug, Clone, PartialEq)]
pub struct Paired {
    /// Inner damping on.
    pub on: Timing,
    /// Inner damping off.
    pub off: Timing,
    /// on / off of each block in which both ran, in block order.
    pub block_ratios: Vec<f64>,
}

impl Paired {
    /// The median of the blocks' ratios (None: no block had both).
    pub fn ratio(&self) -> Option<f64> {
        let mut r = self.block_ratios.clone();
        r.sort_by(f64::total_cmp);
        r.get(r.len() / 2).copied()
    }

    /// The smallest and largest block ratio.
    pub fn ratio_range(&self) -> Option<(f64, f64)> {
        let min = self.block_ratios.iter().copied().reduce(f64::min)?;
        let max = self.block_ratios.iter().copied().reduce(f64::max)?;
        Some((min, max))
    }

    /// `1.052 (blocks 1.031 … 1.078)`, or `none`.
    pub fn ratio_text(&self) -> String {
        match (self.ratio(), self.ratio_range()) {
            (Some(r), Some((lo, hi))) => format!("{r:.3} (blocks {lo:.3} … {hi:.3})"),
            _ => "none".into(),
        }
    }
}

/// Inner damping on against off on the same rig. Both variants run the same trajectory: each
/// block starts both from one reference state (a clone of one plant, settled with inner
/// damping on), so the only difference in work is the inner-damping force — two plants
/// left to run apart drift into different motions (a weakly damped flexural mode, the relay
/// switching more or less), and the "off" one could then do more work than the "on" one
/// (a ratio below 1: the artefact this design removes). The order alternates per block (on
/// first, then off first), so a first-run effect (cache, frequency scaling) falls on both;
/// the reference goes on, untimed, between blocks.
pub fn inner_damping_ratio(
    rig: &Rig,
    relay: bool,
    blocks: usize,
    steps_per_block: u64,
) -> Result<Paired> {
    let (mut reference, mut reference_pd) = workload(rig, rig.modes, relay, true)?;
    let mut ns: [Vec<f64>; 2] = [Vec::new(), Vec::new()];
    let mut failed = [None, None];
    let mut flew = [true, true];
    let mut block_ratios = Vec::new();
    for b in 0..blocks {
        let order = if b % 2 == 0 { [0, 1] } else { [1, 0] };
        let mut block = [f64::NAN; 2];
        for v in order {
            if failed[v].is_some() {
                continue;
            }
            let (mut plant, mut pd) = (reference.clone(), reference_pd.clone());
            plant.set_inner_damping(v == 0);
            match run(&mut plant, &mut pd, steps_per_block) {
                Some(t) => {
                    ns[v].push(t);
                    block[v] = t;
                    flew[v] &= levitated(&plant);
                }
                None => failed[v] = Some(plant.step_count()),
            }
        }
        if block.iter().all(|t| t.is_finite()) {
            block_ratios.push(block[0] / block[1]);
        }
        if run(&mut reference, &mut reference_pd, steps_per_block).is_none() {
            break;
        }
    }
    let timing = |v: usize| {
        let mut t = ns[v].clone();
        t.sort_by(f64::total_cmp);
        Timing {
            ns_per_step: match failed[v] {
                Some(_) => f64::NAN,
                None => t.get(t.len() / 2).copied().unwrap_or(f64::NAN),
            },
            levitated: flew[v],
            failed_at_step: failed[v],
        }
    };
    Ok(Paired {
        on: timing(0),
        off: timing(1),
        block_ratios,
    })
}

/// The rig with `modes` modes (inner damping on) on every instance of the plant's kernels
/// this CPU runs (baseline, AVX2, AVX-512), in alternating blocks of one run. The states are
/// bit-identical on every path (`tests/plant_dispatch.rs`): only the time differs.
pub fn kernels_sweep(
    rig: &Rig,
    modes: usize,
    relay: bool,
    blocks: usize,
    steps_per_block: u64,
) -> Result<Vec<(Kernels, Timing)>> {
    let available = Kernels::available();
    let mut w = available
        .iter()
        .map(|&k| {
            let (mut plant, pd) = workload(rig, modes, relay, true)?;
            plant.use_kernels(k);
            Ok((plant, pd))
        })
        .collect::<Result<Vec<_>>>()?;
    let t = alternating(&mut w, blocks, steps_per_block);
    Ok(available.iter().copied().zip(t).collect())
}

/// The rig with each mode count in `modes` (inner damping on), in alternating blocks of one
/// run.
pub fn modes_sweep(
    rig: &Rig,
    modes: &[usize],
    relay: bool,
    blocks: usize,
    steps_per_block: u64,
) -> Result<Vec<(usize, Timing)>> {
    let mut w = modes
        .iter()
        .map(|&n| workload(rig, n, relay, true))
        .collect::<Result<Vec<_>>>()?;
    let t = alternating(&mut w, blocks, steps_per_block);
    Ok(modes.iter().copied().zip(t).collect())
}

/// The rig at the fewest substeps, from its own up to `max_substeps`, with which the
/// workload of `modes` modes stays finite through `steps` steps (None if none does). Modes
/// are propagated exactly, but forces are held over a substep: with modes far above
/// ω·h = [`amb_core::plant::EXPLICIT_OMEGA_H_LIMIT`] the explicit coupling can grow without
/// bound, and a plant that diverges has no step time to measure.
pub fn with_bounded_substeps(
    rig: &Rig,
    modes: usize,
    relay: bool,
    steps: u64,
    max_substeps: usize,
) -> Result<Option<Rig>> {
    for substeps in rig.substeps..=max_substeps {
        let mut r = rig.clone();
        r.substeps = substeps;
        let (mut plant, mut pd) = workload(&r, modes, relay, true)?;
        if (0..steps).all(|_| pd.step(&mut plant)) {
            return Ok(Some(r));
        }
    }
    Ok(None)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rsm() -> Rig {
        let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
        Rig::load(&root.join("hil/rsm.toml")).expect("hil/rsm.toml")
    }

    /// A plant whose state goes non-finite in a block has no figure: its timing says at
    /// which step, it is not run again, and a ratio or target check with it has none either;
    /// the workload beside it is timed as usual.
    #[test]
    fn a_plant_that_faults_has_no_figure() {
        let rig = rsm();
        let mut w = vec![
            workload(&rig, rig.modes, true, true).unwrap(),
            workload(&rig, rig.modes, true, true).unwrap(),
        ];
        let n = w[1].0.modes();
        let nan = vec![f64::NAN; n];
        let zero = vec![0.0; n];
        w[1].0.set_modal_state(&nan, &zero, &zero, &zero);
        let settled = w[1].0.step_count();
        let t = alternating(&mut w, 3, 50);
        assert_eq!(t[0].failed_at_step, None);
        assert!(t[0].us().is_some_and(|us| us > 0.0), "{:?}", t[0]);
        // The plant counts the step that went non-finite (1-based, settling included).
        let faulted = settled + 1;
        assert_eq!(
            t[1].failed_at_step,
            Some(faulted),
            "faulted at its first step"
        );
        assert_eq!(
            w[1].0.step_count(),
            faulted,
            "not run again after the fault"
        );
        assert_eq!(w[0].0.step_count(), settled + 150);
        assert_eq!(t[1].us(), None);
        assert_eq!(t[1].text(), format!("diverged at step {faulted}"));
        assert_eq!(ratio(&t[0], &t[1]), None);
        assert_eq!(
            targets::at_most(t[1].us(), targets::RIG_STEP_US, "µs"),
            "≤ 0.5 µs: no figure"
        );
    }

    /// The ratio is the median of the blocks' ratios, said with their range; both variants of
    /// a block start from one state, so on a plant without inner damping work the two would
    /// do the same steps.
    #[test]
    fn the_ratio_is_the_blocks_median_with_its_range() {
        let t = Timing {
            ns_per_step: 1.0,
            levitated: true,
            failed_at_step: None,
        };
        let p = Paired {
            on: t,
            off: t,
            block_ratios: vec![1.10, 0.95, 1.02, 1.30, 1.01],
        };
        assert_eq!(p.ratio(), Some(1.02));
        assert_eq!(p.ratio_range(), Some((0.95, 1.30)));
        assert_eq!(p.ratio_text(), "1.020 (blocks 0.950 … 1.300)");
        let none = Paired {
            block_ratios: vec![],
            ..p
        };
        assert_eq!(none.ratio_text(), "none");
        // Both variants of a block run the same trajectory: with the inner damping off in
        // both, their states after a block are bit-identical.
        let rig = rsm();
        let (reference, pd) = workload(&rig, rig.modes, true, true).unwrap();
        let run_off = || {
            let (mut plant, mut pd) = (reference.clone(), pd.clone());
            plant.set_inner_damping(false);
            run(&mut plant, &mut pd, 200).unwrap();
            plant.modal_rates().0.to_vec()
        };
        assert_eq!(run_off(), run_off());
    }

    #[test]
    fn targets_are_said_with_their_unit() {
        assert_eq!(targets::at_most(Some(0.5), 0.5, "µs"), "≤ 0.5 µs: met");
        assert_eq!(targets::at_most(Some(1.051), 1.05, ""), "≤ 1.05: not met");
    }

    /// With a substep far too long for the flexural modes (200 Hz, one substep) the plant
    /// diverges; the fewest substeps that keep it finite are found, and at them it is.
    #[test]
    fn with_bounded_substeps_is_the_fewest_that_stay_finite() {
        let mut rig = rsm().with_loop_rate(200.0, "test").unwrap();
        rig.substeps = 1;
        let steps = 400;
        let (mut p, mut pd) = workload(&rig, rig.modes, false, true).unwrap();
        assert!(
            run(&mut p, &mut pd, steps).is_none(),
            "one substep diverges"
        );
        let s = with_bounded_substeps(&rig, rig.modes, false, steps, 64)
            .unwrap()
            .expect("some substep count is stable")
            .substeps;
        assert!(s > 1);
        rig.substeps = s;
        let (mut p, mut pd) = workload(&rig, rig.modes, false, true).unwrap();
        assert!(run(&mut p, &mut pd, steps).is_some());
        rig.substeps = s - 1;
        let (mut p, mut pd) = workload(&rig, rig.modes, false, true).unwrap();
        assert!(run(&mut p, &mut pd, steps).is_none(), "one fewer diverges");
    }
}
