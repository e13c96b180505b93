//! kg (placeholder).
fn main() {}
