//! Command-line interface: raw arguments (clap), logging set-up and dispatch to the
//! subcommands. Raw arguments are turned into validated configuration before anything runs.

use clap::{Parser, Subcommand, ValueEnum};

use amb_rig::Result;

pub mod bench;
pub mod case_study;
pub mod check;
pub mod commission;
pub mod controller;
pub mod demo;
pub mod modes;
pub mod rehearse;
pub mod run;
pub mod simulate;
pub mod stability;
pub mod sweep;

/// Real-time hardware-in-the-loop emulator of a flexible rotor on active magnetic bearings.
#[derive(Debug, Parser)]
#[command(name = "amb-hil", version, about, long_about = None, propagate_version = true)]
pub struct Cli {
    /// More log output (-v: debug, -vv: trace). `RUST_LOG` overrides both flags.
    #[arg(short, long, action = clap::ArgAction::Count, global = true)]
    pub verbose: u8,
    /// Less log output (-q: warnings only, -qq: errors only).
    #[arg(short, long, action = clap::ArgAction::Count, global = true, conflicts_with = "verbose")]
    pub quiet: u8,
    /// Log line format on stderr.
    #[arg(long, value_enum, default_value_t = LogFormat::Text, global = true)]
    pub log_format: LogFormat,
    #[command(subcommand)]
    pub command: Command,
}

/// Format of the log lines written to stderr.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum LogFormat {
    /// Human-readable lines.
    Text,
    /// One JSON object per line (for journald or log shippers).
    Json,
}

/// The subcommands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Eigenmodes of the rotor on the assigned AMB stiffness, and its Campbell diagram.
    Modes(modes::ModesArgs),
    /// Offline run of a rig and a scenario with the built-in controller.
    Simulate(simulate::SimulateArgs),
    /// The paper's section IV: run-ups for δ = 0.05 and 0.10, figures 1–6 and report.md.
    CaseStudy(case_study::CaseStudyArgs),
    /// Many offline runs: the product of `--set KEY=V1,V2,…` lists, in parallel, shardable.
    Sweep(sweep::SweepArgs),
    /// Cost of one plant step and the inner-damping overhead (figures of this machine).
    Bench(bench::BenchArgs),
    /// Validate a rig (with its [can] section) and compute the bus load at the polling rate.
    Check(check::CheckArgs),
    /// The real-time emulator loop against an AMB controller over CAN.
    Run(run::RunArgs),
    /// A simulated AMB controller (reference client of the DBC) on a CAN interface.
    Controller(controller::ControllerArgs),
    /// Emulator and simulated controller on this machine: lift-off and run-up, plots.
    Demo(demo::DemoArgs),
    /// Commissioning rehearsal: fault scenarios against the simulated controller, a report
    /// per fault (injected, supervision, contacts, peaks, recovery); `--minutes` soaks.
    Rehearse(rehearse::RehearseArgs),
    /// Commissioning measurements against the controller under test (ISO 14839-3
    /// sensitivity).
    Commission(commission::CommissionArgs),
    /// Closed-loop stability map: every mode's frequency, damping and log decrement vs speed.
    Stability(stability::StabilityArgs),
    /// The linear law's damping derived from a rigid-body damping-ratio target, printed.
    Design(stability::DesignArgs),
}

/// Installs the global tracing subscriber according to the flags and `RUST_LOG`.
pub fn init_logging(cli: &Cli) {
    use tracing_subscriber::EnvFilter;
    let level = match (cli.verbose, cli.quiet) {
        (0, 0) => "info",
        (1, _) => "debug",
        (v, _) if v >= 2 => "trace",
        (_, 1) => "warn",
        _ => "error",
    };
    let filter = EnvFilter::try_from_default_env().unwrap_or_else(|_| EnvFilter::new(level));
    let builder = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        .with_ansi(colour_on_stderr())
        .with_target(false);
    // A second initialisation (tests) is not an error worth reporting.
    let _ = match cli.log_format {
        LogFormat::Text => builder.try_init(),
        LogFormat::Json => builder.json().try_init(),
    };
}

static QUIET: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);

/// Whether `-q` was given: no progress, no human summary on stdout.
pub fn quiet() -> bool {
    QUIET.load(std::sync::atomic::Ordering::Relaxed)
}

/// Whether stderr gets colour: only a terminal, and never with `NO_COLOR` set to anything
/// but the empty string (<https://no-color.org>).
pub fn colour_on_stderr() -> bool {
    use std::io::IsTerminal;
    let no_color = std::env::var_os("NO_COLOR").is_some_and(|v| !v.is_empty());
    !no_color && std::io::stderr().is_terminal()
}

/// Whether clap's error is said in one line, as the command's own errors are: all but those
/// whose block names what is missing or offers a tip (a missing argument or subcommand, an
/// unknown argument or subcommand), which keep clap's rendering with the usage.
pub fn is_one_line(e: &clap::Error) -> bool {
    use clap::error::ErrorKind;
    !matches!(
        e.kind(),
        ErrorKind::MissingRequiredArgument
            | ErrorKind::MissingSubcommand
            | ErrorKind::DisplayHelpOnMissingArgumentOrSubcommand
            | ErrorKind::UnknownArgument
            | ErrorKind::InvalidSubcommand
            | ErrorKind::DisplayHelp
            | ErrorKind::DisplayVersion
    )
}

