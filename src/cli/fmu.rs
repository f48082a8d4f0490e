//! `amb-hil fmu`: the rig's plant as an FMI 3.0 (or 2.0) co-simulation FMU ([`amb_fmu::package`]).

use std::path::PathBuf;

use clap::Args;

use amb_rig::Result;

/// Arguments of `amb-hil fmu`.
#[derive(Debug, Args)]
pub struct FmuArgs {
    /// Rig file (TOML).
    #[arg(long)]
    pub rig: PathBuf,
    /// The FMU to write (`rsm.fmu`).
    #[arg(long)]
    pub out: PathBuf,
    /// Override a rig value in the FMU's rig, e.g. `--set loop.rate_hz=10000` (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// FMI version: 3 (default) or 2 (co-simulation both; for tools that import only 2.0).
    #[arg(long, default_value_t = 3, value_parser = clap::value_parser!(u8).range(2..=3))]
    pub fmi: u8,
    /// The FMU's shared library (default: `libamb_fmu.so` next to this executable, which
    /// `cargo build` puts there).
    #[arg(long, value_name = "FILE")]
    pub library: Option<PathBuf>,
}

/// Runs the command.
pub fn run(args: &FmuArgs) -> Result<()> {
    let w = amb_fmu::package::write_fmu(&amb_fmu::package::FmuSpec {
        rig: &args.rig,
        overrides: &amb_rig::config::parse_sets(&args.set)?,
        out: &args.out,
        library: args.library.as_deref(),
        fmi: amb_fmu::package::Fmi::from_major(args.fmi)?,
    })?;
    if !super::quiet() {
        super::print_stdout(&format!(
            "{}: FMI {} co-simulation FMU of rig {} ({} variables, fixed step {} s)",
            w.path.display(),
            w.fmi.version(),
            w.rig,
            w.variables,
            w.step_s
        ));
    }
    Ok(())
}
