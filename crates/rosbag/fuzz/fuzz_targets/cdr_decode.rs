//! Dynamic CDR decoder on several schemas, plus typed ste-msgs decoding, on arbitrary payloads.
//! The first input byte picks the schema; the rest is the payload.
#![no_main]

use std::sync::OnceLock;

use libfuzzer_sys::fuzz_target;
use ste_msgs::{geometry_msgs, nav_msgs, sensor_msgs, tf2_msgs};
use ste_rosbag::{Schema, decode_typed};

const KITCHEN_SINK: &str = "bool b\nbyte y\nchar c\nint8 i8\nuint8 u8\nint16 i16\nuint16 u16\n\
int32 i32\nuint32 u32\nint64 i64\nuint64 u64\nfloat32 f32\nfloat64 f64\nstring s\nstring<=3 bs\n\
wstring w\nint32[3] fixed\nfloat64[] seq\nint16[<=2] bseq\nstring[] strs\nInner[] inners\n\
Inner[2] two\nEmpty e\nEmpty[] es\n\
================================================================================\n\
MSG: fuzz/Inner\nuint8[] data\nstring name\nfloat32[<=4] v\n\
================================================================================\n\
MSG: fuzz/Empty\n";

const TYPES: &[&str] = &[
    "sensor_msgs/msg/LaserScan",
    "sensor_msgs/msg/Imu",
    "nav_msgs/msg/Odometry",
    "tf2_msgs/msg/TFMessage",
    "nav_msgs/msg/OccupancyGrid",
    "sensor_msgs/msg/Image",
];

fn schemas() -> &'static Vec<Schema> {
    static S: OnceLock<Vec<Schema>> = OnceLock::new();
    S.get_or_init(|| {
        let mut v = vec![Schema::parse("fuzz/msg/Sink", KITCHEN_SINK).expect("kitchen sink parses")];
        for t in TYPES {
            let text = ste_msgs::schema(t).expect("known type");
            v.push(Schema::parse(t, &text).expect("known schema parses"));
        }
        v
    })
}

fuzz_target!(|data: &[u8]| {
    let Some((&sel, payload)) = data.split_first() else { return };
    let s = schemas();
    let schema = &s[sel as usize % s.len()];
    if let Ok(v) = schema.decode(payload) {
        let _ = serde_json::to_string(&v);
    }
    match sel % 4 {
        0 => drop(decode_typed::<sensor_msgs::LaserScan>(payload)),
        1 => drop(decode_typed::<nav_msgs::Odometry>(payload)),
        2 => drop(decode_typed::<tf2_msgs::TFMessage>(payload)),
        _ => drop(decode_typed::<geometry_msgs::Twist>(payload)),
    }
});
