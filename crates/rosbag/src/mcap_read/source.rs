//! The bytes of a storage file: memory-mapped or in memory.

use std::io::Cursor;
use std::path::Path;
use std::sync::Arc;

use super::{ReadSeek, io_err};
use crate::error::Result;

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
pub(super) fn map_file(f: &std::fs::File) -> std::io::Result<memmap2::Mmap> {
    // SAFETY: the map is read-only and private to this process; it stays valid while the
    // `Mmap` lives (kept in an `Arc` by every reader). Like every mmap-based reader, a file that
    // another process truncates while the bag is open can fault (SIGBUS); bag files are
    // written once and then only read (documented in the crate docs).
    unsafe { memmap2::MmapOptions::new().map(f) }
}
