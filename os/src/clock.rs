//! `CLOCK_MONOTONIC` time in nanoseconds, absolute sleeps and timer slack: the few
//! syscalls a periodic loop needs.

/// Now on `CLOCK_MONOTONIC` [ns]. A vDSO call: no kernel entry.
pub fn now_ns() -> u64 {
    let ts = rustix::time::clock_gettime(rustix::time::ClockId::Monotonic);
    ts.tv_sec as u64 * 1_000_000_000 + ts.tv_nsec as u64
}

/// `t_ns` [ns] as whole seconds and the nanoseconds left.
pub(crate) fn split_ns(t_ns: u64) -> (i64, i64) {
    ((t_ns / 1_000_000_000) as i64, (t_ns % 1_000_000_000) as i64)
}

/// Sleeps until the absolute `CLOCK_MONOTONIC` time `t_ns` (no drift accumulates, unlike
/// relative sleeps). Returns early only on a signal, leaving the caller to check why.
pub fn sleep_until_ns(t_ns: u64) {
    let (tv_sec, tv_nsec) = split_ns(t_ns);
    let ts = rustix::time::Timespec { tv_sec, tv_nsec };
    let _ = rustix::thread::clock_nanosleep_absolute(rustix::time::ClockId::Monotonic, &ts);
}

/// Sets this thread's timer slack [ns]. The default 50 µs of SCHED_OTHER threads delays
/// every wake-up by that much (see `shared/NOTES-iceoryx2.md`); 1 ns removes it.
pub fn set_timer_slack_ns(slack_ns: u64) -> bool {
    rustix::thread::set_current_timer_slack(std::num::NonZeroU64::new(slack_ns)).is_ok()
}
