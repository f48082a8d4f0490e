//! The writer thread: telemetry rows and CAN traffic records come from the loop through
//! lock-free single-producer single-consumer rings (`rtrb`; the loop only ever pushes, a full
//! ring drops the record and the loop counts it) and are written here: telemetry as CSV with
//! units in the header and each value as [`crate::telemetry::format_row`] writes it (the text
//! of `simulate`'s file too), traffic as a `candump -l` log ([`candump::write_line_io`], the format
//! of [`amb_can::traffic_log`]).
//!
//! Why `rtrb` on the real-time path (hand-picked, not a general channel): a push is a few
//! relaxed/acquire-release atomic loads and stores on memory allocated once at start-up — no
//! mutex, no futex wake-up of the writer, no allocation — so the loop thread can never be
//! blocked by (or inherit the priority problems of) this normal-priority thread. crossbeam's
//! bounded channel, used before, takes a lock and wakes the receiver on every `try_send`. The
//! price is that the writer cannot sleep on the ring: it polls, sleeping [`POLL_IDLE`] when
//! both rings are empty.
//!
//! A file that cannot be written (full disk, read-only or vanished directory) is reported
//! once, from this thread, as it happens (`tracing::error!` naming the file); the writer keeps
//! draining its ring so the loop is never held up, counts every row or record that did not
//! reach the file, and [`Writer::finish`] returns the counts and the first error in
//! [`Written`].

use std::fs::File;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::thread::JoinHandle;
use std::time::Duration;

use rtrb::{Consumer, Producer, RingBuffer};

use super::Summary;
use crate::telemetry::format_row;
use crate::{Error, Result};
use amb_can::candump;
use amb_can::traffic_log::LogRecord;

/// Most telemetry columns a row can carry.
pub const MAX_COLUMNS: usize = 48;

/// How long the writer sleeps when both rings are empty (it polls; a ring has no wake-up).
pub const POLL_IDLE: Duration = Duration::from_millis(1);

/// Bytes collected per file before they are written (one `write` call per block).
const BLOCK_BYTES: usize = 64 * 1024;

/// One telemetry row: a fixed-size `Copy` value (no allocation per row).
#[derive(Debug, Clone, Copy)]
pub struct TelemetryRow {
    /// Columns in use.
    pub len: u8,
    /// Values, SI, in the layout's order.
    pub values: [f64; MAX_COLUMNS],
}

impl Default for TelemetryRow {
    fn default() -> Self {
        TelemetryRow {
            len: 0,
            values: [0.0; MAX_COLUMNS],
        }
    }
}

/// The loop's ends of the rings (either may be absent: nothing is recorded then). The loop
/// owns it (`&mut`): a push never blocks, locks or allocates; `false` means the record was
/// dropped (ring full, or the writer gone) and the loop counts it.
#[derive(Debug, Default)]
pub struct Sinks {
    telemetry: Option<Producer<TelemetryRow>>,
    traffic: Option<Producer<LogRecord>>,
    /// The live panel's ring, and its decimation (a row every that many steps).
    panel: Option<(Producer<TelemetryRow>, u64)>,
}

/// Pushes without blocking; `false` when the ring is full or its consumer is gone.
fn push<T>(p: &mut Option<Producer<T>>, v: T) -> bool {
    match p {
        Some(p) if !p.is_abandoned() => p.push(v).is_ok(),
        _ => false,
    }
}

impl Sinks {
    /// Whether telemetry is recorded at all.
    pub fn records_telemetry(&self) -> bool {
        self.telemetry.is_some()
    }

    /// Whether traffic is recorded at all.
    pub fn records_traffic(&self) -> bool {
        self.traffic.is_some()
    }

    /// Queues one telemetry row; `false` when it was dropped (or nothing is recorded).
    pub fn telemetry(&mut self, row: &TelemetryRow) -> bool {
        push(&mut self.telemetry, *row)
    }

