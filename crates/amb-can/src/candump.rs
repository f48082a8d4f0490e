//! The `candump -l` log format (as written by can-utils `candump -l`, replayed by
//! `canplayer`, read by `cantools decode`):
//!
//! ```text
//! (1700000000.123456) vcan0 123#DEADBEEF        classic, 11-bit id: 3 hex digits
//! (1700000000.123456) vcan0 1ABCDEF0#00         classic, 29-bit id: 8 hex digits
//! (1700000000.123456) vcan0 123#R               remote frame (optional length digit)
//! (1700000000.123456) vcan0 123##1DEADBEEF      CAN FD: flags nibble, then data
//! ```
//!
//! Seconds are written zero-padded to 10 digits and microseconds to 6, data bytes as upper-
//! case hex. The FD flags nibble is BRS = 1, ESI = 2 (can-utils may also show FDF = 4; the
//! reader accepts it, the writer emits only BRS/ESI). The writer formats into a stack
//! buffer: no allocation per frame.

use std::fmt;
use std::io::{self, BufRead};

use crate::codec::len_to_dlc;
use crate::frame::Frame;

/// Longest line the writer produces: timestamp, 32-byte interface, 8-digit id, `##F`,
/// 128 hex digits, newline.
pub const MAX_LINE: usize = 1 + 20 + 1 + 6 + 2 + 32 + 1 + 8 + 3 + 128 + 1;

/// One parsed log line; `iface` borrows from the line.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct LogLine<'a> {
    /// Timestamp, microseconds since the Unix epoch (or since start for relative logs).
    pub timestamp_us: u64,
    /// Interface name, e.g. `vcan0`.
    pub iface: &'a str,
    /// The frame.
    pub frame: Frame,
}

/// Why a log line was rejected.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum LineError {
    /// Not `(seconds.micros) iface frame`.
    #[error("expected '(seconds.micros) interface frame'")]
    Layout,
    /// Bad timestamp.
    #[error("bad timestamp")]
    Timestamp,
    /// Bad identifier (not 3 or 8 hex digits, or out of range).
    #[error("bad CAN id")]
    Id,
    /// An error frame (id with the CAN_ERR_FLAG); not supported.
    #[error("error frame (not supported)")]
    ErrorFrame,
    /// Bad payload hex, odd digit count, or a length classic/FD cannot carry.
    #[error("bad payload")]
    Data,
    /// A line longer than any candump line ([`MAX_READ`] bytes); skipped.
    #[error("line longer than {MAX_READ} bytes")]
    TooLong,
    /// A line that is not UTF-8 text.
    #[error("line is not UTF-8 text")]
    Encoding,
}

const HEX: &[u8; 16] = b"0123456789ABCDEF";

/// Fixed-capacity line buffer.
struct LineBuf {
    buf: [u8; MAX_LINE],
    n: usize,
}

impl LineBuf {
    fn push(&mut self, b: u8) -> Result<(), fmt::Error> {
        *self.buf.get_mut(self.n).ok_or(fmt::Error)? = b;
        self.n += 1;
        Ok(())
    }
    fn push_str(&mut self, s: &str) -> Result<(), fmt::Error> {
        let end = self.n + s.len();
        self.buf
            .get_mut(self.n..end)
            .ok_or(fmt::Error)?
            .copy_from_slice(s.as_bytes());
        self.n = end;
        Ok(())
    }
    /// Decimal, left-padded with zeros to `width`.
    fn push_dec(&mut self, mut v: u64, width: usize) -> Result<(), fmt::Error> {
        let mut tmp = [b'0'; 20];
        let mut i = 20;
        loop {
            i -= 1;
            tmp[i] = b'0' + (v % 10) as u8;
            v /= 10;
            if v == 0 {
                break;
            }
        }
        let start = i.min(20 - width.min(20));
        for &b in &tmp[start..] {
            self.push(b)?;
        }
        Ok(())
    }
    fn push_hex(&mut self, v: u32, digits: u32) -> Result<(), fmt::Error> {
        for k in (0..digits).rev() {
            self.push(HEX[((v >> (4 * k)) & 0xF) as usize])?;
        }
        Ok(())
    }
}

