//! The instances of the plant's kernels (baseline x86-64, AVX2 and AVX-512, chosen at run time
//! by `amb_core::plant::kernels::Kernels`) give bit-identical states: the same run on every
//! path the CPU has and on the baseline side by side, compared bit for bit at every step — the
//! RSM rig lifting off with everything on (relay, noise, inner damping, gyroscopics,
//! touchdowns) and a 50-mode copy of it (whose gyroscopic rows go in the widest blocks).
//!
//! On a CPU without AVX2 only the baseline runs and the test only shows that the switch
//! changes nothing. The vectorized code is what the release build runs: this test
//! means most under `cargo test --release --test plant_dispatch` (a debug build widens
//! little).

use std::path::Path;

use amb_core::plant::kernels::Kernels;
use amb_rig::config::{load_rig, Override};
use amb_rig::scenario::Scenario;
use amb_studies::sim::Simulation;

/// Every bit the plant exposes after a step: readings, coil currents, AMB forces, modal
/// state, spin.
fn state_bits(sim: &Simulation) -> Vec<u64> {
    let p = &sim.plant;
    let o = p.outputs();
    let mut bits: Vec<u64> = o
        .displacement
        .iter()
        .chain(o.coil_current.iter())
        .map(|r| r.value.to_bits())
        .collect();
    bits.extend(o.amb_force_n.iter().map(|f| f.to_bits()));
    let (c1, c2) = p.modal_coordinates();
    let (v1, v2) = p.modal_rates();
    bits.extend(c1.iter().chain(c2).chain(v1).chain(v2).map(|x| x.to_bits()));
    bits.extend([p.speed_rad_s(), p.angle_rad()].map(f64::to_bits));
    bits.push(p.contacts_started());
    bits
}

/// Runs the lift-off and run-up of the golden test on every available path and on the
/// baseline path side by side for `steps` steps.
fn compare_paths(overrides: &[Override], steps: u64) {
    let available = Kernels::available();
    let rig = load_rig(
        &Path::new(env!("CARGO_MANIFEST_DIR")).join("hil/rsm.toml"),
        &[],
    )
    .unwrap();
    let new = Simulation::new(&rig, &Scenario::constant("dispatch", 0.0, 0.1)).unwrap();
    assert_eq!(
        new.plant.kernels(),
        *available.last().unwrap(),
        "a new plant runs the widest instance the CPU has"
    );
    #[cfg(target_arch = "x86_64")]
    assert_eq!(
        available.len(),
        1 + usize::from(std::arch::is_x86_feature_detected!("avx2"))
            + usize::from(
                std::arch::is_x86_feature_detected!("avx512f")
                    && std::arch::is_x86_feature_detected!("avx512vl")
            ),
        "every instance the CPU has is available"
    );
    for &kernels in available {
        compare_path(kernels, overrides, steps);
    }
}

/// [`compare_paths`] for one instance.
fn compare_path(kernels: Kernels, overrides: &[Override], steps: u64) {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let rig = load_rig(&root.join("hil/rsm.toml"), overrides).unwrap();
    let mut sc = Scenario::constant("dispatch", 0.0, 0.4);
    sc.levitated = false;
    sc.segments = vec![amb_rig::scenario::SpeedSegment {
        to_hz: 5.0,
        rate_hz_per_s: Some(12.5),
        hold_s: 0.0,
    }];
    let mut wide = Simulation::new(&rig, &sc).unwrap();
    let mut base = Simulation::new(&rig, &sc).unwrap();
    base.plant.use_kernels(Kernels::BASELINE);
    wide.plant.use_kernels(kernels);
    assert!(steps <= wide.total_steps());
    for step in 0..steps {
        let (a, b) = (wide.step(), base.step());
        assert_eq!(a, b, "{} step {step}", kernels.name());
        assert_eq!(
            state_bits(&wide),
            state_bits(&base),
            "{} step {step}",
            kernels.name()
        );
    }
    // The run moved the rotor: the comparison was not of two idle states.
    let (c1, _) = wide.plant.modal_coordinates();
    assert!(c1.iter().any(|&x| x != 0.0));
}

#[test]
fn rsm_rig_is_bit_identical_on_every_kernel_path() {
    compare_paths(&[], 2000);
}

#[test]
fn fifty_modes_are_bit_identical_on_every_kernel_path() {
    let modes = Override::flag("model.modes", "50").unwrap();
    compare_paths(&[modes], 600);
}
