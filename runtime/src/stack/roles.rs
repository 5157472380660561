//! Who controls each joint, and how that changes while the loop runs: scripted or
//! requested swaps, hot standbys, failover and restarts.
//!
//! Every change goes through the shadow mechanism. A new controller process starts as a
//! *shadow*: it computes every period from the same states, its commands are recorded by
//! the gate but not forwarded, and it aligns itself with the controller in charge (same
//! law: it imports the exported state; other law: back-calculation from the applied
//! voltage). Once it has answered `WARM_PERIODS` states in a row, the supervisor
//! publishes a roster naming it for state `s + 2` and switches the gate at that period
//! boundary; the old process is retired (SIGTERM) and its late answers are ignored. A
//! *standby* is a shadow that is never switched in on purpose: if the controller in
//! charge misses a state its answer is used for that period, and if the process is gone
//! the standby is promoted for good. Without a standby a dead joint holds its last
//! voltage for `hold_periods`, then gets the fallback; with `restart`, a replacement is
//! spawned and handed the joint back once warm.
//!
//! Spawning a process allocates and makes syscalls; it happens only on these events,
//! never in the per-period path.

use super::gate::{Gate, BUMP_WINDOW};
use super::spec::ControllerSpec;
use ipc_types::config::{Fallback, LawId, LawKind, RunConfig};
use ipc_types::messages::{EventKind, EventTags, Roster, Severity};
use ipc_types::status_report::{ControllerRole, DrivenBy};
use ipc_types::MAX_JOINTS;
use serde::Serialize;
use std::time::Instant;

/// The name tag of a requested or scripted replacement (`controller-J.rID`).
pub const REPLACEMENT_TAG: &str = "r";
/// The name tag of a standby (`controller-J.standbyID`).
pub const STANDBY_TAG: &str = "standby";

/// The reason of a swap asked for by `supervisor swap` (its client hears the outcome).
pub const REQUESTED: &str = "requested by `supervisor swap`";

/// States a shadow must answer in a row before it may take over.
pub const WARM_PERIODS: u64 = 10;
/// A replacement that has not answered [`WARM_PERIODS`] states in a row this many
/// states after its request is raised from the idle class it warms up in (as root,
/// shadows wait at SCHED_IDLE so as never to delay the chain: `rt::apply_as_shadow`):
/// on a box whose cores are busy, idle time never comes, and it would never warm up.
/// Measured under two CPU hogs (RELIABILITY.md, "Swaps on a busy box").
pub const RAISE_UNWARMED_AFTER_PERIODS: u64 = 200;
/// How many periods after the roster is published the switch takes effect.
pub const SWITCH_LEAD: u64 = 2;
// The configuration's check of scripted swaps counts on this much.
const _: () = assert!(WARM_PERIODS + SWITCH_LEAD <= ipc_types::config::MIN_SWAP_PERIODS);
/// Without `--swap-bump-v`, a replacement's commands over its warm-up may differ from
/// the applied ones by this many times the joint's largest period-to-period change so far
/// in its law's steady behaviour (`Gate::max_step`: held, fallback and substituted
/// periods and the step into them left out; a bumpless hand-over continues the applied
/// voltage within about one period's change).
pub const BUMP_FACTOR: f64 = 4.0;
/// … but never less than this fraction of the voltage limit (a joint at rest has no
/// change to measure the bound by).
pub const BUMP_FLOOR_OF_V_MAX: f64 = 0.01;
/// A warm replacement whose recent commands are still beyond the bump bound stays a
/// shadow (it may be converging after a transient) for at most this many consecutive
/// answers, then it is refused.
pub const MAX_WARM_PERIODS: u64 = 50 * WARM_PERIODS;

/// `msg`, or — with `EDRM_REWORD_EVENTS=1` in the environment (read once) — a text
/// that shares no word with any event's (`event N, reworded`): what a test sets to show
/// that the soak's checker, the verdict and `top` read an event's severity and tags,
/// never its wording.
fn reworded(msg: String, n: usize) -> String {
    static ON: std::sync::OnceLock<bool> = std::sync::OnceLock::new();
    if *ON.get_or_init(|| std::env::var_os("EDRM_REWORD_EVENTS").is_some_and(|v| v == "1")) {
        format!("event {n}, reworded")
    } else {
        msg
    }
}

/// What roles ask of the processes: carried out by the stack's `Children`, and by a
/// recording fake in the unit tests, so every transition is tested without a process.
pub trait Procs {
    /// Starts the controller `spec` describes.
    fn start_controller(&mut self, spec: &ControllerSpec) -> anyhow::Result<()>;
    /// Asks child `name` to stop (SIGTERM to its process group).
    fn terminate(&mut self, name: &str);
    /// Ends child `name` at once (SIGKILL to its process group).
    fn kill(&mut self, name: &str);
    /// Raises child `name`, a quiet shadow, from the idle class to the normal one
    /// (`ipc_types::os::rt::raise_from_idle`); why not, if it could not.
    fn raise(&mut self, name: &str) -> Result<(), String>;
    /// Lifts child `name`, a controller in charge, to the normal class at nice 0 if it
    /// runs quieter (`ipc_types::os::rt::lift_if_quiet`): whether it was lifted, or why
    /// it could not be.
    fn lift_if_quiet(&mut self, name: &str) -> Result<bool, String>;
    /// Starts the warm spare `spec` describes (`ControllerSpec::spare`); `background`
    /// while the loop runs (the start must not hold up the caller).
    fn start_spare(&mut self, spec: &ControllerSpec, background: bool) -> anyhow::Result<()>;
    /// Whether spare `name` has its ports open, or could not start.
    fn spare_ready(&mut self, name: &str) -> SpareState;
    /// Whether spare `name`, which said it was ready, cannot answer now: it is stopped
    /// (SIGSTOP, a debugger) or gone. Asked of the spare's process when a swap would
    /// take it, never assumed from its past readiness.
    fn spare_stopped(&mut self, name: &str) -> bool;
    /// Hands spare `spare` its assignment `line` (`ipc_types::spare::Assignment`): it
    /// becomes the controller `spec` names.
    fn assign_spare(
        &mut self,
        spare: &str,
        spec: &ControllerSpec,
        line: &str,
    ) -> anyhow::Result<()>;
    /// Retires controller `name`, which came from a spare, back into the spare `spare`
    /// (its process and ports stay; it is ready again once [`Self::spare_ready`] says
    /// so). An error if it cannot: the caller terminates it instead.
    fn recycle_spare(&mut self, name: &str, spare: &str) -> anyhow::Result<()>;
    /// The last line child `name`'s log ends with, if any: what an unexpected exit's
    /// event quotes (a spare that cannot open the run's ports says why there).
    fn last_words(&mut self, name: &str) -> Option<String>;
}

/// Where a warm spare is ([`Procs::spare_ready`]).
#[derive(Debug, Clone, PartialEq)]
pub enum SpareState {
    /// Starting: not yet taken
    Starting,
    /// Its ports are open: a swap may take it
    Ready,
    /// It could not start (why)
    Failed(String),
}

/// A warm spare of the run, waiting (see `ipc_types::spare`).
#[derive(Debug, Clone)]
struct SpareSlot {
    id: u64,
    name: String,
    /// The executable it runs; none: the stack's own controller
    exe: Option<std::path::PathBuf>,
    key: ipc_types::auth::Key,
    ready: bool,
    /// A recycled controller: the swap that retired it (its index in `counters.swaps`)
    /// and that swap's request time, for its `old_gone_ms` once it is ready again
    retired_by: Option<(usize, Instant)>,
}

/// The warm spares the run keeps of one executable.
#[derive(Debug, Clone)]
struct SparePool {
    /// The executable; none: the stack's own controller
    exe: Option<std::path::PathBuf>,
    /// How many
    wanted: usize,
    /// The law it runs; none: the built-in per-joint ones
    law: Option<LawId>,
}

/// How many spares that died unused are replaced within [`RESPAWN_WINDOW_S`]; one
/// more within it (a spare that keeps dying is a crash loop) and the run keeps none for
/// a pause of [`RESPAWN_WINDOW_S`], doubled at each crash loop up to
/// [`MAX_SPARE_PAUSE_WINDOWS`] windows, then starts them again (it used to keep none for
/// the rest of its life: issue 36 #7); meanwhile swaps start their processes.
pub const MAX_SPARE_RESPAWNS: u64 = 3;
/// The longest pause of the spares after a crash loop [windows of [`RESPAWN_WINDOW_S`]].
pub const MAX_SPARE_PAUSE_WINDOWS: u64 = 32;

/// The window of the crash-loop guards [s of states]: a fourth loss of a joint's
/// standby (or of a spare) within it ends the replacements; losses further apart are
/// replaced however many there are, as a run of days meets more than three transient
/// ones (systemd's `StartLimitBurst`/`StartLimitIntervalSec`, in states).
pub const RESPAWN_WINDOW_S: u64 = 10;

/// A crash-loop guard: the states of the last losses, and how many within how many
/// states it replaces.
#[derive(Debug, Clone)]
struct LossWindow {
    /// The states of the last `max + 1` losses, oldest first
    at: std::collections::VecDeque<u64>,
    /// Losses replaced within the window
    max: u64,
    /// [`RESPAWN_WINDOW_S`] in states
    window: u64,
}

impl LossWindow {
    fn new(max: u64, rate_hz: u32) -> Self {
        LossWindow {
            at: std::collections::VecDeque::new(),
            max,
            window: RESPAWN_WINDOW_S * rate_hz as u64,
        }
    }

    /// Notes a loss at state `seq`: how many fell within the window (this one
    /// included), and whether it is replaced (at most `max` of them).
    fn note(&mut self, seq: u64) -> (u64, bool) {
        self.at.push_back(seq);
        while self.at.len() as u64 > self.max + 1 {
            self.at.pop_front();
        }
        let n = self
            .at
            .iter()
            .filter(|&&s| seq.saturating_sub(s) < self.window)
            .count() as u64;
        (n, n <= self.max)
    }
}

/// One controller process.
#[derive(Debug, Clone)]
pub struct Instance {
    /// Instance id (unique in the run)
    pub id: u64,
    /// Its law
    pub law: LawId,
    /// Child name (log file stem)
    pub name: String,
    /// Its key (its commands' tags verify under it)
    pub key: ipc_types::auth::Key,
    /// Its executable, when not the default controller (`swap --exec`)
    pub exe: Option<std::path::PathBuf>,
    /// Its gain overrides (`swap --gains`)
    pub gains: Option<String>,
    /// It runs in a warm spare's process (which a retirement may recycle)
    pub in_spare: bool,
}

#[derive(Debug, Clone)]
enum ShadowPurpose {
    Replacement {
        requested_seq: u64,
        requested_at: Instant,
        reason: String,
        /// Taken from a warm spare (else started as a process)
        from_spare: bool,
        /// When its first answer came [ms after the request]
        first_answer_ms: Option<f64>,
        /// When it passed its vetting [ms after the request]
        vetted_ms: Option<f64>,
        /// Once it was due to be raised from the idle class
        /// ([`RAISE_UNWARMED_AFTER_PERIODS`]): whether it was (not where shadows never
        /// wait there, nor when the raise failed)
        raised: Option<bool>,
    },
    Standby,
}

#[derive(Debug, Clone)]
struct JointRoles {
    active: Option<Instance>,
    shadow: Option<(Instance, ShadowPurpose)>,
    /// The shadow's silence as housekeeping saw it ([`Roles::watch_shadow`])
    shadow_watch: ShadowWatch,
    /// A switch to the shadow scheduled for this state
    switch_at: Option<u64>,
    /// Consecutive periods without a controller in charge
    held: u64,
    /// Consecutive periods the controller in charge (instance `silent_of`) did not
    /// answer itself with an accepted command
    silent: u64,
    /// The instance `silent` counts for
    silent_of: u64,
    /// Consecutive periods it did not answer, fair or not (for the "answered again"
    /// event)
    unanswered: u64,
    /// The failover (index in `counters.failover_records`) whose new standby has not
    /// answered yet
    standby_record: Option<usize>,
    /// The instance in charge whose class [`Roles::lift_quiet_in_charge`] has seen to
    lifted_of: u64,
    /// The standby that had to stand in for the controller in charge (it missed a
    /// period), and the one whose class [`Roles::lift_standing_in`] has seen to
    stood_in_of: u64,
    standby_lifted_of: u64,
}

/// A joint's shadow as realtime housekeeping last saw it.
#[derive(Debug, Clone, Copy, Default)]
struct ShadowWatch {
    /// Its instance id (0: none)
    id: u64,
    /// It has answered once at least
    heard: bool,
    /// The longest silence since its last answer [states]
    peak_silent: u64,
}

impl JointRoles {
    /// The name of its shadow ("" when it has none).
    fn shadow_name(&self) -> String {
        self.shadow
            .as_ref()
            .map(|s| s.0.name.clone())
            .unwrap_or_default()
    }

    /// A joint whose controller in charge is `active`, with nothing else yet.
    fn with(active: Instance) -> Self {
        JointRoles {
            silent_of: active.id,
            active: Some(active),
            shadow: None,
            switch_at: None,
            held: 0,
            silent: 0,
            unanswered: 0,
            shadow_watch: ShadowWatch::default(),
            standby_record: None,
            lifted_of: 0,
            stood_in_of: 0,
            standby_lifted_of: 0,
        }
    }
}

/// Milliseconds since `t`.
fn ms_since(t: Instant) -> f64 {
    t.elapsed().as_secs_f64() * 1e3
}

/// Who drives a joint ([`Roles::joint_view`]).
pub struct JointView<'a> {
    /// The controller in charge: process name, instance id, law
    pub active: Option<(&'a str, u64, &'a LawId)>,
    /// Its shadow: process name, instance id, law, whether it is a standby
    pub shadow: Option<(&'a str, u64, &'a LawId, bool)>,
}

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

/// How many lost standbys of one joint are replaced within [`RESPAWN_WINDOW_S`]; one
/// more within it and the joint runs without one (a standby that keeps dying is a crash
/// loop, not redundancy).
pub const MAX_STANDBY_RESPAWNS: u64 = 3;

/// Periods a controller in charge (or a standby, in states) must have been silent for
/// its next answer to be an event ("answered again"): an outage, not one late wake-up.
pub const OUTAGE_NOTICE_PERIODS: u64 = 5;

