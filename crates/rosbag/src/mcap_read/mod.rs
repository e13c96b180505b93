//! MCAP storage files: summary/index based reading when the file has a usable summary, a
//! streaming record scan otherwise. Every error names the file and the record's byte offset.
//!
//! By job: [`source`] (the file's bytes), [`validate`] (length checks before `mcap` parses a
//! record), [`scan`] (streaming record scan), [`chunk`] (chunk bodies: decompression, CRC,
//! message walk), [`summary`] (summary section: validation, CRCs, usability) and [`index`]
//! (summary-driven reading through chunk indexes).

mod chunk;
mod index;
mod scan;
mod source;
mod summary;
mod validate;

use std::collections::BTreeMap;
use std::io::{Read, Seek, SeekFrom};
use std::path::{Path, PathBuf};

use mcap::records::Record;

use crate::error::{Error, Place, RecordRef, Result};

/// MCAP magic bytes.
pub const MAGIC: &[u8; 8] = b"\x89MCAP0\r\n";

/// Largest decompressed chunk accepted from an index before falling back to streaming.
const MAX_INDEXED_CHUNK: u64 = 1 << 30;

pub(crate) trait ReadSeek: Read + Seek + Send {}
impl<T: Read + Seek + Send> ReadSeek for T {}

use chunk::{parse_chunk, walk_chunk};
pub(crate) use index::RawRec;
use index::{Indexed, select_chunks};
use scan::{ScanRec, Scanner};
pub(crate) use source::Source;
use summary::{check_summary_crc, read_summary, summary_usable};
pub(crate) use validate::validate_record;

fn io_err(path: &Path, e: std::io::Error) -> Error {
    Error::Io {
        place: Place::file(path),
        source: e,
    }
}

fn mcap_err(place: Place, cause: impl Into<String>) -> Error {
    Error::Mcap {
        place,
        cause: cause.into(),
    }
}

/// A schema record.
#[derive(Debug, Clone)]
pub(crate) struct SchemaRec {
    pub name: String,
    pub encoding: String,
    pub data: Vec<u8>,
}

/// A channel record with its schema.
#[derive(Debug, Clone)]
pub(crate) struct ChannelRec {
    pub topic: String,
    pub message_encoding: String,
    pub metadata: BTreeMap<String, String>,
    pub schema: Option<SchemaRec>,
}

/// A message read from an MCAP file.
pub(crate) struct RawMcapMessage {
    pub channel_id: u16,
    pub sequence: u32,
    pub log_time: u64,
    pub publish_time: u64,
    pub data: Vec<u8>,
    pub record: RecordRef,
}

/// What is known about one MCAP file after opening it.
pub(crate) struct McapFile {
    pub path: PathBuf,
    src: Source,
    pub profile: String,
    pub channels: BTreeMap<u16, ChannelRec>,
    pub counts: BTreeMap<u16, u64>,
    pub start: Option<u64>,
    pub end: Option<u64>,
    /// `(name, metadata)` of every Metadata record.
    pub metadata: Vec<(String, BTreeMap<String, String>)>,
    summary: Option<mcap::Summary>,
    sorted: bool,
}

