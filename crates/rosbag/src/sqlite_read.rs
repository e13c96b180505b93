//! rosbag2 sqlite3 (`.db3`) storage files, every schema version rosbag2 has written: with or
//! without the `schema` / `metadata` / `message_definitions` tables and the
//! `offered_qos_profiles` / `type_description_hash` columns.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use rusqlite::{Connection, OpenFlags};

use crate::error::{Error, Place, RecordRef, Result};

/// A topic row.
#[derive(Debug, Clone)]
pub(crate) struct SqlTopic {
    pub name: String,
    pub type_name: String,
    pub serialization_format: String,
    pub offered_qos_profiles: String,
    pub type_description_hash: Option<String>,
}

/// A message row.
pub(crate) struct SqlMessage {
    pub topic_id: i64,
    pub timestamp: u64,
    pub data: Vec<u8>,
    pub row: i64,
}

/// One opened `.db3` file.
pub(crate) struct SqliteFile {
    pub path: PathBuf,
    pub topics: BTreeMap<i64, SqlTopic>,
    /// topic id -> (count, min, max timestamp).
    pub stats: BTreeMap<i64, (u64, u64, u64)>,
    /// type name -> (encoding, text) from `message_definitions`.
    pub definitions: BTreeMap<String, (String, String)>,
    pub ros_distro: Option<String>,
    /// `metadata` table content (rosbag2 metadata YAML), if any.
    pub metadata_yaml: Option<String>,
    /// Whether the rows are in `(timestamp, id)` order by `id` already (rosbag2 writes them as
    /// they arrive, so they almost always are): then a read of every row is a plain table scan
    /// in rowid order instead of a walk of `timestamp_idx` with one table lookup per row.
    pub time_ordered: bool,
    /// The connection `open` used, kept for [`SqliteFile::for_each`]: no second open, schema
    /// parse and cold page cache per read (taken while in use; a concurrent read opens its own).
    conn: std::sync::Mutex<Option<Connection>>,
}

fn sql_err(
    path: &Path,
    table: &'static str,
    row: Option<i64>,
    cause: impl std::fmt::Display,
) -> Error {
    Error::Sqlite {
        place: Place::sqlite(path, table, row),
        cause: cause.to_string(),
    }
}

fn open_conn(path: &Path) -> Result<Connection> {
    // Read-only and immutable: works on read-only media and never writes -wal/-shm files.
    let mut uri = String::from("file:");
    for ch in path.to_string_lossy().chars() {
        match ch {
            '?' => uri.push_str("%3f"),
            '#' => uri.push_str("%23"),
            '%' => uri.push_str("%25"),
            c => uri.push(c),
        }
    }
    uri.push_str("?immutable=1");
    let flags = OpenFlags::SQLITE_OPEN_READ_ONLY
        | OpenFlags::SQLITE_OPEN_URI
        | OpenFlags::SQLITE_OPEN_NO_MUTEX;
    let conn = Connection::open_with_flags(&uri, flags)
        .map_err(|e| sql_err(path, "sqlite_master", None, e))?;
    // `open` keeps its connection for the message scan: the pages its scan read stay cached
    // (up to 64 MiB) instead of a second connection re-reading them cold. (A memory map,
    // `mmap_size`, measured no faster here: page faults and the unmap at close cost as much
    // as the reads.) Only a hint: ignored if refused.
    let _ = conn.execute_batch("PRAGMA cache_size = -65536");
    Ok(conn)
}

fn columns(conn: &Connection, path: &Path, table: &'static str) -> Result<Vec<String>> {
    let mut st = conn
        .prepare(&format!("PRAGMA table_info({table})"))
        .map_err(|e| sql_err(path, table, None, e))?;
    let cols = st
        .query_map([], |r| r.get::<_, String>(1))
        .map_err(|e| sql_err(path, table, None, e))?
        .collect::<rusqlite::Result<Vec<_>>>()
        .map_err(|e| sql_err(path, table, None, e))?;
    Ok(cols)
}

