//! Offline simulation: the plant and the built-in controller in one process, as fast as the
//! machine allows, driven by a scenario. The same `Controller` runs in the simulated
//! controller peer over CAN, so offline and HIL runs differ only by the bus.
//!
//! Order of one sample k (the controller's computation delay lives inside `Controller`):
//! sensor readings of step k−1 → controller → axis commands → plant step k (drive follows the
//! scenario's speed command).

pub mod analysis;
pub mod scenario;
pub mod sweep;
pub mod telemetry;

use crate::config::Rig;
use crate::control::{BearingSetup, Controller, LiftOff};
use crate::plant::bearing::BearingKind;
use crate::plant::{AxisCommand, Plant, PlantFault, PlantInput};
use crate::rotor::ModalModel;
use crate::{Error, Result};
pub use scenario::Scenario;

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

/// Rotor, bearings and controller of one offline run.
pub struct Simulation {
    /// The modal model (stations, frequencies).
    pub model: ModalModel,
    /// The plant.
    pub plant: Plant,
    /// The built-in controller.
    pub controller: Controller,
    scenario: Scenario,
    lift_off: Option<LiftOff>,
    measured: Box<[f64]>,
    commands: Box<[AxisCommand]>,
    total_steps: u64,
}

/// The modal model and the plant of a run in the scenario's initial state — what the
/// emulator needs, without the built-in controller (the controller under test is on the bus).
pub fn build_plant(rig: &Rig, scenario: &Scenario) -> Result<(ModalModel, Plant)> {
    let model = ModalModel::build(&rig.rotor, rig.modes)?;
    let mut plant_cfg = rig.plant_config()?;
    crate::faults::register(&scenario.faults, &model, &mut plant_cfg)?;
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

impl Simulation {
    /// Builds the run: modal model, plant, controller, initial state of the scenario.
    pub fn new(rig: &Rig, scenario: &Scenario) -> Result<Simulation> {
        let (model, plant) = build_plant(rig, scenario)?;
        let mut controller = controller_of(rig)?;
        let lift_off = (!scenario.levitated).then(|| {
            LiftOff::start(
                rig.controller.as_ref().map_or(1.0, |c| c.lift_off_ramp_s),
                &mut controller,
            )
        });
        let total_steps = (scenario.duration_s * rig.loop_rate_hz).round() as u64;
        Ok(Simulation {
            measured: vec![0.0; 2 * rig.sensors.len()].into_boxed_slice(),
            commands: vec![AxisCommand::default(); plant.axes()].into_boxed_slice(),
            model,
            plant,
            controller,
            scenario: scenario.clone(),
            lift_off,
            total_steps,
        })
    }

    /// Steps of the whole scenario.
    pub fn total_steps(&self) -> u64 {
        self.total_steps
    }

    /// The scenario.
    pub fn scenario(&self) -> &Scenario {
        &self.scenario
    }

    /// Last axis commands sent to the plant.
    pub fn commands(&self) -> &[AxisCommand] {
        &self.commands
    }

    /// One sample: controller on the last readings, then one plant step. Allocation-free.
    pub fn step(&mut self) -> Result<(), PlantFault> {
        for (m, r) in self
            .measured
            .iter_mut()
            .zip(self.plant.outputs().displacement.iter())
        {
            *m = r.value;
        }
        if let Some(l) = &mut self.lift_off {
            l.advance(&mut self.controller);
        }
        self.controller.update(&self.measured, &mut self.commands);
        let t = self.plant.time_s() + self.plant.step_s();
        let speed = 2.0 * std::f64::consts::PI * self.scenario.speed_hz(t);
        self.plant.step(&PlantInput {
            axes: &self.commands,
            speed_command_rad_s: speed,
        })
    }
}