impl McapFile {
    /// Open and index one MCAP file.
    pub(crate) fn open(path: &Path, src: Source) -> Result<McapFile> {
        let mut scanner = Scanner::new(path, &src)?;
        let mut f = McapFile {
            path: path.to_path_buf(),
            src: src.clone(),
            profile: String::new(),
            channels: BTreeMap::new(),
            counts: BTreeMap::new(),
            start: None,
            end: None,
            metadata: Vec::new(),
            summary: None,
            sorted: true,
        };
        // a corrupt summary is an error, not a reason to scan instead
        check_summary_crc(path, src.bytes())?;
        let summary = match read_summary(path, &src) {
            Ok(s) => s,
            Err(e) => {
                tracing::warn!("{e}; falling back to a streaming scan");
                None
            }
        };
        if let Some(s) = summary
            && summary_usable(&s, scanner.len)
        {
            // Header profile: first record.
            if let Some(ScanRec::Header(p)) = scanner.next_rec()? {
                f.profile = p;
            }
            for (id, ch) in &s.channels {
                f.channels.insert(
                    *id,
                    ChannelRec {
                        topic: ch.topic.clone(),
                        message_encoding: ch.message_encoding.clone(),
                        metadata: ch.metadata.clone(),
                        schema: ch.schema.as_ref().map(|s| SchemaRec {
                            name: s.name.clone(),
                            encoding: s.encoding.clone(),
                            data: s.data.to_vec(),
                        }),
                    },
                );
            }
            if let Some(st) = &s.stats {
                f.counts = st.channel_message_counts.clone();
                if st.message_count > 0 {
                    f.start = Some(st.message_start_time);
                    f.end = Some(st.message_end_time);
                }
            }
            let (mut rd, _) = src.open(path)?;
            for mi in &s.metadata_indexes {
                let place = Place::mcap(path, mi.offset, Some(0x0C));
                if mi.length < 9 || mi.offset.saturating_add(mi.length) > scanner.len {
                    return Err(mcap_err(place, "metadata index points outside the file"));
                }
                rd.seek(SeekFrom::Start(mi.offset))
                    .map_err(|e| io_err(path, e))?;
                let mut buf = vec![0u8; mi.length as usize];
                rd.read_exact(&mut buf).map_err(|e| io_err(path, e))?;
                if buf[0] != 0x0C {
                    return Err(mcap_err(
                        place,
                        "metadata index does not point at a Metadata record",
                    ));
                }
                if let ScanRec::Metadata(n, m) = Scanner::parse(0x0C, &buf[9..], &place)? {
                    f.metadata.push((n, m));
                }
            }
            f.summary = Some(s);
            return Ok(f);
        }
        // Streaming scan of the whole file.
        let mut schemas: BTreeMap<u16, SchemaRec> = BTreeMap::new();
        let mut last = 0u64;
        while let Some(rec) = scanner.next_rec()? {
            match rec {
                ScanRec::Header(p) => f.profile = p,
                ScanRec::Schema(id, s) => {
                    schemas.insert(id, s);
                }
                ScanRec::Channel(id, sid, topic, enc, meta) => {
                    let schema = if sid == 0 {
                        None
                    } else {
                        Some(schemas.get(&sid).cloned().ok_or_else(|| {
                            mcap_err(
                                scanner.place(scanner.pos, Some(0x04)),
                                format!("channel {id} refers to unknown schema {sid}"),
                            )
                        })?)
                    };
                    f.channels.insert(
                        id,
                        ChannelRec {
                            topic,
                            message_encoding: enc,
                            metadata: meta,
                            schema,
                        },
                    );
                }
                ScanRec::Message(m) => {
                    if !f.channels.contains_key(&m.channel_id) {
                        return Err(Error::Mcap {
                            place: Place {
                                file: Some(path.to_path_buf()),
                                record: Some(m.record),
                            },
                            cause: format!("message on unknown channel {}", m.channel_id),
                        });
                    }
                    *f.counts.entry(m.channel_id).or_default() += 1;
                    f.start = Some(f.start.map_or(m.log_time, |s| s.min(m.log_time)));
                    f.end = Some(f.end.map_or(m.log_time, |e| e.max(m.log_time)));
                    if m.log_time < last {
                        f.sorted = false;
                    }
                    last = m.log_time;
                }
                ScanRec::Metadata(n, m) => f.metadata.push((n, m)),
                ScanRec::Other => {}
            }
        }
        Ok(f)
    }

    /// Messages of the given channels with `start <= log_time < end`, in log-time order.
    pub(crate) fn messages(
        &self,
        channels: &[u16],
        start: Option<u64>,
        end: Option<u64>,
    ) -> Result<Box<dyn Iterator<Item = Result<RawMcapMessage>> + Send>> {
        let keep = |c: u16, t: u64| {
            channels.contains(&c) && start.is_none_or(|s| t >= s) && end.is_none_or(|e| t < e)
        };
        if let Some(summary) = &self.summary {
            let chunks = select_chunks(summary, channels, start, end);
            return Ok(Box::new(Indexed {
                path: self.path.clone(),
                src: self.src.clone(),
                buf: Vec::new(),
                chunks,
                next_chunk: 0,
                heap: std::collections::BinaryHeap::new(),
                order: 0,
                chans: channels.to_vec(),
                start,
                end,
                failed: false,
            }));
        }
        let mut scanner = Scanner::new(&self.path, &self.src)?;
        let chans: Vec<u16> = channels.to_vec();
        let it = std::iter::from_fn(move || {
            loop {
                match scanner.next_rec() {
                    Ok(None) => return None,
                    Ok(Some(ScanRec::Message(m))) => {
                        if chans.contains(&m.channel_id)
                            && start.is_none_or(|s| m.log_time >= s)
                            && end.is_none_or(|e| m.log_time < e)
                        {
                            return Some(Ok(m));
                        }
                    }
                    Ok(Some(_)) => {}
                    Err(e) => {
                        scanner.done = true;
                        scanner.chunk = None;
                        return Some(Err(e));
                    }
                }
            }
        });
        let _ = keep;
        if self.sorted {
            Ok(Box::new(it))
        } else {
            // Out-of-order file without an index: read the selection, then sort by log time.
            let mut all: Vec<RawMcapMessage> = it.collect::<Result<_>>()?;
            all.sort_by_key(|m| m.log_time);
            Ok(Box::new(all.into_iter().map(Ok)))
        }
    }
}

#[cfg(test)]
mod tests {
    use std::ops::ControlFlow;