impl SqliteFile {
    pub(crate) fn open(path: &Path) -> Result<SqliteFile> {
        let meta = std::fs::metadata(path).map_err(|e| Error::Io {
            place: Place::file(path),
            source: e,
        })?;
        if meta.len() == 0 {
            return Err(sql_err(
                path,
                "sqlite_master",
                None,
                "empty file (not an sqlite3 database)",
            ));
        }
        let conn = open_conn(path)?;
        let tables: Vec<String> = (|| {
            let mut st = conn.prepare("SELECT name FROM sqlite_master WHERE type='table'")?;
            let v = st
                .query_map([], |r| r.get::<_, String>(0))?
                .collect::<rusqlite::Result<Vec<_>>>()?;
            Ok::<_, rusqlite::Error>(v)
        })()
        .map_err(|e| sql_err(path, "sqlite_master", None, e))?;
        for t in ["topics", "messages"] {
            if !tables.iter().any(|x| x == t) {
                return Err(sql_err(
                    path,
                    "sqlite_master",
                    None,
                    format!("no `{t}` table: not a rosbag2 sqlite3 bag"),
                ));
            }
        }
        let tcols = columns(&conn, path, "topics")?;
        let has = |c: &str| tcols.iter().any(|x| x == c);
        for c in ["id", "name", "type", "serialization_format"] {
            if !has(c) {
                return Err(sql_err(path, "topics", None, format!("no `{c}` column")));
            }
        }
        let mcols = columns(&conn, path, "messages")?;
        for c in ["id", "topic_id", "timestamp", "data"] {
            if !mcols.iter().any(|x| x == c) {
                return Err(sql_err(path, "messages", None, format!("no `{c}` column")));
            }
        }
        let q = format!(
            "SELECT id, name, type, serialization_format, {}, {} FROM topics ORDER BY id",
            if has("offered_qos_profiles") {
                "offered_qos_profiles"
            } else {
                "''"
            },
            if has("type_description_hash") {
                "type_description_hash"
            } else {
                "NULL"
            },
        );
        let mut topics = BTreeMap::new();
        {
            let mut st = conn
                .prepare(&q)
                .map_err(|e| sql_err(path, "topics", None, e))?;
            let mut rows = st.query([]).map_err(|e| sql_err(path, "topics", None, e))?;
            while let Some(r) = rows.next().map_err(|e| sql_err(path, "topics", None, e))? {
                let id: i64 = r.get(0).map_err(|e| sql_err(path, "topics", None, e))?;
                let e = |e: rusqlite::Error| sql_err(path, "topics", Some(id), e);
                let t = SqlTopic {
                    name: r.get(1).map_err(e)?,
                    type_name: r.get(2).map_err(e)?,
                    serialization_format: r.get(3).map_err(e)?,
                    offered_qos_profiles: r
                        .get::<_, Option<String>>(4)
                        .map_err(e)?
                        .unwrap_or_default(),
                    type_description_hash: r
                        .get::<_, Option<String>>(5)
                        .map_err(e)?
                        .filter(|s| !s.is_empty()),
                };
                topics.insert(id, t);
            }
        }
        // One scan in rowid order (the row headers only: `data` is not read): per-topic count
        // and time range, whether the rows are already time-ordered, and the exact row of a
        // message on an unknown topic or with a negative timestamp.
        let mut stats: BTreeMap<i64, (u64, u64, u64)> = BTreeMap::new();
        let mut time_ordered = true;
        {
            let e0 = |e: rusqlite::Error| sql_err(path, "messages", None, e);
            let mut st = conn
                .prepare("SELECT id, topic_id, timestamp FROM messages ORDER BY id")
                .map_err(e0)?;
            let mut rows = st.query([]).map_err(e0)?;
            let mut last = i64::MIN;
            while let Some(r) = rows.next().map_err(e0)? {
                let row: i64 = r.get(0).map_err(e0)?;
                let e = |e: rusqlite::Error| sql_err(path, "messages", Some(row), e);
                let tid: i64 = r.get(1).map_err(e)?;
                let ts: i64 = r.get(2).map_err(e)?;
                if !topics.contains_key(&tid) {
                    return Err(sql_err(
                        path,
                        "messages",
                        Some(row),
                        format!("message on unknown topic id {tid}"),
                    ));
                }
                if ts < 0 {
                    return Err(sql_err(
                        path,
                        "messages",
                        Some(row),
                        format!("negative timestamp {ts}"),
                    ));
                }
                time_ordered &= ts >= last;
                last = ts;
                let t = ts as u64;
                let e = stats.entry(tid).or_insert((0, t, t));
                e.0 += 1;
                e.1 = e.1.min(t);
                e.2 = e.2.max(t);
            }
        }
        let mut definitions = BTreeMap::new();
        if tables.iter().any(|t| t == "message_definitions") {
            let mut st = conn
                .prepare("SELECT id, topic_type, encoding, encoded_message_definition FROM message_definitions")
                .map_err(|e| sql_err(path, "message_definitions", None, e))?;
            let mut rows = st
                .query([])
                .map_err(|e| sql_err(path, "message_definitions", None, e))?;
            while let Some(r) = rows
                .next()
                .map_err(|e| sql_err(path, "message_definitions", None, e))?
            {
                let id: i64 = r.get(0).unwrap_or(0);
                let e = |e: rusqlite::Error| sql_err(path, "message_definitions", Some(id), e);
                let ty: String = r.get(1).map_err(e)?;
                let enc: String = r.get(2).map_err(e)?;
                let text: String = r.get(3).map_err(e)?;
                if !text.is_empty() {
                    definitions.insert(ty, (enc, text));
                }
            }
        }
        let ros_distro = if tables.iter().any(|t| t == "schema") {
            let cols = columns(&conn, path, "schema")?;
            if cols.iter().any(|c| c == "ros_distro") {
                conn.query_row("SELECT ros_distro FROM schema LIMIT 1", [], |r| {
                    r.get::<_, Option<String>>(0)
                })
                .ok()
                .flatten()
            } else {
                None
            }
        } else {
            None
        };
        let metadata_yaml = if tables.iter().any(|t| t == "metadata") {
            conn.query_row(
                "SELECT metadata FROM metadata ORDER BY id DESC LIMIT 1",
                [],
                |r| r.get::<_, Option<String>>(0),
            )
            .ok()
            .flatten()
        } else {
            None
        };
        Ok(SqliteFile {
            path: path.to_path_buf(),
            topics,
            stats,
            definitions,
            ros_distro,
            metadata_yaml,
            time_ordered,
            conn: std::sync::Mutex::new(Some(conn)),
        })
    }

