//! The supervisor's loop over iceoryx2.
//!
//! Every wake-up (an event from the plant or a controller, or a timeout) it drains the
//! state subscriber, then the command subscriber, and forwards the plant command as
//! soon as every joint answered — or, in realtime, when the supervisor's own deadline
//! (80 % into the period) passes, holding the joints that did not answer. A command that
//! answers a state not seen yet makes it drain the states first, so a fast controller
//! can never overtake the state it answers.
//!
//! Nothing in the loop allocates: rows are preallocated, messages are fixed-size.

use super::children::Children;
use super::finish::{self, ChildrenEnd, LoopEnd, LoopReport, ROW_APPLIED, ROW_SAMPLED};
use super::launch::{self, Launched};
use super::ports::Ports;
use crate::latency::{HopId, Latency};
use crate::misses::{MissBursts, PeriodStamps};
use crate::recording::{Entry, PeriodRecord};
use crate::simulate::limiter_for;
use crate::telemetry::Progress;
use crate::trace::Row;
use crate::writer::Stream;
use anyhow::{bail, Context};
use controller::trajectory::reference;
use edrm_config::config::{ClockMode, LawId, ValidConfig};
use edrm_os::clock::now_ns;
use edrm_os::signals;
use iceoryx2::port::update_connections::UpdateConnections as _;
use ipc_types::services;
use ipc_types::wait::Waiter;
use std::path::Path;
use std::time::{Duration, Instant};
use supervision::gate::{CommandVerdict, Fate, Gate, Rejection};
use supervision::machine::{Action, Actions, Input, Supervisor};
use supervision::roles::Roles;
use wire::messages::*;

mod drain;
mod watch;

pub use super::finish::{RunCounters, StackOutcome};
pub use super::launch::{StackOptions, STARTUP_TIMEOUT, START_DELAY};
pub use super::Interrupted;

/// Lockstep: how long without any state before the loop is declared stuck.
pub const LOCKSTEP_STALL: Duration = Duration::from_secs(10);
/// How often the loop looks after children, signals and requests, at most.
const HOUSEKEEPING: Duration = Duration::from_millis(20);

/// Runs the configuration as a multi-process stack, writing everything into `out`: the
/// launch, the loop, the shutdown and the records, in that order.
pub fn run_stack(
    cfg: &ValidConfig,
    out: &Path,
    opts: &StackOptions,
) -> anyhow::Result<StackOutcome> {
    // Held until the run's end (dropped on return, however it returns): the cores poll
    // instead of halting while the stack runs (`rt.idle_states`).
    let _idle = edrm_os::idle::hold_for(cfg)
        .with_context(|| format!("holding {} at 0 µs (rt.idle_states = shallow); --idle-states os leaves the idle states to the OS", edrm_os::idle::DEVICE))?;
    let Launched {
        mut ports,
        kids,
        gate,
        roles,
        stream,
        tap,
        start_ns,
        plant_key,
        reserve,
        record_faults,
    } = launch::launch(cfg, out, opts)?;
    for w in edrm_os::rt::apply(cfg, edrm_os::rt::Role::Supervisor) {
        edrm_os::alarm!("supervisor: warning: {w}");
    }
    let desk = ports
        .desk
        .link()
        .context("the control desk's link was taken before the loop")?;
    let mut lp = Loop::new(
        cfg, &ports, desk, gate, roles, kids, stream, tap, start_ns, plant_key, out,
    );
    let (mut ending, loop_allocations) = lp.drive();
    let children = lp.stop(&mut ending);
    let collected = finish::collect(cfg, lp.report(), ending, children, loop_allocations);
    // Children that died hard (SIGKILL) leave their nodes behind: remove them now that
    // every child is gone, so the run leaves nothing in shared memory.
    ports.node.try_cleanup_dead_nodes();
    drop(ports);
    finish::write(cfg, out, collected, reserve, record_faults)
}

