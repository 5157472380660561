//! Disk space held for the files written at the end of a run.

use super::*;

/// Disk space kept free for the files written at the end (`counters.json`,
/// `metrics.json`, the latency files): a file of this size made at the start and removed
/// just before they are written, so a disk that the trace fills still takes them.
pub const END_RESERVE_BYTES: u64 = 256 * 1024;

/// Space held for the end of the run (see [`END_RESERVE_BYTES`]).
pub struct Reserve {
    path: Option<std::path::PathBuf>,
}

impl Reserve {
    /// Takes `bytes` of `dir`'s disk in `.end-reserve` (allocated, not sparse), or a
    /// quarter, or a sixteenth of it when the disk has not that much; when not even that
    /// is free the message says so and the run goes on without it.
    pub fn take(dir: &Path, bytes: u64) -> (Reserve, Option<String>) {
        let path = dir.join(".end-reserve");
        let mut last = None;
        for size in [bytes, bytes / 4, bytes / 16] {
            let made = File::create(&path).and_then(|f| {
                rustix::fs::fallocate(&f, rustix::fs::FallocateFlags::empty(), 0, size)
                    .map_err(std::io::Error::from)
            });
            match made {
                Ok(()) if size == bytes => return (Reserve { path: Some(path) }, None),
                Ok(()) => {
                    return (
                        Reserve { path: Some(path) },
                        Some(format!(
                            "only {} of {} KiB could be kept free for the files of the end",
                            size / 1024,
                            bytes / 1024
                        )),
                    )
                }
                Err(e) => last = Some(e),
            }
        }
        let _ = std::fs::remove_file(&path);
        let e = last.map(|e| e.to_string()).unwrap_or_default();
        (
            Reserve { path: None },
            Some(format!(
                "no {} KiB could be kept free for the files of the end: {e}",
                bytes / 16 / 1024
            )),
        )
    }

    /// Gives the space back (before the files of the end are written).
    pub fn release(&mut self) {
        if let Some(p) = self.path.take() {
            let _ = std::fs::remove_file(p);
        }
    }
}

impl Drop for Reserve {
    fn drop(&mut self) {
        self.release();
    }
}
