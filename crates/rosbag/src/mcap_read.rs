//! MCAP storage files: summary/index based reading when the file has a usable summary, a
//! streaming record scan otherwise. Every error names the file and the record's byte offset.

use std::collections::BTreeMap;
use std::io::{Cursor, Read, Seek, SeekFrom};
use std::ops::ControlFlow;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use mcap::records::Record;
use mcap::sans_io::{SummaryReadEvent, SummaryReader};

use crate::error::{Error, Place, RecordRef, Result};

/// MCAP magic bytes.
pub const MAGIC: &[u8; 8] = b"\x89MCAP0\r\n";

/// Largest decompressed chunk accepted from an index before falling back to streaming.
const MAX_INDEXED_CHUNK: u64 = 1 << 30;

pub(crate) trait ReadSeek: Read + Seek + Send {}
impl<T: Read + Seek + Send> ReadSeek for T {}

/// The bytes of a storage file: memory-mapped from disk, or held in memory (`.mcap.zstd`,
/// [`crate::Bag::from_mcap_bytes`]). Cloning shares the bytes.
#[derive(Clone)]
pub(crate) enum Source {
    Mapped(Arc<memmap2::Mmap>),
    Memory(Arc<[u8]>),
}

impl AsRef<[u8]> for Source {
    fn as_ref(&self) -> &[u8] {
        self.bytes()
    }
}

impl Source {
    /// Memory-map `path` (read-only). An empty file becomes an empty in-memory source.
    pub(crate) fn map(path: &Path) -> Result<Source> {
        let f = std::fs::File::open(path).map_err(|e| io_err(path, e))?;
        let len = f.metadata().map_err(|e| io_err(path, e))?.len();
        if len == 0 {
            return Ok(Source::Memory(Arc::from(Vec::new())));
        }
        Ok(Source::Mapped(Arc::new(
            map_file(&f).map_err(|e| io_err(path, e))?,
        )))
    }

    /// All bytes of the file.
    pub(crate) fn bytes(&self) -> &[u8] {
        match self {
            Source::Mapped(m) => m,
            Source::Memory(b) => b,
        }
    }

    /// Map the pages of `[offset, offset + len)` now (`MADV_POPULATE_READ`), one system call
    /// instead of a page fault per 64 KiB when a chunk is walked. Only a hint: errors (older
    /// kernels) are ignored.
    pub(crate) fn prefault(&self, offset: u64, len: u64) {
        #[cfg(target_os = "linux")]
        if let Source::Mapped(m) = self {
            let end = offset.saturating_add(len).min(m.len() as u64);
            if offset < end {
                let _ = m.advise_range(
                    memmap2::Advice::PopulateRead,
                    offset as usize,
                    (end - offset) as usize,
                );
            }
        }
        #[cfg(not(target_os = "linux"))]
        let _ = (offset, len);
    }

    pub(crate) fn open(&self, _path: &Path) -> Result<(Box<dyn ReadSeek>, u64)> {
        let len = self.bytes().len() as u64;
        Ok((Box::new(Cursor::new(self.clone())), len))
    }
}