    /// Feeds the live panel: a row every `every` steps into `ring`.
    pub fn attach_panel(&mut self, ring: Producer<TelemetryRow>, every: u64) {
        self.panel = Some((ring, every.max(1)));
    }

    /// Whether the panel takes the row of step `step`.
    pub fn panel_due(&self, step: u64) -> bool {
        self.panel
            .as_ref()
            .is_some_and(|(_, every)| step % every == 0)
    }

    /// Queues one row for the panel; `false` when its ring is full (or there is no panel).
    pub fn panel(&mut self, row: &TelemetryRow) -> bool {
        match &mut self.panel {
            Some((p, _)) if !p.is_abandoned() => p.push(*row).is_ok(),
            _ => false,
        }
    }

    /// Queues one traffic record; `false` when it was dropped (or nothing is recorded).
    pub fn traffic(&mut self, rec: &LogRecord) -> bool {
        push(&mut self.traffic, *rec)
    }
}

/// What the writer wrote, and what it could not.
#[derive(Debug, Clone, Default)]
pub struct Written {
    /// Telemetry rows written to the file.
    pub telemetry_rows: u64,
    /// Traffic lines written to the file.
    pub traffic_lines: u64,
    /// Telemetry rows taken from the ring that could not be written (I/O error).
    pub telemetry_lost: u64,
    /// Traffic records taken from the ring that could not be written (I/O error).
    pub traffic_lost: u64,
    /// The first write error, in words (None: everything was written); its file is
    /// `error_path`.
    pub error: Option<String>,
    /// The file of that first error.
    pub error_path: Option<PathBuf>,
    /// The files.
    pub files: Vec<PathBuf>,
}

/// What reached the log files and what did not, in the summary of `amb-hil run --log DIR`
/// (key `log`): `telemetry_rows_written + telemetry_rows_not_written =
/// telemetry_rows_produced`, and the file holds exactly `telemetry_rows_written` rows.
#[derive(Debug, Clone, serde::Serialize)]
pub struct LogFigures {
    /// Telemetry rows the loop made (one every `--telemetry-every` steps).
    pub telemetry_rows_produced: u64,
    /// Telemetry rows written to `telemetry.csv`.
    pub telemetry_rows_written: u64,
    /// Telemetry rows not in `telemetry.csv`: `telemetry_lost + telemetry_dropped`.
    pub telemetry_rows_not_written: u64,
    /// Telemetry rows the writer could not write (I/O error).
    pub telemetry_lost: u64,
    /// Telemetry rows the loop dropped (the writer's ring was full).
    pub telemetry_dropped: u64,
    /// Traffic lines written to `traffic.log`.
    pub traffic_lines_written: u64,
    /// Traffic records not in `traffic.log`: `traffic_lost + traffic_dropped`.
    pub traffic_records_not_written: u64,
    /// Traffic records the writer could not write (I/O error).
    pub traffic_lost: u64,
    /// Traffic records the loop dropped (the writer's ring was full).
    pub traffic_dropped: u64,
    /// The first write error, naming the file.
    pub error: Option<String>,
}

impl LogFigures {
    /// The writer's figures beside the loop's drops (`summary`'s).
    pub fn new(summary: &Summary, w: &Written) -> LogFigures {
        LogFigures {
            telemetry_rows_produced: summary.telemetry_rows + summary.telemetry_dropped,
            telemetry_rows_written: w.telemetry_rows,
            telemetry_rows_not_written: w.telemetry_lost + summary.telemetry_dropped,
            telemetry_lost: w.telemetry_lost,
            telemetry_dropped: summary.telemetry_dropped,
            traffic_lines_written: w.traffic_lines,
            traffic_records_not_written: w.traffic_lost + summary.traffic_dropped,
            traffic_lost: w.traffic_lost,
            traffic_dropped: summary.traffic_dropped,
            error: w
                .error_path
                .as_ref()
                .zip(w.error.as_ref())
                .map(|(p, e)| format!("{}: {e}", p.display())),
        }
    }
}

