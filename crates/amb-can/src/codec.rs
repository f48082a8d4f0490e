//! Real-time signal codec: DBC signals compiled into fixed [`SignalPlan`]s, encoded into and
//! decoded from frame payloads with no allocation and no look-ups per frame.
//!
//! Conventions follow cantools bit for bit (checked by `tests/codec_cantools.rs`):
//!
//! * Intel start bit = LSB, bit `i` is bit `i % 8` of byte `i / 8`;
//! * Motorola start bit = MSB in the DBC sawtooth numbering; the signal then runs towards
//!   less significant bits: bit 0 of a byte continues with bit 7 of the next byte;
//! * physical = raw × factor + offset; encode computes raw = (physical − offset) / factor and
//!   rounds half to even (Python `round`) for integer signals;
//! * identity scaling (factor 1, offset 0) returns the raw value unchanged on decode.

use std::fmt;

use super::dbc::{signal_end_bit, ByteOrder, Message, MuxRole, Signal, ValueType};
use super::error::{DbcError, DbcProblem};

/// Payload lengths a CAN FD DLC can express, bytes.
pub const FD_LENGTHS: [usize; 16] = [0, 1, 2, 3, 4, 5, 6, 7, 8, 12, 16, 20, 24, 32, 48, 64];

/// Smallest DLC-valid payload length (0–8, 12, 16, 20, 24, 32, 48, 64) that holds `n` bytes;
/// `None` above 64.
pub fn dlc_valid_len(n: usize) -> Option<usize> {
    FD_LENGTHS.iter().copied().find(|&l| l >= n)
}

/// DLC code (0..=15) of a DLC-valid payload length; `None` for other lengths.
pub fn len_to_dlc(len: usize) -> Option<u8> {
    FD_LENGTHS.iter().position(|&l| l == len).map(|p| p as u8)
}

/// Payload length of a CAN FD DLC code (values above 15 are treated as 15).
pub fn dlc_to_len(dlc: u8) -> usize {
    FD_LENGTHS[usize::from(dlc.min(15))]
}

/// The payload is shorter than the signal or message needs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FrameTooShort {
    /// Bytes needed.
    pub needed: usize,
    /// Bytes given.
    pub got: usize,
}

impl fmt::Display for FrameTooShort {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "frame too short: {} bytes, need {}",
            self.got, self.needed
        )
    }
}

impl std::error::Error for FrameTooShort {}

/// Outcome of an encode.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[must_use]
pub enum Encoded {
    /// The value was encoded as given (after rounding to the resolution).
    Exact,
    /// The value was outside `[min, max]` or outside the raw range (or NaN for an integer
    /// signal, encoded as raw 0) and was saturated.
    Clamped,
}

/// Run of bits of one signal inside one payload byte.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
struct Segment {
    /// Byte index in the payload.
    byte: u8,
    /// Bit position (0 = LSB) of the run's lowest bit inside the byte.
    shift: u8,
    /// Right-aligned mask of the run (width ≤ 8 bits).
    mask: u8,
    /// Raw-value bit that lands on `shift`.
    raw_shift: u8,
}

/// A signal compiled for the real-time loop: byte segments, masks and scaling precomputed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SignalPlan {
    segs: [Segment; 9],
    nsegs: u8,
    length: u8,
    bytes_needed: u8,
    value_type: ValueType,
    factor: f64,
    offset: f64,
    min: f64,
    max: f64,
    has_range: bool,
    identity: bool,
}

