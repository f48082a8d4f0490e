//! DBC database model of this crate and its loader (built on the `can-dbc` parser).
//!
//! The model is deliberately small: what the codec and the rig mapping need, validated once
//! at load time so that plan compilation and the real-time codec cannot meet a malformed
//! layout.

use std::collections::HashMap;
use std::path::Path;

use super::error::{DbcError, DbcProblem};

/// Bit numbering / byte order of a signal, as in the DBC `@1` / `@0` field.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ByteOrder {
    /// Intel (`@1`): the start bit is the least significant bit.
    LittleEndian,
    /// Motorola (`@0`): the start bit is the most significant bit, in the DBC "sawtooth"
    /// numbering (bit 7 of byte 0 is bit 7, bit 0 of byte 1 is bit 8, ...), as cantools uses.
    BigEndian,
}

/// How the raw bits of a signal are interpreted.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ValueType {
    /// Unsigned integer (`+`).
    Unsigned,
    /// Two's-complement signed integer (`-`).
    Signed,
    /// IEEE 754 binary32 (`SIG_VALTYPE_ ... : 1`), 32 bits.
    Float32,
    /// IEEE 754 binary64 (`SIG_VALTYPE_ ... : 2`), 64 bits.
    Float64,
}

/// Role of a signal in simple multiplexing.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MuxRole {
    /// Always present.
    Plain,
    /// The multiplexor switch (`M`): its value selects which multiplexed signals are present.
    Multiplexor,
    /// Present only when the multiplexor has this value (`m<value>`).
    Multiplexed(u64),
}

/// One signal of a message.
#[derive(Debug, Clone, PartialEq)]
pub struct Signal {
    /// Signal name.
    pub name: String,
    /// DBC start bit (Intel: LSB; Motorola: MSB in sawtooth numbering).
    pub start_bit: u16,
    /// Length, bits (1..=64).
    pub length: u16,
    /// Byte order.
    pub byte_order: ByteOrder,
    /// Raw value interpretation.
    pub value_type: ValueType,
    /// Physical = raw × factor + offset.
    pub factor: f64,
    /// Physical offset, in `unit`.
    pub offset: f64,
    /// Physical minimum, in `unit`; `min == max == 0` means "no range" (DBC convention).
    pub min: f64,
    /// Physical maximum, in `unit`.
    pub max: f64,
    /// Unit text.
    pub unit: String,
    /// Multiplexing role.
    pub mux: MuxRole,
    /// `CM_ SG_` comment, if any.
    pub comment: Option<String>,
}

/// One message (frame layout) of the database.
#[derive(Debug, Clone, PartialEq)]
pub struct Message {
    /// CAN identifier without the extended flag (11 or 29 bits).
    pub id: u32,
    /// 29-bit extended identifier.
    pub extended: bool,
    /// CAN FD frame (`VFrameFormat` `*CAN_FD`, or a payload above 8 bytes).
    pub fd: bool,
    /// Message name.
    pub name: String,
    /// Payload length, bytes (0..=64).
    pub size_bytes: usize,
    /// Transmitting nodes (`BO_` transmitter plus `BO_TX_BU_`).
    pub senders: Vec<String>,
    /// Signals in file order.
    pub signals: Vec<Signal>,
    /// `GenMsgCycleTime` attribute, ms, when present and non-zero.
    pub cycle_time_ms: Option<u32>,
    /// `CM_ BO_` comment, if any.
    pub comment: Option<String>,
}

impl Message {
    /// The signal called `name`.
    pub fn signal(&self, name: &str) -> Option<&Signal> {
        self.signals.iter().find(|s| s.name == name)
    }
}

/// A loaded DBC database.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Database {
    /// Node names (`BU_`).
    pub nodes: Vec<String>,
    /// Messages in file order.
    pub messages: Vec<Message>,
}

