//! MCAP storage files: summary/index based reading when the file has a usable summary, a
//! streaming record scan otherwise. Every error names the file and the record's byte offset.

use std::collections::BTreeMap;
use std::io::{Cursor, Read, Seek, SeekFrom};
use std::path::{Path, PathBuf};
use std::sync::Arc;

use mcap::records::Record;
use mcap::sans_io::{
    IndexedReadEvent, IndexedReader, IndexedReaderOptions, SummaryReadEvent, SummaryReader,
};

use crate::error::{Error, Place, RecordRef, Result};

/// MCAP magic bytes.
pub const MAGIC: &[u8; 8] = b"\x89MCAP0\r\n";

/// Largest decompressed chunk accepted from an index before falling back to streaming.
const MAX_INDEXED_CHUNK: u64 = 1 << 30;

pub(crate) trait ReadSeek: Read + Seek + Send {}
impl<T: Read + Seek + Send> ReadSeek for T {}

/// Where a storage file's bytes come from.
#[derive(Clone)]
pub(crate) enum Source {
    File(PathBuf),
    Memory(Arc<[u8]>),
}

impl Source {
    pub(crate) fn open(&self, path: &Path) -> Result<(Box<dyn ReadSeek>, u64)> {
        match self {
            Source::File(p) => {
                let f = std::fs::File::open(p).map_err(|e| io_err(path, e))?;
                let len = f.metadata().map_err(|e| io_err(path, e))?.len();
                Ok((Box::new(std::io::BufReader::with_capacity(1 << 16, f)), len))
            }
            Source::Memory(b) => Ok((Box::new(Cursor::new(b.clone())), b.len() as u64)),
        }
    }
}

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

enum ScanRec {
    Header(String),
    Schema(u16, SchemaRec),
    Channel(u16, u16, String, String, BTreeMap<String, String>),
    Message(RawMcapMessage),
    Metadata(String, BTreeMap<String, String>),
    Other,
}

/// Streaming record scanner with exact byte offsets; chunks are decompressed and flattened.
struct Scanner {
    path: PathBuf,
    rd: Box<dyn ReadSeek>,
    len: u64,
    pos: u64,
    chunk: Option<(u64, Vec<u8>, usize)>,
    done: bool,
    body: Vec<u8>,
}

fn read_exact_at(rd: &mut dyn ReadSeek, buf: &mut [u8]) -> std::io::Result<()> {
    rd.read_exact(buf)
}

impl Scanner {
    fn new(path: &Path, src: &Source) -> Result<Scanner> {
        let (mut rd, len) = src.open(path)?;
        if len == 0 {
            return Err(mcap_err(
                Place::mcap(path, 0, None),
                "empty file (no MCAP magic)",
            ));
        }
        let mut magic = [0u8; 8];
        let n = len.min(8) as usize;
        read_exact_at(&mut *rd, &mut magic[..n]).map_err(|e| io_err(path, e))?;
        if n < 8 || &magic != MAGIC {
            return Err(mcap_err(
                Place::mcap(path, 0, None),
                format!("wrong magic {:02x?} (expected {:02x?})", &magic[..n], MAGIC),
            ));
        }
        Ok(Scanner {
            path: path.to_path_buf(),
            rd,
            len,
            pos: 8,
            chunk: None,
            done: false,
            body: Vec::new(),
        })
    }

    fn place(&self, offset: u64, opcode: Option<u8>) -> Place {
        Place::mcap(&self.path, offset, opcode)
    }

