//! The defaults of a run that are not the paper's (those are in [`crate::presets`]): the one
//! place they are written; `RunConfig::paper`, the `Default` impls and the command-line
//! flags all read them.

/// Control rate [Hz]
pub const RATE_HZ: u32 = 1000;
/// RK4 sub-steps per period at the default rate ([`substeps_for`] of [`RATE_HZ`])
pub const SUBSTEPS: u32 = 10;
/// The longest RK4 sub-step a run takes unless `--substeps` says otherwise [ns]:
/// 100 µs, 0.16 of the paper's motors' L/R (doubling the sub-steps at 1 kHz changes
/// the RMS figures by less than 1e-6 relative).
pub const MAX_SUBSTEP_NS: u64 = 100_000;

/// The default sub-steps at `rate_hz`: one per [`MAX_SUBSTEP_NS`] of the period, so
/// the plant's work per second does not grow with the rate (10 at 1 kHz, 1 at
/// 10 kHz, 1 000 at 10 Hz). A fixed 10 made `run --rate-hz 10000` spend ≈ 40 µs of
/// every 100 µs period in the plant's physics and miss 88–96 % of its periods.
pub const fn substeps_for(rate_hz: u32) -> u32 {
    let period_ns = 1_000_000_000 / if rate_hz == 0 { 1 } else { rate_hz as u64 };
    // At most 10 000 (1 Hz); 0 only above 1 GHz, where one sub-step is all there is.
    let n = period_ns.div_ceil(MAX_SUBSTEP_NS) as u32;
    if n == 0 {
        1
    } else {
        n
    }
}
const _: () = assert!(substeps_for(RATE_HZ) == SUBSTEPS);
/// Joints of the arm (the paper's two links)
pub const JOINTS: usize = 2;
/// Consecutive deadline misses before the plant's watchdog applies 0 V, and the
/// periods a dead controller's last voltage is held before the fallback, at the
/// paper's rate [periods]; at other rates [`watchdog_periods`] scales them to the
/// same time
pub const MISS_LIMIT: u32 = 20;
/// The deadline-miss fraction above which a realtime run ends "degraded" (exit
/// status 3) when `max_miss_fraction` is not set: about twice the worst pooled timer
/// floor `supervisor bench` measured on the development VM at 1–10 kHz (0.29 % of
/// periods late at 10 kHz on a noisy hour; 0.00–0.20 % at 1–2 kHz), so a run on a
/// sound box stays under it and one beside a CPU hog (0.96 % measured) does not
pub const MAX_MISS_FRACTION: f64 = 0.005;
/// The time the watchdogs' defaults stand for [s]: at 1 kHz the 20 periods above.
/// A count of periods alone shrinks with the rate: at 10 kHz 20 periods are 2 ms, and
/// this kind of host stalls one process for that long at times (a healthy controller
/// at 10 kHz was declared failed and killed after a 2-ms stall, measured)
pub const WATCHDOG_S: f64 = 0.020;
/// The default plant watchdog and hold at `rate_hz` [periods]: [`WATCHDOG_S`] of
/// periods, and never fewer than [`MISS_LIMIT`] (20 at 1 kHz and below, 200 at 10 kHz)
pub fn watchdog_periods(rate_hz: u32) -> u32 {
    ((WATCHDOG_S * rate_hz as f64).round() as u32).max(MISS_LIMIT)
}
/// Spin budget of `--wake spin` [µs]
pub const SPIN_BUDGET_US: u32 = 50;
/// Timer slack of every process [ns]
pub const TIMER_SLACK_NS: u64 = 1;
/// Nice value of the chain's processes when not under SCHED_FIFO (`rt.nice`): a
/// process the host starts meanwhile (a shell's fork, 50 `supervisor status`
/// clients) is placed on the idle-looking chain core and, at nice 0, delayed the
/// plant's wake-up by up to 28 ms (issue 36 #12: 60–85 misses in a 7-s run against
/// 6–9 at −10, alternated).
pub const CHAIN_NICE: i32 = -10;
/// Damping gain of the damping fallback [V·s/rad]
pub const DAMPING_V_S_PER_RAD: f64 = 10.0;
/// The clock of `supervisor run` and of a stack file that does not name one
/// (`RunConfig::paper` is lockstep: the in-process numbers)
pub const MODE: super::ClockMode = super::ClockMode::Realtime;
/// The reference of a run that names none (the paper's Section D)
pub const SCENARIO: super::Scenario = super::Scenario::Tracking;
/// The law of a joint that names none: law (24)
pub const LAW: super::LawKind = super::LawKind::Pbvc1;
/// How the processes wait for each other
pub const WAKE: super::WakeMode = super::WakeMode::Blocking;
/// Where the processes run (resolved by `RunConfig::placement`)
pub const PLACEMENT: super::Placement = super::Placement::Auto;
/// The lowest rate at which `placement = auto` splits the chain over two cores
/// ([`super::Placement::Split`]) [Hz]: measured better at 10 kHz (loop p50 32
/// against 48 µs, fewer misses), p50 better and misses alike at 5 kHz, worse at 1
/// and 2 kHz (an idle core's deeper sleep costs the cross-core wake-up).
pub const SPLIT_FROM_HZ: u32 = 5000;
/// The scheduling class of the chain (resolved at launch by
/// `RunConfig::resolve_scheduler`)
pub const SCHEDULER: super::Scheduler = super::Scheduler::Auto;
/// The SCHED_FIFO priority of the chain when none is given (the plant runs one
/// above): ros2_control's controller manager takes 50 where it may, and the
/// kernel's threaded interrupt handlers also run at 50, so a device's interrupt
/// thread is not starved by the loop.
pub const FIFO_PRIORITY: u8 = 50;
/// How deep the cores may sleep while a realtime run lasts (resolved at launch by
/// `RunConfig::resolve_idle_states`)
pub const IDLE_STATES: super::IdleStates = super::IdleStates::Auto;
/// What a joint gets once a dead controller's hold runs out
pub const FALLBACK: super::Fallback = super::Fallback::Zero;