    use super::*;

    /// Fuzz finding (mcap_read, see FUZZING.md): a Schema record whose name length prefix is
    /// ~4 GB made `mcap::parse_record` reserve 4 GB. It is now rejected before parsing.
    #[test]
    fn huge_string_prefix_is_rejected_before_parsing() {
        let mut bytes =
            include_bytes!("../../fuzz/regressions/mcap_read_oom_853f6686.mcap").to_vec();
        // the fuzzer's mutation left the summary CRC stale: caught first since issue 10
        let e = crate::Bag::from_mcap_bytes("oom.mcap", bytes.clone())
            .map(|_| ())
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("oom.mcap") && e.contains("summary CRC mismatch"),
            "{e}"
        );
        // without the CRC (0 = not computed), the length check still rejects the record
        let n = bytes.len();
        bytes[n - 12..n - 8].fill(0);
        let e = crate::Bag::from_mcap_bytes("oom.mcap", bytes)
            .map(|_| ())
            .unwrap_err()
            .to_string();
        assert!(e.contains("oom.mcap") && e.contains("exceeds"), "{e}");
        // and directly
        let mut body = vec![1, 0];
        body.extend(u32::MAX.to_le_bytes());
        let e = validate_record(0x03, &body).unwrap_err();
        assert!(e.contains("string of 4294967295 bytes"), "{e}");
        assert!(validate_record(0x05, &[0; 22]).is_ok());
        assert!(validate_record(0x05, &[0; 21]).is_err());
    }

    /// Fuzz finding (mcap_read, 2026-12-14 evening): a summary whose per-channel message
    /// counts overflow u64 when summed panicked in debug builds. The summary is now unusable
    /// (checked sum) and the file is scanned instead; no panic on either read path.
    #[test]
    fn overflowing_summary_counts_do_not_panic() {
        let bytes = include_bytes!("../../fuzz/regressions/mcap_read_count_overflow_2ede7340.mcap");
        if let Ok(bag) = crate::Bag::from_mcap_bytes("ovf.mcap", bytes.to_vec()) {
            if let Ok(it) = bag.messages(&crate::Filter::all()) {
                for m in it.take(10_000) {
                    if m.is_err() {
                        break;
                    }
                }
            }
            let _ = bag.for_each_raw(&crate::Filter::all(), |_| ControlFlow::Continue(()));
        }
    }

    /// Fuzz finding (mcap_read, 2026-12-14 evening, d4bdf1ab): a 373-byte file whose footer record
    /// declares a bogus length made mcap's summary reader parse a Schema header with a 2.4 GB
    /// name (out of memory under libFuzzer). The footer is checked first; the open falls back
    /// to the streaming scan, which reports the broken chunk.
    #[test]
    fn footer_with_a_wrong_length_is_rejected_before_the_summary_reader() {
        let bytes = include_bytes!(
            "../../fuzz/regressions/open_mcap_read_oom_summary_schema_d4bdf1ab.mcap"
        );
        let p = Path::new("oom3.mcap");
        let src = Source::Memory(bytes.to_vec().into());
        let e = read_summary(p, &src).map(|_| ()).unwrap_err().to_string();
        assert!(
            e.contains("oom3.mcap") && e.contains("footer record declares") && e.contains("not 20"),
            "{e}"
        );
        let e = crate::Bag::from_mcap_bytes("oom3.mcap", bytes.to_vec())
            .map(|_| ())
            .unwrap_err()
            .to_string();
        assert!(e.contains("oom3.mcap"), "{e}");
    }

    /// Fuzz finding (mcap_read, 2026-12-14 evening): a Channel metadata map ending after a key
    /// made mcap read the value's length from past the map and reserve 2.3 GB. Rejected first.
    #[test]
    fn map_key_without_value_is_rejected_before_parsing() {
        let bytes = include_bytes!("../../fuzz/regressions/mcap_read_oom_map_key_3b7875a6.mcap");
        if let Err(e) = crate::Bag::from_mcap_bytes("oom2.mcap", bytes.to_vec()) {
            assert!(e.to_string().contains("oom2.mcap"), "{e}");
        }
        // Channel: id, schema id, topic "t", encoding "", map {"k"} (no value)
        let mut body = vec![1, 0, 0, 0];
        body.extend(1u32.to_le_bytes());
        body.push(b't');
        body.extend(0u32.to_le_bytes());
        body.extend(5u32.to_le_bytes());
        body.extend(1u32.to_le_bytes());
        body.push(b'k');
        let e = validate_record(0x04, &body).unwrap_err();
        assert!(e.contains("without its value"), "{e}");
        body.splice(13..17, 10u32.to_le_bytes());
        body.extend(1u32.to_le_bytes());
        body.push(b'v');
        assert!(validate_record(0x04, &body).is_ok());
    }
}
