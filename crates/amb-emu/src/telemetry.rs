//! Telemetry columns: one definition of every column the emulator (`amb-hil run`) and the
//! offline runs (`simulate`, `sweep`, `case-study`) write — its name, unit and value — so the
//! header and the row come from the same match and cannot drift apart. Each producer picks
//! its list ([`emulator_columns`], [`simulation_columns`]) and fills a preallocated row from a
//! [`Sample`] of its state, without allocating. Both CSV writers (the emulator's
//! `crate::runtime::writer`, `simulate`'s `crate::sim::telemetry::CsvWriter`) turn a row into
//! text with [`format_row`], so a value reads the same in either file.

use std::path::{Path, PathBuf};

use amb_core::plant::{AxisCommand, Plant};

use crate::{Error, Result};

/// One telemetry column. Indices: sensor channel `k` = 2·sensor + (0 x, 1 y); AMB axis `a` =
/// 2·bearing + (0 x, 1 y); coil `j` = 2·axis + (0 the + coil, 1 the − coil).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Column {
    /// Simulated time, s.
    Time,
    /// Plant step.
    Step,
    /// Rotor speed, Hz.
    Speed,
    /// Drive speed command, Hz.
    SpeedCommand,
    /// Rotor angle, rad.
    Angle,
    /// The plant's sensor reading (before sensor faults), m.
    Sensor(usize),
    /// The reading sent to the controller (after sensor faults), m.
    Sent(usize),
    /// Commanded control current of an axis, A.
    Command(usize),
    /// Commanded bias of a bearing, A.
    Bias(usize),
    /// Measured control current of an axis, (i₊ − i₋)/2, A.
    Current(usize),
    /// Actual current of a coil, A.
    Coil(usize),
    /// Electromagnet force of an axis, N.
    AmbForce(usize),
    /// Normal force at a touchdown bearing, N.
    ContactNormal(usize),
    /// Friction torque of a touchdown bearing on the rotor about the spin axis, N·m
    /// (negative: it brakes a positive spin).
    ContactTorque(usize),
    /// Energy the touchdown friction took from the spin since the start, J (the plant's
    /// counter, −∫ΣT·Ω dt per substep; while the drive runs it supplies it).
    FrictionWork,
    /// Touchdown contact bits.
    Touchdown,
    /// 1 while the safe state is applied.
    Watchdog,
    /// Supervisor state code.
    Supervisor,
    /// Fault flags sent.
    FaultFlags,
    /// Active faults, bit per fault.
    FaultsActive,
    /// Modal coordinate: index 2·mode + (0 C₁, 1 C₂), m.
    Modal(usize),
}

/// The rig's names the column names use.
#[derive(Debug, Clone)]
pub struct Names {
    /// Sensors, in rig order.
    pub sensors: Vec<String>,
    /// Bearings with AMB axes, in rig order.
    pub bearings: Vec<String>,
}

impl Names {
    fn sensor(&self, k: usize) -> String {
        let s = self.sensors.get(k / 2).map_or("?", String::as_str);
        format!("{s}_{}", if k % 2 == 0 { "x" } else { "y" })
    }

    fn axis(&self, a: usize) -> String {
        let b = self
            .bearings
            .get(a / 2)
            .cloned()
            .unwrap_or_else(|| format!("b{}", a / 2));
        format!("{b}_{}", if a % 2 == 0 { "x" } else { "y" })
    }
}

