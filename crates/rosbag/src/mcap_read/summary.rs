//! The summary section: validated before mcap's summary reader, then judged usable or not.

use std::io::{Read, Seek, SeekFrom};
use std::path::Path;

use mcap::sans_io::{SummaryReadEvent, SummaryReader};

use super::chunk::{le_u32, le_u64};
use super::*;
use crate::error::{Place, Result};

/// Walk the summary section (from the footer's `summary_start`) and validate every record, so
/// that mcap's summary reader only sees well-formed length prefixes.
pub(super) fn validate_summary(path: &Path, rd: &mut dyn ReadSeek, len: u64) -> Result<()> {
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

pub(super) fn read_summary(path: &Path, src: &Source) -> Result<Option<mcap::Summary>> {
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

pub(super) fn summary_usable(s: &mcap::Summary, len: u64) -> bool {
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

/// Check the footer's `summary_crc` (CRC-32 of the summary section through the footer's
/// `summary_offset_start` field) when it is non-zero (zero means "not computed" in the MCAP
/// spec). A mismatch is an error, not a fall-back to a scan: the file is corrupt. A footer
/// that cannot be located is left to [`validate_summary`] and the scanner to report.
pub(super) fn check_summary_crc(path: &Path, bytes: &[u8]) -> Result<()> {
    let len = bytes.len();
    if len < 8 + 37 {
        return Ok(());
    }
    let footer_at = len - 8 - 29;
    let f = &bytes[footer_at..footer_at + 29];
    if f[0] != 0x02 || le_u64(f, 1) != 20 {
        return Ok(());
    }
    let summary_start = le_u64(f, 9);
    let stored = le_u32(f, 25);
    if stored == 0 {
        return Ok(());
    }
    // no summary section: the CRC covers the footer fields alone
    let from = if summary_start == 0 {
        footer_at as u64
    } else {
        summary_start
    };
    if from < 8 || from > footer_at as u64 {
        return Ok(()); // reported by validate_summary
    }
    let crc = crc32fast::hash(&bytes[from as usize..footer_at + 25]);
    if crc != stored {
        return Err(mcap_err(
            Place::mcap(path, footer_at as u64, Some(0x02)),
            format!("summary CRC mismatch: computed {crc:#010x}, footer {stored:#010x}"),
        ));
    }
    Ok(())
}
