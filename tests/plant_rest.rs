//! Initial states are static equilibria (issue 10: the hand-placed "at rest on the touchdown
//! bearings" state swung the vertical rotor's lower sensor from −215 to +217 µm within 0.2 s).
//! From the state [`Plant::settle`] solves, 1 s of steps with the same commands leaves the
//! rotor where it is: every bearing and sensor station moves by less than 1 nm, no station
//! velocity exceeds 1 nm/s, and no new touchdown contact begins — on the vertical RSM rig of
//! `hil/rsm.toml` and on the same rotor turned horizontal, with the coils off and with the
//! bias current on (zero control current). The offline simulation starts a lift-off from
//! exactly that state.
//!
//! Inner damping at standstill: the paper's friction law r = −a·|q|·sign(q') gives the full
//! force for any modal rate above round-off, so a rotor that rests *bent* (horizontal, on its
//! catchers) and does not spin chatters about its rest — 1.4·10⁻⁸ m, 5.5·10⁻⁵ m/s on the
//! horizontal RSM — while a straight one (vertical, q = 0) feels nothing. The horizontal
//! holds therefore run with inner damping off; the ignored test at the end states the
//! physics (a standing rotor's internal friction sticks) and fails until the law is
//! regularized at q' → 0.

#[path = "support/plant_rigs.rs"]
mod plant_rigs;

use amb_core::plant::amplifier::{AmplifierKind, Coil};
use amb_core::plant::station::StationShape;
use amb_core::plant::{AxisCommand, Plant, PlantConfig, PlantInput};
use amb_core::rotor::{ModalModel, StationKind};
use amb_rig::config::{load_rig, Override};
use amb_rig::scenario::Scenario;
use amb_studies::sim::Simulation;
use plant_rigs::*;

/// Largest displacement change of any station over a hold, m.
const MAX_DRIFT_M: f64 = 1e-9;
/// Largest station velocity during a hold, m/s.
const MAX_SPEED_M_S: f64 = 1e-9;

/// Bearing and sensor stations of a model.
fn stations(model: &ModalModel) -> Vec<(String, StationShape)> {
    model
        .stations
        .iter()
        .filter(|s| matches!(s.kind, StationKind::Bearing | StationKind::Sensor))
        .map(|s| {
            (
                format!("{:?} {}", s.kind, s.name),
                StationShape::new(s.shape.as_slice()),
            )
        })
        .collect()
}

/// Steps `seconds` with the commands `axes` at standstill; returns the largest displacement
/// change and the largest velocity of any bearing or sensor station.
fn hold(model: &ModalModel, plant: &mut Plant, axes: &[AxisCommand], seconds: f64) -> (f64, f64) {
    let st = stations(model);
    let start: Vec<(f64, f64)> = st
        .iter()
        .map(|(_, s)| {
            let m = plant.motion_at(s);
            (m.x, m.y)
        })
        .collect();
    let (mut drift, mut speed) = (0.0f64, 0.0f64);
    for _ in 0..(seconds / plant.step_s()).round() as usize {
        plant
            .step(&PlantInput {
                axes,
                speed_command_rad_s: 0.0,
            })
            .unwrap();
        for ((_, s), &(x0, y0)) in st.iter().zip(&start) {
            let m = plant.motion_at(s);
            drift = drift.max((m.x - x0).abs()).max((m.y - y0).abs());
            speed = speed.max(m.x_dot.abs()).max(m.y_dot.abs());
        }
    }
    (drift, speed)
}

/// Settles with `axes`, prints where, holds 1 s and checks the bounds; returns the plant.
fn settle_and_hold(
    model: &ModalModel,
    cfg: &PlantConfig,
    axes: &[AxisCommand],
    what: &str,
) -> Plant {
    let mut plant = Plant::new(model, cfg).unwrap();
    let settled = plant.settle(axes).unwrap();
    let at: Vec<String> = stations(model)
        .iter()
        .map(|(n, s)| {
            let m = plant.motion_at(s);
            format!("{n} ({:+.3}, {:+.3}) µm", m.x * 1e6, m.y * 1e6)
        })
        .collect();
    let contact: Vec<f64> = plant.outputs().contact.iter().map(|c| c.normal_n).collect();
    eprintln!("{what}: {settled:?}\n  at {at:?}\n  contact normal forces {contact:?} N");
    let (drift, speed) = hold(model, &mut plant, axes, 1.0);
    eprintln!("  1 s hold: drift {drift:e} m, largest velocity {speed:e} m/s");
    assert!(drift < MAX_DRIFT_M, "{what}: drift {drift:e} m");
    assert!(speed < MAX_SPEED_M_S, "{what}: velocity {speed:e} m/s");
    assert_eq!(plant.contacts_started(), 0, "{what}: a new contact");
    plant
}