/// The loop's state between wake-ups.
pub(super) struct Loop<'a> {
    pub(super) cfg: &'a ValidConfig,
    pub(super) ports: &'a Ports,
    /// The control desk's end: swap requests and status asks
    pub(super) desk: super::desk::Link,
    /// The decisions: the gate, the limiter and the roles (`supervision::machine`)
    pub(super) sup: Supervisor,
    pub(super) rows: Vec<Row>,
    /// Per row: which halves arrived (`ROW_SAMPLED` from state k, `ROW_APPLIED` from
    /// state k + 1); a row missing either (a lost state) is left out of the trace and
    /// the RMS figures, never written as zeros
    pub(super) row_parts: Vec<u8>,
    /// Rows whose applied input is known (= periods completed)
    pub(super) recorded: u64,
    /// The next state sequence expected
    pub(super) expected: u64,
    /// Realtime: the absolute time of period 0 [ns] (the schedule every deadline is on)
    pub(super) start_ns: Option<u64>,
    pub(super) finished: bool,
    pub(super) deadline_misses: u64,
    pub(super) late_commands: u64,
    /// The plant's own guard: inputs it clamped, inputs it refused (from its states)
    pub(super) plant_guard: (u64, u64),
    /// Per-period stamps along the chain (preallocated), to classify misses
    pub(super) stamps: Vec<PeriodStamps>,
    pub(super) bursts: MissBursts,
    pub(super) fault_states: u64,
    pub(super) lost_states: u64,
    pub(super) last_state_at: Instant,
    pub(super) waiter: Waiter,
    pub(super) latency: Latency,
    /// Publish time of the previous state [ns] (for the loop hop)
    pub(super) prev_state_publish_ns: u64,
    /// Plant wake-up of the previous state [ns] (for the period)
    pub(super) prev_wake_ns: u64,
    /// Sequence and publish time of the last plant command forwarded
    pub(super) last_forward: (u64, u64),
    /// Allocations inside iceoryx2's loans (see `services::send`)
    pub(super) loan_allocations: u64,
    /// Plant commands forwarded before the allocation count began (its second period)
    pub(super) forwarded_before_count: u64,
    /// Allocations while taking note of children that exited (see `reap`)
    pub(super) event_allocations: u64,
    pub(super) kids: Children,
    pub(super) out: std::path::PathBuf,
    /// Rows, events and counter snapshots on their way to disk while the run lasts
    pub(super) stream: Stream,
    /// Every hop sample, also on its way to the telemetry
    pub(super) tap: crate::telemetry::Tap,
    /// Realtime: the state count when the plant was first found silent
    pub(super) plant_silent_at: Option<u64>,
    /// The plant's key: every plant command is tagged with it
    pub(super) plant_key: wire::auth::Key,
    /// Foreign processes on the command service
    pub(super) strangers: super::strangers::Strangers,
}

impl<'a> Loop<'a> {
    /// Stops the plant, answers pending swaps, lets every child exit (after a completed run
    /// they do by themselves; otherwise they are told to at once) and ends the rest. A
    /// child that failed at the end turns a completed run into a failed one.
    pub(super) fn stop(&mut self, ending: &mut LoopEnd) -> ChildrenEnd {
        let mut stop = PlantCommand::new(PlantKind::Stop);
        stop.publish_ns = now_ns();
        stop.tag = wire::auth::tag_plant(&self.plant_key, &stop);
        if let Ok(s) = self.ports.to_plant.loan_uninit() {
            let _ = s.write_payload(stop).send();
        }
        self.ports.bells.ring(ipc_types::bells::Wake::Plant);
        let completed = matches!(ending, LoopEnd::Completed);
        let grace = if completed {
            Duration::from_secs(10)
        } else {
            Duration::ZERO
        };
        self.answer_pending_at_end();
        let mut kids = std::mem::take(&mut self.kids);
        // What is left in its place (and ends orphans when dropped) knows the children
        // beside the stack too.
        self.kids.adopted = kids.adopted.clone();
        let failed = kids.finish(grace);
        if completed {
            // Exit code 3: a controller stopped on request (a retired one) before the end.
            if let Some(exit) = failed.iter().find(|e| e.status.code() != Some(3)) {
                *ending = LoopEnd::Failed(anyhow::anyhow!(
                    "{exit}; see {}/{}.log",
                    self.out.display(),
                    exit.name
                ));
            }
        }
        ChildrenEnd {
            cgroups: std::mem::take(&mut kids.cgroup_usage),
            orphans_killed: kids.orphans_killed,
        }
    }

