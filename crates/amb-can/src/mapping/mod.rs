//! The rig's CAN mapping: model quantities (SI inside) ↔ DBC signals, validated once at
//! start-up and compiled into fixed per-message plans for the real-time loop. One file per
//! concern:
//!
//! * `quantity.rs` — what can be mapped: [`EmuQuantity`] (emulator → controller) and
//!   [`CtrlQuantity`] (controller → emulator), units and dimensions;
//! * this file — [`Mapping::build`]: a list of `quantity = "MESSAGE.SIGNAL"` requests checked
//!   against a [`Database`] (the signal exists, its unit converts to the quantity's
//!   dimension, the direction matches the DBC sender, every quantity the loop needs is
//!   mapped, the received loop message echoes our counter);
//! * `values.rs` — the values of one period each way ([`EmulatorValues`],
//!   [`ControllerCommands`]) and the one match per direction that reads or writes them;
//! * `endpoint.rs` — one [`Endpoint`] type for both ends of the link: the emulator
//!   ([`EmulatorEndpoint`]) and the simulated controller ([`PeerEndpoint`]) encode what they
//!   send and check and decode what they receive with the same code;
//! * `tests.rs` — the mapping built from the FD DBC, its endpoints and its errors.
//!
//! **Special signals** are found by name in every mapped message: `Counter` (rolling
//! counter), `Crc` (CRC-8 SAE J1850 over the bytes before it; must be the last byte) and
//! `EchoCounter` (the controller's echo of our loop counter); the multiplexor switch of a
//! multiplexed message (`M`) selects its page. A rig overrides this per signal with a
//! [`RoleRequest`] (`counter`, `crc`, `echo_counter`, `none`). A quantity may be mapped to
//! several signals (`"status.step" = ["EMU_LOOP.StepCounter", "EMU_STATUS.StepCounter"]`).

mod endpoint;
mod quantity;
mod values;

pub use endpoint::{
    periods, CounterCheck, EmulatorEndpoint, Endpoint, PeerEndpoint, RxOutcome, RxStats, TxReport,
};
pub use quantity::{unit_scale, CtrlQuantity, Dimension, EmuQuantity, Names, Quantity};
pub use values::{ControllerCommands, EmulatorValues, Side};

use super::codec::MessagePlan;
use super::dbc::{ByteOrder, Database, Message, MuxRole, Signal, ValueType};

/// Role of a signal of a mapped message.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SlotKind {
    /// Not mapped: sent as 0, ignored on receive.
    Unmapped,
    /// A model quantity.
    Quantity(Quantity),
    /// The multiplexor switch of a multiplexed message: the page sent or received.
    MuxSwitch,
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
    /// The multiplexor values of a multiplexed message, ascending (empty: not multiplexed).
    pub pages: Vec<u64>,
}

impl MappedMessage {
    /// Index of the first signal with role `kind`.
    pub fn index_of(&self, kind: SlotKind) -> Option<usize> {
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
        SlotKind::Counter | SlotKind::Crc | SlotKind::EchoCounter if s.mux != MuxRole::Plain => {
            Err(format!(
                "{what} is multiplexed; a counter, CRC or echo must be in every page"
            ))
        }
        SlotKind::Quantity(_) if s.mux == MuxRole::Multiplexor => Err(format!(
            "{what} is the multiplexor switch; it selects the page and cannot carry a quantity"
        )),
        _ => Ok(()),
    }
}

impl MapError {
    /// An error at `site`.
    fn new(site: ErrorSite, message: String) -> MapError {
        MapError { site, message }
    }
}

