//! How a process waits for its next message ([`WakeMode`]): sleep on its bell, spin for
//! a budget then sleep, or busy-poll. One implementation for every process.
//!
//! A blocking wait with a deadline must end at that deadline, not several periods later
//! (iceoryx2 0.10's `Listener::timed_wait` sets `SO_RCVTIMEO`, which the kernel rounds to
//! scheduler ticks: 7.7 ms late at p50 here, `shared/NOTES-iceoryx2.md`, "Timed waits").
//! The bell's sleep is a futex wait with an absolute deadline, an hrtimer: it ends within
//! the machine's timer floor of the deadline ([`crate::bells`]). A deadline that has
//! passed never waits at all, so no wait here can block without bound.

use crate::bells::Bell;
use edrm_config::config::{ClockMode, RunConfig, WakeMode};
use edrm_os::clock::{now_ns, sleep_until_ns};
use std::time::Duration;

/// The longest single wait, so loops notice termination requests.
pub const MAX_WAIT: Duration = Duration::from_millis(100);

/// A process's way of waiting.
#[derive(Debug, Clone, Copy)]
pub struct Waiter {
    mode: WakeMode,
    spin_ns: u64,
    /// A poller gives its core away on each turn of its spin (`sched_yield`): in
    /// lockstep, where the chain's processes may outnumber the cores (a realtime poll
    /// has a core per process, [`edrm_os::rt::check_poll_cores`]). Without it four
    /// pollers on two cores took turns by the scheduler's slices: a 1 000-period
    /// lockstep run took 8.4 s against 0.17 s blocking.
    yields: bool,
}

impl Waiter {
    /// The waiter the configuration asks for.
    pub fn from_config(cfg: &RunConfig) -> Self {
        Waiter {
            yields: cfg.mode == ClockMode::Lockstep,
            ..Waiter::new(cfg.wake, cfg.spin_budget_us)
        }
    }

    /// A waiter of `mode` with a spin budget of `spin_budget_us` [µs].
    pub fn new(mode: WakeMode, spin_budget_us: u32) -> Self {
        Waiter {
            mode,
            spin_ns: spin_budget_us as u64 * 1000,
            yields: false,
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
    /// [`MAX_WAIT`]; it may also return early (a ring whose data was taken, a signal),
    /// so callers re-check. A blocking wait ends within the machine's timer floor of
    /// `until_ns`.
    pub fn wait(&self, bell: &Bell, ready: impl Fn() -> bool, until_ns: u64) {
        let start = now_ns();
        let end = until_ns.min(start.saturating_add(MAX_WAIT.as_nanos() as u64));
        match self.mode {
            WakeMode::Poll => {
                while !ready() && now_ns() < end {
                    if self.yields {
                        std::thread::yield_now();
                    } else {
                        std::hint::spin_loop();
                    }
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
        if now_ns() < end {
            bell.sleep_until(ready, end);
        }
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
    use crate::bells::{Bells, Wake};

    #[test]
    fn the_waiter_ends_an_unrung_wait_near_its_deadline_and_wakes_on_a_ring() {
        let run = format!("wait-test-{}", std::process::id());
        let bells = std::sync::Arc::new(Bells::open(&run).expect("bells"));
        let bell = bells.bell(Wake::Plant);
        let waiter = Waiter::new(WakeMode::Blocking, 0);
        // Median lateness over many unrung 300 µs waits, against a fraction of a 1 kHz
        // period (iceoryx2's own timed_wait: ~7 700 µs here).
        let median_us = median_lateness_us(|until| waiter.wait(bell, || false, until));
        assert!(median_us < 500.0, "median lateness {median_us:.0} µs");
        // A passed deadline never sleeps, however far the 100 ms cap.
        let t = now_ns();
        for _ in 0..1000 {
            waiter.wait(bell, || false, 0);
            waiter.wait(bell, || false, now_ns() + 500);
        }
        assert!(now_ns() - t < 2_000_000_000, "a passed deadline blocked");
        // A ring sent while nobody waits changes nothing for the next wait, whose data
        // is not there: it sleeps to its deadline...
        bells.ring(Wake::Plant);
        let until = now_ns() + 2_000_000;
        waiter.wait(bell, || false, until);
        assert!(now_ns() >= until, "a stale ring ended the wait");
        // ... and each ring during a wait ends it.
        let (go, go_rx) = std::sync::mpsc::channel::<bool>();
        let ringer = {
            let bells = bells.clone();
            std::thread::spawn(move || {
                while let Ok(true) = go_rx.recv() {
                    std::thread::sleep(Duration::from_millis(1));
                    bells.ring(Wake::Plant);
                }
            })
        };
        for _ in 0..20 {
            let t = now_ns();
            go.send(true).expect("ringer thread");
            waiter.wait(bell, || false, t + 10_000_000_000);
            assert!(
                now_ns() - t < 5_000_000_000,
                "a ring during the wait did not end it"
            );
        }
        go.send(false).expect("ringer thread");
        ringer.join().expect("ringer thread");
    }
}