/// Read-only map of a whole file, pre-faulted (`MAP_POPULATE`) so that reading it does not
/// take one page fault per page.
#[allow(unsafe_code)]
fn map_file(f: &std::fs::File) -> std::io::Result<memmap2::Mmap> {
    // SAFETY: the map is read-only and private to this process; it stays valid while the
    // `Mmap` lives (kept in an `Arc` by every reader). Like every mmap-based reader, a file that
    // another process truncates while the bag is open can fault (SIGBUS); bag files are
    // written once and then only read (documented in the crate docs).
    unsafe { memmap2::MmapOptions::new().map(f) }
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

#[derive(Clone, Copy)]
enum Tok {
    Fixed(usize),
    Str,
    Bytes32,
    Bytes64,
}

/// Check that every length prefix of a record body stays inside the body, before handing it
/// to `mcap::parse_record` (mcap 0.26 reserves a declared string length before checking it:
/// found by the `mcap_read` fuzz target as a 4 GB allocation; see FUZZING.md).
pub(crate) fn validate_record(op: u8, body: &[u8]) -> std::result::Result<(), String> {
    use Tok::*;
    let layout: &[Tok] = match op {
        0x01 => &[Str, Str],
        0x02 => &[Fixed(20)],
        0x03 => &[Fixed(2), Str, Str, Bytes32],
        0x04 => &[Fixed(4), Str, Str, Bytes32],
        0x05 => &[Fixed(22)],
        0x06 => &[Fixed(28), Str, Bytes64],
        0x07 => &[Fixed(2), Bytes32],
        0x08 => &[Fixed(32), Bytes32, Fixed(8), Str, Fixed(16)],
        0x09 => &[Fixed(16), Str, Str, Bytes64, Fixed(4)],
        0x0A => &[Fixed(40), Str, Str],
        0x0B => &[Fixed(42), Bytes32],
        0x0C => &[Str, Bytes32],
        0x0D => &[Fixed(16), Str],
        0x0E => &[Fixed(17)],
        0x0F => &[Fixed(4)],
        _ => return Ok(()),
    };
    let mut pos = 0usize;
    let need = |pos: usize, n: u64, what: &str| -> std::result::Result<usize, String> {
        let left = (body.len() - pos) as u64;
        if n > left {
            Err(format!(
                "{what} of {n} bytes at body offset {pos} exceeds the {left} bytes left in the record"
            ))
        } else {
            Ok(pos + n as usize)
        }
    };
    for t in layout {
        pos = match *t {
            Fixed(n) => need(pos, n as u64, "fixed fields")?,
            Str | Bytes32 => {
                let p = need(pos, 4, "length prefix")?;
                let n = u32::from_le_bytes(body[pos..p].try_into().unwrap_or([0; 4]));
                need(
                    p,
                    u64::from(n),
                    if matches!(t, Str) {
                        "string"
                    } else {
                        "byte array"
                    },
                )?
            }
            Bytes64 => {
                let p = need(pos, 8, "length prefix")?;
                let n = u64::from_le_bytes(body[pos..p].try_into().unwrap_or([0; 8]));
                need(p, n, "data")?
            }
        };
    }
    // maps (Channel / Metadata metadata) hold strings inside their byte length
    if matches!(op, 0x04 | 0x0C) {
        let start = match op {
            0x04 => {
                let mut p = 4;
                for _ in 0..2 {
                    let n =
                        u32::from_le_bytes(body[p..p + 4].try_into().unwrap_or([0; 4])) as usize;
                    p += 4 + n;
                }
                p
            }
            _ => 4 + u32::from_le_bytes(body[0..4].try_into().unwrap_or([0; 4])) as usize,
        };
        let len = u32::from_le_bytes(body[start..start + 4].try_into().unwrap_or([0; 4])) as usize;
        let map = &body[start + 4..start + 4 + len];
        let mut q = 0usize;
        let mut strings = 0usize;
        while q < map.len() {
            if map.len() - q < 4 {
                return Err(format!("map entry length cut off at map offset {q}"));
            }
            let n = u32::from_le_bytes(map[q..q + 4].try_into().unwrap_or([0; 4])) as usize;
            if n > map.len() - q - 4 {
                return Err(format!(
                    "map string of {n} bytes at map offset {q} exceeds the map"
                ));
            }
            q += 4 + n;
            strings += 1;
        }
        // a key without its value makes mcap read the value's length from past the map
        // (fuzz finding: a 2.3 GB allocation)
        if strings % 2 == 1 {
            return Err(format!(
                "map ends after a key without its value (map offset {q})"
            ));
        }
    }
    Ok(())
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

    fn parse(op: u8, body: &[u8], place: &Place) -> Result<ScanRec> {
        validate_record(op, body).map_err(|c| mcap_err(place.clone(), c))?;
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

    fn decompress(place: &Place, body: &[u8]) -> Result<Vec<u8>> {
        let c = parse_chunk(place, body)?;
        let mut out = Vec::new();
        let data = c.data(place, &mut out)?;
        Ok(data.to_vec())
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
                    return Scanner::parse(op, &body, &place).map(Some);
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
                    let data = Scanner::decompress(&place, &body)?;
                    self.chunk = Some((at, data, 0));
                    Ok(ScanRec::Other)
                }
                _ => Scanner::parse(op, &body, &place),
            };
            self.body = body;
            return r.map(Some);
        }
    }
}

/// A Chunk record's body, borrowed: header fields and the (possibly compressed) records.
pub(crate) struct ChunkBody<'b> {
    uncompressed_size: u64,
    uncompressed_crc: u32,
    compression: &'b [u8],
    records: &'b [u8],
}

