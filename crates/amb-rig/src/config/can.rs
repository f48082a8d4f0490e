//! The rig file's `[can]` section: bus, bit rates, DBC file and the `[can.map]` from model
//! quantities to DBC signals (see [`amb_can::mapping`]). Validated completely at load time,
//! DBC included; every error names file, line and key.
//!
//! ```toml
//! [can]
//! interface = "vcan0"             # default "vcan0"
//! fd = true                       # CAN FD bus (false: classic; the DBC must then be classic)
//! nominal_bitrate = 1_000_000     # bit/s, arbitration phase
//! data_bitrate = 8_000_000        # bit/s, FD data phase with BRS (FD only; absent: no BRS)
//! dbc = "../dbc/amb-hil-fd.dbc"   # relative to the rig file
//! node = "EMU"                    # the emulator's DBC node (default "EMU")
//!
//! [can.map]                       # quantity = "MESSAGE.SIGNAL" (dotted or quoted keys)
//! "sensor.upper.x" = "EMU_LOOP.UpperDispX"
//! coil.upper.x.command = "CTRL_LOOP.UpperCmdX"
//!
//! [can.roles]                     # optional: special signals not found by their name
//! "MY_FRAME.Chk" = "crc"          # counter | crc | echo_counter | none
//! ```

use std::fmt;
use std::path::PathBuf;

use serde::de::{Deserializer, MapAccess, Visitor};
use serde::Deserialize;
use toml::Spanned;

use super::Source;
use crate::Result;
use amb_can::busload::Bitrates;
use amb_can::mapping::{ErrorSite, MapRequest, Mapping, RoleRequest};
use amb_can::Database;

/// Interface used when `[can] interface` is not given.
pub const DEFAULT_INTERFACE: &str = "vcan0";
/// Emulator node name used when `[can] node` is not given.
pub const DEFAULT_NODE: &str = "EMU";

/// Raw `[can]` table.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawCan {
    interface: Option<Spanned<String>>,
    fd: Spanned<bool>,
    nominal_bitrate: Spanned<i64>,
    data_bitrate: Option<Spanned<i64>>,
    dbc: Spanned<String>,
    node: Option<Spanned<String>>,
    map: Spanned<Tree>,
    roles: Option<Spanned<Tree>>,
    bus_timing: Option<bool>,
}

/// A TOML table of strings, possibly nested by dotted keys (`sensor.upper.x = ...`).
#[derive(Debug)]
enum Tree {
    Leaf(String),
    /// One quantity on several signals (`["EMU_LOOP.StepCounter", "EMU_STATUS.StepCounter"]`).
    List(Vec<String>),
    Table(Vec<(String, Tree)>),
}

impl<'de> Deserialize<'de> for Tree {
    fn deserialize<D: Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
        struct V;
        impl<'de> Visitor<'de> for V {
            type Value = Tree;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str("a string \"MESSAGE.SIGNAL\", a list or a table of them")
            }
            fn visit_seq<A: serde::de::SeqAccess<'de>>(
                self,
                mut a: A,
            ) -> std::result::Result<Tree, A::Error> {
                let mut out = Vec::new();
                while let Some(s) = a.next_element::<String>()? {
                    out.push(s);
                }
                Ok(Tree::List(out))
            }
            fn visit_str<E: serde::de::Error>(self, v: &str) -> std::result::Result<Tree, E> {
                Ok(Tree::Leaf(v.to_owned()))
            }
            fn visit_map<A: MapAccess<'de>>(self, mut a: A) -> std::result::Result<Tree, A::Error> {
                let mut out = Vec::new();
                while let Some(k) = a.next_key::<String>()? {
                    out.push((k, a.next_value::<Tree>()?));
                }
                Ok(Tree::Table(out))
            }
        }
        d.deserialize_any(V)
    }
}

/// Flattens into (dotted key, value, byte offset of the value). `toml` 0.8 gives no spans
/// inside tables made by dotted keys, so each value is located by searching for its quoted
/// text after the table's start `from` (the table header or its first key), or — for a
/// value an override of `table.KEY` set — at that override.
fn flatten(src: &Source, table: &str, from: usize, t: &Tree) -> Vec<(String, String, usize)> {
    fn walk(prefix: &str, t: &Tree, out: &mut Vec<(String, String)>) {
        match t {
            Tree::Leaf(s) => out.push((prefix.to_owned(), s.clone())),
            Tree::List(l) => out.extend(l.iter().map(|s| (prefix.to_owned(), s.clone()))),
            Tree::Table(entries) => {
                for (k, v) in entries {
                    let key = if prefix.is_empty() {
                        k.clone()
                    } else {
                        format!("{prefix}.{k}")
                    };
                    walk(&key, v, out);
                }
            }
        }
    }
    let mut flat = Vec::new();
    walk("", t, &mut flat);
    flat.into_iter()
        .map(|(k, v)| {
            let at = src
                .override_offset(&format!("{table}.{k}"))
                .or_else(|| {
                    src.text[from.min(src.text.len())..]
                        .find(&format!("\"{v}\""))
                        .map(|i| from + i)
                })
                .unwrap_or(from);
            (k, v, at)
        })
        .collect()
}

