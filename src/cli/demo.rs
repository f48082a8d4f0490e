//! `amb-hil demo`: the emulator and the simulated controller on one machine
//! ([`amb_studies::demo`]): the flags, then the demo, then its line.

use std::path::PathBuf;

use clap::Args;

use amb_rig::Result;
use amb_studies::demo::{self, Demo};

/// Arguments of `amb-hil demo`.
#[derive(Debug, Args)]
pub struct DemoArgs {
    /// Output folder (created): summary.json, telemetry.csv, traffic.log, plots. Default:
    /// `amb-hil-demo` in the system's temporary folder (`$TMPDIR`, else `/tmp`), outside any
    /// source tree.
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Rig file (default: the embedded RSM rig).
    #[arg(long)]
    pub rig: Option<PathBuf>,
    /// `auto` (vcan0 if up, else loopback), `loopback` or an interface name.
    #[arg(long, default_value = "auto")]
    pub iface: String,
    /// Real time (absolute deadlines, the controller answering asynchronously) instead of
    /// lock-step; takes the scenario's 4 s of wall time.
    #[arg(long)]
    pub realtime: bool,
    /// Run in real time until Ctrl-C or SIGTERM with the live panel (at --http, default
    /// 127.0.0.1:8686) and faults to start from it; writes only summary.json.
    #[arg(long)]
    pub live: bool,
    #[command(flatten)]
    pub http: super::HttpArgs,
}

/// Runs the command.
pub fn run(args: &DemoArgs) -> Result<()> {
    let outcome = demo::run(&Demo {
        out: args.out.clone(),
        rig: args.rig.clone(),
        iface: args.iface.clone(),
        realtime: args.realtime,
        live: args.live,
        panel: args.http.setup(args.live)?,
    })?;
    if !super::quiet() {
        super::print_stdout(&outcome.text());
    }
    Ok(())
}