impl Column {
    /// Name and unit, as the CSV header writes them (`name [unit]`).
    pub fn name_unit(&self, n: &Names) -> (String, &'static str) {
        match *self {
            Column::Time => ("time".into(), "s"),
            Column::Step => ("step".into(), "1"),
            Column::Speed => ("speed".into(), "Hz"),
            Column::SpeedCommand => ("speed_command".into(), "Hz"),
            Column::Angle => ("angle".into(), "rad"),
            Column::Sensor(k) => (format!("sensor_{}", n.sensor(k)), "m"),
            Column::Sent(k) => (format!("sent_{}", n.sensor(k)), "m"),
            Column::Command(a) => (format!("command_{}", n.axis(a)), "A"),
            Column::Bias(b) => (
                format!("bias_{}", n.bearings.get(b).map_or("?", String::as_str)),
                "A",
            ),
            Column::Current(a) => (format!("current_{}", n.axis(a)), "A"),
            Column::Coil(j) => (
                format!(
                    "coil_{}_{}",
                    n.axis(j / 2),
                    if j % 2 == 0 { "plus" } else { "minus" }
                ),
                "A",
            ),
            Column::AmbForce(a) => (format!("amb_force_{}", n.axis(a)), "N"),
            Column::ContactNormal(t) => (format!("touchdown{t}_normal"), "N"),
            Column::ContactTorque(t) => (format!("touchdown{t}_friction_torque"), "N m"),
            Column::FrictionWork => ("friction_work".into(), "J"),
            Column::Touchdown => ("touchdown".into(), "1"),
            Column::Watchdog => ("watchdog".into(), "1"),
            Column::Supervisor => ("supervisor".into(), "1"),
            Column::FaultFlags => ("fault_flags".into(), "1"),
            Column::FaultsActive => ("faults_active".into(), "1"),
            Column::Modal(i) => (format!("c{}_{}", 1 + i % 2, 1 + i / 2), "m"),
        }
    }

    /// Its value in `s`.
    pub fn value(&self, s: &Sample) -> f64 {
        let p = s.plant;
        let out = p.outputs();
        let at = |v: &[f64], i: usize| v.get(i).copied().unwrap_or(0.0);
        match *self {
            Column::Time => p.time_s(),
            Column::Step => p.step_count() as f64,
            Column::Speed => p.speed_rad_s() / std::f64::consts::TAU,
            Column::SpeedCommand => s.speed_command_hz,
            Column::Angle => p.angle_rad(),
            Column::Sensor(k) => out.displacement.get(k).map_or(0.0, |r| r.value),
            Column::Sent(k) => at(s.sent_m, k),
            Column::Command(a) => s.commands.get(a).map_or(0.0, |c| c.control_a),
            Column::Bias(b) => s.commands.get(2 * b).map_or(0.0, |c| c.bias_a),
            Column::Current(a) => at(s.control_current_a, a),
            Column::Coil(j) => p.coil_current_a(j),
            Column::AmbForce(a) => at(&out.amb_force_n, a),
            Column::ContactNormal(t) => out.contact.get(t).map_or(0.0, |c| c.normal_n),
            Column::ContactTorque(t) => out.contact.get(t).map_or(0.0, |c| c.torque_nm),
            Column::FrictionWork => p.spin_friction_work_j(),
            Column::Touchdown => f64::from(s.touchdown_mask),
            Column::Watchdog => f64::from(u8::from(s.safe_state)),
            Column::Supervisor => f64::from(s.supervisor),
            Column::FaultFlags => f64::from(s.fault_flags),
            Column::FaultsActive => f64::from(s.faults_active),
            Column::Modal(i) => {
                let (c1, c2) = p.modal_coordinates();
                at(if i % 2 == 0 { c1 } else { c2 }, i / 2)
            }
        }
    }
}

/// What a row is made of: the plant, and what the producer adds to it.
#[derive(Clone, Copy)]
pub struct Sample<'a> {
    /// The plant after its step.
    pub plant: &'a Plant,
    /// The axis commands applied in the step.
    pub commands: &'a [AxisCommand],
    /// The readings sent to the controller, m (the plant's where nothing changes them).
    pub sent_m: &'a [f64],
    /// Measured control currents per axis, A.
    pub control_current_a: &'a [f64],
    /// Drive speed command, Hz.
    pub speed_command_hz: f64,
    /// Touchdown contact bits.
    pub touchdown_mask: u32,
    /// Whether the safe state is applied.
    pub safe_state: bool,
    /// Supervisor state code.
    pub supervisor: u32,
    /// Fault flags sent.
    pub fault_flags: u32,
    /// Active faults.
    pub faults_active: u32,
}

