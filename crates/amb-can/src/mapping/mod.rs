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
            let q = Quantity::parse(&r.key, names).map_err(|e| err(site(), e))?;
            let (mi, si) = find(&r.target).map_err(|e| err(site(), e))?;
            let (m, s) = (&db.messages[mi], &db.messages[mi].signals[si]);
            let sent_by_us = m.senders.iter().any(|n| n == node);
            match (q, sent_by_us) {
                (Quantity::Emu(_), false) => {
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
                (Quantity::Ctrl(_), true) => {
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
            if q.dimension() == Dimension::Count && !is_identity_int(s) {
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
                         (m, mm, um, µm, A, mA, Hz, kHz, rpm, rad/s, rad, deg, s, ms, us)",
                        s.unit,
                        m.name,
                        s.name,
                        q.dimension()
                    ),
                )
            })?;
            if let Some((other, _)) = slots[mi][si] {
                let other = match other {
                    SlotKind::Quantity(o) => o.key(names),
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
            needed.extend([
                Quantity::Emu(EmuQuantity::SensorX(s)),
                Quantity::Emu(EmuQuantity::SensorY(s)),
            ]);
        }
        needed
            .extend((0..2 * bearings.len()).map(|a| Quantity::Ctrl(CtrlQuantity::CoilCommand(a))));
        if let Some(q) = needed.iter().find(|q| !mapped.contains(q)) {
            let key = q.key(names);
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
            let mm = MappedMessage {
                plan: MessagePlan::compile(m)
                    .map_err(|e| err(ErrorSite::Database, e.to_string()))?,
                cycle_time_ms: m.cycle_time_ms,
                slots: out,
                pages,
            };
            let carries_commands = mm.slots.iter().any(|s| {
                matches!(
                    s.kind,
                    SlotKind::Quantity(Quantity::Ctrl(CtrlQuantity::CoilCommand(_)))
                )
            });
            if carries_commands && mm.index_of(SlotKind::EchoCounter).is_none() {
                return Err(err(
                    ErrorSite::Database,
                    format!(
                        "message {} carries the coil commands but has no EchoCounter signal: \
                         the emulator needs the echo of its loop counter (lock-step, loop \
                         delay); name one `EchoCounter` or give it the role in [can.roles]",
                        m.name
                    ),
                ));
            }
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

#[cfg(test)]
mod tests;
