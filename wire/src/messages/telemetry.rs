//! The run's live counters and latencies: supervisor → viewers (`top`, the bridge).

use edrm_config::MAX_JOINTS;
#[cfg(feature = "iceoryx2")]
use iceoryx2::prelude::ZeroCopySend;

/// Hops of a [`Telemetry`] snapshot: the plant's wake-up lateness and period, the
/// supervisor → plant hop, the loop, then per joint j (at `HOP_PER_JOINT + 3 j`): state →
/// controller, the controller's compute time, controller → supervisor.
pub const TELEMETRY_HOPS: usize = HOP_PER_JOINT + 3 * MAX_JOINTS;
/// Index of the first per-joint hop in [`Telemetry::hops`].
pub const HOP_PER_JOINT: usize = 4;

/// The name of hop `i` of a [`Telemetry`] snapshot (the names of `latency.json`).
pub fn hop_name(i: usize) -> String {
    match i {
        0 => "plant_wake_late".into(),
        1 => "plant_period".into(),
        2 => "supervisor_to_plant".into(),
        3 => "loop".into(),
        _ => {
            let j = (i - HOP_PER_JOINT) / 3;
            let what = [
                "state_to_controller",
                "controller_compute",
                "controller_to_supervisor",
            ][(i - HOP_PER_JOINT) % 3];
            format!("{what}[{j}]")
        }
    }
}

/// One hop's distribution over a window [ns] (all 0 when `count` is 0).
#[derive(Debug, Clone, Copy, Default, PartialEq, bytemuck::Pod, bytemuck::Zeroable)]
#[cfg_attr(
    feature = "iceoryx2",
    derive(ZeroCopySend),
    type_name("edrm::HopStats.v1")
)]
#[repr(C)]
pub struct HopStats {
    /// Samples in the window
    pub count: u64,
    /// Median [ns]
    pub p50_ns: u64,
    /// 99th percentile [ns]
    pub p99_ns: u64,
    /// Largest [ns]
    pub max_ns: u64,
}

/// Who drives one joint, in a [`Telemetry`] snapshot.
#[derive(Debug, Clone, Copy, Default, PartialEq, bytemuck::Pod, bytemuck::Zeroable)]
#[cfg_attr(
    feature = "iceoryx2",
    derive(ZeroCopySend),
    type_name("edrm::JointTelemetry.v2")
)]
#[repr(C)]
pub struct JointTelemetry {
    /// The controller in charge: instance id (0: none — the joint is held or on the
    /// fallback), law code ([`law_code`]), process id (0 if unknown)
    pub active_instance: u64,
    pub active_law: u32,
    pub active_pid: u32,
    /// Its shadow, if any: instance id (0: none), law code, process id, and kind
    /// ([`ShadowKind::code`]; 0: none)
    pub shadow_instance: u64,
    pub shadow_law: u32,
    pub shadow_pid: u32,
    pub shadow_kind: u32,
    pub _pad: u32,
    /// Commands accepted from the controller in charge
    pub accepted: u64,
    /// Periods forwarded without this joint's answer (its last value held)
    pub late_answers: u64,
    /// Commands the gate rejected, all reasons
    pub rejected: u64,
    /// Samples the supervisor clamped to ±v_max
    pub clamped: u64,
    /// Controller deaths in charge, liveness failures, standby promotions
    pub deaths: u64,
    pub liveness_failures: u64,
    pub failovers: u64,
    /// The laws' names, NUL-padded UTF-8 (an external law is known only by its name):
    /// the controller in charge's, and its shadow's ([`law_name_of`])
    pub active_law_name: [u8; edrm_config::config::MAX_LAW_NAME],
    pub shadow_law_name: [u8; edrm_config::config::MAX_LAW_NAME],
}

/// What a joint's shadow is ([`JointTelemetry::shadow_kind`] on the wire; 0 = none).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ShadowKind {
    /// A hot standby
    Standby,
    /// A replacement warming up for a swap
    Replacement,
}

impl ShadowKind {
    /// Its wire code.
    pub const fn code(self) -> u32 {
        match self {
            ShadowKind::Standby => 1,
            ShadowKind::Replacement => 2,
        }
    }

    /// The kind of wire code `c` (`None` for 0, no shadow, or an unknown code).
    pub const fn from_code(c: u32) -> Option<ShadowKind> {
        match c {
            1 => Some(ShadowKind::Standby),
            2 => Some(ShadowKind::Replacement),
            _ => None,
        }
    }

