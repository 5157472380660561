//! The spare's ends of its pipes (the protocol: `wire::spare`): it says it is ready on
//! the descriptor in [`READY_FD_ENV`] and reads its [`Assignment`] from its standard input.

use wire::spare::{Assignment, MAX_ASSIGNMENT_BYTES, READY_FD_ENV};

/// The spare's side: says it is ready (one byte to the descriptor in [`READY_FD_ENV`]). `false` when the supervisor no longer listens (the run ended while
/// the spare started: it is not needed); an error if the descriptor is missing or the
/// write fails otherwise.
pub fn say_ready() -> Result<bool, String> {
    let fd: i32 = std::env::var(READY_FD_ENV)
        .ok()
        .and_then(|v| v.parse().ok())
        .ok_or_else(|| format!("no {READY_FD_ENV}: a spare is started by the supervisor"))?;
    // SAFETY: writing one byte from a static to the inherited descriptor (it stays
    // open: a recycled spare says it is ready again after each life).
    let n = unsafe { libc::write(fd, b"r".as_ptr().cast(), 1) };
    let err = std::io::Error::last_os_error();
    match n {
        1 => Ok(true),
        _ if err.raw_os_error() == Some(libc::EPIPE) => Ok(false),
        _ => Err(format!("telling the supervisor it is ready: {err}")),
    }
}

/// The spare's side: waits on its standard input for its assignment, in slices of
/// `slice_ms` so that `stop()` (a termination request) is seen. `None` at end of file or
/// when stopped: it was not needed.
pub fn wait_for_assignment(
    slice_ms: i32,
    stop: impl Fn() -> bool,
) -> Result<Option<Assignment>, String> {
    let mut buf = Vec::with_capacity(MAX_ASSIGNMENT_BYTES);
    let mut chunk = [0u8; 256];
    loop {
        if stop() {
            return Ok(None);
        }
        let mut pfd = libc::pollfd {
            fd: 0,
            events: libc::POLLIN,
            revents: 0,
        };
        // SAFETY: one valid pollfd.
        let r = unsafe { libc::poll(&mut pfd, 1, slice_ms) };
        if r < 0 {
            let e = std::io::Error::last_os_error();
            if e.kind() == std::io::ErrorKind::Interrupted {
                continue;
            }
            return Err(format!("waiting for an assignment: {e}"));
        }
        if r == 0 {
            continue;
        }
        // SAFETY: reading into a buffer of its length.
        let n = unsafe { libc::read(0, chunk.as_mut_ptr().cast(), chunk.len()) };
        if n < 0 {
            let e = std::io::Error::last_os_error();
            if e.kind() == std::io::ErrorKind::Interrupted {
                continue;
            }
            return Err(format!("reading an assignment: {e}"));
        }
        if n == 0 {
            return Ok(None);
        }
        buf.extend_from_slice(&chunk[..n as usize]);
        if let Some(end) = buf.iter().position(|&b| b == b'\n') {
            let line = String::from_utf8_lossy(&buf[..end]).into_owned();
            return Assignment::parse(&line).map(Some);
        }
        if buf.len() > MAX_ASSIGNMENT_BYTES {
            return Err(format!(
                "an assignment longer than {MAX_ASSIGNMENT_BYTES} bytes"
            ));
        }
    }
}
