//! The rig's CAN mapping: model quantities (SI inside) ↔ DBC signals, validated once at
//! start-up and compiled into fixed per-message plans for the real-time loop.
//!
//! * [`Quantity`] names what the model exchanges (`sensor.upper.x`, `coil.lower.y.command`, …);
//!   [`Mapping::build`] checks a list of `quantity = "MESSAGE.SIGNAL"` requests against a
//!   [`Database`]: the signal exists, is not multiplexed, its unit converts to the quantity's
//!   dimension, the direction matches the DBC sender, and every quantity the loop needs is
//!   mapped.
//! * **Special signals** are found by name in every mapped message: `Counter` (rolling
//!   counter), `Crc` (CRC-8 SAE J1850 over the bytes before it; must be the last byte) and
//!   `EchoCounter` (the controller's echo of our loop counter). A rig overrides this per signal
//!   with a [`RoleRequest`] (`counter`, `crc`, `echo_counter`, `none`).
//! * Sent rolling counters: in loop messages (no `GenMsgCycleTime`) the low bits of the plant
//!   step (all loop frames of one period carry the same value, as the DBC comments say); in
//!   cyclic messages a per-message frame count.
//! * [`TxSet::encode`] and [`RxSet::accept`] run per period: no allocation, no string or hash
//!   look-up; each signal carries a precomputed slot (which field of [`EmulatorValues`] /
//!   [`ControllerCommands`]) and a unit scale.

use std::f64::consts::TAU;

use super::candump::Frame;
use super::codec::{decode_raw, encode_raw, MessagePlan};
use super::crc;
use super::dbc::{ByteOrder, Database, Message, MuxRole, Signal, ValueType};
use crate::plant::sensor::Reading;

/// Physical dimension of a quantity (what unit strings it accepts).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Dimension {
    /// Metres: `m`, `mm`, `um` / `µm`.
    Length,
    /// Amperes: `A`, `mA`.
    Current,
    /// Rotation frequency in Hz: `Hz`, `rpm`, `rad/s`.
    Frequency,
    /// Radians: `rad`, `deg`.
    Angle,
    /// A count, flag set or state: any unit, raw value.
    None,
}

/// SI value per unit of `unit` for a quantity of `dim` (multiply a signal value by it to get
/// SI); `None` when the unit is unknown for that dimension.
pub fn unit_scale(unit: &str, dim: Dimension) -> Option<f64> {
    let u = unit.trim();
    match dim {
        Dimension::Length => match u {
            "m" => Some(1.0),
            "mm" => Some(1e-3),
            "um" | "µm" | "μm" => Some(1e-6),
            _ => None,
        },
        Dimension::Current => match u {
            "A" => Some(1.0),
            "mA" => Some(1e-3),
            _ => None,
        },
        Dimension::Frequency => match u {
            "Hz" => Some(1.0),
            "rpm" => Some(1.0 / 60.0),
            "rad/s" => Some(1.0 / TAU),
            _ => None,
        },
        Dimension::Angle => match u {
            "rad" => Some(1.0),
            "deg" => Some(std::f64::consts::PI / 180.0),
            _ => None,
        },
        Dimension::None => Some(1.0),
    }
}

/// Which way a quantity travels.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Direction {
    /// Emulator → controller (we send it).
    Tx,
    /// Controller → emulator (we receive it).
    Rx,
}

/// A model quantity that can be mapped to a DBC signal. Indices refer to the rig: sensors and
/// bearings in file order; AMB axis `2·bearing + (0 for x, 1 for y)`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Quantity {
    /// `sensor.<s>.x`: displacement reading, m.
    SensorX(usize),
    /// `sensor.<s>.y`: displacement reading, m.
    SensorY(usize),
    /// `coil.<b>.x|y.current`: measured control current (i₊ − i₋)/2 of an axis, A.
    CoilCurrent(usize),
    /// `rotor.speed_hz`: rotor speed, Hz.
    RotorSpeedHz,
    /// `rotor.angle`: rotor angle from the keyphasor mark, rad, in [0, 2π).
    RotorAngle,
    /// `status.step`: plant step number (wrapped to the signal's width).
    Step,
    /// `status.touchdown`: bit k = touchdown bearing k in contact.
    Touchdown,
    /// `status.fault`: emulator fault flags (a 1-bit signal gets "any fault").
    Fault,
    /// `coil.<b>.x|y.command`: commanded control current of an axis, A.
    CoilCommand(usize),
    /// `coil.<b>.bias`: commanded bias current of a bearing's coils, A.
    Bias(usize),
    /// `drive.speed_command_hz`: drive speed command, Hz.
    SpeedCommandHz,
    /// `drive.enable`: drive enable (non-zero = on).
    DriveEnable,
    /// `ctrl.state`: controller state.
    CtrlState,
    /// `ctrl.fault`: controller fault flags.
    CtrlFault,
}

impl Quantity {
    /// Parses a mapping key against the rig's sensor and bearing names.
    pub fn parse(key: &str, sensors: &[&str], bearings: &[&str]) -> Result<Quantity, String> {
        let parts: Vec<&str> = key.split('.').collect();
        let sensor = |n: &str| {
            sensors
                .iter()
                .position(|s| *s == n)
                .ok_or_else(|| format!("no [[sensor]] named `{n}`"))
        };
        let bearing = |n: &str| {
            bearings
                .iter()
                .position(|s| *s == n)
                .ok_or_else(|| format!("no [[bearing]] named `{n}`"))
        };
        let axis = |b: usize, a: &str| match a {
            "x" => Ok(2 * b),
            "y" => Ok(2 * b + 1),
            _ => Err(format!("axis `{a}` is not `x` or `y`")),
        };
        Ok(match parts.as_slice() {
            ["sensor", s, "x"] => Quantity::SensorX(sensor(s)?),
            ["sensor", s, "y"] => Quantity::SensorY(sensor(s)?),
            ["coil", b, a, "current"] => Quantity::CoilCurrent(axis(bearing(b)?, a)?),
            ["coil", b, a, "command"] => Quantity::CoilCommand(axis(bearing(b)?, a)?),
            ["coil", b, "bias"] => Quantity::Bias(bearing(b)?),
            ["rotor", "speed_hz"] => Quantity::RotorSpeedHz,
            ["rotor", "angle"] => Quantity::RotorAngle,
            ["status", "step"] => Quantity::Step,
            ["status", "touchdown"] => Quantity::Touchdown,
            ["status", "fault"] => Quantity::Fault,
            ["drive", "speed_command_hz"] => Quantity::SpeedCommandHz,
            ["drive", "enable"] => Quantity::DriveEnable,
            ["ctrl", "state"] => Quantity::CtrlState,
            ["ctrl", "fault"] => Quantity::CtrlFault,
            _ => {
                return Err(format!(
                    "`{key}` is not a mappable quantity (sensor.<s>.x|y, coil.<b>.x|y.current, \
                     coil.<b>.x|y.command, coil.<b>.bias, rotor.speed_hz, rotor.angle, \
                     status.step|touchdown|fault, drive.speed_command_hz|enable, \
                     ctrl.state|fault)"
                ))
            }
        })
    }

