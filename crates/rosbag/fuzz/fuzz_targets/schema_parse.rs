//! ros2msg schema parser on arbitrary text; a schema that parses also decodes a fixed payload.
#![no_main]

use libfuzzer_sys::fuzz_target;
use ste_rosbag::Schema;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else { return };
    let lookup = |n: &str| ste_msgs::schema(n);
    if let Ok(s) = Schema::parse_with("fuzz/msg/Root", text, &lookup) {
        let payload = [0u8, 1, 0, 0, 3, 0, 0, 0, b'a', b'b', 0, 0, 1, 0, 0, 0, 2, 0, 0, 0];
        if let Ok(v) = s.decode(&payload) {
            let _ = serde_json::to_string(&v);
        }
    }
    let _ = Schema::parse("fuzz/srv/Root_Event", text);
});
