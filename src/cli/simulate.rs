//! `amb-hil simulate`: one offline run of a rig and a scenario with the built-in controller,
//! as fast as the machine allows: telemetry CSV, `summary.json` and pictures.

use std::io::IsTerminal;
use std::path::PathBuf;

use clap::Args;

use amb_rig::config::parse_sets;
use amb_rig::scenario::Scenario;
use amb_rig::{Error, Result};
use amb_studies::expect;
use amb_studies::junit::RunSuite;
use amb_studies::sim::run::{
    check_expectations, run_scenario_to, summary_text, write_plots, write_summary,
};

/// Arguments of `amb-hil simulate`.
#[derive(Debug, Args)]
pub struct SimulateArgs {
    /// Rig file (TOML).
    #[arg(long)]
    pub rig: PathBuf,
    /// Scenario file (TOML), or the name of one in `hil/scenarios/` (`runup-0.1hz`).
    #[arg(long)]
    pub scenario: PathBuf,
    /// Output folder (created).
    #[arg(long)]
    pub out: PathBuf,
    /// Override a rig value, e.g. `--set inner_damping.log_decrement=0.1` (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// Skip the pictures.
    #[arg(long)]
    pub no_plots: bool,
    /// Print the summary on stdout instead of the lines for people: the fields of
    /// `summary.json`, numbers rounded to 6 significant digits (the file keeps every digit).
    #[arg(long)]
    pub json: bool,
    /// Also write a JUnit XML report here (the run, and one case per `[[expect]]`).
    #[arg(long, value_name = "FILE")]
    pub junit: Option<PathBuf>,
}

/// Runs the command.
pub fn run(args: &SimulateArgs) -> Result<()> {
    let scenario = Scenario::load(&args.scenario)?;
    let extra = parse_sets(&args.set)?;
    // The telemetry is written while the run steps; the summary after it.
    let run = run_scenario_to(
        &args.rig,
        &scenario,
        &extra,
        std::io::stderr().is_terminal() && !super::quiet(),
        Some(&args.out.join("telemetry.csv")),
    )?;
    write_summary(&args.out, &run)?;
    let plots = if args.no_plots {
        vec![]
    } else {
        write_plots(&args.out, &run)?
    };
    let s = &run.summary;
    if args.json {
        let text = serde_json::to_string_pretty(&amb_studies::json::round_json(
            serde_json::to_value(s).map_err(|e| Error::json("<stdout>", e))?,
            amb_studies::json::JSON_DIGITS,
        ))
        .map_err(|e| Error::json("<stdout>", e))?;
        super::print_stdout(&text);
    } else if !super::quiet() {
        super::print_stdout(&summary_text(s, &args.out, &plots));
    }
    // A diverged plant is a failed run, as in `amb-hil run`; the outputs up to it stay.
    let failure = s.fault.as_ref().map(|f| {
        format!(
            "{} / {}: {f} (outputs up to it in {})",
            s.rig,
            s.scenario,
            args.out.display()
        )
    });
    let checks = check_expectations(&scenario, &run)?;
    let seed = amb_rig::config::load_rig(&args.rig, &[&scenario.overrides[..], &extra].concat())
        .and_then(|r| r.plant_config())
        .map_or(0, |p| p.seed);
    expect::conclude(
        &RunSuite {
            scenario: &s.scenario,
            scenario_file: &args.scenario.display().to_string(),
            rig: &args.rig.display().to_string(),
            seed,
            repeatable: true,
            completes: "the run completes",
            failure,
            checks: &checks,
            system_out: format!("summary: {}", args.out.join("summary.json").display()),
            time_s: s.wall_s,
        },
        args.junit.as_deref(),
    )
}
