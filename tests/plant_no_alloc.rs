//! The plant step allocates nothing: a counting global allocator in this test binary (its own
//! process, so no other test's allocations are counted) checks every step after start-up,
//! with all force elements on and the relay amplifier, first healthy, then with every fault
//! active (setting them included).

#[path = "support/plant_rigs.rs"]
mod plant_rigs;

#[path = "support/counting_alloc.rs"]
mod counting_alloc;

use amb_core::plant::amb::Electromagnet;
use amb_core::plant::amplifier::{AmplifierKind, Coil};
use amb_core::plant::cross_coupling::CrossCoupling;
use amb_core::plant::faults::AxisFault;
use amb_core::plant::imbalance::Unbalance;
use amb_core::plant::inner_damping::InnerDampingLaw;
use amb_core::plant::{AtStation, AxisCommand, Plant, PlantInput};
use amb_core::rotor::{ModalModel, StationKind};
use amb_rig::config::Rig;

#[test]
fn plant_step_allocates_nothing() {
    let rig = Rig::load("hil/rsm.toml".as_ref()).unwrap();
    let model = ModalModel::build(&rig.rotor, rig.modes).unwrap();
    let magnet = Electromagnet {
        force_constant_n_m2_per_a2: 1.5e-4,
        gap_m: 5e-4,
        bias_current_a: 2.5,
        max_current_a: 10.0,
    };
    let bearings = plant_rigs::amb_bearings(&rig, magnet);
    let mut cfg = plant_rigs::bare_config(10_000.0, bearings);
    cfg.gravity_m_s2 = 9.81;
    cfg.external_damping_ratio = vec![0.01];
    cfg.amplifier.kind = AmplifierKind::Relay {
        coil: Coil {
            inductance_h: 0.02,
            resistance_ohm: 1.0,
            supply_voltage_v: 150.0,
        },
        dead_zone_a: 0.05,
        hysteresis_a: 0.02,
        micro_steps: 10,
    };
    cfg.amplifier.lag_samples = 2;
    cfg.sensors = ["lower", "upper"]
        .iter()
        .map(|n| {
            let mut s = plant_rigs::ideal_sensor(n);
            s.channel.noise_rms = 1e-7;
            s
        })
        .collect();
    cfg.inner_damping = Some(InnerDampingLaw::Friction {
        chi: 0.03,
        alpha: 1.3,
    });
    cfg.unbalances = vec![AtStation {
        kind: StationKind::Bearing,
        station: "upper".into(),
        element: Unbalance {
            magnitude_kg_m: 1e-3,
            phase_rad: 0.0,
        },
    }];
    cfg.cross_couplings = vec![AtStation {
        kind: StationKind::Bearing,
        station: "lower".into(),
        element: CrossCoupling {
            stiffness_n_per_m: 1e4,
        },
    }];
    cfg.touchdowns = plant_rigs::rsm_touchdowns(&["lower", "upper"]);
    cfg.load_stations = vec![(StationKind::Bearing, "upper".into())];
    cfg.fault_unbalances = vec![AtStation {
        kind: StationKind::Bearing,
        station: "lower".into(),
        element: Unbalance {
            magnitude_kg_m: 2e-3,
            phase_rad: 1.0,
        },
    }];
    let mut plant = Plant::new(&model, &cfg).unwrap();
    let axes = [AxisCommand {
        bias_a: 2.5,
        control_a: 0.3,
    }; 4];
    let input = PlantInput {
        axes: &axes,
        speed_command_rad_s: 150.0,
    };
    for _ in 0..100 {
        plant.step(&input).unwrap();
    }
    counting_alloc::track_this_thread();
    let before = counting_alloc::allocations();
    for _ in 0..10_000 {
        plant.step(&input).unwrap();
    }
    let after = counting_alloc::allocations();
    assert_eq!(after - before, 0, "the plant step allocated");
    assert!(plant.contacts_started() > 0, "touchdown exercised");

    // Every fault at once: coil open, amplifier dead, reduced limit with supply sag, base
    // acceleration, a load, the fault unbalance and a displaced catcher.
    let before = counting_alloc::allocations();
    plant
        .set_axis_fault(
            0,
            AxisFault {
                coil_open: [true, false],
                ..AxisFault::HEALTHY
            },
        )
        .unwrap();
    plant
        .set_axis_fault(
            1,
            AxisFault {
                amplifier_dead: true,
                ..AxisFault::HEALTHY
            },
        )
        .unwrap();
    plant
        .set_axis_fault(
            2,
            AxisFault {
                current_limit_a: Some(2.0),
                supply_scale: 0.6,
                ..AxisFault::HEALTHY
            },
        )
        .unwrap();
    plant.set_base_acceleration(0.5, -1.5).unwrap();
    plant.set_load(0, 200.0, -100.0).unwrap();
    plant.set_fault_unbalance(0, 1.0).unwrap();
    plant.set_touchdown_offset(1, 5e-5, -1e-4).unwrap();
    plant.set_drive_tripped(true);
    assert!(
        plant.set_load(3, 0.0, 0.0).is_err(),
        "errors allocate nothing either"
    );
    for _ in 0..10_000 {
        plant.step(&input).unwrap();
    }
    let after = counting_alloc::allocations();
    assert!(plant.any_fault());
    assert_eq!(
        after - before,
        0,
        "the plant step allocated with faults active"
    );
}
