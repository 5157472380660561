//! Timeout overshoot of every wait primitive the stack has used: how late a wait with a
//! deadline returns when nothing ends it early. A loop that waits "for the message or
//! the deadline" oversleeps by this much every time the message is late.

use edrm_config::config::WakeMode;
use edrm_os::clock::{now_ns, sleep_until_ns};
use iceoryx2::prelude::ServiceName;
use ipc_types::bells::{Bells, Wake};
use ipc_types::services::{self, IpcError};
use ipc_types::wait::Waiter;
use runtime::latency::Hop;
use std::time::Duration;

/// The timeout of every measured wait [ns]: 30 % of a 1 kHz period.
pub const TIMEOUT_NS: u64 = 300_000;

/// One hop per primitive: lateness past the deadline of `waits` unnotified waits.
pub fn measure(run_id: &str, waits: u64) -> anyhow::Result<Vec<Hop>> {
    let node = services::node(run_id, "bench-timeouts")?;
    // iceoryx2's own event, for its timed wait (the stack no longer waits on one).
    let name = services::service_name(run_id, "bench/timeouts");
    let ev = node
        .service_builder(&ServiceName::new(&name).map_err(|e| IpcError::new(&name, e))?)
        .event()
        .open_or_create()
        .map_err(|e| IpcError::new(format!("opening {name}"), e))?;
    let bells = Bells::open(run_id)?;
    let listener = ev
        .listener_builder()
        .create()
        .map_err(|e| IpcError::new("bench timeout listener", e))?;
    let mut sleep = Hop::new("timeout overshoot: clock_nanosleep (plant's timer)");
    let mut waiter = Hop::new("timeout overshoot: stack waiter (futex on the bell)");
    let mut iox = Hop::new("timeout overshoot: iceoryx2 Listener::timed_wait");
    let w = Waiter::new(WakeMode::Blocking, 0);
    // Alternate the primitives so a drift of the host hits all three alike.
    for _ in 0..waits {
        let until = now_ns() + TIMEOUT_NS;
        sleep_until_ns(until);
        sleep.record(now_ns().saturating_sub(until));

        let until = now_ns() + TIMEOUT_NS;
        w.wait(bells.bell(Wake::Plant), || false, until);
        waiter.record(now_ns().saturating_sub(until));

        let until = now_ns() + TIMEOUT_NS;
        let _ = listener.timed_wait(|_| {}, Duration::from_nanos(TIMEOUT_NS));
        iox.record(now_ns().saturating_sub(until));
    }
    Ok(vec![sleep, waiter, iox])
}