impl SignalPlan {
    /// Compiles `sig` for a payload of `size_bytes` bytes.
    pub fn compile(sig: &Signal, size_bytes: usize) -> Result<Self, DbcProblem> {
        let (start, len) = (u64::from(sig.start_bit), u64::from(sig.length));
        if len == 0 {
            return Err(DbcProblem::ZeroLength);
        }
        if len > 64 {
            return Err(DbcProblem::TooLong(len));
        }
        let bits = 8 * size_bytes as u64;
        if size_bytes > 64 || start >= bits || signal_end_bit(start, len, sig.byte_order) > bits {
            return Err(DbcProblem::SignalOutsideFrame {
                size_bytes,
                start_bit: start,
                length: len,
            });
        }
        let expected = match sig.value_type {
            ValueType::Float32 => 32,
            ValueType::Float64 => 64,
            _ => len,
        };
        if expected != len {
            return Err(DbcProblem::FloatLength {
                expected,
                length: len,
            });
        }
        if sig.factor == 0.0 || !sig.factor.is_finite() || !sig.offset.is_finite() {
            return Err(DbcProblem::BadScaling {
                factor: sig.factor,
                offset: sig.offset,
            });
        }
        let mut segs = [Segment::default(); 9];
        let mut nsegs = 0usize;
        let mut bytes_needed = 0u8;
        for k in 0..len {
            let (byte, bit) = match sig.byte_order {
                ByteOrder::LittleEndian => ((start + k) / 8, (start + k) % 8),
                ByteOrder::BigEndian => {
                    let q = 8 * (start / 8) + (7 - start % 8) + (len - 1 - k);
                    (q / 8, 7 - q % 8)
                }
            };
            let (byte, bit) = (byte as u8, bit as u8);
            bytes_needed = bytes_needed.max(byte + 1);
            match segs[..nsegs].last_mut() {
                Some(s) if s.byte == byte => s.mask = (s.mask << 1) | 1,
                _ => {
                    segs[nsegs] = Segment {
                        byte,
                        shift: bit,
                        mask: 1,
                        raw_shift: k as u8,
                    };
                    nsegs += 1;
                }
            }
        }
        Ok(SignalPlan {
            segs,
            nsegs: nsegs as u8,
            length: len as u8,
            bytes_needed,
            value_type: sig.value_type,
            factor: sig.factor,
            offset: sig.offset,
            min: sig.min,
            max: sig.max,
            has_range: !(sig.min == 0.0 && sig.max == 0.0),
            identity: sig.factor == 1.0 && sig.offset == 0.0,
        })
    }

    /// Signal length, bits.
    pub fn length(&self) -> u32 {
        u32::from(self.length)
    }

    /// Bytes a payload must have for this signal.
    pub fn bytes_needed(&self) -> usize {
        usize::from(self.bytes_needed)
    }

    /// Value interpretation.
    pub fn value_type(&self) -> ValueType {
        self.value_type
    }

    /// Physical resolution (|factor|), in the signal's unit.
    pub fn resolution(&self) -> f64 {
        self.factor.abs()
    }

    /// Mask of all raw bits (low `length` bits set).
    fn raw_mask(&self) -> u64 {
        u64::MAX >> (64 - u32::from(self.length))
    }

    /// Raw range as f64 (inclusive): unsigned `[0, 2^n − 1]`, signed `[−2^(n−1), 2^(n−1) − 1]`.
    fn raw_to_bits(&self, raw_f: f64) -> (u64, Encoded) {
        let n = u32::from(self.length);
        if raw_f.is_nan() {
            return (0, Encoded::Clamped);
        }
        match self.value_type {
            ValueType::Signed => {
                let lo = -(2f64.powi(n as i32 - 1));
                let hi_excl = 2f64.powi(n as i32 - 1);
                if raw_f < lo {
                    (
                        (i64::MIN >> (64 - n)) as u64 & self.raw_mask(),
                        Encoded::Clamped,
                    )
                } else if raw_f >= hi_excl {
                    ((i64::MAX >> (64 - n)) as u64, Encoded::Clamped)
                } else {
                    ((raw_f as i64) as u64 & self.raw_mask(), Encoded::Exact)
                }
            }
            _ => {
                let hi_excl = 2f64.powi(n as i32);
                if raw_f < 0.0 {
                    (0, Encoded::Clamped)
                } else if raw_f >= hi_excl {
                    (self.raw_mask(), Encoded::Clamped)
                } else {
                    (raw_f as u64, Encoded::Exact)
                }
            }
        }
    }
}

/// Writes the low `length` bits of `raw` into the signal's bits of `data`; other bits are left
/// untouched. For signed signals pass the two's-complement bits (`i as u64`).
#[inline]
pub fn encode_raw(plan: &SignalPlan, raw: u64, data: &mut [u8]) -> Result<(), FrameTooShort> {
    if data.len() < plan.bytes_needed() {
        return Err(FrameTooShort {
            needed: plan.bytes_needed(),
            got: data.len(),
        });
    }
    for s in &plan.segs[..usize::from(plan.nsegs)] {
        let v = ((raw >> s.raw_shift) as u8) & s.mask;
        let b = &mut data[usize::from(s.byte)];
        *b = (*b & !(s.mask << s.shift)) | (v << s.shift);
    }
    Ok(())
}