    /// The mapping key of this quantity, with the rig's names.
    pub fn key(&self, sensors: &[&str], bearings: &[&str]) -> String {
        let ax = |a: usize| (bearings[a / 2], if a % 2 == 0 { "x" } else { "y" });
        match *self {
            Quantity::SensorX(s) => format!("sensor.{}.x", sensors[s]),
            Quantity::SensorY(s) => format!("sensor.{}.y", sensors[s]),
            Quantity::CoilCurrent(a) => format!("coil.{}.{}.current", ax(a).0, ax(a).1),
            Quantity::CoilCommand(a) => format!("coil.{}.{}.command", ax(a).0, ax(a).1),
            Quantity::Bias(b) => format!("coil.{}.bias", bearings[b]),
            Quantity::RotorSpeedHz => "rotor.speed_hz".into(),
            Quantity::RotorAngle => "rotor.angle".into(),
            Quantity::Step => "status.step".into(),
            Quantity::Touchdown => "status.touchdown".into(),
            Quantity::Fault => "status.fault".into(),
            Quantity::SpeedCommandHz => "drive.speed_command_hz".into(),
            Quantity::DriveEnable => "drive.enable".into(),
            Quantity::CtrlState => "ctrl.state".into(),
            Quantity::CtrlFault => "ctrl.fault".into(),
        }
    }

    /// Which way it travels.
    pub fn direction(&self) -> Direction {
        match self {
            Quantity::SensorX(_)
            | Quantity::SensorY(_)
            | Quantity::CoilCurrent(_)
            | Quantity::RotorSpeedHz
            | Quantity::RotorAngle
            | Quantity::Step
            | Quantity::Touchdown
            | Quantity::Fault => Direction::Tx,
            _ => Direction::Rx,
        }
    }

    /// Its physical dimension.
    pub fn dimension(&self) -> Dimension {
        match self {
            Quantity::SensorX(_) | Quantity::SensorY(_) => Dimension::Length,
            Quantity::CoilCurrent(_) | Quantity::CoilCommand(_) | Quantity::Bias(_) => {
                Dimension::Current
            }
            Quantity::RotorSpeedHz | Quantity::SpeedCommandHz => Dimension::Frequency,
            Quantity::RotorAngle => Dimension::Angle,
            _ => Dimension::None,
        }
    }

    /// Whether the value is an integer (count, flags, state): the signal must then be an
    /// integer signal with identity scaling.
    fn is_integer(&self) -> bool {
        self.dimension() == Dimension::None
    }
}

/// Role of a signal of a mapped message.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SlotKind {
    /// Not mapped: sent as 0, ignored on receive.
    Unmapped,
    /// A model quantity.
    Quantity(Quantity),
    /// Rolling counter.
    Counter,
    /// CRC-8 SAE J1850 over the bytes before it (the last byte).
    Crc,
    /// Echo of our loop counter (received messages only).
    EchoCounter,
}

/// Per-signal slot: what the signal carries and the SI value of one signal unit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Slot {
    /// The role.
    pub kind: SlotKind,
    /// SI per signal unit (1 for roles and dimensionless quantities).
    pub si_per_unit: f64,
}

/// A message of the mapping, compiled.
#[derive(Debug, Clone, PartialEq)]
pub struct MappedMessage {
    /// The compiled layout.
    pub plan: MessagePlan,
    /// `GenMsgCycleTime`, ms; `None` = sent once per loop period.
    pub cycle_time_ms: Option<u32>,
    /// One slot per signal, in DBC order.
    pub slots: Vec<Slot>,
}

impl MappedMessage {
    fn index_of(&self, kind: SlotKind) -> Option<usize> {
        self.slots.iter().position(|s| s.kind == kind)
    }
}

/// One `quantity = "MESSAGE.SIGNAL"` request.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct MapRequest {
    /// Quantity key, e.g. `sensor.upper.x`.
    pub key: String,
    /// `MESSAGE.SIGNAL`.
    pub target: String,
}

/// One `"MESSAGE.SIGNAL" = "counter" | "crc" | "echo_counter" | "none"` override.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RoleRequest {
    /// `MESSAGE.SIGNAL`.
    pub target: String,
    /// Role name.
    pub role: String,
}

/// What a [`MapError`] refers to.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum ErrorSite {
    /// The i-th [`MapRequest`].
    Map(usize),
    /// The i-th [`RoleRequest`].
    Role(usize),
    /// A quantity the loop needs that is not mapped (its key).
    Missing(String),
    /// The database as a whole (an auto-detected special signal).
    Database,
}

/// A mapping that does not fit the database or the rig.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct MapError {
    /// Where.
    pub site: ErrorSite,
    /// What, in words.
    pub message: String,
}

/// The validated mapping: messages we send and receive, with per-signal slots.
#[derive(Debug, Clone, PartialEq)]
pub struct Mapping {
    /// Messages the emulator sends (at least one mapped signal), in DBC order.
    pub tx: Vec<MappedMessage>,
    /// Messages the emulator receives (at least one mapped signal), in DBC order.
    pub rx: Vec<MappedMessage>,
    /// Number of sensors of the rig.
    pub sensors: usize,
    /// Number of bearings (each an AMB with an x and a y axis).
    pub bearings: usize,
}

fn split_target(target: &str) -> Option<(&str, &str)> {
    target
        .split_once('.')
        .filter(|(m, s)| !m.is_empty() && !s.is_empty() && !s.contains('.'))
}

fn is_identity_int(s: &Signal) -> bool {
    matches!(s.value_type, ValueType::Unsigned | ValueType::Signed)
        && s.factor == 1.0
        && s.offset == 0.0
}

/// Whether `s` occupies exactly the last byte of `m`.
fn is_last_byte(m: &Message, s: &Signal) -> bool {
    let last = 8 * m.size_bytes as u16;
    s.length == 8
        && s.value_type == ValueType::Unsigned
        && m.size_bytes > 0
        && match s.byte_order {
            ByteOrder::LittleEndian => s.start_bit == last - 8,
            ByteOrder::BigEndian => s.start_bit == last - 1,
        }
}

fn role_fits(m: &Message, s: &Signal, kind: SlotKind) -> Result<(), String> {
    let what = format!("{}.{}", m.name, s.name);
    match kind {
        SlotKind::Crc if !is_last_byte(m, s) => Err(format!(
            "{what} as CRC must be an unsigned 8-bit signal in the last byte"
        )),
        SlotKind::Counter | SlotKind::EchoCounter
            if !(is_identity_int(s) && s.value_type == ValueType::Unsigned) =>
        {
            Err(format!(
                "{what} as a counter must be an unsigned integer signal with factor 1, offset 0"
            ))
        }
        _ if s.mux != MuxRole::Plain => Err(format!(
            "{what} is multiplexed; only plain signals can be mapped"
        )),
        _ => Ok(()),
    }
}