/// A warm replacement's vetting.
enum Vetting {
    /// It may take over.
    Passed,
    /// It never may (why).
    Refused(String),
    /// Not yet (why): it stays a shadow up to [`MAX_WARM_PERIODS`].
    NotYet(String),
}

/// What [`Roles::active_died`] is told of a controller the liveness check declared
/// failed (its exit comes later, if at all).
const DECLARED_FAILED: &str = "was declared failed (its process group killed)";

/// The roles of a run.
pub struct Roles {
    joints: Vec<JointRoles>,
    next_id: u64,
    roster: Roster,
    retiring: Vec<Instance>,
    swaps_due: Vec<(u64, usize, LawId, Option<std::path::PathBuf>)>,
    fallback: Fallback,
    damping: f64,
    hold_periods: u64,
    restart: bool,
    /// `--standby`: every joint keeps a hot standby, also after a swap
    standby: bool,
    /// Joints whose standby must be started again (after a swap took it), at the next
    /// [`Roles::start_due_swaps`], once the period's command is out
    standby_due: Vec<bool>,
    /// The voltage limit [V]
    v_max_v: f64,
    /// `--swap-bump-v`
    bump_v: Option<f64>,
    /// Where events are streamed to disk while the run lasts
    events: Option<crate::writer::EventSink>,
    /// Warm spares waiting
    spares: Vec<SpareSlot>,
    /// What the run keeps of each executable (the stack's own controller first)
    pools: Vec<SparePool>,
    /// After a crash loop of spares: none is started before this state, and the next
    /// pause is this many windows
    spares_paused: (u64, u64),
    /// The crash-loop guards: the spares' losses, and each joint's standby losses
    spare_loss_window: LossWindow,
    standby_loss_windows: Vec<LossWindow>,
    /// Retired controllers a completed swap waits on (name, index in
    /// `counters.swaps`, its request time): `old_gone_ms` when they exit
    retiring_of_swap: Vec<(String, usize, Instant)>,
    /// Controllers retired in the gate whose processes are told at the next
    /// housekeeping ([`Self::start_due_swaps`], once the period's command is out: the
    /// retired process wakes on its core then, not while the chain works), with the
    /// swap that retired them (its index in `counters.swaps` and request time)
    retire_due: Vec<(Instance, Option<(usize, Instant)>)>,
    /// Controllers declared failed (out of charge at once, their process groups
    /// killed) whose exits have not been seen yet
    condemned: Vec<(String, usize)>,
    /// The counters
    pub counters: RoleCounters,
}

impl Roles {
    /// Roles with each joint's first controller in charge ([`ControllerSpec::first`], as
    /// the launch starts them).
    pub fn new(cfg: &RunConfig) -> Self {
        let n = cfg.joints();
        let mut roster = Roster {
            version: 1,
            from_seq: 0,
            active: [0; MAX_JOINTS],
            prev_active: [0; MAX_JOINTS],
            standby: [0; MAX_JOINTS],
            spares: [0; MAX_JOINTS],
        };
        // The centralised law (45) is one process (one key) for every joint.
        let central =
            (!cfg.voltage_input()).then(|| ControllerSpec::first(LawKind::Torque.into(), 0));
        let joints = (0..n)
            .map(|j| {
                let first = central
                    .clone()
                    .unwrap_or_else(|| ControllerSpec::first(cfg.law_of(j), j));
                let id = first.id;
                roster.active[j] = id;
                roster.prev_active[j] = id;
                JointRoles::with(Instance {
                    id,
                    law: cfg.law_of(j),
                    name: first.name,
                    key: first.key,
                    exe: cfg.joints[j].exec.clone(),
                    gains: cfg.joints[j].exec_gains.clone(),
                    in_spare: false,
                })
            })
            .collect();
        let mut swaps_due: Vec<(u64, usize, LawId, Option<std::path::PathBuf>)> = cfg
            .swaps
            .iter()
            .map(|s| {
                let at = (s.at_s * cfg.rate_hz as f64).round() as u64;
                (at, s.joint, s.law.clone(), s.exec.clone())
            })
            .collect();
        swaps_due.sort_by_key(|s| std::cmp::Reverse(s.0));
        Roles {
            joints,
            next_id: ControllerSpec::first_free_id(n),
            roster,
            retiring: Vec::new(),
            swaps_due,
            fallback: cfg.failover.fallback,
            damping: cfg.failover.damping_v_s_per_rad,
            hold_periods: cfg.hold_periods() as u64,
            restart: cfg.failover.restart,
            standby: cfg.failover.standby,
            standby_due: vec![false; n],
            v_max_v: cfg.v_max_v,
            bump_v: cfg.failover.swap_bump_v,
            events: None,
            spares: Vec::new(),
            pools: std::iter::once(SparePool {
                exe: None,
                wanted: cfg.spares(),
                law: None,
            })
            .chain(
                cfg.exec_spare_pools()
                    .into_iter()
                    .map(|(exe, law, wanted)| SparePool {
                        exe: Some(exe),
                        wanted,
                        law: Some(law),
                    }),
            )
            .collect(),
            spares_paused: (0, 1),
            spare_loss_window: LossWindow::new(MAX_SPARE_RESPAWNS, cfg.rate_hz),
            standby_loss_windows: vec![LossWindow::new(MAX_STANDBY_RESPAWNS, cfg.rate_hz); n],
            retiring_of_swap: Vec::new(),
            condemned: Vec::new(),
            retire_due: Vec::new(),
            counters: RoleCounters {
                standby_substitutions: vec![0; n],
                failovers: vec![0; n],
                held_periods: vec![0; n],
                fallback_periods: vec![0; n],
                controller_deaths: vec![0; n],
                liveness_failures: vec![0; n],
                standby_losses: vec![0; n],
                ..RoleCounters::default()
            },
        }
    }

    /// The roster to publish.
    pub fn roster(&self) -> Roster {
        self.roster
    }

    /// Brings the roster's standbys and ready spares up to date; whether they changed
    /// (a new version, for the loop to publish). Housekeeping asks it; it allocates
    /// nothing.
    pub fn refresh_roster(&mut self) -> bool {
        let mut standby = [0; MAX_JOINTS];
        for (slot, j) in standby.iter_mut().zip(&self.joints) {
            if let Some((inst, ShadowPurpose::Standby)) = &j.shadow {
                *slot = inst.id;
            }
        }
        let mut spares = [0; MAX_JOINTS];
        for (slot, s) in spares
            .iter_mut()
            .zip(self.spares.iter().filter(|s| s.ready))
        {
            *slot = s.id;
        }
        if standby == self.roster.standby && spares == self.roster.spares {
            return false;
        }
        self.roster.standby = standby;
        self.roster.spares = spares;
        self.roster.version += 1;
        true
    }

    /// Records an event (stderr, `events.log`, `counters.json`), the roles' own or one
    /// the loop noticed.
    pub(super) fn log(&mut self, severity: Severity, msg: String) {
        self.declare(severity, EventTags::default(), msg);
    }

    /// Logs `msg` with what it declares for a program (`tags`: the soak's checker reads
    /// these, never the wording). With `EDRM_REWORD_EVENTS=1` in the environment (a
    /// test's), the text is replaced by one that shares no word with it, so a test can
    /// show that nothing reads the wording.
    pub(super) fn declare(&mut self, severity: Severity, tags: EventTags, msg: String) {
        let msg = reworded(msg, self.counters.events.len());
        if severity == Severity::Info {
            ipc_types::say!("supervisor: {msg}");
        } else {
            ipc_types::alarm!("supervisor: {msg}");
        }
        if let Some(sink) = &mut self.events {
            sink.push(severity, tags, &msg);
        }
        if severity.is_fault() {
            self.counters.fault_events += 1;
        }
        self.counters.events.push(msg);
    }

    /// The first controllers as the launch starts them (one per joint; one for law
    /// (45)), with the keys the gate must know them by.
    pub fn first_specs(&self) -> Vec<ControllerSpec> {
        let mut specs: Vec<ControllerSpec> = Vec::new();
        for (j, jr) in self.joints.iter().enumerate() {
            if let Some(a) = &jr.active {
                if specs.iter().all(|s| s.id != a.id) {
                    let mut spec = ControllerSpec::first(a.law.clone(), j);
                    spec.key = a.key;
                    spec.exe = a.exe.clone();
                    spec.gains = a.gains.clone();
                    specs.push(spec);
                }
            }
        }
        specs
    }

    /// The key of instance `id` among the controllers in charge, if it is one.
    pub fn key_of_active(&self, joint: usize) -> Option<(u64, ipc_types::auth::Key)> {
        self.joints[joint].active.as_ref().map(|a| (a.id, a.key))
    }

    /// Streams every later event to `sink` as well (`events.log`).
    pub fn stream_events(&mut self, sink: crate::writer::EventSink) {
        self.events = Some(sink);
    }

    /// Events that did not fit in the stream's ring.
    pub fn events_not_streamed(&self) -> u64 {
        self.events.as_ref().map_or(0, |s| s.not_streamed)
    }

    /// A new shadow for `joint`: a warm spare when one is ready and the law is a
    /// built-in one the stack's controller runs, else a process started now. The
    /// second value says which.
    #[allow(clippy::too_many_arguments)]
    fn spawn(
        &mut self,
        procs: &mut dyn Procs,
        gate: &Gate,
        joint: usize,
        law: LawId,
        tag: &str,
        exe: Option<&std::path::Path>,
        gains: Option<&str>,
    ) -> anyhow::Result<(Instance, bool)> {
        if let Some(inst) = self.take_spare(procs, gate, joint, &law, tag, exe, gains) {
            return Ok((inst, true));
        }
        let id = self.next_id;
        self.next_id += 1;
        let mut spec = ControllerSpec::shadow(id, joint, law, tag);
        spec.exe = exe.map(|p| p.to_path_buf());
        spec.gains = gains.map(str::to_string);
        procs.start_controller(&spec)?;
        self.counters.started_without_spare += 1;
        Ok((
            Instance {
                id,
                law: spec.law,
                name: spec.name,
                key: spec.key,
                exe: spec.exe,
                gains: spec.gains,
                in_spare: false,
            },
            false,
        ))
    }

    /// A ready spare made the shadow `tag` of `joint` running `law` (see
    /// `ipc_types::spare`), if there is one and it can run that: a built-in per-joint
    /// law in the stack's own controller. It answers from the state the loop waits on
    /// next, as a process started now would.
    #[allow(clippy::too_many_arguments)]
    fn take_spare(
        &mut self,
        procs: &mut dyn Procs,
        gate: &Gate,
        joint: usize,
        law: &LawId,
        tag: &str,
        exe: Option<&std::path::Path>,
        gains: Option<&str>,
    ) -> Option<Instance> {
        // The stack's own controller runs the built-in per-joint laws; an executable's
        // spare runs that executable's law (its SDK refuses another).
        let runs = match exe {
            None => law.builtin().is_some_and(|k| k.is_voltage_law()),
            Some(e) => self
                .pool(Some(e))
                .is_some_and(|p| p.law.as_ref() == Some(law)),
        };
        if !runs {
            return None;
        }
        let slot = loop {
            let i = self
                .spares
                .iter()
                .position(|s| s.ready && s.exe.as_deref() == exe)?;
            let slot = self.spares.remove(i);
            if !procs.spare_stopped(&slot.name) {
                break slot;
            }
            // Its readiness was a byte it wrote earlier; it cannot answer now.
            procs.kill(&slot.name);
            self.spare_lost(
                &slot.name,
                "was stopped (SIGSTOP or a debugger) when a swap would take it: killed",
                gate.open_seq(),
            );
        };
        let mut spec = ControllerSpec::shadow(slot.id, joint, law.clone(), tag);
        spec.key = slot.key;
        spec.gains = gains.map(str::to_string);
        let from_seq = if gate.pending() {
            gate.open_seq()
        } else {
            gate.open_seq() + 1
        };
        let assignment = ipc_types::spare::Assignment {
            joint,
            law: law.clone(),
            gains: spec.gains.clone(),
            from_seq,
            instance_id: Some(slot.id),
        };
        let told = assignment
            .to_line()
            .map_err(anyhow::Error::msg)
            .and_then(|line| procs.assign_spare(&slot.name, &spec, &line));
        if let Err(e) = told {
            let tags = EventTags {
                joint: None,
                tags: vec![(EventKind::Retired, slot.name.clone())],
            };
            self.declare(Severity::Warning, tags, format!(
                "spare {} could not be assigned ({e:#}); it is retired and a process started instead",
                slot.name
            ));
            procs.terminate(&slot.name);
            return None;
        }
        self.counters.spares_used += 1;
        Some(Instance {
            id: slot.id,
            law: spec.law,
            name: spec.name,
            key: spec.key,
            exe: slot.exe,
            gains: spec.gains,
            in_spare: true,
        })
    }

    /// Starts warm spares up to the run's number (at launch, and after spares were
    /// used or lost; see [`Self::start_due_swaps`]). A spare that cannot start is a
    /// warning: swaps then start their processes.
    pub fn start_spares(&mut self, procs: &mut dyn Procs, background: bool) {
        for k in 0..self.pools.len() {
            let exe = self.pools[k].exe.clone();
            while self.count_of(exe.as_deref()) < self.pools[k].wanted {
                let id = self.next_id;
                self.next_id += 1;
                let spec = ControllerSpec::spare(id, exe.clone());
                if let Err(e) = procs.start_spare(&spec, background) {
                    self.log(Severity::Warning, format!(
                        "warning: spare {} could not start ({e:#}); swaps start their controllers as processes",
                        spec.name
                    ));
                    self.pools[k].wanted = self.count_of(exe.as_deref());
                    break;
                }
                self.counters.spares_started += 1;
                self.spares.push(SpareSlot {
                    id,
                    name: spec.name,
                    exe: exe.clone(),
                    key: spec.key,
                    ready: false,
                    retired_by: None,
                });
            }
        }
    }

    /// Keeps no spares of `exe` (`why`, an event): before [`Self::start_spares`].
    pub fn drop_spares_of(&mut self, exe: &std::path::Path, why: &str) {
        self.pools.retain(|p| p.exe.as_deref() != Some(exe));
        self.log(
            Severity::Warning,
            format!("warning: no warm spares of {}: {why}", exe.display()),
        );
    }