fn le_u32(b: &[u8], at: usize) -> u32 {
    b.get(at..at + 4)
        .and_then(|s| s.try_into().ok())
        .map_or(0, u32::from_le_bytes)
}

fn le_u64(b: &[u8], at: usize) -> u64 {
    b.get(at..at + 8)
        .and_then(|s| s.try_into().ok())
        .map_or(0, u64::from_le_bytes)
}

/// Parse a Chunk record body (validated first: every length stays inside the body).
pub(crate) fn parse_chunk<'b>(place: &Place, body: &'b [u8]) -> Result<ChunkBody<'b>> {
    validate_record(0x06, body).map_err(|c| mcap_err(place.clone(), c))?;
    let clen = le_u32(body, 28) as usize;
    let comp_end = 32 + clen;
    let rlen = le_u64(body, comp_end) as usize;
    let rstart = comp_end + 8;
    Ok(ChunkBody {
        uncompressed_size: le_u64(body, 16),
        uncompressed_crc: le_u32(body, 24),
        compression: &body[32..comp_end],
        records: &body[rstart..rstart + rlen],
    })
}

impl<'b> ChunkBody<'b> {
    /// Whether the records are stored uncompressed (then [`ChunkBody::data`] borrows them).
    pub(crate) fn is_uncompressed(&self) -> bool {
        self.compression.is_empty()
    }

    /// The records of an uncompressed chunk, borrowed from the body (size and CRC checked).
    pub(crate) fn borrowed(&self, place: &Place) -> Result<&'b [u8]> {
        self.check(place, self.records)?;
        Ok(self.records)
    }

    /// Check uncompressed data against the header: its size and, when the header has one
    /// (non-zero), its CRC-32.
    fn check(&self, place: &Place, out: &[u8]) -> Result<()> {
        let want = self.uncompressed_size;
        if out.len() as u64 != want {
            return Err(mcap_err(
                place.clone(),
                format!(
                    "chunk decompresses to {} bytes, header says {want}",
                    out.len()
                ),
            ));
        }
        if self.uncompressed_crc != 0 {
            let crc = crc32fast::hash(out);
            if crc != self.uncompressed_crc {
                return Err(mcap_err(
                    place.clone(),
                    format!(
                        "chunk CRC mismatch: computed {crc:#010x}, header {:#010x}",
                        self.uncompressed_crc
                    ),
                ));
            }
        }
        Ok(())
    }

    /// The chunk's uncompressed records: borrowed from the body when the chunk is not
    /// compressed, else decompressed into `buf` (cleared first, its capacity reused). Checks
    /// the uncompressed size and, when the header has one (non-zero), the CRC-32.
    pub(crate) fn data<'o>(&self, place: &Place, buf: &'o mut Vec<u8>) -> Result<&'o [u8]>
    where
        'b: 'o,
    {
        let want = self.uncompressed_size;
        let out: &'o [u8] = match self.compression {
            b"" => return self.borrowed(place),
            b"zstd" => {
                buf.clear();
                let dec = zstd::stream::read::Decoder::with_buffer(self.records)
                    .map_err(|e| mcap_err(place.clone(), format!("zstd: {e}")))?;
                dec.take(want.saturating_add(1))
                    .read_to_end(buf)
                    .map_err(|e| {
                        mcap_err(
                            place.clone(),
                            format!("zstd chunk does not decompress: {e}"),
                        )
                    })?;
                buf
            }
            b"lz4" => {
                buf.clear();
                let dec = lz4::Decoder::new(self.records)
                    .map_err(|e| mcap_err(place.clone(), format!("lz4: {e}")))?;
                dec.take(want.saturating_add(1))
                    .read_to_end(buf)
                    .map_err(|e| {
                        mcap_err(place.clone(), format!("lz4 chunk does not decompress: {e}"))
                    })?;
                buf
            }
            other => {
                return Err(mcap_err(
                    place.clone(),
                    format!(
                        "unsupported chunk compression `{}`",
                        String::from_utf8_lossy(other)
                    ),
                ));
            }
        };
        self.check(place, out)?;
        Ok(out)
    }
}

