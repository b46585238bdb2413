//! Pure control numerics: the discrete PID controller, step-response metrics, the
//! ultimate-gain tuning rules, the relay (Åström–Hägglund) limit-cycle analysis, linear
//! time-invariant models (transfer functions, state space, ZOH discretisation, frequency
//! response, margins), system identification from a step, and model-based PID design; step metrics of a stream of
//! samples in constant memory.
//! Nothing here sees a clock, a file or a terminal: every routine takes times and
//! measurements as arguments, so the same code runs in the TUI, headless, in virtual
//! time and against a real brick. Each routine's doc comment states its definition and
//! whose convention (python-control, MATLAB) it follows.

pub mod design;
pub mod ident;
pub mod lti;
pub mod metrics;
pub mod pid;
pub mod relay;
pub mod step_stream;
pub mod tuning;
