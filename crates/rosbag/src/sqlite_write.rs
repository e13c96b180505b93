//! [`SqliteWriter`]: one rosbag2 sqlite3 (`.db3`) storage file, schema version 4 (Iron and
//! later: `schema`, `metadata`, `topics` with `offered_qos_profiles` and
//! `type_description_hash`, `message_definitions`, `messages`), the layout rosbag2 and
//! `rosbags` write. Messages are inserted in transactions of up to 1000 rows; [`finish`]
//! commits the last one and stores the rosbag2 metadata YAML in the `metadata` table.
//!
//! [`finish`]: SqliteWriter::finish

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use rusqlite::Connection;

use crate::error::{Error, Place, Result};
use crate::info::qos_profiles_yaml;
use crate::writer::TopicSpec;

const SCHEMA: &str = "
CREATE TABLE schema(schema_version INTEGER PRIMARY KEY, ros_distro TEXT NOT NULL);
CREATE TABLE metadata(id INTEGER PRIMARY KEY, metadata_version INTEGER NOT NULL, metadata TEXT NOT NULL);
CREATE TABLE topics(id INTEGER PRIMARY KEY, name TEXT NOT NULL, type TEXT NOT NULL,
  serialization_format TEXT NOT NULL, offered_qos_profiles TEXT NOT NULL,
  type_description_hash TEXT NOT NULL);
CREATE TABLE message_definitions(id INTEGER PRIMARY KEY, topic_type TEXT NOT NULL,
  encoding TEXT NOT NULL, encoded_message_definition TEXT NOT NULL,
  type_description_hash TEXT NOT NULL);
CREATE TABLE messages(id INTEGER PRIMARY KEY, topic_id INTEGER NOT NULL,
  timestamp INTEGER NOT NULL, data BLOB NOT NULL);
CREATE INDEX timestamp_idx ON messages (timestamp ASC);
";

/// Rows per transaction (one fsync-free commit per batch keeps 1 kHz topics cheap).
const BATCH: u64 = 1000;

/// Writes one rosbag2 sqlite3 storage file.
pub struct SqliteWriter {
    path: PathBuf,
    conn: Option<Connection>,
    topics: BTreeMap<String, (i64, TopicSpec)>,
    definitions: BTreeMap<String, ()>,
    pending: u64,
    count: u64,
}

impl SqliteWriter {
    fn err(&self, cause: impl std::fmt::Display) -> Error {
        Error::Write {
            place: Place::file(&self.path),
            cause: cause.to_string(),
        }
    }

    fn conn(&self) -> Result<&Connection> {
        self.conn
            .as_ref()
            .ok_or_else(|| self.err("writer already finished"))
    }

    /// Create the file (it must not exist) with its tables; `ros_distro` goes into `schema`.
    pub fn create(path: impl AsRef<Path>, ros_distro: &str) -> Result<SqliteWriter> {
        let path = path.as_ref().to_path_buf();
        let mut w = SqliteWriter {
            path: path.clone(),
            conn: None,
            topics: BTreeMap::new(),
            definitions: BTreeMap::new(),
            pending: 0,
            count: 0,
        };
        if path.exists() {
            return Err(w.err("output file exists"));
        }
        let conn = Connection::open(&path).map_err(|e| w.err(e))?;
        conn.execute_batch(SCHEMA).map_err(|e| w.err(e))?;
        conn.execute(
            "INSERT INTO schema(schema_version, ros_distro) VALUES (4, ?1)",
            [ros_distro],
        )
        .map_err(|e| w.err(e))?;
        conn.execute_batch("BEGIN").map_err(|e| w.err(e))?;
        w.conn = Some(conn);
        Ok(w)
    }

