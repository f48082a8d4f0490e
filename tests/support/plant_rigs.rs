//! Plant configurations shared by the physics tests: a uniform shaft (analytic-friendly) and
//! the RSM rig, on linear supports or AMBs.
#![allow(dead_code)]

use amb_hil::plant::amplifier::{AmplifierConfig, AmplifierKind};
use amb_hil::plant::bearing::{BearingConfig, BearingKind};
use amb_hil::plant::sensor::Channel;
use amb_hil::plant::{DriveConfig, PlantConfig, SensorConfig};
use amb_hil::rotor::{
    Joint, Material, ModalModel, Orientation, RotorSpec, Segment, StationKind, StationSpec, Support,
};

/// A 1.2 m, 60 mm steel shaft on stiff supports near its ends (first mode: first bending),
/// with a force station `mid` at mid-span and a sensor `s` at 0.3 m.
pub fn uniform_shaft(modes: usize) -> ModalModel {
    let spec = RotorSpec {
        orientation: Orientation::Horizontal,
        segments: vec![Segment {
            length_m: 1.2,
            outer_diameter_m: 0.06,
            inner_diameter_m: 0.0,
            elements: 24,
            material: Material::STEEL,
            joint: Joint::Rigid,
        }],
        disks: vec![],
        supports: ["a", "b"]
            .iter()
            .zip([0.1, 1.1])
            .map(|(n, z)| Support {
                name: n.to_string(),
                position_m: z,
                assigned_stiffness_n_per_m: 5e8,
            })
            .collect(),
        stations: vec![
            StationSpec {
                name: "mid".into(),
                kind: StationKind::Force,
                position_m: 0.6,
            },
            StationSpec {
                name: "s".into(),
                kind: StationKind::Sensor,
                position_m: 0.3,
            },
        ],
    };
    ModalModel::build(&spec, modes).unwrap()
}

/// Ideal amplifier, no lag, no dead zone.
pub fn ideal_amplifier() -> AmplifierConfig {
    AmplifierConfig {
        kind: AmplifierKind::Ideal,
        lag_samples: 0,
        input_dead_zone_a: 0.0,
        max_current_a: 20.0,
    }
}

/// Linear bearings with stiffness equal to the assigned one (so the plant's supports are
/// exactly those of the basis) and damping `c`.
pub fn linear_bearings(
    model: &ModalModel,
    names: &[&str],
    assigned: &[f64],
    c: f64,
) -> Vec<BearingConfig> {
    let _ = model;
    names
        .iter()
        .zip(assigned)
        .map(|(n, &k)| BearingConfig {
            name: n.to_string(),
            assigned_stiffness_n_per_m: k,
            kind: BearingKind::Linear {
                stiffness_n_per_m: k,
                damping_n_s_per_m: c,
            },
        })
        .collect()
}

/// A plant configuration with only the bearings given: no gravity, no damping, no sensors'
/// noise; elements are added by each test.
pub fn bare_config(rate_hz: f64, bearings: Vec<BearingConfig>) -> PlantConfig {
    PlantConfig {
        rate_hz,
        substeps: 1,
        bearings,
        amplifier: ideal_amplifier(),
        sensors: vec![],
        current_sensor: Channel::ideal(1e-6, 100.0),
        unbalances: vec![],
        touchdowns: vec![],
        cross_couplings: vec![],
        inner_damping: None,
        external_damping_ratio: vec![],
        gravity_m_s2: 0.0,
        drive: DriveConfig {
            max_acceleration_rad_s2: 1e9,
        },
        seed: 1,
    }
}

/// A sensor config with an ideal 1 nm channel.
pub fn ideal_sensor(name: &str) -> SensorConfig {
    SensorConfig {
        name: name.into(),
        channel: Channel::ideal(1e-9, 1e-2),
    }
}