/// clap's rendering of a usage error as plain text, its help pointer naming the subcommand
/// in `args` (`try 'amb-hil modes --help'` rather than `try '--help'`). A one-line error
/// ([`is_one_line`]: a refused value, a conflict) is one line: clap's lines before the pointer joined by "; ", then the
/// pointer; any other error is clap's block (missing arguments by name, tips, usage).
pub fn usage_error_text(e: &clap::Error, args: impl Iterator<Item = String>) -> String {
    use clap::CommandFactory;
    let text = e.render().to_string();
    let cmd = Cli::command();
    let names: Vec<&str> = cmd.get_subcommands().map(|c| c.get_name()).collect();
    let args: Vec<String> = args.skip(1).collect();
    let help = match args.iter().find(|a| names.contains(&a.as_str())) {
        Some(sub) => format!("amb-hil {sub} --help"),
        None => "amb-hil --help".to_string(),
    };
    if is_one_line(e) {
        let parts: Vec<&str> = text
            .lines()
            .map(str::trim)
            .take_while(|l| !l.starts_with("Usage:") && !l.starts_with("For more information"))
            .filter(|l| !l.is_empty())
            .collect();
        format!("{} (see '{help}')\n", parts.join("; "))
    } else {
        text.replace("try '--help'", &format!("try '{help}'"))
    }
}

/// The live panel's flags (docs/api.md).
#[derive(Debug, Clone, clap::Args)]
pub struct HttpArgs {
    /// Serve the live panel and its API at ADDR (127.0.0.1:8686 when given alone); prints its
    /// URL, with the command token, on stdout.
    #[arg(long, value_name = "ADDR", num_args = 0..=1,
          default_missing_value = amb_emu::panel::DEFAULT_ADDR)]
    pub http: Option<String>,
    /// Let --http listen on an address other than loopback (prefer an SSH tunnel:
    /// ssh -L 8686:127.0.0.1:8686 BENCH).
    #[arg(long)]
    pub http_allow_remote: bool,
}

impl HttpArgs {
    /// The panel to serve: as asked, or at the default address when `always`.
    pub fn setup(&self, always: bool) -> Result<Option<amb_emu::session::PanelSetup>> {
        let addr = match &self.http {
            Some(a) => a.as_str(),
            None if always => amb_emu::panel::DEFAULT_ADDR,
            None => return Ok(None),
        };
        let config = amb_emu::panel::PanelConfig::parse(addr, self.http_allow_remote)?;
        let shown = std::sync::atomic::AtomicBool::new(false);
        Ok(Some(amb_emu::session::PanelSetup {
            config,
            // Once per command, though a rehearsal serves it for each of its runs. Into the
            // journal (a service) the URL goes without its token: the token file says it.
            announce: std::sync::Arc::new(move |p: &amb_emu::panel::PanelServer| {
                if !shown.swap(true, std::sync::atomic::Ordering::Relaxed) {
                    print_stdout(&if stdout_is_the_journal() {
                        format!(
                            "panel: http://{}/ (the command token is in {})",
                            p.addr(),
                            p.token_file().display()
                        )
                    } else {
                        format!("panel: {}", p.url())
                    });
                }
            }),
        }))
    }
}

/// Whether stdout is systemd's journal (`$JOURNAL_STREAM` names its device and inode).
fn stdout_is_the_journal() -> bool {
    use std::os::unix::fs::MetadataExt;
    let Some(stream) = std::env::var_os("JOURNAL_STREAM") else {
        return false;
    };
    std::fs::metadata("/proc/self/fd/1")
        .is_ok_and(|m| stream.to_string_lossy() == format!("{}:{}", m.dev(), m.ino()))
}

/// Runs the parsed command line.
pub fn run(cli: Cli) -> Result<()> {
    QUIET.store(cli.quiet > 0, std::sync::atomic::Ordering::Relaxed);
    match &cli.command {
        Command::Modes(args) => modes::run(args),
        Command::Bench(args) => bench::run(args),
        Command::Simulate(args) => simulate::run(args),
        Command::Sweep(args) => sweep::run(args),
        Command::CaseStudy(args) => case_study::run(args),
        Command::Check(args) => check::run(args),
        Command::Run(args) => run::run(args),
        Command::Controller(args) => controller::run(args),
        Command::Demo(args) => demo::run(args),
        Command::Rehearse(args) => rehearse::run(args),
        Command::Commission(args) => commission::run(args),
        Command::Stability(args) => stability::run(args),
        Command::Design(args) => stability::run_design(args),
    }
}

/// Writes `text` and a newline to stdout. A stdout that cannot take it (a closed pipe, a full
/// disk) is said once on stderr and is not an error of the command: results that matter are
/// written to their files first.
pub fn print_stdout(text: &str) {
    use std::io::Write;
    let mut out = std::io::stdout().lock();
    if let Err(e) = out
        .write_all(text.as_bytes())
        .and_then(|()| out.write_all(b"\n"))
        .and_then(|()| out.flush())
    {
        tracing::warn!("stdout: {e}; the output above was not printed in full");
    }
}