impl Database {
    /// Reads and validates the DBC file at `path`.
    pub fn from_file(path: impl AsRef<Path>) -> Result<Self, DbcError> {
        let path = path.as_ref();
        let bytes = std::fs::read(path).map_err(|source| DbcError::Read {
            file: path.to_path_buf(),
            source,
        })?;
        // DBC files are often cp1252; accept anything by mapping non-UTF-8 bytes one to one.
        let text = match String::from_utf8(bytes) {
            Ok(s) => s,
            Err(e) => e.into_bytes().iter().map(|&b| b as char).collect(),
        };
        Self::parse(&text, path)
    }

    /// Parses and validates DBC `text`; `file` is only used in error messages.
    pub fn parse(text: &str, file: &Path) -> Result<Self, DbcError> {
        let dbc = can_dbc::Dbc::try_from(text).map_err(|e| syntax_error(file, &e))?;
        convert(&dbc, text, file)
    }

    /// The message called `name`.
    pub fn message(&self, name: &str) -> Option<&Message> {
        self.messages.iter().find(|m| m.name == name)
    }

    /// The message with identifier `id` (without extended flag) and the given id kind.
    pub fn message_by_id(&self, id: u32, extended: bool) -> Option<&Message> {
        self.messages
            .iter()
            .find(|m| m.id == id && m.extended == extended)
    }
}

/// Turns a `can-dbc` error into one line with the position pest reports (` --> line:col`).
fn syntax_error(file: &Path, e: &can_dbc::DbcError) -> DbcError {
    let text = e.to_string();
    let (mut line, mut column) = (0, 0);
    if let Some(pos) = text.find("--> ") {
        let rest = &text[pos + 4..];
        let end = rest.find(char::is_whitespace).unwrap_or(rest.len());
        let mut it = rest[..end].split(':');
        line = it.next().and_then(|s| s.parse().ok()).unwrap_or(0);
        column = it.next().and_then(|s| s.parse().ok()).unwrap_or(0);
    }
    // pest renders "= expected ..." as the last line; otherwise take the whole message.
    let message = text
        .lines()
        .rev()
        .find_map(|l| l.trim().strip_prefix("= ").map(str::to_owned))
        .unwrap_or_else(|| text.split_whitespace().collect::<Vec<_>>().join(" "));
    DbcError::Syntax {
        file: file.to_path_buf(),
        line,
        column,
        message,
    }
}

fn numeric(v: &can_dbc::NumericValue) -> f64 {
    match *v {
        can_dbc::NumericValue::Uint(u) => u as f64,
        can_dbc::NumericValue::Int(i) => i as f64,
        can_dbc::NumericValue::Double(d) => d,
    }
}

fn attr_int(v: &can_dbc::AttributeValue) -> Option<i64> {
    match *v {
        can_dbc::AttributeValue::Uint(u) => i64::try_from(u).ok(),
        can_dbc::AttributeValue::Int(i) => Some(i),
        can_dbc::AttributeValue::Double(d) => Some(d as i64),
        can_dbc::AttributeValue::String(_) => None,
    }
}

/// Whether a `VFrameFormat` value means CAN FD: enum index 14/15 or a name ending in `CAN_FD`.
fn is_fd_format(v: &can_dbc::AttributeValue) -> bool {
    match v {
        can_dbc::AttributeValue::String(s) => s.ends_with("CAN_FD"),
        other => matches!(attr_int(other), Some(14 | 15)),
    }
}

/// Position of the signal's first (MSB for Motorola, LSB for Intel) bit in a numbering where
/// the frame is one big integer: Intel → little-endian bit index, Motorola → big-endian
/// index (0 = MSB of byte 0). Returns the exclusive end in that numbering.
pub(crate) fn signal_end_bit(start_bit: u64, length: u64, order: ByteOrder) -> u64 {
    match order {
        ByteOrder::LittleEndian => start_bit + length,
        ByteOrder::BigEndian => 8 * (start_bit / 8) + (7 - start_bit % 8) + length,
    }
}

