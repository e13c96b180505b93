//! The `.msg` parser and rosbag2's dependency rule on arbitrary text: errors, never panics.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else { return };
    let _ = ste_msgs::spec::parse_msg("fuzz_msgs/msg/Fuzz", text);
    let _ = ste_msgs::spec::msg_dependencies(text, "fuzz_msgs");
});
