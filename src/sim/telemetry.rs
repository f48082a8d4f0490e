//! Telemetry rows: the column layout (name and unit of each) and the filling of one row from
//! the running simulation, into a preallocated buffer.

use super::Simulation;
use crate::rotor::StationKind;

/// Names and units of the telemetry columns of a simulation.
#[derive(Debug, Clone)]
pub struct Layout {
    /// (name, unit) per column.
    pub columns: Vec<(String, &'static str)>,
    sensors: usize,
    axes: usize,
    touchdowns: usize,
    modes: usize,
    modal: bool,
}

impl Layout {
    /// The layout for `sim`; `modal` adds C₁, C₂ of every mode.
    pub fn new(sim: &Simulation, modal: bool) -> Layout {
        let mut columns: Vec<(String, &'static str)> = vec![
            ("time".into(), "s"),
            ("speed".into(), "Hz"),
            ("angle".into(), "rad"),
        ];
        let sensors: Vec<String> = sim
            .model
            .stations_of(StationKind::Sensor)
            .map(|s| s.name.clone())
            .collect();
        for s in &sensors {
            columns.push((format!("sensor_{s}_x"), "m"));
            columns.push((format!("sensor_{s}_y"), "m"));
        }
        let axes = sim.plant.axes();
        let bearings: Vec<String> = sim
            .model
            .stations_of(StationKind::Bearing)
            .map(|s| s.name.clone())
            .collect();
        let axis_name = |a: usize| {
            let b = bearings
                .get(a / 2)
                .cloned()
                .unwrap_or_else(|| format!("b{}", a / 2));
            format!("{b}_{}", if a % 2 == 0 { "x" } else { "y" })
        };
        for a in 0..axes {
            columns.push((format!("coil_{}_plus", axis_name(a)), "A"));
            columns.push((format!("coil_{}_minus", axis_name(a)), "A"));
        }
        for a in 0..axes {
            columns.push((format!("amb_force_{}", axis_name(a)), "N"));
        }
        let touchdowns = sim.plant.outputs().contact.len();
        for t in 0..touchdowns {
            columns.push((format!("touchdown{t}_normal"), "N"));
        }
        let modes = sim.model.modes();
        if modal {
            for k in 1..=modes {
                columns.push((format!("c1_{k}"), "m"));
                columns.push((format!("c2_{k}"), "m"));
            }
        }
        Layout {
            columns,
            sensors: sensors.len(),
            axes,
            touchdowns,
            modes,
            modal,
        }
    }

    /// CSV header: `name [unit]` per column.
    pub fn header(&self) -> String {
        self.columns
            .iter()
            .map(|(n, u)| format!("{n} [{u}]"))
            .collect::<Vec<_>>()
            .join(",")
    }

    /// Fills `row` (length = columns) from the simulation's current state.
    pub fn fill(&self, sim: &Simulation, row: &mut [f64]) {
        let p = &sim.plant;
        let out = p.outputs();
        let mut i = 0;
        let mut push = |v: f64| {
            row[i] = v;
            i += 1;
        };
        push(p.time_s());
        push(p.speed_rad_s() / std::f64::consts::TAU);
        push(p.angle_rad());
        for r in out.displacement.iter().take(2 * self.sensors) {
            push(r.value);
        }
        for c in p.coil_currents().take(2 * self.axes) {
            push(c);
        }
        for f in out.amb_force_n.iter().take(self.axes) {
            push(*f);
        }
        for c in out.contact.iter().take(self.touchdowns) {
            push(c.normal_n);
        }
        if self.modal {
            let (c1, c2) = p.modal_coordinates();
            for k in 0..self.modes {
                push(c1[k]);
                push(c2[k]);
            }
        }
    }
}
