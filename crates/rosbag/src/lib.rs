//! rosbag2 bags for ste-vln: read MCAP and sqlite3 (`.db3`) bags, write rosbag2 MCAP, and
//! decode any message from its `ros2msg` schema.
//!
//! Main types:
//! - [`Bag`]: [`Bag::open`] takes a `.mcap`, `.mcap.zstd` or `.db3` file or a rosbag2
//!   directory (with `metadata.yaml`, possibly split into several files, or without one).
//!   [`Bag::info`] gives a [`BagInfo`] (storage, start/end/duration, per-topic [`TopicInfo`]:
//!   name, type, serialization format, count, offered [`QosProfile`]s, type hash, the
//!   [`Definition`] text). [`Bag::messages`] iterates [`BagMessage`]s (topic, log time, publish
//!   time when stored, raw CDR bytes) in log-time order, filtered by a [`Filter`] (topics,
//!   `[start_ns, end_ns)`). MCAP files with a usable summary are read through it: the summary
//!   comes from `mcap::sans_io::SummaryReader`, and the chunks its chunk indexes select (time
//!   range, channels) are loaded in start-time order and merged through a heap into log-time
//!   order. Files without one are scanned record by record (and sorted if out of order).
//!   Every MCAP record is bounds-checked before `mcap::parse_record` sees it (a fuzz finding:
//!   mcap 0.26 reserves declared string lengths first). sqlite3 rows stream from a reader
//!   thread ordered by `(timestamp, id)`.
//!   [`Bag::for_each_raw`] is the zero-copy path: it visits [`RawMessage`]s whose payload is a
//!   `&[u8]` into the memory-mapped file (uncompressed chunks) or into a decompression buffer
//!   reused from chunk to chunk, same order and filters as [`Bag::messages`], no allocation
//!   per message. MCAP files are memory-mapped read-only (a file truncated by another process
//!   while open can fault, as with any mmap reader); in-memory bytes (`.mcap.zstd`,
//!   [`Bag::from_mcap_bytes`]) are read the same way.
//!   [`Bag::decode`] decodes with the schema from the bag (or, for old `.db3` bags without
//!   definitions, from ste-msgs' known types by name, also names without `/msg/`);
//!   [`Bag::decode_typed`] decodes into a ste-msgs struct.
//! - [`BagWriter`]: rosbag2-compatible MCAP (profile `ros2`, `ros2msg` schemas, `cdr`,
//!   `offered_qos_profiles` + `topic_type_hash` channel metadata, the `rosbag2` metadata record,
//!   zstd chunks, summary and indexes). [`BagWriter::write`] takes ste-msgs messages,
//!   [`BagWriter::write_raw`] takes CDR bytes. Same calls, same bytes.
//! - [`Schema`]: the `ros2msg` parser ([`Schema::parse`]); [`Schema::decode`] is the
//!   schema-driven CDR decoder producing a [`MessageValue`] tree of [`Value`]s, which
//!   serializes to JSON with ROS field names (bytes as arrays of numbers; NaN and infinities as
//!   the strings `"NaN"`, `"Infinity"`, `"-Infinity"`; see [`value`]).
//! - [`Error`]: the one error enum; every error names the file ([`Place`]), the record (MCAP
//!   byte offset and opcode) or sqlite row id ([`RecordRef`]) and the cause. No input panics.
//!
//! ```no_run
//! use ste_rosbag::{Bag, Filter};
//! let bag = Bag::open("bags/office_run")?;
//! println!("{} messages over {} ns", bag.info().message_count, bag.info().duration_ns);
//! for msg in bag.messages(&Filter::topics(["/scan"]))? {
//!     let msg = msg?;
//!     let value = bag.decode(&msg)?;
//!     println!("{} {}", msg.log_time_ns, serde_json::to_string(&value).unwrap());
//! }
//! # Ok::<(), ste_rosbag::Error>(())
//! ```
//!
//! Design decision: the dynamic decoder is the reference path (it handles types we have no
//! struct for, such as `nav2_msgs/msg/Costmap`); typed decoding goes through ste-msgs' serde
//! CDR. Tests compare both against `rosbags` and `mcap-ros2-support`.
//!
//! # Does not
//! - split output into several files (`bag record` does, one writer per file);
//!   [`SqliteWriter`] writes one sqlite3 storage file;
//! - read zstd file-compressed `.db3.zstd` files (`.mcap.zstd` is read into memory);
//! - decode `ros2idl` schemas, XCDR2 or parameter-list CDR;
//! - check the data-section CRC of a file read through its summary (every byte that path uses
//!   is covered by a chunk CRC or the summary CRC instead).
//!
//! # CRCs
//! A CRC of 0 means "not computed" (MCAP spec); every other one is checked and a mismatch is
//! an error naming the file and record: every chunk's uncompressed CRC on every read path, the
//! footer's summary CRC on open (a corrupt summary is an error, not a reason to scan), and the
//! DataEnd data-section CRC whenever the data section is scanned (files without a usable
//! summary, such as unchunked ones).
#![deny(missing_docs)]
#![cfg_attr(not(test), deny(clippy::unwrap_used))]
// Errors carry the file path, record and cause by value (the one error type of the crate);
// they are produced once per failure, so their size does not matter on the happy path.
#![allow(clippy::result_large_err)]

pub mod cdr;
pub mod error;
pub mod info;
mod mcap_read;
pub mod reader;
pub mod schema;
mod sqlite_read;
pub mod sqlite_write;
pub mod value;
pub mod writer;
mod yaml;

pub use error::{Error, Place, RecordRef, Result};
pub use info::{BagInfo, Definition, QosDuration, QosProfile, StorageId, TopicInfo};
pub use reader::{Bag, BagMessage, Filter, Messages, RawMessage, decode_typed, known_definition};
pub use schema::{ArrayKind, ElemType, Field, MessageType, Primitive, Schema, WideChars};
pub use sqlite_write::SqliteWriter;
pub use value::{MessageValue, Value};
pub use writer::{BagWriter, Compression, TopicSpec, WriteSummary, WriterOptions};