/// A Message record inside a chunk, borrowed from the chunk data.
pub(crate) struct MsgRef<'a> {
    pub channel_id: u16,
    pub sequence: u32,
    pub log_time: u64,
    pub publish_time: u64,
    pub data: &'a [u8],
    /// Offset of the record inside the uncompressed chunk data.
    pub in_chunk: u64,
}

/// Walk the records of an uncompressed chunk (`chunk_at`: the chunk record's file offset, for
/// errors), calling `on_msg` for every Message record. Schema and Channel records are skipped;
/// any other opcode, a cut-off header or a length past the chunk end is an error.
pub(crate) fn walk_chunk<'a>(
    path: &Path,
    chunk_at: u64,
    data: &'a [u8],
    mut on_msg: impl FnMut(MsgRef<'a>),
) -> Result<()> {
    let mut ipos = 0usize;
    while ipos < data.len() {
        let left = data.len() - ipos;
        let mk = |op: Option<u8>| Place {
            file: Some(path.to_path_buf()),
            record: Some(RecordRef::Mcap {
                offset: chunk_at,
                opcode: op,
                in_chunk: Some(ipos as u64),
            }),
        };
        if left < 9 {
            return Err(mcap_err(
                mk(None),
                "record header cut off at the end of the chunk",
            ));
        }
        let op = data[ipos];
        let rlen = le_u64(data, ipos + 1);
        if rlen > (left - 9) as u64 {
            return Err(mcap_err(
                mk(Some(op)),
                format!(
                    "record declares {rlen} bytes, only {} left in the chunk",
                    left - 9
                ),
            ));
        }
        let body = &data[ipos + 9..ipos + 9 + rlen as usize];
        match op {
            0x05 => {
                if body.len() < 22 {
                    let c = validate_record(op, body)
                        .err()
                        .unwrap_or_else(|| "message record shorter than 22 bytes".into());
                    return Err(mcap_err(mk(Some(op)), c));
                }
                on_msg(MsgRef {
                    channel_id: u16::from_le_bytes([body[0], body[1]]),
                    sequence: le_u32(body, 2),
                    log_time: le_u64(body, 6),
                    publish_time: le_u64(body, 14),
                    data: &body[22..],
                    in_chunk: ipos as u64,
                });
            }
            0x03 | 0x04 => {}
            _ => {
                return Err(mcap_err(
                    mk(Some(op)),
                    format!("opcode {op:#04x} is not allowed inside a chunk"),
                ));
            }
        }
        ipos += 9 + rlen as usize;
    }
    Ok(())
}

/// Walk the summary section (from the footer's `summary_start`) and validate every record, so
/// that mcap's summary reader only sees well-formed length prefixes.
fn validate_summary(path: &Path, rd: &mut dyn ReadSeek, len: u64) -> Result<()> {
    if len < 8 + 37 {
        return Ok(()); // too short for a footer: the summary reader reports it
    }
    let footer_at = len - 8 - 29;
    rd.seek(SeekFrom::Start(footer_at))
        .map_err(|e| io_err(path, e))?;
    let mut f = [0u8; 29];
    rd.read_exact(&mut f).map_err(|e| io_err(path, e))?;
    if f[0] != 0x02 {
        return Ok(());
    }
    // the footer's own length is fixed (summary_start, summary_offset_start, summary_crc): mcap's
    // summary reader walks on past the summary section with whatever it declares, and a corrupt
    // one led it into a Schema header with a 2.4 GB name (fuzz finding, d4bdf1ab)
    let footer_len = u64::from_le_bytes(f[1..9].try_into().unwrap_or([0; 8]));
    if footer_len != 20 {
        return Err(mcap_err(
            Place::mcap(path, footer_at, Some(0x02)),
            format!("footer record declares {footer_len} bytes, not 20"),
        ));
    }
    let summary_start = u64::from_le_bytes(f[9..17].try_into().unwrap_or([0; 8]));
    let summary_offset_start = u64::from_le_bytes(f[17..25].try_into().unwrap_or([0; 8]));
    if summary_offset_start != 0
        && (summary_offset_start < summary_start.max(8) || summary_offset_start > footer_at)
    {
        return Err(mcap_err(
            Place::mcap(path, footer_at, Some(0x02)),
            format!(
                "footer summary_offset_start {summary_offset_start} outside the summary section"
            ),
        ));
    }
    if summary_start == 0 {
        return Ok(());
    }
    if summary_start < 8 || summary_start > footer_at {
        return Err(mcap_err(
            Place::mcap(path, footer_at, Some(0x02)),
            format!("footer summary_start {summary_start} outside the file"),
        ));
    }
    rd.seek(SeekFrom::Start(summary_start))
        .map_err(|e| io_err(path, e))?;
    let mut sec = vec![0u8; (footer_at - summary_start) as usize];
    rd.read_exact(&mut sec).map_err(|e| io_err(path, e))?;
    let mut at = 0usize;
    while at < sec.len() {
        let place = Place::mcap(path, summary_start + at as u64, sec.get(at).copied());
        if sec.len() - at < 9 {
            return Err(mcap_err(place, "summary record header cut off"));
        }
        let op = sec[at];
        let n = u64::from_le_bytes(sec[at + 1..at + 9].try_into().unwrap_or([0; 8]));
        if n > (sec.len() - at - 9) as u64 {
            return Err(mcap_err(
                place,
                format!("summary record declares {n} bytes, the summary section ends first"),
            ));
        }
        let body = &sec[at + 9..at + 9 + n as usize];
        validate_record(op, body).map_err(|c| mcap_err(place, c))?;
        at += 9 + n as usize;
    }
    Ok(())
}