impl Mapping {
    /// Validates and compiles. `node` is the emulator's DBC node name (`EMU`).
    pub fn build(
        db: &Database,
        node: &str,
        sensors: &[&str],
        bearings: &[&str],
        map: &[MapRequest],
        roles: &[RoleRequest],
    ) -> Result<Mapping, MapError> {
        let err = |site: ErrorSite, message: String| MapError { site, message };
        if !db.nodes.iter().any(|n| n == node) {
            return Err(err(
                ErrorSite::Database,
                format!(
                    "the DBC has no node `{node}` (nodes: {})",
                    db.nodes.join(", ")
                ),
            ));
        }
        // slots[message][signal], None = not yet assigned.
        let mut slots: Vec<Vec<Option<(SlotKind, f64)>>> = db
            .messages
            .iter()
            .map(|m| vec![None; m.signals.len()])
            .collect();
        let find = |target: &str| -> Result<(usize, usize), String> {
            let (mn, sn) = split_target(target)
                .ok_or_else(|| format!("`{target}` is not \"MESSAGE.SIGNAL\""))?;
            let mi = db
                .messages
                .iter()
                .position(|m| m.name == mn)
                .ok_or_else(|| format!("the DBC has no message `{mn}`"))?;
            let si = db.messages[mi]
                .signals
                .iter()
                .position(|s| s.name == sn)
                .ok_or_else(|| format!("message {mn} has no signal `{sn}`"))?;
            Ok((mi, si))
        };
        let mut used = vec![false; db.messages.len()];
        let mut mapped: Vec<Quantity> = Vec::new();
        for (i, r) in map.iter().enumerate() {
            let site = || ErrorSite::Map(i);
            let q = Quantity::parse(&r.key, sensors, bearings).map_err(|e| err(site(), e))?;
            let (mi, si) = find(&r.target).map_err(|e| err(site(), e))?;
            let (m, s) = (&db.messages[mi], &db.messages[mi].signals[si]);
            let sent_by_us = m.senders.iter().any(|n| n == node);
            match (q.direction(), sent_by_us) {
                (Direction::Tx, false) => {
                    return Err(err(
                        site(),
                        format!(
                            "{} goes to the controller, but the DBC says {} is sent by {}",
                            r.key,
                            m.name,
                            m.senders.join(", ")
                        ),
                    ))
                }
                (Direction::Rx, true) => {
                    return Err(err(
                        site(),
                        format!(
                            "{} comes from the controller, but the DBC says {} is sent by {node}",
                            r.key, m.name
                        ),
                    ))
                }
                _ => {}
            }
            role_fits(m, s, SlotKind::Quantity(q)).map_err(|e| err(site(), e))?;
            if q.is_integer() && !is_identity_int(s) {
                return Err(err(
                    site(),
                    format!(
                        "{}.{} must be an integer signal with factor 1, offset 0 for {}",
                        m.name, s.name, r.key
                    ),
                ));
            }
            let scale = unit_scale(&s.unit, q.dimension()).ok_or_else(|| {
                err(
                    site(),
                    format!(
                        "unit \"{}\" of {}.{} is not a {:?} unit this mapping knows \
                         (m, mm, um, µm, A, mA, Hz, rpm, rad/s, rad, deg)",
                        s.unit,
                        m.name,
                        s.name,
                        q.dimension()
                    ),
                )
            })?;
            if let Some((other, _)) = slots[mi][si] {
                let other = match other {
                    SlotKind::Quantity(o) => o.key(sensors, bearings),
                    _ => "a special signal".into(),
                };
                return Err(err(
                    site(),
                    format!("{} is already mapped to {other}", r.target),
                ));
            }
            slots[mi][si] = Some((SlotKind::Quantity(q), scale));
            used[mi] = true;
            mapped.push(q);
        }
        for (i, r) in roles.iter().enumerate() {
            let site = || ErrorSite::Role(i);
            let (mi, si) = find(&r.target).map_err(|e| err(site(), e))?;
            let kind = match r.role.as_str() {
                "counter" => SlotKind::Counter,
                "crc" => SlotKind::Crc,
                "echo_counter" => SlotKind::EchoCounter,
                "none" => SlotKind::Unmapped,
                other => {
                    return Err(err(
                        site(),
                        format!("`{other}` is not a role (counter, crc, echo_counter, none)"),
                    ))
                }
            };
            let (m, s) = (&db.messages[mi], &db.messages[mi].signals[si]);
            if slots[mi][si].is_some() {
                return Err(err(
                    site(),
                    format!(
                        "{} is mapped to a quantity and cannot have a role",
                        r.target
                    ),
                ));
            }
            if kind != SlotKind::Unmapped {
                role_fits(m, s, kind).map_err(|e| err(site(), e))?;
            }
            if kind == SlotKind::EchoCounter && m.senders.iter().any(|n| n == node) {
                return Err(err(
                    site(),
                    format!(
                        "{} is sent by {node}; an echo counter is received",
                        r.target
                    ),
                ));
            }
            slots[mi][si] = Some((kind, 1.0));
        }
        // Completeness: every sensor's x and y, every axis's command.
        let mut needed: Vec<Quantity> = Vec::new();
        for s in 0..sensors.len() {
            needed.extend([Quantity::SensorX(s), Quantity::SensorY(s)]);
        }
        needed.extend((0..2 * bearings.len()).map(Quantity::CoilCommand));
        if let Some(q) = needed.iter().find(|q| !mapped.contains(q)) {
            let key = q.key(sensors, bearings);
            return Err(err(
                ErrorSite::Missing(key.clone()),
                format!("{key} is not mapped; the loop needs every sensor's x and y and every AMB axis's command"),
            ));
        }
        let mut tx = Vec::new();
        let mut rx = Vec::new();
        for (mi, m) in db.messages.iter().enumerate() {
            if !used[mi] {
                continue;
            }
            let ours = m.senders.iter().any(|n| n == node);
            let mut out = Vec::with_capacity(m.signals.len());
            for (si, s) in m.signals.iter().enumerate() {
                let kind = match slots[mi][si] {
                    Some((k, scale)) => {
                        out.push(Slot {
                            kind: k,
                            si_per_unit: scale,
                        });
                        continue;
                    }
                    None => match s.name.as_str() {
                        "Counter" => SlotKind::Counter,
                        "Crc" => SlotKind::Crc,
                        "EchoCounter" if !ours => SlotKind::EchoCounter,
                        _ => SlotKind::Unmapped,
                    },
                };
                if kind != SlotKind::Unmapped {
                    role_fits(m, s, kind).map_err(|e| {
                        err(
                            ErrorSite::Database,
                            format!(
                                "{e} (found by its name; override in [can.roles], e.g. \
                                 \"{}.{}\" = \"none\")",
                                m.name, s.name
                            ),
                        )
                    })?;
                }
                out.push(Slot {
                    kind,
                    si_per_unit: 1.0,
                });
            }
            let mm = MappedMessage {
                plan: MessagePlan::compile(m)
                    .map_err(|e| err(ErrorSite::Database, e.to_string()))?,
                cycle_time_ms: m.cycle_time_ms,
                slots: out,
            };
            for k in [SlotKind::Counter, SlotKind::Crc, SlotKind::EchoCounter] {
                if mm.slots.iter().filter(|s| s.kind == k).count() > 1 {
                    return Err(err(
                        ErrorSite::Database,
                        format!("message {} has more than one {k:?} signal", m.name),
                    ));
                }
            }
            if ours {
                tx.push(mm);
            } else {
                rx.push(mm);
            }
        }
        Ok(Mapping {
            tx,
            rx,
            sensors: sensors.len(),
            bearings: bearings.len(),
        })
    }
}

// ---------------------------------------------------------------- values of one period

/// What the emulator sends in one period, in SI units. Sized once by [`EmulatorValues::new`];
/// [`EmulatorValues::fill`] overwrites it in place.
#[derive(Debug, Clone, PartialEq)]
pub struct EmulatorValues {
    /// Per sensor: x then y displacement reading, m.
    pub displacement_m: Box<[f64]>,
    /// Per AMB axis (bearing-major, x then y): measured control current (i₊ − i₋)/2, A.
    pub control_current_a: Box<[f64]>,
    /// Rotor speed, Hz.
    pub speed_hz: f64,
    /// Rotor angle, rad, in [0, 2π).
    pub angle_rad: f64,
    /// Plant step number.
    pub step: u64,
    /// Bit k = touchdown bearing k in contact.
    pub touchdown_mask: u32,
    /// Emulator fault flags (0 = none).
    pub fault_flags: u32,
}

impl EmulatorValues {
    /// Zeroed values for `sensors` sensors and `axes` AMB axes.
    pub fn new(sensors: usize, axes: usize) -> Self {
        EmulatorValues {
            displacement_m: vec![0.0; 2 * sensors].into(),
            control_current_a: vec![0.0; axes].into(),
            speed_hz: 0.0,
            angle_rad: 0.0,
            step: 0,
            touchdown_mask: 0,
            fault_flags: 0,
        }
    }

