//! The one error type of the crate and the place (file + record/row) it names.

use std::fmt;
use std::path::{Path, PathBuf};

/// Where in a bag something went wrong: the file and, when known, the record or row.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Place {
    /// The file (`None` for in-memory data handed to the decoder or parser directly).
    pub file: Option<PathBuf>,
    /// The record inside the file.
    pub record: Option<RecordRef>,
}

/// A record inside a storage file.
#[derive(Debug, Clone, PartialEq, Eq)]
#[non_exhaustive]
pub enum RecordRef {
    /// An MCAP record: byte offset of its opcode in the file, and the opcode when it was read.
    /// For records inside a chunk, `in_chunk` is the offset inside the decompressed chunk data
    /// and `offset` is the chunk record's offset in the file.
    Mcap {
        /// Byte offset of the (outer) record in the file.
        offset: u64,
        /// Opcode of the record, if it could be read.
        opcode: Option<u8>,
        /// Offset inside the decompressed chunk, for records inside a chunk.
        in_chunk: Option<u64>,
    },
    /// A row of an sqlite3 table.
    Sqlite {
        /// Table name (`messages`, `topics`, ...).
        table: &'static str,
        /// The row id (`id` column), if the row was identified.
        row: Option<i64>,
    },
    /// A topic of the bag (for errors not tied to one message).
    Topic(String),
}

impl Place {
    /// A place with only a file.
    pub fn file(path: &Path) -> Self {
        Place {
            file: Some(path.to_path_buf()),
            record: None,
        }
    }
    /// A place in a file at an MCAP record.
    pub fn mcap(path: &Path, offset: u64, opcode: Option<u8>) -> Self {
        Place {
            file: Some(path.to_path_buf()),
            record: Some(RecordRef::Mcap {
                offset,
                opcode,
                in_chunk: None,
            }),
        }
    }
    /// A place in a file at an sqlite3 row.
    pub fn sqlite(path: &Path, table: &'static str, row: Option<i64>) -> Self {
        Place {
            file: Some(path.to_path_buf()),
            record: Some(RecordRef::Sqlite { table, row }),
        }
    }
}

fn opcode_name(op: u8) -> &'static str {
    match op {
        0x01 => "Header",
        0x02 => "Footer",
        0x03 => "Schema",
        0x04 => "Channel",
        0x05 => "Message",
        0x06 => "Chunk",
        0x07 => "MessageIndex",
        0x08 => "ChunkIndex",
        0x09 => "Attachment",
        0x0A => "AttachmentIndex",
        0x0B => "Statistics",
        0x0C => "Metadata",
        0x0D => "MetadataIndex",
        0x0E => "SummaryOffset",
        0x0F => "DataEnd",
        _ => "unknown",
    }
}

impl fmt::Display for RecordRef {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            RecordRef::Mcap {
                offset,
                opcode,
                in_chunk,
            } => {
                write!(f, "record at byte {offset}")?;
                if let Some(op) = opcode {
                    write!(f, " (opcode {op:#04x} {})", opcode_name(*op))?;
                }
                if let Some(inner) = in_chunk {
                    write!(f, ", at byte {inner} of the decompressed chunk")?;
                }
                Ok(())
            }
            RecordRef::Sqlite {
                table,
                row: Some(row),
            } => write!(f, "table {table}, row id {row}"),
            RecordRef::Sqlite { table, row: None } => write!(f, "table {table}"),
            RecordRef::Topic(t) => write!(f, "topic {t}"),
        }
    }
}

impl fmt::Display for Place {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match &self.file {
            Some(p) => write!(f, "{}", p.display())?,
            None => write!(f, "<memory>")?,
        }
        if let Some(r) = &self.record {
            write!(f, ", {r}")?;
        }
        Ok(())
    }
}

