//! sqlite3 bags come out in `(timestamp, id)` order whether or not the rows are stored in time
//! order (issue 10: time-ordered rows are read by a rowid scan, others through the index). The
//! reference is a plain sort of the rows the test wrote.

use std::ops::ControlFlow;

use ste_rosbag::{Bag, Filter};

/// A rosbag2 (Humble schema) `.db3` with one `std_msgs/msg/String` topic and these
/// `(timestamp, text)` rows in this id order.
fn db3(rows: &[(i64, &str)]) -> (tempfile::TempDir, std::path::PathBuf) {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("b.db3");
    let c = rusqlite::Connection::open(&p).unwrap();
    c.execute_batch(
        "CREATE TABLE schema(schema_version INTEGER PRIMARY KEY,ros_distro TEXT NOT NULL);
         INSERT INTO schema VALUES (3, 'humble');
         CREATE TABLE topics(id INTEGER PRIMARY KEY,name TEXT NOT NULL,type TEXT NOT NULL,
           serialization_format TEXT NOT NULL,offered_qos_profiles TEXT NOT NULL);
         INSERT INTO topics VALUES (1, '/chatter', 'std_msgs/msg/String', 'cdr', '');
         CREATE TABLE messages(id INTEGER PRIMARY KEY,topic_id INTEGER NOT NULL,
           timestamp INTEGER NOT NULL, data BLOB NOT NULL);
         CREATE INDEX timestamp_idx ON messages (timestamp ASC);",
    )
    .unwrap();
    for (i, (t, s)) in rows.iter().enumerate() {
        let mut cdr = vec![0, 1, 0, 0];
        cdr.extend((s.len() as u32 + 1).to_le_bytes());
        cdr.extend(s.as_bytes());
        cdr.push(0);
        c.execute(
            "INSERT INTO messages VALUES (?1, 1, ?2, ?3)",
            rusqlite::params![i as i64 + 1, t, cdr],
        )
        .unwrap();
    }
    drop(c);
    (dir, p)
}

/// `(log time, text)` of every message read.
type Read = Vec<(u64, String)>;

fn read_both(p: &std::path::Path, f: &Filter) -> (Read, Read) {
    let bag = Bag::open(p).unwrap();
    let text = |v: ste_rosbag::MessageValue| match &v.fields[0] {
        ste_rosbag::Value::String(s) => s.clone(),
        other => panic!("{other:?}"),
    };
    let owned = bag
        .messages(f)
        .unwrap()
        .map(|m| {
            let m = m.unwrap();
            (m.log_time_ns, text(bag.decode(&m).unwrap()))
        })
        .collect();
    let mut borrowed = Vec::new();
    bag.for_each_raw(f, |m| {
        borrowed.push((m.log_time_ns, text(bag.decode_raw(&m).unwrap())));
        ControlFlow::Continue(())
    })
    .unwrap();
    (owned, borrowed)
}

fn expected(rows: &[(i64, &str)], lo: u64, hi: u64) -> Vec<(u64, String)> {
    let mut v: Vec<(u64, usize, String)> = rows
        .iter()
        .enumerate()
        .map(|(i, (t, s))| (*t as u64, i, s.to_string()))
        .filter(|(t, _, _)| *t >= lo && *t < hi)
        .collect();
    v.sort();
    v.into_iter().map(|(t, _, s)| (t, s)).collect()
}

#[test]
fn time_ordered_and_shuffled_rows_come_out_in_timestamp_then_id_order() {
    let ordered: Vec<(i64, &str)> = vec![(10, "a"), (10, "b"), (20, "c"), (30, "d"), (30, "e")];
    let shuffled: Vec<(i64, &str)> = vec![
        (30, "d"),
        (10, "a"),
        (20, "c"),
        (10, "b"),
        (30, "e"),
        (5, "z"),
    ];
    for rows in [&ordered, &shuffled] {
        let (_d, p) = db3(rows);
        let (o, b) = read_both(&p, &Filter::all());
        assert_eq!(o, expected(rows, 0, u64::MAX), "{rows:?}");
        assert_eq!(b, o);
        let f = Filter::all().time_range(Some(10), Some(30));
        let (o, b) = read_both(&p, &f);
        assert_eq!(o, expected(rows, 10, 30), "{rows:?}");
        assert_eq!(b, o);
        let bag = Bag::open(&p).unwrap();
        assert_eq!(bag.info().message_count, rows.len() as u64);
        assert_eq!(bag.info().topics[0].message_count, rows.len() as u64);
        let lo = rows.iter().map(|r| r.0).min().unwrap() as u64;
        assert_eq!(bag.info().start_ns, lo);
    }
}

#[test]
fn negative_timestamp_and_unknown_topic_name_their_row() {
    let (_d, p) = db3(&[(10, "a"), (-5, "b")]);
    let e = Bag::open(&p).map(|_| ()).unwrap_err().to_string();
    assert!(
        e.contains("negative timestamp -5") && e.contains('2'),
        "{e}"
    );
    let (_d, p) = db3(&[(10, "a"), (11, "b"), (12, "c")]);
    let c = rusqlite::Connection::open(&p).unwrap();
    c.execute("UPDATE messages SET topic_id = 7 WHERE id = 3", [])
        .unwrap();
    drop(c);
    let e = Bag::open(&p).map(|_| ()).unwrap_err().to_string();
    assert!(e.contains("unknown topic id 7") && e.contains('3'), "{e}");
}