    /// Fills from plant outputs: `displacement` per sensor x then y (`Outputs::displacement`),
    /// `coil_current` per AMB axis + coil then − coil (`Outputs::coil_current`), speed in
    /// rad/s, angle in rad (any turn count: wrapped to [0, 2π)). Extra or missing entries are
    /// ignored / left as they were.
    #[allow(clippy::too_many_arguments)]
    pub fn fill(
        &mut self,
        displacement: &[Reading],
        coil_current: &[Reading],
        speed_rad_s: f64,
        angle_rad: f64,
        step: u64,
        touchdown_mask: u32,
        fault_flags: u32,
    ) {
        for (d, r) in self.displacement_m.iter_mut().zip(displacement) {
            *d = r.value;
        }
        for (c, pair) in self
            .control_current_a
            .iter_mut()
            .zip(coil_current.chunks_exact(2))
        {
            *c = 0.5 * (pair[0].value - pair[1].value);
        }
        self.speed_hz = speed_rad_s / TAU;
        self.angle_rad = angle_rad.rem_euclid(TAU);
        if self.angle_rad >= TAU {
            self.angle_rad = 0.0;
        }
        self.step = step;
        self.touchdown_mask = touchdown_mask;
        self.fault_flags = fault_flags;
    }
}

/// The newest command values received from the controller, in SI units.
#[derive(Debug, Clone, PartialEq)]
pub struct ControllerCommands {
    /// Per AMB axis (bearing-major, x then y): commanded control current, A.
    pub control_a: Box<[f64]>,
    /// Per bearing: commanded bias current, A (0 until received).
    pub bias_a: Box<[f64]>,
    /// Drive speed command, Hz.
    pub speed_command_hz: f64,
    /// Drive enable.
    pub drive_enable: bool,
    /// Controller state.
    pub ctrl_state: u32,
    /// Controller fault flags.
    pub ctrl_fault: u32,
    /// Last `EchoCounter` received (our loop counter the controller answered).
    pub echo_counter: Option<u32>,
    /// Rolling counter of the last accepted message that carries coil commands.
    pub rx_counter: Option<u32>,
}

impl ControllerCommands {
    /// Zero commands for `bearings` AMB bearings.
    pub fn new(bearings: usize) -> Self {
        ControllerCommands {
            control_a: vec![0.0; 2 * bearings].into(),
            bias_a: vec![0.0; bearings].into(),
            speed_command_hz: 0.0,
            drive_enable: false,
            ctrl_state: 0,
            ctrl_fault: 0,
            echo_counter: None,
            rx_counter: None,
        }
    }

    /// Writes the plant input per axis: bias of the axis's bearing, control current.
    pub fn axis_commands(&self, out: &mut [crate::plant::AxisCommand]) {
        for (a, cmd) in out.iter_mut().enumerate().take(self.control_a.len()) {
            cmd.control_a = self.control_a[a];
            cmd.bias_a = self.bias_a[a / 2];
        }
    }

    /// Drive speed command, rad/s (0 when the drive is disabled).
    pub fn speed_command_rad_s(&self) -> f64 {
        if self.drive_enable {
            self.speed_command_hz * TAU
        } else {
            0.0
        }
    }
}

// ---------------------------------------------------------------- sending

#[derive(Debug, Clone)]
struct TxMsg {
    m: MappedMessage,
    /// Sent every `every` periods.
    every: u64,
    counter: Option<usize>,
    crc: bool,
    sent: u64,
    brs: bool,
}

/// Result of one [`TxSet::encode`].
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct TxReport {
    /// Frames written to the front of the output slice.
    pub frames: usize,
    /// Signals saturated to their DBC range.
    pub clamped: usize,
}

/// The messages the emulator sends, ready to encode once per period.
#[derive(Debug, Clone)]
pub struct TxSet {
    msgs: Box<[TxMsg]>,
    scratch: Box<[f64]>,
    period: u64,
}

impl TxSet {
    /// From a mapping at `loop_rate_hz`; cyclic messages go every
    /// `round(cycle_ms · rate / 1000)` periods (at least 1). `brs`: set the bit-rate switch on
    /// FD frames.
    pub fn new(mapping: &Mapping, loop_rate_hz: f64, brs: bool) -> TxSet {
        let msgs: Box<[TxMsg]> = mapping
            .tx
            .iter()
            .map(|m| TxMsg {
                every: periods(m.cycle_time_ms, loop_rate_hz),
                counter: m.index_of(SlotKind::Counter),
                crc: m.index_of(SlotKind::Crc).is_some(),
                sent: 0,
                brs,
                m: m.clone(),
            })
            .collect();
        let n = msgs.iter().map(|m| m.m.slots.len()).max().unwrap_or(0);
        TxSet {
            msgs,
            scratch: vec![0.0; n].into(),
            period: 0,
        }
    }

    /// Most frames one period can produce (size the frame slice with it).
    pub fn max_frames(&self) -> usize {
        self.msgs.len()
    }

    /// Encodes the messages due this period into `frames[..report.frames]`, in DBC order,
    /// and advances to the next period. Messages that do not fit `frames` are skipped.
    pub fn encode(&mut self, v: &EmulatorValues, frames: &mut [Frame]) -> TxReport {
        let mut rep = TxReport::default();
        let period = self.period;
        self.period += 1;
        for t in self.msgs.iter_mut() {
            if period % t.every != 0 {
                continue;
            }
            let Some(f) = frames.get_mut(rep.frames) else {
                break;
            };
            let plan = &t.m.plan;
            for (i, slot) in t.m.slots.iter().enumerate() {
                let sig = plan.signal(i);
                let x = match slot.kind {
                    SlotKind::Quantity(q) => match q {
                        Quantity::SensorX(s) => v.displacement_m[2 * s],
                        Quantity::SensorY(s) => v.displacement_m[2 * s + 1],
                        Quantity::CoilCurrent(a) => v.control_current_a[a],
                        Quantity::RotorSpeedHz => v.speed_hz,
                        Quantity::RotorAngle => v.angle_rad,
                        Quantity::Step => (v.step & low_mask(sig.length())) as f64,
                        Quantity::Touchdown => f64::from(v.touchdown_mask),
                        Quantity::Fault if sig.length() == 1 => f64::from(v.fault_flags != 0),
                        Quantity::Fault => f64::from(v.fault_flags),
                        _ => 0.0,
                    },
                    _ => 0.0,
                };
                self.scratch[i] = x / slot.si_per_unit;
            }
            set_header(f, plan, t.brs);
            let data = &mut f.data[..plan.len];
            rep.clamped += plan.encode(&self.scratch, data).unwrap_or(0);
            if let Some(c) = t.counter {
                let sig = plan.signal(c);
                let raw = if t.m.cycle_time_ms.is_none() {
                    v.step
                } else {
                    t.sent
                };
                let _ = encode_raw(sig, raw & low_mask(sig.length()), data);
            }
            if t.crc {
                crc::seal(data);
            }
            t.sent += 1;
            rep.frames += 1;
        }
        rep
    }
}

/// Id, kind and length of a frame of `plan` (`brs`: bit-rate switch on FD frames).
fn set_header(f: &mut Frame, plan: &MessagePlan, brs: bool) {
    f.id = plan.id;
    f.extended = plan.extended;
    f.fd = plan.fd;
    f.brs = plan.fd && brs;
    f.esi = false;
    f.rtr = false;
    f.len = plan.len as u8;
}

/// Calls `f` with every mapped quantity of a decoded message and its finite SI value.
fn for_each_quantity(slots: &[Slot], decoded: &[f64], mut f: impl FnMut(Quantity, f64)) {
    for (slot, v) in slots.iter().zip(decoded) {
        if let SlotKind::Quantity(q) = slot.kind {
            let x = v * slot.si_per_unit;
            if x.is_finite() {
                f(q, x);
            }
        }
    }
}

