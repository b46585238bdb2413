//! The `nxtscope` binary: parses the command line and turns errors into messages.

use std::process::ExitCode;

use clap::Parser;

fn main() -> ExitCode {
    let cli = nxtscope::cli::Cli::parse();
    let stdout = std::io::stdout();
    let mut out = stdout.lock();
    match nxtscope::cli::run(cli, &mut out) {
        Ok(()) => ExitCode::SUCCESS,
        // A closed pipe (`nxtscope … | head`) is not an error of ours.
        Err(nxtscope::cli::CliError::Stdout(e)) if e.kind() == std::io::ErrorKind::BrokenPipe => {
            ExitCode::SUCCESS
        }
        Err(e @ nxtscope::cli::CliError::Interrupted { .. }) => {
            eprintln!("nxtscope: {e}");
            ExitCode::from(130)
        }
        // Every message already says what went wrong and where, causes included.
        Err(e) => {
            eprintln!("nxtscope: error: {e}");
            ExitCode::FAILURE
        }
    }
}
