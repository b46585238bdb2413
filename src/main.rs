//! The `nxtscope` binary: parses the command line and turns errors into messages.

use std::process::ExitCode;

use clap::Parser;

fn main() -> ExitCode {
    let cli = nxtscope::cli::Cli::parse();
    let stdout = std::io::stdout();
    let mut out = stdout.lock();
    match nxtscope::cli::run(cli, &mut out) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("nxtscope: error: {e}");
            let mut source = std::error::Error::source(&e);
            while let Some(s) = source {
                eprintln!("  caused by: {s}");
                source = s.source();
            }
            ExitCode::FAILURE
        }
    }
}
