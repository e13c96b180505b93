//! Chunk bodies: parse, decompress, check the CRC, walk the messages.

use super::*;
use crate::error::{Place, RecordRef, Result};

/// A Chunk record's body, borrowed: header fields and the (possibly compressed) records.
pub(crate) struct ChunkBody<'b> {
    uncompressed_size: u64,
    uncompressed_crc: u32,
    compression: &'b [u8],
    records: &'b [u8],
}

pub(super) fn le_u32(b: &[u8], at: usize) -> u32 {
    b.get(at..at + 4)
        .and_then(|s| s.try_into().ok())
        .map_or(0, u32::from_le_bytes)
}

pub(super) fn le_u64(b: &[u8], at: usize) -> u64 {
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
    pub(super) fn check(&self, place: &Place, out: &[u8]) -> Result<()> {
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
