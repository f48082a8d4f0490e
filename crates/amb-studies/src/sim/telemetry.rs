//! The telemetry of an offline run: the columns of [`amb_emu::telemetry::simulation_columns`]
//! (names, units and values from the one definition in `src/telemetry.rs`) filled from the
//! running simulation into a preallocated row, and [`CsvWriter`], the thread that turns the
//! rows into `telemetry.csv` while the run goes on.

use std::fs::File;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::thread::JoinHandle;

use crossbeam_channel::{Receiver, Sender};

use super::Simulation;
use crate::{Error, Result};
use amb_core::rotor::StationKind;
use amb_emu::telemetry::{format_row, simulation_columns, Names, Sample};

/// Names and units of the telemetry columns of a simulation.
#[derive(Debug, Clone)]
pub struct SimulationLayout {
    inner: amb_emu::telemetry::Layout,
    /// (name, unit) per column.
    pub columns: Vec<(String, &'static str)>,
}

impl SimulationLayout {
    /// The layout for `sim`; `modal` adds C₁, C₂ of every mode.
    pub fn new(sim: &Simulation, modal: bool) -> SimulationLayout {
        let names = |k| {
            sim.model
                .stations_of(k)
                .map(|s| s.name.clone())
                .collect::<Vec<_>>()
        };
        let names = Names {
            sensors: names(StationKind::Sensor),
            bearings: names(StationKind::Bearing),
        };
        let kinds = simulation_columns(
            names.sensors.len(),
            sim.plant.axes(),
            sim.plant.outputs().contact.len(),
            sim.model.modes(),
            modal,
        );
        let inner = amb_emu::telemetry::Layout::new(kinds, &names);
        SimulationLayout {
            columns: inner.columns.clone(),
            inner,
        }
    }

    /// CSV header: `name [unit]` per column.
    pub fn header(&self) -> String {
        self.inner.header()
    }

    /// Fills `row` (length = columns) from the simulation's current state.
    pub fn fill(&self, sim: &Simulation, row: &mut [f64]) {
        let s = Sample {
            plant: &sim.plant,
            commands: sim.commands(),
            sent_m: &[],
            control_current_a: &[],
            speed_command_hz: 0.0,
            touchdown_mask: 0,
            safe_state: false,
            supervisor: 0,
            fault_flags: 0,
            faults_active: 0,
        };
        self.inner.fill(&s, row);
    }
}

/// Rows handed to the writer thread at a time (one channel message per block).
pub const ROWS_PER_BLOCK: usize = 1024;

/// Blocks in flight between the run and its writer; when the writer falls this far behind,
/// the run waits for it (an offline run loses no row).
const BLOCKS_IN_FLIGHT: usize = 4;

/// `telemetry.csv` of an offline run, written by its own thread: the run copies each row into
/// a block of [`ROWS_PER_BLOCK`] rows ([`CsvWriter::push`], a copy of a few values), a full
/// block goes to the writer through a bounded channel, and the writer formats it
/// ([`format_row`]), writes it and sends the emptied block back for reuse — the text is made
/// on the other core while the run steps, and nothing is allocated per row.
pub struct CsvWriter {
    path: PathBuf,
    columns: usize,
    block: Vec<f64>,
    full: Option<Sender<Vec<f64>>>,
    empty: Receiver<Vec<f64>>,
    handle: JoinHandle<std::io::Result<u64>>,
}

impl CsvWriter {
    /// Creates `path` with the `header` line and starts the writer for rows of `columns`
    /// values. Failing to create the file is an error here; failing to write it later is the
    /// error of [`CsvWriter::finish`].
    pub fn create(path: &Path, header: &str, columns: usize) -> Result<CsvWriter> {
        let file = File::create(path).map_err(|e| Error::io(path, e))?;
        let (full, rx) = crossbeam_channel::bounded::<Vec<f64>>(BLOCKS_IN_FLIGHT);
        let (tx, empty) = crossbeam_channel::bounded::<Vec<f64>>(BLOCKS_IN_FLIGHT + 1);
        let mut text = Vec::with_capacity(64 * 1024);
        text.extend_from_slice(header.as_bytes());
        text.push(b'\n');
        let handle = std::thread::Builder::new()
            .name("amb-hil-csv".into())
            .spawn(move || write_blocks(file, text, columns.max(1), rx, tx))
            .map_err(|e| Error::Run(format!("cannot start the telemetry writer: {e}")))?;
        Ok(CsvWriter {
            path: path.to_owned(),
            columns,
            block: Vec::with_capacity(ROWS_PER_BLOCK * columns),
            full: Some(full),
            empty,
            handle,
        })
    }