    /// The loop's counts, stamps and rows for the end of the run (the loop, its ports
    /// and remaining children are dropped).
    pub(super) fn report(self) -> LoopReport {
        let n = self.cfg.joints();
        let unfinished = self.sup.roles().unfinished_swaps(self.recorded);
        let (gate, limiter, mut roles) = self.sup.into_parts();
        roles.counters.unfinished_swaps = unfinished;
        LoopReport {
            recorded: self.recorded,
            rows: self.rows,
            row_parts: self.row_parts,
            clamped: limiter.clamped(n).to_vec(),
            bursts: self.bursts,
            stamps: self.stamps,
            latency: self.latency,
            gate: gate.counters().clone(),
            events_not_streamed: roles.events_not_streamed(),
            roles: roles.counters,
            deadline_misses: self.deadline_misses,
            late_commands: self.late_commands,
            plant_guard: self.plant_guard,
            fault_states: self.fault_states,
            lost_states: self.lost_states,
            loan_allocations: self.loan_allocations,
            forwarded_before_count: self.forwarded_before_count,
            listing_allocations: self.strangers.listing_allocations,
            event_allocations: self.event_allocations,
            strangers: self.strangers.seen,
            stream: self.stream,
        }
    }

    /// The loop of a launched stack, every buffer reserved for the whole run.
    #[allow(clippy::too_many_arguments)]
    fn new(
        cfg: &'a ValidConfig,
        ports: &'a Ports,
        desk: super::desk::Link,
        gate: Gate,
        roles: Roles,
        kids: Children,
        stream: Stream,
        tap: crate::telemetry::Tap,
        start_ns: Option<u64>,
        plant_key: wire::auth::Key,
        out: &Path,
    ) -> Self {
        let periods = cfg.periods() as usize;
        desk.running();
        Loop {
            cfg,
            ports,
            desk,
            sup: Supervisor::new(cfg, gate, limiter_for(cfg), roles),
            rows: unanswered_rows(periods),
            row_parts: vec![0; periods],
            recorded: 0,
            expected: 0,
            start_ns,
            finished: false,
            deadline_misses: 0,
            late_commands: 0,
            plant_guard: (0, 0),
            // Realtime runs time each period (and the final state).
            stamps: match cfg.mode {
                ClockMode::Realtime => vec![PeriodStamps::default(); periods + 1],
                ClockMode::Lockstep => Vec::new(),
            },
            bursts: MissBursts::default(),
            fault_states: 0,
            lost_states: 0,
            last_state_at: Instant::now(),
            waiter: Waiter::from_config(cfg),
            latency: Latency::new(cfg.joints()),
            prev_state_publish_ns: 0,
            prev_wake_ns: 0,
            last_forward: (u64::MAX, 0),
            loan_allocations: 0,
            forwarded_before_count: 0,
            event_allocations: 0,
            kids,
            out: out.to_path_buf(),
            stream,
            tap,
            plant_silent_at: None,
            plant_key,
            strangers: Default::default(),
        }
    }

