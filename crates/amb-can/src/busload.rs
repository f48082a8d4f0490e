//! Worst-case CAN / CAN FD frame lengths (bits, with worst-case bit stuffing and the 3-bit
//! interframe space), frame times and bus load.
//!
//! **Classic CAN** (Davis, Burns, Bril, Lukkien, "Controller Area Network (CAN)
//! schedulability analysis: refuted, revisited and revised", Real-Time Systems 35, 2007,
//! eq. (3)): `bits = g + 8n + 13 + floor((g + 8n − 1) / 4)` with `g = 34` for 11-bit and
//! `g = 54` for 29-bit identifiers; `g` is the stuffable header/CRC part, 13 = CRC delimiter,
//! ACK slot, ACK delimiter, 7-bit EOF and 3-bit interframe space. 11-bit:
//! `47 + 8n + floor((33 + 8n) / 4)`.
//!
//! **CAN FD** (field lengths from ISO 11898-1:2015; stuffing bound as above, our derivation):
//!
//! * arbitration phase, nominal bit rate: SOF, 11-bit id, RRS, IDE, FDF, res, BRS = 17 bits
//!   (29-bit: SOF, 11, SRR, IDE, 18, RRS, FDF, res, BRS = 36 bits), `A`;
//! * data phase, data bit rate when BRS: ESI + 4-bit DLC + 8n data bits;
//! * dynamic stuff bits over those `A + 5 + 8n` bits: at most `floor((A + 5 + 8n − 1) / 4)`;
//!   `floor((A − 1) / 4)` of them are counted in the arbitration phase, the rest in the data
//!   phase;
//! * CRC field (data phase, fixed stuffing): 4-bit stuff count + CRC-17 (n ≤ 16) or CRC-21
//!   (n > 16) + one fixed stuff bit before the stuff count and after every 4 bits:
//!   `ceil((4 + crc) / 4)` = 6 or 7;
//! * nominal bit rate again: CRC delimiter, ACK slot, ACK delimiter, 7-bit EOF, 3-bit
//!   interframe space = 13 bits (the CRC delimiter is counted wholly at nominal: slightly
//!   pessimistic).
//!
//! FD payloads are padded to the next DLC-valid length (0–8, 12, 16, 20, 24, 32, 48, 64).

use super::codec::dlc_valid_len;

/// Worst-case length of a classic CAN data frame with `n` (≤ 8) data bytes, bits, including
/// the 3-bit interframe space.
pub fn classic_frame_bits(extended: bool, n: usize) -> u32 {
    let g = if extended { 54 } else { 34 };
    let d = 8 * n.min(8) as u32;
    g + d + 13 + (g + d - 1) / 4
}

/// Worst-case CAN FD frame length split by bit-rate phase.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FdBits {
    /// Bits at the nominal (arbitration) bit rate, incl. stuff bits and interframe space.
    pub nominal: u32,
    /// Bits at the data bit rate (with BRS), incl. stuff bits and the CRC field.
    pub data: u32,
}

/// Worst-case length of a CAN FD frame with `n` data bytes (padded to a DLC-valid length;
/// above 64 treated as 64), bits by phase.
pub fn fd_frame_bits(extended: bool, n: usize) -> FdBits {
    let n = dlc_valid_len(n).unwrap_or(64) as u32;
    let a = if extended { 36 } else { 17 };
    let dyn_data = 5 + 8 * n;
    let stuff_total = (a + dyn_data - 1) / 4;
    let stuff_arb = (a - 1) / 4;
    let crc: u32 = if n <= 16 { 17 } else { 21 };
    let crc_field = 4 + crc + (4 + crc).div_ceil(4);
    FdBits {
        nominal: a + stuff_arb + 13,
        data: dyn_data + (stuff_total - stuff_arb) + crc_field,
    }
}

/// Bit rates of a bus, bit/s.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Bitrates {
    /// Nominal (arbitration) bit rate, bit/s.
    pub nominal: f64,
    /// CAN FD data-phase bit rate, bit/s (used only for FD frames with BRS).
    pub data: f64,
}

