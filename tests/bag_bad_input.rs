//! Bad input: empty, wrong-magic, truncated and corrupted MCAP and db3 files, schemas that do
//! not parse, CDR payloads shorter than declared. Each gives an error naming the file, the
//! record (MCAP byte offset / opcode) or row, and the cause; nothing panics (property tests
//! feed mutated bytes to both readers and the decoder).

use std::path::{Path, PathBuf};

use proptest::prelude::*;
use ste_rosbag::{Bag, BagWriter, Error, Filter, QosProfile, Schema, TopicSpec, WriterOptions};

use crate::support;

/// Open, list and decode everything; the first error, if any.
#[allow(clippy::result_large_err)] // the error carries its file and record location by design
/// The borrowed path (`Bag::for_each_raw`) agrees with the owning one (`Bag::messages`) on any
/// input: the same messages when both succeed; the same error (text) when reading fails, after
/// a prefix of the owning path's messages (the borrowed path checks a whole chunk before it
/// hands out its messages).
fn check_paths(bag: &Bag) {
    let mut owned = Vec::new();
    let mut owned_err = None;
    match bag.messages(&Filter::all()) {
        Ok(it) => {
            for m in it {
                match m {
                    Ok(m) => owned.push(m),
                    Err(e) => {
                        owned_err = Some(e);
                        break;
                    }
                }
            }
        }
        Err(e) => owned_err = Some(e),
    }
    let mut borrowed = Vec::new();
    let r = bag.for_each_raw(&Filter::all(), |m| {
        borrowed.push(m.to_owned());
        std::ops::ControlFlow::Continue(())
    });
    match (&owned_err, &r) {
        (None, Ok(())) => assert!(owned == borrowed, "borrowed messages differ"),
        (Some(a), Err(b)) => {
            assert_eq!(a.to_string(), b.to_string());
            assert!(borrowed.len() <= owned.len());
            assert!(
                borrowed[..] == owned[..borrowed.len()],
                "borrowed prefix differs"
            );
        }
        _ => panic!("paths disagree: owning {owned_err:?}, borrowed {r:?}"),
    }
}

#[allow(clippy::result_large_err)] // the library's error, returned as is to compare its text
fn read_all(path: &Path) -> Result<usize, Error> {
    read_every_message(Bag::open(path)?)
}

#[allow(clippy::result_large_err)]
fn read_all_bytes(bytes: Vec<u8>) -> Result<usize, Error> {
    read_every_message(Bag::from_mcap_bytes("mem.mcap", bytes)?)
}

/// Both read paths agree (`check_paths`), then every message through the owning iterator, decoded.
#[allow(clippy::result_large_err)]
fn read_every_message(bag: Bag) -> Result<usize, Error> {
    check_paths(&bag);
    let mut n = 0;
    for m in bag.messages(&Filter::all())? {
        let m = m?;
        bag.decode(&m)?;
        n += 1;
    }
    Ok(n)
}

fn real(rel: &str) -> Option<PathBuf> {
    support::shared_dir().map(|s| s.join("bags/real").join(rel))
}

const SMALL_MCAP: &str =
    "rosbag2_test_resources/rosbag2_tests/resources/mcap/cdr_test/cdr_test_0.mcap";
const SMALL_DB3: &str = "mumble/straight/db3/mumble_imu_lidar_bag_0.db3";

#[test]
fn bag_bad_empty_wrong_magic_and_empty_dir() {
    let dir = tempfile::tempdir().expect("tempdir");
    let cases: [(&str, &[u8], &[&str]); 5] = [
        ("empty.mcap", b"", &["empty file", "record at byte 0"]),
        ("empty.db3", b"", &["empty file", "sqlite3"]),
        (
            "wrong.mcap",
            b"NOT AN MCAP FILE AT ALL, SORRY",
            &["wrong magic", "record at byte 0"],
        ),
        (
            "wrong.db3",
            b"this is plain text, not sqlite ..............................",
            &["sqlite3", "not a database"],
        ),
        (
            "wrong.bin",
            b"\x89MCAX0\r\n123456789",
            &["not a readable bag", "unknown magic"],
        ),
    ];
    for (name, bytes, want) in cases {
        let p = dir.path().join(name);
        std::fs::write(&p, bytes).expect("write");
        let e = read_all(&p).expect_err(name).to_string();
        assert!(
            e.contains(&p.display().to_string()),
            "{name}: error must name the file: {e}"
        );
        for w in want {
            assert!(e.contains(w), "{name}: error must say `{w}`: {e}");
        }
    }
    let empty = dir.path().join("emptydir");
    std::fs::create_dir(&empty).expect("mkdir");
    let e = Bag::open(&empty).expect_err("empty dir").to_string();
    assert!(e.contains("emptydir") && e.contains("no .mcap"), "{e}");
    let e = Bag::open(dir.path().join("missing.mcap"))
        .expect_err("missing")
        .to_string();
    assert!(e.contains("missing.mcap") && e.contains("I/O"), "{e}");
}