    /// Why the run cannot keep `count` warm spares of `exe` running `law`, if it cannot:
    /// its spares already run another law, or the spares of every pool would exceed
    /// `MAX_JOINTS` (each holds a slot of the command service).
    pub fn spares_refusal(
        &self,
        exe: &std::path::Path,
        law: &LawId,
        count: usize,
    ) -> Option<String> {
        let max = ipc_types::MAX_JOINTS;
        let others: usize = self
            .pools
            .iter()
            .filter(|p| p.exe.as_deref() != Some(exe))
            .map(|p| p.wanted)
            .sum();
        match self.pool(Some(exe)).and_then(|p| p.law.as_ref()) {
            Some(runs) if runs != law => Some(format!(
                "the run's spares of {} run law {}, not {}",
                exe.display(),
                runs.name(),
                law.name()
            )),
            _ if count == 0 => Some("--prepare 0: ask for at least one spare".into()),
            _ if others + count > max => Some(format!(
                "{count} spares of {} and the run's {others} others exceed the {max} warm spares a run keeps (each holds a slot of the command service)",
                exe.display()
            )),
            _ => None,
        }
    }

    /// Keeps at least `count` warm spares of `exe` running `law` (after
    /// [`Self::spares_refusal`]); the next housekeeping without a swap in progress
    /// starts them.
    pub fn keep_spares(&mut self, exe: &std::path::Path, law: &LawId, count: usize, why: &str) {
        match self
            .pools
            .iter_mut()
            .find(|p| p.exe.as_deref() == Some(exe))
        {
            Some(p) => p.wanted = p.wanted.max(count),
            None => self.pools.push(SparePool {
                exe: Some(exe.to_path_buf()),
                wanted: count,
                law: Some(law.clone()),
            }),
        }
        self.log(
            Severity::Info,
            format!(
                "keeping {} warm spares of {} (law {}): {why}",
                self.wanted_of(Some(exe)),
                exe.display(),
                law.name()
            ),
        );
    }

    /// The ready spares of `exe`.
    pub fn ready_spares_of(&self, exe: &std::path::Path) -> usize {
        self.spares
            .iter()
            .filter(|s| s.ready && s.exe.as_deref() == Some(exe))
            .count()
    }

    /// The spares of `exe` (none: the stack's own controller), ready or starting.
    fn count_of(&self, exe: Option<&std::path::Path>) -> usize {
        self.spares
            .iter()
            .filter(|s| s.exe.as_deref() == exe)
            .count()
    }

    /// The pool of `exe` (none: the stack's own controller), if the run keeps one.
    fn pool(&self, exe: Option<&std::path::Path>) -> Option<&SparePool> {
        self.pools.iter().find(|p| p.exe.as_deref() == exe)
    }

    /// How many spares of `exe` (none: the stack's own controller) the run keeps now
    /// (fewer than asked once they could not start).
    pub fn wanted_of(&self, exe: Option<&std::path::Path>) -> usize {
        self.pool(exe).map_or(0, |p| p.wanted)
    }

    /// Whether a pool lacks spares.
    fn spares_missing(&self) -> bool {
        self.pools
            .iter()
            .any(|p| self.count_of(p.exe.as_deref()) < p.wanted)
    }

    /// Takes `inst` (retired in the gate already) out of the run: back into a spare when
    /// it runs in one and the run wants one more (no process ends, none starts, and the
    /// loop's ports see no port leave or join); else SIGTERM, and it is `retiring` until
    /// it exits. The recycled spare's index in `spares`, if it was.
    fn retire_process(&mut self, procs: &mut dyn Procs, inst: Instance) -> Option<usize> {
        if inst.in_spare && self.count_of(inst.exe.as_deref()) < self.wanted_of(inst.exe.as_deref())
        {
            let id = self.next_id;
            let name = ControllerSpec::spare_name(id);
            match procs.recycle_spare(&inst.name, &name) {
                Ok(()) => {
                    self.next_id += 1;
                    self.counters.spares_recycled += 1;
                    self.log(
                        Severity::Info,
                        format!("{} goes back to being a spare, {name}", inst.name),
                    );
                    self.spares.push(SpareSlot {
                        id,
                        name,
                        exe: inst.exe.clone(),
                        key: inst.key,
                        ready: false,
                        retired_by: None,
                    });
                    return Some(self.spares.len() - 1);
                }
                Err(e) => self.log(
                    Severity::Warning,
                    format!(
                        "{} could not go back to being a spare ({e:#}); it ends",
                        inst.name
                    ),
                ),
            }
        }
        procs.terminate(&inst.name);
        self.retiring.push(inst);
        None
    }

    /// Tells the processes of the controllers retired since the last housekeeping
    /// ([`Self::retire_process`] each), and links each to its swap's record.
    fn tell_retired(&mut self, procs: &mut dyn Procs) {
        for (inst, swap) in std::mem::take(&mut self.retire_due) {
            let name = inst.name.clone();
            match (self.retire_process(procs, inst), swap) {
                (Some(k), Some(link)) => self.spares[k].retired_by = Some(link),
                (None, Some((i, at))) => self.retiring_of_swap.push((name, i, at)),
                _ => {}
            }
        }
    }

    /// Spare `name` is gone before it was used (`what` happened): a fault; replaced
    /// unless it is the fourth loss within [`RESPAWN_WINDOW_S`], then the run keeps none.
    fn spare_lost(&mut self, name: &str, what: &str, seq: u64) {
        self.counters.spare_losses += 1;
        let (n, replaced) = self.spare_loss_window.note(seq);
        let next = if replaced {
            format!("starting a new one ({n} of {MAX_SPARE_RESPAWNS} replacements within {RESPAWN_WINDOW_S} s)")
        } else {
            let windows = self.spares_paused.1;
            let states = windows * self.spare_loss_window.window;
            self.spares_paused = (seq + states, (windows * 2).min(MAX_SPARE_PAUSE_WINDOWS));
            format!("{n} were lost within {RESPAWN_WINDOW_S} s, a crash loop: the run keeps no spares until state {} ({} s; then it starts them again), swaps start their processes", seq + states, windows * RESPAWN_WINDOW_S)
        };
        self.log(
            Severity::Fault,
            format!("FAULT: spare {name} {what} at state {seq}; {next}"),
        );
    }

    /// The warm spares: name and whether it is ready.
    pub fn spares(&self) -> impl Iterator<Item = (&str, bool)> {
        self.spares.iter().map(|s| (s.name.as_str(), s.ready))
    }

    /// The executable each warm spare runs (none: the stack's own controller), in the
    /// order of [`Self::spares`].
    pub fn spare_executables(&self) -> impl Iterator<Item = Option<&std::path::Path>> {
        self.spares.iter().map(|s| s.exe.as_deref())
    }

    /// Whether a replacement is warming up on any joint (its swap's window is open).
    fn swap_in_progress(&self) -> bool {
        self.joints
            .iter()
            .any(|j| matches!(j.shadow, Some((_, ShadowPurpose::Replacement { .. }))))
    }

    /// Starts a hot standby for every joint (same law as the controller in charge).
    pub fn start_standbys(&mut self, procs: &mut dyn Procs, gate: &mut Gate) -> anyhow::Result<()> {
        for j in 0..self.joints.len() {
            self.start_standby(procs, gate, j)?;
        }
        Ok(())
    }

    /// Starts a standby for joint `j`: the same law, executable and gains as the
    /// controller in charge (a failover must not change the controller).
    fn start_standby(
        &mut self,
        procs: &mut dyn Procs,
        gate: &mut Gate,
        j: usize,
    ) -> anyhow::Result<()> {
        let (law, exe, gains) = match &self.joints[j].active {
            Some(a) => (a.law.clone(), a.exe.clone(), a.gains.clone()),
            None => (LawKind::Pbvc1.into(), None, None),
        };
        let (inst, _) = self.spawn(
            procs,
            gate,
            j,
            law,
            STANDBY_TAG,
            exe.as_deref(),
            gains.as_deref(),
        )?;
        gate.set_shadow(j, inst.id, inst.key);
        self.joints[j].shadow = Some((inst, ShadowPurpose::Standby));
        Ok(())
    }

    /// With `--standby`, marks joint `j` to get its standby back at the next
    /// [`Self::start_due_swaps`] (a swap, a refusal or an abandoned replacement took it).
    fn standby_again(&mut self, j: usize) {
        if self.standby && self.joints[j].shadow.is_none() && self.joints[j].active.is_some() {
            self.standby_due[j] = true;
        }
    }

    /// Asks for a new controller on `joint` running `law`; it starts as a shadow.
    #[allow(clippy::too_many_arguments)]
    pub fn request_swap(
        &mut self,
        procs: &mut dyn Procs,
        gate: &mut Gate,
        joint: usize,
        law: LawId,
        seq: u64,
        reason: String,
        exe: Option<&std::path::Path>,
        gains: Option<&str>,
    ) -> anyhow::Result<u64> {
        if let Some((old, kind)) = self.joints[joint].shadow.take() {
            // A replacement supersedes a standby or an earlier replacement.
            let what = match kind {
                ShadowPurpose::Standby => "standby",
                ShadowPurpose::Replacement { .. } => "replacement",
            };
            self.declare(
                Severity::Info,
                EventTags::joint(joint, &[(EventKind::Retired, &old.name)]),
                format!(
                    "joint {joint}: {what} {} retired for the new request",
                    old.name
                ),
            );
            gate.retire(old.id);
            self.retire_due.push((old, None));
            self.joints[joint].switch_at = None;
        }
        let requested_at = Instant::now();
        let (inst, from_spare) =
            self.spawn(procs, gate, joint, law, REPLACEMENT_TAG, exe, gains)?;
        let id = inst.id;
        self.log(
            Severity::Info,
            format!(
                "joint {joint}: {reason}: started {} ({}) as a shadow at state {seq}{}",
                inst.name,
                inst.law.name(),
                if from_spare {
                    " (a warm spare)"
                } else if exe.is_some_and(|e| self.wanted_of(Some(e)) == 0) {
                    " (a new process: no warm spare runs its executable)"
                } else if self.wanted_of(exe) == 0 {
                    ""
                } else {
                    " (a new process: no warm spare was ready)"
                }
            ),
        );
        gate.set_shadow(joint, inst.id, inst.key);
        self.joints[joint].shadow = Some((
            inst,
            ShadowPurpose::Replacement {
                requested_seq: seq,
                requested_at,
                reason,
                from_spare,
                first_answer_ms: None,
                vetted_ms: None,
                raised: None,
            },
        ));
        Ok(id)
    }

    /// The swaps the run asked for itself that had not taken charge by state `end_seq`
    /// (the run's end): a replacement still warming up (not a `supervisor swap`'s: its
    /// client is told), and scripted swaps not started (their joint's previous
    /// replacement was still warming up, or their state never came).
    pub fn unfinished_swaps(&self, end_seq: u64) -> Vec<String> {
        let mut out = Vec::new();
        for (j, jr) in self.joints.iter().enumerate() {
            if let Some((
                inst,
                ShadowPurpose::Replacement {
                    reason,
                    requested_seq,
                    ..
                },
            )) = &jr.shadow
            {
                if reason != REQUESTED {
                    out.push(format!(
                        "joint {j}: {reason} (to {}): {} was still warming up since state {requested_seq}",
                        inst.law.name(),
                        inst.name
                    ));
                }
            }
        }
        for (at, j, law, _) in self.swaps_due.iter().rev() {
            let why = if *at > end_seq {
                format!("its state never came (the run ended at state {end_seq})")
            } else {
                "its joint's previous replacement was still warming up".to_string()
            };
            out.push(format!(
                "joint {j}: scripted swap at state {at} (to {}): not started, {why}",
                law.name()
            ));
        }
        out
    }

    /// Sees once to each controller in charge that runs an executable in a warm spare:
    /// lifted to the normal class at nice 0 if it runs quieter (a spare started while
    /// the loop runs inherits the starter thread's idle class, and an SDK that does not set
    /// its own class keeps it in charge). An event either way it changed.
    fn lift_quiet_in_charge(&mut self, procs: &mut dyn Procs) {
        for j in 0..self.joints.len() {
            let Some(inst) = &self.joints[j].active else {
                continue;
            };
            if self.joints[j].lifted_of == inst.id || !inst.in_spare || inst.exe.is_none() {
                continue;
            }
            let (id, name) = (inst.id, inst.name.clone());
            self.joints[j].lifted_of = id;
            match procs.lift_if_quiet(&name) {
                Ok(false) => {}
                Ok(true) => self.log(Severity::Info, format!(
                    "joint {j}: {name} ran quieter than nice 0 in charge (a spare started while the loop ran): lifted to nice 0"
                )),
                Err(why) => self.log(Severity::Warning, format!(
                    "joint {j}: warning: {name} runs quieter than nice 0 in charge and could not be lifted ({why}; needs root or CAP_SYS_NICE)"
                )),
            }
        }
    }

    /// Lifts, once, each standby that had to stand in for its controller in charge (that
    /// one missed a period: stopped, starved, dying) out of the idle class it shadows in
    /// (`ipc_types::os::rt::lift_if_quiet`: to nice 0, and only if it runs quieter), so
    /// that on a busy box its answers keep standing in until the controller answers
    /// again or is declared failed. Measured: under the test suite's parallel load, an
    /// idle-class standby standing in for a SIGSTOPped controller was itself late in 40
    /// of 200 periods, and those were held. An event either way it changed.
    fn lift_standing_in(&mut self, procs: &mut dyn Procs) {
        for j in 0..self.joints.len() {
            let jr = &mut self.joints[j];
            let Some((sb, ShadowPurpose::Standby)) = &jr.shadow else {
                continue;
            };
            if jr.stood_in_of != sb.id || jr.standby_lifted_of == sb.id {
                continue;
            }
            jr.standby_lifted_of = sb.id;
            let name = sb.name.clone();
            match procs.lift_if_quiet(&name) {
                Ok(false) => {}
                Ok(true) => self.log(Severity::Info, format!(
                    "joint {j}: standby {name} stands in for its controller: lifted from the idle class to nice 0"
                )),
                Err(why) => self.log(Severity::Warning, format!(
                    "joint {j}: warning: standby {name} stands in for its controller and could not be lifted from the idle class ({why})"
                )),
            }
        }
    }