/// A list of columns with its header.
#[derive(Debug, Clone)]
pub struct Layout {
    /// The columns, in order.
    pub kinds: Vec<Column>,
    /// (name, unit) per column.
    pub columns: Vec<(String, &'static str)>,
}

impl Layout {
    /// The layout of `kinds` with the rig's `names`.
    pub fn new(kinds: Vec<Column>, names: &Names) -> Layout {
        let columns = kinds.iter().map(|c| c.name_unit(names)).collect();
        Layout { kinds, columns }
    }

    /// CSV header: `name [unit]` per column.
    pub fn header(&self) -> String {
        self.columns
            .iter()
            .map(|(n, u)| format!("{n} [{u}]"))
            .collect::<Vec<_>>()
            .join(",")
    }

    /// Fills `row[..len]` from `s`; returns the number of columns written.
    pub fn fill(&self, s: &Sample, row: &mut [f64]) -> usize {
        for (v, c) in row.iter_mut().zip(&self.kinds) {
            *v = c.value(s);
        }
        self.kinds.len().min(row.len())
    }
}

/// The emulator's columns: time, step, speed and its command, every sensor's reading and
/// what was sent, per axis the command and measured current, per bearing the bias, per
/// touchdown bearing the normal force and the friction torque, the friction's work on the
/// spin, and the supervision and fault state.
pub fn emulator_columns(sensors: usize, bearings: usize, touchdowns: usize) -> Vec<Column> {
    let mut c = vec![
        Column::Time,
        Column::Step,
        Column::Speed,
        Column::SpeedCommand,
    ];
    c.extend((0..2 * sensors).map(Column::Sensor));
    c.extend((0..2 * sensors).map(Column::Sent));
    c.extend((0..2 * bearings).map(Column::Command));
    c.extend((0..bearings).map(Column::Bias));
    c.extend((0..2 * bearings).map(Column::Current));
    c.extend((0..touchdowns).map(Column::ContactNormal));
    c.extend((0..touchdowns).map(Column::ContactTorque));
    c.push(Column::FrictionWork);
    c.extend([
        Column::Touchdown,
        Column::Watchdog,
        Column::Supervisor,
        Column::FaultFlags,
        Column::FaultsActive,
    ]);
    c
}

/// An offline run's columns: time, speed, angle, sensor readings, coil currents, AMB forces,
/// touchdown normal forces and (with `modal`) the modal coordinates.
pub fn simulation_columns(
    sensors: usize,
    axes: usize,
    touchdowns: usize,
    modes: usize,
    modal: bool,
) -> Vec<Column> {
    let mut c = vec![Column::Time, Column::Speed, Column::Angle];
    c.extend((0..2 * sensors).map(Column::Sensor));
    c.extend((0..2 * axes).map(Column::Coil));
    c.extend((0..axes).map(Column::AmbForce));
    c.extend((0..touchdowns).map(Column::ContactNormal));
    if modal {
        c.extend((0..2 * modes).map(Column::Modal));
    }
    c
}

/// Appends one CSV line of `values` to `out`: per value the shortest decimal text that reads
/// back to the same `f64` (`zmij`, the formatter serde_json uses: `0.0001`, `1.5e-7`,
/// `1e+16`; `NaN`, `inf`, `-inf` as Rust prints them), comma-separated. The one text of a
/// telemetry value, for the emulator's `telemetry.csv` and `simulate`'s alike; no allocation
/// beyond what `out` needs.
pub fn format_row(values: &[f64], out: &mut Vec<u8>) {
    let mut text = zmij::Buffer::new();
    for (i, v) in values.iter().enumerate() {
        if i > 0 {
            out.push(b',');
        }
        out.extend_from_slice(text.format(*v).as_bytes());
    }
    out.push(b'\n');
}

/// A `telemetry.csv` read whole — the emulator's or `simulate`'s: the column names (header
/// `name [unit]`, units dropped) and every row.
///
/// The one policy for bad values: a file is read whole or refused. Every cell must be a
/// number as [`format_row`] writes it (`NaN` and `inf` included: a diverged run's last row
/// says so) and every row as long as the header; the first that is not names the file and
/// the row.
#[derive(Debug, Clone)]
pub struct Table {
    path: PathBuf,
    /// Column names, in file order.
    pub header: Vec<String>,
    /// The values of each row, in header order.
    pub rows: Vec<Vec<f64>>,
}

impl Table {
    /// Reads and checks `path`.
    pub fn read(path: &Path) -> Result<Table> {
        let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
        let bad = |m: String| Error::Run(format!("{}: {m}", path.display()));
        let mut lines = text.lines();
        let header: Vec<String> = lines
            .next()
            .ok_or_else(|| bad("empty".into()))?
            .split(',')
            .map(|h| h.split(" [").next().unwrap_or(h).to_string())
            .collect();
        let mut rows = Vec::new();
        for (n, line) in lines.enumerate() {
            let v: Vec<f64> = line
                .split(',')
                .map(|x| x.trim().parse::<f64>())
                .collect::<std::result::Result<_, _>>()
                .map_err(|e| bad(format!("row {}: {e}", n + 1)))?;
            if v.len() != header.len() {
                return Err(bad(format!("row {}: {} values", n + 1, v.len())));
            }
            rows.push(v);
        }
        Ok(Table {
            path: path.to_owned(),
            header,
            rows,
        })
    }