/// The validated `[can]` section.
#[derive(Debug, Clone)]
pub struct CanConfig {
    /// SocketCAN interface, e.g. `vcan0`.
    pub interface: String,
    /// CAN FD bus.
    pub fd: bool,
    /// Nominal (arbitration) bit rate, bit/s.
    pub nominal_bitrate: u32,
    /// FD data-phase bit rate, bit/s; `Some` means FD frames are sent with BRS.
    pub data_bitrate: Option<u32>,
    /// The DBC file, resolved against the rig file's folder.
    pub dbc_path: PathBuf,
    /// The loaded database.
    pub database: Database,
    /// The emulator's node name in the DBC.
    pub node: String,
    /// The validated, compiled mapping.
    pub mapping: Mapping,
    /// Delay and serialize sent frames as a real bus would (`bus_timing = true`; see
    /// `can::bus_timing`): for rehearsals over vcan0, which delivers instantly.
    pub bus_timing: bool,
}

impl CanConfig {
    /// Bit rates for bus-load arithmetic (data = nominal without BRS).
    pub fn bitrates(&self) -> Bitrates {
        let nominal = f64::from(self.nominal_bitrate);
        Bitrates {
            nominal,
            data: self.data_bitrate.map_or(nominal, f64::from),
        }
    }

    /// Whether FD frames are sent with the bit-rate switch.
    pub fn brs(&self) -> bool {
        self.fd && self.data_bitrate.is_some()
    }
}

fn bitrate(src: &Source, v: &Spanned<i64>, key: &str, max: i64) -> Result<u32> {
    let x = *v.get_ref();
    if (10_000..=max).contains(&x) {
        Ok(x as u32)
    } else {
        Err(src.error_at(v, key, format!("{x} bit/s is not 10000 … {max}")))
    }
}

/// Validates the `[can]` section against the rig's sensor and bearing names.
pub(super) fn validate(
    src: &Source,
    raw: &RawCan,
    sensors: &[&str],
    bearings: &[&str],
) -> Result<CanConfig> {
    let interface = match &raw.interface {
        None => DEFAULT_INTERFACE.to_owned(),
        Some(v) => {
            let s = v.get_ref();
            if s.is_empty() || s.len() > 15 || s.contains(|c: char| c.is_whitespace() || c == '/') {
                return Err(src.error_at(
                    v,
                    "can.interface",
                    format!("`{s}` is not an interface name"),
                ));
            }
            s.clone()
        }
    };
    let fd = *raw.fd.get_ref();
    let nominal = bitrate(src, &raw.nominal_bitrate, "can.nominal_bitrate", 1_000_000)?;
    let data = match &raw.data_bitrate {
        None => None,
        Some(v) if !fd => {
            return Err(src.error_at(
                v,
                "can.data_bitrate",
                "only a CAN FD bus (fd = true) has a data bit rate",
            ))
        }
        Some(v) => {
            let d = bitrate(src, v, "can.data_bitrate", 15_000_000)?;
            if d < nominal {
                return Err(src.error_at(
                    v,
                    "can.data_bitrate",
                    format!("{d} bit/s is below nominal_bitrate {nominal} bit/s"),
                ));
            }
            Some(d)
        }
    };
    let dir = src
        .path
        .parent()
        .unwrap_or_else(|| std::path::Path::new("."));
    let dbc_path = dir.join(raw.dbc.get_ref());
    let database = Database::from_file(&dbc_path)
        .map_err(|e| src.error_at(&raw.dbc, "can.dbc", e.to_string()))?;
    if !fd {
        let fd_msgs: Vec<&str> = database
            .messages
            .iter()
            .filter(|m| m.fd)
            .map(|m| m.name.as_str())
            .collect();
        if !fd_msgs.is_empty() {
            return Err(src.error_at(
                &raw.fd,
                "can.fd",
                format!(
                    "the DBC has CAN FD messages ({}) but the bus is classic (fd = false)",
                    fd_msgs.join(", ")
                ),
            ));
        }
    }
    let node = raw
        .node
        .as_ref()
        .map_or_else(|| DEFAULT_NODE.to_owned(), |n| n.get_ref().clone());

    let entries = flatten(src, "can.map", raw.map.span().start, raw.map.get_ref());
    let role_entries = match &raw.roles {
        Some(r) => flatten(src, "can.roles", r.span().start, r.get_ref()),
        None => Vec::new(),
    };
    let map: Vec<MapRequest> = entries
        .iter()
        .map(|(k, v, _)| MapRequest {
            key: k.clone(),
            target: v.clone(),
        })
        .collect();
    let roles: Vec<RoleRequest> = role_entries
        .iter()
        .map(|(k, v, _)| RoleRequest {
            target: k.clone(),
            role: v.clone(),
        })
        .collect();
    let mapping =
        Mapping::build(&database, &node, sensors, bearings, &map, &roles).map_err(|e| {
            match e.site {
                ErrorSite::Map(i) => src.error_at_offset(
                    entries[i].2,
                    &format!("can.map.{}", entries[i].0),
                    e.message,
                ),
                ErrorSite::Role(i) => src.error_at_offset(
                    role_entries[i].2,
                    &format!("can.roles.\"{}\"", role_entries[i].0),
                    e.message,
                ),
                ErrorSite::Missing(key) => {
                    src.error_at(&raw.map, &format!("can.map.{key}"), e.message)
                }
                ErrorSite::Database => match &raw.node {
                    Some(n) if e.message.contains("no node") => {
                        src.error_at(n, "can.node", e.message)
                    }
                    _ => src.error_at(&raw.dbc, "can.dbc", e.message),
                },
            }
        })?;
    Ok(CanConfig {
        interface,
        fd,
        nominal_bitrate: nominal,
        data_bitrate: data,
        dbc_path,
        database,
        node,
        mapping,
        bus_timing: raw.bus_timing.unwrap_or(false),
    })
}
