//! Futexes on shared memory: the wait and wake calls behind the run's doorbells
//! (`ipc_types::bells`) and the bench's wake floor (`ipc_types::wake_floor`).

use rustix::thread::futex;
use std::sync::atomic::AtomicU32;

/// Sleeps while `w` holds `seen`, until it is woken, a signal arrives, or the absolute
/// `CLOCK_MONOTONIC` time `until_ns` passes (an hrtimer: it ends within the machine's
/// timer floor of the deadline, unlike a socket's `SO_RCVTIMEO`). Returns at once if `w`
/// no longer holds `seen` (the kernel compares and queues atomically, so a wake-up
/// between the caller's read of `w` and this call is never lost). `w` must lie in a
/// shared mapping for another process's [`wake_all`] to reach it (so the futex is not
/// process-private).
pub fn wait_until(w: &AtomicU32, seen: u32, until_ns: u64) {
    let (tv_sec, tv_nsec) = super::clock::split_ns(until_ns);
    // FUTEX_WAIT_BITSET takes an absolute time, on CLOCK_MONOTONIC without
    // FUTEX_CLOCK_REALTIME; the match-any bitset makes it a plain wait.
    let _ = futex::wait_bitset(
        w,
        futex::Flags::empty(),
        seen,
        Some(futex::Timespec { tv_sec, tv_nsec }),
        MATCH_ANY,
    );
}

/// FUTEX_BITSET_MATCH_ANY.
const MATCH_ANY: std::num::NonZeroU32 = match std::num::NonZeroU32::new(u32::MAX) {
    Some(v) => v,
    None => unreachable!(),
};

/// Wakes every process sleeping on `w` in [`wait_until`].
pub fn wake_all(w: &AtomicU32) {
    let _ = futex::wake(w, futex::Flags::empty(), i32::MAX as u32);
}