    /// Queues one row (its first `columns` values); blocks only while the writer is
    /// [`BLOCKS_IN_FLIGHT`] blocks behind.
    pub fn push(&mut self, row: &[f64]) {
        let take = self.columns.min(row.len());
        self.block.extend_from_slice(&row[..take]);
        self.block
            .resize(self.block.len() + (self.columns - take), 0.0);
        if self.block.len() >= ROWS_PER_BLOCK * self.columns {
            self.send();
        }
    }

    fn send(&mut self) {
        let next = self
            .empty
            .try_recv()
            .unwrap_or_else(|_| Vec::with_capacity(ROWS_PER_BLOCK * self.columns));
        let block = std::mem::replace(&mut self.block, next);
        if let Some(tx) = &self.full {
            // A writer that stopped on an error drops its end: its error is `finish`'s.
            let _ = tx.send(block);
        }
    }

    /// Hands over the last rows and waits until the file is complete; returns the rows
    /// written.
    pub fn finish(mut self) -> Result<u64> {
        if !self.block.is_empty() {
            self.send();
        }
        self.full = None;
        let path = self.path;
        match self.handle.join() {
            Ok(r) => r.map_err(|e| Error::io(&path, e)),
            Err(_) => Err(Error::Run("the telemetry writer panicked".into())),
        }
    }
}

/// The writer thread: formats each block into `text` and writes it, until the run hangs up.
fn write_blocks(
    mut file: File,
    mut text: Vec<u8>,
    columns: usize,
    full: Receiver<Vec<f64>>,
    empty: Sender<Vec<f64>>,
) -> std::io::Result<u64> {
    let mut rows = 0;
    for mut block in full {
        for row in block.chunks_exact(columns) {
            format_row(row, &mut text);
        }
        rows += (block.len() / columns) as u64;
        file.write_all(&text)?;
        text.clear();
        block.clear();
        // The run may have finished and stopped taking blocks back.
        let _ = empty.try_send(block);
    }
    file.write_all(&text)?;
    file.flush()?;
    Ok(rows)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Rows through the writer thread come back from the file as the same bits, in order,
    /// across several blocks and a partial last one; special values as Rust prints them.
    #[test]
    fn csv_rows_read_back_bit_exact() {
        let dir = std::env::temp_dir().join(format!("amb-hil-csv-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("telemetry.csv");
        let mut w = CsvWriter::create(&path, "a [s],b [m],c [1]", 3).unwrap();
        let special = [
            f64::NAN,
            f64::INFINITY,
            f64::NEG_INFINITY,
            -0.0,
            5e-324,
            f64::MAX,
        ];
        let rows: Vec<[f64; 3]> = (0..2 * ROWS_PER_BLOCK + 7)
            .map(|k| {
                let t = k as f64 * 1e-4;
                [
                    t,
                    (t * 37.0).sin() * 1.3e-5,
                    special[k % special.len()] / 3.0,
                ]
            })
            .collect();
        for r in &rows {
            w.push(r);
        }
        assert_eq!(w.finish().unwrap(), rows.len() as u64);
        let text = std::fs::read_to_string(&path).unwrap();
        let mut lines = text.lines();
        assert_eq!(lines.next(), Some("a [s],b [m],c [1]"));
        let mut n = 0;
        for (line, r) in lines.zip(&rows) {
            let back: Vec<f64> = line.split(',').map(|v| v.parse().unwrap()).collect();
            assert_eq!(back.len(), 3, "{line}");
            for (b, v) in back.iter().zip(r) {
                assert!(
                    b.to_bits() == v.to_bits() || (b.is_nan() && v.is_nan()),
                    "{line}"
                );
            }
            n += 1;
        }
        assert_eq!(n, rows.len());
        assert!(text.contains(",NaN\n") && text.contains(",inf\n") && text.contains(",-inf\n"));
        let _ = std::fs::remove_dir_all(&dir);
    }

    /// `simulate`'s file, written while the run steps, holds the run's rows bit for bit (a
    /// lift-off and run-up with modal columns, one row per step: two blocks and a part).
    #[test]
    fn a_run_streams_its_rows_into_the_file() {
        let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
        let text = "[scenario]\nduration_s = 0.5\n[speed]\nstart_hz = 0.0\n[[speed.segment]]\n\
                    to_hz = 5.0\nrate_hz_per_s = 20.0\n[initial]\nlevitated = false\n\
                    [output]\ndecimation = 1\nmodal = true\n";
        let sc = amb_rig::scenario::Scenario::from_source(&amb_rig::config::Source::inline(
            "s.toml", text,
        ))
        .unwrap();
        let dir = std::env::temp_dir().join(format!("amb-hil-csv-run-{}", std::process::id()));
        let path = dir.join("out").join("telemetry.csv");
        let run = crate::sim::run::run_scenario_to(
            &root.join("hil/rsm.toml"),
            &sc,
            &[],
            false,
            Some(&path),
        )
        .unwrap();
        assert!(run.rows.len() > 2 * ROWS_PER_BLOCK, "{}", run.rows.len());
        let (names, cols) = amb_emu::telemetry::read_columns(&path).unwrap();
        assert_eq!(names.len(), run.layout.columns.len());
        for (c, col) in cols.iter().enumerate() {
            assert_eq!(col.len(), run.rows.len());
            for (k, v) in col.iter().enumerate() {
                assert_eq!(
                    v.to_bits(),
                    run.rows[k][c].to_bits(),
                    "{} row {k}",
                    names[c]
                );
            }
        }
        let _ = std::fs::remove_dir_all(&dir);
    }

    /// A file that cannot take the rows is `finish`'s error, naming it; the run is not held.
    #[test]
    fn a_full_disk_is_the_error_of_finish() {
        let path = Path::new("/dev/full");
        let mut w = CsvWriter::create(path, "a [s]", 1).unwrap();
        for k in 0..10 * ROWS_PER_BLOCK {
            w.push(&[k as f64]);
        }
        let e = w.finish().unwrap_err().to_string();
        assert!(e.contains("/dev/full"), "{e}");
    }

    /// Regression: the emulator's file printed values with `{:?}` (`1e16`,
    /// `1000000000000000.0`), `simulate`'s with `zmij` (`1e+16`, `1e15`). The same values
    /// through both writers give the same text, and it reads back to the same bits.
    #[test]
    fn the_emulator_and_simulate_write_a_value_alike() {
        let values = [
            0.0,
            -0.0,
            1234.0,
            0.1,
            1e-4,
            1.5e-7,
            -2.5e-5,
            1e15,
            1e16,
            123_456_789_012_345_680.0,
            f64::MAX,
            5e-324,
            f64::NAN,
            f64::INFINITY,
            f64::NEG_INFINITY,
        ];
        let dir =
            std::env::temp_dir().join(format!("amb-hil-writers-alike-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let header = "v [1],w [1],x [1]";
        let rows: Vec<[f64; 3]> = (0..values.len())
            .map(|k| [values[k], values[(k + 5) % values.len()], -values[k] / 3.0])
            .collect();
        let (mut s, w) =
            amb_emu::runtime::writer::Writer::start(&dir.join("run"), header, "vcan0", 64).unwrap();
        for r in &rows {
            let mut row = amb_emu::runtime::writer::TelemetryRow {
                len: 3,
                ..amb_emu::runtime::writer::TelemetryRow::default()
            };
            row.values[..3].copy_from_slice(r);
            assert!(s.telemetry(&row));
        }
        drop(s);
        assert_eq!(w.finish().unwrap().telemetry_rows, rows.len() as u64);
        let offline = dir.join("simulate.csv");
        let mut c = CsvWriter::create(&offline, header, 3).unwrap();
        for r in &rows {
            c.push(r);
        }
        c.finish().unwrap();
        let run = std::fs::read_to_string(dir.join("run/telemetry.csv")).unwrap();
        let sim = std::fs::read_to_string(&offline).unwrap();
        assert_eq!(run, sim);
        for (line, r) in run.lines().skip(1).zip(&rows) {
            for (text, v) in line.split(',').zip(r) {
                let back: f64 = text.parse().unwrap();
                assert!(
                    back.to_bits() == v.to_bits() || (back.is_nan() && v.is_nan()),
                    "{text} for {v:?}"
                );
            }
        }
        assert!(run.contains("1e+16"), "{run}");
        let _ = std::fs::remove_dir_all(&dir);
    }
}
