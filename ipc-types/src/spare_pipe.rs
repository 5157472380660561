//! The spare's ends of its pipes (the protocol: `wire::spare`): it says it is ready on
//! the descriptor in [`READY_FD_ENV`] and reads its [`Assignment`] from its standard input.

use wire::spare::{Assignment, MAX_ASSIGNMENT_BYTES, READY_FD_ENV};

/// The spare's side: says it is ready (one byte to the descriptor in [`READY_FD_ENV`]). `false` when the supervisor no longer listens (the run ended while
/// the spare started: it is not needed); an error if the descriptor is missing or the
/// write fails otherwise.
pub fn say_ready() -> Result<bool, String> {
    // Taken over once; a recycled spare says it is ready again after each life.
    static READY: std::sync::OnceLock<Result<std::os::fd::OwnedFd, String>> =
        std::sync::OnceLock::new();
    let ready = READY
        .get_or_init(|| {
            edrm_os::fds::take_inherited(READY_FD_ENV, "a spare is started by the supervisor")
        })
        .as_ref()
        .map_err(Clone::clone)?;
    match rustix::io::write(ready, b"r") {
        Ok(1) => Ok(true),
        Err(rustix::io::Errno::PIPE) => Ok(false),
        Ok(n) => Err(format!(
            "telling the supervisor it is ready: wrote {n} bytes of 1"
        )),
        Err(e) => Err(format!(
            "telling the supervisor it is ready: {}",
            std::io::Error::from(e)
        )),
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
        let stdin = std::io::stdin();
        let mut fds = [rustix::event::PollFd::new(
            &stdin,
            rustix::event::PollFlags::IN,
        )];
        match rustix::event::poll(&mut fds, slice_ms) {
            Ok(0) | Err(rustix::io::Errno::INTR) => continue,
            Ok(_) => {}
            Err(e) => {
                return Err(format!(
                    "waiting for an assignment: {}",
                    std::io::Error::from(e)
                ))
            }
        }
        let n = match rustix::io::read(&stdin, &mut chunk) {
            Ok(n) => n,
            Err(rustix::io::Errno::INTR) => continue,
            Err(e) => {
                return Err(format!(
                    "reading an assignment: {}",
                    std::io::Error::from(e)
                ))
            }
        };
        if n == 0 {
            return Ok(None);
        }
        buf.extend_from_slice(&chunk[..n]);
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
