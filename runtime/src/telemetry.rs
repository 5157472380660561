//! The live view of a run, built off the loop.
//!
//! The loop hands every hop sample it records into its own histograms to the record
//! writer thread as well ([`Tap`]: a copy into a wait-free ring reserved before the
//! loop starts; a full ring drops the sample and counts it). The writer keeps its own
//! histograms of them ([`Aggregator`]: since the start, and per whole second) and, with
//! each counter snapshot the loop sends ([`Progress`], ten a second), makes a
//! [`Telemetry`] message that it publishes on `edrm/<run>/telemetry`. So percentiles
//! are computed on the writer's thread, never the loop's, and a viewer that opens or
//! closes the service touches only the writer's publisher.

use crate::latency::{HopId, MAX_NS};
use edrm_config::MAX_JOINTS;
use hdrhistogram::Histogram;
use std::time::{Duration, Instant};
use wire::messages::{HopStats, JointTelemetry, SwapTelemetry, Telemetry, TELEMETRY_HOPS};

/// The loop's counters at one moment (fixed size: copied through a ring).
#[derive(Debug, Clone, Copy, Default)]
pub struct Progress {
    /// Joints of the run (the per-joint arrays are meaningful up to it)
    pub joints: usize,
    /// Periods the run is configured for
    pub periods_planned: u64,
    /// Periods completed (the applied input known)
    pub periods_recorded: u64,
    /// Periods in which the plant held its input
    pub deadline_misses: u64,
    /// Commands the plant read after their deadline
    pub late_commands: u64,
    /// States the supervisor never received
    pub lost_states: u64,
    /// States published while the plant's watchdog applied 0 V
    pub watchdog_fault_states: u64,
    /// Commands the gate rejected, all reasons
    pub rejected_commands: u64,
    /// Inputs the plant's own guard clamped, refused
    pub plant_guard: (u64, u64),
    /// Per joint: samples clamped to `v_max`
    pub clamped_samples: [u64; MAX_JOINTS],
    /// Per joint: controller deaths in charge
    pub controller_deaths: [u64; MAX_JOINTS],
    /// Per joint: controllers declared failed while running
    pub liveness_failures: [u64; MAX_JOINTS],
    /// Per joint: standby promotions
    pub failovers: [u64; MAX_JOINTS],
    /// Per joint: periods held without a controller
    pub held_periods: [u64; MAX_JOINTS],
    /// Per joint: periods on the fallback
    pub fallback_periods: [u64; MAX_JOINTS],
    /// Swaps completed
    pub swaps: u64,
    /// The clock mode's code ([`wire::messages::mode_code`])
    pub mode: u32,
    /// The loop's rate [Hz]
    pub rate_hz: f64,
    /// Runs of consecutive misses, and the longest [periods]
    pub miss_bursts: u64,
    pub longest_miss_burst: u64,
    /// Replacements refused
    pub refused_swaps: u64,
    /// Events so far
    pub events: u64,
    /// Hop samples the telemetry tap dropped
    pub samples_dropped: u64,
    /// Per joint: who drives it, and its counters
    pub roles: [JointTelemetry; MAX_JOINTS],
    /// The last swap done
    pub last_swap: SwapTelemetry,
    /// Warm spares ready, and waiting in all
    pub spares_ready: u32,
    pub spares: u32,
}

/// One hop sample on its way to the telemetry (hop index as in
/// [`wire::messages::hop_name`]).
#[derive(Debug, Clone, Copy, Default)]
pub struct Sample {
    /// Hop index
    pub hop: u16,
    /// Value [ns]
    pub ns: u64,
}

/// The loop's end of the hop samples.
pub struct Tap {
    tx: rtrb::Producer<Sample>,
    /// Samples the ring could not take (the writer starved)
    pub dropped: u64,
}

impl Tap {
    /// Hands a sample over (a copy into a reserved slot); counts it if the ring is full.
    pub fn push(&mut self, hop: HopId, ns: u64) {
        let s = Sample {
            hop: hop.index() as u16,
            ns,
        };
        if self.tx.push(s).is_err() {
            self.dropped += 1;
        }
    }
}

/// A tap and its reader, sized for a second of samples of `joints` joints at `rate_hz`
/// (the writer drains it every few tens of ms).
pub fn tap(joints: usize, rate_hz: f64) -> (Tap, rtrb::Consumer<Sample>) {
    let per_period = wire::messages::HOP_PER_JOINT + 3 * joints;
    let cap = ((rate_hz * per_period as f64) as usize).clamp(8192, 1 << 20);
    let (tx, rx) = rtrb::RingBuffer::new(cap);
    (Tap { tx, dropped: 0 }, rx)
}

/// How long one window of [`Telemetry::last_second`] lasts.
pub const WINDOW: Duration = Duration::from_secs(1);

/// The writer's histograms of the hop samples.
pub struct Aggregator {
    since_start: Vec<Histogram<u64>>,
    window: Vec<Histogram<u64>>,
    window_started: Instant,
    /// The last whole window's figures
    last_second: [HopStats; TELEMETRY_HOPS],
    started: Instant,
    seq: u64,
    windows: u64,
}

