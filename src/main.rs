//! The `amb-hil` binary: parse → run → exit code. Errors are printed once, as one line.

mod cli;

use std::process::ExitCode;

use clap::Parser;

fn main() -> ExitCode {
    // Like other command-line tools, end quietly when the reader of stdout goes away
    // (`amb-hil modes --json | head`) instead of failing a write.
    // SAFETY: restoring the default disposition of one signal before any thread starts.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
    let cli = match cli::Cli::try_parse() {
        Ok(cli) => cli,
        Err(e) => {
            // clap's own rendering: the missing arguments by name, "a similar argument
            // exists" tips, the subcommand's usage and help pointer; colour only on a
            // terminal without NO_COLOR.
            use clap::error::ErrorKind;
            let ok = matches!(e.kind(), ErrorKind::DisplayHelp | ErrorKind::DisplayVersion);
            if ok || (cli::colour_on_stderr() && !cli::is_one_line(&e)) {
                let _ = e.print();
            } else {
                // Plain text: the help pointer names the subcommand the error is about.
                eprint!("{}", cli::usage_error_text(&e, std::env::args()));
            }
            return ExitCode::from(if ok { 0 } else { 2 });
        }
    };
    cli::init_logging(&cli);
    match cli::run(cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            // One line, whatever a library's message holds (TOML parse errors quote the
            // offending line with a caret under it).
            let text = e.to_string();
            let parts: Vec<&str> = text
                .lines()
                .map(str::trim)
                .filter(|l| !l.is_empty())
                .collect();
            eprintln!("amb-hil: error: {}", parts.join(" "));
            ExitCode::from(e.exit_code() as u8)
        }
    }
}
