//! The gonio binary.
fn main() {}
