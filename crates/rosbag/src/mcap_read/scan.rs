//! Streaming record scan with exact byte offsets (files without a usable summary).

use std::collections::BTreeMap;
use std::io::{Read, Seek, SeekFrom};
use std::path::{Path, PathBuf};

use super::chunk::le_u32;
use super::*;
use crate::error::{Place, RecordRef, Result};

pub(super) enum ScanRec {
    Header(String),
    Schema(u16, SchemaRec),
    Channel(u16, u16, String, String, BTreeMap<String, String>),
    Message(RawMcapMessage),
    Metadata(String, BTreeMap<String, String>),
    Other,
}

/// Streaming record scanner with exact byte offsets; chunks are decompressed and flattened.
pub(super) struct Scanner {
    pub(super) path: PathBuf,
    pub(super) rd: Box<dyn ReadSeek>,
    pub(super) len: u64,
    pub(super) pos: u64,
    pub(super) chunk: Option<(u64, Vec<u8>, usize)>,
    pub(super) done: bool,
    pub(super) body: Vec<u8>,
    /// The file's bytes, for the data-section CRC.
    pub(super) src: Source,
}

pub(super) fn read_exact_at(rd: &mut dyn ReadSeek, buf: &mut [u8]) -> std::io::Result<()> {
    rd.read_exact(buf)
}

impl Scanner {
    pub(super) fn new(path: &Path, src: &Source) -> Result<Scanner> {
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
            src: src.clone(),
        })
    }

    pub(super) fn place(&self, offset: u64, opcode: Option<u8>) -> Place {
        Place::mcap(&self.path, offset, opcode)
    }

    pub(super) fn parse(op: u8, body: &[u8], place: &Place) -> Result<ScanRec> {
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

    pub(super) fn decompress(place: &Place, body: &[u8]) -> Result<Vec<u8>> {
        let c = parse_chunk(place, body)?;
        let mut out = Vec::new();
        let data = c.data(place, &mut out)?;
        Ok(data.to_vec())
    }

    /// The next record, or None after the footer.
    pub(super) fn next_rec(&mut self) -> Result<Option<ScanRec>> {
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
            let wanted = matches!(op, 0x01..=0x06 | 0x0C | 0x0F);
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
                0x0F => {
                    // DataEnd: its CRC covers every byte from the magic up to this record
                    // (zero: not computed). Checked only here, where the data section has
                    // been scanned anyway; the indexed path relies on chunk and summary CRCs.
                    let stored = le_u32(&body, 0);
                    if body.len() < 4 {
                        return Err(mcap_err(place, "DataEnd record shorter than 4 bytes"));
                    }
                    if stored != 0 {
                        let crc = crc32fast::hash(&self.src.bytes()[..at as usize]);
                        if crc != stored {
                            return Err(mcap_err(
                                place,
                                format!(
                                    "data section CRC mismatch: computed {crc:#010x}, \
                                     DataEnd {stored:#010x}"
                                ),
                            ));
                        }
                    }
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