    /// Raises each replacement that has not warmed up [`RAISE_UNWARMED_AFTER_PERIODS`]
    /// states after its request out of the idle class (once; an event either way).
    fn raise_unwarmed(&mut self, procs: &mut dyn Procs, gate: &Gate, seq: u64) {
        for j in 0..self.joints.len() {
            let Some((
                inst,
                ShadowPurpose::Replacement {
                    requested_seq,
                    raised,
                    ..
                },
            )) = &mut self.joints[j].shadow
            else {
                continue;
            };
            let due = seq >= *requested_seq + RAISE_UNWARMED_AFTER_PERIODS;
            if raised.is_some() || !due || gate.shadow_streak(j) >= WARM_PERIODS {
                continue;
            }
            if !ipc_types::os::rt::can_leave_idle() {
                *raised = Some(false);
                continue; // its shadows never wait in the idle class
            }
            let name = inst.name.clone();
            let result = procs.raise(&name);
            *raised = Some(result.is_ok());
            let (severity, msg) = match result {
                Ok(()) => (Severity::Info, format!(
                    "joint {j}: replacement {name} had not answered {WARM_PERIODS} states in a row by state {seq} ({RAISE_UNWARMED_AFTER_PERIODS} after its request): raised from the idle class to the normal one (this box leaves a shadow no idle time)"
                )),
                Err(e) => (Severity::Warning, format!(
                    "joint {j}: replacement {name} had not answered {WARM_PERIODS} states in a row by state {seq}; raising it from the idle class failed: {e}"
                )),
            };
            self.log(severity, msg);
        }
    }

    /// Starts the scripted swaps due by state `seq`, in order; one for a joint whose
    /// previous replacement is still warming up waits for it (a scripted swap is never
    /// dropped). The loop calls this once the period's command is out: starting a
    /// process costs the calling thread (spawn, log file) up to a millisecond, which
    /// must not delay the commands of the open period.
    pub fn start_due_swaps(
        &mut self,
        procs: &mut dyn Procs,
        gate: &mut Gate,
        seq: u64,
    ) -> anyhow::Result<()> {
        self.tell_retired(procs);
        self.raise_unwarmed(procs, gate, seq);
        self.lift_quiet_in_charge(procs);
        self.lift_standing_in(procs);
        for j in 0..self.joints.len() {
            if std::mem::take(&mut self.standby_due[j]) && self.joints[j].shadow.is_none() {
                self.start_standby(procs, gate, j)?;
                let name = self.joints[j].shadow_name();
                self.log(
                    Severity::Info,
                    format!("joint {j}: standby {name} started again at state {seq}"),
                );
            }
        }
        let mut k = self.swaps_due.len();
        while k > 0 {
            k -= 1;
            let (at, j, law) = (
                self.swaps_due[k].0,
                self.swaps_due[k].1,
                self.swaps_due[k].2.clone(),
            );
            if at > seq {
                break;
            }
            let busy = matches!(
                self.joints[j].shadow,
                Some((_, ShadowPurpose::Replacement { .. }))
            );
            if !busy {
                let exe = self.swaps_due.remove(k).3;
                self.request_swap(
                    procs,
                    gate,
                    j,
                    law,
                    seq,
                    format!("scripted swap at state {at}"),
                    exe.as_deref(),
                    None,
                )?;
            }
        }
        // Spares: whether the starting ones are ready yet (a read each, until they
        // are), and new ones once no swap's window is open.
        let mut k = 0;
        while k < self.spares.len() {
            if !self.spares[k].ready {
                match procs.spare_ready(&self.spares[k].name) {
                    SpareState::Ready => {
                        self.spares[k].ready = true;
                        if let Some((swap, at)) = self.spares[k].retired_by.take() {
                            self.counters.swaps[swap].old_gone_ms = Some(ms_since(at));
                        }
                    }
                    SpareState::Starting => {}
                    SpareState::Failed(why) => {
                        let lost = self.spares.remove(k);
                        self.spare_lost(&lost.name, &why, seq);
                        continue;
                    }
                }
            }
            k += 1;
        }
        if self.spares_missing()
            && seq >= self.spares_paused.0
            && !self.swap_in_progress()
            && self.retiring.is_empty()
        {
            self.start_spares(procs, true);
        }
        Ok(())
    }

    /// Called when state `seq` opens: warm shadows are scheduled, and scheduled switches
    /// happen (the processes retired are told at the next [`Self::start_due_swaps`]: no
    /// process is signalled while the chain works). Returns true when the roster
    /// changed (publish it).
    pub fn on_open(&mut self, gate: &mut Gate, seq: u64) -> anyhow::Result<bool> {
        let mut changed = false;
        for j in 0..self.joints.len() {
            if gate.shadow_streak(j) > 0 {
                self.note_first_answer(j);
            }
            let jr = &self.joints[j];
            let warm = matches!(jr.shadow, Some((_, ShadowPurpose::Replacement { .. })))
                && gate.shadow_streak(j) >= WARM_PERIODS;
            if jr.switch_at.is_none() && warm {
                match self.vet(gate, j) {
                    Vetting::Passed => {}
                    Vetting::Refused(why) => {
                        self.refuse(gate, j, why);
                        continue;
                    }
                    Vetting::NotYet(why) => {
                        if gate.shadow_streak(j) >= MAX_WARM_PERIODS {
                            let why = format!("{why}, still after {MAX_WARM_PERIODS} periods");
                            self.refuse(gate, j, why);
                        }
                        continue;
                    }
                }
                let from = seq + SWITCH_LEAD;
                self.joints[j].switch_at = Some(from);
                if let Some((
                    _,
                    ShadowPurpose::Replacement {
                        requested_at,
                        vetted_ms,
                        ..
                    },
                )) = &mut self.joints[j].shadow
                {
                    *vetted_ms = Some(ms_since(*requested_at));
                }
                let new = self.joints[j].shadow.as_ref().map(|s| s.0.id).unwrap_or(0);
                self.set_roster(j, new, from);
                changed = true;
            }
            if self.joints[j].switch_at == Some(seq) {
                self.switch(gate, j, seq);
            }
        }
        Ok(changed)
    }

    /// Joint `j`'s shadow has answered: the first answer of a replacement
    /// (`first_answer_ms`), or of the new standby a failover waits for
    /// (`new_standby_ready_ms`). Each is noted once; nothing is searched per period.
    fn note_first_answer(&mut self, j: usize) {
        let jr = &mut self.joints[j];
        match &mut jr.shadow {
            Some((
                _,
                ShadowPurpose::Replacement {
                    requested_at,
                    first_answer_ms: first_answer_ms @ None,
                    ..
                },
            )) => *first_answer_ms = Some(ms_since(*requested_at)),
            Some((s, ShadowPurpose::Standby)) => {
                if let Some(i) = jr.standby_record.take() {
                    let r = &mut self.counters.failover_records[i];
                    if r.new_standby.as_deref() == Some(s.name.as_str()) {
                        r.new_standby_ready_ms = r.seen_at.map(ms_since);
                    }
                }
            }
            _ => {}
        }
    }

    /// The bound a replacement on `joint` is vetted against [V].
    fn bump_bound_v(&self, gate: &Gate, joint: usize) -> f64 {
        self.bump_v.unwrap_or_else(|| {
            (BUMP_FACTOR * gate.max_step(joint)).max(BUMP_FLOOR_OF_V_MAX * self.v_max_v)
        })
    }

    /// Whether the warm replacement of `joint` may take over: over its warm-up its
    /// commands stayed within the voltage limit, and its recent ones continue the
    /// applied voltage within the bump bound.
    fn vet(&self, gate: &Gate, joint: usize) -> Vetting {
        let vet = gate.shadow_vet(joint);
        let bound = self.bump_bound_v(gate, joint);
        if vet.max_abs_v > self.v_max_v {
            Vetting::Refused(format!(
                "over its warm-up it commanded up to {:.4e} V, beyond the ±{} V limit",
                vet.max_abs_v, self.v_max_v
            ))
        } else if vet.bump_v() > bound {
            Vetting::NotYet(format!(
                "its commands differed from the applied voltage by up to {:.4} V over its last {BUMP_WINDOW} answers, more than the bump bound {bound:.4} V ({})",
                vet.bump_v(),
                if self.bump_v.is_some() { "--swap-bump-v".to_string() } else { format!("{BUMP_FACTOR} × the largest period-to-period change of the joint's controller so far") }
            ))
        } else {
            Vetting::Passed
        }
    }

    /// Refuses the warm replacement of `joint`: it is retired without ever touching the
    /// joint, and the controller in charge stays.
    fn refuse(&mut self, gate: &mut Gate, joint: usize, why: String) {
        let Some((inst, ShadowPurpose::Replacement { reason, .. })) =
            self.joints[joint].shadow.take()
        else {
            return;
        };
        gate.clear_shadow(joint);
        gate.retire(inst.id);
        self.declare(
            Severity::Warning,
            EventTags::joint(joint, &[(EventKind::Refused, &inst.name)]),
            format!(
                "joint {joint}: replacement {} ({}) refused: {why}; the controller in charge stays",
                inst.name,
                inst.law.name()
            ),
        );
        self.counters.refused_swaps.push(RefusedSwap {
            joint,
            instance: inst.id,
            reason,
            why,
        });
        self.retire_due.push((inst, None));
        self.standby_again(joint);
    }

    fn set_roster(&mut self, joint: usize, id: u64, from_seq: u64) {
        // Entries before `from_seq` keep the assignment in force until then.
        for k in 0..MAX_JOINTS {
            self.roster.prev_active[k] = self.roster.active_for(from_seq.saturating_sub(1), k);
        }
        self.roster.active[joint] = id;
        self.roster.from_seq = from_seq;
        self.roster.version += 1;
    }

    fn switch(&mut self, gate: &mut Gate, j: usize, seq: u64) {
        let Some((new, kind)) = self.joints[j].shadow.take() else {
            return;
        };
        self.joints[j].switch_at = None;
        let vet = gate.shadow_vet(j);
        let bound = self.bump_bound_v(gate, j);
        gate.clear_shadow(j);
        gate.register(j, new.id, new.key);
        let old = self.joints[j].active.replace(new.clone());
        if let Some(old) = &old {
            gate.retire(old.id);
            self.retire_due.push((old.clone(), None));
        }
        self.joints[j].held = 0;
        if let ShadowPurpose::Replacement {
            requested_seq,
            requested_at,
            reason,
            from_spare,
            first_answer_ms,
            vetted_ms,
            raised,
        } = kind
        {
            let ms = ms_since(requested_at);
            let mut tags = EventTags::joint(j, &[(EventKind::InCharge, &new.name)]);
            if let Some(o) = &old {
                tags.tags.push((EventKind::Retired, o.name.clone()));
            }
            self.declare(Severity::Info, tags, format!(
                "joint {j}: {} ({}) in charge from state {seq}, {ms:.1} ms after the request ({reason}); {} retired",
                new.name,
                new.law.name(),
                old.as_ref().map(|o| o.name.as_str()).unwrap_or("no controller")
            ));
            self.counters.swaps.push(SwapRecord {
                joint: j,
                reason,
                from_law: old.as_ref().map(|o| o.law.clone()),
                to_law: new.law.clone(),
                from_instance: old.as_ref().map(|o| o.id),
                to_instance: new.id,
                requested_seq,
                active_from_seq: seq,
                request_to_active_ms: ms,
                warm_up_max_bump_v: vet.bump_v(),
                bump_bound_v: bound,
                from_spare,
                raised_from_idle: raised == Some(true),
                first_answer_ms: first_answer_ms.unwrap_or(ms),
                vetted_ms: vetted_ms.unwrap_or(ms),
                old_gone_ms: None,
            });
            if old.is_some() {
                let i = self.counters.swaps.len() - 1;
                if let Some(due) = self.retire_due.last_mut() {
                    due.1 = Some((i, requested_at));
                }
            }
        }
        self.standby_again(j);
    }

    /// The supervisor's deadline passed and joint j's controller has not answered: a
    /// standby's answer stands in for this period (no missed tick).
    pub fn on_missing(&mut self, gate: &mut Gate, j: usize, seq: u64) {
        if let Some((sb, ShadowPurpose::Standby)) = &self.joints[j].shadow {
            self.joints[j].stood_in_of = sb.id;
        }
        if matches!(self.joints[j].shadow, Some((_, ShadowPurpose::Standby))) && gate.substitute(j)
        {
            self.counters.standby_substitutions[j] += 1;
            if self.counters.standby_substitutions[j] == 1 {
                let who = self.joints[j]
                    .active
                    .as_ref()
                    .map(|a| a.name.clone())
                    .unwrap_or_default();
                self.log(Severity::Warning, format!("joint {j}: {who} did not answer state {seq} in time; the standby's answer was used"));
            }
        }
    }

