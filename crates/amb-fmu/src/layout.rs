//! The variables of the FMU, derived from a rig: names, value references, units, causality,
//! start values. One list serves `modelDescription.xml` ([`crate::package`]) and the
//! instance's dispatch of `fmi3Get*`/`fmi3Set*` ([`crate::instance`]), so the two cannot
//! disagree. Value references are the indices into [`Layout::variables`].

use amb_core::plant::bearing::BearingKind;
use amb_core::plant::inner_damping::InnerDampingLaw;
use amb_rig::config::Rig;

/// The FMI type of a variable.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Type {
    /// `Float64`.
    Float64,
    /// `UInt64`.
    UInt64,
    /// `Boolean`.
    Boolean,
}

/// FMI causality.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Causality {
    /// The independent variable (time).
    Independent,
    /// Fixed at instantiation (`variability="fixed"`).
    Parameter,
    /// Set by the importer before each `fmi3DoStep`.
    Input,
    /// Computed by the FMU.
    Output,
}

/// What a variable is, for the instance's dispatch (indices are the plant's).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Slot {
    /// Simulated time, s.
    Time,
    /// Seed of the sensor-noise generator (`[model] seed`).
    Seed,
    /// Sensor noise on (the rig's) or off (every channel's noise 0).
    SensorNoise,
    /// Start levitated and centred (true) or at rest on the catchers (false).
    Levitated,
    /// Spin speed at t = 0, Hz.
    InitialSpeed,
    /// The amplitude-independent inner damping's logarithmic decrement, every mode alike.
    LogDecrement,
    /// Control-current command of AMB axis `a` (bearing-major, x then y), A.
    Command(usize),
    /// Bias current of AMB bearing `b` (both axes), A.
    Bias(usize),
    /// Drive speed command, Hz.
    SpeedCommand,
    /// Drive enable (off: the drive's command is 0 Hz).
    DriveEnable,
    /// Displacement reading `k` (sensor k/2, x for even k), m, before CAN quantisation.
    Sensor(usize),
    /// Coil current `j` (axis j/2, + coil for even j), A.
    Coil(usize),
    /// Electromagnet force of AMB axis `a` on the rotor, N.
    AmbForce(usize),
    /// Spin speed, Hz.
    Speed,
    /// Spin angle, rad.
    Angle,
    /// Touchdown bearing `t` in contact.
    Contact(usize),
    /// Contact force of touchdown bearing `t` along x, N.
    ContactFx(usize),
    /// Contact force of touchdown bearing `t` along y, N.
    ContactFy(usize),
    /// Normal contact force of touchdown bearing `t`, N.
    ContactNormal(usize),
}

/// One variable.
#[derive(Debug, Clone, PartialEq)]
pub struct Variable {
    /// FMI name.
    pub name: String,
    /// What it is.
    pub slot: Slot,
    /// FMI type.
    pub ty: Type,
    /// Causality.
    pub causality: Causality,
    /// Unit (one of [`UNITS`]) or none.
    pub unit: Option<&'static str>,
    /// Start value (parameters and inputs), as the XML writes it.
    pub start: Option<String>,
    /// Description.
    pub description: String,
}

