//! Descriptors a parent hands its child by number across exec (the key pipe of
//! `wire::auth`, a spare's readiness pipe of `wire::spare`): the one place a number from
//! the environment becomes an owned descriptor.

use std::os::fd::{FromRawFd as _, OwnedFd, RawFd};

/// Takes over the descriptor whose number the variable `env` holds, once per process:
/// a second take of the same number is refused, so it has one owner. An error says
/// what is missing (`no ENV: why`: a stack process started by hand has no such
/// variable) or that the number names no open descriptor.
pub fn take_inherited(env: &str, why: &str) -> Result<OwnedFd, String> {
    static TAKEN: std::sync::Mutex<Vec<RawFd>> = std::sync::Mutex::new(Vec::new());
    let fd: RawFd = std::env::var(env)
        .ok()
        .and_then(|v| v.parse().ok())
        .filter(|&fd| fd > 2)
        .ok_or_else(|| format!("no {env}: {why}"))?;
    let mut taken = TAKEN.lock().unwrap_or_else(|p| p.into_inner());
    if taken.contains(&fd) {
        return Err(format!("descriptor {fd} of {env} was taken over already"));
    }
    // SAFETY: the parent that set `env` handed this process descriptor `fd` (never
    // stdin/out/err) for this use alone; it is owned from here, once ([`TAKEN`] under
    // its lock), and checked to be open just below.
    let owned = unsafe { OwnedFd::from_raw_fd(fd) };
    if let Err(e) = rustix::io::fcntl_getfd(&owned) {
        // Not open: nothing to close (closing it would be a double close).
        std::mem::forget(owned);
        return Err(format!(
            "descriptor {fd} of {env} is not open ({})",
            std::io::Error::from(e)
        ));
    }
    taken.push(fd);
    Ok(owned)
}

#[cfg(test)]
mod tests {
    use super::take_inherited;

    #[test]
    fn a_missing_or_closed_descriptor_is_refused_with_its_variable() {
        let e = take_inherited("EDRM_TEST_FD_NEVER_SET", "why").unwrap_err();
        assert_eq!(e, "no EDRM_TEST_FD_NEVER_SET: why");
    }
}
