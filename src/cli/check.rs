//! `amb-hil check --rig FILE`: validates a rig and prints the worst-case bus load of its
//! frame set ([`amb_studies::check`]).

use std::path::PathBuf;

use clap::Args;

use amb_rig::config::range::{flag, ranges};
use amb_rig::scenario::Scenario;
use amb_rig::{Error, Result};
use amb_studies::check::{bus_report, render, timeline, validate, WARN_LOAD};

/// Arguments of `amb-hil check`.
#[derive(Debug, Args)]
pub struct CheckArgs {
    /// Rig file (TOML).
    #[arg(long)]
    pub rig: PathBuf,
    /// Print one JSON object on stdout instead of the table.
    #[arg(long)]
    pub json: bool,
    /// Polling rate to check instead of the rig's `[loop] rate_hz`, Hz.
    #[arg(long, value_name = "HZ")]
    pub rate_hz: Option<f64>,
    /// Scenario to check with the rig (its overrides, initial state, duration), as
    /// `simulate` and `run` would use it.
    #[arg(long)]
    pub scenario: Option<PathBuf>,
}

/// Runs `amb-hil check`.
pub fn run(args: &CheckArgs) -> Result<()> {
    if let Some(r) = args.rate_hz {
        flag("--rate-hz", r, ranges::LOOP_RATE_HZ)?;
    }
    let scenario = args.scenario.as_deref().map(Scenario::load).transpose()?;
    let rig = validate(&args.rig, scenario.as_ref())?;
    let rate = args.rate_hz.unwrap_or(rig.loop_rate_hz);
    if rig.controller.is_none() {
        tracing::warn!(
            "rig {}: no [controller] section: `simulate`, `demo` and `amb-hil controller` need one",
            rig.name
        );
    }
    let Some(can) = &rig.can else {
        super::print_stdout(&format!(
            "rig {}: valid; it has no [can] section (`run` needs one), so there is no bus load \
             to check",
            rig.name
        ));
        return Ok(());
    };
    let report = bus_report(&rig.name, can, rate);
    if args.json {
        println!(
            "{}",
            serde_json::to_string_pretty(&report).map_err(|e| Error::json("stdout", e))?
        );
    } else {
        print!("{}", render(&report));
        print!("{}", timeline(&report));
    }
    match report.verdict {
        "overload" => Err(Error::Check(format!(
            "bus load {:.1} % at {:.0} Hz exceeds 100 %{}",
            100.0 * report.total_load,
            rate,
            report
                .advice
                .first()
                .map_or(String::new(), |a| format!("; {a}"))
        ))),
        "warning" => {
            tracing::warn!(
                "bus load {:.1} % at {:.0} Hz is above {:.0} %",
                100.0 * report.total_load,
                rate,
                100.0 * WARN_LOAD
            );
            Ok(())
        }
        _ => Ok(()),
    }
}
