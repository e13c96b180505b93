//! Summary-driven reading: chunks chosen by their indexes, merged into log-time order.

use std::ops::ControlFlow;
use std::path::PathBuf;

use super::chunk::le_u64;
use super::*;
use crate::error::{Place, RecordRef, Result};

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
pub(super) struct Entry {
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
pub(super) fn select_chunks(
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
pub(super) struct Pending(RawMcapMessage, u64);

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
pub(super) struct Indexed {
    pub(super) path: PathBuf,
    pub(super) src: Source,
    /// Decompression buffer, reused from chunk to chunk.
    pub(super) buf: Vec<u8>,
    pub(super) chunks: Vec<mcap::records::ChunkIndex>,
    pub(super) next_chunk: usize,
    pub(super) heap: std::collections::BinaryHeap<Pending>,
    pub(super) order: u64,
    pub(super) chans: Vec<u16>,
    pub(super) start: Option<u64>,
    pub(super) end: Option<u64>,
    pub(super) failed: bool,
}

impl Indexed {
    pub(super) fn load_chunk(&mut self, ci: &mcap::records::ChunkIndex) -> Result<()> {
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
pub(super) fn chunk_record<'b>(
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