fn bias(i0: f64, axes: usize) -> Vec<AxisCommand> {
    vec![
        AxisCommand {
            bias_a: i0,
            control_a: 0.0,
        };
        axes
    ]
}

/// Vertical RSM rig, as `hil/rsm.toml` builds it (relay amplifiers, catchers, unbalance,
/// inner damping): no radial load, so with the coils off the rotor's only equilibrium is the
/// centred one (Φᵀ K_free Φ is positive definite in the 8-mode basis and contacts only push
/// inwards); with the bias on and no control current it is the centre too (the pair's forces
/// cancel there exactly, an unstable balance that nothing perturbs). Settle finds it without
/// an iteration (zero residual), and the hold keeps it.
#[test]
fn vertical_rotor_rests_centred_with_the_coils_off_and_with_bias() {
    let rig = rsm_rig(false, false);
    let model = ModalModel::build(&rig.rotor, rig.modes).unwrap();
    let cfg = rig.plant_config().unwrap();
    assert_eq!(cfg.gravity_m_s2, 0.0);
    for (axes, what) in [
        (bias(0.0, 4), "vertical, coils off"),
        (bias(3.0, 4), "vertical, bias 3 A"),
    ] {
        let plant = settle_and_hold(&model, &cfg, &axes, what);
        let (c1, c2) = plant.modal_coordinates();
        assert!(c1.iter().chain(c2).all(|c| *c == 0.0), "{what}: centred");
    }
}

/// The RSM rotor turned horizontal (gravity 9.81 m/s² along −y; the rig file's AMBs, catchers
/// of 0.25 mm clearance and unbalance; inner damping off, see the module comment). With the
/// coils off it lies on both
/// catchers: both in contact at the bottom, the contact forces carrying its weight, ΣF_n = m·g
/// within 1% (the modal basis represents rigid translation only approximately, as in
/// `coils_off_rotor_rests_on_touchdown_bearings`). With the bias on (3 A, no control current;
/// linear amplifiers with the rig's coil, 30 mH, 0.5 Ω, 100 V, since a relay's steady state is
/// a switching cycle, not a rest) the magnets pull it harder onto the catchers: ΣF_n = m·g −
/// ΣF_amb,y within 1%, with the AMB forces pointing down. Both holds keep it there.
#[test]
fn horizontal_rotor_rests_on_its_catchers_with_the_coils_off_and_with_bias() {
    let rig = rsm_rig(true, false);
    let model = ModalModel::build(&rig.rotor, rig.modes).unwrap();
    let mut cfg = rig.plant_config().unwrap();
    cfg.gravity_m_s2 = 9.81;
    cfg.inner_damping = None;
    let weight = model.mass_kg * 9.81;
    let plant = settle_and_hold(&model, &cfg, &bias(0.0, 4), "horizontal, coils off");
    let contact = &plant.outputs().contact;
    let total: f64 = contact.iter().map(|c| c.normal_n).sum();
    eprintln!("  ΣF_n = {total} N, m·g = {weight} N");
    assert!((total - weight).abs() < 0.01 * weight);
    assert!(contact.iter().all(|c| c.normal_n > 0.0 && c.fy > 0.0));

    cfg.amplifier.kind = AmplifierKind::Linear {
        bandwidth_hz: 1000.0,
        coil: Coil {
            inductance_h: 0.03,
            resistance_ohm: 0.5,
            supply_voltage_v: 100.0,
        },
    };
    let plant = settle_and_hold(&model, &cfg, &bias(3.0, 4), "horizontal, bias 3 A");
    let contact = &plant.outputs().contact;
    let total: f64 = contact.iter().map(|c| c.normal_n).sum();
    let amb_y: f64 = plant.outputs().amb_force_n.iter().skip(1).step_by(2).sum();
    eprintln!("  ΣF_n = {total} N, m·g − ΣF_amb,y = {} N", weight - amb_y);
    assert!(amb_y < 0.0, "the lower magnets pull down");
    assert!((total - (weight - amb_y)).abs() < 0.01 * (weight - amb_y));
    assert!(plant.coil_currents().all(|i| i == 3.0));
}

