//! Workloads for timing the plant step, shared by `cargo bench --bench plant_step` and
//! `amb-hil bench` (which prints ns per step and the inner-damping on/off ratio of one run).
//!
//! The rotor is levitated at 25 Hz by a plain decentralized PD law on the sensor readings
//! (the bench's own loop, not the built-in controller), so that every variant runs the same
//! steady state: every force element (AMB, gyroscopic, gravity — zero lateral for the
//! vertical RSM, added all the same —, unbalance, cross-coupling, touchdown check, inner
//! damping) and the amplifiers run every step.

use std::time::Instant;

use crate::config::Rig;
use crate::plant::amplifier::AmplifierKind;
use crate::plant::cross_coupling::CrossCoupling;
use crate::plant::kernels::Kernels;
use crate::plant::{AtStation, AxisCommand, Plant, PlantConfig, PlantInput};

/// Largest sensor reading seen means the rotor touched down; the bench reports it.
pub fn levitated(plant: &Plant) -> bool {
    plant.contacts_started() == 0
}
use crate::rotor::{ModalModel, StationKind};
use crate::Result;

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

    /// `≤ target: met` or `≤ target: not met` for a figure that should stay at or under it.
    pub fn at_most(value: f64, target: f64) -> String {
        let verdict = if value <= target { "met" } else { "not met" };
        format!("≤ {target}: {verdict}")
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
            crate::plant::bearing::BearingKind::Amb(m) => Some(m.bias_current_a),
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
/// few multiplications per axis). Faults end the run early.
pub fn run(plant: &mut Plant, pd: &mut PdLoop, steps: u64) -> f64 {
    let start = Instant::now();
    let mut done = 0u64;
    for _ in 0..steps {
        if !pd.step(plant) {
            break;
        }
        done += 1;
    }
    start.elapsed().as_nanos() as f64 / done.max(1) as f64
}

/// Runs each workload for `steps_per_block` steps in turn, `blocks` rounds, so that machine
/// noise falls on all of them alike; returns each one's median ns per step over its blocks.
pub fn alternating(
    workloads: &mut [(Plant, PdLoop)],
    blocks: usize,
    steps_per_block: u64,
) -> Vec<f64> {
    let mut times = vec![Vec::with_capacity(blocks); workloads.len()];
    for _ in 0..blocks {
        for ((plant, pd), t) in workloads.iter_mut().zip(times.iter_mut()) {
            t.push(run(plant, pd, steps_per_block));
        }
    }
    times
        .into_iter()
        .map(|mut v| {
            v.sort_by(f64::total_cmp);
            v.get(v.len() / 2).copied().unwrap_or(f64::NAN)
        })
        .collect()
}

/// Inner damping on and off on the same rig, measured in alternating blocks of one run so
/// that machine noise falls on both alike: (ns on, ns off, both stayed levitated).
pub fn inner_damping_ratio(
    rig: &Rig,
    relay: bool,
    blocks: usize,
    steps_per_block: u64,
) -> Result<(f64, f64, bool)> {
    let mut w = vec![
        workload(rig, rig.modes, relay, true)?,
        workload(rig, rig.modes, relay, false)?,
    ];
    let t = alternating(&mut w, blocks, steps_per_block);
    Ok((t[0], t[1], w.iter().all(|(p, _)| levitated(p))))
}

/// ns per step of the rig with `modes` modes (inner damping on) on every instance of the
/// plant's kernels this CPU runs (baseline, AVX2, AVX-512), in alternating blocks of one run:
/// (instance, ns per step, stayed levitated). The states are bit-identical on every path
/// (`tests/plant_dispatch.rs`): only the time differs.
pub fn kernels_sweep(
    rig: &Rig,
    modes: usize,
    relay: bool,
    blocks: usize,
    steps_per_block: u64,
) -> Result<Vec<(Kernels, f64, bool)>> {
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
    Ok(available
        .iter()
        .zip(t)
        .zip(&w)
        .map(|((&k, t), (p, _))| (k, t, levitated(p)))
        .collect())
}

/// ns per step of the rig with each mode count in `modes` (inner damping on), in alternating
/// blocks of one run: (modes, ns per step, stayed levitated).
pub fn modes_sweep(
    rig: &Rig,
    modes: &[usize],
    relay: bool,
    blocks: usize,
    steps_per_block: u64,
) -> Result<Vec<(usize, f64, bool)>> {
    let mut w = modes
        .iter()
        .map(|&n| workload(rig, n, relay, true))
        .collect::<Result<Vec<_>>>()?;
    let t = alternating(&mut w, blocks, steps_per_block);
    Ok(modes
        .iter()
        .zip(t)
        .zip(&w)
        .map(|((&n, t), (p, _))| (n, t, levitated(p)))
        .collect())
}