fn format_line(timestamp_us: u64, iface: &str, f: &Frame) -> Result<LineBuf, fmt::Error> {
    if iface.is_empty() || iface.len() > 32 || iface.contains(char::is_whitespace) {
        return Err(fmt::Error);
    }
    let mut b = LineBuf {
        buf: [0; MAX_LINE],
        n: 0,
    };
    b.push(b'(')?;
    b.push_dec(timestamp_us / 1_000_000, 10)?;
    b.push(b'.')?;
    b.push_dec(timestamp_us % 1_000_000, 6)?;
    b.push_str(") ")?;
    b.push_str(iface)?;
    b.push(b' ')?;
    if f.extended {
        b.push_hex(f.id & 0x1FFF_FFFF, 8)?;
    } else {
        b.push_hex(f.id & 0x7FF, 3)?;
    }
    b.push(b'#')?;
    if f.fd {
        b.push(b'#')?;
        b.push_hex(u32::from(f.brs) | (u32::from(f.esi) << 1), 1)?;
    } else if f.rtr {
        b.push(b'R')?;
        if f.len > 0 {
            b.push_hex(u32::from(f.len.min(15)), 1)?;
        }
        b.push(b'\n')?;
        return Ok(b);
    }
    for &x in f.payload() {
        b.push_hex(u32::from(x), 2)?;
    }
    b.push(b'\n')?;
    Ok(b)
}

/// Writes one log line (with trailing newline) to a `fmt::Write` sink. Fails on an
/// interface name that is empty, longer than 32 bytes or contains white space.
pub fn write_line<W: fmt::Write>(
    w: &mut W,
    timestamp_us: u64,
    iface: &str,
    frame: &Frame,
) -> fmt::Result {
    let b = format_line(timestamp_us, iface, frame)?;
    // Only ASCII plus the (UTF-8) interface name were copied in: always valid UTF-8.
    w.write_str(std::str::from_utf8(&b.buf[..b.n]).map_err(|_| fmt::Error)?)
}

/// Writes one log line (with trailing newline) to an `io::Write` sink in one `write_all`.
pub fn write_line_io<W: io::Write>(
    w: &mut W,
    timestamp_us: u64,
    iface: &str,
    frame: &Frame,
) -> io::Result<()> {
    let b = format_line(timestamp_us, iface, frame)
        .map_err(|_| io::Error::new(io::ErrorKind::InvalidInput, "bad interface name"))?;
    w.write_all(&b.buf[..b.n])
}

fn hex_digit(c: u8) -> Option<u8> {
    match c {
        b'0'..=b'9' => Some(c - b'0'),
        b'a'..=b'f' => Some(c - b'a' + 10),
        b'A'..=b'F' => Some(c - b'A' + 10),
        _ => None,
    }
}

fn parse_hex_u32(s: &str) -> Option<u32> {
    if s.is_empty() || s.len() > 8 {
        return None;
    }
    s.bytes()
        .try_fold(0u32, |acc, c| Some((acc << 4) | u32::from(hex_digit(c)?)))
}

fn parse_data(s: &str, out: &mut [u8; 64]) -> Option<u8> {
    let b = s.as_bytes();
    if b.len() % 2 != 0 || b.len() > 128 {
        return None;
    }
    for (i, pair) in b.chunks_exact(2).enumerate() {
        out[i] = (hex_digit(pair[0])? << 4) | hex_digit(pair[1])?;
    }
    Some((b.len() / 2) as u8)
}

