//! The telemetry of an offline run: the columns of [`crate::telemetry::simulation_columns`]
//! (names, units and values from the one definition in `src/telemetry.rs`) filled from the
//! running simulation into a preallocated row.

use super::Simulation;
use crate::rotor::StationKind;
use crate::telemetry::{simulation_columns, Names, Sample};

/// Names and units of the telemetry columns of a simulation.
#[derive(Debug, Clone)]
pub struct Layout {
    inner: crate::telemetry::Layout,
    /// (name, unit) per column.
    pub columns: Vec<(String, &'static str)>,
}

impl Layout {
    /// The layout for `sim`; `modal` adds C₁, C₂ of every mode.
    pub fn new(sim: &Simulation, modal: bool) -> Layout {
        let names = |k| {
            sim.model
                .stations_of(k)
                .map(|s| s.name.clone())
                .collect::<Vec<_>>()
        };
        let names = Names {
            sensors: names(StationKind::Sensor),
            bearings: names(StationKind::Bearing),
        };
        let kinds = simulation_columns(
            names.sensors.len(),
            sim.plant.axes(),
            sim.plant.outputs().contact.len(),
            sim.model.modes(),
            modal,
        );
        let inner = crate::telemetry::Layout::new(kinds, &names);
        Layout {
            columns: inner.columns.clone(),
            inner,
        }
    }

    /// CSV header: `name [unit]` per column.
    pub fn header(&self) -> String {
        self.inner.header()
    }

    /// Fills `row` (length = columns) from the simulation's current state.
    pub fn fill(&self, sim: &Simulation, row: &mut [f64]) {
        let s = Sample {
            plant: &sim.plant,
            commands: sim.commands(),
            sent_m: &[],
            control_current_a: &[],
            speed_command_hz: 0.0,
            touchdown_mask: 0,
            safe_state: false,
            supervisor: 0,
            fault_flags: 0,
            faults_active: 0,
        };
        self.inner.fill(&s, row);
    }
}
