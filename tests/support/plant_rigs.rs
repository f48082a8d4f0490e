//! Plant configurations shared by the physics tests: a uniform shaft (analytic-friendly) and
//! the RSM rig, on linear supports or AMBs.
#![allow(dead_code)]

use amb_core::control::BearingSetup;
use amb_core::plant::amb::Electromagnet;
use amb_core::plant::amplifier::{AmplifierConfig, AmplifierKind, Coil};
use amb_core::plant::bearing::{BearingConfig, BearingKind};
use amb_core::plant::sensor::Channel;
use amb_core::plant::station::StationShape;
use amb_core::plant::touchdown::TouchdownParams;
use amb_core::plant::{AtStation, DriveConfig, PlantConfig, SensorConfig};
use amb_core::rotor::{
    Joint, Material, ModalModel, Orientation, RotorSpec, Segment, StationKind, StationSpec, Support,
};
use amb_rig::config::Rig;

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

/// Linear bearings of zero stiffness and damping at `names`, each with the `assigned`
/// stiffness of the basis: the assigned springs are taken out again, so nothing holds the
/// rotor (a free rotor).
pub fn free_bearings(names: &[&str], assigned: f64) -> Vec<BearingConfig> {
    names
        .iter()
        .map(|n| BearingConfig {
            name: n.to_string(),
            assigned_stiffness_n_per_m: assigned,
            kind: BearingKind::Linear {
                stiffness_n_per_m: 0.0,
                damping_n_s_per_m: 0.0,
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
        load_stations: vec![],
        fault_unbalances: vec![],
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

/// RSM-like electromagnet pair (one per AMB axis), chosen for the closed-loop tests; the rig
/// file has no AMB section yet.
///
/// Gap g₀ = 0.5 mm, bias i₀ = 3 A, coil limit 8 A, k = 5·10⁻⁵ N·m²/A² (μ₀N²A·cos α/4 with
/// e.g. N = 300 turns, A = 20 cm², α = 22.5°: 5.2·10⁻⁵). Then
/// * k_i = 4k·i₀/g₀² = 4·5e-5·3/2.5e-7 = 2400 N/A,
/// * k_s = 4k·i₀²/g₀³ = 4·5e-5·9/1.25e-10 = 1.44·10⁷ N/m,
/// * force at i_c = i₀ (one coil at 2i₀, the other off) = k_s·g₀ = 7.2 kN, and with one coil
///   at 8 A: k·(8/g₀)² = 12.8 kN,
///
/// against a 639 kg rotor (6.27 kN weight, ≈ 3.1 kN per bearing when horizontal: ≈ 1.3 A of
/// control current) and an assigned stiffness of 6.4–9.4·10⁵ N/m (linear law: K_p-equivalent
/// (k_a + k_s)/k_i ≈ 6.3–6.4 A/mm).
pub fn rsm_magnet() -> Electromagnet {
    Electromagnet {
        force_constant_n_m2_per_a2: 5e-5,
        gap_m: 5e-4,
        bias_current_a: 3.0,
        max_current_a: 8.0,
    }
}

/// Coil and supply of the RSM amplifiers in the closed-loop tests (as the amplifier unit
/// tests): 20 mH, 1 Ω, 150 V (slew ≤ 7500 A/s).
pub const RSM_COIL: Coil = Coil {
    inductance_h: 0.02,
    resistance_ohm: 1.0,
    supply_voltage_v: 150.0,
};

/// The RSM rig of `hil/rsm.toml`, optionally turned horizontal and with the sensors moved to
/// the bearing positions (collocated).
pub fn rsm_rig(horizontal: bool, collocated: bool) -> Rig {
    let mut rig = Rig::load("hil/rsm.toml".as_ref()).unwrap();
    if horizontal {
        rig.rotor.orientation = Orientation::Horizontal;
    }
    if collocated {
        for s in &mut rig.sensors {
            s.position_m = rig.bearings[s.bearing].position_m;
        }
        for st in &mut rig.rotor.stations {
            if st.kind == StationKind::Sensor {
                let s = rig.sensors.iter().find(|s| s.name == st.name).unwrap();
                st.position_m = s.position_m;
            }
        }
    }
    rig
}

/// AMB bearings of a rig, all with the same electromagnet.
pub fn amb_bearings(rig: &Rig, magnet: Electromagnet) -> Vec<BearingConfig> {
    rig.bearings
        .iter()
        .map(|b| BearingConfig {
            name: b.name.clone(),
            assigned_stiffness_n_per_m: b.assigned_stiffness_n_per_m,
            kind: BearingKind::Amb(magnet),
        })
        .collect()
}

/// The controller's view of a rig's bearings: each driven by the first sensor that names it.
pub fn bearing_setups(rig: &Rig, magnet: Electromagnet) -> Vec<BearingSetup> {
    rig.bearings
        .iter()
        .enumerate()
        .map(|(i, b)| BearingSetup {
            name: b.name.clone(),
            magnet,
            assigned_stiffness_n_per_m: b.assigned_stiffness_n_per_m,
            sensor: rig.sensors.iter().position(|s| s.bearing == i).unwrap(),
        })
        .collect()
}

/// Ideal sensors for every sensor of a rig.
pub fn rig_sensors(rig: &Rig) -> Vec<SensorConfig> {
    rig.sensors.iter().map(|s| ideal_sensor(&s.name)).collect()
}

/// Touchdown bearings at the named bearing stations, as in the plant's touchdown test: 0.25 mm
/// clearance (half the AMB gap), 2·10⁸ N/m, 2·10⁵ N·s/m, μ = 0.1, 90 mm journal radius.
pub fn rsm_touchdowns(bearings: &[&str]) -> Vec<AtStation<TouchdownParams>> {
    bearings
        .iter()
        .map(|n| AtStation {
            kind: StationKind::Bearing,
            station: n.to_string(),
            element: TouchdownParams {
                clearance_m: 2.5e-4,
                contact_stiffness_n_per_m: 2e8,
                contact_damping_n_s_per_m: 2e5,
                friction_coefficient: 0.1,
                journal_radius_m: 0.09,
            },
        })
        .collect()
}

/// A short, stiff steel rotor (0.5 m, 100 mm, 10 Timoshenko elements, ≈ 30.8 kg) on two soft
/// supports `a` (z = 0.05 m) and `b` (z = 0.45 m) of assigned stiffness `assigned` each:
/// symmetric, so translation and tilt decouple, and with `assigned` ≪ the shaft's bending
/// stiffness (≈ 10⁸ N/m) its two lowest modes are rigid-body ones. Stations: `c` (force, at
/// the centre, 0.25 m), `off` (force, 0.1 m), `s` (sensor, 0.25 m). `modes` up to 22 (the
/// full basis: 11 nodes × (w, β)).
pub fn short_rotor(modes: usize, assigned: f64) -> ModalModel {
    let spec = RotorSpec {
        orientation: Orientation::Horizontal,
        segments: vec![Segment {
            length_m: 0.5,
            outer_diameter_m: 0.1,
            inner_diameter_m: 0.0,
            elements: 10,
            material: Material::STEEL,
            joint: Joint::Rigid,
        }],
        disks: vec![],
        supports: ["a", "b"]
            .iter()
            .zip([0.05, 0.45])
            .map(|(n, z)| Support {
                name: n.to_string(),
                position_m: z,
                assigned_stiffness_n_per_m: assigned,
            })
            .collect(),
        stations: [
            ("c", StationKind::Force, 0.25),
            ("off", StationKind::Force, 0.1),
            ("s", StationKind::Sensor, 0.25),
        ]
        .iter()
        .map(|&(name, kind, z)| StationSpec {
            name: name.into(),
            kind,
            position_m: z,
        })
        .collect(),
    };
    ModalModel::build(&spec, modes).unwrap()
}

/// Mode values of a station of a model (panics if missing: test rigs only).
pub fn shape(model: &ModalModel, kind: StationKind, name: &str) -> StationShape {
    StationShape::new(model.station(kind, name).unwrap().shape.as_slice())
}
