#[path = "../../../tests/gate_faults.rs"]
mod gate_faults;
#[path = "../../../tests/gate_nav2.rs"]
mod gate_nav2;
#[path = "../../../tests/gate_safety.rs"]
mod gate_safety;
