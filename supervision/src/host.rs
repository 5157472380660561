//! What the decision machine needs from the world it runs in, handed to it once by its
//! shell (`runtime::stack`): the machine reads no clock, draws no randomness, prints
//! nothing and asks the OS nothing of its own, so its tests drive it with a host of
//! their own ([`Host::quiet`]) and no process, socket or OS.

use std::time::Instant;
use wire::auth::Key;
use wire::messages::{EventTags, Severity};

/// The machine's clock, keys, stderr and the one OS fact it asks.
#[derive(Clone, Copy)]
pub struct Host {
    /// The monotonic clock (what the swaps' and failovers' milliseconds are read on)
    pub now: fn() -> Instant,
    /// A fresh key for a new controller (its commands' tags: `wire::auth`)
    pub new_key: fn() -> Key,
    /// Says an event as it is declared (the stack: `supervisor: TEXT` on stderr)
    pub say: fn(Severity, &str),
    /// Whether a shadow that warms up in the idle class may be raised from it (the
    /// stack: `edrm_os::rt::can_leave_idle`)
    pub can_leave_idle: fn() -> bool,
}

impl std::fmt::Debug for Host {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("Host")
    }
}

/// Where the machine's events are streamed while the run lasts (the stack's writer:
/// `events.log` and the recording).
pub trait EventStream: Send {
    /// Hands one event over; never blocks (one that does not fit is counted).
    fn push(&mut self, severity: Severity, tags: EventTags, msg: &str);
    /// Events that did not fit.
    fn not_streamed(&self) -> u64;
}

impl Host {
    /// A host for tests: std's clock, keys from a counter (each its own, never zero),
    /// nothing said, shadows free to leave the idle class.
    pub fn quiet() -> Host {
        fn counted_key() -> Key {
            static NEXT: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(1);
            let n = NEXT.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
            let mut k = [0x5a; 16];
            k[..8].copy_from_slice(&n.to_le_bytes());
            k
        }
        Host {
            now: Instant::now,
            new_key: counted_key,
            say: |_, _| {},
            can_leave_idle: || true,
        }
    }
}