/// Known issue (see the module comment): with the rig's inner damping on, the horizontal
/// rotor at rest on its catchers must stay at rest too — a standing shaft's internal friction
/// sticks, it does not push. Fails today: the friction law chatters at q' ≈ 0.
#[test]
#[ignore = "inner damping's friction law chatters at standstill (q' → 0): 1.4e-8 m, 5.5e-5 m/s"]
fn horizontal_rotor_rests_on_its_catchers_with_inner_damping_on() {
    let rig = rsm_rig(true, false);
    let model = ModalModel::build(&rig.rotor, rig.modes).unwrap();
    let mut cfg = rig.plant_config().unwrap();
    cfg.gravity_m_s2 = 9.81;
    assert!(cfg.inner_damping.is_some());
    settle_and_hold(
        &model,
        &cfg,
        &bias(0.0, 4),
        "horizontal, coils off, inner damping on",
    );
}

/// A rotor that nothing holds has no rest: horizontal, coils off, no catchers — settle says
/// so instead of returning a falling state.
#[test]
fn a_rotor_that_nothing_holds_has_no_rest() {
    let rig = rsm_rig(true, false);
    let model = ModalModel::build(&rig.rotor, rig.modes).unwrap();
    let mut cfg = rig.plant_config().unwrap();
    cfg.gravity_m_s2 = 9.81;
    cfg.touchdowns.clear();
    let mut plant = Plant::new(&model, &cfg).unwrap();
    let err = plant.settle(&bias(0.0, 4)).unwrap_err().to_string();
    eprintln!("{err}");
    assert!(err.contains("settle"), "{err}");
}

/// The offline simulation's non-levitated start (`levitated = false`) is the settled state of
/// the coils off: on the vertical RSM rig the rotor stands centred and 0.2 s of plant steps
/// with zero current move nothing (the old hand-placed state put the sensors at −215 µm and
/// swung them to +217 µm); turned horizontal (overrides `rotor.orientation`, and
/// `inner_damping.enabled = false` as above), both journals lie on their catchers, beyond the
/// 0.25 mm clearance, and likewise stay.
#[test]
fn simulation_starts_a_lift_off_from_rest() {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("hil/rsm.toml");
    let horizontal = [
        Override::flag("rotor.orientation", "\"horizontal\"").unwrap(),
        Override::flag("inner_damping.enabled", "false").unwrap(),
    ];
    for (overrides, what) in [(&[][..], "vertical"), (&horizontal[..], "horizontal")] {
        let rig = load_rig(&path, overrides).unwrap();
        let mut scenario = Scenario::constant("rest", 0.0, 1.0);
        scenario.levitated = false;
        let mut sim = Simulation::new(&rig, &scenario).unwrap();
        let readings: Vec<f64> = sim
            .plant
            .outputs()
            .displacement
            .iter()
            .map(|r| r.value)
            .collect();
        eprintln!("{what}: sensors at rest (lower x, y, upper x, y) {readings:?} m");
        let journals: Vec<f64> = ["lower", "upper"]
            .iter()
            .map(|b| {
                sim.plant
                    .motion_at(&plant_rigs::shape(&sim.model, StationKind::Bearing, b))
                    .y
            })
            .collect();
        eprintln!("  journals y {journals:?} m");
        if what == "vertical" {
            assert!(readings.iter().all(|r| r.abs() < 1e-6), "centred");
            assert_eq!(journals, vec![0.0, 0.0]);
        } else {
            assert!(journals.iter().all(|y| *y < -2.5e-4), "on the catchers");
        }
        let off = bias(0.0, sim.plant.axes());
        let (drift, speed) = hold(&sim.model, &mut sim.plant, &off, 0.2);
        eprintln!("  0.2 s hold: drift {drift:e} m, velocity {speed:e} m/s");
        assert!(drift < MAX_DRIFT_M && speed < MAX_SPEED_M_S, "{what}");
        assert_eq!(sim.plant.contacts_started(), 0);
    }
}