    fn parse(&self, op: u8, body: &[u8], place: &Place) -> Result<ScanRec> {
        let rec = mcap::parse_record(op, body)
            .map_err(|e| mcap_err(place.clone(), format!("cannot parse record: {e}")))?;
        Ok(match rec {
            Record::Header(h) => ScanRec::Header(h.profile),
            Record::Schema { header, data } => {
                if header.id == 0 {
                    return Err(mcap_err(place.clone(), "schema id 0 is reserved"));
                }
                ScanRec::Schema(
                    header.id,
                    SchemaRec {
                        name: header.name,
                        encoding: header.encoding,
                        data: data.into_owned(),
                    },
                )
            }
            Record::Channel(c) => {
                ScanRec::Channel(c.id, c.schema_id, c.topic, c.message_encoding, c.metadata)
            }
            Record::Message { header, data } => ScanRec::Message(RawMcapMessage {
                channel_id: header.channel_id,
                sequence: header.sequence,
                log_time: header.log_time,
                publish_time: header.publish_time,
                data: data.into_owned(),
                record: place
                    .record
                    .clone()
                    .unwrap_or(RecordRef::Topic(String::new())),
            }),
            Record::Metadata(m) => ScanRec::Metadata(m.name, m.metadata),
            _ => ScanRec::Other,
        })
    }

    fn decompress(&self, place: &Place, body: &[u8]) -> Result<Vec<u8>> {
        let Record::Chunk { header, data } = mcap::parse_record(0x06, body)
            .map_err(|e| mcap_err(place.clone(), format!("cannot parse chunk: {e}")))?
        else {
            return Err(mcap_err(place.clone(), "not a chunk"));
        };
        let want = header.uncompressed_size;
        let mut out = Vec::new();
        match header.compression.as_str() {
            "" => out.extend_from_slice(&data),
            "zstd" => {
                let dec = zstd::stream::read::Decoder::new(&data[..])
                    .map_err(|e| mcap_err(place.clone(), format!("zstd: {e}")))?;
                dec.take(want.saturating_add(1))
                    .read_to_end(&mut out)
                    .map_err(|e| {
                        mcap_err(
                            place.clone(),
                            format!("zstd chunk does not decompress: {e}"),
                        )
                    })?;
            }
            "lz4" => {
                let dec = lz4::Decoder::new(&data[..])
                    .map_err(|e| mcap_err(place.clone(), format!("lz4: {e}")))?;
                dec.take(want.saturating_add(1))
                    .read_to_end(&mut out)
                    .map_err(|e| {
                        mcap_err(place.clone(), format!("lz4 chunk does not decompress: {e}"))
                    })?;
            }
            other => {
                return Err(mcap_err(
                    place.clone(),
                    format!("unsupported chunk compression `{other}`"),
                ));
            }
        }
        if out.len() as u64 != want {
            return Err(mcap_err(
                place.clone(),
                format!(
                    "chunk decompresses to {} bytes, header says {want}",
                    out.len()
                ),
            ));
        }
        if header.uncompressed_crc != 0 {
            let crc = crc32fast::hash(&out);
            if crc != header.uncompressed_crc {
                return Err(mcap_err(
                    place.clone(),
                    format!(
                        "chunk CRC mismatch: computed {crc:#010x}, header {:#010x}",
                        header.uncompressed_crc
                    ),
                ));
            }
        }
        Ok(out)
    }

