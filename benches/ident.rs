//! Benchmarks of control::ident (being written).
fn main() {}
