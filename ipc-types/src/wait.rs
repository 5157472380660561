//! How a process waits for its next message ([`WakeMode`]): block on the writer's event,
//! spin for a budget then block, or busy-poll. One implementation for every process.
//!
//! A blocking wait with a deadline must end at that deadline, not several periods later.
//! iceoryx2 0.10's `Listener::timed_wait` cannot: it sets `SO_RCVTIMEO` on the event's
//! unix datagram socket, which the kernel rounds to scheduler ticks (7.7 ms late at p50
//! on this kind of machine, `shared/NOTES-iceoryx2.md`, "Timed waits"), and a timeout
//! under 1 µs truncates to `{0, 0}`, which `SO_RCVTIMEO` reads as "wait forever". So the
//! blocking wait here is `ppoll` on the listener's file descriptor with a nanosecond
//! timeout (an hrtimer: it ends within the machine's timer floor of the deadline), and
//! the notifications it finds are drained with the non-blocking `try_wait`. A deadline
//! that has passed never waits at all, so no wait here can block without bound.

use crate::config::{RunConfig, WakeMode};
use crate::os::clock::{now_ns, sleep_until_ns};
use crate::services::Svc;
use iceoryx2::port::listener::Listener;
use iceoryx2::prelude::FileDescriptorBased;
use std::time::Duration;

/// The longest single wait, so loops notice termination requests.
pub const MAX_WAIT: Duration = Duration::from_millis(100);

/// A process's way of waiting.
#[derive(Debug, Clone, Copy)]
pub struct Waiter {
    mode: WakeMode,
    spin_ns: u64,
}

/// Why [`wait_fd_until`] returned.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FdWait {
    /// The descriptor became readable.
    Readable,
    /// The deadline passed (or had passed when called).
    TimedOut,
    /// A signal interrupted the wait; the caller re-checks why.
    Interrupted,
}

/// Waits until `fd` is readable or the absolute `CLOCK_MONOTONIC` time `until_ns`
/// passes, with nanosecond resolution (`ppoll`). Returns at once if `until_ns` has
/// passed: the timeout is never zero-by-truncation, never "forever".
pub fn wait_fd_until(fd: i32, until_ns: u64) -> FdWait {
    let now = now_ns();
    if now >= until_ns {
        return FdWait::TimedOut;
    }
    let left = until_ns - now;
    let ts = libc::timespec {
        tv_sec: (left / 1_000_000_000) as libc::time_t,
        tv_nsec: (left % 1_000_000_000) as libc::c_long,
    };
    let mut pfd = libc::pollfd {
        fd,
        events: libc::POLLIN,
        revents: 0,
    };
    // SAFETY: one valid pollfd, a valid timespec, no signal mask change.
    let r = unsafe { libc::ppoll(&mut pfd, 1, &ts, std::ptr::null()) };
    match r {
        r if r > 0 => FdWait::Readable,
        0 => FdWait::TimedOut,
        _ => FdWait::Interrupted,
    }
}

impl Waiter {
    /// The waiter the configuration asks for.
    pub fn from_config(cfg: &RunConfig) -> Self {
        Waiter::new(cfg.wake, cfg.spin_budget_us)
    }

    /// A waiter of `mode` with a spin budget of `spin_budget_us` [µs].
    pub fn new(mode: WakeMode, spin_budget_us: u32) -> Self {
        Waiter {
            mode,
            spin_ns: spin_budget_us as u64 * 1000,
        }
    }

    /// The mode.
    pub fn mode(&self) -> WakeMode {
        self.mode
    }

    /// Whether writers must notify the reader's event (not when everyone polls: the
    /// notification would be a syscall nobody waits for).
    pub fn notifies(&self) -> bool {
        self.mode != WakeMode::Poll
    }

    /// Returns when `ready()` holds, when `until_ns` (absolute) passes, or after
    /// [`MAX_WAIT`]; it may also return early (a stale event, a signal), so callers
    /// re-check. A blocking wait ends within the machine's timer floor of `until_ns`.
    pub fn wait(&self, listener: &Listener<Svc>, ready: impl Fn() -> bool, until_ns: u64) {
        let start = now_ns();
        let end = until_ns.min(start.saturating_add(MAX_WAIT.as_nanos() as u64));
        match self.mode {
            WakeMode::Poll => {
                while !ready() && now_ns() < end {
                    std::hint::spin_loop();
                }
                return;
            }
            WakeMode::Spin => {
                let spin_end = end.min(start + self.spin_ns);
                while now_ns() < spin_end {
                    if ready() {
                        return;
                    }
                    std::hint::spin_loop();
                }
            }
            WakeMode::Blocking => {}
        }
        // Consume the notifications first, then look at the data, then sleep. The order
        // matters: iceoryx2's event keeps a "notified" flag in shared memory and a
        // notifier that finds it set sends no datagram, so a listener that slept on the
        // socket without clearing the flag could sleep through every later
        // notification (seen: a whole run woken only by timeouts). `try_wait` clears
        // the flag and empties the socket; any notification it consumed announced data
        // that `ready()` now sees; any later one sends a datagram that ends the `ppoll`.
        let _ = listener.try_wait(|_| {});
        if ready() {
            return;
        }
        // SAFETY: the descriptor belongs to `listener`, which outlives this call; it is
        // only polled, never closed or read here.
        let fd = unsafe { listener.file_descriptor().native_handle() };
        let _ = wait_fd_until(fd, end);
    }