#[test]
fn bag_bad_truncated_mcap_errors_at_a_record() {
    let Some(src) = real(SMALL_MCAP) else { return };
    let bytes = std::fs::read(&src).expect("read");
    assert_eq!(read_all(&src).expect("intact file reads"), 7);
    let dir = tempfile::tempdir().expect("tempdir");
    let mut cuts: Vec<usize> = (1..bytes.len()).step_by(97).collect();
    cuts.extend([bytes.len() - 1, bytes.len() - 8, bytes.len() - 9, 8, 9, 16]);
    for cut in cuts {
        let p = dir.path().join(format!("cut_{cut}.mcap"));
        std::fs::write(&p, &bytes[..cut]).expect("write");
        let e = read_all(&p)
            .expect_err("a truncated file is an error")
            .to_string();
        assert!(e.contains(&format!("cut_{cut}.mcap")), "{e}");
        assert!(
            e.contains("record at byte") || e.contains("magic"),
            "cut {cut}: {e}"
        );
    }
}

#[test]
fn bag_bad_corrupted_chunk_names_the_chunk() {
    let Some(src) = real(SMALL_MCAP) else { return };
    let mut bytes = std::fs::read(&src).expect("read");
    // Find the first chunk record (opcode 6 after the header record) and break the length of the
    // first record inside it. This chunk is uncompressed with no CRC (rosbag2's default), so a
    // flipped payload byte is undetectable by design; a broken record structure must be caught.
    // The summary is intact, so the indexed reader reads the broken chunk.
    let header_len = u64::from_le_bytes(bytes[9..17].try_into().expect("len")) as usize;
    let chunk_at = 8 + 9 + header_len;
    assert_eq!(bytes[chunk_at], 0x06, "second record is a chunk");
    // opcode + length, then start, end, uncompressed size, crc, compression string, records length
    let compression_at = chunk_at + 9 + 28;
    let compression_len = u32::from_le_bytes(
        bytes[compression_at..compression_at + 4]
            .try_into()
            .expect("len"),
    ) as usize;
    let records_at = compression_at + 4 + compression_len + 8;
    bytes[records_at + 1..records_at + 9].copy_from_slice(&u64::MAX.to_le_bytes());
    let e = read_all_bytes(bytes)
        .expect_err("corrupt chunk")
        .to_string();
    assert!(
        e.contains("mem.mcap") && e.contains(&format!("record at byte {chunk_at}")),
        "{e}"
    );
}

#[test]
fn bag_bad_db3_truncated_and_short_payload() {
    let Some(src) = real(SMALL_DB3) else { return };
    let bytes = std::fs::read(&src).expect("read");
    let dir = tempfile::tempdir().expect("tempdir");
    for frac in [1, 10, 50, 90] {
        let cut = bytes.len() * frac / 100;
        let p = dir.path().join(format!("cut_{frac}.db3"));
        std::fs::write(&p, &bytes[..cut]).expect("write");
        match read_all(&p) {
            Ok(n) => panic!("{frac}%: a truncated db3 read {n} messages without error"),
            Err(e) => {
                let e = e.to_string();
                assert!(e.contains(&format!("cut_{frac}.db3")), "{e}");
                assert!(e.contains("table "), "names the table: {e}");
            }
        }
    }
    // A message row cut short (written by rosbags, then edited with sqlite3).
    let Some(py) = support::python() else { return };
    let st = std::process::Command::new(py)
        .arg(support::oracle("bag_write.py"))
        .arg(dir.path())
        .status()
        .expect("bag_write.py");
    assert!(st.success());
    let p = dir.path().join("bad_short.db3");
    let e = read_all(&p).expect_err("short payload").to_string();
    assert!(
        e.contains("bad_short.db3") && e.contains("table messages, row id 3"),
        "{e}"
    );
    assert!(e.contains("payload shorter than declared"), "{e}");
}