/// Vector's pseudo message that holds signals belonging to no message; not a frame.
const INDEPENDENT_SIGNALS: &str = "VECTOR__INDEPENDENT_SIG_MSG";

/// The `BO_` identifiers as written, with the message names, in file order. `can-dbc`
/// truncates a standard id to 16 bits and masks an extended one to 29, so a range check
/// needs the text.
fn raw_ids(text: &str) -> Vec<(u64, &str)> {
    text.lines()
        .filter_map(|l| {
            let mut it = l.trim_start().strip_prefix("BO_ ")?.split_whitespace();
            let id = it.next()?.parse().ok()?;
            let name = it.next()?.trim_end_matches(':');
            Some((id, name))
        })
        .collect()
}

/// The payload bits of a signal as bit masks (bit b of byte k is bit 8k + b), or the first
/// bit that falls outside `size_bytes`. Motorola signals run from their MSB (the start bit)
/// down through the byte, then on at bit 7 of the next byte (the DBC "sawtooth").
pub(crate) fn signal_bits(
    start_bit: u64,
    length: u64,
    order: ByteOrder,
    size_bytes: usize,
) -> Result<[u64; 8], u64> {
    let mut mask = [0u64; 8];
    let mut pos = start_bit;
    for _ in 0..length {
        if pos >= 8 * size_bytes as u64 {
            return Err(pos);
        }
        mask[(pos / 64) as usize] |= 1 << (pos % 64);
        pos = match order {
            ByteOrder::LittleEndian => pos + 1,
            ByteOrder::BigEndian if pos % 8 == 0 => pos + 15,
            ByteOrder::BigEndian => pos - 1,
        };
    }
    Ok(mask)
}

/// The first bit two masks share.
fn shared_bit(a: &[u64; 8], b: &[u64; 8]) -> Option<u16> {
    a.iter().zip(b).enumerate().find_map(|(w, (x, y))| {
        let both = x & y;
        (both != 0).then(|| (64 * w as u32 + both.trailing_zeros()) as u16)
    })
}

/// cantools' strict rule: no two signals share a bit, unless both are multiplexed signals of
/// different multiplexer values; the multiplexor switch shares no bit with anything.
fn check_overlaps(m: &Message, masks: &[[u64; 8]]) -> Result<(), (usize, usize, u16)> {
    for (i, a) in m.signals.iter().enumerate() {
        for (j, b) in m.signals.iter().enumerate().take(i) {
            if let (MuxRole::Multiplexed(x), MuxRole::Multiplexed(y)) = (a.mux, b.mux) {
                if x != y {
                    continue;
                }
            }
            if let Some(bit) = shared_bit(&masks[i], &masks[j]) {
                return Err((i, j, bit));
            }
        }
    }
    Ok(())
}

/// A message-level problem of message `m` in `file`.
fn message_error(file: &Path, m: &str, problem: DbcProblem) -> DbcError {
    DbcError::Message {
        file: file.to_path_buf(),
        message: m.to_owned(),
        problem,
    }
}

/// A problem of signal `s` of message `m` in `file`.
fn signal_error(file: &Path, m: &str, s: &str, problem: DbcProblem) -> DbcError {
    DbcError::Signal {
        file: file.to_path_buf(),
        message: m.to_owned(),
        signal: s.to_owned(),
        problem,
    }
}

/// A `can-dbc` identifier as the identifier and whether it is extended (29 bits).
fn message_id(id: can_dbc::MessageId) -> (u32, bool) {
    match id {
        can_dbc::MessageId::Standard(id) => (u32::from(id), false),
        can_dbc::MessageId::Extended(id) => (id, true),
    }
}