fn read_summary(path: &Path, src: &Source) -> Result<Option<mcap::Summary>> {
    let (mut rd, len) = src.open(path)?;
    validate_summary(path, &mut *rd, len)?;
    rd.seek(SeekFrom::Start(0)).map_err(|e| io_err(path, e))?;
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
    // checked: a corrupt summary can hold counts that overflow (fuzz finding)
    let counted = stats
        .channel_message_counts
        .values()
        .try_fold(0u64, |a, &b| a.checked_add(b));
    if counted != Some(stats.message_count) {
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

/// A message handed to a visitor, borrowed from the mapped file or a decompression buffer.
pub(crate) struct RawRec<'a> {
    pub channel_id: u16,
    pub sequence: u32,
    pub log_time: u64,
    pub publish_time: u64,
    pub data: &'a [u8],
    pub record: RecordRef,
}

/// A selected message of a chunk group, located by chunk slot and data range.
struct Entry {
    log_time: u64,
    publish_time: u64,
    sequence: u32,
    channel_id: u16,
    slot: usize,
    at: usize,
    len: usize,
    in_chunk: u64,
}

/// Visitor over borrowed messages.
pub(crate) type Visit<'f> = dyn FnMut(RawRec<'_>) -> ControlFlow<()> + 'f;

impl McapFile {
    /// Whether [`McapFile::for_each_indexed`] can read this file (it has a usable summary).
    pub(crate) fn indexed(&self) -> bool {
        self.summary.is_some()
    }

    /// Visit the messages of `channels` in `[start, end)` in log-time order, borrowing every
    /// payload: uncompressed chunks straight from the memory-mapped file, compressed ones from
    /// decompression buffers reused across chunks. Same order as [`McapFile::messages`]: chunks
    /// are taken in groups that overlap in time (usually one chunk each), and a group's
    /// messages are stably sorted by log time when they are not already in order. `None` when
    /// the file has no usable summary (then use [`McapFile::messages`]).
    pub(crate) fn for_each_indexed(
        &self,
        channels: &[u16],
        start: Option<u64>,
        end: Option<u64>,
        f: &mut Visit<'_>,
    ) -> Option<Result<ControlFlow<()>>> {
        let summary = self.summary.as_ref()?;
        Some(self.visit(summary, channels, start, end, f))
    }

