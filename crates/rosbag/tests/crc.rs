//! MCAP data-section and summary CRCs (issue 10): a flipped byte in an unchunked file or in the
//! summary section is an error naming the file and the record, not silently wrong data. Files
//! are written by the `mcap` crate (not our writer); where the oracle venv is present, mcap's
//! Python reader (`StreamReader(validate_crcs=True)`) must reject the same bytes.

use std::collections::BTreeMap;
use std::io::Cursor;
use std::path::PathBuf;
use std::process::Command;

use ste_rosbag::{Bag, Filter};

const SCHEMA: &str = "string data\n";
const PAYLOAD: &[u8] = b"\x00\x01\x00\x00\x11\x00\x00\x00PAYLOAD-XYZ-0123\x00";

/// Three `std_msgs/msg/String` messages, chunked or not, with or without CRCs.
fn mcap(chunked: bool, crcs: bool) -> Vec<u8> {
    let mut w = mcap::WriteOptions::new()
        .profile("ros2")
        .use_chunks(chunked)
        .calculate_data_section_crc(crcs)
        .calculate_summary_section_crc(crcs)
        .create(Cursor::new(Vec::new()))
        .unwrap();
    let sid = w
        .add_schema("std_msgs/msg/String", "ros2msg", SCHEMA.as_bytes())
        .unwrap();
    let cid = w
        .add_channel(sid, "/chatter", "cdr", &BTreeMap::new())
        .unwrap();
    for i in 0..3u32 {
        let h = mcap::records::MessageHeader {
            channel_id: cid,
            sequence: i,
            log_time: 1_000 + u64::from(i),
            publish_time: 1_000 + u64::from(i),
        };
        w.write_to_known_channel(&h, PAYLOAD).unwrap();
    }
    w.finish().unwrap();
    w.into_inner().into_inner()
}

fn find(hay: &[u8], needle: &[u8]) -> usize {
    hay.windows(needle.len())
        .position(|w| w == needle)
        .expect("needle present")
}

fn summary_start(b: &[u8]) -> usize {
    let f = b.len() - 8 - 29;
    assert_eq!(b[f], 0x02, "footer");
    u64::from_le_bytes(b[f + 9..f + 17].try_into().unwrap()) as usize
}

fn texts(bag: &Bag) -> Vec<String> {
    bag.messages(&Filter::all())
        .unwrap()
        .map(|m| {
            let m = m.unwrap();
            serde_json::to_string(&bag.decode(&m).unwrap()).unwrap()
        })
        .collect()
}

fn python() -> Option<PathBuf> {
    let p = std::env::var_os("STE_PYTHON")
        .map(PathBuf::from)
        .unwrap_or_else(|| {
            PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../.venv/bin/python")
        });
    if p.exists() {
        return Some(p);
    }
    assert!(
        std::env::var("STE_REQUIRE_ORACLES").as_deref() != Ok("1"),
        "STE_REQUIRE_ORACLES=1 but no Python at {}",
        p.display()
    );
    eprintln!("SKIP oracle: no Python venv at {}", p.display());
    None
}

/// What mcap's Python stream reader says about `bytes` with CRC validation on: "ok <n>" or the
/// exception's class name.
fn python_verdict(py: &PathBuf, bytes: &[u8]) -> String {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("f.mcap");
    std::fs::write(&p, bytes).unwrap();
    let code = r#"
import sys
from mcap.stream_reader import StreamReader
from mcap.records import Message
try:
    n = sum(isinstance(r, Message) for r in StreamReader(open(sys.argv[1], "rb"), validate_crcs=True).records)
    print("ok", n)
except Exception as e:
    print(type(e).__name__)
"#;
    let out = Command::new(py)
        .arg("-c")
        .arg(code)
        .arg(&p)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).trim().to_string()
}

#[test]
fn intact_files_read_with_and_without_crcs() {
    for chunked in [false, true] {
        for crcs in [false, true] {
            let bag = Bag::from_mcap_bytes("ok.mcap", mcap(chunked, crcs)).unwrap();
            let t = texts(&bag);
            assert_eq!(t.len(), 3, "chunked {chunked} crcs {crcs}");
            assert!(t.iter().all(|s| s.contains("PAYLOAD-XYZ-0123")), "{t:?}");
        }
    }
}

