//! Running a sweep (`amb-hil sweep`): every variant's configuration checked first, then the
//! variants on worker threads, the table written (`sweep.csv`, `sweep.json`).

use std::path::{Path, PathBuf};
use std::time::Instant;

use amb_core::plant::PlantFault;
use amb_rig::config::range::{flag_int, Range};
use amb_rig::scenario::Scenario;

use super::{Axis, Outcome, Shard, SweepFile, SweepMeta, SweepRow};
use crate::progress::{Mode, Progress};
use crate::sim::run::{prepare, run_scenario};
use crate::sim::sweep;
use crate::{Error, Result};

/// What a sweep is asked to do (`amb-hil sweep`'s flags).
#[derive(Debug, Clone)]
pub struct Sweep {
    /// Rig file.
    pub rig: PathBuf,
    /// Scenario file.
    pub scenario: PathBuf,
    /// Swept rig values, `KEY=V1,V2,…`.
    pub set: Vec<String>,
    /// Worker threads (None: the machine's cores).
    pub jobs: Option<usize>,
    /// `K/N`: run only that slice.
    pub shard: Option<String>,
    /// Output folder.
    pub out: PathBuf,
    /// How progress is shown on stderr.
    pub progress: Mode,
}

/// Runs a sweep.
pub fn run(args: &Sweep) -> Result<Swept> {
    let (rig, out) = (&args.rig, &args.out);
    // A name (`constant-10hz`) is resolved once, before any work: the sweep's id reads the
    // same file the variants run.
    let scenario_path = &amb_rig::scenario::resolve(&args.scenario)?;
    let scenario = Scenario::load(scenario_path)?;
    let axes = sweep::parse_axes(&args.set)?;
    let shard = match &args.shard {
        Some(s) => Shard::parse(s)?,
        None => Shard::ALL,
    };
    let jobs = match args.jobs {
        Some(j) => flag_int("--jobs", j as i64, Range::new(1.0, 1024.0, ""))? as usize,
        None => std::thread::available_parallelism().map_or(1, |n| n.get()),
    };
    let total = sweep::variant_count(&axes);
    if total > MAX_VARIANTS {
        return Err(Error::Usage(format!(
            "sweep: {total} variants; at most {MAX_VARIANTS} in one sweep (split it)"
        )));
    }
    let indices = shard.indices(total);
    // Every variant's configuration first (cheap: no model is built): a misspelled key or a
    // value out of range is a usage error before anything runs, not a sweep of failed rows.
    for &i in &indices {
        prepare(rig, &scenario, &sweep::variant(&axes, i))?;
    }
    let start = Instant::now();
    let progress = Progress::start("sweep", "variants", indices.len(), args.progress);
    let rows = run_variants(rig, &scenario, &axes, &indices, jobs, &progress);
    progress.end();
    let wall = start.elapsed().as_secs_f64();
    let file = SweepFile {
        sweep: SweepMeta {
            id: id_of(rig, scenario_path, &axes)?,
            rig: rig.display().to_string(),
            scenario: scenario.name.clone(),
            axes,
            variants: total,
        },
        shard,
        rows,
    };
    write(out, &file)?;
    Ok(Swept {
        line: report(&file, jobs, wall, out),
        file,
        out: out.clone(),
    })
}

/// What a sweep leaves besides its files.
#[derive(Debug)]
pub struct Swept {
    /// The table.
    pub file: SweepFile,
    /// The line for people.
    pub line: String,
    /// The output folder.
    pub out: PathBuf,
}

impl Swept {
    /// A variant that failed (did not run, diverged, stopped) fails the sweep, after the
    /// table is written: one line listing the first few.
    pub fn result(&self) -> Result<()> {
        let (file, out) = (&self.file, &self.out);
        let failed: Vec<&SweepRow> = file.rows.iter().filter(|r| r.outcome.failed()).collect();
        if failed.is_empty() {
            return Ok(());
        }
        const LISTED: usize = 5;
        let list: Vec<String> = failed
            .iter()
            .take(LISTED)
            .map(|r| {
                format!(
                    "variant {} ({}): {}: {}",
                    r.variant,
                    r.values.join(", "),
                    r.outcome.as_str(),
                    r.fault.as_deref().unwrap_or("")
                )
            })
            .collect();
        Err(Error::Run(format!(
            "sweep: {} of {} variant(s) failed (see {}): {}{}",
            failed.len(),
            file.rows.len(),
            out.join("sweep.csv").display(),
            list.join("; "),
            if failed.len() > LISTED { "; …" } else { "" }
        )))
    }
}

