//! Pure control numerics: the discrete PID controller and, as the labs need them, the
//! metrics, tuning rules and models. Nothing here sees a clock, a file or a terminal:
//! every routine takes times and measurements as arguments, so the same code runs in
//! the TUI, headless, in virtual time and against a real brick.

pub mod pid;
