//! `sim`: the simulator executable.
fn main() {}