/// The parsed database checked and turned into this crate's model: messages in file order
/// (names and ids unique), then every `SIG_VALTYPE_` naming a signal that exists.
fn convert(dbc: &can_dbc::Dbc, text: &str, file: &Path) -> Result<Database, DbcError> {
    let fd_default = dbc
        .attribute_defaults
        .iter()
        .find(|d| d.name == "VFrameFormat")
        .is_some_and(|d| is_fd_format(&d.value));

    let mut messages = Vec::with_capacity(dbc.messages.len());
    let mut seen: HashMap<(u32, bool), String> = HashMap::new();
    let mut names: HashMap<&str, ()> = HashMap::new();
    let raw = raw_ids(text);
    let mut next_raw = 0;
    for m in &dbc.messages {
        if m.name == INDEPENDENT_SIGNALS {
            continue;
        }
        check_written_id(m, &raw, &mut next_raw, file)?;
        if names.insert(m.name.as_str(), ()).is_some() {
            return Err(message_error(file, &m.name, DbcProblem::DuplicateName));
        }
        let (id, extended) = message_id(m.id);
        if let Some(other) = seen.insert((id, extended), m.name.clone()) {
            return Err(message_error(
                file,
                &m.name,
                DbcProblem::DuplicateId { id, other },
            ));
        }
        messages.push(message(dbc, m, (id, extended), fd_default, file)?);
    }
    check_value_types(dbc, &messages, file)?;
    Ok(Database {
        nodes: dbc.nodes.iter().map(|n| n.0.clone()).collect(),
        messages,
    })
}

/// The identifier of `m` as written (the next of the `BO_` lines `raw` with its name, from
/// `next_raw` on; can-dbc keeps their order) fits 11 bits, or 29 when bit 31 marks it
/// extended.
fn check_written_id(
    m: &can_dbc::Message,
    raw: &[(u64, &str)],
    next_raw: &mut usize,
    file: &Path,
) -> Result<(), DbcError> {
    let Some(k) = raw[(*next_raw).min(raw.len())..]
        .iter()
        .position(|(_, n)| *n == m.name)
    else {
        return Ok(());
    };
    let (raw_id, _) = raw[*next_raw + k];
    *next_raw += k + 1;
    let extended = raw_id & (1 << 31) != 0;
    let id = raw_id & !(1 << 31);
    if id > if extended { 0x1FFF_FFFF } else { 0x7FF } {
        return Err(message_error(
            file,
            &m.name,
            DbcProblem::IdOutOfRange {
                raw: raw_id,
                id,
                extended,
            },
        ));
    }
    Ok(())
}

/// Message `m` (identifier `id`, extended or not) checked and converted: payload at most 64
/// bytes, simple multiplexing only, its signals, senders, cycle time (ms), CAN FD or not
/// (`fd_default` unless it says), no two signals sharing a bit.
fn message(
    dbc: &can_dbc::Dbc,
    m: &can_dbc::Message,
    (id, extended): (u32, bool),
    fd_default: bool,
    file: &Path,
) -> Result<Message, DbcError> {
    if m.size > 64 {
        return Err(message_error(
            file,
            &m.name,
            DbcProblem::FrameTooLong(m.size),
        ));
    }
    if dbc.extended_multiplex.iter().any(|x| x.message_id == m.id) {
        return Err(message_error(
            file,
            &m.name,
            DbcProblem::Multiplexing("extended multiplexing (SG_MUL_VAL_)"),
        ));
    }
    let size_bytes = m.size as usize;
    let mut signals = Vec::with_capacity(m.signals.len());
    let mut masks: Vec<[u64; 8]> = Vec::with_capacity(m.signals.len());
    for s in &m.signals {
        let (signal, bits) = signal(dbc, m, s, size_bytes, file)?;
        if signals.iter().any(|x: &Signal| x.name == s.name) {
            return Err(signal_error(
                file,
                &m.name,
                &s.name,
                DbcProblem::DuplicateSignal,
            ));
        }
        masks.push(bits);
        signals.push(signal);
    }
    check_multiplexor(&m.name, &signals, file)?;
    let fd = m.size > 8
        || dbc
            .message_attribute(m.id, "VFrameFormat")
            .map_or(fd_default, is_fd_format);
    let message = Message {
        id,
        extended,
        fd,
        name: m.name.clone(),
        size_bytes,
        senders: senders(dbc, m),
        signals,
        cycle_time_ms: cycle_time_ms(dbc, m),
        comment: dbc.message_comment(m.id).map(str::to_owned),
    };
    if let Err((i, j, bit)) = check_overlaps(&message, &masks) {
        return Err(signal_error(
            file,
            &message.name,
            &message.signals[i].name,
            DbcProblem::Overlap {
                other: message.signals[j].name.clone(),
                bit,
            },
        ));
    }
    Ok(message)
}