#[test]
fn bag_bad_schema_and_short_cdr_in_our_mcap() {
    let dir = tempfile::tempdir().expect("tempdir");
    let p = dir.path().join("bad.mcap");
    let mut w = BagWriter::create(&p, WriterOptions::default()).expect("create");
    w.add_topic(&TopicSpec {
        name: "/broken".into(),
        type_name: "ste_test/msg/Broken".into(),
        schema: "int32 x\nthis line is not a field\n".into(),
        type_hash: String::new(),
        qos: vec![QosProfile::default()],
    })
    .expect("topic");
    w.add_topic(&TopicSpec {
        name: "/short".into(),
        type_name: "std_msgs/msg/String".into(),
        schema: "string data\n".into(),
        type_hash: String::new(),
        qos: vec![QosProfile::default()],
    })
    .expect("topic");
    w.write_raw("/broken", 1, None, &[0, 1, 0, 0, 1, 0, 0, 0])
        .expect("write");
    // declares a 100-byte string, carries 3 bytes
    w.write_raw(
        "/short",
        2,
        None,
        &[0, 1, 0, 0, 100, 0, 0, 0, b'a', b'b', 0],
    )
    .expect("write");
    w.finish().expect("finish");
    let bag = Bag::open(&p).expect("open");
    let msgs: Vec<_> = bag
        .messages(&Filter::all())
        .expect("msgs")
        .map(|m| m.expect("m"))
        .collect();
    let e = bag.decode(&msgs[0]).expect_err("bad schema").to_string();
    assert!(
        e.contains("bad.mcap") && e.contains("topic /broken") && e.contains("line 2"),
        "{e}"
    );
    let e = bag.decode(&msgs[1]).expect_err("short").to_string();
    assert!(
        e.contains("bad.mcap")
            && e.contains("record at byte")
            && e.contains("opcode 0x05 Message")
            && e.contains("of the decompressed chunk"),
        "{e}"
    );
    assert!(
        e.contains("field data") && e.contains("payload shorter than declared"),
        "{e}"
    );
    // Standalone parser errors name the line.
    let e = Schema::parse("a/msg/B", "int32 x\nuint8[<=q] y\n")
        .expect_err("bad bound")
        .to_string();
    assert!(e.contains("line 2") && e.contains("bad array bound"), "{e}");
}

fn laser_schema() -> Schema {
    let text = ste_msgs::schema("sensor_msgs/msg/LaserScan").expect("LaserScan schema");
    Schema::parse("sensor_msgs/msg/LaserScan", &text).expect("parses")
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 200, ..ProptestConfig::default() })]

    #[test]
    fn bag_bad_decoder_never_panics(bytes in proptest::collection::vec(any::<u8>(), 0..600)) {
        let s = laser_schema();
        let mut p = vec![0u8, 1, 0, 0];
        p.extend(&bytes);
        let _ = s.decode(&p);
        let _ = s.decode(&bytes);
    }

    #[test]
    fn bag_bad_mutated_mcap_never_panics(flips in proptest::collection::vec((any::<prop::sample::Index>(), any::<u8>()), 1..8)) {
        let Some(src) = real(SMALL_MCAP) else { return Ok(()) };
        let mut bytes = std::fs::read(src).expect("read");
        for (i, v) in flips {
            let at = i.index(bytes.len());
            bytes[at] = v;
        }
        if let Err(e) = read_all_bytes(bytes) {
            prop_assert!(e.to_string().contains("mem.mcap"), "{}", e);
        }
    }

    #[test]
    fn bag_bad_arbitrary_bytes_as_mcap_never_panic(mut bytes in proptest::collection::vec(any::<u8>(), 0..400), magic in any::<bool>()) {
        if magic {
            let mut b = b"\x89MCAP0\r\n".to_vec();
            b.append(&mut bytes);
            bytes = b;
        }
        prop_assert!(read_all_bytes(bytes).is_err() || magic);
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 24, ..ProptestConfig::default() })]

    #[test]
    fn bag_bad_mutated_db3_never_panics(flips in proptest::collection::vec((any::<prop::sample::Index>(), any::<u8>()), 1..16)) {
        let Some(src) = real(SMALL_DB3) else { return Ok(()) };
        let mut bytes = std::fs::read(src).expect("read");
        for (i, v) in flips {
            let at = i.index(bytes.len());
            bytes[at] = v;
        }
        let dir = tempfile::tempdir().expect("tempdir");
        let p = dir.path().join("mutated.db3");
        std::fs::write(&p, bytes).expect("write");
        if let Err(e) = read_all(&p) {
            prop_assert!(e.to_string().contains("mutated.db3"), "{}", e);
        }
    }
}
