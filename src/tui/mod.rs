//! The terminal user interface (being built, issue 4): themes so far. The app state and
//! key handling are pure, drawing takes the state and a frame, and the engine runs on
//! its own thread so drawing never delays the loop.

pub mod lab;
pub mod plot;
pub mod session;
pub mod theme;
