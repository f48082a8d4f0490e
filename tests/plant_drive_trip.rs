//! The drive trip (`Plant::set_drive_tripped`): with the drive off, the spin coasts under the
//! touchdown friction, J_p·dΩ/dt = Σ_k T_k with T_k = F_t,k·R (see
//! `amb_core::plant::faults`, "Drive trip"). Each test states the physics it checks, with its
//! formula and tolerance.

#[path = "support/plant_rigs.rs"]
mod plant_rigs;

use std::f64::consts::PI;

use amb_core::plant::touchdown::TouchdownParams;
use amb_core::plant::{AtStation, Plant, PlantConfig, PlantInput};
use amb_core::rotor::{ModalModel, StationKind};
use plant_rigs::*;

/// μ and journal radius R of the catchers of the coast-down tests.
const MU: f64 = 0.1;
const JOURNAL_M: f64 = 0.05;
const G: f64 = 9.81;

/// The short rotor (0.5 m, 100 mm steel, symmetric) with no bearing force (linear bearings
/// of zero stiffness: the assigned springs are taken out again), lateral gravity along −y,
/// and a catcher at each support (0.25 mm clearance, 2·10⁸ N/m, 2·10⁴ N·s/m — ζ ≈ 0.2 on
/// the 15 kg that each carries — μ = 0.1, R = 50 mm: the shaft's own radius). 10 kHz, two
/// substeps.
fn resting_rotor() -> (ModalModel, PlantConfig) {
    let model = short_rotor(8, 1e5);
    let bearings = free_bearings(&["a", "b"], 1e5);
    let mut cfg = bare_config(10_000.0, bearings);
    cfg.substeps = 2;
    cfg.gravity_m_s2 = G;
    cfg.touchdowns = ["a", "b"]
        .iter()
        .map(|n| AtStation {
            kind: StationKind::Bearing,
            station: n.to_string(),
            element: TouchdownParams {
                clearance_m: 2.5e-4,
                contact_stiffness_n_per_m: 2e8,
                contact_damping_n_s_per_m: 2e4,
                friction_coefficient: MU,
                journal_radius_m: JOURNAL_M,
            },
        })
        .collect();
    (model, cfg)
}

fn step(plant: &mut Plant, speed_command_rad_s: f64) {
    plant
        .step(&PlantInput {
            axes: &[],
            speed_command_rad_s,
        })
        .unwrap();
}

fn normal_sum(plant: &Plant) -> f64 {
    plant.outputs().contact.iter().map(|c| c.normal_n).sum()
}

/// J_p is the rotor's total polar moment of inertia, derived once from the FE model: for
/// hil/rsm.toml the hand sum over its five solid steel segments, ρ·π/32·Σ d⁴·L, plus the
/// thrust collar's 0.8 kg·m² (to round-off); for the short rotor ½·m·r².
#[test]
fn polar_inertia_is_the_hand_sum_of_shaft_and_disks() {
    let rig = rsm_rig(false, false);
    let model = ModalModel::build(&rig.rotor, rig.modes).unwrap();
    let segments = [
        (0.365, 0.174),
        (0.715, 0.090),
        (1.895, 0.128),
        (1.625, 0.105),
        (0.800, 0.198),
    ];
    let shaft: f64 = segments
        .iter()
        .map(|(l, d): &(f64, f64)| 7850.0 * PI / 32.0 * d.powi(4) * l)
        .sum();
    let hand = shaft + 0.8;
    eprintln!(
        "RSM J_p = {} kg·m² (hand sum {hand})",
        model.polar_inertia_kg_m2
    );
    assert!((model.polar_inertia_kg_m2 - hand).abs() < 1e-12 * hand);
    let short = short_rotor(4, 1e5);
    let m = 7850.0 * PI / 4.0 * 0.1f64.powi(2) * 0.5;
    let j = 0.5 * m * 0.05f64.powi(2);
    assert!((short.mass_kg - m).abs() < 1e-9 * m);
    assert!((short.polar_inertia_kg_m2 - j).abs() < 1e-12 * j);
}

