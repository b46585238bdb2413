//! nxtscope: a terminal oscilloscope and PID tuner for LEGO Mindstorms NXT motors.
//!
//! The crate is layered. Every module is listed here above the modules it uses, and the
//! rule is that dependencies point down only: a module imports from modules below it in
//! this list, never from one above it.
//!
//! - [`cli`]: the command line (clap): turns arguments into runs, offline computations
//!   and figures, prints the results, and starts the TUI.
//! - [`tui`]: the terminal user interface (ratatui): the live scope and tuner over a
//!   running engine, and the replay of a saved datalog.
//! - [`session`]: what the TUI runs, below it: a session on the engine's thread (or in
//!   virtual steps for tests), the lab's experiment that takes the TUI's commands, and the
//!   recorder of `w`'s datalog.
//! - [`report`]: the lab report of a session's logs: each lab's tables and figures in
//!   the papers' order, written as Markdown, HTML or a LaTeX fragment.
//! - [`figure`]: the lab-report figures (plotters, PNG or SVG) of a run's samples and of
//!   a model's Bode plot.
//! - [`engine`]: the fixed-rate loop that connects a backend to an experiment, owns the
//!   clock (virtual or real), keeps timing statistics and fans samples out.
//! - [`loop_core`]: which CPU core the loop's thread runs on, and keeping every other
//!   thread off it.
//! - [`experiment`]: the lab procedures as state machines (measurement in, actuation out).
//! - [`import`]: other tools' CSV datalogs (NXC, ROBOTC, a spreadsheet) read as samples,
//!   their units converted.
//! - [`datalog`]: the CSV datalog schema, its streaming writer, its reader, and the JSON
//!   sidecar.
//! - [`backend`]: the "brick with motors" trait and its implementations: the simulator,
//!   an NXT over USB or Bluetooth serial, and the virtual brick that speaks the NXT
//!   protocol.
//! - [`control`]: pure numerics (PID, step metrics, tuning rules, relay analysis, LTI
//!   models, identification, design), with no I/O and no clock.
//! - [`stats`]: small statistics (percentiles) shared by every layer.
//!
//! Only [`cli`] and [`tui`] see a terminal, only [`engine`] owns a clock, and [`control`]
//! and [`stats`] import nothing from the crate. No import runs up a layer.

pub mod backend;
pub mod cli;
pub mod control;
pub mod datalog;
pub mod engine;
pub mod experiment;
pub mod figure;
pub mod import;
pub mod loop_core;
pub mod report;
pub mod session;
pub mod stats;
pub mod tui;
