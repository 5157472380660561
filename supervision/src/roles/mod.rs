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

use crate::gate::{Gate, BUMP_WINDOW};
use crate::host::{EventStream, Host};
use crate::spec::ControllerSpec;
use edrm_config::config::{Fallback, LawId, LawKind, RunConfig};
use edrm_config::MAX_JOINTS;
use serde::Serialize;
use std::time::Instant;
use wire::messages::{EventKind, EventTags, Roster, Severity};
use wire::status_report::{ControllerRole, DrivenBy};

mod liveness;
pub mod records;
mod spares;
mod standby;
mod swap;
#[cfg(test)]
mod tests;

use records::{FailoverRecord, RefusedSwap, RoleCounters, SwapRecord};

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
const _: () = assert!(WARM_PERIODS + SWITCH_LEAD <= edrm_config::config::MIN_SWAP_PERIODS);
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
    /// (the stack: `edrm_os::rt::raise_from_idle`); why not, if it could not.
    fn raise(&mut self, name: &str) -> Result<(), String>;
    /// Lifts child `name`, a controller in charge, to the normal class at nice 0 if it
    /// runs quieter (the stack: `edrm_os::rt::lift_if_quiet`): whether it was lifted, or why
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
    /// Hands spare `spare` its assignment `line` (`wire::spare::Assignment`): it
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

/// A warm spare of the run, waiting (see `wire::spare`).
#[derive(Debug, Clone)]
struct SpareSlot {
    id: u64,
    name: String,
    /// The executable it runs; none: the stack's own controller
    exe: Option<std::path::PathBuf>,
    key: wire::auth::Key,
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
    pub key: wire::auth::Key,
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
fn ms_between(t: Instant, now: Instant) -> f64 {
    now.saturating_duration_since(t).as_secs_f64() * 1e3
}

/// Who drives a joint ([`Roles::joint_view`]).
pub struct JointView<'a> {
    /// The controller in charge: process name, instance id, law
    pub active: Option<(&'a str, u64, &'a LawId)>,
    /// Its shadow: process name, instance id, law, whether it is a standby
    pub shadow: Option<(&'a str, u64, &'a LawId, bool)>,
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
    events: Option<Box<dyn EventStream>>,
    /// The clock, keys, stderr and OS fact the roles are given
    host: Host,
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

/// Each joint's first controller in charge ([`ControllerSpec::first`], as the launch
/// starts them), named in `roster` as its active and previous one.
fn first_roles(cfg: &RunConfig, roster: &mut Roster, host: &Host) -> Vec<JointRoles> {
    // The centralised law (45) is one process (one key) for every joint.
    let central = (!cfg.voltage_input())
        .then(|| ControllerSpec::first(LawKind::Torque.into(), 0, (host.new_key)()));
    (0..cfg.joints())
        .map(|j| {
            let first = central
                .clone()
                .unwrap_or_else(|| ControllerSpec::first(cfg.law_of(j), j, (host.new_key)()));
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
        .collect()
}

/// The stack file's scripted swaps as (period, joint, law, executable), the soonest
/// last (the roles pop them off the end).
fn scripted_swaps(cfg: &RunConfig) -> Vec<(u64, usize, LawId, Option<std::path::PathBuf>)> {
    let mut due: Vec<_> = cfg
        .swaps
        .iter()
        .map(|s| {
            let at = (s.at_s * cfg.rate_hz as f64).round() as u64;
            (at, s.joint, s.law.clone(), s.exec.clone())
        })
        .collect();
    due.sort_by_key(|s| std::cmp::Reverse(s.0));
    due
}

/// The run's spare pools: the built-in controller's, then one per executable that keeps
/// spares (`joints[j].exec`, `failover.spares_exec`).
fn spare_pools(cfg: &RunConfig) -> Vec<SparePool> {
    std::iter::once(SparePool {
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
    .collect()
}

impl Roles {
    /// Roles with each joint's first controller in charge ([`ControllerSpec::first`], as
    /// the launch starts them), in the world `host` gives them.
    pub fn new(cfg: &RunConfig, host: Host) -> Self {
        let n = cfg.joints();
        let mut roster = Roster {
            version: 1,
            from_seq: 0,
            active: [0; MAX_JOINTS],
            prev_active: [0; MAX_JOINTS],
            standby: [0; MAX_JOINTS],
            spares: [0; MAX_JOINTS],
        };
        let joints = first_roles(cfg, &mut roster, &host);
        let swaps_due = scripted_swaps(cfg);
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
            host,
            spares: Vec::new(),
            pools: spare_pools(cfg),
            spares_paused: (0, 1),
            spare_loss_window: LossWindow::new(MAX_SPARE_RESPAWNS, cfg.rate_hz),
            standby_loss_windows: vec![LossWindow::new(MAX_STANDBY_RESPAWNS, cfg.rate_hz); n],
            retiring_of_swap: Vec::new(),
            condemned: Vec::new(),
            retire_due: Vec::new(),
            counters: RoleCounters::of_joints(n),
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
    pub fn log(&mut self, severity: Severity, msg: String) {
        self.declare(severity, EventTags::default(), msg);
    }

    /// Logs `msg` with what it declares for a program (`tags`: the soak's checker reads
    /// these, never the wording). With `EDRM_REWORD_EVENTS=1` in the environment (a
    /// test's), the text is replaced by one that shares no word with it, so a test can
    /// show that nothing reads the wording.
    pub fn declare(&mut self, severity: Severity, tags: EventTags, msg: String) {
        let msg = reworded(msg, self.counters.events.len());
        (self.host.say)(severity, &msg);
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
                    let mut spec = ControllerSpec::first(a.law.clone(), j, a.key);
                    spec.exe = a.exe.clone();
                    spec.gains = a.gains.clone();
                    specs.push(spec);
                }
            }
        }
        specs
    }

    /// The key of instance `id` among the controllers in charge, if it is one.
    pub fn key_of_active(&self, joint: usize) -> Option<(u64, wire::auth::Key)> {
        self.joints[joint].active.as_ref().map(|a| (a.id, a.key))
    }

    /// Streams every later event to `sink` as well (`events.log`).
    pub fn stream_events(&mut self, sink: Box<dyn EventStream>) {
        self.events = Some(sink);
    }

    /// Events that did not fit in the stream's ring.
    pub fn events_not_streamed(&self) -> u64 {
        self.events.as_ref().map_or(0, |s| s.not_streamed())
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

    /// Whether any joint has a shadow (a replacement warming up, or a standby).
    pub fn has_shadow(&self) -> bool {
        self.joints.iter().any(|j| j.shadow.is_some())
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