    fn visit(
        &self,
        summary: &mcap::Summary,
        channels: &[u16],
        start: Option<u64>,
        end: Option<u64>,
        f: &mut Visit<'_>,
    ) -> Result<ControlFlow<()>> {
        let chunks = select_chunks(summary, channels, start, end);
        let bytes = self.src.bytes();
        let mut bufs: Vec<Vec<u8>> = Vec::new();
        let mut entries: Vec<Entry> = Vec::new();
        let mut i = 0;
        while i < chunks.len() {
            let mut j = i + 1;
            let mut max_end = chunks[i].message_end_time;
            while j < chunks.len() && chunks[j].message_start_time <= max_end {
                max_end = max_end.max(chunks[j].message_end_time);
                j += 1;
            }
            let group = &chunks[i..j];
            i = j;
            let mut bodies = Vec::with_capacity(group.len());
            for ci in group {
                self.src.prefault(ci.chunk_start_offset, ci.chunk_length);
                let place = Place::mcap(&self.path, ci.chunk_start_offset, Some(0x06));
                let c = parse_chunk(&place, chunk_record(bytes, ci, &place)?)?;
                bodies.push((place, c));
            }
            let compressed = bodies.iter().filter(|(_, c)| !c.is_uncompressed()).count();
            if bufs.len() < compressed {
                bufs.resize_with(compressed, Vec::new);
            }
            let mut free = bufs.iter_mut();
            let mut datas: Vec<&[u8]> = Vec::with_capacity(group.len());
            for (place, c) in &bodies {
                datas.push(if c.is_uncompressed() {
                    c.borrowed(place)?
                } else {
                    match free.next() {
                        Some(buf) => c.data(place, buf)?,
                        None => return Err(mcap_err(place.clone(), "no decompression buffer")),
                    }
                });
            }
            let mut sorted = true;
            let mut last = 0u64;
            for (slot, (data, ci)) in datas.iter().zip(group).enumerate() {
                walk_chunk(&self.path, ci.chunk_start_offset, data, |m| {
                    if channels.contains(&m.channel_id)
                        && start.is_none_or(|s| m.log_time >= s)
                        && end.is_none_or(|e| m.log_time < e)
                    {
                        sorted &= m.log_time >= last;
                        last = m.log_time;
                        entries.push(Entry {
                            log_time: m.log_time,
                            publish_time: m.publish_time,
                            sequence: m.sequence,
                            channel_id: m.channel_id,
                            slot,
                            at: m.in_chunk as usize + 9 + 22,
                            len: m.data.len(),
                            in_chunk: m.in_chunk,
                        });
                    }
                })?;
            }
            if !sorted {
                entries.sort_by_key(|e| e.log_time);
            }
            for (e, ci) in entries.iter().map(|e| (e, &group[e.slot])) {
                let flow = f(RawRec {
                    channel_id: e.channel_id,
                    sequence: e.sequence,
                    log_time: e.log_time,
                    publish_time: e.publish_time,
                    data: &datas[e.slot][e.at..e.at + e.len],
                    record: RecordRef::Mcap {
                        offset: ci.chunk_start_offset,
                        opcode: Some(0x05),
                        in_chunk: Some(e.in_chunk),
                    },
                });
                if flow.is_break() {
                    return Ok(flow);
                }
            }
            entries.clear();
        }
        Ok(ControlFlow::Continue(()))
    }
}

/// The chunks that may hold messages of `channels` in `[start, end)`, in the order the readers
/// load them: by message start time, then file offset.
fn select_chunks(
    summary: &mcap::Summary,
    channels: &[u16],
    start: Option<u64>,
    end: Option<u64>,
) -> Vec<mcap::records::ChunkIndex> {
    let mut chunks: Vec<mcap::records::ChunkIndex> = summary
        .chunk_indexes
        .iter()
        .filter(|c| start.is_none_or(|s| c.message_end_time >= s))
        .filter(|c| end.is_none_or(|e| c.message_start_time < e))
        .filter(|c| {
            c.message_index_offsets.is_empty()
                || c.message_index_offsets.keys().any(|k| channels.contains(k))
        })
        .cloned()
        .collect();
    chunks.sort_by_key(|c| (c.message_start_time, c.chunk_start_offset));
    chunks
}

/// A message waiting in the indexed reader's merge heap, ordered by (log time, load order).
struct Pending(RawMcapMessage, u64);

impl PartialEq for Pending {
    fn eq(&self, o: &Self) -> bool {
        (self.0.log_time, self.1) == (o.0.log_time, o.1)
    }
}
impl Eq for Pending {}
impl PartialOrd for Pending {
    fn partial_cmp(&self, o: &Self) -> Option<std::cmp::Ordering> {
        Some(self.cmp(o))
    }
}
impl Ord for Pending {
    fn cmp(&self, o: &Self) -> std::cmp::Ordering {
        // reversed: BinaryHeap is a max-heap
        (o.0.log_time, o.1).cmp(&(self.0.log_time, self.1))
    }
}

