//! MCAP reader (summary/indexed and streaming paths) on arbitrary bytes: open, info, read every
//! message, decode each with its schema.
#![no_main]

use libfuzzer_sys::fuzz_target;
use ste_rosbag::{Bag, Filter};

fuzz_target!(|data: &[u8]| {
    read(data);
    // Seeds with a summary CRC would otherwise stop at the CRC check after almost every
    // mutation (issue 10): also read the same bytes with the footer's CRC zeroed ("none").
    let n = data.len();
    if n >= 45 && data[n - 37] == 0x02 && data[n - 12..n - 8] != [0; 4] {
        let mut d = data.to_vec();
        d[n - 12..n - 8].fill(0);
        read(&d);
    }
});

fn read(data: &[u8]) {
    let Ok(bag) = Bag::from_mcap_bytes("fuzz.mcap", data.to_vec()) else { return };
    let _ = bag.info();
    let Ok(it) = bag.messages(&Filter::all()) else { return };
    for m in it.take(10_000) {
        let Ok(m) = m else { break };
        let _ = bag.decode(&m);
    }
    // the borrowed path on the same bytes
    let mut n = 0usize;
    let _ = bag.for_each_raw(&Filter::all(), |m| {
        let _ = bag.decode_raw(&m);
        n += 1;
        if n < 10_000 {
            std::ops::ControlFlow::Continue(())
        } else {
            std::ops::ControlFlow::Break(())
        }
    });
    if let Some(t) = bag.info().topics.first() {
        let f = Filter::topics([t.name.clone()]).time_range(Some(bag.info().start_ns + 1), Some(bag.info().end_ns));
        if let Ok(it) = bag.messages(&f) {
            for m in it.take(10_000) {
                if m.is_err() {
                    break;
                }
            }
        }
    }
}
