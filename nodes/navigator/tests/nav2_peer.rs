//! `goal_output: nav2` against a ROS 2 peer outside our code (issue 14): `sim run` + the real
//! `collision_gate` + the `navigator` with `-p goal_output:=nav2`, and a stand-in Nav2
//! (tests/oracles/nav2_peer.py): an rclpy `ActionServer` of `nav2_msgs/action/NavigateToPose`
//! (the rclpy package tests/oracles/build_interfaces.py generates from
//! msgs/action/nav2_msgs/NavigateToPose.action) that drives the simulated Leo through the gate's
//! `cmd_vel_nav`, sends feedback and succeeds. Passes when the navigator's goals equal its
//! `/goal_pose`, it goes on after a goal's result, a new instruction and "Stop!" each cancel the
//! outstanding goal, and the simulator counted no collision.
//!
//! `sim` and `collision_gate` come from the target directory beside `navigator`. The run's logs
//! stay in `target/nav2_peer/`.

mod support;

use support::*;

#[test]
fn nav2_goals_are_followed_and_cancelled_by_a_new_instruction_and_by_stop() {
    let Some(_) = minilm() else { return };
    let Some(_) = view_model(ste_infer::ViewModel::EfficientNetLite0) else {
        return;
    };
    let Some(py) = python("rclpy, diagnostic_msgs.msg, geometry_msgs.msg, nav_msgs.msg") else {
        return;
    };
    if !generated_interfaces(&py, "nav2_msgs.action") {
        return;
    }
    let Some(()) = netns_ok() else { return };
    run_stack(&py, "nav2_peer.py", "nav2_peer", &[], "nav2: OK");
}
