//! Benchmarks of control::lti (being written).
fn main() {}
