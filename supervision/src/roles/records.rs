//! What the roles record of a run: hand-overs, failovers, refused replacements and
//! the per-joint counters (`counters.json`).

use super::*;

/// A completed hand-over, for `counters.json`.
#[derive(Debug, Clone, Serialize)]
pub struct SwapRecord {
    /// Joint
    pub joint: usize,
    /// Why (scripted swap, restart, …)
    pub reason: String,
    /// Old and new law
    pub from_law: Option<LawId>,
    /// New law
    pub to_law: LawId,
    /// Old and new instance ids
    pub from_instance: Option<u64>,
    /// New instance id
    pub to_instance: u64,
    /// State at which the swap was requested
    pub requested_seq: u64,
    /// First state answered by the new controller
    pub active_from_seq: u64,
    /// Wall time from request to the new controller being in charge [ms]
    pub request_to_active_ms: f64,
    /// Largest |new controller's command − applied command| over the last answers of
    /// its warm-up (`gate::BUMP_WINDOW`) [V]
    pub warm_up_max_bump_v: f64,
    /// The bound it was vetted against [V]
    pub bump_bound_v: f64,
    /// The new controller was a warm spare (else a process started for the swap)
    pub from_spare: bool,
    /// It had not warmed up [`RAISE_UNWARMED_AFTER_PERIODS`] states after the request
    /// and was raised from the idle class
    pub raised_from_idle: bool,
    /// Request → the new controller's first answer as a shadow [ms]
    pub first_answer_ms: f64,
    /// Request → vetted (the switch scheduled, `SWITCH_LEAD` states ahead) [ms]
    pub vetted_ms: f64,
    /// Request → the retired controller out of the loop [ms]: its process gone, or
    /// (one that ran in a spare) back to being a spare, ready again; none while it
    /// runs, or when there was none
    pub old_gone_ms: Option<f64>,
}

/// A failover: the controller in charge died and its standby took over.
#[derive(Debug, Clone, Serialize)]
pub struct FailoverRecord {
    /// Joint
    pub joint: usize,
    /// The state at which its exit was seen
    pub at_seq: u64,
    /// The controller that died, and the standby now in charge
    pub died: String,
    /// (see `died`)
    pub promoted: String,
    /// The new standby (with `--restart`), and whether it was a warm spare
    pub new_standby: Option<String>,
    /// (see `new_standby`)
    pub new_standby_from_spare: bool,
    /// The exit seen → the new standby's first answer [ms]; none without one, or if
    /// it never answered
    pub new_standby_ready_ms: Option<f64>,
    /// When the exit was seen (for `new_standby_ready_ms`)
    #[serde(skip)]
    pub seen_at: Option<Instant>,
}

/// A replacement refused after its warm-up: it never touched the joint.
#[derive(Debug, Clone, Serialize)]
pub struct RefusedSwap {
    /// Joint
    pub joint: usize,
    /// The refused instance
    pub instance: u64,
    /// Why it was started (scripted swap, request, restart)
    pub reason: String,
    /// Why it was refused
    pub why: String,
}

/// Per-joint counters of roles and failover.
#[derive(Debug, Clone, Default, Serialize)]
pub struct RoleCounters {
    /// Completed swaps (scripted, requested, restarts)
    pub swaps: Vec<SwapRecord>,
    /// Replacements refused after their warm-up (commands beyond the limit, or not
    /// continuing the applied voltage)
    pub refused_swaps: Vec<RefusedSwap>,
    /// Periods in which a standby's answer replaced a missing one, per joint
    pub standby_substitutions: Vec<u64>,
    /// Standbys promoted after their controller died, per joint
    pub failovers: Vec<u64>,
    /// Periods a dead joint's last voltage was held, per joint
    pub held_periods: Vec<u64>,
    /// Periods a dead joint got the fallback, per joint
    pub fallback_periods: Vec<u64>,
    /// Controller processes that died while in charge, per joint
    pub controller_deaths: Vec<u64>,
    /// Controllers declared failed while their process still ran (no accepted answer for
    /// `hold_periods` periods in a row: hung, stopped, or answering only with commands
    /// the gate rejects), per joint; their process is killed
    pub liveness_failures: Vec<u64>,
    /// Standbys lost while not in charge (died, killed, or abandoned silent), per
    /// joint: each a loss of redundancy, a fault; the first [`MAX_STANDBY_RESPAWNS`]
    /// are replaced
    pub standby_losses: Vec<u64>,
    /// Failovers, each with its timing
    pub failover_records: Vec<FailoverRecord>,
    /// Warm spares started (at launch and after each use)
    pub spares_started: u64,
    /// Spares taken by a swap, a restart or a standby
    pub spares_used: u64,
    /// Controllers a swap retired back into spares (their processes and ports stay)
    pub spares_recycled: u64,
    /// Spares that exited before they were used (each a fault; the first
    /// [`MAX_SPARE_RESPAWNS`] are replaced)
    pub spare_losses: u64,
    /// Controllers a swap, restart or standby started as a process (no spare ready, or
    /// an `--exec` executable)
    pub started_without_spare: u64,
    /// Every decision, in order, as logged
    /// Events of severity fault or security (their [`Severity`], said where each is
    /// logged; never read from the wording)
    pub fault_events: u64,
    pub events: Vec<String>,
    /// The swaps the run asked for itself (scripted, restarts) that had not taken
    /// charge when it ended, one line each ([`Roles::unfinished_swaps`]): a fault
    pub unfinished_swaps: Vec<String>,
}

impl RoleCounters {
    /// The counters of a run of `n` joints, all zero.
    pub(super) fn of_joints(n: usize) -> Self {
        RoleCounters {
            standby_substitutions: vec![0; n],
            failovers: vec![0; n],
            held_periods: vec![0; n],
            fallback_periods: vec![0; n],
            controller_deaths: vec![0; n],
            liveness_failures: vec![0; n],
            standby_losses: vec![0; n],
            ..RoleCounters::default()
        }
    }
}