    /// Messages of the given topic ids with `start <= timestamp < end`, ordered by (timestamp, id).
    /// Rows are read on a helper thread and handed over through a bounded channel.
    pub(crate) fn messages(
        &self,
        topic_ids: &[i64],
        start: Option<u64>,
        end: Option<u64>,
    ) -> Result<Box<dyn Iterator<Item = Result<SqlMessage>> + Send>> {
        let path = self.path.clone();
        let conn = open_conn(&path)?;
        let q = messages_query(topic_ids, start, end, self.time_ordered);
        // Prepare here so that SQL errors surface synchronously.
        conn.prepare(&q)
            .map_err(|e| sql_err(&path, "messages", None, e))?;
        let (tx, rx) = std::sync::mpsc::sync_channel::<Result<SqlMessage>>(256);
        let handle = std::thread::Builder::new()
            .name("ste-rosbag-db3".into())
            .spawn(move || {
                let run = || -> Result<()> {
                    let mut st = conn
                        .prepare(&q)
                        .map_err(|e| sql_err(&path, "messages", None, e))?;
                    let mut rows = st
                        .query([])
                        .map_err(|e| sql_err(&path, "messages", None, e))?;
                    let mut last_row = None;
                    loop {
                        let r = match rows.next() {
                            Ok(Some(r)) => r,
                            Ok(None) => return Ok(()),
                            Err(e) => {
                                return Err(sql_err(
                                    &path,
                                    "messages",
                                    last_row,
                                    format!("after this row: {e}"),
                                ));
                            }
                        };
                        let row: i64 = r
                            .get(0)
                            .map_err(|e| sql_err(&path, "messages", last_row, e))?;
                        last_row = Some(row);
                        let e = |e: rusqlite::Error| sql_err(&path, "messages", Some(row), e);
                        let topic_id: i64 = r.get(1).map_err(e)?;
                        let ts: i64 = r.get(2).map_err(e)?;
                        let data: Vec<u8> = match r.get_ref(3).map_err(e)? {
                            rusqlite::types::ValueRef::Blob(b) => b.to_vec(),
                            rusqlite::types::ValueRef::Text(b) => b.to_vec(),
                            other => {
                                return Err(sql_err(
                                    &path,
                                    "messages",
                                    Some(row),
                                    format!("data is {:?}, not a blob", other.data_type()),
                                ));
                            }
                        };
                        if ts < 0 {
                            return Err(sql_err(
                                &path,
                                "messages",
                                Some(row),
                                format!("negative timestamp {ts}"),
                            ));
                        }
                        let m = SqlMessage {
                            topic_id,
                            timestamp: ts as u64,
                            data,
                            row,
                        };
                        if tx.send(Ok(m)).is_err() {
                            return Ok(()); // receiver dropped
                        }
                    }
                };
                if let Err(e) = run() {
                    let _ = tx.send(Err(e));
                }
            })
            .map_err(|e| Error::Io {
                place: Place::file(&self.path),
                source: e,
            })?;
        Ok(Box::new(Rows {
            rx: Some(rx),
            handle: Some(handle),
        }))
    }
}