/// Parses one `candump -l` line (trailing newline and white space allowed).
pub fn parse_line(line: &str) -> Result<LogLine<'_>, LineError> {
    let line = line.trim();
    let rest = line.strip_prefix('(').ok_or(LineError::Layout)?;
    let (ts, rest) = rest.split_once(')').ok_or(LineError::Layout)?;
    let mut parts = rest.split_whitespace();
    let iface = parts.next().ok_or(LineError::Layout)?;
    let frame_txt = parts.next().ok_or(LineError::Layout)?;
    // cantools and newer can-utils may append " R" / " T" (direction); ignore one token.
    if parts.nth(1).is_some() {
        return Err(LineError::Layout);
    }

    let (sec, frac) = ts.split_once('.').unwrap_or((ts, ""));
    if sec.is_empty() || !sec.bytes().all(|c| c.is_ascii_digit()) || frac.len() > 9 {
        return Err(LineError::Timestamp);
    }
    if !frac.bytes().all(|c| c.is_ascii_digit()) {
        return Err(LineError::Timestamp);
    }
    let sec: u64 = sec.parse().map_err(|_| LineError::Timestamp)?;
    let mut us: u64 = 0;
    for c in frac.bytes().chain(std::iter::repeat(b'0')).take(6) {
        us = us * 10 + u64::from(c - b'0');
    }
    let timestamp_us = sec
        .checked_mul(1_000_000)
        .and_then(|t| t.checked_add(us))
        .ok_or(LineError::Timestamp)?;

    let (id_txt, body) = frame_txt.split_once('#').ok_or(LineError::Layout)?;
    let raw_id = parse_hex_u32(id_txt).ok_or(LineError::Id)?;
    let extended = match id_txt.len() {
        3 => false,
        8 => true,
        _ => return Err(LineError::Id),
    };
    if extended && raw_id & 0x2000_0000 != 0 {
        return Err(LineError::ErrorFrame);
    }
    if (!extended && raw_id > 0x7FF) || raw_id > 0x1FFF_FFFF {
        return Err(LineError::Id);
    }
    let mut frame = Frame {
        id: raw_id,
        extended,
        fd: false,
        brs: false,
        esi: false,
        rtr: false,
        len: 0,
        data: [0; 64],
    };
    if let Some(fd_body) = body.strip_prefix('#') {
        let mut chars = fd_body.bytes();
        let flags = chars.next().and_then(hex_digit).ok_or(LineError::Data)?;
        frame.fd = true;
        frame.brs = flags & 1 != 0;
        frame.esi = flags & 2 != 0;
        frame.len = parse_data(&fd_body[1..], &mut frame.data).ok_or(LineError::Data)?;
        if len_to_dlc(usize::from(frame.len)).is_none() {
            return Err(LineError::Data);
        }
    } else if let Some(r) = body.strip_prefix(['R', 'r']) {
        frame.rtr = true;
        frame.len = match r.as_bytes() {
            [] => 0,
            [d] => hex_digit(*d).filter(|&l| l <= 8).ok_or(LineError::Data)?,
            _ => return Err(LineError::Data),
        };
    } else {
        // Optional "_X" raw DLC 9..F of an 8-byte classic frame (len8_dlc): ignored.
        let data = match body.split_once('_') {
            Some((d, dlc)) if dlc.len() == 1 && d.len() == 16 => d,
            Some(_) => return Err(LineError::Data),
            None => body,
        };
        frame.len = parse_data(data, &mut frame.data).ok_or(LineError::Data)?;
        if frame.len > 8 {
            return Err(LineError::Data);
        }
    }
    Ok(LogLine {
        timestamp_us,
        iface,
        frame,
    })
}

/// Longest line the [`Reader`] keeps, bytes: a longer one (not a candump line) is skipped to
/// its end and reported as [`LineError::TooLong`], so a log without newlines cannot make the
/// reader hold it all.
pub const MAX_READ: usize = 4 * MAX_LINE;

/// Line-by-line reader of a candump log; reuses one line buffer of at most [`MAX_READ`]
/// bytes.
pub struct Reader<R> {
    inner: R,
    line: Vec<u8>,
    line_no: usize,
}

impl<R: BufRead> Reader<R> {
    /// Wraps a buffered reader.
    pub fn new(inner: R) -> Self {
        Reader {
            inner,
            line: Vec::with_capacity(MAX_READ),
            line_no: 0,
        }
    }

    /// 1-based number of the line returned last.
    pub fn line_no(&self) -> usize {
        self.line_no
    }

    /// The next non-blank line: `Ok(None)` at end of input, `Ok(Some(Err(_)))` for a line
    /// that does not parse, is not UTF-8 or is longer than [`MAX_READ`] (the caller may skip
    /// it; see [`Reader::line_no`]).
    pub fn next_line(&mut self) -> io::Result<Option<Result<LogLine<'_>, LineError>>> {
        loop {
            self.line.clear();
            let (n, too_long) = read_bounded(&mut self.inner, &mut self.line, MAX_READ)?;
            if n == 0 {
                return Ok(None);
            }
            self.line_no += 1;
            if too_long {
                return Ok(Some(Err(LineError::TooLong)));
            }
            match std::str::from_utf8(&self.line) {
                Err(_) => return Ok(Some(Err(LineError::Encoding))),
                Ok(t) if t.trim().is_empty() => continue,
                Ok(_) => break,
            }
        }
        match std::str::from_utf8(&self.line) {
            Ok(t) => Ok(Some(parse_line(t))),
            Err(_) => Ok(Some(Err(LineError::Encoding))),
        }
    }
}