fn low_mask(bits: u32) -> u64 {
    u64::MAX >> (64 - bits.clamp(1, 64))
}

/// Periods between sends of a message with `cycle_ms` at `rate_hz` (1 for loop messages).
pub fn periods(cycle_ms: Option<u32>, rate_hz: f64) -> u64 {
    match cycle_ms {
        None => 1,
        Some(ms) => ((f64::from(ms) * rate_hz / 1000.0).round() as u64).max(1),
    }
}

// ---------------------------------------------------------------- receiving

/// What [`RxSet::accept`] did with a frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RxOutcome {
    /// Decoded; commands updated. `counter` tells how its rolling counter compared.
    Accepted {
        /// Index of the message among the received ones.
        message: usize,
        /// Rolling-counter check.
        counter: CounterCheck,
    },
    /// No mapped message has this id: ignored.
    UnknownId,
    /// Remote frame, or classic/FD kind not as the DBC says: rejected.
    WrongKind,
    /// Payload length differs from the DBC: rejected.
    WrongLength,
    /// CRC mismatch: rejected.
    BadCrc,
}

/// Rolling-counter comparison with the previous frame of the same message.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CounterCheck {
    /// The message has no counter.
    None,
    /// First frame of this message.
    First,
    /// Previous + 1 (mod 2ⁿ).
    InSequence,
    /// Same as the previous one.
    Duplicate,
    /// Jumped; `missed` frames lost (mod 2ⁿ; also stale or reordered frames show here).
    Gap {
        /// Frames missing between the previous and this one.
        missed: u32,
    },
}

/// Receive counters (monotonic since start).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct RxStats {
    /// Frames accepted.
    pub accepted: u64,
    /// Frames with an id we do not map (ignored).
    pub unknown_id: u64,
    /// Remote frames or the wrong classic/FD kind (rejected).
    pub wrong_kind: u64,
    /// Frames with a length other than the DBC's (rejected).
    pub wrong_length: u64,
    /// Frames with a bad CRC (rejected).
    pub bad_crc: u64,
    /// Counter jumps seen.
    pub counter_gaps: u64,
    /// Frames estimated lost from counter jumps.
    pub frames_missed: u64,
    /// Repeated counters seen.
    pub duplicates: u64,
}

#[derive(Debug, Clone)]
struct RxMsg {
    m: MappedMessage,
    key: u32,
    counter: Option<usize>,
    echo: Option<usize>,
    crc: bool,
    carries_commands: bool,
    last_counter: Option<u64>,
}

/// The messages the emulator receives; keeps the newest command values.
#[derive(Debug, Clone)]
pub struct RxSet {
    msgs: Box<[RxMsg]>,
    scratch: Box<[f64]>,
    commands: ControllerCommands,
    stats: RxStats,
}

fn id_key(id: u32, extended: bool) -> u32 {
    id | if extended { 0x8000_0000 } else { 0 }
}

impl RxSet {
    /// From a mapping.
    pub fn new(mapping: &Mapping) -> RxSet {
        let msgs: Box<[RxMsg]> = mapping
            .rx
            .iter()
            .map(|m| RxMsg {
                key: id_key(m.plan.id, m.plan.extended),
                counter: m.index_of(SlotKind::Counter),
                echo: m.index_of(SlotKind::EchoCounter),
                crc: m.index_of(SlotKind::Crc).is_some(),
                carries_commands: m
                    .slots
                    .iter()
                    .any(|s| matches!(s.kind, SlotKind::Quantity(Quantity::CoilCommand(_)))),
                last_counter: None,
                m: m.clone(),
            })
            .collect();
        let n = msgs.iter().map(|m| m.m.slots.len()).max().unwrap_or(0);
        RxSet {
            msgs,
            scratch: vec![0.0; n].into(),
            commands: ControllerCommands::new(mapping.bearings),
            stats: RxStats::default(),
        }
    }

    /// CAN ids (without flags) and extended flags of the received messages, for kernel
    /// receive filters.
    pub fn ids(&self) -> impl Iterator<Item = (u32, bool)> + '_ {
        self.msgs.iter().map(|m| (m.m.plan.id, m.m.plan.extended))
    }

    /// Whether received message `message` (an index of [`RxOutcome::Accepted`]) carries
    /// coil commands (the loop command frame, e.g. `CTRL_LOOP`).
    pub fn carries_commands(&self, message: usize) -> bool {
        self.msgs.get(message).is_some_and(|m| m.carries_commands)
    }

    /// The newest commands.
    pub fn commands(&self) -> &ControllerCommands {
        &self.commands
    }

    /// The counters.
    pub fn stats(&self) -> &RxStats {
        &self.stats
    }

    /// Decodes one received frame into the commands (newest value per signal wins) and
    /// counts what happened. Never panics, never allocates.
    pub fn accept(&mut self, f: &Frame) -> RxOutcome {
        let key = id_key(f.id, f.extended);
        let Some(mi) = self.msgs.iter().position(|m| m.key == key) else {
            self.stats.unknown_id += 1;
            return RxOutcome::UnknownId;
        };
        let r = &mut self.msgs[mi];
        let (counter, raw) = match check_frame(
            &r.m,
            r.crc,
            r.counter,
            &mut r.last_counter,
            f,
            &mut self.scratch,
            &mut self.stats,
        ) {
            Ok(c) => c,
            Err(rejected) => return rejected,
        };
        if let (true, Some(raw)) = (r.carries_commands, raw) {
            self.commands.rx_counter = Some(raw as u32);
        }
        let plan = &r.m.plan;
        let data = f.payload();
        if let Some(e) = r.echo {
            self.commands.echo_counter = decode_raw(plan.signal(e), data).ok().map(|v| v as u32);
        }
        let c = &mut self.commands;
        for_each_quantity(&r.m.slots, &self.scratch, |q, x| match q {
            Quantity::CoilCommand(a) => c.control_a[a] = x,
            Quantity::Bias(b) => c.bias_a[b] = x,
            Quantity::SpeedCommandHz => c.speed_command_hz = x,
            Quantity::DriveEnable => c.drive_enable = x != 0.0,
            Quantity::CtrlState => c.ctrl_state = x as u32,
            Quantity::CtrlFault => c.ctrl_fault = x as u32,
            _ => {}
        });
        self.stats.accepted += 1;
        RxOutcome::Accepted {
            message: mi,
            counter,
        }
    }
}

/// The checks every received frame goes through, shared by [`RxSet`] and [`PeerSet`]: kind
/// (classic/FD, no remote frames), length, CRC, decoding into `scratch`, rolling counter
/// against `last_counter`. Counts into `stats`; `Err` is the rejection; `Ok` gives the counter
/// check and the raw counter value (when the message has one).
fn check_frame(
    m: &MappedMessage,
    crc_on: bool,
    counter: Option<usize>,
    last_counter: &mut Option<u64>,
    f: &Frame,
    scratch: &mut [f64],
    stats: &mut RxStats,
) -> Result<(CounterCheck, Option<u64>), RxOutcome> {
    let plan = &m.plan;
    if f.rtr || f.fd != plan.fd {
        stats.wrong_kind += 1;
        return Err(RxOutcome::WrongKind);
    }
    let data = f.payload();
    if data.len() != plan.len {
        stats.wrong_length += 1;
        return Err(RxOutcome::WrongLength);
    }
    if crc_on && !crc::verify(data) {
        stats.bad_crc += 1;
        return Err(RxOutcome::BadCrc);
    }
    if plan.decode(data, scratch).is_err() {
        stats.wrong_length += 1;
        return Err(RxOutcome::WrongLength);
    }
    let Some(c) = counter else {
        return Ok((CounterCheck::None, None));
    };
    let sig = plan.signal(c);
    let now = decode_raw(sig, data).unwrap_or(0);
    let mask = low_mask(sig.length());
    let check = match *last_counter {
        None => CounterCheck::First,
        Some(prev) if now == prev => CounterCheck::Duplicate,
        Some(prev) => match now.wrapping_sub(prev) & mask {
            1 => CounterCheck::InSequence,
            step => CounterCheck::Gap {
                missed: (step.wrapping_sub(1) & mask) as u32,
            },
        },
    };
    *last_counter = Some(now);
    match check {
        CounterCheck::Duplicate => stats.duplicates += 1,
        CounterCheck::Gap { missed } => {
            stats.counter_gaps += 1;
            stats.frames_missed += u64::from(missed);
        }
        _ => {}
    }
    Ok((check, Some(now)))
}