/// Signal `s` of message `m` (`size_bytes` long) checked and converted, with its payload
/// bits: 1 … 64 bits long, inside the payload, a float 32 or 64 bits long, finite non-zero
/// factor and finite offset, simple multiplexing.
fn signal(
    dbc: &can_dbc::Dbc,
    m: &can_dbc::Message,
    s: &can_dbc::Signal,
    size_bytes: usize,
    file: &Path,
) -> Result<(Signal, [u64; 8]), DbcError> {
    let err = |p| signal_error(file, &m.name, &s.name, p);
    if s.size == 0 {
        return Err(err(DbcProblem::ZeroLength));
    }
    if s.size > 64 {
        return Err(err(DbcProblem::TooLong(s.size)));
    }
    let byte_order = match s.byte_order {
        can_dbc::ByteOrder::LittleEndian => ByteOrder::LittleEndian,
        can_dbc::ByteOrder::BigEndian => ByteOrder::BigEndian,
    };
    // Every bit inside the payload (Motorola signals run down and on to the next
    // byte, Intel ones up).
    let bits = signal_bits(s.start_bit, s.size, byte_order, size_bytes);
    if bits.is_err() || signal_end_bit(s.start_bit, s.size, byte_order) > 8 * m.size {
        return Err(err(DbcProblem::SignalOutsideFrame {
            size_bytes,
            start_bit: s.start_bit,
            length: s.size,
        }));
    }
    let value_type = value_type(dbc, m, s);
    let expected = match value_type {
        ValueType::Float32 => 32,
        ValueType::Float64 => 64,
        _ => s.size,
    };
    if expected != s.size {
        return Err(err(DbcProblem::FloatLength {
            expected,
            length: s.size,
        }));
    }
    if s.factor == 0.0 || !s.factor.is_finite() || !s.offset.is_finite() {
        return Err(err(DbcProblem::BadScaling {
            factor: s.factor,
            offset: s.offset,
        }));
    }
    let mux = mux_role(s).map_err(err)?;
    let signal = Signal {
        name: s.name.clone(),
        start_bit: s.start_bit as u16,
        length: s.size as u16,
        byte_order,
        value_type,
        factor: s.factor,
        offset: s.offset,
        min: numeric(&s.min),
        max: numeric(&s.max),
        unit: s.unit.clone(),
        mux,
        comment: dbc.signal_comment(m.id, &s.name).map(str::to_owned),
    };
    Ok((signal, bits.unwrap_or_default()))
}

/// How the raw bits of signal `s` of `m` read: a float when `SIG_VALTYPE_` says so, else
/// signed or unsigned as the `SG_` line says.
fn value_type(dbc: &can_dbc::Dbc, m: &can_dbc::Message, s: &can_dbc::Signal) -> ValueType {
    let ext = dbc.extended_value_type_for_signal(m.id, &s.name);
    match (ext, s.value_type) {
        (Some(can_dbc::SignalExtendedValueType::IEEEfloat32Bit), _) => ValueType::Float32,
        (Some(can_dbc::SignalExtendedValueType::IEEEdouble64bit), _) => ValueType::Float64,
        (_, can_dbc::ValueType::Signed) => ValueType::Signed,
        (_, can_dbc::ValueType::Unsigned) => ValueType::Unsigned,
    }
}

