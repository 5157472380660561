//! What each process of the stack needs from the operating system, in one place, over
//! std and rustix (the raw calls that have no safe form are few, each with its
//! `SAFETY:` argument: `tests/tests/hygiene.rs` counts them):
//!
//! - [`clock`]: monotonic time [ns] and absolute sleeps.
//! - [`signals`]: termination requests as a flag the loops poll.
//! - [`rt`]: real-time set-up (pinning, SCHED_FIFO, mlockall, timer slack) and placement.
//! - [`alloc`]: the counting allocator behind "the loop allocates nothing".
//! - [`log`]: stderr and stdout lines that never panic ([`crate::say!`], [`crate::tell!`]).
//! - [`host`]: what a diagnosis of the machine reads by system call (limits, user, sizes).
//! - [`capture`]: a short-lived helper command run with bounded time and output.
//! - [`futex`]: the wait and wake on shared memory behind the run's doorbells.
//! - [`idle`]: the CPU-latency request that keeps idle cores from halting.
//! - [`keys`]: a fresh key, and the one a child inherits (`wire::auth`'s tags use them).
//! - [`fs`]: what the stack asks of the file system (is this an executable).
//! - [`fds`]: the descriptors a parent hands its child by number.

pub mod alloc;
pub mod capture;
pub mod clock;
pub mod fds;
pub mod fs;
pub mod futex;
pub mod host;
pub mod idle;
pub mod keys;
pub mod log;
pub mod rt;
pub mod signals;

/// Re-exported for the logging macros ([`say!`], [`alarm!`], [`detail!`]).
pub use tracing;