/// Runs the variants `indices` of a sweep on `jobs` threads; rows in ascending variant order.
/// A variant that fails to start gets a row with outcome `not-run` and its error as `fault`;
/// one whose plant state diverged is `non-finite`, with the plant fault there.
pub fn run_variants(
    rig: &Path,
    scenario: &Scenario,
    axes: &[Axis],
    indices: &[usize],
    jobs: usize,
    progress: &Progress,
) -> Vec<SweepRow> {
    sweep::parallel_map(indices, jobs, |&variant| {
        let _job = progress.begin(&format!("variant {variant}"));
        let row = run_one(rig, scenario, axes, variant);
        tracing::debug!(variant, wall_s = row.wall_s, "variant done");
        row
    })
}

fn run_one(rig: &Path, scenario: &Scenario, axes: &[Axis], variant: usize) -> SweepRow {
    let sets = sweep::variant(axes, variant);
    let values = sets.iter().map(|o| o.text.clone()).collect();
    let start = Instant::now();
    match run_scenario(rig, scenario, &sets, false) {
        Ok(run) => {
            let s = run.summary;
            let outcome = match s.fault {
                Some(PlantFault::NonFinite { .. }) => Outcome::NonFinite,
                Some(PlantFault::InputSize { .. }) => Outcome::Stopped,
                None if s.contact_events > 0 => Outcome::Touchdown,
                None => Outcome::Ok,
            };
            SweepRow {
                variant,
                values,
                outcome,
                steps: s.steps,
                wall_s: s.wall_s,
                real_time_factor: s.real_time_factor,
                peak_displacement_m: s
                    .peak_displacement_m
                    .iter()
                    .map(|(k, v)| (k.clone(), v.as_f64().unwrap_or(f64::NAN)))
                    .collect(),
                contact_events: s.contact_events,
                fault: s.fault.map(|f| f.to_string()),
            }
        }
        Err(e) => SweepRow {
            variant,
            values,
            outcome: Outcome::NotRun,
            steps: 0,
            wall_s: start.elapsed().as_secs_f64(),
            real_time_factor: 0.0,
            peak_displacement_m: vec![],
            contact_events: 0,
            fault: Some(e.to_string()),
        },
    }
}

/// [`sweep::sweep_id`] of the rig and scenario files (already checked by `prepare`) and the
/// axes.
fn id_of(rig: &Path, scenario: &Path, axes: &[Axis]) -> Result<String> {
    let doc = |path: &Path| -> Result<toml::Value> {
        let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
        toml::from_str(&text)
            .map_err(|e| Error::Usage(format!("{}: {}", path.display(), e.message().trim_end())))
    };
    Ok(sweep::sweep_id(&doc(rig)?, &doc(scenario)?, axes))
}

/// Writes `sweep.json` and `sweep.csv` into `dir`.
pub fn write(dir: &Path, file: &SweepFile) -> Result<()> {
    std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
    let path = dir.join("sweep.json");
    let text = serde_json::to_string_pretty(file).map_err(|e| Error::json(&path, e))?;
    std::fs::write(&path, text + "\n").map_err(|e| Error::io(&path, e))?;
    let path = dir.join("sweep.csv");
    std::fs::write(&path, file.csv()).map_err(|e| Error::io(&path, e))
}

/// Reads `DIR/sweep.json`.
pub fn read(dir: &Path) -> Result<SweepFile> {
    let path = dir.join("sweep.json");
    let text = std::fs::read_to_string(&path).map_err(|e| Error::io(&path, e))?;
    serde_json::from_str(&text)
        .map_err(|e| Error::Usage(format!("{}: not a sweep.json: {e}", path.display())))
}

/// The line `amb-hil sweep` prints when its table is written.
fn report(file: &SweepFile, jobs: usize, wall_s: f64, out: &Path) -> String {
    let (shard, total) = (file.shard, file.sweep.variants);
    let head = format!("sweep {} / {}", file.sweep.rig, file.sweep.scenario);
    if file.rows.is_empty() {
        return format!(
            "{head}: shard {}/{} has no variants (the sweep has {total}; shard K runs variants \
             i with i mod {} = K−1); wrote an empty table to {}",
            shard.k,
            shard.n,
            shard.n,
            out.display()
        );
    }
    let serial: f64 = file.rows.iter().map(|r| r.wall_s).sum();
    let outcomes: Vec<String> = Outcome::ALL
        .iter()
        .filter_map(|&o| {
            let n = file.rows.iter().filter(|r| r.outcome == o).count();
            (n > 0).then(|| format!("{n} {}", o.as_str()))
        })
        .collect();
    format!(
        "{head}: {} of {total} variants (shard {}/{}) on {jobs} thread(s) in {wall_s:.2} s \
         (sum of run times {serial:.2} s, {:.2}× parallel): {}; wrote {}",
        file.rows.len(),
        shard.k,
        shard.n,
        serial / wall_s.max(1e-9),
        outcomes.join(", "),
        out.display()
    )
}

/// Variants of one sweep at most (each keeps a summary row in memory).
pub const MAX_VARIANTS: usize = 100_000;
