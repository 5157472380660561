//! Futexes on shared memory: the wait and wake calls behind the run's doorbells
//! ([`crate::bells`]), and a ping-pong between this process and a forked child that
//! measures what one wake-up between two processes costs on this machine (the bench's
//! wake floor, issue 37; in C, `../shared/tools/wake-floor.c futex`).

use std::sync::atomic::{AtomicU32, Ordering};

/// The futex word of each direction, a cache line apart.
#[repr(C, align(64))]
struct Word(AtomicU32);

#[repr(C)]
struct Shared {
    to_child: Word,
    to_parent: Word,
}

/// Sleeps while `w` holds `seen`, until it is woken, a signal arrives, or the absolute
/// `CLOCK_MONOTONIC` time `until_ns` passes (an hrtimer: it ends within the machine's
/// timer floor of the deadline, unlike a socket's `SO_RCVTIMEO`). Returns at once if `w`
/// no longer holds `seen` (the kernel compares and queues atomically, so a wake-up
/// between the caller's read of `w` and this call is never lost). `w` must lie in a
/// shared mapping for another process's [`wake_all`] to reach it.
pub fn wait_until(w: &AtomicU32, seen: u32, until_ns: u64) {
    let ts = super::clock::timespec_of_ns(until_ns);
    // SAFETY: FUTEX_WAIT_BITSET on a valid, aligned u32 with an absolute monotonic
    // timeout (FUTEX_CLOCK_REALTIME unset) and the match-any bitset; it only reads `w`.
    unsafe {
        libc::syscall(
            libc::SYS_futex,
            w.as_ptr(),
            libc::FUTEX_WAIT_BITSET,
            seen,
            &ts as *const libc::timespec,
            std::ptr::null::<u32>(),
            libc::FUTEX_BITSET_MATCH_ANY,
        );
    }
}

/// Wakes every process sleeping on `w` in [`wait_until`].
pub fn wake_all(w: &AtomicU32) {
    // SAFETY: FUTEX_WAKE on a valid, aligned u32; it does not touch the word.
    unsafe {
        libc::syscall(libc::SYS_futex, w.as_ptr(), libc::FUTEX_WAKE, i32::MAX);
    }
}

/// The ping-pong's wait: `wake-floor.c`'s plain FUTEX_WAIT without a timeout (no
/// hrtimer armed), so the floor is the wake-up's alone.
fn wait(w: &AtomicU32, seen: u32) {
    // SAFETY: FUTEX_WAIT on a valid, aligned u32 of a shared mapping, without a
    // timeout: the peer always answers (the child ends with its loop).
    unsafe {
        libc::syscall(
            libc::SYS_futex,
            w.as_ptr(),
            libc::FUTEX_WAIT,
            seen,
            std::ptr::null::<libc::timespec>(),
        );
    }
}

/// `samples` round trips with a forked child that inherits this thread's CPU mask and
/// runs at SCHED_FIFO `rt_priority` if given (the stack's own SCHED_FIFO resets on
/// fork); `record` gets each one-way time (half the round trip) [ns]. False if the
/// shared page or the child could not be made.
pub fn ping_pong(samples: u64, rt_priority: Option<u8>, mut record: impl FnMut(u64)) -> bool {
    let len = std::mem::size_of::<Shared>();
    // SAFETY: a fresh anonymous shared mapping, zeroed by the kernel; unmapped below.
    let p = unsafe {
        libc::mmap(
            std::ptr::null_mut(),
            len,
            libc::PROT_READ | libc::PROT_WRITE,
            libc::MAP_SHARED | libc::MAP_ANONYMOUS,
            -1,
            0,
        )
    };
    if p == libc::MAP_FAILED {
        return false;
    }
    // SAFETY: the mapping is large enough, aligned to a page, and zeroed (two
    // AtomicU32 of 0); it outlives `sh` (unmapped at the end).
    let sh: &Shared = unsafe { &*(p as *const Shared) };
    let n = samples.min(u32::MAX as u64 - 1) as u32;
    // SAFETY: the child only makes system calls, touches the shared atomics and leaves
    // with _exit: nothing that needs another thread of this process or its allocator.
    let pid = unsafe { libc::fork() };
    if pid == 0 {
        if let Some(prio) = rt_priority {
            let param = libc::sched_param {
                sched_priority: prio as libc::c_int,
            };
            // SAFETY: a valid sched_param for this process.
            unsafe { libc::sched_setscheduler(0, libc::SCHED_FIFO, &param) };
        }
        for i in 0..n {
            while sh.to_child.0.load(Ordering::Acquire) == i {
                wait(&sh.to_child.0, i);
            }
            sh.to_parent.0.store(i + 1, Ordering::Release);
            wake_all(&sh.to_parent.0);
        }
        // SAFETY: ends the child without running the parent's destructors or handlers.
        unsafe { libc::_exit(0) };
    }
    let forked = pid > 0;
    if forked {
        for i in 0..n {
            let t0 = super::clock::now_ns();
            sh.to_child.0.store(i + 1, Ordering::Release);
            wake_all(&sh.to_child.0);
            while sh.to_parent.0.load(Ordering::Acquire) == i {
                wait(&sh.to_parent.0, i);
            }
            record((super::clock::now_ns() - t0) / 2);
        }
        let mut status = 0;
        // SAFETY: reaps the child forked above.
        unsafe { libc::waitpid(pid, &mut status, 0) };
    }
    // SAFETY: the mapping made above; the child has exited, `sh` is not used again.
    unsafe { libc::munmap(p, len) };
    forked
}

#[cfg(test)]
mod tests {
    #[test]
    fn every_round_trip_is_recorded_and_takes_time() {
        let mut t = Vec::new();
        assert!(super::ping_pong(200, None, |ns| t.push(ns)));
        assert_eq!(t.len(), 200);
        assert!(t.iter().all(|&ns| ns > 0 && ns < 10_000_000_000));
    }
}
