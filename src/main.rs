//! The `amb-hil` binary: parse → run → exit code. Errors are printed once, as one line.

use std::process::ExitCode;

use clap::Parser;

fn main() -> ExitCode {
    // Like other command-line tools, end quietly when the reader of stdout goes away
    // (`amb-hil modes --json | head`) instead of failing a write.
    // SAFETY: restoring the default disposition of one signal before any thread starts.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
    let cli = match amb_hil::cli::Cli::try_parse() {
        Ok(cli) => cli,
        Err(e) => {
            use clap::error::ErrorKind;
            if matches!(e.kind(), ErrorKind::DisplayHelp | ErrorKind::DisplayVersion) {
                let _ = e.print();
                return ExitCode::SUCCESS;
            }
            if e.kind() == ErrorKind::DisplayHelpOnMissingArgumentOrSubcommand {
                let _ = e.print();
                return ExitCode::from(2);
            }
            // One clear line: clap's first line, without the usage block (a line ending in
            // ':' takes the lines it introduces, e.g. the missing arguments).
            let text = e.render().to_string();
            let mut lines = text.lines().filter(|l| !l.trim().is_empty());
            let mut first = lines
                .next()
                .unwrap_or("error: invalid arguments")
                .trim_start_matches("error: ")
                .to_string();
            if first.ends_with(':') {
                let more: Vec<&str> = lines
                    .take_while(|l| l.starts_with(' ') && !l.trim().starts_with("Usage"))
                    .map(str::trim)
                    .collect();
                first = format!("{first} {}", more.join(", "));
            }
            eprintln!("amb-hil: {first} (see `amb-hil --help`)");
            return ExitCode::from(2);
        }
    };
    amb_hil::cli::init_logging(&cli);
    match amb_hil::cli::run(cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("amb-hil: error: {e}");
            ExitCode::from(e.exit_code() as u8)
        }
    }
}
