//! sqlite3 (.db3) reader on arbitrary bytes written to a temporary file: open, info, read every
//! message, decode each.
#![no_main]

use libfuzzer_sys::fuzz_target;
use ste_rosbag::{Bag, Filter};

fuzz_target!(|data: &[u8]| {
    let Ok(dir) = tempfile::tempdir() else { return };
    let path = dir.path().join("fuzz.db3");
    if std::fs::write(&path, data).is_err() {
        return;
    }
    let Ok(bag) = Bag::open(&path) else { return };
    let _ = bag.info();
    let Ok(it) = bag.messages(&Filter::all()) else { return };
    for m in it.take(10_000) {
        let Ok(m) = m else { break };
        let _ = bag.decode(&m);
    }
});
