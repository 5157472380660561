//! What one wake-up between two processes costs on this machine: a ping-pong between
//! this process and a forked child through two futex words of a page of bells (the
//! bench's wake floor, issue 37; in C, `../shared/tools/wake-floor.c futex`).

use crate::bells::{Bells, Wake};
use rustix::thread::futex;
use std::sync::atomic::{AtomicU32, Ordering};

/// The ping-pong's wait: `wake-floor.c`'s plain FUTEX_WAIT without a timeout (no
/// hrtimer armed), so the floor is the wake-up's alone.
fn wait(w: &AtomicU32, seen: u32) {
    let _ = futex::wait(w, futex::Flags::empty(), seen, None);
}

/// `samples` round trips with a forked child that inherits this thread's CPU mask and
/// runs at SCHED_FIFO `rt_priority` if given (the stack's own SCHED_FIFO resets on
/// fork); `record` gets each one-way time (half the round trip) [ns]. The two futex
/// words are two bells of a page of their own ([`Bells`]: a cache line apart, shared
/// with the child across the fork, removed at the end). False if the page or the child
/// could not be made.
pub fn ping_pong(samples: u64, rt_priority: Option<u8>, mut record: impl FnMut(u64)) -> bool {
    let Ok(page) = Bells::open(&format!("wake-floor-{}", std::process::id())) else {
        return false;
    };
    let (to_child, to_parent) = (
        page.bell(Wake::Controllers).word(),
        page.bell(Wake::Plant).word(),
    );
    to_child.store(0, Ordering::SeqCst);
    to_parent.store(0, Ordering::SeqCst);
    let n = samples.min(u32::MAX as u64 - 1) as u32;
    let child = |to_child: &AtomicU32, to_parent: &AtomicU32| {
        if let Some(prio) = rt_priority {
            let _ = edrm_os::rt::set_fifo(prio);
        }
        for i in 0..n {
            while to_child.load(Ordering::Acquire) == i {
                wait(to_child, i);
            }
            to_parent.store(i + 1, Ordering::Release);
            edrm_os::futex::wake_all(to_parent);
        }
    };
    // SAFETY: the forked child runs `child` alone — system calls and the shared
    // atomics, nothing that needs another thread of this process or its allocator — and
    // leaves with _exit, without the parent's destructors or handlers (the page's
    // removal is the parent's).
    let pid = unsafe {
        let pid = libc::fork();
        if pid == 0 {
            child(to_child, to_parent);
            libc::_exit(0);
        }
        pid
    };
    let forked = pid > 0;
    if forked {
        for i in 0..n {
            let t0 = edrm_os::clock::now_ns();
            to_child.store(i + 1, Ordering::Release);
            edrm_os::futex::wake_all(to_child);
            while to_parent.load(Ordering::Acquire) == i {
                wait(to_parent, i);
            }
            record((edrm_os::clock::now_ns() - t0) / 2);
        }
        let _ = rustix::process::waitpid(
            rustix::process::Pid::from_raw(pid),
            rustix::process::WaitOptions::empty(),
        );
    }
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
