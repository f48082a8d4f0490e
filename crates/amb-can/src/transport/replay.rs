//! The `candump -l` replay transport: a log's frames as a receive source, unpaced or paced on
//! virtual time.

use std::io::{self, BufRead};
use std::path::Path;

use super::*;
use crate::candump;

/// Frames of a `candump -l` log, as a receive-only transport. Sends are accepted and dropped
/// (counted as sent). Lines that do not parse (and error-frame lines) are skipped and counted
/// in `recv_failed`. A read error of the log itself (`EIO`, a directory) ends the replay: it
/// is counted once in `recv_failed`, kept for [`Replay::read_error`], and every later
/// `try_recv` is `None` at once — a failing reader is never read again.
///
/// Unpaced (default), every `try_recv` yields the next frame. Paced ([`Replay::paced`]), a
/// frame is yielded only once [`Replay::advance_to`] has moved the replay clock past its log
/// time relative to the first frame: virtual time, so lock-step tests stay deterministic.
pub struct Replay<R> {
    reader: candump::Reader<R>,
    iface: Option<String>,
    paced: bool,
    first_ts_us: Option<u64>,
    now_ns: u64,
    pending: Option<RxFrame>,
    /// The read error that ended the replay.
    read_error: Option<io::Error>,
    stats: TransportStats,
}

impl Replay<io::BufReader<std::fs::File>> {
    /// Opens a log file.
    pub fn open(path: &Path) -> io::Result<Self> {
        Ok(Self::new(io::BufReader::new(std::fs::File::open(path)?)))
    }
}

impl<R: BufRead> Replay<R> {
    /// Replays from a buffered reader.
    pub fn new(reader: R) -> Self {
        Replay {
            reader: candump::Reader::new(reader),
            iface: None,
            paced: false,
            first_ts_us: None,
            now_ns: 0,
            pending: None,
            read_error: None,
            stats: TransportStats::default(),
        }
    }

    /// Yields only lines of interface `name`.
    pub fn only_iface(mut self, name: &str) -> Self {
        self.iface = Some(name.to_owned());
        self
    }

    /// Paces frames by their log time on the clock set with [`Replay::advance_to`].
    pub fn paced(mut self) -> Self {
        self.paced = true;
        self
    }

    /// Sets the replay clock: ns since the first frame of the log.
    pub fn advance_to(&mut self, elapsed_ns: u64) {
        self.now_ns = elapsed_ns;
    }

    /// The read error that ended the replay early, if one did.
    pub fn read_error(&self) -> Option<&io::Error> {
        self.read_error.as_ref()
    }

    /// The next frame of the log; a malformed line is skipped (it was consumed, so the loop
    /// ends with the input), a read error ends the replay.
    fn next_frame(&mut self) -> Option<RxFrame> {
        if self.read_error.is_some() {
            return None;
        }
        loop {
            let line = match self.reader.next_line() {
                Ok(Some(Ok(l))) => l,
                Ok(Some(Err(_))) => {
                    self.stats.recv_failed += 1;
                    continue;
                }
                Err(e) => {
                    self.stats.recv_failed += 1;
                    self.read_error = Some(e);
                    return None;
                }
                Ok(None) => return None,
            };
            if self.iface.as_deref().is_some_and(|i| i != line.iface) {
                continue;
            }
            return Some(RxFrame {
                frame: line.frame,
                timestamp_ns: line.timestamp_us.saturating_mul(1000),
                source: TimeSource::Log,
            });
        }
    }
}

impl<R: BufRead> Transport for Replay<R> {
    fn send(&mut self, _frame: &Frame) -> SendOutcome {
        self.stats.count(SendOutcome::Sent)
    }

    fn try_recv(&mut self) -> Option<RxEvent> {
        let f = match self.pending.take() {
            Some(f) => f,
            None => self.next_frame()?,
        };
        if self.paced {
            let first = *self.first_ts_us.get_or_insert(f.timestamp_ns / 1000);
            let due = (f.timestamp_ns / 1000).saturating_sub(first) * 1000;
            if due > self.now_ns {
                self.pending = Some(f);
                return None;
            }
        }
        self.stats.received += 1;
        Some(RxEvent::Frame(f))
    }