/// Reads the signal's raw bits from `data`, zero-extended.
#[inline]
pub fn decode_raw(plan: &SignalPlan, data: &[u8]) -> Result<u64, FrameTooShort> {
    if data.len() < plan.bytes_needed() {
        return Err(FrameTooShort {
            needed: plan.bytes_needed(),
            got: data.len(),
        });
    }
    let mut raw = 0u64;
    for s in &plan.segs[..usize::from(plan.nsegs)] {
        let v = (data[usize::from(s.byte)] >> s.shift) & s.mask;
        raw |= u64::from(v) << s.raw_shift;
    }
    Ok(raw)
}

/// Reads the signal's raw bits from `data`, sign-extended from the signal length.
#[inline]
pub fn decode_raw_signed(plan: &SignalPlan, data: &[u8]) -> Result<i64, FrameTooShort> {
    let sh = 64 - u32::from(plan.length);
    Ok(((decode_raw(plan, data)? << sh) as i64) >> sh)
}

/// Encodes the physical `value` (in the signal's unit) into `data`, leaving bits outside
/// the signal untouched. Out-of-range values are saturated and reported as
/// [`Encoded::Clamped`].
#[inline]
pub fn encode(plan: &SignalPlan, value: f64, data: &mut [u8]) -> Result<Encoded, FrameTooShort> {
    let mut status = Encoded::Exact;
    let mut v = value;
    if plan.has_range {
        if v < plan.min {
            v = plan.min;
            status = Encoded::Clamped;
        } else if v > plan.max {
            v = plan.max;
            status = Encoded::Clamped;
        }
    }
    let raw = (v - plan.offset) / plan.factor;
    let bits = match plan.value_type {
        ValueType::Float32 => {
            let f = raw as f32;
            if f.is_infinite() && raw.is_finite() {
                status = Encoded::Clamped;
            }
            u64::from(f.to_bits())
        }
        ValueType::Float64 => raw.to_bits(),
        ValueType::Unsigned | ValueType::Signed => {
            let (bits, st) = plan.raw_to_bits(raw.round_ties_even());
            if st == Encoded::Clamped {
                status = Encoded::Clamped;
            }
            bits
        }
    };
    encode_raw(plan, bits, data)?;
    Ok(status)
}

/// Decodes the physical value (in the signal's unit) from `data`.
#[inline]
pub fn decode(plan: &SignalPlan, data: &[u8]) -> Result<f64, FrameTooShort> {
    let raw = match plan.value_type {
        ValueType::Unsigned => decode_raw(plan, data)? as f64,
        ValueType::Signed => decode_raw_signed(plan, data)? as f64,
        ValueType::Float32 => f64::from(f32::from_bits(decode_raw(plan, data)? as u32)),
        ValueType::Float64 => f64::from_bits(decode_raw(plan, data)?),
    };
    Ok(if plan.identity {
        raw
    } else {
        raw * plan.factor + plan.offset
    })
}

/// A message compiled for the real-time loop: id, payload length and signal plans in DBC
/// order. Look signals up by name once with [`MessagePlan::signal_index`].
#[derive(Debug, Clone, PartialEq)]
pub struct MessagePlan {
    /// CAN identifier without the extended flag.
    pub id: u32,
    /// 29-bit identifier.
    pub extended: bool,
    /// CAN FD frame.
    pub fd: bool,
    /// Payload length, bytes.
    pub len: usize,
    /// Message name (for start-up and diagnostics only).
    pub name: String,
    names: Vec<String>,
    plans: Vec<SignalPlan>,
    mux: Vec<MuxRole>,
    mux_index: Option<usize>,
}

impl MessagePlan {
    /// Compiles all signals of `msg`.
    pub fn compile(msg: &Message) -> Result<Self, DbcError> {
        let mut plans = Vec::with_capacity(msg.signals.len());
        let mut mux_index = None;
        for (i, s) in msg.signals.iter().enumerate() {
            plans.push(SignalPlan::compile(s, msg.size_bytes).map_err(|problem| {
                DbcError::Plan {
                    message: msg.name.clone(),
                    signal: s.name.clone(),
                    problem,
                }
            })?);
            if s.mux == MuxRole::Multiplexor {
                if mux_index.is_some() {
                    return Err(DbcError::Plan {
                        message: msg.name.clone(),
                        signal: s.name.clone(),
                        problem: DbcProblem::Multiplexing("more than one multiplexor switch"),
                    });
                }
                mux_index = Some(i);
            }
        }
        Ok(MessagePlan {
            id: msg.id,
            extended: msg.extended,
            fd: msg.fd,
            len: msg.size_bytes,
            name: msg.name.clone(),
            names: msg.signals.iter().map(|s| s.name.clone()).collect(),
            plans,
            mux: msg.signals.iter().map(|s| s.mux).collect(),
            mux_index,
        })
    }