    /// Index of column `name`, or the error naming the file and the column.
    pub fn col(&self, name: &str) -> Result<usize> {
        self.header
            .iter()
            .position(|h| h == name)
            .ok_or_else(|| Error::Run(format!("{}: no `{name}` column", self.path.display())))
    }

    /// The values of column `c`, one per row.
    pub fn column(&self, c: usize) -> Vec<f64> {
        self.rows.iter().map(|r| r[c]).collect()
    }

    /// The column names and the columns, each a vector of its values in row order.
    pub fn into_columns(self) -> (Vec<String>, Vec<Vec<f64>>) {
        let cols = (0..self.header.len()).map(|c| self.column(c)).collect();
        (self.header, cols)
    }
}

/// A `telemetry.csv` as column names and columns ([`Table::read`], [`Table::into_columns`]).
pub fn read_columns(path: &Path) -> Result<(Vec<String>, Vec<Vec<f64>>)> {
    Table::read(path).map(Table::into_columns)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_match_the_documented_columns() {
        let n = Names {
            sensors: vec!["lower".into(), "upper".into()],
            bearings: vec!["lower".into(), "upper".into()],
        };
        let h = Layout::new(emulator_columns(2, 2, 2), &n).header();
        assert!(h.starts_with("time [s],step [1],speed [Hz],speed_command [Hz],sensor_lower_x [m]"));
        assert!(h.contains("sent_upper_y [m],command_lower_x [A]"));
        assert!(
            h.contains(
                "current_upper_y [A],touchdown0_normal [N],touchdown1_normal [N],\
                 touchdown0_friction_torque [N m],touchdown1_friction_torque [N m],\
                 friction_work [J],touchdown [1]"
            ),
            "{h}"
        );
        assert!(h.ends_with("supervisor [1],fault_flags [1],faults_active [1]"));
        let h = Layout::new(simulation_columns(2, 4, 2, 3, true), &n).header();
        assert!(
            h.contains("coil_upper_y_minus [A],amb_force_lower_x [N]"),
            "{h}"
        );
        assert!(
            h.ends_with(
                "touchdown1_normal [N],c1_1 [m],c2_1 [m],c1_2 [m],c2_2 [m],c1_3 [m],c2_3 [m]"
            ),
            "{h}"
        );
    }
}