    fn stats(&self) -> TransportStats {
        self.stats
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn replay_yields_log_frames_paced_on_virtual_time() {
        let log = "(1700000000.000000) vcan0 100##1AABB\n\
                   garbage\n\
                   (1700000000.000200) vcan1 101#01\n\
                   (1700000000.000400) vcan0 102#0203\n";
        let mut r = Replay::new(log.as_bytes()).only_iface("vcan0").paced();
        let id = |e: Option<RxEvent>| match e {
            Some(RxEvent::Frame(f)) => Some(f.frame.id),
            _ => None,
        };
        assert_eq!(id(r.try_recv()), Some(0x100));
        assert_eq!(id(r.try_recv()), None, "the next one is due at 400 µs");
        r.advance_to(399_000);
        assert_eq!(id(r.try_recv()), None);
        r.advance_to(400_000);
        let Some(RxEvent::Frame(f)) = r.try_recv() else {
            panic!()
        };
        assert_eq!((f.frame.id, f.frame.payload()), (0x102, &[2u8, 3][..]));
        assert_eq!(f.timestamp_ns, 1_700_000_000_000_400_000);
        assert_eq!(f.source, TimeSource::Log);
        assert!(r.try_recv().is_none());
        assert_eq!(r.stats().recv_failed, 1);
        assert_eq!(r.stats().received, 2);
    }

    /// A reader whose every read fails with `EIO`; after `limit` reads it reports the end of
    /// its input, so that a replay which retried the error returns instead of hanging.
    struct FailingReader {
        reads: std::rc::Rc<std::cell::Cell<usize>>,
        limit: usize,
    }

    impl io::Read for FailingReader {
        fn read(&mut self, _: &mut [u8]) -> io::Result<usize> {
            unreachable!("read through BufRead")
        }
    }

    impl BufRead for FailingReader {
        fn fill_buf(&mut self) -> io::Result<&[u8]> {
            self.reads.set(self.reads.get() + 1);
            if self.reads.get() > self.limit {
                return Ok(&[]);
            }
            Err(io::Error::from_raw_os_error(libc::EIO))
        }
        fn consume(&mut self, _: usize) {}
    }

    /// Regression: a persistent read error made `try_recv` retry forever (unbounded work
    /// inside one period of the loop). It ends the replay after one read, counted once.
    #[test]
    fn replay_read_error_ends_the_replay_after_one_read() {
        let reads = std::rc::Rc::new(std::cell::Cell::new(0));
        let mut r = Replay::new(FailingReader {
            reads: reads.clone(),
            limit: 1000,
        });
        assert!(r.try_recv().is_none());
        assert!(r.try_recv().is_none());
        assert_eq!(r.drain(100, &mut |_| ()), 0);
        assert_eq!(reads.get(), 1, "the failing reader is read once");
        assert_eq!(r.stats().recv_failed, 1);
        assert_eq!(
            r.read_error().and_then(io::Error::raw_os_error),
            Some(libc::EIO)
        );
        assert_eq!(r.stats().received, 0);
    }

    /// A log path that is a directory opens on Linux but every read is `EISDIR`: the replay
    /// ends with that error instead of spinning (on a thread of its own, so that a replay
    /// which spins fails the test after 10 s instead of hanging it).
    #[test]
    fn replay_of_a_directory_ends_with_its_read_error() {
        let (tx, rx) = std::sync::mpsc::channel();
        std::thread::spawn(move || {
            let mut r = Replay::open(&std::env::temp_dir()).unwrap();
            let got = (r.try_recv().is_none(), r.try_recv().is_none());
            let e = r.read_error().and_then(io::Error::raw_os_error);
            let _ = tx.send((got, r.stats().recv_failed, e));
        });
        let (got, failed, e) = rx
            .recv_timeout(std::time::Duration::from_secs(10))
            .expect("the replay of a directory returns");
        assert_eq!(got, (true, true));
        assert_eq!(failed, 1);
        assert_eq!(e, Some(libc::EISDIR));
    }
}
