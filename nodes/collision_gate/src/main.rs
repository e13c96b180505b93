//! collision_gate (placeholder).
fn main() {}