/// The writer thread and its files.
pub struct Writer {
    handle: JoinHandle<Written>,
}

impl Writer {
    /// Starts the writer for `dir` (created if needed): `telemetry.csv` with `header` (one
    /// `name [unit]` per column) and `traffic.log` under interface name `iface`. Ring
    /// capacities in records (allocated here, once). Returns the loop's [`Sinks`] and the
    /// writer. Failing to create the directory or the files is an error here; failing to
    /// write them later is counted and reported by [`Writer::finish`].
    pub fn start(
        dir: &Path,
        header: &str,
        iface: &str,
        capacity: usize,
    ) -> Result<(Sinks, Writer)> {
        std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
        let tpath = dir.join("telemetry.csv");
        let lpath = dir.join("traffic.log");
        let mut tel = Output::create(&tpath, "telemetry rows")?;
        let log = Output::create(&lpath, "traffic records")?;
        // The header is the file's first line (not counted as a row); a file that cannot take
        // it fails with the first block.
        tel.header(header.as_bytes());
        let (tp, tc) = RingBuffer::<TelemetryRow>::new(capacity.max(1));
        let (lp, lc) = RingBuffer::<LogRecord>::new(capacity.max(1));
        let iface = iface.to_owned();
        let handle = std::thread::Builder::new()
            .name("amb-hil-writer".into())
            .spawn(move || write_all(tc, lc, tel, log, &iface))
            .map_err(|e| Error::Run(format!("cannot start the writer thread: {e}")))?;
        Ok((
            Sinks {
                telemetry: Some(tp),
                traffic: Some(lp),
                panel: None,
            },
            Writer { handle },
        ))
    }

    /// Waits until every record is written or counted lost (drop the [`Sinks`] first: the
    /// writer ends when both rings are abandoned and empty).
    pub fn finish(self) -> Result<Written> {
        self.handle
            .join()
            .map_err(|_| Error::Run("the writer thread panicked".into()))
    }
}

/// One output file: lines are collected in a buffer and written a block at a time; counts
/// the records that reached the file and those that did not. A failing write that took part
/// of a block counts the whole records it took as written and cuts the file after the last of
/// them (a full disk or a file size limit takes part of a block first), so the file holds
/// exactly the records counted written. After the first error nothing more is written to it,
/// and every further record is counted lost.
struct Output {
    path: PathBuf,
    what: &'static str,
    file: File,
    buf: Vec<u8>,
    /// Records in `buf`.
    pending: u64,
    /// Lines at the start of `buf` that are not records (the header).
    header_lines: u64,
    /// Bytes in the file.
    file_bytes: u64,
    written: u64,
    lost: u64,
    error: Option<String>,
}

impl Output {
    fn create(path: &Path, what: &'static str) -> Result<Output> {
        Ok(Output {
            path: path.to_owned(),
            what,
            file: File::create(path).map_err(|e| Error::io(path, e))?,
            buf: Vec::with_capacity(BLOCK_BYTES + 4096),
            pending: 0,
            header_lines: 0,
            file_bytes: 0,
            written: 0,
            lost: 0,
            error: None,
        })
    }

    /// A record was appended to `buf`; writes the block when it is full.
    fn done(&mut self) {
        self.pending += 1;
        if self.buf.len() >= BLOCK_BYTES {
            self.write_block();
        }
    }

    fn failed(&self) -> bool {
        self.error.is_some()
    }

    /// A record that is not written (the file failed before).
    fn lose(&mut self) {
        self.lost += 1;
    }

    /// A line that is not a record (the header) was appended to `buf`.
    fn header(&mut self, line: &[u8]) {
        self.buf.extend_from_slice(line);
        self.buf.push(b'\n');
        self.header_lines += 1;
    }

