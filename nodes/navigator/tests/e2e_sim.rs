//! End to end, live (issue 14): `sim run` (the office world over DDS, on simulated time) + the real
//! `collision_gate` + the `navigator` with the office KG (data/office_kg/office.kg) and the real
//! MiniLM and EfficientNet-Lite0 models, all three our executables as a user launches them, and a
//! real rclpy client (tests/oracles/e2e_sim.py) that says "I am thirsty, find the water for me" on
//! `/instruction`. Passes when the navigator says `arrived`, the simulator's ground truth puts the
//! Leo within 1.0 m of the water dispenser in the pantry, and the simulator counted no collision.
//! The preemption run first asks for the printer, preempts it mid-way with the thirsty
//! instruction, and after arriving says "Stop!" (state stopped). The action run sends the thirsty
//! instruction as a goal of the `navigate_instruction` action server through a real rclpy
//! `ActionClient` (ste_vln_msgs/action/NavigateInstruction, the rclpy package that
//! tests/oracles/build_interfaces.py generates from msgs/ and scripts/setup installs) and asks
//! for feedback and a SUCCEEDED result with success=true besides the stop at the dispenser.
//!
//! `sim` and `collision_gate` come from the target directory beside `navigator` (`cargo test
//! --workspace` builds them). The run's logs stay in `target/e2e_sim/<mode>/`.

mod support;

use support::*;

/// One closed loop at a time: two of them on a 2-core machine would only measure the machine.
static ONE_AT_A_TIME: std::sync::Mutex<()> = std::sync::Mutex::new(());

fn e2e(mode: &str) {
    let _one = ONE_AT_A_TIME
        .lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner);
    let Some(_) = minilm() else { return };
    let Some(_) = view_model(ste_infer::ViewModel::EfficientNetLite0) else {
        return;
    };
    let Some(py) = python("rclpy, diagnostic_msgs.msg, geometry_msgs.msg, std_msgs.msg") else {
        return;
    };
    if mode == "action" && !generated_interfaces(&py, "ste_vln_msgs.action") {
        return;
    }
    let Some(()) = netns_ok() else { return };
    run_stack(
        &py,
        "e2e_sim.py",
        &format!("e2e_sim/{mode}"),
        &[mode],
        "e2e: OK",
    );
}

#[test]
fn thirsty_instruction_on_the_topic_stops_the_leo_at_the_water_dispenser() {
    e2e("topic");
}

#[test]
fn a_second_instruction_preempts_the_first_and_stop_stops() {
    e2e("preempt");
}

#[test]
fn thirsty_instruction_through_the_action_server_succeeds_at_the_water_dispenser() {
    e2e("action");
}