fn stats(h: &Histogram<u64>) -> HopStats {
    if h.is_empty() {
        return HopStats::default();
    }
    HopStats {
        count: h.len(),
        p50_ns: h.value_at_quantile(0.5),
        p99_ns: h.value_at_quantile(0.99),
        max_ns: h.max(),
    }
}

impl Aggregator {
    /// Empty histograms; `started` is the supervisor's start (uptimes count from it).
    pub fn new(started: Instant) -> Self {
        let new = || {
            (0..TELEMETRY_HOPS)
                .map(|_| Histogram::new_with_bounds(1, MAX_NS, 3).expect("valid bounds"))
                .collect::<Vec<_>>()
        };
        Aggregator {
            since_start: new(),
            window: new(),
            window_started: started,
            last_second: [HopStats::default(); TELEMETRY_HOPS],
            started,
            seq: 0,
            windows: 0,
        }
    }

    /// Takes one sample (an index out of range is ignored).
    pub fn take(&mut self, s: Sample) {
        let i = s.hop as usize;
        if i < TELEMETRY_HOPS {
            let ns = s.ns.max(1);
            self.since_start[i].saturating_record(ns);
            self.window[i].saturating_record(ns);
        }
    }

    /// Closes the window when a whole [`WINDOW`] has passed at `now`: its figures become
    /// the `last_second` of the next snapshots.
    pub fn tick(&mut self, now: Instant) {
        if now.saturating_duration_since(self.window_started) < WINDOW {
            return;
        }
        for (i, h) in self.window.iter_mut().enumerate() {
            self.last_second[i] = stats(h);
            h.reset();
        }
        self.window_started = now;
        self.windows += 1;
    }

    /// The snapshot of `p` with the hop figures so far.
    pub fn snapshot(&mut self, p: &Progress, now: Instant) -> Telemetry {
        let mut since_start = [HopStats::default(); TELEMETRY_HOPS];
        for (i, h) in self.since_start.iter().enumerate() {
            since_start[i] = stats(h);
        }
        let t = Telemetry {
            seq: self.seq,
            uptime_ns: now.saturating_duration_since(self.started).as_nanos() as u64,
            mode: p.mode,
            joints: p.joints.min(MAX_JOINTS) as u32,
            rate_hz: p.rate_hz,
            periods_planned: p.periods_planned,
            periods_recorded: p.periods_recorded,
            deadline_misses: p.deadline_misses,
            miss_bursts: p.miss_bursts,
            longest_miss_burst: p.longest_miss_burst,
            late_commands: p.late_commands,
            lost_states: p.lost_states,
            rejected_commands: p.rejected_commands,
            swaps: p.swaps,
            refused_swaps: p.refused_swaps,
            events: p.events,
            samples_dropped: p.samples_dropped,
            windows: self.windows,
            publish_ns: 0,
            last_second: self.last_second,
            since_start,
            joint: p.roles,
            last_swap: p.last_swap,
            spares_ready: p.spares_ready,
            spares: p.spares,
        };
        self.seq += 1;
        t
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_last_second_holds_one_whole_window_and_since_start_everything() {
        let t0 = Instant::now();
        let mut a = Aggregator::new(t0);
        let (mut tap, mut rx) = tap(2, 1000.0);
        for v in 1..=1000u64 {
            tap.push(HopId::Loop, v * 1000); // 1 µs … 1 ms
        }
        tap.push(HopId::Compute(1), 7_000);
        while let Ok(s) = rx.pop() {
            a.take(s);
        }
        let p = Progress::default();
        let before = a.snapshot(&p, t0);
        let loop_ = HopId::Loop.index();
        assert_eq!(before.last_second[loop_].count, 0, "no window closed yet");
        assert_eq!(before.since_start[loop_].count, 1000);
        let p99 = before.since_start[loop_].p99_ns as f64;
        assert!((p99 - 990_000.0).abs() <= 1000.0, "{p99}");
        assert_eq!(before.since_start[HopId::Compute(1).index()].count, 1);
        // A window closes: its figures stay until the next one closes, then go.
        a.tick(t0 + WINDOW + Duration::from_millis(1));
        let s = a.snapshot(&p, t0);
        assert_eq!(s.last_second[loop_].count, 1000);
        assert_eq!((before.windows, s.windows), (0, 1));
        assert_eq!(s.seq, before.seq + 1);
        a.take(Sample {
            hop: loop_ as u16,
            ns: 5,
        });
        a.tick(t0 + 2 * WINDOW + Duration::from_millis(2));
        let s = a.snapshot(&p, t0);
        assert_eq!(s.last_second[loop_].count, 1);
        assert_eq!(s.last_second[loop_].max_ns, 5);
        assert_eq!(s.since_start[loop_].count, 1001);
    }

    #[test]
    fn a_full_tap_counts_what_it_drops() {
        let (mut tap, _rx) = tap(1, 1.0);
        for _ in 0..8192 + 3 {
            tap.push(HopId::Period, 1);
        }
        assert_eq!(tap.dropped, 3);
    }
}