    /// Judges, once per period as its command goes out, whether each controller in
    /// charge is alive: one that has not itself answered for `hold_periods` periods in
    /// a row (at least 1) is declared failed: it is out of charge at that period (its
    /// standby takes over, or — the hold has already run — the fallback applies at
    /// once, whatever else is under way, a swap included) and its process (group) is
    /// killed, so a stopped process cannot come back and fight its replacement; its
    /// exit, when it comes, is only an event. Only *fair* periods count against a
    /// controller: its state was published in time for it to answer (not a stall of
    /// the plant or the whole machine, which would otherwise condemn every controller
    /// at once); an answer always clears the count. Nothing is allocated unless a
    /// controller fails. Returns true when the roster changed.
    pub fn judge_liveness(
        &mut self,
        procs: &mut dyn Procs,
        gate: &mut Gate,
        seq: u64,
        fair: bool,
    ) -> anyhow::Result<bool> {
        let limit = self.liveness_limit();
        let mut roster_changed = false;
        // A centralised controller is in charge of every joint: it is killed once.
        let mut killed: Option<u64> = None;
        for j in 0..self.joints.len() {
            let Some(id) = self.joints[j].active.as_ref().map(|a| a.id) else {
                continue;
            };
            let jr = &mut self.joints[j];
            if jr.silent_of != id {
                jr.silent_of = id;
                jr.silent = 0;
                jr.unanswered = 0;
            }
            if gate.own_answer(j) {
                if jr.unanswered >= OUTAGE_NOTICE_PERIODS {
                    let (name, silent) =
                        (jr.active.as_ref().map(|a| a.name.clone()), jr.unanswered);
                    let name = name.unwrap_or_default();
                    let tags = EventTags::joint(j, &[(EventKind::AnsweredAgain, &name)]);
                    self.declare(Severity::Info, tags, format!(
                        "joint {j}: {name} answered again at state {seq} after {silent} periods without an answer of its own"
                    ));
                }
                self.joints[j].silent = 0;
                self.joints[j].unanswered = 0;
                continue;
            }
            jr.unanswered += 1;
            if !fair {
                continue;
            }
            jr.silent += 1;
            if jr.silent != limit {
                continue;
            }
            let name = jr
                .active
                .as_ref()
                .map(|a| a.name.clone())
                .unwrap_or_default();
            self.counters.liveness_failures[j] += 1;
            let first = killed != Some(id);
            let tags = EventTags::joint(j, &[(EventKind::DeclaredFailed, &name)]);
            self.declare(Severity::Fault, tags, format!(
                "joint {j}: FAULT: {name} has not answered for {limit} periods (state {seq}): declared failed{}",
                if first { "; killing its process group" } else { "" }
            ));
            if first {
                procs.kill(&name);
                killed = Some(id);
                self.condemned.push((name, j));
            }
            roster_changed |= self.active_died(procs, gate, j, DECLARED_FAILED, seq)?;
        }
        Ok(roster_changed)
    }

    /// Periods without an answer of its own after which a controller in charge is failed.
    fn liveness_limit(&self) -> u64 {
        self.hold_periods.max(1)
    }

    /// A child exited. Returns true when the roster changed.
    pub fn on_exit(
        &mut self,
        procs: &mut dyn Procs,
        gate: &mut Gate,
        name: &str,
        status: &str,
        seq: u64,
    ) -> anyhow::Result<bool> {
        if let Some(i) = self.condemned.iter().position(|c| c.0 == name) {
            let (_, j) = self.condemned.remove(i);
            self.declare(
                Severity::Info,
                EventTags::joint(j, &[(EventKind::Exited, name)]),
                format!(
                "joint {j}: {name} exited ({status}) at state {seq}, after it was declared failed"
            ),
            );
            return Ok(false);
        }
        if let Some(i) = self.retiring.iter().position(|r| r.name == name) {
            self.retiring.remove(i);
            if let Some(k) = self.retiring_of_swap.iter().position(|r| r.0 == name) {
                let (_, swap, at) = self.retiring_of_swap.remove(k);
                self.counters.swaps[swap].old_gone_ms = Some(ms_since(at));
            }
            return Ok(false);
        }
        if let Some(i) = self.spares.iter().position(|s| s.name == name) {
            let lost = self.spares.remove(i);
            let words = procs
                .last_words(&lost.name)
                .map_or(String::new(), |w| format!(" (its log ends: {w:?})"));
            self.spare_lost(&lost.name, &format!("exited unused: {status}{words}"), seq);
            return Ok(false);
        }
        for j in 0..self.joints.len() {
            if self.joints[j]
                .active
                .as_ref()
                .is_some_and(|a| a.name == name)
            {
                return self.active_died(procs, gate, j, status, seq);
            }
            if self.joints[j]
                .shadow
                .as_ref()
                .is_some_and(|(s, _)| s.name == name)
            {
                let (dead, kind) = self.joints[j].shadow.take().expect("checked");
                self.joints[j].switch_at = None;
                gate.clear_shadow(j);
                match kind {
                    // A replacement that gave up took the standby's place: it comes back.
                    ShadowPurpose::Replacement { .. } => {
                        let tags = EventTags::joint(j, &[(EventKind::Exited, &dead.name)]);
                        self.declare(Severity::Info, tags, format!("joint {j}: shadow {} exited ({status}) at state {seq}; the joint stays with its controller", dead.name));
                        self.standby_again(j);
                    }
                    ShadowPurpose::Standby => self.standby_lost(j, &dead.name, status, seq),
                }
                return Ok(false);
            }
        }
        Ok(false)
    }

    /// Joint j's controller in charge is gone: its standby takes over, or the joint
    /// holds (or, declared failed after the hold, gets the fallback at once) and, with
    /// `restart`, a replacement starts. The roster always changes.
    fn active_died(
        &mut self,
        procs: &mut dyn Procs,
        gate: &mut Gate,
        j: usize,
        status: &str,
        seq: u64,
    ) -> anyhow::Result<bool> {
        let dead = self.joints[j].active.take().expect("checked by on_exit");
        // How it left: "exited (signal: 9)", or declared failed by the liveness check.
        let (how, left) = if status == DECLARED_FAILED {
            (status.to_string(), EventKind::DeclaredFailed)
        } else {
            (format!("exited ({status})"), EventKind::Exited)
        };
        self.counters.controller_deaths[j] += 1;
        gate.retire(dead.id);
        if let Some((sb, ShadowPurpose::Standby)) = self.joints[j].shadow.clone() {
            let tags = EventTags::joint(j, &[(left, &dead.name), (EventKind::InCharge, &sb.name)]);
            let text = format!(
                "joint {j}: {} {how} at state {seq}; standby {} is in charge",
                dead.name, sb.name
            );
            self.promote_standby(procs, gate, j, (&dead, sb), seq, (tags, text))?;
            return Ok(true);
        }
        if self.joints[j].silent >= self.liveness_limit() {
            // Declared failed after the hold: the fallback applies at once.
            self.joints[j].held = self.hold_periods;
            self.declare(
                Severity::Info,
                EventTags::joint(j, &[(left, &dead.name)]),
                format!(
                    "joint {j}: {} {how} at state {seq} with no standby; {} from now on",
                    dead.name, self.fallback
                ),
            );
        } else {
            let tags = EventTags::joint(j, &[(left, &dead.name)]);
            self.declare(Severity::Fault, tags, format!(
                "joint {j}: FAULT: {} {how} at state {seq} with no standby; holding its last voltage for {} periods, then {}",
                dead.name, self.hold_periods, self.fallback
            ));
        }
        self.set_roster(j, 0, seq);
        if self.restart && self.joints[j].shadow.is_none() {
            self.request_swap(
                procs,
                gate,
                j,
                dead.law.clone(),
                seq,
                format!("restart after {} exited", dead.name),
                dead.exe.as_deref(),
                dead.gains.as_deref(),
            )?;
        }
        Ok(true)
    }

    /// Joint j's standby `sb` takes over from `dead` at state `seq` (the event `said`
    /// says so) and, with `restart`, a new standby is started (from a warm spare when
    /// one is ready); the failover is recorded.
    fn promote_standby(
        &mut self,
        procs: &mut dyn Procs,
        gate: &mut Gate,
        j: usize,
        (dead, sb): (&Instance, Instance),
        seq: u64,
        said: (EventTags, String),
    ) -> anyhow::Result<()> {
        gate.promote(j);
        self.joints[j].shadow = None;
        self.joints[j].active = Some(sb.clone());
        self.counters.failovers[j] += 1;
        self.declare(Severity::Info, said.0, said.1);
        self.set_roster(j, sb.id, seq);
        let mut record = FailoverRecord {
            joint: j,
            at_seq: seq,
            died: dead.name.clone(),
            promoted: sb.name.clone(),
            new_standby: None,
            new_standby_from_spare: false,
            new_standby_ready_ms: None,
            seen_at: Some(Instant::now()),
        };
        if self.restart {
            let (inst, from_spare) = self.spawn(
                procs,
                gate,
                j,
                sb.law.clone(),
                STANDBY_TAG,
                sb.exe.as_deref(),
                sb.gains.as_deref(),
            )?;
            gate.set_shadow(j, inst.id, inst.key);
            record.new_standby = Some(inst.name.clone());
            record.new_standby_from_spare = from_spare;
            self.joints[j].shadow = Some((inst, ShadowPurpose::Standby));
        }
        if record.new_standby.is_some() {
            self.joints[j].standby_record = Some(self.counters.failover_records.len());
        }
        self.counters.failover_records.push(record);
        Ok(())
    }

    /// Realtime housekeeping: a shadow that had answered, then went silent for
    /// [`OUTAGE_NOTICE_PERIODS`] states or more (stopped, starved) and answers again
    /// is an event, with the length of its silence. A shadow still starting is not.
    pub fn watch_shadow(&mut self, gate: &Gate, joint: usize, seq: u64) {
        let id = gate.shadow(joint);
        let silent = gate.shadow_silent_states(joint);
        let w = &mut self.joints[joint].shadow_watch;
        if w.id != id {
            *w = ShadowWatch {
                id,
                ..ShadowWatch::default()
            };
        }
        if id == 0 {
            return;
        }
        if silent > 0 {
            w.peak_silent = w.peak_silent.max(silent);
            return;
        }
        let (heard, peak) = (w.heard, w.peak_silent);
        *w = ShadowWatch {
            id,
            heard: true,
            peak_silent: 0,
        };
        if heard && peak >= OUTAGE_NOTICE_PERIODS {
            let name = self.joints[joint].shadow_name();
            let tags = EventTags::joint(joint, &[(EventKind::AnsweredAgain, &name)]);
            self.declare(Severity::Info, tags, format!(
                "joint {joint}: shadow {name} answered again by state {seq} after {peak} states without an answer"
            ));
        }
    }

    /// The shadow of `joint` (0 = none).
    pub fn shadow_id(&self, joint: usize) -> u64 {
        self.joints[joint]
            .shadow
            .as_ref()
            .map(|s| s.0.id)
            .unwrap_or(0)
    }

    /// Joint `j`'s standby `name` is gone while its controller is in charge: redundancy
    /// lost, a fault; it is replaced unless it is the fourth loss within
    /// [`RESPAWN_WINDOW_S`] (a crash loop).
    fn standby_lost(&mut self, j: usize, name: &str, status: &str, seq: u64) {
        self.counters.standby_losses[j] += 1;
        let (lost, replaced) = self.standby_loss_windows[j].note(seq);
        let next = if replaced {
            self.standby_again(j);
            format!("starting a new one ({lost} of {MAX_STANDBY_RESPAWNS} replacements within {RESPAWN_WINDOW_S} s)")
        } else {
            format!("{lost} were lost within {RESPAWN_WINDOW_S} s, a crash loop: the joint runs without a standby")
        };
        self.declare(
            Severity::Fault,
            EventTags::joint(j, &[(EventKind::Lost, name)]),
            format!("joint {j}: FAULT: standby {name} lost ({status}) at state {seq}; {next}"),
        );
    }

    /// Gives up a shadow that did not become ready (a replacement), or went silent (a
    /// replacement or a standby): it is retired and the joint stays with its
    /// controller; a lost standby counts as one ([`Self::standby_lost`]).
    pub fn abandon(&mut self, procs: &mut dyn Procs, gate: &mut Gate, joint: usize, why: &str) {
        if let Some((s, kind)) = self.joints[joint].shadow.take() {
            procs.terminate(&s.name);
            gate.clear_shadow(joint);
            gate.retire(s.id);
            self.joints[joint].switch_at = None;
            match kind {
                ShadowPurpose::Replacement { reason, .. } => {
                    self.counters.refused_swaps.push(RefusedSwap {
                        joint,
                        instance: s.id,
                        reason,
                        why: format!("abandoned: {why}"),
                    });
                    self.declare(
                        Severity::Info,
                        EventTags::joint(joint, &[(EventKind::Abandoned, &s.name)]),
                        format!(
                        "joint {joint}: {} abandoned ({why}); the joint stays with its controller",
                        s.name
                    ),
                    );
                    self.standby_again(joint);
                }
                ShadowPurpose::Standby => {
                    let seq = gate.open_seq();
                    self.standby_lost(joint, &s.name, &format!("abandoned: {why}"), seq);
                }
            }
            self.retiring.push(s);
        }
    }

    /// Whether any joint has a shadow (a replacement warming up, or a standby).
    pub fn has_shadow(&self) -> bool {
        self.joints.iter().any(|j| j.shadow.is_some())
    }

    /// Whether any joint has no controller in charge.
    pub fn any_dead(&self) -> bool {
        self.joints.iter().any(|j| j.active.is_none())
    }

    /// For every joint without a controller in charge, fills the open state's answer:
    /// the last voltage for `hold_periods`, then the fallback (0 V, or −b q̇).
    pub fn fill_dead(&mut self, gate: &mut Gate, qd_rad_s: &[f64]) {
        for j in 0..self.joints.len() {
            if self.joints[j].active.is_some() {
                continue;
            }
            self.joints[j].held += 1;
            if self.joints[j].held <= self.hold_periods {
                gate.hold(j);
                self.counters.held_periods[j] += 1;
            } else {
                let v = match self.fallback {
                    Fallback::Zero => 0.0,
                    Fallback::Damping => -self.damping * qd_rad_s[j],
                };
                gate.fill(j, v);
                self.counters.fallback_periods[j] += 1;
            }
        }
    }