/// The multiplexing role of signal `s`; a nested multiplexor (`mNM`) is refused.
fn mux_role(s: &can_dbc::Signal) -> Result<MuxRole, DbcProblem> {
    match s.multiplexer_indicator {
        can_dbc::MultiplexIndicator::Plain => Ok(MuxRole::Plain),
        can_dbc::MultiplexIndicator::Multiplexor => Ok(MuxRole::Multiplexor),
        can_dbc::MultiplexIndicator::MultiplexedSignal(v) => Ok(MuxRole::Multiplexed(v)),
        can_dbc::MultiplexIndicator::MultiplexorAndMultiplexedSignal(_) => Err(
            DbcProblem::Multiplexing("nested multiplexor (mNM) needs extended multiplexing"),
        ),
    }
}

/// Message `name` has at most one multiplexor switch, and one if it has multiplexed signals.
fn check_multiplexor(name: &str, signals: &[Signal], file: &Path) -> Result<(), DbcError> {
    let n_mux = signals
        .iter()
        .filter(|s| s.mux == MuxRole::Multiplexor)
        .count();
    let has_muxed = signals
        .iter()
        .any(|s| matches!(s.mux, MuxRole::Multiplexed(_)));
    if n_mux > 1 {
        return Err(message_error(
            file,
            name,
            DbcProblem::Multiplexing("more than one multiplexor switch"),
        ));
    }
    if has_muxed && n_mux == 0 {
        return Err(message_error(
            file,
            name,
            DbcProblem::Multiplexing("multiplexed signals without a multiplexor switch"),
        ));
    }
    Ok(())
}

/// The nodes that send `m`: its `BO_` transmitter, then those of `BO_TX_BU_`, each once.
fn senders(dbc: &can_dbc::Dbc, m: &can_dbc::Message) -> Vec<String> {
    let mut senders: Vec<String> = m.transmitter.iter().cloned().collect();
    for t in dbc
        .message_transmitters
        .iter()
        .filter(|t| t.message_id == m.id)
    {
        for n in &t.transmitter {
            if !senders.contains(n) {
                senders.push(n.clone());
            }
        }
    }
    senders
}

/// The `GenMsgCycleTime` of `m`, ms, when present and non-zero.
fn cycle_time_ms(dbc: &can_dbc::Dbc, m: &can_dbc::Message) -> Option<u32> {
    dbc.resolved_message_attribute(m.id, "GenMsgCycleTime")
        .and_then(attr_int)
        .filter(|&t| t > 0)
        .and_then(|t| u32::try_from(t).ok())
}

