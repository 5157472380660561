//! How a process waits for its next message ([`WakeMode`]): block on the writer's event,
//! spin for a budget then block, or busy-poll. One implementation for every process.

use crate::clock::{now_ns, sleep_until_ns};
use crate::config::{RunConfig, WakeMode};
use crate::services::Svc;
use iceoryx2::port::listener::Listener;
use std::time::Duration;

/// The longest single wait, so loops notice termination requests.
pub const MAX_WAIT: Duration = Duration::from_millis(100);

/// A process's way of waiting.
#[derive(Debug, Clone, Copy)]
pub struct Waiter {
    mode: WakeMode,
    spin_ns: u64,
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
    /// [`MAX_WAIT`]; it may also return early (a stale event), so callers re-check.
    pub fn wait(&self, listener: &Listener<Svc>, ready: impl Fn() -> bool, until_ns: u64) {
        let start = now_ns();
        let end = until_ns.min(start + MAX_WAIT.as_nanos() as u64);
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
        let now = now_ns();
        if now < end && !ready() {
            let _ = listener.timed_wait(|_| {}, Duration::from_nanos(end - now));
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