    /// Number of signals.
    pub fn len_signals(&self) -> usize {
        self.plans.len()
    }

    /// Index of the signal called `name` (start-up only: a string search).
    pub fn signal_index(&self, name: &str) -> Option<usize> {
        self.names.iter().position(|n| n == name)
    }

    /// Name of signal `i`.
    pub fn signal_name(&self, i: usize) -> &str {
        &self.names[i]
    }

    /// The plan of signal `i` (panics if `i >= len_signals()`, a programming error).
    pub fn signal(&self, i: usize) -> &SignalPlan {
        &self.plans[i]
    }

    /// Index of the multiplexor switch, if the message is multiplexed.
    pub fn mux_index(&self) -> Option<usize> {
        self.mux_index
    }

    /// Whether signal `i` is present when the multiplexor reads `mux_value` (plain signals and
    /// the switch always are).
    pub fn is_active(&self, i: usize, mux_value: Option<u64>) -> bool {
        match self.mux[i] {
            MuxRole::Plain | MuxRole::Multiplexor => true,
            MuxRole::Multiplexed(v) => mux_value == Some(v),
        }
    }

    /// Encodes a whole frame: zeroes `data[..len]`, then encodes every active signal from
    /// `values` (indexed like the signals; the multiplexor's value selects the active set).
    /// Returns how many signals were clamped.
    pub fn encode(&self, values: &[f64], data: &mut [u8]) -> Result<usize, FrameTooShort> {
        if data.len() < self.len || values.len() < self.plans.len() {
            return Err(FrameTooShort {
                needed: self.len,
                got: data.len(),
            });
        }
        data[..self.len].fill(0);
        let mux_value = match self.mux_index {
            Some(m) => {
                let _ = encode(&self.plans[m], values[m], data)?;
                Some(decode_raw(&self.plans[m], data)?)
            }
            None => None,
        };
        let mut clamped = 0;
        for (i, p) in self.plans.iter().enumerate() {
            if self.is_active(i, mux_value) && encode(p, values[i], data)? == Encoded::Clamped {
                clamped += 1;
            }
        }
        Ok(clamped)
    }

