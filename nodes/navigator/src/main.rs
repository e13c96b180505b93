//! `navigator`: the navigator executable.
fn main() {}