/// Slots being assigned, `[message][signal]`: a role or a quantity with the SI value of one
/// signal unit; `None` = not yet assigned.
type Slots = Vec<Vec<Option<(SlotKind, f64)>>>;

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
        let names = Names { sensors, bearings };
        check_node(db, node)?;
        let mut slots: Slots = db
            .messages
            .iter()
            .map(|m| vec![None; m.signals.len()])
            .collect();
        let mut used = vec![false; db.messages.len()];
        let mut mapped: Vec<Quantity> = Vec::new();
        for (i, r) in map.iter().enumerate() {
            let (mi, si, q, scale) = map_quantity(db, node, names, &slots, r)
                .map_err(|e| MapError::new(ErrorSite::Map(i), e))?;
            slots[mi][si] = Some((SlotKind::Quantity(q), scale));
            used[mi] = true;
            mapped.push(q);
        }
        for (i, r) in roles.iter().enumerate() {
            let (mi, si, kind) = assign_role(db, node, &slots, r)
                .map_err(|e| MapError::new(ErrorSite::Role(i), e))?;
            slots[mi][si] = Some((kind, 1.0));
        }
        check_complete(names, &mapped)?;
        let mut tx = Vec::new();
        let mut rx = Vec::new();
        for (mi, m) in db.messages.iter().enumerate() {
            if !used[mi] {
                continue;
            }
            let ours = m.senders.iter().any(|n| n == node);
            let mm = compile_message(m, &slots[mi], ours)?;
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

/// The emulator's node `node` is one of the DBC's nodes.
fn check_node(db: &Database, node: &str) -> Result<(), MapError> {
    if !db.nodes.iter().any(|n| n == node) {
        return Err(MapError::new(
            ErrorSite::Database,
            format!(
                "the DBC has no node `{node}` (nodes: {})",
                db.nodes.join(", ")
            ),
        ));
    }
    Ok(())
}

/// The message and signal indices of a `"MESSAGE.SIGNAL"` target in `db`.
fn find(db: &Database, target: &str) -> Result<(usize, usize), String> {
    let (mn, sn) =
        split_target(target).ok_or_else(|| format!("`{target}` is not \"MESSAGE.SIGNAL\""))?;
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
}

/// One `quantity = "MESSAGE.SIGNAL"` request checked (the quantity, the signal, direction,
/// role, unit, not yet mapped): the message and signal indices, the quantity and the SI value
/// of one signal unit.
fn map_quantity(
    db: &Database,
    node: &str,
    names: Names,
    slots: &Slots,
    r: &MapRequest,
) -> Result<(usize, usize, Quantity, f64), String> {
    let q = Quantity::parse(&r.key, names)?;
    let (mi, si) = find(db, &r.target)?;
    let (m, s) = (&db.messages[mi], &db.messages[mi].signals[si]);
    check_direction(q, m, node, &r.key)?;
    role_fits(m, s, SlotKind::Quantity(q))?;
    let scale = quantity_scale(q, m, s, &r.key)?;
    if let Some((other, _)) = slots[mi][si] {
        let other = match other {
            SlotKind::Quantity(o) => o.key(names),
            _ => "a special signal".into(),
        };
        return Err(format!("{} is already mapped to {other}", r.target));
    }
    Ok((mi, si, q, scale))
}

/// Quantity `q` (mapping key `key`) goes the way message `m` does: to the controller in a
/// message `node` sends, from it in one the controller sends.
fn check_direction(q: Quantity, m: &Message, node: &str, key: &str) -> Result<(), String> {
    let sent_by_us = m.senders.iter().any(|n| n == node);
    match (q, sent_by_us) {
        (Quantity::Emu(_), false) => Err(format!(
            "{key} goes to the controller, but the DBC says {} is sent by {}",
            m.name,
            m.senders.join(", ")
        )),
        (Quantity::Ctrl(_), true) => Err(format!(
            "{key} comes from the controller, but the DBC says {} is sent by {node}",
            m.name
        )),
        _ => Ok(()),
    }
}

/// The SI value of one unit of signal `s` for quantity `q` (mapping key `key`); a count needs
/// an integer signal with factor 1, offset 0.
fn quantity_scale(q: Quantity, m: &Message, s: &Signal, key: &str) -> Result<f64, String> {
    if q.dimension() == Dimension::Count && !is_identity_int(s) {
        return Err(format!(
            "{}.{} must be an integer signal with factor 1, offset 0 for {key}",
            m.name, s.name
        ));
    }
    unit_scale(&s.unit, q.dimension()).ok_or_else(|| {
        format!(
            "unit \"{}\" of {}.{} is not a {:?} unit this mapping knows \
             (m, mm, um, µm, A, mA, Hz, kHz, rpm, rad/s, rad, deg, s, ms, us)",
            s.unit,
            m.name,
            s.name,
            q.dimension()
        )
    })
}

/// The slot kind a role name of `[can.roles]` stands for.
fn role_kind(role: &str) -> Result<SlotKind, String> {
    match role {
        "counter" => Ok(SlotKind::Counter),
        "crc" => Ok(SlotKind::Crc),
        "echo_counter" => Ok(SlotKind::EchoCounter),
        "none" => Ok(SlotKind::Unmapped),
        other => Err(format!(
            "`{other}` is not a role (counter, crc, echo_counter, none)"
        )),
    }
}

/// One `"MESSAGE.SIGNAL" = role` override checked (the signal, the role, not mapped to a
/// quantity, the signal fits the role, an echo counter is received): the message and signal
/// indices and the role.
fn assign_role(
    db: &Database,
    node: &str,
    slots: &Slots,
    r: &RoleRequest,
) -> Result<(usize, usize, SlotKind), String> {
    let (mi, si) = find(db, &r.target)?;
    let kind = role_kind(&r.role)?;
    let (m, s) = (&db.messages[mi], &db.messages[mi].signals[si]);
    if slots[mi][si].is_some() {
        return Err(format!(
            "{} is mapped to a quantity and cannot have a role",
            r.target
        ));
    }
    if kind != SlotKind::Unmapped {
        role_fits(m, s, kind)?;
    }
    if kind == SlotKind::EchoCounter && m.senders.iter().any(|n| n == node) {
        return Err(format!(
            "{} is sent by {node}; an echo counter is received",
            r.target
        ));
    }
    Ok((mi, si, kind))
}

/// Completeness: every sensor's x and y and every AMB axis's command is among `mapped`.
fn check_complete(names: Names, mapped: &[Quantity]) -> Result<(), MapError> {
    let mut needed: Vec<Quantity> = Vec::new();
    for s in 0..names.sensors.len() {
        needed.extend([
            Quantity::Emu(EmuQuantity::SensorX(s)),
            Quantity::Emu(EmuQuantity::SensorY(s)),
        ]);
    }
    needed.extend(
        (0..2 * names.bearings.len()).map(|a| Quantity::Ctrl(CtrlQuantity::CoilCommand(a))),
    );
    if let Some(q) = needed.iter().find(|q| !mapped.contains(q)) {
        let key = q.key(names);
        return Err(MapError::new(
            ErrorSite::Missing(key.clone()),
            format!("{key} is not mapped; the loop needs every sensor's x and y and every AMB axis's command"),
        ));
    }
    Ok(())
}

/// Message `m` compiled with its assigned `slots` (`ours`: the emulator sends it): slots,
/// pages and plan; a message with coil commands has an echo counter, and none has two
/// counters, CRCs or echoes.
fn compile_message(
    m: &Message,
    slots: &[Option<(SlotKind, f64)>],
    ours: bool,
) -> Result<MappedMessage, MapError> {
    let slots = message_slots(m, slots, ours)?;
    let pages = pages(m);
    let mm = MappedMessage {
        plan: MessagePlan::compile(m)
            .map_err(|e| MapError::new(ErrorSite::Database, e.to_string()))?,
        cycle_time_ms: m.cycle_time_ms,
        slots,
        pages,
    };
    check_echo_counter(m, &mm)?;
    check_one_of_each_role(m, &mm)?;
    Ok(mm)
}

/// One slot per signal of `m`: the assigned ones, the multiplexor switch, and the special
/// signals found by name (`Counter`, `Crc`, `EchoCounter` in a received message), each
/// checked against its role.
fn message_slots(
    m: &Message,
    slots: &[Option<(SlotKind, f64)>],
    ours: bool,
) -> Result<Vec<Slot>, MapError> {
    let mut out = Vec::with_capacity(m.signals.len());
    for (si, s) in m.signals.iter().enumerate() {
        let kind = match slots[si] {
            Some((k, scale)) => {
                out.push(Slot {
                    kind: k,
                    si_per_unit: scale,
                });
                continue;
            }
            None if s.mux == MuxRole::Multiplexor => SlotKind::MuxSwitch,
            None => match s.name.as_str() {
                "Counter" => SlotKind::Counter,
                "Crc" => SlotKind::Crc,
                "EchoCounter" if !ours => SlotKind::EchoCounter,
                _ => SlotKind::Unmapped,
            },
        };
        if !matches!(kind, SlotKind::Unmapped | SlotKind::MuxSwitch) {
            role_fits(m, s, kind).map_err(|e| {
                MapError::new(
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
    Ok(out)
}

/// The multiplexor values of `m`'s multiplexed signals, ascending, each once (empty: not
/// multiplexed).
fn pages(m: &Message) -> Vec<u64> {
    let mut pages: Vec<u64> = m
        .signals
        .iter()
        .filter_map(|s| match s.mux {
            MuxRole::Multiplexed(v) => Some(v),
            MuxRole::Plain | MuxRole::Multiplexor => None,
        })
        .collect();
    pages.sort_unstable();
    pages.dedup();
    pages
}

/// A message that carries coil commands has an `EchoCounter`: the emulator needs the echo
/// of its loop counter.
fn check_echo_counter(m: &Message, mm: &MappedMessage) -> Result<(), MapError> {
    let carries_commands = mm.slots.iter().any(|s| {
        matches!(
            s.kind,
            SlotKind::Quantity(Quantity::Ctrl(CtrlQuantity::CoilCommand(_)))
        )
    });
    if carries_commands && mm.index_of(SlotKind::EchoCounter).is_none() {
        return Err(MapError::new(
            ErrorSite::Database,
            format!(
                "message {} carries the coil commands but has no EchoCounter signal: \
                 the emulator needs the echo of its loop counter (lock-step, loop \
                 delay); name one `EchoCounter` or give it the role in [can.roles]",
                m.name
            ),
        ));
    }
    Ok(())
}

/// At most one counter, one CRC and one echo counter per message.
fn check_one_of_each_role(m: &Message, mm: &MappedMessage) -> Result<(), MapError> {
    for k in [SlotKind::Counter, SlotKind::Crc, SlotKind::EchoCounter] {
        if mm.slots.iter().filter(|s| s.kind == k).count() > 1 {
            return Err(MapError::new(
                ErrorSite::Database,
                format!("message {} has more than one {k:?} signal", m.name),
            ));
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests;
