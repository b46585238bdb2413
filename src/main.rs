//! The `nxtscope` binary: parses the command line and turns errors into messages.

use std::process::ExitCode;

use clap::Parser;

/// The conventional exit code of a process ended by signal `sig`: 128 + its number.
fn signal_exit(sig: Option<i32>) -> ExitCode {
    let code = 128 + sig.unwrap_or(nix::libc::SIGINT);
    ExitCode::from(u8::try_from(code).unwrap_or(255))
}

fn main() -> ExitCode {
    // A file-size limit or a closed pipe must fail a write, not kill the process with
    // the motors running.
    if let Err(e) = nxtscope::engine::survive_write_signals() {
        eprintln!("nxtscope: error: cannot install the signal handlers: {e}");
        return ExitCode::FAILURE;
    }
    let cli = nxtscope::cli::Cli::parse();
    let stdout = std::io::stdout();
    let mut out = stdout.lock();
    match nxtscope::cli::run(cli, &mut out) {
        // The TUI (or the virtual brick) ended by a signal: said, with its exit code.
        Ok(()) => match nxtscope::engine::stop_signal() {
            None => ExitCode::SUCCESS,
            Some(sig) => {
                eprintln!("nxtscope: ended by {}", nxtscope::engine::signal_name(sig));
                signal_exit(Some(sig))
            }
        },
        // A closed pipe (`nxtscope … | head`) is not an error of ours.
        Err(nxtscope::cli::CliError::Stdout(e)) if e.kind() == std::io::ErrorKind::BrokenPipe => {
            ExitCode::SUCCESS
        }
        Err(e @ nxtscope::cli::CliError::Interrupted { signal, .. }) => {
            eprintln!("nxtscope: {e}");
            signal_exit(signal)
        }
        // Every message already says what went wrong and where, causes included.
        Err(e) => {
            eprintln!("nxtscope: error: {e}");
            ExitCode::FAILURE
        }
    }
}