    fn write_block(&mut self) {
        if self.failed() {
            self.lost += self.pending;
        } else {
            let (taken_bytes, result) = write_prefix(&mut self.file, &self.buf);
            match result {
                Ok(()) => {
                    self.written += self.pending;
                    self.file_bytes += taken_bytes as u64;
                }
                Err(e) => {
                    self.keep_whole_records(taken_bytes);
                    self.fail(&e);
                }
            }
        }
        self.buf.clear();
        self.pending = 0;
        self.header_lines = 0;
    }

    /// The file took `taken_bytes` of `buf` before a write failed: the whole records among
    /// them are written, the file is cut after the last one (a partial line is no record).
    fn keep_whole_records(&mut self, taken_bytes: usize) {
        let taken = &self.buf[..taken_bytes];
        let whole_bytes = taken.iter().rposition(|&b| b == b'\n').map_or(0, |i| i + 1);
        let lines = taken[..whole_bytes].iter().filter(|&&b| b == b'\n').count() as u64;
        let records = lines.saturating_sub(self.header_lines).min(self.pending);
        self.written += records;
        self.pending -= records;
        self.file_bytes += whole_bytes as u64;
        if whole_bytes < taken_bytes {
            if let Err(e) = self.file.set_len(self.file_bytes) {
                tracing::error!(
                    file = %self.path.display(),
                    "cannot cut the partial last line of {}: {e}",
                    self.what
                );
            }
        }
    }

    fn fail(&mut self, e: &std::io::Error) {
        self.lost += self.pending;
        self.pending = 0;
        tracing::error!(
            file = %self.path.display(),
            "cannot write {}: {e}; the run goes on, what is not written is counted",
            self.what
        );
        self.error = Some(format!("cannot write {}: {e}", self.what));
    }

    /// Writes what is buffered and syncs nothing (the OS writes back; the summary counts).
    fn finish(&mut self) {
        self.write_block();
        if !self.failed() {
            if let Err(e) = self.file.flush() {
                self.fail(&e);
            }
        }
    }
}

/// Writes `buf` to `file` as far as it goes: the bytes the file took, and the error that
/// stopped it (`write_all` would not say how much it wrote before failing).
fn write_prefix(file: &mut File, buf: &[u8]) -> (usize, std::io::Result<()>) {
    let mut taken = 0;
    while taken < buf.len() {
        match file.write(&buf[taken..]) {
            Ok(0) => return (taken, Err(std::io::ErrorKind::WriteZero.into())),
            Ok(n) => taken += n,
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
            Err(e) => return (taken, Err(e)),
        }
    }
    (taken, Ok(()))
}

