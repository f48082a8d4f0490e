//! The writer thread: telemetry rows and CAN traffic records come from the loop through
//! bounded channels (the loop only ever `try_send`s; a full channel drops the record and the
//! loop counts it) and are written here: telemetry as CSV with units in the header, traffic as
//! a `candump -l` log through [`TrafficLogger`].

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::thread::JoinHandle;

use crossbeam_channel::{Receiver, Sender};

use crate::can::traffic_log::{LogRecord, TrafficLogger};
use crate::{Error, Result};

/// Most telemetry columns a row can carry.
pub const MAX_COLUMNS: usize = 48;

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

/// The loop's ends of the channels (either may be absent: nothing is recorded then). The loop
/// owns it (`&mut`): a push never blocks; `false` means the record was dropped (queue full or
/// the writer gone) and the loop counts it.
#[derive(Debug, Default)]
pub struct Sinks {
    telemetry: Option<Sender<TelemetryRow>>,
    traffic: Option<Sender<LogRecord>>,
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
        self.telemetry
            .as_ref()
            .is_some_and(|s| s.try_send(*row).is_ok())
    }

    /// Queues one traffic record; `false` when it was dropped (or nothing is recorded).
    pub fn traffic(&mut self, rec: &LogRecord) -> bool {
        self.traffic
            .as_ref()
            .is_some_and(|s| s.try_send(*rec).is_ok())
    }
}

/// What the writer wrote.
#[derive(Debug, Clone, Default)]
pub struct Written {
    /// Telemetry rows written.
    pub telemetry_rows: u64,
    /// Traffic lines written.
    pub traffic_lines: u64,
    /// The files.
    pub files: Vec<PathBuf>,
}

/// The writer thread and its files.
pub struct Writer {
    handle: JoinHandle<Result<Written>>,
}

fn io_err(path: &Path, e: std::io::Error) -> Error {
    Error::io(path, e)
}

impl Writer {
    /// Starts the writer for `dir` (created if needed): `telemetry.csv` with `header` (one
    /// `name [unit]` per column) and `traffic.log` under interface name `iface`. Channel
    /// capacities in records. Returns the loop's [`Sinks`] and the writer.
    pub fn start(
        dir: &Path,
        header: &str,
        iface: &str,
        capacity: usize,
    ) -> Result<(Sinks, Writer)> {
        std::fs::create_dir_all(dir).map_err(|e| io_err(dir, e))?;
        let tpath = dir.join("telemetry.csv");
        let lpath = dir.join("traffic.log");
        let mut tel = BufWriter::new(File::create(&tpath).map_err(|e| io_err(&tpath, e))?);
        writeln!(tel, "{header}").map_err(|e| io_err(&tpath, e))?;
        let log = TrafficLogger::new(
            BufWriter::new(File::create(&lpath).map_err(|e| io_err(&lpath, e))?),
            iface,
        );
        let (ttx, trx) = crossbeam_channel::bounded::<TelemetryRow>(capacity.max(1));
        let (ltx, lrx) = crossbeam_channel::bounded::<LogRecord>(capacity.max(1));
        let files = vec![tpath.clone(), lpath.clone()];
        let handle = std::thread::Builder::new()
            .name("amb-hil-writer".into())
            .spawn(move || write_all(trx, lrx, tel, log, &tpath, &lpath, files))
            .map_err(|e| Error::Run(format!("cannot start the writer thread: {e}")))?;
        Ok((
            Sinks {
                telemetry: Some(ttx),
                traffic: Some(ltx),
            },
            Writer { handle },
        ))
    }

    /// Waits until every record is written (drop the [`Sinks`] first).
    pub fn finish(self) -> Result<Written> {
        self.handle
            .join()
            .map_err(|_| Error::Run("the writer thread panicked".into()))?
    }
}

/// One CSV line: the shortest text that reads back to the same f64, per column.
fn format_row(row: &TelemetryRow, line: &mut String) {
    use std::fmt::Write as _;
    line.clear();
    for (i, v) in row.values[..usize::from(row.len)].iter().enumerate() {
        if i > 0 {
            line.push(',');
        }
        let _ = write!(line, "{v:?}");
    }
    line.push('\n');
}

fn write_all(
    trx: Receiver<TelemetryRow>,
    lrx: Receiver<LogRecord>,
    mut tel: BufWriter<File>,
    mut log: TrafficLogger<BufWriter<File>>,
    tpath: &Path,
    lpath: &Path,
    files: Vec<PathBuf>,
) -> Result<Written> {
    let mut w = Written {
        files,
        ..Written::default()
    };
    let (mut t_open, mut l_open) = (true, true);
    let mut line = String::with_capacity(1024);
    while t_open || l_open {
        crossbeam_channel::select! {
            recv(trx) -> r => match r {
                Ok(row) => {
                    format_row(&row, &mut line);
                    tel.write_all(line.as_bytes()).map_err(|e| io_err(tpath, e))?;
                    w.telemetry_rows += 1;
                }
                Err(_) => { t_open = false; }
            },
            recv(lrx) -> r => match r {
                Ok(rec) => {
                    log.write(&rec).map_err(|e| io_err(lpath, e))?;
                    w.traffic_lines += 1;
                }
                Err(_) => { l_open = false; }
            },
        }
        // A closed channel is always ready: stop selecting it.
        if !t_open && l_open {
            for rec in lrx.iter() {
                log.write(&rec).map_err(|e| io_err(lpath, e))?;
                w.traffic_lines += 1;
            }
            l_open = false;
        }
        if !l_open && t_open {
            for row in trx.iter() {
                format_row(&row, &mut line);
                tel.write_all(line.as_bytes())
                    .map_err(|e| io_err(tpath, e))?;
                w.telemetry_rows += 1;
            }
            t_open = false;
        }
    }
    tel.flush().map_err(|e| io_err(tpath, e))?;
    log.flush().map_err(|e| io_err(lpath, e))?;
    Ok(w)
}