/// Indexed reading: chunks chosen from the summary's chunk indexes (time range, channels),
/// loaded in message-start-time order and merged through a heap, so messages come out in
/// log-time order even when chunks overlap. Every record is validated before parsing.
struct Indexed {
    path: PathBuf,
    src: Source,
    /// Decompression buffer, reused from chunk to chunk.
    buf: Vec<u8>,
    chunks: Vec<mcap::records::ChunkIndex>,
    next_chunk: usize,
    heap: std::collections::BinaryHeap<Pending>,
    order: u64,
    chans: Vec<u16>,
    start: Option<u64>,
    end: Option<u64>,
    failed: bool,
}

impl Indexed {
    fn load_chunk(&mut self, ci: &mcap::records::ChunkIndex) -> Result<()> {
        let src = self.src.clone();
        let at = ci.chunk_start_offset;
        let place = Place::mcap(&self.path, at, Some(0x06));
        src.prefault(at, ci.chunk_length);
        let body = chunk_record(src.bytes(), ci, &place)?;
        let chunk = parse_chunk(&place, body)?;
        let mut buf = std::mem::take(&mut self.buf);
        let data = chunk.data(&place, &mut buf)?;
        let (chans, start, end) = (&self.chans, self.start, self.end);
        let (heap, order) = (&mut self.heap, &mut self.order);
        let r = walk_chunk(&self.path, at, data, |m| {
            if chans.contains(&m.channel_id)
                && start.is_none_or(|s| m.log_time >= s)
                && end.is_none_or(|e| m.log_time < e)
            {
                *order += 1;
                heap.push(Pending(
                    RawMcapMessage {
                        channel_id: m.channel_id,
                        sequence: m.sequence,
                        log_time: m.log_time,
                        publish_time: m.publish_time,
                        data: m.data.to_vec(),
                        record: RecordRef::Mcap {
                            offset: at,
                            opcode: Some(0x05),
                            in_chunk: Some(m.in_chunk),
                        },
                    },
                    *order,
                ));
            }
        });
        self.buf = buf;
        r
    }
}

/// The body of the Chunk record a chunk index points at, checked against the index.
fn chunk_record<'b>(
    bytes: &'b [u8],
    ci: &mcap::records::ChunkIndex,
    place: &Place,
) -> Result<&'b [u8]> {
    let at = ci.chunk_start_offset;
    let len = bytes.len() as u64;
    if ci.chunk_length < 9 || at.saturating_add(ci.chunk_length) > len {
        return Err(mcap_err(
            place.clone(),
            "chunk index points outside the file",
        ));
    }
    let rec = &bytes[at as usize..(at + ci.chunk_length) as usize];
    if rec[0] != 0x06 || le_u64(rec, 1) != ci.chunk_length - 9 {
        return Err(mcap_err(
            place.clone(),
            "chunk index does not point at a chunk record of its length",
        ));
    }
    Ok(&rec[9..])
}

impl Iterator for Indexed {
    type Item = Result<RawMcapMessage>;
    fn next(&mut self) -> Option<Self::Item> {
        if self.failed {
            return None;
        }
        while self.next_chunk < self.chunks.len()
            && self
                .heap
                .peek()
                .is_none_or(|p| self.chunks[self.next_chunk].message_start_time <= p.0.log_time)
        {
            let ci = self.chunks[self.next_chunk].clone();
            self.next_chunk += 1;
            if let Err(e) = self.load_chunk(&ci) {
                self.failed = true;
                return Some(Err(e));
            }
        }
        self.heap.pop().map(|p| Ok(p.0))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Fuzz finding (mcap_read, see FUZZING.md): a Schema record whose name length prefix is
    /// ~4 GB made `mcap::parse_record` reserve 4 GB. It is now rejected before parsing.
    #[test]
    fn huge_string_prefix_is_rejected_before_parsing() {
        let bytes = include_bytes!("../fuzz/regressions/mcap_read_oom_853f6686.mcap").to_vec();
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
        let bytes = include_bytes!("../fuzz/regressions/mcap_read_count_overflow_2ede7340.mcap");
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
        let bytes =
            include_bytes!("../fuzz/regressions/open_mcap_read_oom_summary_schema_d4bdf1ab.mcap");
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
        let bytes = include_bytes!("../fuzz/regressions/mcap_read_oom_map_key_3b7875a6.mcap");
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
