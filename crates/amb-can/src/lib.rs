//! CAN layer of the I/O shell: DBC databases, the real-time signal codec, CRC-8 for frame
//! protection, the `candump -l` log format, bus-load arithmetic, the rig mapping of model
//! quantities to signals, frame transports and the traffic logger.
//!
//! Start-up code loads a DBC with [`Database::from_file`], looks messages and signals up by
//! name once, and compiles them into [`MessagePlan`]s / [`SignalPlan`]s. The real-time loop then
//! only calls [`encode`] / [`decode`] on fixed plans and byte slices: no string look-ups and no
//! allocation per frame.

pub mod bus_timing;
pub mod busload;
pub mod candump;
pub mod codec;
pub mod crc;
pub mod dbc;
pub mod error;
pub mod frame;
pub mod mapping;
pub mod traffic_log;
pub mod transport;
pub mod version;

pub use codec::{
    decode, decode_raw, decode_raw_signed, dlc_valid_len, encode, encode_raw, MessagePlan,
    SignalPlan,
};
pub use crc::crc8_j1850;
pub use dbc::{ByteOrder, Database, Message, MuxRole, Signal, ValueType};
pub use error::{DbcError, DbcProblem};
pub use frame::Frame;
