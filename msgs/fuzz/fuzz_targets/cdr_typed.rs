//! `ste_msgs::from_cdr` for every message type on arbitrary payloads. The first byte picks the
//! type; the rest is the payload. A payload that decodes must re-encode to a payload that decodes
//! to the same bytes again (encode . decode is idempotent), and never panic or over-allocate.
#![no_main]

use libfuzzer_sys::fuzz_target;
use ste_msgs::{RosMessage, from_cdr, to_cdr};

fn check<T: RosMessage>(payload: &[u8]) {
    if let Ok(v) = from_cdr::<T>(payload) {
        let bytes = to_cdr(&v);
        let again: T = from_cdr(&bytes).expect("our own encoding decodes");
        assert_eq!(to_cdr(&again), bytes, "{}: re-encoding is not stable", T::ROS_TYPE);
    }
}

macro_rules! dispatch {
    ($($t:ty),*) => {
        &[$(check::<$t> as fn(&[u8])),*]
    };
}

static CHECKS: &[fn(&[u8])] = ste_msgs::for_each_message_type!(dispatch);

fuzz_target!(|data: &[u8]| {
    let Some((&sel, payload)) = data.split_first() else { return };
    CHECKS[sel as usize % CHECKS.len()](payload);
});