/// The units the variables use, with their SI base-unit exponents as FMI writes them.
pub const UNITS: &[(&str, &str)] = &[
    ("s", r#"s="1""#),
    ("m", r#"m="1""#),
    ("A", r#"A="1""#),
    ("N", r#"kg="1" m="1" s="-2""#),
    ("Hz", r#"s="-1""#),
    ("rad", r#"rad="1""#),
];

/// The variables of a rig's FMU and the plant facts the instance checks against.
#[derive(Debug, Clone)]
pub struct Layout {
    /// Every variable; the value reference of `variables[i]` is `i`.
    pub variables: Vec<Variable>,
    /// Plant step = the rig's loop period, s.
    pub step_s: f64,
    /// AMB axes (two per AMB bearing).
    pub axes: usize,
    /// Nominal bias per AMB bearing, A.
    pub nominal_bias_a: Vec<f64>,
    /// Radial clearance of each touchdown bearing, m: a penetration beyond it is an overload.
    pub clearance_m: Vec<f64>,
    /// The rig's seed.
    pub seed: u64,
    /// The rig's decrement of the amplitude-independent inner damping (first mode's), if
    /// the rig's law is that one or absent (then 0).
    pub log_decrement: Option<f64>,
}

impl Layout {
    /// The layout of `rig`; an error when the rig lacks what its plant needs.
    pub fn of(rig: &Rig) -> amb_rig::Result<Layout> {
        let plant = rig.plant_config()?;
        let mut v = Vec::new();
        let mut add = |name: String,
                       slot,
                       ty,
                       causality,
                       unit: Option<&'static str>,
                       start: Option<String>,
                       description: String| {
            v.push(Variable {
                name,
                slot,
                ty,
                causality,
                unit,
                start,
                description,
            })
        };
        use Causality::*;
        use Type::*;
        add(
            "time".into(),
            Slot::Time,
            Float64,
            Independent,
            Some("s"),
            None,
            "simulated time".into(),
        );
        add(
            "seed".into(),
            Slot::Seed,
            UInt64,
            Parameter,
            None,
            Some(plant.seed.to_string()),
            "seed of the sensor-noise generator (the rig's [model] seed)".into(),
        );
        add(
            "sensor_noise".into(),
            Slot::SensorNoise,
            Boolean,
            Parameter,
            None,
            Some("true".into()),
            "sensor noise as the rig gives it (false: every channel noise-free)".into(),
        );
        add(
            "levitated".into(),
            Slot::Levitated,
            Boolean,
            Parameter,
            None,
            Some("true".into()),
            "start levitated and centred (false: at rest on the touchdown bearings)".into(),
        );
        add(
            "initial_speed".into(),
            Slot::InitialSpeed,
            Float64,
            Parameter,
            Some("Hz"),
            Some(fmt_f64(0.0)),
            "spin speed at t = 0".into(),
        );
        let log_decrement = match &plant.inner_damping {
            None => Some(0.0),
            Some(InnerDampingLaw::LogDecrement(d)) => Some(d.first().copied().unwrap_or(0.0)),
            Some(InnerDampingLaw::Friction { .. }) => None,
        };
        if let Some(d) = log_decrement {
            add(
                "inner_damping.log_decrement".into(),
                Slot::LogDecrement,
                Float64,
                Parameter,
                None,
                Some(fmt_f64(d)),
                "logarithmic decrement of the amplitude-independent inner damping, every \
                 mode alike (set: replaces the rig's [inner_damping] log_decrement)"
                    .into(),
            );
        }
        let mut amb = Vec::new();
        let mut nominal_bias_a = Vec::new();
        for b in &plant.bearings {
            if let BearingKind::Amb(magnet) = b.kind {
                amb.push(b.name.clone());
                nominal_bias_a.push(magnet.bias_current_a);
            }
        }
        const DIRS: [&str; 2] = ["x", "y"];
        for (b, name) in amb.iter().enumerate() {
            for (d, dir) in DIRS.iter().enumerate() {
                add(
                    format!("coil.{name}.{dir}.command"),
                    Slot::Command(2 * b + d),
                    Float64,
                    Input,
                    Some("A"),
                    Some(fmt_f64(0.0)),
                    format!(
                        "control current i_c of AMB {name}, {dir} axis: + coil i0 + i_c, \
                         - coil i0 - i_c"
                    ),
                );
            }
        }
        for (b, name) in amb.iter().enumerate() {
            add(
                format!("coil.{name}.bias"),
                Slot::Bias(b),
                Float64,
                Input,
                Some("A"),
                Some(fmt_f64(nominal_bias_a[b])),
                format!("bias current i0 of both coils of both axes of AMB {name}"),
            );
        }
        add(
            "drive.speed_command".into(),
            Slot::SpeedCommand,
            Float64,
            Input,
            Some("Hz"),
            Some(fmt_f64(0.0)),
            "drive speed command; the drive follows it at the rig's [drive] acceleration".into(),
        );
        add(
            "drive.enable".into(),
            Slot::DriveEnable,
            Boolean,
            Input,
            None,
            Some("true".into()),
            "drive enable (false: the drive's command is 0 Hz)".into(),
        );
        for (s, sensor) in plant.sensors.iter().enumerate() {
            for (d, dir) in DIRS.iter().enumerate() {
                add(
                    format!("sensor.{}.{dir}", sensor.name),
                    Slot::Sensor(2 * s + d),
                    Float64,
                    Output,
                    Some("m"),
                    None,
                    format!(
                        "displacement reading of sensor {}, {dir} (noise and ADC \
                         resolution included, before CAN quantisation)",
                        sensor.name
                    ),
                );
            }
        }
        for (b, name) in amb.iter().enumerate() {
            for (d, dir) in DIRS.iter().enumerate() {
                for (c, coil) in ["plus", "minus"].iter().enumerate() {
                    add(
                        format!("coil.{name}.{dir}.{coil}_current"),
                        Slot::Coil(2 * (2 * b + d) + c),
                        Float64,
                        Output,
                        Some("A"),
                        None,
                        format!("current of the {coil} coil of AMB {name}, {dir} axis"),
                    );
                }
            }
        }
        for (b, name) in amb.iter().enumerate() {
            for (d, dir) in DIRS.iter().enumerate() {
                add(
                    format!("amb.{name}.{dir}.force"),
                    Slot::AmbForce(2 * b + d),
                    Float64,
                    Output,
                    Some("N"),
                    None,
                    format!("electromagnet force of AMB {name} on the rotor along {dir}"),
                );
            }
        }
        add(
            "rotor.speed".into(),
            Slot::Speed,
            Float64,
            Output,
            Some("Hz"),
            None,
            "spin speed".into(),
        );
        add(
            "rotor.angle".into(),
            Slot::Angle,
            Float64,
            Output,
            Some("rad"),
            None,
            "spin angle".into(),
        );
        for (t, td) in plant.touchdowns.iter().enumerate() {
            let name = &td.station;
            add(
                format!("touchdown.{name}.contact"),
                Slot::Contact(t),
                Boolean,
                Output,
                None,
                None,
                format!("the rotor touches the catcher at {name}"),
            );
            for (slot, what, desc) in [
                (
                    Slot::ContactFx(t),
                    "force_x",
                    "contact force on the rotor along x",
                ),
                (
                    Slot::ContactFy(t),
                    "force_y",
                    "contact force on the rotor along y",
                ),
                (
                    Slot::ContactNormal(t),
                    "normal_force",
                    "normal contact force",
                ),
            ] {
                add(
                    format!("touchdown.{name}.{what}"),
                    slot,
                    Float64,
                    Output,
                    Some("N"),
                    None,
                    format!("{desc} at the catcher at {name}"),
                );
            }
        }
        Ok(Layout {
            variables: v,
            step_s: 1.0 / plant.rate_hz,
            axes: 2 * amb.len(),
            nominal_bias_a,
            clearance_m: plant
                .touchdowns
                .iter()
                .map(|t| t.element.clearance_m)
                .collect(),
            seed: plant.seed,
            log_decrement,
        })
    }
}

/// A float as FMI's XML writes it: the shortest text that reads back to the same bits.
pub fn fmt_f64(x: f64) -> String {
    // `{:?}` is Rust's shortest round-trip form (`0.0`, `3.0`, `1e-7`), which xs:double reads.
    format!("{x:?}")
}
