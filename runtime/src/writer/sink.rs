//! One appended file of the writer (`trace.csv`, `events.log`): lines formatted into a
//! buffer, handed to the kernel in chunks, a failed write reported once and counted.

use super::*;

/// One appended file: formatted lines wait in `buf` until written.
pub(super) struct Sink {
    pub(super) name: &'static str,
    pub(super) file: File,
    pub(super) buf: String,
    pub(super) lines_in_buf: u64,
    /// Bytes of whole lines on disk
    pub(super) on_disk: u64,
    pub(super) lines_written: u64,
    pub(super) lines_lost: u64,
    pub(super) failed: Option<String>,
    pub(super) last_write: Instant,
}

impl Sink {
    pub(super) fn create(dir: &Path, name: &'static str) -> std::io::Result<Sink> {
        Ok(Sink {
            name,
            file: File::create(dir.join(name))?,
            buf: String::with_capacity(CHUNK_BYTES + 4096),
            lines_in_buf: 0,
            on_disk: 0,
            lines_written: 0,
            lines_lost: 0,
            failed: None,
            last_write: Instant::now(),
        })
    }

    pub(super) fn due(&self) -> bool {
        !self.buf.is_empty()
            && (self.buf.len() >= CHUNK_BYTES || self.last_write.elapsed() >= FLUSH_INTERVAL)
    }

    /// Writes the buffer; on an error keeps the whole lines that made it, reports once.
    pub(super) fn flush(&mut self) {
        self.last_write = Instant::now();
        if self.buf.is_empty() {
            return;
        }
        if self.failed.is_some() {
            self.lines_lost += self.lines_in_buf;
            self.buf.clear();
            self.lines_in_buf = 0;
            return;
        }
        let bytes = self.buf.as_bytes();
        let mut off = 0;
        let mut error = None;
        while off < bytes.len() {
            match self.file.write(&bytes[off..]) {
                Ok(0) => {
                    error = Some("the file accepts no more bytes".to_string());
                    break;
                }
                Ok(n) => off += n,
                Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
                Err(e) => {
                    error = Some(e.to_string());
                    break;
                }
            }
        }
        match error {
            None => {
                self.on_disk += bytes.len() as u64;
                self.lines_written += self.lines_in_buf;
            }
            Some(e) => {
                // Keep whole lines only: cut a partly written one off.
                let keep = bytes[..off]
                    .iter()
                    .rposition(|&b| b == b'\n')
                    .map_or(0, |i| i + 1);
                let kept = bytes[..keep].iter().filter(|&&b| b == b'\n').count() as u64;
                let _ = self.file.set_len(self.on_disk + keep as u64);
                self.on_disk += keep as u64;
                self.lines_written += kept;
                self.lines_lost += self.lines_in_buf - kept;
                let msg = format!(
                    "{} stopped after {} lines ({} bytes): {e}",
                    self.name, self.lines_written, self.on_disk
                );
                edrm_os::alarm!(
                    "supervisor: recording degraded: {msg}; the run goes on, later lines of {} are not recorded",
                    self.name
                );
                self.failed = Some(msg);
            }
        }
        self.buf.clear();
        self.lines_in_buf = 0;
    }
}