    /// The next record, or None after the footer.
    fn next_rec(&mut self) -> Result<Option<ScanRec>> {
        loop {
            if let Some((coff, data, ipos)) = &mut self.chunk {
                let coff = *coff;
                if *ipos < data.len() {
                    let at = *ipos;
                    let left = data.len() - at;
                    let mk = |op: Option<u8>| Place {
                        file: Some(self.path.clone()),
                        record: Some(RecordRef::Mcap {
                            offset: coff,
                            opcode: op,
                            in_chunk: Some(at as u64),
                        }),
                    };
                    if left < 9 {
                        return Err(mcap_err(
                            mk(None),
                            "record header cut off at the end of the chunk",
                        ));
                    }
                    let op = data[at];
                    let rlen =
                        u64::from_le_bytes(data[at + 1..at + 9].try_into().unwrap_or([0; 8]));
                    if rlen > (left - 9) as u64 {
                        return Err(mcap_err(
                            mk(Some(op)),
                            format!(
                                "record declares {rlen} bytes, only {} left in the chunk",
                                left - 9
                            ),
                        ));
                    }
                    let end = at + 9 + rlen as usize;
                    *ipos = end;
                    let body = data[at + 9..end].to_vec();
                    let place = mk(Some(op));
                    if !matches!(op, 0x03..=0x05) {
                        return Err(mcap_err(
                            place,
                            format!("opcode {op:#04x} is not allowed inside a chunk"),
                        ));
                    }
                    return self.parse(op, &body, &place).map(Some);
                }
                self.chunk = None;
            }
            if self.done {
                return Ok(None);
            }
            let at = self.pos;
            let left = self.len.saturating_sub(at);
            if left == 0 {
                return Err(mcap_err(
                    self.place(at, None),
                    "file ends without a footer (truncated?)",
                ));
            }
            if left < 9 {
                return Err(mcap_err(
                    self.place(at, None),
                    format!("truncated record header ({left} bytes left)"),
                ));
            }
            let mut hdr = [0u8; 9];
            self.rd
                .read_exact(&mut hdr)
                .map_err(|e| io_err(&self.path, e))?;
            let op = hdr[0];
            let rlen = u64::from_le_bytes(hdr[1..9].try_into().unwrap_or([0; 8]));
            if rlen > left - 9 {
                return Err(mcap_err(
                    self.place(at, Some(op)),
                    format!(
                        "record declares {rlen} bytes, only {} left in the file (truncated?)",
                        left - 9
                    ),
                ));
            }
            if at == 8 && op != 0x01 {
                return Err(mcap_err(
                    self.place(at, Some(op)),
                    "first record is not a Header",
                ));
            }
            self.pos = at + 9 + rlen;
            let place = self.place(at, Some(op));
            let wanted = matches!(op, 0x01..=0x06 | 0x0C);
            if !wanted {
                self.rd
                    .seek(SeekFrom::Start(self.pos))
                    .map_err(|e| io_err(&self.path, e))?;
                continue;
            }
            let mut body = std::mem::take(&mut self.body);
            body.resize(rlen as usize, 0);
            self.rd
                .read_exact(&mut body)
                .map_err(|e| io_err(&self.path, e))?;
            let r = match op {
                0x02 => {
                    // footer: the file must end with the magic right after it
                    let mut m = [0u8; 8];
                    let left = self.len.saturating_sub(self.pos);
                    if left < 8 {
                        return Err(mcap_err(
                            place,
                            "no closing magic after the footer (truncated?)",
                        ));
                    }
                    self.rd
                        .read_exact(&mut m)
                        .map_err(|e| io_err(&self.path, e))?;
                    if &m != MAGIC {
                        return Err(mcap_err(place, "bad closing magic after the footer"));
                    }
                    self.done = true;
                    Ok(ScanRec::Other)
                }
                0x06 => {
                    let data = self.decompress(&place, &body)?;
                    self.chunk = Some((at, data, 0));
                    Ok(ScanRec::Other)
                }
                _ => self.parse(op, &body, &place),
            };
            self.body = body;
            return r.map(Some);
        }
    }
}

fn read_summary(path: &Path, src: &Source) -> Result<Option<mcap::Summary>> {
    let (mut rd, len) = src.open(path)?;
    let mut reader = SummaryReader::new_with_options(
        mcap::sans_io::SummaryReaderOptions::default().with_file_size(len),
    );
    while let Some(ev) = reader.next_event() {
        match ev {
            Ok(SummaryReadEvent::ReadRequest(n)) => {
                let got = rd.read(reader.insert(n)).map_err(|e| io_err(path, e))?;
                reader.notify_read(got);
            }
            Ok(SummaryReadEvent::SeekRequest(to)) => {
                let p = rd.seek(to).map_err(|e| io_err(path, e))?;
                reader.notify_seeked(p);
            }
            Err(e) => return Err(mcap_err(Place::file(path), format!("summary section: {e}"))),
        }
    }
    Ok(reader.finish())
}

