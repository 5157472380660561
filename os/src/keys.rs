//! The keys of the stack's processes (what they are for: `wire::auth`): a fresh one
//! from the kernel, and the one a child inherits from the supervisor that started it.

use wire::auth::{Key, KEY_FD_ENV};

/// A fresh random key (the kernel's `getrandom`).
pub fn new_key() -> std::io::Result<Key> {
    let mut k = [0u8; 16];
    let mut got = 0;
    while got < k.len() {
        match rustix::rand::getrandom(&mut k[got..], rustix::rand::GetRandomFlags::empty()) {
            Ok(n) => got += n,
            Err(rustix::io::Errno::INTR) => {}
            Err(e) => return Err(e.into()),
        }
    }
    Ok(k)
}

/// Reads the key the supervisor handed this process (see [`KEY_FD_ENV`]) and closes the
/// descriptor. An error says what is missing: a stack process started by hand has none.
pub fn inherited_key() -> Result<Key, String> {
    use std::io::Read as _;
    let mut pipe = std::fs::File::from(super::fds::take_inherited(
        KEY_FD_ENV,
        "this process takes its key from the supervisor that starts it (`supervisor run`), not from the command line",
    )?);
    let mut k = [0u8; 16];
    pipe.read_exact(&mut k)
        .map_err(|e| format!("reading the key from {KEY_FD_ENV} failed ({e})"))?;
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