    /// Who drives joint `j`, without allocating (the loop's telemetry snapshot): the
    /// controller in charge (process name, instance id, law) and its shadow (the same,
    /// and whether it is a standby).
    pub fn joint_view(&self, j: usize) -> JointView<'_> {
        let r = &self.joints[j];
        JointView {
            active: r.active.as_ref().map(|a| (a.name.as_str(), a.id, &a.law)),
            shadow: r.shadow.as_ref().map(|(s, k)| {
                (
                    s.name.as_str(),
                    s.id,
                    &s.law,
                    matches!(k, ShadowPurpose::Standby),
                )
            }),
        }
    }

    /// A law of this run's controllers that `law` cannot be told from on the wire: a
    /// different name with the same code (two external names whose hashes collide, one
    /// chance in 2³¹) — a shadow would import the other law's state as its own.
    pub fn code_collision(&self, law: &LawId) -> Option<&LawId> {
        self.joints
            .iter()
            .flat_map(|r| r.active.iter().chain(r.shadow.iter().map(|(s, _)| s)))
            .map(|i| &i.law)
            .find(|l| *l != law && l.code() == law.code())
    }

    /// Every joint without a controller in charge, with what drives it now (`held`: the
    /// last voltage, for up to `hold_periods`; `fallback`: 0 V or −b q̇), for
    /// `supervisor status` (a joint on its fallback is not a joint that lists no
    /// controller by accident).
    pub fn unattended(&self) -> Vec<(usize, DrivenBy)> {
        self.joints
            .iter()
            .enumerate()
            .filter(|(_, r)| r.active.is_none())
            .map(|(j, r)| {
                let by = if r.held < self.hold_periods {
                    DrivenBy::Held
                } else {
                    DrivenBy::Fallback
                };
                (j, by)
            })
            .collect()
    }

    /// Every controller process with its joint and role (`active`, `shadow`, `standby`),
    /// for `supervisor status`.
    pub fn controllers(&self) -> Vec<(usize, &str, &LawId, ControllerRole)> {
        let mut out = Vec::new();
        for (j, r) in self.joints.iter().enumerate() {
            if let Some(a) = &r.active {
                out.push((j, a.name.as_str(), &a.law, ControllerRole::Active));
            }
            if let Some((s, k)) = &r.shadow {
                let role = match k {
                    ShadowPurpose::Standby => ControllerRole::Standby,
                    ShadowPurpose::Replacement { .. } => ControllerRole::Shadow,
                };
                out.push((j, s.name.as_str(), &s.law, role));
            }
        }
        out
    }

    /// One line per joint: who is in charge, and its shadow.
    pub fn describe(&self) -> Vec<String> {
        self.joints
            .iter()
            .enumerate()
            .map(|(j, r)| {
                let a = r
                    .active
                    .as_ref()
                    .map(|a| format!("{} ({}) active", a.name, a.law.name()))
                    .unwrap_or("no controller (fallback)".into());
                let s = r
                    .shadow
                    .as_ref()
                    .map(|(s, k)| {
                        format!(
                            ", {} ({}) {}",
                            s.name,
                            s.law.name(),
                            match k {
                                ShadowPurpose::Standby => "standby",
                                ShadowPurpose::Replacement { .. } => "shadow",
                            }
                        )
                    })
                    .unwrap_or_default();
                format!("joint {j}: {a}{s}")
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    //! Every transition of the roles, without a process: a fake [`Procs`] records what
    //! the roles asked for; the gate is the real (pure) one.
    use super::*;
    use crate::limits::Limiter;
    use ipc_types::config::Scenario;

    #[derive(Default)]
    struct FakeProcs {
        started: Vec<ControllerSpec>,
        terminated: Vec<String>,
        killed: Vec<String>,
        raised: Vec<String>,
        spares: Vec<ControllerSpec>,
        assigned: Vec<(String, ControllerSpec, String)>,
        recycled: Vec<(String, String)>,
        /// Spares that are stopped when asked
        stopped: Vec<String>,
        /// What every child's log ends with
        last_words: Option<String>,
        /// Children asked to leave a quieter class (each says it did)
        lifted: Vec<String>,
    }

    impl Procs for FakeProcs {
        fn start_controller(&mut self, spec: &ControllerSpec) -> anyhow::Result<()> {
            self.started.push(spec.clone());
            Ok(())
        }
        fn terminate(&mut self, name: &str) {
            self.terminated.push(name.to_string());
        }
        fn kill(&mut self, name: &str) {
            self.killed.push(name.to_string());
        }
        fn lift_if_quiet(&mut self, name: &str) -> Result<bool, String> {
            self.lifted.push(name.to_string());
            Ok(true)
        }
        fn raise(&mut self, name: &str) -> Result<(), String> {
            self.raised.push(name.to_string());
            Ok(())
        }
        fn start_spare(&mut self, spec: &ControllerSpec, _background: bool) -> anyhow::Result<()> {
            self.spares.push(spec.clone());
            Ok(())
        }
        fn spare_ready(&mut self, _name: &str) -> SpareState {
            SpareState::Ready
        }
        fn spare_stopped(&mut self, name: &str) -> bool {
            self.stopped.iter().any(|s| s == name)
        }
        fn last_words(&mut self, _name: &str) -> Option<String> {
            self.last_words.clone()
        }
        fn assign_spare(
            &mut self,
            spare: &str,
            spec: &ControllerSpec,
            line: &str,
        ) -> anyhow::Result<()> {
            self.assigned
                .push((spare.to_string(), spec.clone(), line.to_string()));
            Ok(())
        }
        fn recycle_spare(&mut self, name: &str, spare: &str) -> anyhow::Result<()> {
            self.recycled.push((name.to_string(), spare.to_string()));
            Ok(())
        }
    }

    /// A two-joint arm (law (24)), its gate with the first controllers registered.
    fn setup(f: impl FnOnce(&mut RunConfig)) -> (Roles, Gate, FakeProcs) {
        let mut cfg = RunConfig::paper(Scenario::Tracking, LawKind::Pbvc1);
        // No warm spares unless a test asks (their ids would shift the others').
        cfg.failover.spares = Some(0);
        f(&mut cfg);
        let mut gate = Gate::new(2);
        let roles = Roles::new(&cfg);
        for j in 0..2 {
            let (id, key) = roles.key_of_active(j).unwrap();
            gate.register(j, id, key);
        }
        (roles, gate, FakeProcs::default())
    }

    /// The key of instance `id`: a first controller's, or one the roles started.
    fn key(r: &Roles, p: &FakeProcs, id: u64) -> ipc_types::auth::Key {
        r.first_specs()
            .iter()
            .chain(p.started.iter())
            .chain(p.spares.iter())
            .chain(p.assigned.iter().map(|a| &a.1))
            .find(|s| s.id == id)
            .map_or([0; 16], |s| s.key)
    }

    /// Instance `id`'s answer to state `seq`, tagged with its own key.
    #[allow(clippy::too_many_arguments)]
    fn answer(
        gate: &mut Gate,
        r: &Roles,
        p: &FakeProcs,
        seq: u64,
        joint: u32,
        id: u64,
        value: f64,
    ) {
        let mut c = super::super::gate::cmd(seq, joint, id, value);
        c.tag = ipc_types::auth::tag_command(&key(r, p, id), &c);
        let _ = gate.offer(&c);
    }

    fn forward(gate: &mut Gate) {
        let _ = gate.assemble(&mut Limiter::new(&[40.0, 40.0]));
    }

    /// Asks at state 0 for `joint` to swap to law (33) for `reason`; the replacement's
    /// id.
    fn swap_to_pbvc2(
        r: &mut Roles,
        p: &mut FakeProcs,
        gate: &mut Gate,
        joint: usize,
        reason: &str,
    ) -> u64 {
        r.request_swap(
            p,
            gate,
            joint,
            LawKind::Pbvc2.into(),
            0,
            reason.into(),
            None,
            None,
        )
        .unwrap()
    }

    #[test]
    fn a_swap_starts_a_shadow_that_takes_over_once_warm_and_retires_the_old() {
        let (mut r, mut gate, mut p) = setup(|_| {});
        let id = swap_to_pbvc2(&mut r, &mut p, &mut gate, 0, "test");
        assert_eq!(id, 3, "the first free id after instances 1 and 2");
        assert_eq!(p.started.len(), 1);
        assert!(p.started[0].shadow && p.started[0].name == "controller-0.r3");
        assert_eq!(r.shadow_id(0), 3);
        let mut switched_at = None;
        for seq in 0..30 {
            gate.open(seq);
            let changed = r.on_open(&mut gate, seq).unwrap();
            if changed {
                // Scheduled SWITCH_LEAD states ahead, on the roster.
                assert_eq!(seq, WARM_PERIODS);
                assert_eq!(r.roster().active[0], 3);
                assert_eq!(r.roster().from_seq, seq + SWITCH_LEAD);
                assert_eq!(r.roster().active_for(seq + 1, 0), 1, "old one until then");
            }
            if r.shadow_id(0) == 0 && switched_at.is_none() {
                switched_at = Some(seq);
            }
            let active0 = r.roster().active_for(seq, 0);
            answer(&mut gate, &r, &p, seq, 0, active0, 1.0);
            answer(&mut gate, &r, &p, seq, 0, 3, 1.0); // the shadow (or, switched, a duplicate)
            answer(&mut gate, &r, &p, seq, 1, 2, 2.0);
            forward(&mut gate);
            if seq == WARM_PERIODS + SWITCH_LEAD {
                assert!(p.terminated.is_empty(), "not while the chain works");
            }
            r.start_due_swaps(&mut p, &mut gate, seq).unwrap();
        }
        assert_eq!(switched_at, Some(WARM_PERIODS + SWITCH_LEAD));
        assert_eq!(p.terminated, vec!["controller-0".to_string()]);
        assert!(p.raised.is_empty(), "warm at once: left in the idle class");
        let rec = &r.counters.swaps[0];
        assert!(!rec.raised_from_idle);
        assert_eq!((rec.from_instance, rec.to_instance), (Some(1), 3));
        assert_eq!(rec.active_from_seq, WARM_PERIODS + SWITCH_LEAD);
        // The old one's exit is a retirement, not a death.
        assert!(!r
            .on_exit(&mut p, &mut gate, "controller-0", "exit status: 3", 40)
            .unwrap());
        assert_eq!(r.counters.controller_deaths, vec![0, 0]);
    }

    #[test]
    fn a_replacement_that_cannot_warm_up_is_raised_from_the_idle_class_once_then_takes_over() {
        let (mut r, mut gate, mut p) = setup(|_| {});
        let id = swap_to_pbvc2(&mut r, &mut p, &mut gate, 0, "test");
        // As on a busy box: the shadow answers 5 states of every 7, never
        // WARM_PERIODS in a row, until it is raised; then every state.
        let root = ipc_types::os::rt::can_leave_idle();
        let mut raised_at = None;
        for seq in 0..RAISE_UNWARMED_AFTER_PERIODS + 40 {
            gate.open(seq);
            r.on_open(&mut gate, seq).unwrap();
            let active0 = r.roster().active_for(seq, 0);
            answer(&mut gate, &r, &p, seq, 0, active0, 1.0);
            if raised_at.is_some() || seq % 7 < 5 {
                answer(&mut gate, &r, &p, seq, 0, id, 1.0);
            }
            answer(&mut gate, &r, &p, seq, 1, 2, 2.0);
            forward(&mut gate);
            r.start_due_swaps(&mut p, &mut gate, seq).unwrap();
            if raised_at.is_none()
                && (!p.raised.is_empty() || (!root && seq == RAISE_UNWARMED_AFTER_PERIODS))
            {
                raised_at = Some(seq);
            }
            if seq < RAISE_UNWARMED_AFTER_PERIODS {
                assert_eq!(r.shadow_id(0), id, "state {seq}: still a shadow, not warm");
            }
        }
        assert_eq!(raised_at, Some(RAISE_UNWARMED_AFTER_PERIODS));
        // Once, and only where shadows wait in the idle class (as root).
        let want: Vec<String> = if root {
            vec!["controller-0.r3".into()]
        } else {
            vec![]
        };
        assert_eq!(p.raised, want);
        assert_eq!(r.shadow_id(0), 0, "warm once raised: in charge");
        let rec = &r.counters.swaps[0];
        assert_eq!(rec.to_instance, id);
        assert_eq!(rec.raised_from_idle, root, "raised only as root");
        // Warm WARM_PERIODS answers in a row after the raise at the latest (its streak
        // may have begun before), in charge SWITCH_LEAD states after that.
        let from = rec.active_from_seq;
        let latest = RAISE_UNWARMED_AFTER_PERIODS + 1 + WARM_PERIODS + SWITCH_LEAD;
        assert!(
            from > RAISE_UNWARMED_AFTER_PERIODS && from <= latest,
            "in charge from {from}"
        );
    }

    #[test]
    fn a_stopped_spare_is_never_handed_a_swap_the_next_ready_one_is() {
        // Issue 36 #7: a SIGSTOPped spare still counted ready was handed the next swap,
        // which was abandoned after 3 s.
        let (mut r, mut gate, mut p) = setup(|c| c.failover.spares = Some(2));
        r.start_spares(&mut p, false);
        gate.open(0);
        r.start_due_swaps(&mut p, &mut gate, 0).unwrap();
        assert_eq!(r.spares().filter(|(_, ready)| *ready).count(), 2);
        let first = r.spares().next().unwrap().0.to_string();
        p.stopped.push(first.clone());
        forward(&mut gate);
        swap_to_pbvc2(&mut r, &mut p, &mut gate, 1, "test");
        assert_eq!(p.killed, vec![first.clone()]);
        assert_eq!(p.assigned.len(), 1);
        assert_ne!(
            p.assigned[0].0, first,
            "the stopped spare was handed the swap"
        );
        assert!(r.spares().all(|(name, _)| name != first));
        assert!(r
            .counters
            .events
            .join("\n")
            .contains("was stopped (SIGSTOP or a debugger)"));
    }

    #[test]
    fn the_roster_names_the_standbys_and_the_ready_spares_with_a_new_version_each_change() {
        let (mut r, mut gate, mut p) = setup(|c| {
            c.failover.standby = true;
            c.failover.spares = Some(2);
        });
        let v0 = r.roster().version;
        assert!(!r.refresh_roster(), "nothing to add yet");
        r.start_standbys(&mut p, &mut gate).unwrap();
        r.start_spares(&mut p, false);
        assert!(r.refresh_roster());
        let roster = r.roster();
        assert_eq!(roster.version, v0 + 1);
        assert_eq!(&roster.standby[..2], &[3, 4]);
        assert_eq!(roster.spares, [0; MAX_JOINTS], "not ready yet");
        gate.open(0);
        r.start_due_swaps(&mut p, &mut gate, 0).unwrap();
        assert_eq!(r.spares().filter(|(_, ready)| *ready).count(), 2);
        assert!(r.refresh_roster());
        let ids: Vec<u64> = r
            .roster()
            .spares
            .iter()
            .copied()
            .filter(|&id| id != 0)
            .collect();
        assert_eq!(ids.len(), 2, "{:?}", r.roster().spares);
        assert!(ids.iter().all(|id| ![1, 2, 3, 4].contains(id)), "{ids:?}");
        assert_eq!(r.roster().version, v0 + 2);
        assert!(!r.refresh_roster(), "unchanged: no new version");
        assert_eq!(r.roster().version, v0 + 2);
    }

    #[test]
    fn a_swap_takes_a_ready_spare_and_a_new_one_starts_after_the_switch() {
        let (mut r, mut gate, mut p) = setup(|c| c.failover.spares = Some(1));
        r.start_spares(&mut p, false);
        assert_eq!(p.spares.len(), 1);
        assert_eq!(p.spares[0].name, "controller-spare3");
        // Not ready until the roles have asked (at the next housekeeping).
        gate.open(0);
        r.start_due_swaps(&mut p, &mut gate, 0).unwrap();
        assert_eq!(
            r.spares().collect::<Vec<_>>(),
            [("controller-spare3", true)]
        );
        forward(&mut gate);
        let id = swap_to_pbvc2(&mut r, &mut p, &mut gate, 1, "test");
        // The spare became the shadow: its id and key, nothing started, told to answer
        // from the next state (state 0 was forwarded).
        assert_eq!(id, 3);
        assert!(p.started.is_empty());
        let (spare, spec, line) = &p.assigned[0];
        assert_eq!(
            (spare.as_str(), spec.name.as_str()),
            ("controller-spare3", "controller-1.r3")
        );
        assert_eq!(spec.key, p.spares[0].key);
        let a = ipc_types::spare::Assignment::parse(line).unwrap();
        assert_eq!((a.joint, a.law, a.from_seq), (1, LawKind::Pbvc2.into(), 1));
        assert!(r.counters.events.join("\n").contains("(a warm spare)"));
        // No new spare while the swap's window is open, nor while the retired
        // controller tears down: one disturbance of the loop at a time.
        for seq in 1..=WARM_PERIODS + SWITCH_LEAD + 1 {
            gate.open(seq);
            r.on_open(&mut gate, seq).unwrap();
            answer(&mut gate, &r, &p, seq, 0, 1, 1.0);
            let active1 = r.roster().active_for(seq, 1);
            answer(&mut gate, &r, &p, seq, 1, active1, 2.0);
            if active1 != 3 {
                answer(&mut gate, &r, &p, seq, 1, 3, 2.0);
            }
            forward(&mut gate);
            r.start_due_swaps(&mut p, &mut gate, seq).unwrap();
            assert_eq!(p.spares.len(), 1, "state {seq}");
        }
        assert_eq!(r.counters.swaps.len(), 1, "switched");
        let rec = &r.counters.swaps[0];
        assert!(rec.from_spare && rec.to_instance == 3);
        assert!(rec.first_answer_ms <= rec.vetted_ms && rec.vetted_ms <= rec.request_to_active_ms);
        assert_eq!(rec.old_gone_ms, None);
        r.on_exit(&mut p, &mut gate, "controller-1", "exit status: 3", 20)
            .unwrap();
        r.start_due_swaps(&mut p, &mut gate, 20).unwrap();
        assert_eq!(p.spares.len(), 2, "a new spare once the old one is gone");
        assert!(r.counters.swaps[0].old_gone_ms.is_some());
        assert_eq!(p.spares[1].name, "controller-spare4");
        assert_eq!(r.counters.spares_used, 1);
        // An --exec controller no joint starts with never comes from a spare.
        r.start_due_swaps(&mut p, &mut gate, 20).unwrap();
        let exe = std::path::Path::new("/bin/true");
        r.request_swap(
            &mut p,
            &mut gate,
            0,
            LawKind::Pbvc2.into(),
            20,
            "t".into(),
            Some(exe),
            None,
        )
        .unwrap();
        assert_eq!(p.started.len(), 1);
        assert!(r
            .counters
            .events
            .join("\n")
            .contains("no warm spare runs its executable"));
    }

    #[test]
    fn a_swap_to_an_executable_takes_a_warm_spare_of_it_and_of_its_law_only() {
        let exe = std::path::PathBuf::from("/opt/laws/pd");
        let pd = LawId::parse("pd").unwrap();
        let (mut r, mut gate, mut p) = setup(|c| {
            c.failover.spares = Some(1);
            c.joints[1].exec = Some(exe.clone());
            c.joints[1].law = pd.clone();
        });
        r.start_spares(&mut p, false);
        // One of the stack's own controller, one of the joint's executable.
        let exes: Vec<_> = p.spares.iter().map(|s| s.exe.clone()).collect();
        assert_eq!(exes, [None, Some(exe.clone())]);
        gate.open(0);
        r.start_due_swaps(&mut p, &mut gate, 0).unwrap();
        forward(&mut gate);
        // Joint 0 to the executable's law: its spare, nothing started.
        let id = r
            .request_swap(
                &mut p,
                &mut gate,
                0,
                pd.clone(),
                0,
                "t".into(),
                Some(&exe),
                None,
            )
            .unwrap();
        assert!(p.started.is_empty(), "started {:?}", p.started);
        let (spare, spec, line) = &p.assigned[0];
        assert_eq!(spare, &p.spares[1].name);
        assert_eq!(spec.key, p.spares[1].key);
        let a = ipc_types::spare::Assignment::parse(line).unwrap();
        assert_eq!((a.joint, &a.law, a.instance_id), (0, &pd, Some(id)));
        assert!(r.counters.events.join("\n").contains("(a warm spare)"));
        // Joint 1 to another executable, or to this one for a law it does not run: a
        // process each, never the stack's spare nor the executable's.
        let other = std::path::Path::new("/opt/laws/other");
        r.request_swap(
            &mut p,
            &mut gate,
            1,
            pd.clone(),
            0,
            "t".into(),
            Some(other),
            None,
        )
        .unwrap();
        assert_eq!(p.started.len(), 1);
        assert!(r
            .counters
            .events
            .join("\n")
            .contains("no warm spare runs its executable"));
        r.request_swap(
            &mut p,
            &mut gate,
            1,
            LawKind::Pbvc2.into(),
            0,
            "t".into(),
            Some(&exe),
            None,
        )
        .unwrap();
        assert_eq!((p.started.len(), p.assigned.len()), (2, 1));
    }

    /// Runs joint `j`'s swap to `law` requested at state `at` until its switch, the
    /// shadow and the controller in charge answering every state; the last state run.
    fn swap_through(
        r: &mut Roles,
        gate: &mut Gate,
        p: &mut FakeProcs,
        j: usize,
        law: LawKind,
        at: u64,
    ) -> u64 {
        let new = r
            .request_swap(p, gate, j, law.into(), at, "t".into(), None, None)
            .unwrap();
        let end = at + WARM_PERIODS + SWITCH_LEAD + 2;
        for seq in at + 1..=end {
            gate.open(seq);
            r.on_open(gate, seq).unwrap();
            for k in 0..2 {
                let active = r.roster().active_for(seq, k);
                answer(gate, r, p, seq, k as u32, active, 1.0);
                if k == j && active != new {
                    answer(gate, r, p, seq, k as u32, new, 1.0);
                }
            }
            forward(gate);
            r.start_due_swaps(p, gate, seq).unwrap();
        }
        assert_eq!(
            r.roster().active_for(end, j),
            new,
            "switched by state {end}"
        );
        end
    }

    #[test]
    fn a_controller_from_a_spare_is_retired_back_into_a_spare_and_nothing_starts_or_ends() {
        let (mut r, mut gate, mut p) = setup(|c| c.failover.spares = Some(1));
        r.start_spares(&mut p, false);
        gate.open(0);
        r.start_due_swaps(&mut p, &mut gate, 0).unwrap();
        forward(&mut gate);
        // The first controller did not come from a spare: it ends, a new spare starts.
        let seq = swap_through(&mut r, &mut gate, &mut p, 1, LawKind::Pbvc2, 0);
        assert_eq!(p.terminated, ["controller-1"]);
        r.on_exit(&mut p, &mut gate, "controller-1", "exit status: 3", seq)
            .unwrap();
        r.start_due_swaps(&mut p, &mut gate, seq).unwrap();
        assert_eq!(p.spares.len(), 2);
        r.start_due_swaps(&mut p, &mut gate, seq).unwrap();
        // controller-1.r3 came from spare 3: the next swap sends it back to being a
        // spare (a new id and name, its key), and no process starts or ends.
        let seq = swap_through(&mut r, &mut gate, &mut p, 1, LawKind::Pbvc1, seq);
        assert_eq!(p.terminated, ["controller-1"], "nothing more terminated");
        assert_eq!(p.spares.len(), 2, "no spare started");
        assert!(p.started.is_empty());
        assert_eq!(
            p.recycled,
            [(
                "controller-1.r3".to_string(),
                "controller-spare5".to_string()
            )]
        );
        assert_eq!(r.counters.spares_recycled, 1);
        let rec = r.counters.swaps.last().unwrap();
        assert_eq!(rec.from_instance, Some(3));
        // Gone from the loop once it says it is ready again (the fake says so at once).
        assert!(rec.old_gone_ms.is_some());
        assert_eq!(
            r.spares().collect::<Vec<_>>(),
            [("controller-spare5", true)]
        );
        // The recycled spare, with the key it had, is what the third swap takes; its
        // assignment names its new instance id.
        let key3 = key(&r, &p, 3);
        let new = r
            .request_swap(
                &mut p,
                &mut gate,
                1,
                LawKind::Pbvc2.into(),
                seq,
                "t".into(),
                None,
                None,
            )
            .unwrap();
        assert_eq!(new, 5);
        let (spare, spec, line) = p.assigned.last().unwrap();
        assert_eq!(spare, "controller-spare5");
        assert_eq!(spec.key, key3);
        let a = ipc_types::spare::Assignment::parse(line).unwrap();
        assert_eq!(a.instance_id, Some(5));
        // Its commands verify under that key with the new id.
        gate.open(seq + 1);
        answer(&mut gate, &r, &p, seq + 1, 1, 5, 1.0);
        assert_eq!(gate.shadow_streak(1), 1);
    }

    #[test]
    fn a_spare_that_dies_unused_is_replaced_three_times_in_the_window_then_none() {
        let (mut r, mut gate, mut p) = setup(|c| c.failover.spares = Some(1));
        // Its log's last line says why (an executable built against other message types).
        p.last_words = Some("error: opening edrm/x/roster: IncompatibleTypes".into());
        r.start_spares(&mut p, false);
        for k in 0..=MAX_SPARE_RESPAWNS {
            let name = p.spares.last().unwrap().name.clone();
            r.on_exit(&mut p, &mut gate, &name, "exit status: 2", 5)
                .unwrap();
            assert!(
                r.counters.events.last().unwrap().contains(&format!(
                    "{name} exited unused: exit status: 2 (its log ends: \"error: opening edrm/x/roster: IncompatibleTypes\")"
                )),
                "{:?}",
                r.counters.events.last()
            );
            assert_eq!(r.counters.spare_losses, k + 1);
            r.start_due_swaps(&mut p, &mut gate, 5).unwrap();
        }
        assert_eq!(
            p.spares.len() as u64,
            1 + MAX_SPARE_RESPAWNS,
            "the first and 3 more"
        );
        assert_eq!(r.spares().count(), 0);
        assert!(r
            .counters
            .events
            .join("\n")
            .contains("the run keeps no spares"));
    }

    #[test]
    fn losses_further_apart_than_the_window_are_replaced_however_many() {
        let (mut r, mut gate, mut p) = setup(|c| c.failover.spares = Some(1));
        r.start_spares(&mut p, false);
        let window = RESPAWN_WINDOW_S * 1000;
        // Losses every half window: never more than 2 within one window.
        for k in 0..10u64 {
            let name = p.spares.last().unwrap().name.clone();
            let seq = 5 + k * window / 2;
            r.on_exit(&mut p, &mut gate, &name, "exit status: 2", seq)
                .unwrap();
            r.start_due_swaps(&mut p, &mut gate, seq).unwrap();
        }
        assert_eq!(r.counters.spare_losses, 10);
        assert_eq!(p.spares.len(), 11, "the first and 10 more");
        assert_eq!(r.spares().count(), 1);
        // Then 4 within one window: a crash loop.
        for k in 0..=MAX_SPARE_RESPAWNS {
            let name = p.spares.last().unwrap().name.clone();
            let seq = 10 * window + k;
            r.on_exit(&mut p, &mut gate, &name, "exit status: 2", seq)
                .unwrap();
            r.start_due_swaps(&mut p, &mut gate, seq).unwrap();
        }
        assert_eq!(r.spares().count(), 0);
    }

    /// What the controller in charge answers: a ramp of 0.1 V a period up to 20 V.
    fn ramp(seq: u64) -> f64 {
        (0.1 * seq as f64).min(20.0)
    }

    /// Runs a requested swap on joint 0 whose shadow answers `shadow(seq)` while the
    /// controller in charge answers [`ramp`].
    fn swap_with(bump_v: Option<f64>, shadow: impl Fn(u64) -> f64) -> (Roles, FakeProcs) {
        let (mut r, mut gate, mut p) = setup(|c| c.failover.swap_bump_v = bump_v);
        swap_to_pbvc2(&mut r, &mut p, &mut gate, 0, REQUESTED);
        for seq in 0..MAX_WARM_PERIODS + 30 {
            gate.open(seq);
            r.on_open(&mut gate, seq).unwrap();
            let active0 = r.roster().active_for(seq, 0);
            answer(
                &mut gate,
                &r,
                &p,
                seq,
                0,
                active0,
                (0.1 * seq as f64).min(20.0),
            );
            answer(&mut gate, &r, &p, seq, 0, 3, shadow(seq));
            answer(&mut gate, &r, &p, seq, 1, 2, 2.0);
            forward(&mut gate);
            r.start_due_swaps(&mut p, &mut gate, seq).unwrap();
        }
        (r, p)
    }

    #[test]
    fn a_replacement_that_does_not_continue_the_applied_voltage_is_refused() {
        // Continues the ramp within 0.05 V after a wild first answer: taken.
        let (r, _) = swap_with(None, |k| if k == 0 { 30.0 } else { ramp(k) + 0.05 });
        assert_eq!(
            r.counters.swaps[0].active_from_seq,
            WARM_PERIODS + SWITCH_LEAD
        );
        assert_eq!(r.counters.swaps.len(), 1);
        assert!(r.counters.refused_swaps.is_empty());
        let rec = &r.counters.swaps[0];
        assert!((rec.warm_up_max_bump_v - 0.05).abs() < 1e-9, "{rec:?}");
        // The bound: 4 × the largest step (0.1 V), at least 1 % of 40 V.
        assert!((rec.bump_bound_v - 0.4).abs() < 1e-9, "{rec:?}");
        // Chatters by ±0.5 V around the applied voltage: refused, the old one stays.
        let chatter = |k: u64| ramp(k) + if k.is_multiple_of(2) { 0.5 } else { -0.5 };
        let (r, p) = swap_with(None, chatter);
        assert!(r.counters.swaps.is_empty());
        let refused = &r.counters.refused_swaps[0];
        assert_eq!((refused.joint, refused.instance), (0, 3));
        assert!(
            refused.why.contains("more than the bump bound 0.4000 V"),
            "{}",
            refused.why
        );
        assert_eq!(p.terminated, vec!["controller-0.r3".to_string()]);
        assert_eq!(r.roster().active[0], 1);
        // The same with a looser bound set by hand: taken.
        let (r, _) = swap_with(Some(1.5), chatter);
        assert_eq!(r.counters.swaps.len(), 1);
        // Within the bump bound but beyond the limit: refused.
        let (r, _) = swap_with(
            Some(80.0),
            |k| if k.is_multiple_of(2) { 45.0 } else { -45.0 },
        );
        assert!(r.counters.refused_swaps[0]
            .why
            .contains("beyond the ±40 V limit"));
    }

    #[test]
    fn with_standby_a_swapped_joint_gets_a_standby_of_its_new_controller() {
        let (mut r, mut gate, mut p) = setup(|c| c.failover.standby = true);
        r.start_standbys(&mut p, &mut gate).unwrap();
        let exe = std::path::Path::new("/opt/new-controller");
        r.request_swap(
            &mut p,
            &mut gate,
            0,
            LawKind::Pbvc2.into(),
            0,
            REQUESTED.into(),
            Some(exe),
            Some("k1=200"),
        )
        .unwrap();
        for seq in 0..30 {
            gate.open(seq);
            r.on_open(&mut gate, seq).unwrap();
            let active0 = r.roster().active_for(seq, 0);
            answer(&mut gate, &r, &p, seq, 0, active0, 1.0);
            answer(&mut gate, &r, &p, seq, 0, r.shadow_id(0), 1.0);
            answer(&mut gate, &r, &p, seq, 1, 2, 2.0);
            forward(&mut gate);
            r.start_due_swaps(&mut p, &mut gate, seq).unwrap();
        }
        assert_eq!(r.counters.swaps.len(), 1);
        // Standbys 3 and 4 at the start, the replacement 5, then joint 0's new standby
        // 6: the new controller's law, executable and gains.
        let last = p.started.last().unwrap();
        assert_eq!(
            (last.id, last.joint, last.law.clone()),
            (6, 0, LawKind::Pbvc2.into())
        );
        assert!(last.name.contains("standby"), "{}", last.name);
        assert_eq!(last.exe.as_deref(), Some(exe));
        assert_eq!(last.gains.as_deref(), Some("k1=200"));
        assert_eq!(r.shadow_id(0), 6);
        assert_eq!(
            p.started.len(),
            4,
            "joint 1 keeps its standby, nothing else starts"
        );
    }

    #[test]
    fn a_standby_answers_a_missed_period_and_is_promoted_when_its_controller_dies() {
        let (mut r, mut gate, mut p) = setup(|c| c.failover.standby = true);
        r.start_standbys(&mut p, &mut gate).unwrap();
        let names: Vec<&str> = p.started.iter().map(|s| s.name.as_str()).collect();
        assert_eq!(names, ["controller-0.standby3", "controller-1.standby4"]);
        gate.open(5);
        answer(&mut gate, &r, &p, 5, 0, 3, 7.0); // only the standby answered joint 0
        answer(&mut gate, &r, &p, 5, 1, 2, 2.0);
        r.on_missing(&mut gate, 0, 5);
        assert!(gate.answered(0) && gate.complete());
        assert_eq!(gate.commands()[0], 7.0);
        assert_eq!(r.counters.standby_substitutions, vec![1, 0]);
        forward(&mut gate);
        // Once the command is out, the standby that stood in leaves the idle class,
        // once (joint 1's, which did not stand in, stays where it is).
        r.start_due_swaps(&mut p, &mut gate, 5).unwrap();
        assert_eq!(p.lifted, ["controller-0.standby3"]);
        assert!(r.counters.events.iter().any(|e| e.contains(
            "joint 0: standby controller-0.standby3 stands in for its controller: lifted from the idle class to nice 0"
        )));
        gate.open(6);
        r.on_missing(&mut gate, 0, 6);
        r.start_due_swaps(&mut p, &mut gate, 6).unwrap();
        assert_eq!(p.lifted.len(), 1, "lifted once: {:?}", p.lifted);
        // Its controller dies: the standby is in charge at once, on the roster too.
        gate.open(6);
        answer(&mut gate, &r, &p, 6, 0, 3, 8.0);
        assert!(r
            .on_exit(&mut p, &mut gate, "controller-0", "signal: 9", 6)
            .unwrap());
        assert_eq!(r.counters.failovers, vec![1, 0]);
        assert_eq!(r.counters.controller_deaths, vec![1, 0]);
        assert_eq!(r.roster().active_for(6, 0), 3);
        assert!(
            gate.answered(0),
            "the promoted standby's answer is used this period"
        );
        assert!(!r.any_dead());
    }

    #[test]
    fn a_dead_joint_holds_its_last_voltage_then_gets_the_fallback() {
        let (mut r, mut gate, mut p) = setup(|c| {
            c.failover.hold_periods = Some(3);
            c.failover.fallback = Fallback::Damping;
            c.failover.damping_v_s_per_rad = 10.0;
        });
        gate.open(0);
        answer(&mut gate, &r, &p, 0, 0, 1, 5.0);
        answer(&mut gate, &r, &p, 0, 1, 2, 2.0);
        forward(&mut gate);
        assert!(r
            .on_exit(&mut p, &mut gate, "controller-0", "signal: 9", 1)
            .unwrap());
        assert!(r.any_dead());
        assert_eq!(r.roster().active_for(1, 0), 0);
        let mut sent = Vec::new();
        for seq in 1..=5 {
            gate.open(seq);
            answer(&mut gate, &r, &p, seq, 1, 2, 2.0);
            r.fill_dead(&mut gate, &[0.5, 0.0]);
            assert!(gate.complete());
            sent.push(gate.commands()[0]);
            forward(&mut gate);
        }
        // Three periods held at 5 V, then V = −b q̇ = −10 · 0.5.
        assert_eq!(sent, vec![5.0, 5.0, 5.0, -5.0, -5.0]);
        assert_eq!(r.counters.held_periods, vec![3, 0]);
        assert_eq!(r.counters.fallback_periods, vec![2, 0]);
        assert!(p.started.is_empty(), "no restart unless asked");
    }

    #[test]
    fn with_restart_a_dead_controller_gets_a_replacement_and_a_promoted_standby_a_new_standby() {
        let (mut r, mut gate, mut p) = setup(|c| c.failover.restart = true);
        assert!(r
            .on_exit(&mut p, &mut gate, "controller-1", "signal: 9", 4)
            .unwrap());
        assert_eq!(p.started.len(), 1);
        assert_eq!(p.started[0].name, "controller-1.r3");
        assert_eq!(r.shadow_id(1), 3);
        let (mut r, mut gate, mut p) = setup(|c| {
            c.failover.restart = true;
            c.failover.standby = true;
        });
        r.start_standbys(&mut p, &mut gate).unwrap();
        assert!(r
            .on_exit(&mut p, &mut gate, "controller-0", "signal: 9", 4)
            .unwrap());
        assert_eq!(p.started.last().unwrap().name, "controller-0.standby5");
        assert_eq!(r.shadow_id(0), 5);
        // The failover is recorded; the new standby's first answer completes it.
        let rec = &r.counters.failover_records[0];
        assert_eq!(
            (rec.joint, rec.at_seq, rec.died.as_str()),
            (0, 4, "controller-0")
        );
        assert_eq!(rec.promoted, "controller-0.standby3");
        assert_eq!(rec.new_standby.as_deref(), Some("controller-0.standby5"));
        assert!(!rec.new_standby_from_spare && rec.new_standby_ready_ms.is_none());
        gate.open(5);
        answer(&mut gate, &r, &p, 5, 0, 5, 1.0);
        gate.open(6);
        r.on_open(&mut gate, 6).unwrap();
        assert!(r.counters.failover_records[0]
            .new_standby_ready_ms
            .is_some());
    }

    #[test]
    fn a_controller_silent_for_the_hold_in_fair_periods_is_declared_failed_and_killed() {
        let (mut r, mut gate, mut p) = setup(|c| c.failover.hold_periods = Some(4));
        for seq in 0..10 {
            gate.open(seq);
            answer(&mut gate, &r, &p, seq, 1, 2, 2.0); // joint 0 never answers
                                                       // Periods 2 and 3 were not fair (the state came late): they do not count.
            let fair = !(2..=3).contains(&seq);
            r.judge_liveness(&mut p, &mut gate, seq, fair).unwrap();
            if seq < 5 {
                assert!(p.killed.is_empty(), "killed at {seq}");
            }
            forward(&mut gate);
        }
        assert_eq!(p.killed, vec!["controller-0".to_string()]);
        assert_eq!(r.counters.liveness_failures, vec![1, 0]);
        // Out of charge when declared, not when its exit comes: the fallback at once
        // (the hold has run), and its exit is only an event.
        assert_eq!(r.counters.controller_deaths, vec![1, 0]);
        assert_eq!(r.unattended(), vec![(0, DrivenBy::Fallback)]);
        assert!(!r
            .on_exit(&mut p, &mut gate, "controller-0", "signal: 9", 10)
            .unwrap());
        gate.open(11);
        r.fill_dead(&mut gate, &[0.0, 0.0]);
        assert_eq!(r.counters.fallback_periods, vec![1, 0]);
        assert_eq!(r.counters.held_periods, vec![0, 0]);
    }

    #[test]
    fn a_swap_asked_while_a_failed_controller_is_not_yet_gone_leaves_the_joint_on_its_fallback() {
        // Issue 36 #15: a stopped controller declared failed, a swap asked before its
        // exit is seen: the joint got neither hold nor fallback (the gate kept holding
        // for the failed one) until the replacement took charge.
        let (mut r, mut gate, mut p) = setup(|c| c.failover.hold_periods = Some(3));
        let mut seq = 0;
        while r.counters.liveness_failures[0] == 0 {
            gate.open(seq);
            answer(&mut gate, &r, &p, seq, 1, 2, 2.0); // joint 0 is stopped
            r.judge_liveness(&mut p, &mut gate, seq, true).unwrap();
            forward(&mut gate);
            seq += 1;
            assert!(seq < 10, "never declared failed");
        }
        let new = r
            .request_swap(
                &mut p,
                &mut gate,
                0,
                LawId::Builtin(LawKind::Pbvc2),
                seq,
                "a swap".into(),
                None,
                None,
            )
            .unwrap();
        // Until the replacement is in charge, every period of joint 0 is its fallback.
        let before = r.counters.fallback_periods[0];
        for k in 0..5 {
            gate.open(seq);
            r.on_open(&mut gate, seq).unwrap();
            answer(&mut gate, &r, &p, seq, 1, 2, 2.0);
            r.fill_dead(&mut gate, &[0.0, 0.0]);
            assert!(gate.complete(), "joint 0 unanswered at {seq}");
            assert_eq!(gate.commands()[0], 0.0, "period {k}");
            forward(&mut gate);
            seq += 1;
        }
        assert_eq!(r.counters.fallback_periods[0] - before, 5);
        assert_eq!(r.counters.held_periods, vec![0, 0]);
        // The failed one's exit changes nothing; the replacement is still the shadow.
        assert!(!r
            .on_exit(&mut p, &mut gate, "controller-0", "signal: 9", seq)
            .unwrap());
        assert_eq!(r.shadow_id(0), new);
    }

    #[test]
    fn an_abandoned_replacement_is_retired_and_a_scripted_swap_waits_for_its_time() {
        let (mut r, mut gate, mut p) = setup(|c| {
            c.swaps = vec![ipc_types::config::ScriptedSwap {
                exec: None,
                at_s: 0.5,
                joint: 1,
                law: LawKind::Pbvc2.into(),
            }];
        });
        r.start_due_swaps(&mut p, &mut gate, 499).unwrap();
        assert!(p.started.is_empty());
        r.start_due_swaps(&mut p, &mut gate, 500).unwrap();
        assert_eq!(p.started.len(), 1);
        assert_eq!(p.started[0].law, LawKind::Pbvc2.into());
        r.abandon(&mut p, &mut gate, 1, "not ready in time");
        assert_eq!(p.terminated, vec!["controller-1.r3".to_string()]);
        assert_eq!(r.shadow_id(1), 0);
        // Its exit is a retirement.
        assert!(!r
            .on_exit(&mut p, &mut gate, "controller-1.r3", "exit status: 3", 510)
            .unwrap());
        assert_eq!(r.counters.controller_deaths, vec![0, 0]);
    }

    #[test]
    fn scripted_swaps_that_have_not_taken_charge_are_listed_and_a_requested_one_is_not() {
        let swap = |at_s: f64, joint: usize, law: LawKind| ipc_types::config::ScriptedSwap {
            exec: None,
            at_s,
            joint,
            law: law.into(),
        };
        let (mut r, mut gate, mut p) = setup(|c| {
            c.swaps = vec![swap(0.01, 0, LawKind::Pbvc2), swap(0.02, 0, LawKind::Pbvc1)];
        });
        // Joint 1: a `supervisor swap` still warming up (its client is told, not the
        // verdict).
        swap_to_pbvc2(&mut r, &mut p, &mut gate, 1, REQUESTED);
        // Joint 0's replacement never answers: the second scripted swap waits behind it.
        for seq in 0..30 {
            r.start_due_swaps(&mut p, &mut gate, seq).unwrap();
        }
        assert_eq!(
            r.unfinished_swaps(30),
            vec![
                "joint 0: scripted swap at state 10 (to pbvc2): controller-0.r4 was still warming up since state 10".to_string(),
                "joint 0: scripted swap at state 20 (to pbvc1): not started, its joint's previous replacement was still warming up".to_string(),
            ]
        );
    }
}