    /// Its name in views and recordings.
    pub const fn name(self) -> &'static str {
        match self {
            ShadowKind::Standby => "standby",
            ShadowKind::Replacement => "replacement",
        }
    }
}

/// The last swap done, in a [`Telemetry`] snapshot (`done` = 0: none yet).
#[derive(Debug, Clone, Copy, Default, PartialEq, bytemuck::Pod, bytemuck::Zeroable)]
#[cfg_attr(
    feature = "iceoryx2",
    derive(ZeroCopySend),
    type_name("edrm::SwapTelemetry.v3")
)]
#[repr(C)]
pub struct SwapTelemetry {
    pub done: u32,
    pub joint: u32,
    /// Law codes (0: unknown)
    pub from_law: u32,
    pub to_law: u32,
    /// 1 when the new controller was a warm spare (else a process started for it)
    pub from_spare: u32,
    /// (keeps the layout free of padding)
    pub reserved: u32,
    /// Requested at this state; the new controller in charge from this state
    pub requested_seq: u64,
    pub active_from_seq: u64,
    /// Wall time from the request to the new controller in charge [ms]
    pub request_to_active_ms: f64,
    /// Largest |new command − applied| over the end of its warm-up [V]
    pub warm_up_max_bump_v: f64,
    /// Request → its first answer as a shadow, → vetted [ms]
    pub first_answer_ms: f64,
    pub vetted_ms: f64,
    /// The laws' names ([`law_name_of`])
    pub from_law_name: [u8; edrm_config::config::MAX_LAW_NAME],
    pub to_law_name: [u8; edrm_config::config::MAX_LAW_NAME],
}

/// What a running stack looks like, published by the supervisor's record writer (off
/// the loop) a few times a second on `edrm/<run>/telemetry` (history 1): a viewer that
/// opens the service gets the latest at once. Fixed size, so a bridge can republish it
/// as it is.
#[derive(Debug, Clone, Copy, bytemuck::Pod, bytemuck::Zeroable)]
#[cfg_attr(
    feature = "iceoryx2",
    derive(ZeroCopySend),
    type_name("edrm::Telemetry.v3")
)]
#[repr(C)]
pub struct Telemetry {
    /// Snapshot number (from 0, +1 each)
    pub seq: u64,
    /// Since the supervisor's start [ns]
    pub uptime_ns: u64,
    /// 1 realtime, 2 lockstep
    pub mode: u32,
    pub joints: u32,
    /// Warm spares ready, and waiting in all
    pub spares_ready: u32,
    pub spares: u32,
    pub rate_hz: f64,
    pub periods_planned: u64,
    pub periods_recorded: u64,
    /// Periods in which the plant held its input (a deadline miss)
    pub deadline_misses: u64,
    /// Runs of consecutive misses, and the longest [periods]
    pub miss_bursts: u64,
    pub longest_miss_burst: u64,
    pub late_commands: u64,
    pub lost_states: u64,
    pub rejected_commands: u64,
    pub swaps: u64,
    pub refused_swaps: u64,
    /// Events so far (the events service carries their text)
    pub events: u64,
    /// Hop samples the telemetry could not take (its ring was full); the run's own
    /// histograms (`latency.json`) have every sample
    pub samples_dropped: u64,
    /// Whole seconds closed so far: `last_second` is the window numbered so
    pub windows: u64,
    /// When the record writer published it [ns, CLOCK_MONOTONIC] (for the end-to-end
    /// latency of a viewer on the same host)
    pub publish_ns: u64,
    /// Per hop (see [`hop_name`]): over the last whole second, and since the start
    pub last_second: [HopStats; TELEMETRY_HOPS],
    pub since_start: [HopStats; TELEMETRY_HOPS],
    pub joint: [JointTelemetry; MAX_JOINTS],
    pub last_swap: SwapTelemetry,
}

/// [`Telemetry::mode`]: the clock mode's wire code.
pub const fn mode_code(m: edrm_config::config::ClockMode) -> u32 {
    match m {
        edrm_config::config::ClockMode::Realtime => 1,
        edrm_config::config::ClockMode::Lockstep => 2,
    }
}

/// The clock mode of [`Telemetry::mode`] code `c`, if it is one.
pub const fn mode_from_code(c: u32) -> Option<edrm_config::config::ClockMode> {
    match c {
        1 => Some(edrm_config::config::ClockMode::Realtime),
        2 => Some(edrm_config::config::ClockMode::Lockstep),
        _ => None,
    }
}
