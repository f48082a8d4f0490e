//! `amb-hil rehearse`: a commissioning rehearsal ([`amb_studies::rehearse`]): the flags, then
//! the rehearsal, then its lines.

use std::path::PathBuf;

use clap::Args;

use amb_rig::Result;
use amb_studies::rehearse::{self, soak_lines, Rehearsal};

/// Arguments of `amb-hil rehearse`.
#[derive(Debug, Args)]
pub struct RehearseArgs {
    /// Rig file with a [can] section.
    #[arg(long, default_value = "hil/rsm.toml")]
    pub rig: PathBuf,
    /// Scenario files, or folders whose `*.toml` files run in name order.
    #[arg(long, num_args = 1.., default_value = "hil/scenarios/faults")]
    pub scenarios: Vec<PathBuf>,
    /// `auto` (vcan0 if up, else loopback), `loopback` or a CAN interface.
    #[arg(long, default_value = "auto")]
    pub iface: String,
    /// Real time (absolute deadlines, the controller answering asynchronously) instead of
    /// lock-step.
    #[arg(long)]
    pub realtime: bool,
    /// Loop rate, Hz (default: the rig's); the substeps are raised so that the integration
    /// step stays no longer than the rig's.
    #[arg(long)]
    pub rate_hz: Option<f64>,
    /// Lock-step: a controller that has not answered for this long is taken for gone
    /// (counted), ms.
    #[arg(long, default_value_t = 1000.0)]
    pub lockstep_timeout_ms: f64,
    /// Soak: repeat the scenario list until this much wall time has passed (0: once), min.
    /// Each round overwrites the per-scenario files; the report sums every round.
    #[arg(long, default_value_t = 0.0)]
    pub minutes: f64,
    /// Output folder: <scenario>/{summary.json,telemetry.csv,traffic.log}, report.md,
    /// report.json.
    #[arg(long, default_value = "amb-hil-rehearsal")]
    pub out: PathBuf,
    /// Also write a JUnit XML report here (a suite per scenario, a case per expectation).
    #[arg(long, value_name = "FILE")]
    pub junit: Option<PathBuf>,
    /// Do not judge the scenarios' `[[expect]]`: a soak under a flood or at another rate,
    /// where what they state is not asked of the controller (`hil/soak` passes it).
    #[arg(long)]
    pub skip_expectations: bool,
    #[command(flatten)]
    pub http: super::HttpArgs,
}

/// Runs the command.
pub fn run(args: &RehearseArgs) -> Result<()> {
    let outcome = rehearse::run(&Rehearsal {
        rig: args.rig.clone(),
        scenarios: args.scenarios.clone(),
        iface: args.iface.clone(),
        realtime: args.realtime,
        rate_hz: args.rate_hz,
        lockstep_timeout_ms: args.lockstep_timeout_ms,
        minutes: args.minutes,
        out: args.out.clone(),
        junit: args.junit.clone(),
        expectations: !args.skip_expectations,
        panel: args.http.setup(false)?,
    })?;
    super::print_stdout(&soak_lines(&outcome.report));
    eprintln!("rehearsal report: {}", outcome.report_md.display());
    outcome.result()
}