/// Every `SIG_VALTYPE_` names a signal of one of `messages`.
fn check_value_types(
    dbc: &can_dbc::Dbc,
    messages: &[Message],
    file: &Path,
) -> Result<(), DbcError> {
    for v in &dbc.signal_extended_value_type_list {
        let (id, extended) = message_id(v.message_id);
        let found = messages
            .iter()
            .any(|m| m.id == id && m.extended == extended && m.signal(&v.signal_name).is_some());
        if !found {
            let name = format!("with id {id}");
            return Err(signal_error(
                file,
                &name,
                &v.signal_name,
                DbcProblem::UnknownValType,
            ));
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    const HEAD: &str = "VERSION \"\"\n\nNS_ :\n\nBS_:\n\nBU_: EMU CTRL\n\n";

    fn load(body: &str) -> Result<Database, DbcError> {
        Database::parse(&format!("{HEAD}{body}"), Path::new("t.dbc"))
    }

    #[test]
    fn loads_model() {
        let db = load(
            "BO_ 2147483905 EXT: 8 EMU\n SG_ A M : 0|8@1+ (1,0) [0|0] \"\" CTRL\n \
             SG_ B m1 : 15|16@0- (0.5,-3) [-10|10] \"A\" CTRL\n SG_ F : 32|32@1- (1,0) [0|0] \"\" CTRL\n\n\
             BA_DEF_ BO_ \"GenMsgCycleTime\" INT 0 65535;\nBA_DEF_DEF_ \"GenMsgCycleTime\" 0;\n\
             BA_ \"GenMsgCycleTime\" BO_ 2147483905 10;\nCM_ BO_ 2147483905 \"ext\";\n\
             SIG_VALTYPE_ 2147483905 F : 1;\n",
        )
        .unwrap();
        let m = db.message("EXT").unwrap();
        assert_eq!(
            (m.id, m.extended, m.fd, m.size_bytes),
            (0x101, true, false, 8)
        );
        assert_eq!(m.cycle_time_ms, Some(10));
        assert_eq!(m.senders, ["EMU"]);
        assert_eq!(m.comment.as_deref(), Some("ext"));
        assert_eq!(m.signals[0].mux, MuxRole::Multiplexor);
        let b = m.signal("B").unwrap();
        assert_eq!(b.mux, MuxRole::Multiplexed(1));
        assert_eq!(
            (b.byte_order, b.value_type, b.factor, b.offset, b.min, b.max),
            (
                ByteOrder::BigEndian,
                ValueType::Signed,
                0.5,
                -3.0,
                -10.0,
                10.0
            )
        );
        assert_eq!(m.signal("F").unwrap().value_type, ValueType::Float32);
    }

    fn err(body: &str) -> String {
        load(body).unwrap_err().to_string()
    }

    #[test]
    fn errors_are_one_line_and_named() {
        let e = err("BO_ 1 M: 8 EMU\n SG_ S : 60|8@1+ (1,0) [0|0] \"\" CTRL\n");
        assert_eq!(
            e,
            "t.dbc: message M, signal S: signal does not fit a 8-byte frame (start bit 60, length 8)"
        );
        let e = err("BO_ 1 M: 8 EMU\n SG_ S : 0|0@1+ (1,0) [0|0] \"\" CTRL\n");
        assert!(e.contains("signal S: signal has zero length"), "{e}");
        let e = err(
            "BO_ 1 M: 8 EMU\n SG_ S : 0|16@1- (1,0) [0|0] \"\" CTRL\n\nSIG_VALTYPE_ 1 S : 2;\n",
        );
        assert!(
            e.contains("float64 signal must be 64 bits long, is 16"),
            "{e}"
        );
        let e = err("BO_ 1 M: 8 EMU\nBO_ 1 N: 8 EMU\n");
        assert_eq!(
            e,
            "t.dbc: message N: duplicate CAN id 0x1 (also used by message M)"
        );
        let e = err("BO_ 1 M: 8 EMU\n SG_ S : 57|8@0+ (1,0) [0|0] \"\" CTRL\n");
        assert!(e.contains("does not fit"), "{e}");
        let e = err("BO_ 1 M: 8 EMU\n SG_ S m3 : 0|8@1+ (1,0) [0|0] \"\" CTRL\n");
        assert!(e.contains("without a multiplexor"), "{e}");
        let e = err("BO_ 1 M 8 EMU\n");
        assert!(e.starts_with("t.dbc:"), "{e}");
        assert!(!e.contains('\n'), "{e}");
    }

    /// cantools' strict mode: overlapping signals (also over the CRC byte, and Motorola
    /// signals walked through the sawtooth) are refused; multiplexed signals of different
    /// multiplexer values may share bits; the multiplexor switch may share none.
    #[test]
    fn overlapping_signals_are_refused_unless_multiplexed_apart() {
        let e = err("BO_ 1 M: 8 EMU\n SG_ A : 0|8@1+ (1,0) [0|0] \"\" CTRL\n SG_ B : 4|8@1+ (1,0) [0|0] \"\" CTRL\n");
        assert_eq!(e, "t.dbc: message M, signal B: overlaps signal A (bit 4)");
        let e = err("BO_ 1 M: 8 EMU\n SG_ V : 48|16@1+ (1,0) [0|0] \"\" CTRL\n SG_ Crc : 56|8@1+ (1,0) [0|0] \"\" CTRL\n");
        assert!(e.contains("signal Crc: overlaps signal V (bit 56)"), "{e}");
        // Motorola 12 bits from bit 7: bits 7…0 of byte 0 and 7…4 of byte 1 (15…12).
        let e = err("BO_ 1 M: 8 EMU\n SG_ A : 7|12@0+ (1,0) [0|0] \"\" CTRL\n SG_ B : 12|4@1+ (1,0) [0|0] \"\" CTRL\n");
        assert!(e.contains("signal B: overlaps signal A (bit 12)"), "{e}");
        load("BO_ 1 M: 8 EMU\n SG_ A : 7|12@0+ (1,0) [0|0] \"\" CTRL\n SG_ B : 8|4@1+ (1,0) [0|0] \"\" CTRL\n")
            .unwrap();
        // Different multiplexer values: fine; the same value: not; the switch: never.
        let mux = |a: &str, b: &str| {
            format!("BO_ 1 M: 8 EMU\n SG_ P M : 0|4@1+ (1,0) [0|0] \"\" CTRL\n SG_ A {a} : 8|16@1+ (1,0) [0|0] \"\" CTRL\n SG_ B {b} : 16|16@1+ (1,0) [0|0] \"\" CTRL\n")
        };
        load(&mux("m0", "m1")).unwrap();
        assert!(err(&mux("m1", "m1")).contains("signal B: overlaps signal A"));
        assert!(err(&mux("m0", "")).contains("signal B: overlaps signal A"));
        let e = err("BO_ 1 M: 8 EMU\n SG_ P M : 0|4@1+ (1,0) [0|0] \"\" CTRL\n SG_ A m0 : 2|8@1+ (1,0) [0|0] \"\" CTRL\n");
        assert!(e.contains("signal A: overlaps signal P (bit 2)"), "{e}");
    }

    /// Standard ids have 11 bits, extended ids 29 (bit 31 marks them); names are unique.
    #[test]
    fn identifiers_out_of_range_and_duplicate_names_are_refused() {
        let e = err("BO_ 2048 M: 8 EMU\n");
        assert_eq!(
            e,
            "t.dbc: message M: CAN id 2048 (0x800) is out of range for a standard frame (11 bits, ≤ 0x7FF; extended ids have bit 31 set)"
        );
        // 70000 would be truncated to 16 bits (4464) by the parser: refused, not wrapped.
        assert!(err("BO_ 70000 M: 8 EMU\n").contains("0x11170"));
        load("BO_ 2047 M: 8 EMU\n").unwrap();
        load("BO_ 2684354559 M: 8 EMU\n").unwrap(); // 0x80000000 | 0x1FFFFFFF
        let e = err("BO_ 3758096385 M: 8 EMU\n"); // 0x80000000 | 0x60000001
        assert!(e.contains("out of range for an extended frame"), "{e}");
        let e = err("BO_ 1 M: 8 EMU\nBO_ 2 M: 8 EMU\n");
        assert_eq!(e, "t.dbc: message M: message name used twice");
        // Vector's pseudo message of unattached signals is not a frame.
        let db = load("BO_ 3221225472 VECTOR__INDEPENDENT_SIG_MSG: 0 Vector__XXX\n SG_ X : 0|8@1+ (1,0) [0|0] \"\" CTRL\n")
            .unwrap();
        assert!(db.messages.is_empty());
    }

    #[test]
    fn syntax_error_has_line() {
        let e = err("BO_ 1 M: 8 EMU\n SG_ S : x|8@1+ (1,0) [0|0] \"\" CTRL\n");
        assert!(!e.contains('\n'), "{e}");
        assert!(e.starts_with("t.dbc:10:"), "{e}");
    }

    #[test]
    fn unreadable_file() {
        let e = Database::from_file("/nonexistent/x.dbc")
            .unwrap_err()
            .to_string();
        assert!(
            e.starts_with("/nonexistent/x.dbc: cannot read DBC file:"),
            "{e}"
        );
    }
}