/// A rotor resting on its catchers under its weight W = m·g, spun to Ω₀ = 20 rad/s with the
/// drive tripped: the journals slide, friction climbs them up the catchers to the angle where
/// the normal force and the friction μ·F_n together carry the weight (ΣF_n = W/√(1 + μ²)),
/// and the spin decelerates at the constant rate μ·ΣF_n·R/J_p (Coulomb friction saturated:
/// the sliding speed Ω·R ≥ 10 mm/s ≫ the 1 mm/s regularization). Checked: the deceleration
/// between Ω₀/2 and Ω₀/4, against μ·ΣF_n·R/J_p from the plant's own normal forces (0.1 %)
/// and against μ·W·R/(J_p·√(1 + μ²)) (0.5 %); the spin stops, does not reverse, and stays
/// stopped; the friction's work counter equals the spin's kinetic energy ½·J_p·Ω₀² (0.1 %:
/// midpoint quadrature against the spin update).
#[test]
fn a_spinning_rotor_on_its_catchers_decelerates_at_mu_n_r_over_j_and_stops() {
    let (model, cfg) = resting_rotor();
    let mut plant = Plant::new(&model, &cfg).unwrap();
    // Fall onto the catchers and come to rest, drive holding zero speed.
    for _ in 0..3000 {
        step(&mut plant, 0.0);
    }
    let weight = model.mass_kg * G;
    assert!(
        (normal_sum(&plant) - weight).abs() < 1e-3 * weight,
        "at rest: ΣF_n = {} N, W = {weight} N",
        normal_sum(&plant)
    );
    let j = model.polar_inertia_kg_m2;
    let w0 = 20.0;
    plant.set_spin(0.0, w0);
    plant.set_drive_tripped(true);
    assert!(plant.drive_tripped() && plant.any_fault());
    let work0 = plant.spin_friction_work_j();
    let h = plant.step_s();
    // The command is ignored while the drive is tripped.
    let (mut t_half, mut t_quarter) = (None, None);
    let mut n_sum = (0.0, 0usize);
    let mut stop_step = None;
    for k in 0..20_000 {
        step(&mut plant, 1000.0);
        let w = plant.speed_rad_s();
        assert!(w >= 0.0, "the spin reversed: {w} rad/s at step {k}");
        if w <= 0.5 * w0 && t_half.is_none() {
            t_half = Some((plant.time_s(), w));
        }
        if t_half.is_some() && t_quarter.is_none() {
            n_sum.0 += normal_sum(&plant);
            n_sum.1 += 1;
        }
        if w <= 0.25 * w0 && t_quarter.is_none() {
            t_quarter = Some((plant.time_s(), w));
        }
        if w == 0.0 && stop_step.is_none() {
            stop_step = Some(k);
        }
        if let Some(s) = stop_step {
            if k > s + 1000 {
                break;
            }
        }
    }
    let ((t1, w1), (t2, w2)) = (t_half.unwrap(), t_quarter.unwrap());
    let decel = (w1 - w2) / (t2 - t1);
    let n_mean = n_sum.0 / n_sum.1 as f64;
    let from_n = MU * n_mean * JOURNAL_M / j;
    let from_w = MU * weight * JOURNAL_M / (j * (1.0 + MU * MU).sqrt());
    eprintln!(
        "J_p = {j:.5} kg·m², decel {decel:.4} rad/s², μ·ΣF_n·R/J_p = {from_n:.4} \
         (ΣF_n = {n_mean:.2} N), μ·W·R/(J_p·√(1+μ²)) = {from_w:.4}; stopped at step {stop_step:?}"
    );
    assert!((decel - from_n).abs() < 1e-3 * from_n);
    assert!((decel - from_w).abs() < 5e-3 * from_w);
    let s = stop_step.expect("the spin stops");
    // Time to stop ≈ Ω₀/decel (plus the regularized tail, τ = J·1 mm/s/(μ·F_n·R²) ≈ 0.5 ms).
    let t_stop = (s + 1) as f64 * h;
    assert!(
        (t_stop - w0 / from_w).abs() < 0.02 * w0 / from_w,
        "{t_stop} s vs {}",
        w0 / from_w
    );
    assert_eq!(plant.speed_rad_s(), 0.0);
    let work = plant.spin_friction_work_j() - work0;
    let ke = 0.5 * j * w0 * w0;
    eprintln!("friction work {work:.6} J, ½·J·Ω₀² = {ke:.6} J");
    assert!((work - ke).abs() < 1e-3 * ke);
}

/// `clear_faults` restores the drive: from the speed reached, the spin follows the command
/// again at the drive's limited acceleration (here 10 rad/s² to a command of 5 rad/s from
/// rest: 1 rad/s per 0.1 s). A tripped drive ignores the command (the rotor resting on its
/// catchers stays stopped).
#[test]
fn clearing_the_faults_restores_the_drive() {
    let (model, mut cfg) = resting_rotor();
    cfg.drive.max_acceleration_rad_s2 = 10.0;
    let mut plant = Plant::new(&model, &cfg).unwrap();
    plant.set_drive_tripped(true);
    for _ in 0..1000 {
        step(&mut plant, 5.0);
    }
    assert_eq!(plant.speed_rad_s(), 0.0);
    plant.clear_faults();
    assert!(!plant.drive_tripped() && !plant.any_fault());
    for _ in 0..1000 {
        step(&mut plant, 5.0);
    }
    assert!(
        (plant.speed_rad_s() - 1.0).abs() < 1e-9,
        "{}",
        plant.speed_rad_s()
    );
}