/// The query selecting messages of `topic_ids` in `[start, end)`, ordered by (timestamp, id).
/// Rows already in time order are read in rowid order (a plain table scan) when no time range
/// narrows the selection; otherwise `timestamp_idx` (when the bag has it) orders them.
fn messages_query(
    topic_ids: &[i64],
    start: Option<u64>,
    end: Option<u64>,
    time_ordered: bool,
) -> String {
    let ids: Vec<String> = topic_ids.iter().map(|i| i.to_string()).collect();
    let mut q = format!(
        "SELECT id, topic_id, timestamp, data FROM messages WHERE topic_id IN ({})",
        ids.join(",")
    );
    if time_ordered && start.is_none() && end.is_none() {
        q.push_str(" ORDER BY id");
        return q;
    }
    if let Some(s) = start {
        q.push_str(&format!(" AND timestamp >= {}", s.min(i64::MAX as u64)));
    }
    if let Some(e) = end {
        q.push_str(&format!(" AND timestamp < {}", e.min(i64::MAX as u64)));
    }
    q.push_str(" ORDER BY timestamp, id");
    q
}

/// A message row borrowed from sqlite (valid during one visitor call).
pub(crate) struct SqlRef<'a> {
    pub topic_id: i64,
    pub timestamp: u64,
    pub data: &'a [u8],
    pub row: i64,
}

impl SqliteFile {
    /// Visit the messages [`SqliteFile::messages`] yields, on the calling thread, with the
    /// `data` blob borrowed from sqlite's row buffer (no copy, no channel).
    pub(crate) fn for_each(
        &self,
        topic_ids: &[i64],
        start: Option<u64>,
        end: Option<u64>,
        f: &mut dyn FnMut(SqlRef<'_>) -> std::ops::ControlFlow<()>,
    ) -> Result<std::ops::ControlFlow<()>> {
        let path = &self.path;
        // the kept connection when it is free, else a new one
        let kept = self.conn.try_lock().ok().and_then(|mut g| g.take());
        let conn = match kept {
            Some(c) => c,
            None => open_conn(path)?,
        };
        let r = self.for_each_on(&conn, topic_ids, start, end, f);
        if let Ok(mut g) = self.conn.try_lock()
            && g.is_none()
        {
            *g = Some(conn);
        }
        r
    }

    fn for_each_on(
        &self,
        conn: &Connection,
        topic_ids: &[i64],
        start: Option<u64>,
        end: Option<u64>,
        f: &mut dyn FnMut(SqlRef<'_>) -> std::ops::ControlFlow<()>,
    ) -> Result<std::ops::ControlFlow<()>> {
        let path = &self.path;
        let q = messages_query(topic_ids, start, end, self.time_ordered);
        let mut st = conn
            .prepare(&q)
            .map_err(|e| sql_err(path, "messages", None, e))?;
        let mut rows = st
            .query([])
            .map_err(|e| sql_err(path, "messages", None, e))?;
        let mut last_row = None;
        loop {
            let r = match rows.next() {
                Ok(Some(r)) => r,
                Ok(None) => return Ok(std::ops::ControlFlow::Continue(())),
                Err(e) => {
                    return Err(sql_err(
                        path,
                        "messages",
                        last_row,
                        format!("after this row: {e}"),
                    ));
                }
            };
            let row: i64 = r
                .get(0)
                .map_err(|e| sql_err(path, "messages", last_row, e))?;
            last_row = Some(row);
            let e = |e: rusqlite::Error| sql_err(path, "messages", Some(row), e);
            let topic_id: i64 = r.get(1).map_err(e)?;
            let ts: i64 = r.get(2).map_err(e)?;
            let data: &[u8] = match r.get_ref(3).map_err(e)? {
                rusqlite::types::ValueRef::Blob(b) | rusqlite::types::ValueRef::Text(b) => b,
                other => {
                    return Err(sql_err(
                        path,
                        "messages",
                        Some(row),
                        format!("data is {:?}, not a blob", other.data_type()),
                    ));
                }
            };
            if ts < 0 {
                return Err(sql_err(
                    path,
                    "messages",
                    Some(row),
                    format!("negative timestamp {ts}"),
                ));
            }
            let flow = f(SqlRef {
                topic_id,
                timestamp: ts as u64,
                data,
                row,
            });
            if flow.is_break() {
                return Ok(flow);
            }
        }
    }
}

/// Rows handed over by the reader thread; dropping it stops and joins the thread (found by
/// the `db3_read` fuzz target: a detached thread outlived the iterator, see FUZZING.md).
struct Rows {
    rx: Option<std::sync::mpsc::Receiver<Result<SqlMessage>>>,
    handle: Option<std::thread::JoinHandle<()>>,
}

impl Iterator for Rows {
    type Item = Result<SqlMessage>;
    fn next(&mut self) -> Option<Self::Item> {
        self.rx.as_ref()?.recv().ok()
    }
}

impl Drop for Rows {
    fn drop(&mut self) {
        drop(self.rx.take()); // the thread's next send fails, so it stops
        if let Some(h) = self.handle.take() {
            let _ = h.join();
        }
    }
}

/// The record reference of a message row.
pub(crate) fn row_ref(row: i64) -> RecordRef {
    RecordRef::Sqlite {
        table: "messages",
        row: Some(row),
    }
}