    /// Decodes a whole frame into `out` (indexed like the signals); inactive multiplexed
    /// signals are set to NaN. Returns the multiplexor's raw value, if any.
    pub fn decode(&self, data: &[u8], out: &mut [f64]) -> Result<Option<u64>, FrameTooShort> {
        if data.len() < self.len || out.len() < self.plans.len() {
            return Err(FrameTooShort {
                needed: self.len,
                got: data.len(),
            });
        }
        let mux_value = match self.mux_index {
            Some(m) => Some(decode_raw(&self.plans[m], data)?),
            None => None,
        };
        for (i, p) in self.plans.iter().enumerate() {
            out[i] = if self.is_active(i, mux_value) {
                decode(p, data)?
            } else {
                f64::NAN
            };
        }
        Ok(mux_value)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sig(start: u16, len: u16, order: ByteOrder, vt: ValueType) -> Signal {
        Signal {
            name: "s".into(),
            start_bit: start,
            length: len,
            byte_order: order,
            value_type: vt,
            factor: 1.0,
            offset: 0.0,
            min: 0.0,
            max: 0.0,
            unit: String::new(),
            mux: MuxRole::Plain,
            comment: None,
        }
    }

    #[test]
    fn intel_and_motorola_16_bit() {
        let p = SignalPlan::compile(&sig(0, 16, ByteOrder::LittleEndian, ValueType::Unsigned), 8)
            .unwrap();
        let mut d = [0u8; 8];
        assert_eq!(encode(&p, f64::from(0x1234), &mut d), Ok(Encoded::Exact));
        assert_eq!(d[..2], [0x34, 0x12]);
        let p =
            SignalPlan::compile(&sig(7, 16, ByteOrder::BigEndian, ValueType::Unsigned), 8).unwrap();
        let mut d = [0u8; 8];
        encode_raw(&p, 0x1234, &mut d).unwrap();
        assert_eq!(d[..2], [0x12, 0x34]);
        assert_eq!(decode_raw(&p, &d), Ok(0x1234));
    }

    /// Motorola, 12 bits, MSB at bit 3 of byte 0: bits 3..0 of byte 0 hold the top nibble,
    /// byte 1 holds the low byte.
    #[test]
    fn motorola_unaligned() {
        let p =
            SignalPlan::compile(&sig(3, 12, ByteOrder::BigEndian, ValueType::Unsigned), 2).unwrap();
        let mut d = [0xF0u8, 0];
        encode_raw(&p, 0xABC, &mut d).unwrap();
        assert_eq!(d, [0xFA, 0xBC]);
        assert_eq!(decode_raw(&p, &d), Ok(0xABC));
    }

    #[test]
    fn signed_clamp_and_rounding() {
        let mut s = sig(4, 8, ByteOrder::LittleEndian, ValueType::Signed);
        s.factor = 0.5;
        let p = SignalPlan::compile(&s, 2).unwrap();
        let mut d = [0u8; 2];
        assert_eq!(encode(&p, -1.25, &mut d), Ok(Encoded::Exact)); // raw -2.5 → -2 (ties even)
        assert_eq!(decode_raw_signed(&p, &d), Ok(-2));
        assert_eq!(decode(&p, &d), Ok(-1.0));
        assert_eq!(encode(&p, 100.0, &mut d), Ok(Encoded::Clamped));
        assert_eq!(decode(&p, &d), Ok(63.5));
        assert_eq!(encode(&p, -100.0, &mut d), Ok(Encoded::Clamped));
        assert_eq!(decode(&p, &d), Ok(-64.0));
        assert_eq!(encode(&p, f64::NAN, &mut d), Ok(Encoded::Clamped));
        s.min = -1.0;
        s.max = 2.0;
        let p = SignalPlan::compile(&s, 2).unwrap();
        assert_eq!(encode(&p, 3.0, &mut d), Ok(Encoded::Clamped));
        assert_eq!(decode(&p, &d), Ok(2.0));
    }

    #[test]
    fn short_frame_and_bad_layouts_do_not_panic() {
        let p = SignalPlan::compile(&sig(56, 8, ByteOrder::LittleEndian, ValueType::Unsigned), 8)
            .unwrap();
        assert_eq!(
            decode(&p, &[0; 4]),
            Err(FrameTooShort { needed: 8, got: 4 })
        );
        assert!(encode(&p, 1.0, &mut [0; 7]).is_err());
        for s in [
            sig(60, 8, ByteOrder::LittleEndian, ValueType::Unsigned),
            sig(0, 0, ByteOrder::LittleEndian, ValueType::Unsigned),
            sig(0, 65, ByteOrder::LittleEndian, ValueType::Unsigned),
            sig(0, 16, ByteOrder::LittleEndian, ValueType::Float32),
            sig(56, 2, ByteOrder::BigEndian, ValueType::Unsigned),
        ] {
            assert!(SignalPlan::compile(&s, 8).is_err(), "{s:?}");
        }
    }

    #[test]
    fn float_signals() {
        let p = SignalPlan::compile(&sig(8, 32, ByteOrder::LittleEndian, ValueType::Float32), 5)
            .unwrap();
        let mut d = [0u8; 5];
        assert_eq!(encode(&p, 1.5, &mut d), Ok(Encoded::Exact));
        assert_eq!(d[1..], 1.5f32.to_le_bytes());
        assert_eq!(decode(&p, &d), Ok(1.5));
        let p =
            SignalPlan::compile(&sig(7, 64, ByteOrder::BigEndian, ValueType::Float64), 8).unwrap();
        let mut d = [0u8; 8];
        assert_eq!(encode(&p, -0.1, &mut d), Ok(Encoded::Exact));
        assert_eq!(d, (-0.1f64).to_be_bytes());
        assert_eq!(decode(&p, &d), Ok(-0.1));
    }

    #[test]
    fn dlc_lengths() {
        assert_eq!(dlc_valid_len(9), Some(12));
        assert_eq!(dlc_valid_len(64), Some(64));
        assert_eq!(dlc_valid_len(65), None);
        assert_eq!(len_to_dlc(48), Some(14));
        assert_eq!(len_to_dlc(10), None);
        assert_eq!(dlc_to_len(15), 64);
    }
}
