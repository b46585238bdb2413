//! nxtscope: a terminal oscilloscope and PID tuner for LEGO Mindstorms NXT motors.
//!
//! The crate is layered so that dependencies point down only:
//!
//! - [`cli`]: the command line (clap); turns arguments into runs and prints results.
//! - [`engine`]: the fixed-rate loop that connects a backend to an experiment, owns the
//!   clock (virtual or real), keeps timing statistics and fans samples out.
//! - [`experiment`]: the lab procedures as state machines (measurement in, actuation out).
//! - [`control`]: pure numerics (PID, ...), with no I/O and no clock.
//! - [`backend`]: the "brick with motors" trait and its implementations (the simulator).
//! - [`datalog`]: the CSV datalog schema, its streaming writer, its reader, and the JSON
//!   sidecar.

pub mod backend;
pub mod cli;
pub mod control;
pub mod datalog;
pub mod engine;
pub mod experiment;
pub mod figure;
pub mod import;
pub mod stats;
pub mod tui;