/// A frame kind for load computation.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FrameSpec {
    /// 29-bit identifier.
    pub extended: bool,
    /// CAN FD frame.
    pub fd: bool,
    /// Bit-rate switch (FD only).
    pub brs: bool,
    /// Payload length, bytes.
    pub len: usize,
}

/// Worst-case time on the wire of one frame, seconds (incl. interframe space).
pub fn frame_time_s(f: &FrameSpec, rates: &Bitrates) -> f64 {
    if f.fd {
        let b = fd_frame_bits(f.extended, f.len);
        if f.brs {
            f64::from(b.nominal) / rates.nominal + f64::from(b.data) / rates.data
        } else {
            f64::from(b.nominal + b.data) / rates.nominal
        }
    } else {
        f64::from(classic_frame_bits(f.extended, f.len)) / rates.nominal
    }
}

/// Bus load (1.0 = 100 %): Σ frames per second × worst-case frame time.
pub fn bus_load(frames: &[(FrameSpec, f64)], rates: &Bitrates) -> f64 {
    frames
        .iter()
        .map(|(f, per_s)| per_s * frame_time_s(f, rates))
        .sum()
}

#[cfg(test)]
mod tests {
    use super::*;

    const R15: Bitrates = Bitrates {
        nominal: 1e6,
        data: 5e6,
    };

    /// 11-bit, 8 bytes: 34 + 64 + 13 + floor(97/4) = 111 + 24 = 135 bits.
    /// 29-bit, 8 bytes: 54 + 64 + 13 + floor(117/4) = 131 + 29 = 160 bits.
    /// 11-bit, 0 bytes: 34 + 13 + floor(33/4) = 47 + 8 = 55 bits.
    #[test]
    fn classic_hand_figures() {
        assert_eq!(classic_frame_bits(false, 8), 135);
        assert_eq!(classic_frame_bits(true, 8), 160);
        assert_eq!(classic_frame_bits(false, 0), 55);
        let f = FrameSpec {
            extended: false,
            fd: false,
            brs: false,
            len: 8,
        };
        assert!((frame_time_s(&f, &R15) - 135e-6).abs() < 1e-12);
    }

    /// 11-bit FD, 64 bytes: nominal 17 + floor(16/4)=4 + 13 = 34; data: dynamic
    /// 5 + 512 = 517, stuff floor((17+517−1)/4) − 4 = 133 − 4 = 129, CRC field
    /// 4 + 21 + ceil(25/4)=7 = 32 → 517 + 129 + 32 = 678. At 1/5 Mbit/s:
    /// 34 µs + 135.6 µs = 169.6 µs.
    /// 11-bit FD, 8 bytes: data 69 + (floor(85/4)=21 − 4) + 4 + 17 + 6 = 113.
    /// 29-bit FD, 64 bytes: nominal 36 + floor(35/4)=8 + 13 = 57; data 517 +
    /// (floor(552/4)=138 − 8) + 32 = 679.
    /// 11-bit FD, 10 bytes → padded to 12: data 101 + (floor(117/4)=29 − 4) + 27 = 153.
    #[test]
    fn fd_hand_figures() {
        assert_eq!(
            fd_frame_bits(false, 64),
            FdBits {
                nominal: 34,
                data: 678
            }
        );
        assert_eq!(fd_frame_bits(false, 8).data, 113);
        assert_eq!(
            fd_frame_bits(true, 64),
            FdBits {
                nominal: 57,
                data: 679
            }
        );
        assert_eq!(fd_frame_bits(false, 10).data, 153);
        let f = FrameSpec {
            extended: false,
            fd: true,
            brs: true,
            len: 64,
        };
        assert!((frame_time_s(&f, &R15) - 169.6e-6).abs() < 1e-12);
        // Two such frames per 200 µs period (5 kHz each way): 2 × 5000 × 169.6 µs = 1.696.
        assert!((bus_load(&[(f, 10_000.0)], &R15) - 1.696).abs() < 1e-9);
        let no_brs = FrameSpec { brs: false, ..f };
        assert!((frame_time_s(&no_brs, &R15) - 712e-6).abs() < 1e-12);
    }
}
