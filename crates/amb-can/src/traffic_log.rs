//! The traffic logger: [`LogRecord`]s (timestamp, direction, frame; plain `Copy` values the
//! real-time thread sends through a channel) written by the writer thread as `candump -l`
//! lines (`(sec.usec) iface ID#DATA`, FD `ID##<flags>DATA`) that `canplayer` replays and
//! `cantools decode` reads. Formatting goes through a stack buffer
//! ([`candump::write_line_io`]): no allocation per frame.

use std::io::{self, Write};

use crate::candump;
use crate::Frame;

/// Which way a logged frame went.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Direction {
    /// Sent by the emulator.
    Tx,
    /// Received by the emulator.
    Rx,
}

/// One logged frame. `Copy`, fixed size: cheap to move through a bounded channel.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct LogRecord {
    /// When, ns since the Unix epoch (kernel or host clock; written with µs resolution).
    pub timestamp_ns: u64,
    /// Which way.
    pub direction: Direction,
    /// The frame.
    pub frame: Frame,
}

/// Writes records as `candump -l` lines. Both directions are logged under the interface name
/// by default (a log `canplayer` can replay); [`TrafficLogger::with_names`] labels them apart.
pub struct TrafficLogger<W: Write> {
    out: W,
    tx_name: String,
    rx_name: String,
    lines: u64,
}

impl<W: Write> TrafficLogger<W> {
    /// A logger writing to `out` (wrap files in a `BufWriter`) under interface name `iface`.
    pub fn new(out: W, iface: &str) -> Self {
        Self::with_names(out, iface, iface)
    }

    /// A logger that writes sent frames as interface `tx_name`, received ones as `rx_name`.
    pub fn with_names(out: W, tx_name: &str, rx_name: &str) -> Self {
        TrafficLogger {
            out,
            tx_name: tx_name.to_owned(),
            rx_name: rx_name.to_owned(),
            lines: 0,
        }
    }

    /// Writes one record.
    pub fn write(&mut self, r: &LogRecord) -> io::Result<()> {
        let name = match r.direction {
            Direction::Tx => &self.tx_name,
            Direction::Rx => &self.rx_name,
        };
        candump::write_line_io(&mut self.out, r.timestamp_ns / 1000, name, &r.frame)?;
        self.lines += 1;
        Ok(())
    }

    /// Lines written so far.
    pub fn lines(&self) -> u64 {
        self.lines
    }

    /// Flushes the sink.
    pub fn flush(&mut self) -> io::Result<()> {
        self.out.flush()
    }

    /// The sink back.
    pub fn into_inner(self) -> W {
        self.out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn writes_candump_lines_per_direction() {
        let mut log = TrafficLogger::with_names(Vec::new(), "emu-tx", "emu-rx");
        let f = Frame::fd(0x100, false, true, &[0xAB; 12]).unwrap();
        log.write(&LogRecord {
            timestamp_ns: 1_700_000_000_123_456_789,
            direction: Direction::Tx,
            frame: f,
        })
        .unwrap();
        let c = Frame::classic(0x310, false, &[1, 2]).unwrap();
        log.write(&LogRecord {
            timestamp_ns: 5_000,
            direction: Direction::Rx,
            frame: c,
        })
        .unwrap();
        assert_eq!(log.lines(), 2);
        let text = String::from_utf8(log.into_inner()).unwrap();
        assert_eq!(
            text,
            "(1700000000.123456) emu-tx 100##1ABABABABABABABABABABABAB\n\
             (0000000000.000005) emu-rx 310#0102\n"
        );
    }
}
