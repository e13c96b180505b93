//! `bag`: the ste-vln bag tool (placeholder).
fn main() {}