// ---------------------------------------------------------------- the controller's side

/// The controller-side view of the same [`Mapping`], for the simulated controller peer and as
/// a reference client of the DBC: the messages the emulator sends ([`Mapping::tx`], e.g.
/// `EMU_LOOP`) are decoded into [`EmulatorValues`], the messages it receives
/// ([`Mapping::rx`]: `CTRL_LOOP`, `DRIVE_CMD`, `CTRL_HEARTBEAT`) are encoded from
/// [`ControllerCommands`]. Same checks as [`RxSet`] (kind, length, CRC, rolling counter); no
/// allocation per frame.
#[derive(Debug, Clone)]
pub struct PeerSet {
    inputs: Box<[PeerRx]>,
    outputs: Box<[PeerTx]>,
    scratch: Box<[f64]>,
    values: EmulatorValues,
    loop_counter: Option<u32>,
    stats: RxStats,
}

#[derive(Debug, Clone)]
struct PeerRx {
    m: MappedMessage,
    key: u32,
    counter: Option<usize>,
    crc: bool,
    carries_sensors: bool,
    last_counter: Option<u64>,
}

#[derive(Debug, Clone)]
struct PeerTx {
    m: MappedMessage,
    counter: Option<usize>,
    echo: Option<usize>,
    crc: bool,
    carries_commands: bool,
    sent: u64,
}

impl PeerSet {
    /// From the emulator's mapping (the directions swap here).
    pub fn new(mapping: &Mapping) -> PeerSet {
        let inputs: Box<[PeerRx]> = mapping
            .tx
            .iter()
            .map(|m| PeerRx {
                key: id_key(m.plan.id, m.plan.extended),
                counter: m.index_of(SlotKind::Counter),
                crc: m.index_of(SlotKind::Crc).is_some(),
                carries_sensors: m.slots.iter().any(|s| {
                    matches!(
                        s.kind,
                        SlotKind::Quantity(Quantity::SensorX(_) | Quantity::SensorY(_))
                    )
                }),
                last_counter: None,
                m: m.clone(),
            })
            .collect();
        let outputs: Box<[PeerTx]> = mapping
            .rx
            .iter()
            .map(|m| PeerTx {
                counter: m.index_of(SlotKind::Counter),
                echo: m.index_of(SlotKind::EchoCounter),
                crc: m.index_of(SlotKind::Crc).is_some(),
                carries_commands: m
                    .slots
                    .iter()
                    .any(|s| matches!(s.kind, SlotKind::Quantity(Quantity::CoilCommand(_)))),
                sent: 0,
                m: m.clone(),
            })
            .collect();
        let n = mapping
            .tx
            .iter()
            .chain(mapping.rx.iter())
            .map(|m| m.slots.len())
            .max()
            .unwrap_or(0);
        PeerSet {
            inputs,
            outputs,
            scratch: vec![0.0; n].into(),
            values: EmulatorValues::new(mapping.sensors, 2 * mapping.bearings),
            loop_counter: None,
            stats: RxStats::default(),
        }
    }

    /// The newest values decoded from the emulator's frames (SI).
    pub fn values(&self) -> &EmulatorValues {
        &self.values
    }

    /// Rolling counter of the last accepted frame that carries sensor readings: what the
    /// loop command must echo.
    pub fn loop_counter(&self) -> Option<u32> {
        self.loop_counter
    }

    /// Receive counters.
    pub fn stats(&self) -> &RxStats {
        &self.stats
    }

    /// Whether input message `message` carries sensor readings (the loop frame).
    pub fn carries_sensors(&self, message: usize) -> bool {
        self.inputs.get(message).is_some_and(|m| m.carries_sensors)
    }

    /// Number of messages the controller sends.
    pub fn outputs(&self) -> usize {
        self.outputs.len()
    }

    /// Name of output message `i`.
    pub fn output_name(&self, i: usize) -> &str {
        &self.outputs[i].m.plan.name
    }

    /// Whether output message `i` carries coil commands (sent once per sensor frame).
    pub fn output_carries_commands(&self, i: usize) -> bool {
        self.outputs[i].carries_commands
    }

    /// `GenMsgCycleTime` of output message `i`, ms.
    pub fn output_cycle_ms(&self, i: usize) -> Option<u32> {
        self.outputs[i].m.cycle_time_ms
    }

