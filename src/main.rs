//! The `nxtscope` binary: parses the command line and turns errors into messages.

use std::process::ExitCode;

use clap::Parser;

/// The conventional exit code of a process ended by signal `sig`: 128 + its number.
fn signal_exit(sig: Option<i32>) -> ExitCode {
    let code = 128 + sig.unwrap_or(nix::libc::SIGINT);
    ExitCode::from(u8::try_from(code).unwrap_or(255))
}

/// Ctrl-Z ended a run, its motors stopped and its log saved: now suspend, as the user
/// asked, and say on resuming that the run is over.
fn suspend_after_the_run() {
    eprintln!("nxtscope: suspended; `fg` resumes (the run is over: nothing will move)");
    match nxtscope::engine::suspend_self() {
        Ok(()) => eprintln!(
            "nxtscope: resumed: the run ended when it was suspended, with its motors stopped"
        ),
        Err(e) => eprintln!("nxtscope: cannot suspend ({e}): ending instead"),
    }
}

/// A test hook: `NXTSCOPE_TEST_PANIC_THREAD_AFTER_S=S` panics a thread of its own S
/// seconds in, to check that a panic on any thread stops the motors (tests/failsafe.rs).
fn test_panic_on_a_thread() {
    let Some(after_s) = std::env::var("NXTSCOPE_TEST_PANIC_THREAD_AFTER_S")
        .ok()
        .and_then(|v| v.parse::<f64>().ok())
        .filter(|s| s.is_finite() && *s >= 0.0)
    else {
        return;
    };
    let _ = std::thread::Builder::new()
        .name("nxtscope-test-panic".to_string())
        .spawn(move || {
            std::thread::sleep(std::time::Duration::from_secs_f64(after_s));
            panic!("NXTSCOPE_TEST_PANIC_THREAD_AFTER_S: a panic on purpose");
        });
}

fn main() -> ExitCode {
    // A file-size limit or a closed pipe must fail a write, not kill the process with
    // the motors running.
    if let Err(e) = nxtscope::engine::survive_write_signals() {
        eprintln!("nxtscope: error: cannot install the signal handlers: {e}");
        return ExitCode::FAILURE;
    }
    // A panic on any thread ends every run at its next tick, the motors stopped.
    let default_hook = std::panic::take_hook();
    std::panic::set_hook(Box::new(move |info| {
        let thread = std::thread::current();
        let message = info.payload_as_str().unwrap_or("a panic");
        nxtscope::engine::note_panic(thread.name().unwrap_or("unnamed"), message);
        default_hook(info);
    }));
    test_panic_on_a_thread();
    let cli = nxtscope::cli::Cli::parse();
    // Not locked for the whole run: a panic on another thread while the TUI runs must be
    // able to write to the terminal (ratatui's hook restores it), or it would hang there.
    let mut out = std::io::stdout();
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
            if signal == Some(nix::libc::SIGTSTP) {
                suspend_after_the_run();
            }
            signal_exit(signal)
        }
        // No terminal for the TUI: a usage error (exit 2), like a bad argument.
        Err(e @ nxtscope::cli::CliError::Tui(nxtscope::tui::TuiError::NoTerminal(_))) => {
            eprintln!("nxtscope: error: {e}");
            ExitCode::from(2)
        }
        // Every message already says what went wrong and where, causes included.
        Err(e) => {
            eprintln!("nxtscope: error: {e}");
            ExitCode::FAILURE
        }
    }
}