    /// Sleeps until the absolute deadline `t_ns`: a timer sleep (blocking), a timer
    /// sleep to `spin budget` before it and a spin for the rest (spin), or a spin on the
    /// clock (poll).
    pub fn sleep_until(&self, t_ns: u64) {
        match self.mode {
            WakeMode::Blocking => sleep_until_ns(t_ns),
            WakeMode::Spin => {
                if t_ns > self.spin_ns {
                    sleep_until_ns(t_ns - self.spin_ns);
                }
                while now_ns() < t_ns {
                    std::hint::spin_loop();
                }
            }
            WakeMode::Poll => {
                while now_ns() < t_ns {
                    std::hint::spin_loop();
                }
            }
        }
    }
}

/// Median lateness [µs] of 200 waits of 300 µs that nothing ends early, each done by
/// `wait(until_ns)`: the test of "a timed wait ends near its deadline", judged over many
/// waits so one late wake-up on a loaded machine cannot fail it.
#[cfg(test)]
fn median_lateness_us(mut wait: impl FnMut(u64)) -> f64 {
    let mut late = Vec::new();
    for _ in 0..200 {
        let until = now_ns() + 300_000;
        wait(until);
        late.push(now_ns().saturating_sub(until));
    }
    late.sort_unstable();
    late[late.len() / 2] as f64 / 1000.0
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::io::Write as _;
    use std::os::fd::AsRawFd as _;

    #[test]
    fn a_passed_or_sub_microsecond_deadline_never_blocks() {
        // A pipe nobody writes to: a descriptor that never becomes readable.
        let (r, _w) = std::io::pipe().expect("pipe");
        let r = r.as_raw_fd();
        let t = now_ns();
        // Passed deadlines, and deadlines under 1 µs away (the SO_RCVTIMEO trap).
        assert_eq!(wait_fd_until(r, 0), FdWait::TimedOut);
        assert_eq!(wait_fd_until(r, t), FdWait::TimedOut);
        for _ in 0..1000 {
            let _ = wait_fd_until(r, now_ns() + 500);
        }
        // 1001 waits that each should end within µs; a single unbounded one would hang
        // the test. 2 s is a bound on "did not block", not a timing claim.
        assert!(now_ns() - t < 2_000_000_000);
    }

    #[test]
    fn a_timed_wait_without_notification_ends_near_its_deadline() {
        // The property that matters: the wait ends by its timeout, not by scheduler ticks
        // (iceoryx2's timed_wait: ~7.7 ms late), against a fraction of a 1 kHz period.
        let (r, _w) = std::io::pipe().expect("pipe");
        let median_us = median_lateness_us(|until| {
            assert_eq!(wait_fd_until(r.as_raw_fd(), until), FdWait::TimedOut);
        });
        assert!(
            median_us < 500.0,
            "median lateness {median_us:.0} µs: the wait does not end at its deadline"
        );
    }

    #[test]
    fn a_readable_descriptor_ends_the_wait() {
        let (r, mut w) = std::io::pipe().expect("pipe");
        w.write_all(&[1]).expect("writing to the pipe");
        assert_eq!(
            wait_fd_until(r.as_raw_fd(), now_ns() + 10_000_000_000),
            FdWait::Readable
        );
    }
}

#[cfg(test)]
mod listener_tests {
    use super::*;
    use crate::services::{self, Wake};

    #[test]
    fn the_waiter_ends_an_unnotified_wait_near_its_deadline_and_wakes_on_notify() {
        let run = format!("wait-test-{}", std::process::id());
        let node = services::node(&run, "waiter").expect("node");
        let ev = services::wake(&node, &run, Wake::Plant).expect("event service");
        let listener = ev.listener_builder().create().expect("listener");
        let notifier = ev.notifier_builder().create().expect("notifier");
        let waiter = Waiter::new(WakeMode::Blocking, 0);
        // Median lateness over many unnotified 300 µs waits, against a fraction of a
        // 1 kHz period (iceoryx2's own timed_wait: ~7 700 µs here).
        let median_us = median_lateness_us(|until| waiter.wait(&listener, || false, until));
        assert!(median_us < 500.0, "median lateness {median_us:.0} µs");
        // A notification sent while nobody waits is consumed by the next wait (its
        // data would be visible to `ready`), so that wait sleeps to its deadline...
        notifier.notify().expect("notify");
        let until = now_ns() + 2_000_000;
        waiter.wait(&listener, || false, until);
        assert!(now_ns() >= until, "a consumed notification ended the wait");
        // ... and notifications keep arriving after many have been consumed: each one
        // sent during a wait ends it (a listener that slept without clearing iceoryx2's
        // "notified" flag would sleep through all of them).
        let (go, go_rx) = std::sync::mpsc::channel::<bool>();
        let notifying = std::thread::spawn(move || {
            let node = services::node(&format!("{run}-n"), "notifier").expect("node");
            let ev = services::wake(&node, &run, Wake::Plant).expect("event service");
            let n = ev.notifier_builder().create().expect("notifier");
            while let Ok(true) = go_rx.recv() {
                std::thread::sleep(Duration::from_millis(1));
                n.notify().expect("notify");
            }
        });
        for _ in 0..20 {
            let t = now_ns();
            go.send(true).expect("notifier thread");
            waiter.wait(&listener, || false, t + 10_000_000_000);
            assert!(
                now_ns() - t < 5_000_000_000,
                "a notification during the wait did not end it"
            );
        }
        go.send(false).expect("notifier thread");
        notifying.join().expect("notifier thread");
    }
}