fn write_all(
    mut trx: Consumer<TelemetryRow>,
    mut lrx: Consumer<LogRecord>,
    mut tel: Output,
    mut log: Output,
    iface: &str,
) -> Written {
    loop {
        // Read "abandoned" before draining: whatever was pushed before the producer went away
        // is then drained below, and an empty ring after that is final.
        let closed = trx.is_abandoned() && lrx.is_abandoned();
        let mut any = false;
        while let Ok(row) = trx.pop() {
            any = true;
            if tel.failed() {
                tel.lose();
            } else {
                format_row(&row.values[..usize::from(row.len)], &mut tel.buf);
                tel.done();
            }
        }
        while let Ok(rec) = lrx.pop() {
            any = true;
            if log.failed() {
                log.lose();
                continue;
            }
            match candump::write_line_io(&mut log.buf, rec.timestamp_ns / 1000, iface, &rec.frame) {
                Ok(()) => log.done(),
                Err(e) => log.fail(&e),
            }
        }
        if closed {
            break;
        }
        if !any {
            std::thread::sleep(POLL_IDLE);
        }
    }
    tel.finish();
    log.finish();
    let (error, error_path) = match (&tel.error, &log.error) {
        (Some(e), _) => (Some(e.clone()), Some(tel.path.clone())),
        (None, Some(e)) => (Some(e.clone()), Some(log.path.clone())),
        (None, None) => (None, None),
    };
    Written {
        telemetry_rows: tel.written,
        traffic_lines: log.written,
        telemetry_lost: tel.lost,
        traffic_lost: log.lost,
        error,
        error_path,
        files: vec![tel.path, log.path],
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use amb_can::traffic_log::Direction;
    use amb_can::Frame;

    fn row(k: u64) -> TelemetryRow {
        let mut r = TelemetryRow {
            len: 3,
            ..TelemetryRow::default()
        };
        r.values[0] = k as f64 * 1e-3;
        r.values[1] = k as f64;
        r.values[2] = -0.25;
        r
    }

    fn rec(k: u64) -> LogRecord {
        LogRecord {
            timestamp_ns: 1_700_000_000_000_000_000 + k * 200_000,
            direction: Direction::Tx,
            frame: Frame::classic(0x100, false, &[k as u8, 1, 2]).unwrap(),
        }
    }

    fn tmp(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("amb-hil-writer-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        d
    }

    /// Every row and record pushed while the ring has room reaches its file, in order, as
    /// whole lines; the counts agree with the files.
    #[test]
    fn rows_and_records_reach_the_files_in_order() {
        let dir = tmp("ok");
        let (mut s, w) = Writer::start(&dir, "time [s],step [1],x [m]", "vcan0", 1 << 12).unwrap();
        assert!(s.records_telemetry() && s.records_traffic());
        let n = 3000;
        for k in 0..n {
            // The writer drains at least every ms; a full ring would be a dropped record.
            while !s.telemetry(&row(k)) {
                std::thread::yield_now();
            }
            while !s.traffic(&rec(k)) {
                std::thread::yield_now();
            }
        }
        drop(s);
        let w = w.finish().unwrap();
        assert_eq!((w.telemetry_rows, w.traffic_lines), (n, n));
        assert_eq!((w.telemetry_lost, w.traffic_lost, w.error), (0, 0, None));
        let csv = std::fs::read_to_string(dir.join("telemetry.csv")).unwrap();
        let lines: Vec<&str> = csv.lines().collect();
        assert_eq!(lines[0], "time [s],step [1],x [m]");
        assert_eq!(lines.len() as u64, n + 1);
        assert_eq!(lines[1 + 1234], "1.234,1234.0,-0.25");
        let log = std::fs::read_to_string(dir.join("traffic.log")).unwrap();
        assert_eq!(log.lines().count() as u64, n);
        assert_eq!(
            log.lines().nth(2).unwrap(),
            "(1700000000.000400) vcan0 100#020102"
        );
        let _ = std::fs::remove_dir_all(&dir);
    }

    /// A full ring refuses the push at once (the loop counts the drop) and never blocks.
    #[test]
    fn a_full_ring_drops_without_blocking() {
        let (p, _c) = RingBuffer::<TelemetryRow>::new(2);
        let mut s = Sinks {
            telemetry: Some(p),
            traffic: None,
            panel: None,
        };
        assert!(s.telemetry(&row(0)) && s.telemetry(&row(1)));
        assert!(!s.telemetry(&row(2)), "ring full: dropped");
        assert!(!s.traffic(&rec(0)), "traffic not recorded");
        assert!(!s.records_traffic());
        drop(_c);
        let mut d = Sinks::default();
        assert!(!d.records_telemetry() && !d.telemetry(&row(0)));
    }

    /// The panel takes every k-th step's row, and a full ring refuses it at once.
    #[test]
    fn the_panel_takes_every_kth_row_and_never_blocks() {
        let (p, mut c) = RingBuffer::<TelemetryRow>::new(2);
        let mut s = Sinks::default();
        assert!(!s.panel_due(0) && !s.panel(&row(0)), "no panel");
        s.attach_panel(p, 5);
        assert!(s.panel_due(0) && !s.panel_due(3) && s.panel_due(10));
        assert!(s.panel(&row(0)) && s.panel(&row(1)));
        assert!(!s.panel(&row(2)), "ring full: dropped");
        assert_eq!(c.pop().map(|r| r.values[0]), Ok(row(0).values[0]));
        assert!(s.panel(&row(3)), "room again");
        drop(c);
        assert!(!s.panel(&row(4)), "the server went away");
    }

    /// A consumer that went away (the writer thread died) makes every push `false`.
    #[test]
    fn an_abandoned_ring_refuses_pushes() {
        let (p, c) = RingBuffer::<LogRecord>::new(8);
        let mut s = Sinks {
            telemetry: None,
            traffic: Some(p),
            panel: None,
        };
        assert!(s.traffic(&rec(0)));
        drop(c);
        assert!(!s.traffic(&rec(1)));
    }

    /// /dev/full as the telemetry file: the writer reports the file, keeps draining (the
    /// loop's pushes keep succeeding), counts every row lost, and the traffic log is whole.
    #[test]
    fn a_full_disk_is_counted_and_named_not_blocking() {
        if !Path::new("/dev/full").exists() {
            panic!("/dev/full is missing: the test needs it");
        }
        let dir = tmp("full");
        std::fs::create_dir_all(&dir).unwrap();
        std::os::unix::fs::symlink("/dev/full", dir.join("telemetry.csv")).unwrap();
        let (mut s, w) = Writer::start(&dir, "time [s]", "vcan0", 1 << 10).unwrap();
        let n = 5000u64;
        for k in 0..n {
            while !s.telemetry(&row(k)) {
                std::thread::yield_now();
            }
            while !s.traffic(&rec(k)) {
                std::thread::yield_now();
            }
        }
        drop(s);
        let w = w.finish().unwrap();
        assert_eq!(w.telemetry_rows, 0);
        assert_eq!(w.telemetry_lost, n);
        assert_eq!((w.traffic_lines, w.traffic_lost), (n, 0));
        let e = w.error.unwrap();
        assert!(
            e.contains("telemetry rows") && e.contains("No space"),
            "{e}"
        );
        assert_eq!(w.error_path.unwrap(), dir.join("telemetry.csv"));
        let _ = std::fs::remove_dir_all(&dir);
    }

    /// A write that fails after the file took part of a block (a full disk, a size limit)
    /// counts the whole records it took as written and cuts the partial line: the file holds
    /// exactly the records counted written (it used to keep them uncounted).
    #[test]
    fn a_partly_taken_block_counts_and_keeps_whole_records_only() {
        let dir = tmp("partial");
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("telemetry.csv");
        let mut out = Output::create(&path, "telemetry rows").unwrap();
        out.header(b"time [s]");
        for k in 0..3 {
            format_row(&row(k).values[..3], &mut out.buf);
            out.done();
        }
        let text = String::from_utf8(out.buf.clone()).unwrap();
        let second_row_end = text.match_indices('\n').nth(2).unwrap().0 + 1;
        let taken_bytes = second_row_end + 4;
        out.file.write_all(&out.buf[..taken_bytes]).unwrap();
        out.keep_whole_records(taken_bytes);
        out.fail(&std::io::Error::from_raw_os_error(libc::EFBIG));
        assert_eq!((out.written, out.lost), (2, 1));
        let on_disk = std::fs::read_to_string(&path).unwrap();
        assert_eq!(on_disk, text[..second_row_end]);
        let _ = std::fs::remove_dir_all(&dir);
    }

    /// A directory that cannot be written is an I/O error naming it, at start.
    #[test]
    fn an_unwritable_directory_is_an_io_error_at_start() {
        let e = Writer::start(Path::new("/proc/amb-hil-cannot"), "t", "vcan0", 4)
            .err()
            .expect("cannot create a directory in /proc");
        assert_eq!(e.exit_code(), 1);
        assert!(e.to_string().contains("/proc/amb-hil-cannot"), "{e}");
    }
}