/// Reads one line (through its `\n`) into `out`, keeping at most `max` bytes; returns the
/// bytes consumed and whether the line was longer than `max` (then `out` holds nothing).
fn read_bounded<R: BufRead>(r: &mut R, out: &mut Vec<u8>, max: usize) -> io::Result<(usize, bool)> {
    let mut total = 0;
    let mut too_long = false;
    loop {
        let avail = match r.fill_buf() {
            Ok(b) => b,
            Err(e) if e.kind() == io::ErrorKind::Interrupted => continue,
            Err(e) => return Err(e),
        };
        if avail.is_empty() {
            return Ok((total, too_long));
        }
        let (take, done) = match avail.iter().position(|&b| b == b'\n') {
            Some(i) => (i + 1, true),
            None => (avail.len(), false),
        };
        if !too_long {
            if out.len() + take > max {
                too_long = true;
                out.clear();
            } else {
                out.extend_from_slice(&avail[..take]);
            }
        }
        r.consume(take);
        total += take;
        if done {
            return Ok((total, too_long));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A log without newlines (a fuzzed or corrupt file) is skipped line by line with at
    /// most `MAX_READ` bytes held; invalid UTF-8 is a line error; the next line still reads.
    #[test]
    fn reader_memory_is_bounded_by_one_line() {
        let mut log = vec![b'a'; 10 * 1024 * 1024];
        log.extend_from_slice(b"\n\xff\xfe\n(1.000001) vcan0 123#01\n");
        let mut r = Reader::new(io::BufReader::new(&log[..]));
        assert!(matches!(r.next_line(), Ok(Some(Err(LineError::TooLong)))));
        assert!(r.line.capacity() <= MAX_READ, "{}", r.line.capacity());
        assert!(matches!(r.next_line(), Ok(Some(Err(LineError::Encoding)))));
        let l = r.next_line().unwrap().unwrap().unwrap();
        assert_eq!((l.frame.id, l.timestamp_us), (0x123, 1_000_001));
        assert_eq!(r.line_no(), 3);
        assert!(r.next_line().unwrap().is_none());
    }

    fn line(ts: u64, iface: &str, f: &Frame) -> String {
        let mut s = String::new();
        write_line(&mut s, ts, iface, f).unwrap();
        s
    }

    #[test]
    fn writes_literal_candump_lines() {
        let f = Frame::classic(0x123, false, &[0xDE, 0xAD, 0xBE, 0xEF]).unwrap();
        assert_eq!(
            line(1_700_000_000_123_456, "vcan0", &f),
            "(1700000000.123456) vcan0 123#DEADBEEF\n"
        );
        let f = Frame::classic(0x1ABC_DEF0, true, &[0]).unwrap();
        assert_eq!(
            line(1_000_001, "can0", &f),
            "(0000000001.000001) can0 1ABCDEF0#00\n"
        );
        let f = Frame::classic(0x7, false, &[]).unwrap();
        assert_eq!(line(0, "vcan0", &f), "(0000000000.000000) vcan0 007#\n");
        let f = Frame::fd(
            0x100,
            false,
            true,
            &[0x11, 0x22, 0x33, 0x44, 0, 0, 0, 0, 1, 2, 3, 4],
        )
        .unwrap();
        assert_eq!(
            line(1_700_000_000_000_000, "vcan0", &f),
            "(1700000000.000000) vcan0 100##1112233440000000001020304\n"
        );
        let mut f = Frame::fd(0x100, false, false, &[0xAB]).unwrap();
        f.esi = true;
        assert_eq!(line(0, "x", &f), "(0000000000.000000) x 100##2AB\n");
        let mut r = Frame::classic(0x486, false, &[]).unwrap();
        r.rtr = true;
        r.len = 8;
        assert_eq!(line(0, "can2", &r), "(0000000000.000000) can2 486#R8\n");
    }

    #[test]
    fn reads_literal_candump_lines() {
        let l = parse_line("(1579857014.345944) can2 486#82967A6B006B07F8").unwrap();
        assert_eq!(l.timestamp_us, 1_579_857_014_345_944);
        assert_eq!(l.iface, "can2");
        assert_eq!(
            (l.frame.id, l.frame.extended, l.frame.fd),
            (0x486, false, false)
        );
        assert_eq!(
            l.frame.payload(),
            [0x82, 0x96, 0x7A, 0x6B, 0x00, 0x6B, 0x07, 0xF8]
        );
        let l = parse_line(
            "(1613656104.501098) can2 14C##16A0FFE00606E022400000000000000A0FFFF00FFFF25000600000000000000FE\n",
        )
        .unwrap();
        assert!(l.frame.fd && l.frame.brs && !l.frame.esi);
        assert_eq!(l.frame.len, 32);
        assert_eq!(l.frame.payload()[31], 0xFE);
        let l = parse_line("(1579857014.346087) can2 486#R8").unwrap();
        assert!(l.frame.rtr);
        assert_eq!(l.frame.len, 8);
        let l = parse_line("(1.5) vcan0 1FFFFFFF#0102 R").unwrap();
        assert_eq!(l.timestamp_us, 1_500_000);
        assert!(l.frame.extended);
        let l = parse_line("(0.000001) vcan0 123#1122334455667788_C").unwrap();
        assert_eq!(l.frame.len, 8);
        let l = parse_line("(0.0) vcan0 123##5AA").unwrap();
        assert!(l.frame.brs && l.frame.fd);
    }

    #[test]
    fn rejects_bad_lines_without_panic() {
        for (bad, e) in [
            ("", LineError::Layout),
            ("1.0 vcan0 123#00", LineError::Layout),
            ("(x) vcan0 123#00", LineError::Timestamp),
            ("(1.0) vcan0 12#00", LineError::Id),
            ("(1.0) vcan0 800#00", LineError::Id),
            (
                "(1.0) vcan0 20000080#0000000000000000",
                LineError::ErrorFrame,
            ),
            ("(1.0) vcan0 123#0", LineError::Data),
            ("(1.0) vcan0 123#001122334455667788", LineError::Data),
            ("(1.0) vcan0 123##1001122334455667788", LineError::Data),
            ("(1.0) vcan0 123##", LineError::Data),
            ("(1.0) vcan0 123#ZZ", LineError::Data),
            ("(1.0) vcan0 123#R9", LineError::Data),
            ("(99999999999999999999.0) vcan0 123#", LineError::Timestamp),
        ] {
            assert_eq!(parse_line(bad), Err(e), "{bad:?}");
        }
        assert!(Frame::classic(0x800, false, &[]).is_none());
        assert!(Frame::fd(1, false, true, &[0; 9]).is_none());
        assert!(write_line(
            &mut String::new(),
            0,
            "has space",
            &Frame::classic(1, false, &[]).unwrap()
        )
        .is_err());
    }

    #[test]
    fn round_trip_through_reader() {
        let frames = [
            Frame::classic(0x101, false, &[1, 2, 3, 4, 5, 6, 7, 8]).unwrap(),
            Frame::classic(0x1234_5678, true, &[]).unwrap(),
            Frame::fd(0x100, false, true, &[0x5A; 64]).unwrap(),
            Frame::fd(0x1FFF_FFFF, true, false, &[9; 20]).unwrap(),
        ];
        let mut out = Vec::new();
        for (i, f) in frames.iter().enumerate() {
            write_line_io(&mut out, 1_700_000_000_000_000 + 200 * i as u64, "vcan0", f).unwrap();
        }
        let mut r = Reader::new(&out[..]);
        for (i, f) in frames.iter().enumerate() {
            let l = r.next_line().unwrap().unwrap().unwrap();
            assert_eq!(l.frame, *f);
            assert_eq!(l.timestamp_us, 1_700_000_000_000_000 + 200 * i as u64);
            assert_eq!(l.iface, "vcan0");
        }
        assert!(r.next_line().unwrap().is_none());
    }
}