    /// Add a topic (idempotent for an identical spec) and its type's definition.
    pub fn add_topic(&mut self, spec: &TopicSpec) -> Result<()> {
        if let Some((_, s)) = self.topics.get(&spec.name) {
            if s == spec {
                return Ok(());
            }
            return Err(self.err(format!(
                "topic {} already added with other settings",
                spec.name
            )));
        }
        let id = i64::try_from(self.topics.len() + 1).map_err(|e| self.err(e))?;
        let qos = qos_profiles_yaml(&spec.qos, "");
        let conn = self.conn()?;
        conn.execute(
            "INSERT INTO topics VALUES(?1, ?2, ?3, 'cdr', ?4, ?5)",
            rusqlite::params![id, spec.name, spec.type_name, qos, spec.type_hash],
        )
        .map_err(|e| self.err(e))?;
        if !self.definitions.contains_key(&spec.type_name) {
            conn.execute(
                "INSERT INTO message_definitions (topic_type, encoding, encoded_message_definition, type_description_hash) VALUES(?1, 'ros2msg', ?2, ?3)",
                rusqlite::params![spec.type_name, spec.schema, spec.type_hash],
            )
            .map_err(|e| self.err(e))?;
            self.definitions.insert(spec.type_name.clone(), ());
        }
        self.topics.insert(spec.name.clone(), (id, spec.clone()));
        Ok(())
    }

    /// Insert one serialized message on an added topic.
    pub fn write_raw(&mut self, topic: &str, log_time_ns: u64, data: &[u8]) -> Result<()> {
        let Some((id, _)) = self.topics.get(topic) else {
            return Err(self.err(format!("topic {topic} was not added")));
        };
        let id = *id;
        let ts = i64::try_from(log_time_ns).map_err(|e| self.err(e))?;
        self.conn()?
            .execute(
                "INSERT INTO messages (topic_id, timestamp, data) VALUES(?1, ?2, ?3)",
                rusqlite::params![id, ts, data],
            )
            .map_err(|e| self.err(e))?;
        self.count += 1;
        self.pending += 1;
        if self.pending >= BATCH {
            self.conn()?
                .execute_batch("COMMIT; BEGIN")
                .map_err(|e| self.err(e))?;
            self.pending = 0;
        }
        Ok(())
    }

    /// Messages written so far.
    pub fn message_count(&self) -> u64 {
        self.count
    }

    /// Store the rosbag2 metadata YAML (`metadata_version` 9), commit and close.
    pub fn finish(mut self, metadata_yaml: &str) -> Result<PathBuf> {
        let conn = self
            .conn
            .take()
            .ok_or_else(|| self.err("writer already finished"))?;
        conn.execute(
            "INSERT INTO metadata(metadata_version, metadata) VALUES(9, ?1)",
            [metadata_yaml],
        )
        .map_err(|e| self.err(e))?;
        conn.execute_batch("COMMIT").map_err(|e| self.err(e))?;
        conn.close().map_err(|(_, e)| self.err(e))?;
        Ok(self.path)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{Bag, Filter, QosProfile};

    #[test]
    fn written_file_reads_back() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("x.db3");
        let mut w = SqliteWriter::create(&p, "jazzy").unwrap();
        let spec = TopicSpec {
            name: "/chatter".into(),
            type_name: "std_msgs/msg/String".into(),
            schema: "string data\n".into(),
            type_hash: String::new(),
            qos: vec![QosProfile::best_effort()],
        };
        w.add_topic(&spec).unwrap();
        for i in 0..2500u64 {
            let s = format!("m{i}");
            let mut d = vec![0, 1, 0, 0];
            d.extend(((s.len() + 1) as u32).to_le_bytes());
            d.extend(s.as_bytes());
            d.push(0);
            w.write_raw("/chatter", 10 + i, &d).unwrap();
        }
        assert!(w.write_raw("/nope", 1, &[0, 1, 0, 0]).is_err());
        w.finish("").unwrap();
        let bag = Bag::open(&p).unwrap();
        assert_eq!(bag.info().message_count, 2500);
        let t = bag.info().topic("/chatter").unwrap();
        assert_eq!(t.offered_qos_profiles, vec![QosProfile::best_effort()]);
        let first = bag
            .messages(&Filter::all())
            .unwrap()
            .next()
            .unwrap()
            .unwrap();
        assert_eq!(first.log_time_ns, 10);
        assert_eq!(&first.data[8..10], b"m0");
    }
}
