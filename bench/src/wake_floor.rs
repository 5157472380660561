//! What one wake-up between two processes costs on this machine: the floor under every
//! hop of the stack (issue 37). Two processes ping-pong through a futex in shared
//! memory ([`ipc_types::wake_floor::ping_pong`]) on the chain's core and in its
//! scheduling class; the one-way time is half of each round trip. It is
//! `../shared/tools/wake-floor.c futex` in Rust, measured in the same invocation as the
//! stack it is compared with.

use runtime::latency::Hop;

/// The floor's name in the table and bench.json.
pub const NAME: &str = "wake floor: futex one-way, two processes, one core";

/// `samples` round trips on `core` (if given) at SCHED_FIFO `rt_priority` (if given);
/// None if the child could not be started.
pub fn measure(samples: u64, core: Option<usize>, rt_priority: Option<u8>) -> Option<Hop> {
    crate::isolated(|| {
        crate::floors::like_the_plant_at(core, rt_priority);
        let mut hop = Hop::new(NAME);
        ipc_types::wake_floor::ping_pong(samples, rt_priority, |ns| hop.record(ns)).then_some(hop)
    })
}

#[cfg(test)]
mod tests {
    #[test]
    fn the_wake_floor_records_every_round_trip() {
        let hop = super::measure(200, None, None).expect("a forked child");
        assert_eq!(hop.hist.len(), 200);
        assert!(hop.hist.min() > 0, "a wake-up takes some time");
    }
}