#[test]
fn flipped_byte_in_an_unchunked_file_is_a_data_section_crc_error() {
    let good = mcap(false, true);
    let mut bad = good.clone();
    let at = find(&bad, b"PAYLOAD-XYZ") + 3; // inside the first message's string
    bad[at] ^= 0x20; // 'L' -> 'l': still valid CDR and UTF-8, only the CRC can tell
    let e = Bag::from_mcap_bytes("flip.mcap", bad.clone())
        .map(|_| ())
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("flip.mcap") && e.contains("data section CRC mismatch"),
        "{e}"
    );
    // without a data-section CRC (0 = not computed, MCAP spec) the flip cannot be seen
    let mut nocrc = mcap(false, false);
    let at = find(&nocrc, b"PAYLOAD-XYZ") + 3;
    nocrc[at] ^= 0x20;
    let bag = Bag::from_mcap_bytes("nocrc.mcap", nocrc).unwrap();
    assert!(texts(&bag)[0].contains("PAYlOAD"));
    if let Some(py) = python() {
        assert_eq!(python_verdict(&py, &good), "ok 3");
        assert_eq!(python_verdict(&py, &bad), "CRCValidationError");
    }
}

#[test]
fn flipped_byte_in_the_summary_is_a_summary_crc_error() {
    for chunked in [true, false] {
        let good = mcap(chunked, true);
        let s = summary_start(&good);
        assert!(s > 0, "the mcap crate writes a summary");
        // the summary's copy of the channel: flip its topic name (`/chatter` -> `/chaTter`)
        let at = s + find(&good[s..], b"/chatter") + 4;
        let mut bad = good.clone();
        bad[at] ^= 0x20;
        let e = Bag::from_mcap_bytes("summary.mcap", bad)
            .map(|_| ())
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("summary.mcap") && e.contains("summary CRC mismatch"),
            "chunked {chunked}: {e}"
        );
        // any byte of the footer's covered fields counts too (summary_offset_start)
        let mut bad = good.clone();
        let f = bad.len() - 8 - 29;
        bad[f + 17] ^= 0x01;
        let e = Bag::from_mcap_bytes("footer.mcap", bad)
            .map(|_| ())
            .unwrap_err()
            .to_string();
        assert!(e.contains("footer.mcap"), "chunked {chunked}: {e}");
    }
}

/// A real rosbag2 recording (Mumble, recorded by `ros2 bag record`): reads intact; a flipped
/// byte in its summary is caught.
#[test]
fn real_bag_summary_flip_is_caught() {
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../../shared/bags/real/mumble/straight/mcap");
    let Some(file) = std::fs::read_dir(&p).ok().and_then(|d| {
        d.filter_map(|e| e.ok().map(|e| e.path()))
            .find(|p| p.extension().is_some_and(|e| e == "mcap"))
    }) else {
        assert!(
            std::env::var("STE_REQUIRE_ORACLES").as_deref() != Ok("1"),
            "no Mumble bag at {}",
            p.display()
        );
        eprintln!("SKIP: no Mumble bag at {}", p.display());
        return;
    };
    let good = std::fs::read(&file).unwrap();
    let f = good.len() - 8 - 29;
    let crc = u32::from_le_bytes(good[f + 25..f + 29].try_into().unwrap());
    assert!(Bag::from_mcap_bytes("real.mcap", good.clone()).is_ok());
    if crc == 0 {
        eprintln!("SKIP: {} has no summary CRC", file.display());
        return;
    }
    let s = summary_start(&good);
    let mut bad = good.clone();
    bad[s + 12] ^= 0x01;
    let e = Bag::from_mcap_bytes("real.mcap", bad)
        .map(|_| ())
        .unwrap_err()
        .to_string();
    assert!(e.contains("summary CRC mismatch"), "{e}");
}