fn summary_usable(s: &mcap::Summary, len: u64) -> bool {
    let Some(stats) = &s.stats else { return false };
    if stats.message_count > 0 && s.chunk_indexes.is_empty() {
        return false;
    }
    if stats
        .channel_message_counts
        .keys()
        .any(|c| !s.channels.contains_key(c))
    {
        return false;
    }
    let counted: u64 = stats.channel_message_counts.values().sum();
    if counted != stats.message_count {
        return false;
    }
    s.chunk_indexes.iter().all(|c| {
        c.chunk_start_offset
            .checked_add(c.chunk_length)
            .is_some_and(|end| end <= len)
            && c.compressed_size <= c.chunk_length
            && c.uncompressed_size <= MAX_INDEXED_CHUNK
            && c.compressed_data_offset().is_ok()
    })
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
                if let ScanRec::Metadata(n, m) = scanner.parse(0x0C, &buf[9..], &place)? {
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
            let topics: Vec<String> = channels
                .iter()
                .filter_map(|c| self.channels.get(c).map(|ch| ch.topic.clone()))
                .collect();
            let mut opts = IndexedReaderOptions::new().include_topics(topics);
            if let Some(s) = start {
                opts = opts.starting_at(s);
            }
            if let Some(e) = end {
                opts = opts.ending_before(e);
            }
            let reader = IndexedReader::new_with_options(summary, opts)
                .map_err(|e| mcap_err(Place::file(&self.path), format!("index: {e}")))?;
            let (rd, len) = self.src.open(&self.path)?;
            let chans: Vec<u16> = channels.to_vec();
            return Ok(Box::new(Indexed {
                path: self.path.clone(),
                rd,
                len,
                reader,
                buf: Vec::new(),
                chunk_at: 0,
                chans,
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

struct Indexed {
    path: PathBuf,
    rd: Box<dyn ReadSeek>,
    len: u64,
    reader: IndexedReader,
    buf: Vec<u8>,
    chunk_at: u64,
    chans: Vec<u16>,
    failed: bool,
}

impl Iterator for Indexed {
    type Item = Result<RawMcapMessage>;
    fn next(&mut self) -> Option<Self::Item> {
        if self.failed {
            return None;
        }
        loop {
            let place = Place::mcap(&self.path, self.chunk_at, Some(0x06));
            let ev = self.reader.next_event()?;
            match ev {
                Ok(IndexedReadEvent::ReadChunkRequest { offset, length }) => {
                    self.chunk_at = offset;
                    let r = (|| {
                        if offset.saturating_add(length as u64) > self.len {
                            return Err(mcap_err(
                                place.clone(),
                                "chunk index points past the end of the file",
                            ));
                        }
                        self.rd
                            .seek(SeekFrom::Start(offset))
                            .map_err(|e| io_err(&self.path, e))?;
                        self.buf.resize(length, 0);
                        self.rd
                            .read_exact(&mut self.buf)
                            .map_err(|e| io_err(&self.path, e))?;
                        self.reader
                            .insert_chunk_record_data(offset, &self.buf)
                            .map_err(|e| {
                                mcap_err(
                                    Place::mcap(&self.path, offset, Some(0x06)),
                                    format!("chunk: {e}"),
                                )
                            })
                    })();
                    if let Err(e) = r {
                        self.failed = true;
                        return Some(Err(e));
                    }
                }
                Ok(IndexedReadEvent::Message { header, data }) => {
                    if !self.chans.contains(&header.channel_id) {
                        continue;
                    }
                    return Some(Ok(RawMcapMessage {
                        channel_id: header.channel_id,
                        sequence: header.sequence,
                        log_time: header.log_time,
                        publish_time: header.publish_time,
                        data: data.to_vec(),
                        record: RecordRef::Mcap {
                            offset: self.chunk_at,
                            opcode: Some(0x06),
                            in_chunk: None,
                        },
                    }));
                }
                Err(e) => {
                    self.failed = true;
                    return Some(Err(mcap_err(place, format!("indexed read: {e}"))));
                }
            }
        }
    }
}
