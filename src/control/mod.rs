//! Pure control numerics: the discrete PID controller ([`pid`]), step-response metrics
//! ([`metrics`], and of a stream of samples in constant memory, [`step_stream`]), the
//! ultimate-gain tuning rules ([`tuning`]), the relay (Åström–Hägglund) limit-cycle
//! analysis ([`relay`]), linear time-invariant models ([`lti`]: transfer functions, state
//! space, ZOH discretisation, frequency response, margins), system identification from a
//! step ([`ident`]), model-based PID design ([`design`]) and its check on the motor as it
//! is, saturating ([`motor_design`]).
//! Nothing here sees a clock, a file or a terminal: every routine takes times and
//! measurements as arguments, so the same code runs in the TUI, headless, in virtual
//! time and against a real brick. Each routine's doc comment states its definition and
//! whose convention (python-control, MATLAB) it follows.

pub mod design;
pub mod ident;
pub mod lti;
pub mod metrics;
pub mod motor_design;
pub mod pid;
pub mod relay;
pub mod step_stream;
pub mod tuning;