/// Every error of this crate. Each names the place (file and record/row) and the cause.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// An I/O error while reading or writing a file.
    #[error("{place}: I/O error: {source}")]
    Io {
        /// Where.
        place: Place,
        /// The I/O error.
        #[source]
        source: std::io::Error,
    },
    /// The path is not a bag this crate can read (unknown extension, empty directory, ...).
    #[error("{place}: not a readable bag: {cause}")]
    NotABag {
        /// Where.
        place: Place,
        /// Why.
        cause: String,
    },
    /// A malformed or unreadable MCAP record (bad magic, truncated, bad CRC, bad index, ...).
    #[error("{place}: invalid MCAP: {cause}")]
    Mcap {
        /// Where.
        place: Place,
        /// Why.
        cause: String,
    },
    /// An sqlite3 (`.db3`) bag that cannot be read (not a database, missing tables, bad row).
    #[error("{place}: invalid sqlite3 bag: {cause}")]
    Sqlite {
        /// Where.
        place: Place,
        /// Why.
        cause: String,
    },
    /// A `metadata.yaml` (or MCAP `rosbag2` metadata record) that cannot be understood.
    #[error("{place}: invalid rosbag2 metadata: {cause}")]
    Metadata {
        /// Where.
        place: Place,
        /// Why.
        cause: String,
    },
    /// A `ros2msg` schema text that does not parse.
    #[error("{place}: schema of {type_name}: line {line}: {cause}")]
    Schema {
        /// Where.
        place: Place,
        /// The type whose schema failed.
        type_name: String,
        /// 1-based line in the schema text (0 when not tied to a line).
        line: usize,
        /// Why.
        cause: String,
    },
    /// A type for which neither the bag nor ste-msgs has a definition.
    #[error(
        "{place}: no message definition for type {type_name} (not in the bag, not known to ste-msgs)"
    )]
    UnknownType {
        /// Where.
        place: Place,
        /// The type.
        type_name: String,
    },
    /// A CDR payload that does not match its schema.
    #[error("{place}: CDR payload of {type_name}: at byte {offset}, field {field}: {cause}")]
    Cdr {
        /// Where.
        place: Place,
        /// The message type being decoded.
        type_name: String,
        /// Byte offset in the payload (including the 4-byte encapsulation header).
        offset: usize,
        /// Dotted path of the field being decoded (`header.stamp.sec`, `ranges[3]`).
        field: String,
        /// Why.
        cause: String,
    },
    /// A topic that is not in the bag.
    #[error("{place}: no topic named {topic}")]
    UnknownTopic {
        /// Where.
        place: Place,
        /// The topic.
        topic: String,
    },
    /// A writer error (bad call order, duplicate topic with another type, mcap failure).
    #[error("{place}: cannot write: {cause}")]
    Write {
        /// Where.
        place: Place,
        /// Why.
        cause: String,
    },
}

impl Error {
    /// The place this error names.
    pub fn place(&self) -> &Place {
        match self {
            Error::Io { place, .. }
            | Error::NotABag { place, .. }
            | Error::Mcap { place, .. }
            | Error::Sqlite { place, .. }
            | Error::Metadata { place, .. }
            | Error::Schema { place, .. }
            | Error::UnknownType { place, .. }
            | Error::Cdr { place, .. }
            | Error::UnknownTopic { place, .. }
            | Error::Write { place, .. } => place,
        }
    }

    fn place_mut(&mut self) -> &mut Place {
        match self {
            Error::Io { place, .. }
            | Error::NotABag { place, .. }
            | Error::Mcap { place, .. }
            | Error::Sqlite { place, .. }
            | Error::Metadata { place, .. }
            | Error::Schema { place, .. }
            | Error::UnknownType { place, .. }
            | Error::Cdr { place, .. }
            | Error::UnknownTopic { place, .. }
            | Error::Write { place, .. } => place,
        }
    }

    /// Fill in the file and record of an error raised without them (decoder, parser), keeping
    /// what is already set.
    pub fn at(mut self, place: &Place) -> Self {
        let p = self.place_mut();
        if p.file.is_none() {
            p.file.clone_from(&place.file);
        }
        if p.record.is_none() {
            p.record.clone_from(&place.record);
        }
        self
    }
}

/// Result alias of this crate.
pub type Result<T, E = Error> = std::result::Result<T, E>;
