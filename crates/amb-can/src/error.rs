//! Typed errors of DBC loading and plan compilation. Each renders as one line that names the
//! file and, where relevant, the message and the signal.

use std::path::PathBuf;

/// What is wrong with one message or signal of a DBC file.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DbcProblem {
    /// The signal's bits do not lie inside the message's payload.
    #[error(
        "signal does not fit a {size_bytes}-byte frame (start bit {start_bit}, length {length})"
    )]
    SignalOutsideFrame {
        /// Payload length of the message, bytes.
        size_bytes: usize,
        /// DBC start bit.
        start_bit: u64,
        /// Signal length, bits.
        length: u64,
    },
    /// A signal of zero bits.
    #[error("signal has zero length")]
    ZeroLength,
    /// A signal longer than 64 bits.
    #[error("signal length {0} exceeds 64 bits")]
    TooLong(u64),
    /// A `SIG_VALTYPE_` float signal whose length is not 32 (float32) or 64 (float64).
    #[error("IEEE float{expected} signal must be {expected} bits long, is {length}")]
    FloatLength {
        /// Required length, bits.
        expected: u64,
        /// Declared length, bits.
        length: u64,
    },
    /// Factor of zero or not finite, offset not finite.
    #[error("invalid scaling: factor {factor}, offset {offset}")]
    BadScaling {
        /// Declared factor.
        factor: f64,
        /// Declared offset.
        offset: f64,
    },
    /// Payload longer than the 64 bytes of CAN FD.
    #[error("frame size {0} bytes exceeds 64")]
    FrameTooLong(u64),
    /// Two messages with the same CAN identifier.
    #[error("duplicate CAN id 0x{id:X} (also used by message {other})")]
    DuplicateId {
        /// The identifier, without the extended flag.
        id: u32,
        /// Name of the earlier message with the same id.
        other: String,
    },
    /// A message identifier out of its range: standard ids are 11 bits (≤ 0x7FF), extended
    /// ids 29 bits (≤ 0x1FFFFFFF; the DBC sets bit 31 to mark them).
    #[error("CAN id {raw} (0x{id:X}) is out of range for {}", if *extended { "an extended frame (29 bits, ≤ 0x1FFFFFFF)" } else { "a standard frame (11 bits, ≤ 0x7FF; extended ids have bit 31 set)" })]
    IdOutOfRange {
        /// The identifier as written in the DBC.
        raw: u64,
        /// The identifier without the extended flag.
        id: u64,
        /// Bit 31 was set: an extended identifier.
        extended: bool,
    },
    /// Two messages with the same name.
    #[error("message name used twice")]
    DuplicateName,
    /// Two signals share a bit, and they are not multiplexed signals of different multiplexer
    /// values (which are never in one frame together).
    #[error("overlaps signal {other} (bit {bit})")]
    Overlap {
        /// The earlier signal.
        other: String,
        /// A shared bit, in the DBC's numbering (byte × 8 + bit in the byte).
        bit: u16,
    },
    /// Two signals of one message with the same name.
    #[error("duplicate signal name")]
    DuplicateSignal,
    /// Multiplexed signals but no (or more than one) multiplexor switch, or extended
    /// multiplexing (`SG_MUL_VAL_`), which this crate does not support.
    #[error("unsupported multiplexing: {0}")]
    Multiplexing(&'static str),
    /// A `SIG_VALTYPE_` line names a signal or message that does not exist.
    #[error("SIG_VALTYPE_ refers to an unknown signal")]
    UnknownValType,
    /// A look-up by name found nothing.
    #[error("not found")]
    NotFound,
}

/// An error while loading a DBC file or compiling plans from it.
#[derive(Debug, thiserror::Error)]
pub enum DbcError {
    /// The file could not be read.
    #[error("{}: cannot read DBC file: {source}", file.display())]
    Read {
        /// The DBC file.
        file: PathBuf,
        /// The operating-system error.
        #[source]
        source: std::io::Error,
    },
    /// `can-dbc` rejected the text. `line`/`column` are 1-based, 0 when unknown.
    #[error("{}:{line}:{column}: DBC syntax error: {message}", file.display())]
    Syntax {
        /// The DBC file.
        file: PathBuf,
        /// 1-based line (0 when the parser gave no position).
        line: usize,
        /// 1-based column (0 when unknown).
        column: usize,
        /// The parser's message, condensed to one line.
        message: String,
    },
    /// A message-level problem.
    #[error("{}: message {message}: {problem}", file.display())]
    Message {
        /// The DBC file.
        file: PathBuf,
        /// Message name.
        message: String,
        /// What is wrong.
        problem: DbcProblem,
    },
    /// A signal-level problem.
    #[error("{}: message {message}, signal {signal}: {problem}", file.display())]
    Signal {
        /// The DBC file.
        file: PathBuf,
        /// Message name.
        message: String,
        /// Signal name.
        signal: String,
        /// What is wrong.
        problem: DbcProblem,
    },
    /// A hand-built [`Signal`](super::Signal) or [`Message`](super::Message) that cannot be
    /// compiled into a plan (databases from [`Database::from_file`](super::Database) are
    /// validated already).
    #[error("message {message}, signal {signal}: {problem}")]
    Plan {
        /// Message name.
        message: String,
        /// Signal name (empty for message-level problems).
        signal: String,
        /// What is wrong.
        problem: DbcProblem,
    },
}
