//! Offline simulation: the plant and the built-in controller in one process, as fast as the
//! machine allows, driven by a scenario. The same `Controller` runs in the simulated
//! controller peer over CAN, so offline and HIL runs differ only by the bus.
//!
//! Order of one sample k (the controller's computation delay lives inside `Controller`):
//! sensor readings of step k−1 → controller → axis commands → plant step k (drive follows the
//! scenario's speed command).

pub mod analysis;
pub mod run;
pub mod sweep;
pub mod telemetry;

use crate::Result;
use amb_core::control::{Controller, LiftOff};
use amb_core::plant::{AxisCommand, Plant, PlantFault, PlantInput};
use amb_core::rotor::ModalModel;
use amb_rig::assembly::{build_plant, controller_of};
use amb_rig::config::Rig;
use amb_rig::scenario::Scenario;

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
