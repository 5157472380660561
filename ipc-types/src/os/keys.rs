//! The keys of the stack's processes (what they are for: `wire::auth`): a fresh one
//! from the kernel, and the one a child inherits from the supervisor that started it.

use wire::auth::{Key, KEY_FD_ENV};

/// A fresh random key (the kernel's `getrandom`).
pub fn new_key() -> std::io::Result<Key> {
    let mut k = [0u8; 16];
    let mut got = 0;
    while got < k.len() {
        // SAFETY: getrandom writes at most `len` bytes into the buffer given.
        let n = unsafe { libc::getrandom(k[got..].as_mut_ptr().cast(), k.len() - got, 0) };
        if n < 0 {
            let e = std::io::Error::last_os_error();
            if e.kind() != std::io::ErrorKind::Interrupted {
                return Err(e);
            }
        } else {
            got += n as usize;
        }
    }
    Ok(k)
}

/// Reads the key the supervisor handed this process (see [`KEY_FD_ENV`]) and closes the
/// descriptor. An error says what is missing: a stack process started by hand has none.
pub fn inherited_key() -> Result<Key, String> {
    let fd: i32 = std::env::var(KEY_FD_ENV)
        .ok()
        .and_then(|v| v.parse().ok())
        .ok_or_else(|| {
            format!("no {KEY_FD_ENV}: this process takes its key from the supervisor that starts it (`supervisor run`), not from the command line")
        })?;
    let mut k = [0u8; 16];
    let mut got = 0;
    while got < k.len() {
        // SAFETY: read(2) into the key's remaining bytes from the inherited descriptor.
        let n = unsafe { libc::read(fd, k[got..].as_mut_ptr().cast(), k.len() - got) };
        if n <= 0 {
            let e = std::io::Error::last_os_error();
            if n < 0 && e.kind() == std::io::ErrorKind::Interrupted {
                continue;
            }
            // SAFETY: closing the descriptor we were handed.
            unsafe { libc::close(fd) };
            return Err(format!(
                "reading the key from descriptor {fd} failed after {got} of 16 bytes ({e})"
            ));
        }
        got += n as usize;
    }
    // SAFETY: closing the descriptor we were handed; the key is read.
    unsafe { libc::close(fd) };
    Ok(k)
}

/// A fresh key ([`new_key`]); if the kernel cannot give random bytes (never seen), the
/// time and the process id, so that a key is never all zeros.
pub fn fresh_key() -> Key {
    new_key().unwrap_or_else(|_| {
        let t = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map(|d| d.as_nanos())
            .unwrap_or(1);
        ((t << 32) ^ std::process::id() as u128).to_le_bytes()
    })
}

#[cfg(test)]
mod tests {
    #[test]
    fn every_key_is_its_own_and_never_all_zeros() {
        let (a, b) = (super::fresh_key(), super::fresh_key());
        assert_ne!(a, b);
        assert_ne!(a, [0; 16]);
    }
}