    /// Runs periods until the run ends; returns how, and the heap allocations of the
    /// loop from its second period on (iceoryx2's own loans excepted).
    fn drive(&mut self) -> (LoopEnd, u64) {
        let mut allocations_at_start = None;
        let mut last_check = Instant::now();
        let ending = loop {
            if allocations_at_start.is_none() && self.expected >= 2 {
                // From the second period on, the loop must not allocate.
                allocations_at_start = Some(edrm_os::alloc::allocations());
                edrm_os::alloc::trap(true);
                self.loan_allocations = 0;
                self.forwarded_before_count = self.last_forward.0.wrapping_add(1);
                self.event_allocations = 0;
                self.kids.arrival_allocations = 0;
                self.strangers.listing_allocations = 0;
            }
            if let Err(e) = self.step() {
                break LoopEnd::Failed(e);
            }
            if self.finished {
                break LoopEnd::Completed;
            }
            self.wait();
            // Housekeeping at most every 20 ms: children, signals, a stuck lockstep loop.
            // In realtime never while a period's commands are being gathered (it may
            // start a process for a live swap, or reap one): once the command is out.
            let quiet = self.cfg.mode == ClockMode::Lockstep || !self.sup.gate().pending();
            if quiet && last_check.elapsed() >= HOUSEKEEPING {
                last_check = Instant::now();
                if let Some(end) = self.housekeeping() {
                    break end;
                }
            }
        };
        edrm_os::alloc::trap(false);
        let total = allocations_at_start
            .map(|a| edrm_os::alloc::allocations() - a)
            .unwrap_or(0);
        // Children that came or went (exits, spares taken in) are events, apart.
        self.event_allocations += self.kids.arrival_allocations;
        let apart =
            self.loan_allocations + self.strangers.listing_allocations + self.event_allocations;
        (ending, total - apart.min(total))
    }
}

impl Loop<'_> {
    fn step(&mut self) -> anyhow::Result<()> {
        self.drain_states()?;
        self.drain_commands()?;
        if self.cfg.mode == ClockMode::Realtime {
            // Past the forward deadline: standbys stand in, the rest is held.
            let acts = self
                .sup
                .on(&mut self.kids, Input::Tick { now_ns: now_ns() })?;
            self.carry_out(acts)?;
            if self.expected > 0 {
                // Once the period's command is out, there is time to start processes
                // (in lockstep `forward` starts them, at the very state they are due).
                let due = Input::Due {
                    seq: self.expected - 1,
                };
                let acts = self.sup.on(&mut self.kids, due)?;
                self.carry_out(acts)?;
            }
        }
        Ok(())
    }

    /// Waits for a command (the controllers wake this process), for the forward
    /// deadline of the open state, or — realtime, no state open — for the forward
    /// deadline of the next state: the plant does not wake this process for a state
    /// published on time, so the deadline is computed from the schedule. A state
    /// published after its forward deadline wakes it (the plant notifies then).
    fn wait(&self) {
        let now = now_ns();
        // Nothing due: wake now and then for housekeeping (realtime every 10 ms, so a
        // silent plant is noticed within a few checks).
        let idle_ns = if self.start_ns.is_some() {
            10_000_000
        } else {
            50_000_000
        };
        let mut until = now + idle_ns;
        if self.sup.gate().pending() {
            if let Some(t) = self.sup.forward_by_ns() {
                until = until.min(t);
            }
        } else if let Some(start_ns) = self.start_ns {
            let next = self
                .cfg
                .forward_by_ns(start_ns + self.expected * self.cfg.period_ns());
            if next > now {
                until = until.min(next);
            }
        }
        let p = self.ports;
        self.waiter.wait(
            p.bells.bell(ipc_types::bells::Wake::Supervisor),
            || p.states.has_samples().unwrap_or(true) || p.commands.has_samples().unwrap_or(true),
            until,
        );
    }
}

/// The trace's rows of `periods` periods before any is answered: a period whose command
/// is never forwarded (an overdue state after a stall) keeps NaN as its commanded
/// input: no command, not 0 V.
fn unanswered_rows(periods: usize) -> Vec<Row> {
    vec![
        Row {
            cmd: [f64::NAN; edrm_config::MAX_JOINTS],
            ..Row::default()
        };
        periods
    ]
}