    /// CAN ids the controller receives (for kernel filters).
    pub fn input_ids(&self) -> impl Iterator<Item = (u32, bool)> + '_ {
        self.inputs.iter().map(|m| (m.m.plan.id, m.m.plan.extended))
    }

    /// Decodes one frame from the emulator into [`PeerSet::values`].
    pub fn accept(&mut self, f: &Frame) -> RxOutcome {
        let key = id_key(f.id, f.extended);
        let Some(mi) = self.inputs.iter().position(|m| m.key == key) else {
            self.stats.unknown_id += 1;
            return RxOutcome::UnknownId;
        };
        let r = &mut self.inputs[mi];
        let (counter, raw) = match check_frame(
            &r.m,
            r.crc,
            r.counter,
            &mut r.last_counter,
            f,
            &mut self.scratch,
            &mut self.stats,
        ) {
            Ok(c) => c,
            Err(rejected) => return rejected,
        };
        if let (true, Some(raw)) = (r.carries_sensors, raw) {
            self.loop_counter = Some(raw as u32);
        }
        let v = &mut self.values;
        for_each_quantity(&r.m.slots, &self.scratch, |q, x| match q {
            Quantity::SensorX(s) => v.displacement_m[2 * s] = x,
            Quantity::SensorY(s) => v.displacement_m[2 * s + 1] = x,
            Quantity::CoilCurrent(a) => v.control_current_a[a] = x,
            Quantity::RotorSpeedHz => v.speed_hz = x,
            Quantity::RotorAngle => v.angle_rad = x,
            Quantity::Step => v.step = x as u64,
            Quantity::Touchdown => v.touchdown_mask = x as u32,
            Quantity::Fault => v.fault_flags = x as u32,
            _ => {}
        });
        self.stats.accepted += 1;
        RxOutcome::Accepted {
            message: mi,
            counter,
        }
    }

    /// Encodes output message `i` from `c` into `out`: its own rolling counter (+1 per frame),
    /// `echo` (the emulator counter answered) in the `EchoCounter` signal, CRC last. `brs`:
    /// bit-rate switch on FD frames. Returns the number of signals clamped to the DBC range.
    pub fn encode(
        &mut self,
        i: usize,
        c: &ControllerCommands,
        echo: u32,
        brs: bool,
        out: &mut Frame,
    ) -> usize {
        let t = &mut self.outputs[i];
        let plan = &t.m.plan;
        for (k, slot) in t.m.slots.iter().enumerate() {
            let x = match slot.kind {
                SlotKind::Quantity(q) => match q {
                    Quantity::CoilCommand(a) => c.control_a[a],
                    Quantity::Bias(b) => c.bias_a[b],
                    Quantity::SpeedCommandHz => c.speed_command_hz,
                    Quantity::DriveEnable => f64::from(u8::from(c.drive_enable)),
                    Quantity::CtrlState => f64::from(c.ctrl_state),
                    Quantity::CtrlFault => f64::from(c.ctrl_fault),
                    _ => 0.0,
                },
                _ => 0.0,
            };
            self.scratch[k] = x / slot.si_per_unit;
        }
        set_header(out, plan, brs);
        out.data = [0; 64];
        let data = &mut out.data[..plan.len];
        let clamped = plan.encode(&self.scratch, data).unwrap_or(0);
        if let Some(k) = t.counter {
            let sig = plan.signal(k);
            let _ = encode_raw(sig, t.sent & low_mask(sig.length()), data);
        }
        if let Some(k) = t.echo {
            let sig = plan.signal(k);
            let _ = encode_raw(sig, u64::from(echo) & low_mask(sig.length()), data);
        }
        if t.crc {
            crc::seal(data);
        }
        t.sent += 1;
        clamped
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const SENSORS: [&str; 2] = ["lower", "upper"];
    const BEARINGS: [&str; 2] = ["lower", "upper"];

    fn fd_db() -> Database {
        Database::from_file(concat!(env!("CARGO_MANIFEST_DIR"), "/dbc/amb-hil-fd.dbc")).unwrap()
    }

    fn req(pairs: &[(&str, &str)]) -> Vec<MapRequest> {
        pairs
            .iter()
            .map(|(k, t)| MapRequest {
                key: k.to_string(),
                target: t.to_string(),
            })
            .collect()
    }

    fn loop_map() -> Vec<MapRequest> {
        req(&[
            ("sensor.lower.x", "EMU_LOOP.LowerDispX"),
            ("sensor.lower.y", "EMU_LOOP.LowerDispY"),
            ("sensor.upper.x", "EMU_LOOP.UpperDispX"),
            ("sensor.upper.y", "EMU_LOOP.UpperDispY"),
            ("coil.upper.y.current", "EMU_LOOP.UpperCurrentY"),
            ("rotor.speed_hz", "EMU_LOOP.RotorSpeed"),
            ("rotor.angle", "EMU_LOOP.RotorAngle"),
            ("status.step", "EMU_LOOP.StepCounter"),
            ("status.fault", "EMU_LOOP.FaultActive"),
            ("coil.lower.x.command", "CTRL_LOOP.LowerCmdX"),
            ("coil.lower.y.command", "CTRL_LOOP.LowerCmdY"),
            ("coil.upper.x.command", "CTRL_LOOP.UpperCmdX"),
            ("coil.upper.y.command", "CTRL_LOOP.UpperCmdY"),
            ("coil.upper.bias", "DRIVE_CMD.UpperBias"),
            ("drive.speed_command_hz", "DRIVE_CMD.SpeedCmd"),
            ("drive.enable", "DRIVE_CMD.DriveEnable"),
        ])
    }

    fn mapping() -> Mapping {
        Mapping::build(&fd_db(), "EMU", &SENSORS, &BEARINGS, &loop_map(), &[]).unwrap()
    }

    #[test]
    fn units() {
        assert_eq!(unit_scale("um", Dimension::Length), Some(1e-6));
        assert_eq!(unit_scale("µm", Dimension::Length), Some(1e-6));
        assert_eq!(unit_scale("mm", Dimension::Length), Some(1e-3));
        assert_eq!(unit_scale("mA", Dimension::Current), Some(1e-3));
        assert_eq!(unit_scale("rpm", Dimension::Frequency), Some(1.0 / 60.0));
        assert_eq!(
            unit_scale("deg", Dimension::Angle),
            Some(std::f64::consts::PI / 180.0)
        );
        assert_eq!(unit_scale("A", Dimension::Length), None);
        assert_eq!(unit_scale("", Dimension::Current), None);
        assert_eq!(unit_scale("whatever", Dimension::None), Some(1.0));
    }

    #[test]
    fn quantity_keys_round_trip() {
        for key in [
            "sensor.upper.y",
            "coil.lower.y.current",
            "coil.upper.x.command",
            "coil.lower.bias",
            "rotor.angle",
            "status.touchdown",
            "ctrl.fault",
        ] {
            let q = Quantity::parse(key, &SENSORS, &BEARINGS).unwrap();
            assert_eq!(q.key(&SENSORS, &BEARINGS), key);
        }
        assert_eq!(
            Quantity::parse("coil.upper.y.command", &SENSORS, &BEARINGS),
            Ok(Quantity::CoilCommand(3))
        );
        assert!(Quantity::parse("coil.upper.z.command", &SENSORS, &BEARINGS).is_err());
        assert!(Quantity::parse("rotor.speed", &SENSORS, &BEARINGS).is_err());
    }

    /// SI in, DBC units on the wire: 12.35 µm → raw 247 (0.05 µm/bit), 90° → 16384.
    #[test]
    fn tx_encodes_si_values_with_counter_and_crc() {
        let m = mapping();
        let mut tx = TxSet::new(&m, 5000.0, true);
        let mut v = EmulatorValues::new(2, 4);
        v.displacement_m[2] = 12.35e-6; // upper x
        v.control_current_a[3] = -1.5;
        v.speed_hz = 50.0;
        v.angle_rad = std::f64::consts::FRAC_PI_2;
        v.step = 0x1_0000_0102;
        v.fault_flags = 0x10;
        let mut frames = [Frame::classic(0, false, &[]).unwrap(); 2];
        let rep = tx.encode(&v, &mut frames);
        assert_eq!(
            rep,
            TxReport {
                frames: 1,
                clamped: 0
            }
        );
        let f = &frames[0];
        assert_eq!((f.id, f.len, f.fd, f.brs), (0x100, 32, true, true));
        assert!(crc::verify(f.payload()));
        let plan = &m.tx[0].plan;
        let mut out = [0.0; 32];
        plan.decode(f.payload(), &mut out).unwrap();
        let ix = |n: &str| plan.signal_index(n).unwrap();
        assert_eq!(out[ix("Counter")], 2.0, "low 8 bits of the step");
        assert_eq!(
            out[ix("StepCounter")],
            0x102 as f64,
            "step wrapped to 32 bits"
        );
        assert!((out[ix("UpperDispX")] - 12.35).abs() < 0.025);
        assert_eq!(out[ix("UpperCurrentY")], -1.5);
        assert_eq!(out[ix("RotorSpeed")], 50.0);
        assert!((out[ix("RotorAngle")] - 90.0).abs() < 0.003);
        assert_eq!(out[ix("FaultActive")], 1.0);
    }

    fn ctrl_frame(m: &Mapping, counter: u64, cmd_a: f64) -> Frame {
        let plan = &m.rx[0].plan;
        let mut vals = vec![0.0; plan.len_signals()];
        vals[plan.signal_index("Counter").unwrap()] = counter as f64;
        vals[plan.signal_index("EchoCounter").unwrap()] = 7.0;
        vals[plan.signal_index("UpperCmdY").unwrap()] = cmd_a;
        let mut data = [0u8; 12];
        plan.encode(&vals, &mut data).unwrap();
        crc::seal(&mut data);
        Frame::fd(plan.id, false, true, &data).unwrap()
    }

    #[test]
    fn rx_counts_gaps_duplicates_crc_length_unknown() {
        let m = mapping();
        let mut rx = RxSet::new(&m);
        let ok = |c| RxOutcome::Accepted {
            message: 0,
            counter: c,
        };
        assert_eq!(
            rx.accept(&ctrl_frame(&m, 254, 1.25)),
            ok(CounterCheck::First)
        );
        assert_eq!(rx.commands().control_a[3], 1.25);
        assert_eq!(rx.commands().echo_counter, Some(7));
        assert_eq!(rx.commands().rx_counter, Some(254));
        assert_eq!(
            rx.accept(&ctrl_frame(&m, 255, -2.0)),
            ok(CounterCheck::InSequence)
        );
        assert_eq!(
            rx.accept(&ctrl_frame(&m, 0, -2.0)),
            ok(CounterCheck::InSequence)
        );
        assert_eq!(
            rx.accept(&ctrl_frame(&m, 0, -2.0)),
            ok(CounterCheck::Duplicate)
        );
        assert_eq!(
            rx.accept(&ctrl_frame(&m, 3, 0.5)),
            ok(CounterCheck::Gap { missed: 2 })
        );
        assert_eq!(rx.commands().control_a[3], 0.5);
        let mut bad = ctrl_frame(&m, 4, 9.0);
        bad.data[2] ^= 1;
        assert_eq!(rx.accept(&bad), RxOutcome::BadCrc);
        assert_eq!(
            rx.commands().control_a[3],
            0.5,
            "rejected frames change nothing"
        );
        let short = Frame::fd(0x110, false, true, &[0; 8]).unwrap();
        assert_eq!(rx.accept(&short), RxOutcome::WrongLength);
        let classic = Frame::classic(0x110, false, &[0; 8]).unwrap();
        assert_eq!(rx.accept(&classic), RxOutcome::WrongKind);
        assert_eq!(
            rx.accept(&Frame::classic(0x7FF, false, &[1]).unwrap()),
            RxOutcome::UnknownId
        );
        assert_eq!(
            rx.accept(&Frame::classic(0x110, true, &[1]).unwrap()),
            RxOutcome::UnknownId
        );
        let s = *rx.stats();
        assert_eq!(
            s,
            RxStats {
                accepted: 5,
                unknown_id: 2,
                wrong_kind: 1,
                wrong_length: 1,
                bad_crc: 1,
                counter_gaps: 1,
                frames_missed: 2,
                duplicates: 1,
            }
        );
    }

    #[test]
    fn bias_and_drive_reach_axis_commands() {
        let m = mapping();
        let mut rx = RxSet::new(&m);
        let plan = &m.rx[1].plan;
        assert_eq!(plan.name, "DRIVE_CMD");
        let mut vals = vec![0.0; plan.len_signals()];
        vals[plan.signal_index("UpperBias").unwrap()] = 2.5;
        vals[plan.signal_index("SpeedCmd").unwrap()] = 10.0;
        vals[plan.signal_index("DriveEnable").unwrap()] = 1.0;
        let mut data = [0u8; 8];
        plan.encode(&vals, &mut data).unwrap();
        crc::seal(&mut data);
        let f = Frame::fd(plan.id, false, true, &data).unwrap();
        assert!(matches!(
            rx.accept(&f),
            RxOutcome::Accepted { message: 1, .. }
        ));
        let mut axes = [crate::plant::AxisCommand::default(); 4];
        rx.commands().axis_commands(&mut axes);
        assert_eq!(axes[2].bias_a, 2.5);
        assert_eq!(axes[3].bias_a, 2.5);
        assert_eq!(axes[0].bias_a, 0.0);
        assert!((rx.commands().speed_command_rad_s() - 20.0 * std::f64::consts::PI).abs() < 1e-9);
    }

    #[test]
    fn cyclic_messages_follow_their_cycle_time() {
        assert_eq!(periods(None, 5000.0), 1);
        assert_eq!(periods(Some(10), 5000.0), 50);
        assert_eq!(periods(Some(10), 10.0), 1);
    }

    #[test]
    fn validation_errors() {
        let db = fd_db();
        let mut map = loop_map();
        map.retain(|r| r.key != "sensor.upper.y");
        let e = Mapping::build(&db, "EMU", &SENSORS, &BEARINGS, &map, &[]).unwrap_err();
        assert_eq!(e.site, ErrorSite::Missing("sensor.upper.y".into()));
        let mut map = loop_map();
        map.push(MapRequest {
            key: "status.touchdown".into(),
            target: "EMU_LOOP.UpperDispX".into(),
        });
        let e = Mapping::build(&db, "EMU", &SENSORS, &BEARINGS, &map, &[]).unwrap_err();
        assert_eq!(e.site, ErrorSite::Map(map.len() - 1));
        let mut map = loop_map();
        map.push(MapRequest {
            key: "status.step".into(),
            target: "EMU_STATUS.StepCounter".into(),
        });
        let e = Mapping::build(&db, "EMU", &SENSORS, &BEARINGS, &map, &[]).unwrap_err();
        assert!(e.message.contains("multiplexed"), "{}", e.message);
        let e = Mapping::build(&db, "PLANT", &SENSORS, &BEARINGS, &loop_map(), &[]).unwrap_err();
        assert_eq!(e.site, ErrorSite::Database);
    }

    #[test]
    fn fill_from_plant_readings() {
        let r = |value| Reading {
            value,
            counts: 0,
            saturated: false,
        };
        let mut v = EmulatorValues::new(1, 2);
        v.fill(
            &[r(1e-6), r(-2e-6)],
            &[r(3.0), r(1.0), r(1.5), r(2.5)],
            TAU * 30.0,
            5.0 * TAU + 1.0,
            9,
            0b10,
            0,
        );
        assert_eq!(&*v.displacement_m, &[1e-6, -2e-6]);
        assert_eq!(&*v.control_current_a, &[1.0, -0.5]);
        assert!((v.speed_hz - 30.0).abs() < 1e-12);
        assert!((v.angle_rad - 1.0).abs() < 1e-9);
        assert_eq!((v.step, v.touchdown_mask), (9, 0b10));
    }

    /// The peer decodes what the emulator encodes and the emulator decodes what the peer
    /// encodes, with the echoed counter.
    #[test]
    fn peer_set_is_the_mirror_of_tx_and_rx() {
        let m = mapping();
        let mut tx = TxSet::new(&m, 5000.0, true);
        let mut peer = PeerSet::new(&m);
        let mut v = EmulatorValues::new(2, 4);
        v.displacement_m[1] = -3.2e-6;
        v.speed_hz = 12.5;
        v.step = 0x1234;
        let mut frames = [Frame::classic(0, false, &[]).unwrap(); 2];
        let n = tx.encode(&v, &mut frames).frames;
        assert!(matches!(
            peer.accept(&frames[0]),
            RxOutcome::Accepted { .. }
        ));
        assert_eq!(n, 1);
        assert!((peer.values().displacement_m[1] + 3.2e-6).abs() < 1e-12);
        assert_eq!(peer.values().speed_hz, 12.5);
        assert_eq!(peer.values().step, 0x1234);
        assert_eq!(peer.loop_counter(), Some(0x34));
        let mut c = ControllerCommands::new(2);
        c.control_a[3] = -1.25;
        c.bias_a[1] = 2.5;
        c.speed_command_hz = 10.0;
        c.drive_enable = true;
        let mut rx = RxSet::new(&m);
        let mut f = Frame::classic(0, false, &[]).unwrap();
        for i in 0..peer.outputs() {
            peer.encode(i, &c, 0x34, true, &mut f);
            assert!(
                matches!(rx.accept(&f), RxOutcome::Accepted { .. }),
                "{}",
                peer.output_name(i)
            );
        }
        assert!(rx.carries_commands(0) && !rx.carries_commands(1));
        let got = rx.commands();
        assert_eq!(got.control_a[3], -1.25);
        assert_eq!(got.bias_a[1], 2.5);
        assert_eq!(got.echo_counter, Some(0x34));
        assert!((got.speed_command_rad_s() - 20.0 * std::f64::consts::PI).abs() < 1e-9);
    }
}
