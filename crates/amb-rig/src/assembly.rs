//! The assembly of a run from a rig: the modal model and the plant in a scenario's initial
//! state, the built-in controller of the rig, and the clearance the ISO zones judge by.

use amb_core::control::{BearingSetup, Controller};
use amb_core::plant::bearing::BearingKind;
use amb_core::plant::{AxisCommand, Plant};
use amb_core::rotor::ModalModel;

use crate::config::Rig;
use crate::scenario::Scenario;
use crate::{Error, Result};

/// The controller of a rig: one axis pair per AMB bearing, each driven by the sensor that
/// serves that bearing.
pub fn controller_of(rig: &Rig) -> Result<Controller> {
    let plant = rig.plant_config()?;
    let config = rig.controller.clone().ok_or_else(|| Error::Config {
        file: rig.path.clone(),
        line: 0,
        key: "controller".into(),
        message: "missing: the built-in controller needs a [controller] section".into(),
    })?;
    let mut setups = Vec::new();
    for (i, b) in plant.bearings.iter().enumerate() {
        if let BearingKind::Amb(magnet) = b.kind {
            let sensor = rig
                .sensors
                .iter()
                .position(|s| s.bearing == i)
                .ok_or_else(|| Error::Config {
                    file: rig.path.clone(),
                    line: 0,
                    key: format!("bearing[{i}]"),
                    message: format!(
                        "AMB `{}` has no [[sensor]] with bearing = \"{}\"",
                        b.name, b.name
                    ),
                })?;
            setups.push(BearingSetup {
                name: b.name.clone(),
                magnet,
                assigned_stiffness_n_per_m: b.assigned_stiffness_n_per_m,
                sensor,
            });
        }
    }
    Ok(Controller::new(
        &config,
        &setups,
        rig.sensors.len(),
        rig.loop_rate_hz,
    )?)
}

/// The modal model and the plant of a run in the scenario's initial state — what the
/// emulator needs, without the built-in controller (the controller under test is on the bus).
pub fn build_plant(rig: &Rig, scenario: &Scenario) -> Result<(ModalModel, Plant)> {
    let model = ModalModel::build(&rig.rotor, rig.modes)?;
    let mut plant_cfg = rig.plant_config()?;
    crate::fault_spec::register(&scenario.faults, &model, &mut plant_cfg)?;
    let mut plant = Plant::new(&model, &plant_cfg)?;
    let n = model.modes();
    let (mut c1, mut c2, mut v1, mut v2) = (vec![0.0; n], vec![0.0; n], vec![0.0; n], vec![0.0; n]);
    if !scenario.levitated {
        // At rest on the touchdown bearings: the static equilibrium with the coils off
        // (`Plant::settle`): a horizontal rotor lies on its catchers under gravity; a
        // vertical one has no radial load and stands centred, its only equilibrium.
        plant.settle(&vec![AxisCommand::default(); plant.axes()])?;
        let (s1, s2) = plant.modal_coordinates();
        c1.copy_from_slice(s1);
        c2.copy_from_slice(s2);
    }
    for m in &scenario.initial_modes {
        if m.mode >= n {
            return Err(Error::Usage(format!(
                "initial mode {} but the rig keeps {n} modes",
                m.mode + 1
            )));
        }
        c1[m.mode] += m.displacement_m.0;
        c2[m.mode] += m.displacement_m.1;
        v1[m.mode] += m.velocity_m_s.0;
        v2[m.mode] += m.velocity_m_s.1;
    }
    plant.set_modal_state(&c1, &c2, &v1, &v2);
    let w0 = 2.0 * std::f64::consts::PI * scenario.speed_hz(0.0);
    plant.set_spin(0.0, w0);
    Ok((model, plant))
}

/// Smallest touchdown clearance of the rig, m (None: no touchdown bearings).
pub fn min_clearance_m(rig: &Rig) -> Result<Option<f64>> {
    Ok(rig
        .plant_config()?
        .touchdowns
        .iter()
        .map(|t| t.element.clearance_m)
        .reduce(f64::min))
}
