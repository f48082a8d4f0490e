//! The CAN frame every layer passes around: classic or FD, 11- or 29-bit identifier, at most
//! 64 payload bytes inline (no allocation).

use crate::codec::len_to_dlc;

/// A CAN or CAN FD frame: what the transports carry, the codec fills and the traffic log
/// writes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Frame {
    /// Identifier without flags (11 or 29 bits).
    pub id: u32,
    /// 29-bit identifier.
    pub extended: bool,
    /// CAN FD frame (`##` in the log).
    pub fd: bool,
    /// FD bit-rate switch.
    pub brs: bool,
    /// FD error-state indicator.
    pub esi: bool,
    /// Classic remote frame (no data; `len` is the requested length).
    pub rtr: bool,
    /// Payload length, bytes (classic 0–8, FD DLC-valid up to 64).
    pub len: u8,
    /// Payload; bytes past `len` are zero.
    pub data: [u8; 64],
}

impl Frame {
    /// A classic data frame; `None` if `data` is longer than 8 bytes or the id too large.
    pub fn classic(id: u32, extended: bool, data: &[u8]) -> Option<Self> {
        Self::new(id, extended, false, false, data).filter(|_| data.len() <= 8)
    }

    /// A CAN FD frame; `None` unless `data.len()` is DLC-valid (0–8, 12, …, 64).
    pub fn fd(id: u32, extended: bool, brs: bool, data: &[u8]) -> Option<Self> {
        Self::new(id, extended, true, brs, data)
    }

    fn new(id: u32, extended: bool, fd: bool, brs: bool, data: &[u8]) -> Option<Self> {
        let max_id = if extended { 0x1FFF_FFFF } else { 0x7FF };
        if id > max_id || len_to_dlc(data.len()).is_none() {
            return None;
        }
        let mut d = [0u8; 64];
        d[..data.len()].copy_from_slice(data);
        Some(Frame {
            id,
            extended,
            fd,
            brs: fd && brs,
            esi: false,
            rtr: false,
            len: data.len() as u8,
            data: d,
        })
    }

    /// The payload, `len` bytes.
    pub fn payload(&self) -> &[u8] {
        &self.data[..usize::from(self.len)]
    }
}
