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
use super::gate::{CommandVerdict, Fate, Gate, Rejection};
use super::launch::{self, Launched};
use super::ports::Ports;
use super::roles::Roles;
use super::service::PendingSwap;
use crate::latency::{HopId, Latency};
use crate::misses::{MissBursts, PeriodStamps};
use crate::recording::{Entry, PeriodRecord};
use crate::simulate::limiter_for;
use crate::telemetry::Progress;
use crate::trace::Row;
use crate::writer::Stream;
use anyhow::{bail, Context};
use controller::trajectory::reference;
use iceoryx2::port::update_connections::UpdateConnections as _;
use ipc_types::config::{ClockMode, LawId, ValidConfig};
use ipc_types::messages::*;
use ipc_types::os::clock::now_ns;
use ipc_types::os::signals;
use ipc_types::services;
use ipc_types::wait::Waiter;
use std::path::Path;
use std::time::{Duration, Instant};

pub use super::finish::{RunCounters, StackOutcome};
pub use super::launch::{StackOptions, STARTUP_TIMEOUT, START_DELAY};
pub use super::service::SWAP_TIMEOUT;
pub use super::Interrupted;

/// Lockstep: how long the loop waits for a shadow's answer (the controllers in charge
/// having answered) before the shadow is abandoned.
pub const LOCKSTEP_SHADOW_WAIT: Duration = Duration::from_secs(3);

/// Realtime: how long a shadow may stay silent (no answer to any state) before it is
/// abandoned (see `drop_silent_shadows`).
pub const SHADOW_SILENCE: Duration = Duration::from_secs(3);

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
    let _idle = ipc_types::os::idle::hold_for(cfg)
        .with_context(|| format!("holding {} at 0 µs (rt.idle_states = shallow); --idle-states os leaves the idle states to the OS", ipc_types::os::idle::DEVICE))?;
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
    for w in ipc_types::os::rt::apply(cfg, ipc_types::os::rt::Role::Supervisor) {
        ipc_types::alarm!("supervisor: warning: {w}");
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
    pub(super) gate: Gate,
    pub(super) limiter: crate::limits::Limiter,
    pub(super) rows: Vec<Row>,
    /// Per row: which halves arrived (`ROW_SAMPLED` from state k, `ROW_APPLIED` from
    /// state k + 1); a row missing either (a lost state) is left out of the trace and
    /// the RMS figures, never written as zeros
    pub(super) row_parts: Vec<u8>,
    /// Rows whose applied input is known (= periods completed)
    pub(super) recorded: u64,
    /// The next state sequence expected
    pub(super) expected: u64,
    /// Realtime: when the open state must be forwarded at the latest [ns]
    pub(super) forward_by_ns: Option<u64>,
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
    /// When the last accepted command arrived [ns] (sent on as `last_cmd_recv_ns`)
    pub(super) last_accept_ns: u64,
    pub(super) roles: Roles,
    pub(super) kids: Children,
    pub(super) out: std::path::PathBuf,
    /// q̇ of the open state (for the damping fallback)
    pub(super) open_qd: [f64; ipc_types::MAX_JOINTS],
    /// The state whose dead joints were filled
    pub(super) filled_for: Option<u64>,
    /// Live swap requests waiting for their new controller to take over
    pub(super) pending_control: Vec<PendingSwap>,
    /// `supervisor swap --prepare` requests in progress
    pub(super) pending_prepares: Vec<super::service::PendingPrepare>,
    /// Rows, events and counter snapshots on their way to disk while the run lasts
    pub(super) stream: Stream,
    /// Every hop sample, also on its way to the telemetry
    pub(super) tap: crate::telemetry::Tap,
    /// Realtime: the state count when the plant was first found silent
    pub(super) plant_silent_at: Option<u64>,
    /// The plant's key: every plant command is tagged with it
    pub(super) plant_key: ipc_types::auth::Key,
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
        stop.tag = ipc_types::auth::tag_plant(&self.plant_key, &stop);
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
    pub(super) fn report(mut self) -> LoopReport {
        let n = self.cfg.joints();
        self.roles.counters.unfinished_swaps = self.roles.unfinished_swaps(self.recorded);
        LoopReport {
            recorded: self.recorded,
            rows: self.rows,
            row_parts: self.row_parts,
            clamped: self.limiter.clamped(n).to_vec(),
            bursts: self.bursts,
            stamps: self.stamps,
            latency: self.latency,
            gate: self.gate.counters().clone(),
            events_not_streamed: self.roles.events_not_streamed(),
            roles: self.roles.counters,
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
        plant_key: ipc_types::auth::Key,
        out: &Path,
    ) -> Self {
        let periods = cfg.periods() as usize;
        desk.running();
        Loop {
            cfg,
            ports,
            desk,
            gate,
            limiter: limiter_for(cfg),
            // A period whose command is never forwarded (an overdue state after a
            // stall) keeps NaN as its commanded input: no command, not 0 V.
            rows: vec![
                Row {
                    cmd: [f64::NAN; ipc_types::MAX_JOINTS],
                    ..Row::default()
                };
                periods
            ],
            row_parts: vec![0; periods],
            recorded: 0,
            expected: 0,
            forward_by_ns: None,
            start_ns,
            finished: false,
            deadline_misses: 0,
            late_commands: 0,
            plant_guard: (0, 0),
            stamps: if cfg.mode == ClockMode::Realtime {
                vec![PeriodStamps::default(); periods + 1]
            } else {
                Vec::new()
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
            last_accept_ns: 0,
            roles,
            kids,
            out: out.to_path_buf(),
            open_qd: [0.0; ipc_types::MAX_JOINTS],
            filled_for: None,
            pending_control: Vec::new(),
            pending_prepares: Vec::new(),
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
                allocations_at_start = Some(ipc_types::os::alloc::allocations());
                ipc_types::os::alloc::trap(true);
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
            let quiet = self.cfg.mode == ClockMode::Lockstep || !self.gate.pending();
            if quiet && last_check.elapsed() >= HOUSEKEEPING {
                last_check = Instant::now();
                if let Some(end) = self.housekeeping() {
                    break end;
                }
            }
        };
        ipc_types::os::alloc::trap(false);
        let total = allocations_at_start
            .map(|a| ipc_types::os::alloc::allocations() - a)
            .unwrap_or(0);
        // Children that came or went (exits, spares taken in) are events, apart.
        self.event_allocations += self.kids.arrival_allocations;
        let apart =
            self.loan_allocations + self.strangers.listing_allocations + self.event_allocations;
        (ending, total - apart.min(total))
    }

    /// Between periods: the counter snapshot, signals, children, requests, and the
    /// watch on the plant. Returns how the run ends, if it must.
    fn housekeeping(&mut self) -> Option<LoopEnd> {
        self.send_progress();
        self.look_for_strangers();
        if signals::termination_requested() {
            return Some(LoopEnd::Interrupted(signals::signal()));
        }
        if let Err(e) = self.reap() {
            return Some(LoopEnd::Failed(e));
        }
        self.control();
        if self.roles.refresh_roster() {
            // A standby or spare that came or went is an event, not the steady state:
            // the publish connects the roster to the newcomers' subscribers here, in
            // housekeeping once the period's command is out, and what that allocates is
            // counted apart.
            let before = ipc_types::os::alloc::allocations();
            let sent = self.send_roster(&mut 0);
            self.event_allocations += ipc_types::os::alloc::allocations() - before;
            if let Err(e) = sent {
                return Some(LoopEnd::Failed(e));
            }
        }
        let shadows = match self.cfg.mode {
            ClockMode::Lockstep => self.drop_stuck_shadows(),
            ClockMode::Realtime => self.drop_silent_shadows(),
        };
        if let Err(e) = shadows {
            return Some(LoopEnd::Failed(e));
        }
        if self.cfg.mode == ClockMode::Lockstep && self.last_state_at.elapsed() > LOCKSTEP_STALL {
            return Some(LoopEnd::Failed(anyhow::anyhow!(
                "lockstep loop stalled: no state for {LOCKSTEP_STALL:?}"
            )));
        }
        self.watch_plant().map(LoopEnd::Failed)
    }

    /// Lockstep: a shadow that has not answered the open state for
    /// [`LOCKSTEP_SHADOW_WAIT`] while every controller in charge has (hung, or never came
    /// up) is abandoned, so it cannot hold the loop. The only case where a lockstep run's
    /// swap timing depends on the clock, and it is a fault.
    fn drop_stuck_shadows(&mut self) -> anyhow::Result<()> {
        let stuck = self.gate.pending()
            && self.last_state_at.elapsed() > LOCKSTEP_SHADOW_WAIT
            && (0..self.cfg.joints()).all(|j| self.gate.answered(j));
        if !stuck {
            return Ok(());
        }
        let missing = self.gate.shadows_missing();
        for j in 0..self.cfg.joints() {
            if missing & (1 << j) != 0 {
                let why = format!(
                    "FAULT: no answer to state {} within {LOCKSTEP_SHADOW_WAIT:?} in lockstep",
                    self.expected.saturating_sub(1)
                );
                self.roles.abandon(&mut self.kids, &mut self.gate, j, &why);
            }
        }
        self.after_roles(false)
    }

    /// Realtime: a shadow (a replacement starting, or a standby) that has answered none
    /// of the last [`SHADOW_SILENCE`] of states is abandoned, as lockstep abandons one
    /// after [`LOCKSTEP_SHADOW_WAIT`]: a candidate that never speaks (a wrong
    /// executable, a hung start) cannot hold its joint's swap slot, and its client is
    /// told at once. The plant publishes every period, so states count time.
    fn drop_silent_shadows(&mut self) -> anyhow::Result<()> {
        let limit = (SHADOW_SILENCE.as_secs_f64() * self.cfg.rate_hz as f64) as u64;
        let mut changed = false;
        for j in 0..self.cfg.joints() {
            self.roles
                .watch_shadow(&self.gate, j, self.expected.saturating_sub(1));
            let silent = self.gate.shadow_silent_states(j);
            if silent < limit {
                continue;
            }
            let why = format!(
                "FAULT: no answer to any of {silent} states ({:.1} s) in realtime",
                silent as f64 / self.cfg.rate_hz as f64
            );
            self.roles.abandon(&mut self.kids, &mut self.gate, j, &why);
            changed = true;
        }
        if changed {
            self.after_roles(false)?;
        }
        Ok(())
    }

    /// Realtime: the plant is watched too. Silent for `miss_limit` periods, and still
    /// silent at the next check (so a stall of the whole machine, after which the plant
    /// catches up at once, is not mistaken for it): the run ends with a fault, which
    /// stops the controllers.
    fn watch_plant(&mut self) -> Option<anyhow::Error> {
        let silence = self.last_state_at.elapsed();
        let limit =
            Duration::from_nanos(self.cfg.miss_limit_periods() as u64 * self.cfg.period_ns())
                .max(HOUSEKEEPING);
        if self.cfg.mode != ClockMode::Realtime || silence <= limit {
            self.plant_silent_at = None;
            return None;
        }
        if self.plant_silent_at != Some(self.expected) {
            self.plant_silent_at = Some(self.expected);
            return None;
        }
        Some(anyhow::anyhow!(
            "the plant published no state for {:.0} ms ({} periods; --miss-limit {}) after state {}: it is stopped or hung; stopping the controllers; see {}/plant.log",
            silence.as_secs_f64() * 1e3,
            silence.as_nanos() as u64 / self.cfg.period_ns(),
            self.cfg.miss_limit_periods(),
            self.expected.saturating_sub(1),
            self.out.display()
        ))
    }
}

impl Loop<'_> {
    /// What state `s` says of its period's stamps and of the period before it (its
    /// outcome, and the plant's receipt of its command).
    fn note_stamps(&mut self, s: &JointState) {
        if s.seq >= 1 {
            let missed = s.missed_previous();
            self.bursts.record(s.seq - 1, missed);
            if let Some(p) = self.stamps.get_mut(s.seq as usize - 1) {
                p.missed = missed;
                p.fault = s.is_fault();
                // The plant's receipt of period k − 1's command (0 when none came).
                p.plant_recv_ns = s.cmd_recv_ns;
            }
        }
        if let Some(p) = self.stamps.get_mut(s.seq as usize) {
            p.deadline_ns = s.deadline_ns;
            p.wake_ns = s.wake_ns;
            p.publish_ns = s.publish_ns;
        }
    }

    fn drain_states(&mut self) -> anyhow::Result<()> {
        let n = self.cfg.joints();
        let periods = self.cfg.periods();
        while let Some(sample) = self.ports.states.receive().context("receiving states")? {
            let s = *sample;
            drop(sample);
            self.stream.record(Entry::State(s));
            self.last_state_at = Instant::now();
            if s.seq > self.expected {
                self.lost_states += s.seq - self.expected;
                // The outcome of the lost periods is unknown: a burst ends here.
                self.bursts.close();
            }
            self.expected = s.seq + 1;
            self.deadline_misses = s.deadline_misses;
            self.late_commands = s.late_commands;
            self.plant_guard = (s.guard_clamped, s.guard_refused);
            self.note_stamps(&s);
            if s.is_fault() {
                self.fault_states += 1;
            }
            self.record_latency(&s);
            // State k carries the input applied over period k − 1: that row is complete.
            if s.seq >= 1 && s.seq - 1 < periods {
                let row = &mut self.rows[(s.seq - 1) as usize];
                row.applied[..n].copy_from_slice(&s.applied[..n]);
                self.row_parts[(s.seq - 1) as usize] |= ROW_APPLIED;
                self.recorded = self.recorded.max(s.seq);
                // Nothing writes the row after this: it goes to disk as it will be in
                // the trace written at the end (a row missing its sample half is left
                // out of both).
                if self.row_parts[(s.seq - 1) as usize] == ROW_SAMPLED | ROW_APPLIED {
                    self.stream.push_row(&self.rows[(s.seq - 1) as usize]);
                }
            }
            if s.diverged() {
                let what = plant::divergence(&s.q_rad, &s.qd_rad_s, &s.ia_a, n)
                    .map_or_else(|| "a value out of range".to_string(), |d| d.to_string());
                bail!(
                    "the plant's state diverged at period {} (t = {:.3} s): {what}; the plant stopped integrating. The loop or the integration is unstable, or an input (the disturbance) is beyond the motors: check the gains, --rate-hz, --substeps and the disturbance",
                    s.seq,
                    s.t_s
                );
            }
            if s.is_final() || s.seq >= periods {
                self.finished = true;
                continue;
            }
            self.row_parts[s.seq as usize] |= ROW_SAMPLED;
            let row = &mut self.rows[s.seq as usize];
            row.t_s = s.t_s;
            let qd = reference(self.cfg.scenario, s.t_s).q_rad;
            for j in 0..n {
                row.qd_rad[j] = qd;
                row.q_rad[j] = s.q_rad[j];
                row.ia_a[j] = s.ia_a[j];
            }
            self.gate.open(s.seq);
            self.forward_by_ns = (self.cfg.mode == ClockMode::Realtime)
                .then(|| self.cfg.forward_by_ns(s.deadline_ns));
            self.open_qd = s.qd_rad_s;
            let roster_changed = self.roles.on_open(&mut self.gate, s.seq)?;
            self.after_roles(roster_changed)?;
        }
        Ok(())
    }

    /// The hops a state closes: the plant's wake-up, and the command of the previous
    /// period (sent by us, received by the plant when it stamped `cmd_recv_ns`).
    fn record_latency(&mut self, s: &JointState) {
        if s.deadline_ns != 0 {
            self.hop(HopId::WakeLate, s.wake_ns.saturating_sub(s.deadline_ns));
            if s.seq > 0 && self.prev_wake_ns != 0 {
                self.hop(HopId::Period, s.wake_ns.saturating_sub(self.prev_wake_ns));
            }
        }
        let answered = s.seq > 0 && s.applied_seq == s.seq - 1 && !s.missed_previous();
        if answered
            && s.cmd_recv_ns != 0
            && self.last_forward.0 == s.seq - 1
            && self.last_forward.1 != 0
        {
            self.hop(
                HopId::SupervisorToPlant,
                s.cmd_recv_ns.saturating_sub(self.last_forward.1),
            );
        }
        // The loop's latency, for every period (no coordinated omission): state k − 1
        // published → its command read by the plant; for a missed period its late
        // receipt (the plant stamps it), or, when nothing came, the plant's next wake-up
        // (a lower bound: the command had still not come).
        if s.seq > 0 && self.prev_state_publish_ns != 0 {
            let recv = if answered || s.cmd_recv_ns > self.prev_state_publish_ns {
                s.cmd_recv_ns
            } else {
                s.wake_ns
            };
            if recv != 0 {
                self.hop(HopId::Loop, recv.saturating_sub(self.prev_state_publish_ns));
            }
        }
        self.prev_state_publish_ns = s.publish_ns;
        self.prev_wake_ns = s.wake_ns;
    }

    /// Records one hop sample: into the run's histogram and to the telemetry.
    fn hop(&mut self, hop: HopId, ns: u64) {
        if let Some(h) = self.latency.hop_mut(hop) {
            h.record(ns);
            self.tap.push(hop, ns);
        }
    }

    fn drain_commands(&mut self) -> anyhow::Result<()> {
        while let Some(sample) = self
            .ports
            .commands
            .receive()
            .context("receiving commands")?
        {
            let recv_ns = now_ns();
            let c = *sample;
            let publisher = sample.header().publisher_id();
            drop(sample);
            let j = c.joint as usize;
            if j < self.cfg.joints() {
                self.hop(
                    HopId::StateToController(j),
                    c.recv_ns.saturating_sub(c.state_publish_ns),
                );
                self.hop(HopId::Compute(j), c.compute_ns);
                self.hop(
                    HopId::ControllerToSupervisor(j),
                    recv_ns.saturating_sub(c.publish_ns),
                );
            }
            if c.seq >= self.expected {
                // Answers a state this loop has not read yet: read it first.
                self.drain_states()?;
            }
            let verdict = self.gate.offer(&c);
            if verdict == CommandVerdict::Accepted {
                self.last_accept_ns = recv_ns;
            }
            if let CommandVerdict::Rejected(why) = verdict {
                self.stream.record(Entry::Rejected(c, why, recv_ns));
                self.report_first(&c, publisher, why);
            }
            // The chain's stamps of the period this command answers, also when it came
            // too late for the gate (stale), so a miss can be traced to its hop.
            if matches!(
                verdict,
                CommandVerdict::Accepted | CommandVerdict::Rejected(Rejection::Stale)
            ) {
                if let Some(p) = self.stamps.get_mut(c.seq as usize) {
                    p.ctrl_recv_ns = p.ctrl_recv_ns.max(c.recv_ns);
                    p.ctrl_publish_ns = p.ctrl_publish_ns.max(c.publish_ns);
                    p.sup_recv_ns = p.sup_recv_ns.max(recv_ns);
                }
            }
            if self.gate.complete() {
                self.forward()?;
            }
        }
        Ok(())
    }

    /// A process not of this stack that opened a port on the command service is an
    /// event the moment it is seen (checked when the number of ports changes).
    fn look_for_strangers(&mut self) {
        let seq = self.expected.saturating_sub(1);
        for s in self.strangers.scan(&self.ports.cmd_svc, seq) {
            let tags = ipc_types::messages::EventTags {
                joint: None,
                tags: vec![(
                    ipc_types::messages::EventKind::Stranger,
                    format!("pid {}", s.pid),
                )],
            };
            self.roles.declare(Severity::Security, tags, format!(
                "SECURITY: {} opened a {} on the run's command service at state {seq}; it is not part of this stack (its commands cannot move a joint: they fail authentication; see RELIABILITY.md for keeping other processes out)",
                s.describe(),
                s.ports
            ));
        }
    }

    /// The first command of each joint refused as forged (claims an instance without
    /// its key: another process, or a command altered in shared memory) or as from an
    /// unknown instance is an event naming the claimed instance, the publishing port and
    /// the foreign processes on the command service; every one is counted by the gate.
    fn report_first(
        &mut self,
        c: &VoltageCommand,
        publisher: impl std::fmt::Debug,
        why: Rejection,
    ) {
        let j = (c.joint as usize).min(self.cfg.joints() - 1);
        let g = self.gate.counters();
        let (count, counter) = match why {
            Rejection::Forged => (g.rejected_forged[j], "gate.rejected_forged"),
            Rejection::UnknownInstance => (
                g.rejected_unknown_instance[j],
                "gate.rejected_unknown_instance",
            ),
            _ => return,
        };
        // Only the first is told (and only then formatted: the loop allocates nothing for
        // the others).
        if count != 1 {
            return;
        }
        let what = if why == Rejection::Forged {
            format!("FAULT: a command claiming instance {} for state {} failed authentication (not its key: another process, or altered in shared memory)", c.instance_id, c.seq)
        } else {
            format!(
                "a command for state {} claims instance {}, which this run never registered",
                c.seq, c.instance_id
            )
        };
        self.look_for_strangers();
        let severity = if why == Rejection::Forged {
            Severity::Fault
        } else {
            Severity::Warning
        };
        self.roles.log(severity, format!(
            "joint {j}: {what}; publisher {publisher:?}; foreign processes on the command service: [{}]; refused, as every such command is (counted in {counter})",
            self.strangers.describe()
        ));
    }

    /// A snapshot of the counters for `progress.json` (copies into fixed arrays).
    fn send_progress(&mut self) {
        if !self.stream.progress_due() {
            return;
        }
        let n = self.cfg.joints().min(ipc_types::MAX_JOINTS);
        let copy = |v: &[u64]| {
            let mut a = [0u64; ipc_types::MAX_JOINTS];
            let m = v.len().min(n);
            a[..m].copy_from_slice(&v[..m]);
            a
        };
        let rc = &self.roles.counters;
        let p = Progress {
            joints: n,
            periods_planned: self.cfg.periods(),
            periods_recorded: self.recorded,
            deadline_misses: self.deadline_misses,
            late_commands: self.late_commands,
            lost_states: self.lost_states,
            watchdog_fault_states: self.fault_states,
            rejected_commands: self.gate.counters().rejected_total(),
            plant_guard: self.plant_guard,
            clamped_samples: copy(self.limiter.clamped(n)),
            controller_deaths: copy(&rc.controller_deaths),
            liveness_failures: copy(&rc.liveness_failures),
            failovers: copy(&rc.failovers),
            held_periods: copy(&rc.held_periods),
            fallback_periods: copy(&rc.fallback_periods),
            swaps: rc.swaps.len() as u64,
            mode: mode_code(self.cfg.mode),
            rate_hz: self.cfg.rate_hz as f64,
            miss_bursts: self.bursts.bursts,
            longest_miss_burst: self.bursts.longest,
            refused_swaps: rc.refused_swaps.len() as u64,
            events: rc.events.len() as u64,
            samples_dropped: self.tap.dropped,
            roles: self.joint_telemetry(),
            last_swap: rc.swaps.last().map_or(SwapTelemetry::default(), |s| {
                let mut t = SwapTelemetry {
                    done: 1,
                    joint: s.joint as u32,
                    from_law: s.from_law.as_ref().map_or(0, LawId::code),
                    to_law: s.to_law.code(),
                    requested_seq: s.requested_seq,
                    active_from_seq: s.active_from_seq,
                    request_to_active_ms: s.request_to_active_ms,
                    warm_up_max_bump_v: s.warm_up_max_bump_v,
                    from_spare: u32::from(s.from_spare),
                    first_answer_ms: s.first_answer_ms,
                    vetted_ms: s.vetted_ms,
                    ..SwapTelemetry::default()
                };
                if let Some(from) = &s.from_law {
                    set_law_name(&mut t.from_law_name, from.name());
                }
                set_law_name(&mut t.to_law_name, s.to_law.name());
                t
            }),
            spares_ready: self.roles.spares().filter(|s| s.1).count() as u32,
            spares: self.roles.spares().count() as u32,
        };
        self.stream.push_progress(p);
    }

    /// Per joint: who drives it and its counters (allocation-free).
    fn joint_telemetry(&self) -> [JointTelemetry; ipc_types::MAX_JOINTS] {
        let mut out = [JointTelemetry::default(); ipc_types::MAX_JOINTS];
        let g = self.gate.counters();
        let rc = &self.roles.counters;
        let clamped = self.limiter.clamped(self.cfg.joints());
        let pid = |name: &str| self.kids.info(name).map_or(0, |i| i.pid);
        for (j, t) in out.iter_mut().enumerate().take(self.cfg.joints()) {
            let v = self.roles.joint_view(j);
            if let Some((name, id, law)) = v.active {
                (t.active_instance, t.active_law, t.active_pid) = (id, law.code(), pid(name));
                set_law_name(&mut t.active_law_name, law.name());
            }
            if let Some((name, id, law, standby)) = v.shadow {
                (t.shadow_instance, t.shadow_law, t.shadow_pid) = (id, law.code(), pid(name));
                set_law_name(&mut t.shadow_law_name, law.name());
                t.shadow_kind = if standby {
                    ShadowKind::Standby
                } else {
                    ShadowKind::Replacement
                }
                .code();
            }
            t.accepted = g.accepted[j];
            t.late_answers = g.held_late[j];
            t.rejected = g.rejected_of(j);
            t.clamped = clamped[j];
            t.deaths = rc.controller_deaths[j];
            t.liveness_failures = rc.liveness_failures[j];
            t.failovers = rc.failovers[j];
        }
        out
    }

    fn forward(&mut self) -> anyhow::Result<()> {
        let mut pc = self.gate.assemble(&mut self.limiter);
        // A period is fair to the controllers when its state came out before the forward
        // deadline (lockstep: always); see `Roles::judge_liveness`.
        let fair = match self.stamps.get(pc.seq as usize) {
            Some(p) if p.deadline_ns != 0 => p.publish_ns < self.cfg.forward_by_ns(p.deadline_ns),
            _ => true,
        };
        let n = self.cfg.joints();
        let row = &mut self.rows[pc.seq as usize];
        row.cmd[..n].copy_from_slice(self.gate.commands());
        pc.last_cmd_recv_ns = self.last_accept_ns;
        pc.publish_ns = now_ns();
        pc.tag = ipc_types::auth::tag_plant(&self.plant_key, &pc);
        self.last_forward = (pc.seq, pc.publish_ns);
        if let Some(p) = self.stamps.get_mut(pc.seq as usize) {
            p.forward_ns = pc.publish_ns;
        }
        services::send(&self.ports.to_plant, pc, &mut self.loan_allocations)
            .context("publishing the plant command")?;
        // Once the command is out: declaring a controller failed (an event, a kill of its
        // process group) never delays the period it is declared in.
        if self
            .roles
            .judge_liveness(&mut self.kids, &mut self.gate, pc.seq, fair)?
        {
            self.publish_roster()?;
        }
        if self.stream.recording() {
            let mut commanded = [f64::NAN; ipc_types::MAX_JOINTS];
            commanded[..n].copy_from_slice(self.gate.commands());
            let mut fates = [Fate::Accepted; ipc_types::MAX_JOINTS];
            fates[..n].copy_from_slice(self.gate.fates());
            self.stream.record(Entry::Period(PeriodRecord {
                seq: pc.seq,
                joints: n,
                commanded,
                sent: pc.values,
                fates,
                publish_ns: pc.publish_ns,
            }));
        }
        if self.waiter.notifies() {
            self.ports.bells.ring(ipc_types::bells::Wake::Plant);
        }
        if self.cfg.mode == ClockMode::Lockstep {
            // Lockstep: what is due starts at the very state it is due, never a state or
            // two later because the loop ran several periods inside one drain of the
            // commands; so a scripted swap falls on the same state in every run.
            self.roles
                .start_due_swaps(&mut self.kids, &mut self.gate, pc.seq)?;
        }
        Ok(())
    }

    fn publish_roster(&mut self) -> anyhow::Result<()> {
        let mut loans = 0;
        let sent = self.send_roster(&mut loans);
        self.loan_allocations += loans;
        sent
    }

    /// Records and sends the roster, its loan counted in `loans`.
    fn send_roster(&mut self, loans: &mut u64) -> anyhow::Result<()> {
        self.stream.record(Entry::Roster(self.roles.roster()));
        services::send(&self.ports.roster, self.roles.roster(), loans)
            .context("publishing the roster")?;
        Ok(())
    }

    /// What follows a decision of the roles: the roster published if it changed, the
    /// period forwarded if it is complete, and joints without a controller in charge
    /// answered with the hold or the fallback (once per state, so the loop never waits
    /// for a controller that is gone).
    fn after_roles(&mut self, roster_changed: bool) -> anyhow::Result<()> {
        if roster_changed {
            self.publish_roster()?;
        }
        if self.gate.complete() {
            self.forward()?;
        }
        if self.gate.pending() && self.roles.any_dead() && self.filled_for != Some(self.expected) {
            self.filled_for = Some(self.expected);
            self.roles.fill_dead(&mut self.gate, &self.open_qd);
            if self.gate.complete() {
                self.forward()?;
            }
        }
        Ok(())
    }

    fn step(&mut self) -> anyhow::Result<()> {
        self.drain_states()?;
        self.drain_commands()?;
        if self.gate.pending() && self.forward_by_ns.is_some_and(|t| now_ns() >= t) {
            let seq = self.expected.saturating_sub(1);
            for j in 0..self.cfg.joints() {
                if !self.gate.answered(j) {
                    self.roles.on_missing(&mut self.gate, j, seq);
                }
            }
            let held = (0..self.cfg.joints()).any(|j| !self.gate.answered(j));
            if let Some(p) = self.stamps.get_mut(seq as usize) {
                p.forwarded_with_hold = true;
                p.held = held;
            }
            self.forward()?;
        }
        if self.cfg.mode == ClockMode::Realtime && !self.gate.pending() && self.expected > 0 {
            // The period's command is out: now there is time to start processes (in
            // lockstep `forward` starts them, at the very state they are due).
            self.roles
                .start_due_swaps(&mut self.kids, &mut self.gate, self.expected - 1)?;
        }
        Ok(())
    }

    fn reap(&mut self) -> anyhow::Result<()> {
        // iceoryx2 hands the roster's history to subscribers that joined since the last
        // send only when the publisher updates its connections.
        if self.roles.has_shadow() {
            let _ = self.ports.roster.update_connections();
        }
        // A child's exit is an event, not the steady state: what handling it allocates
        // (the exit record, the walk of /proc for what it left behind) is counted apart
        // — the children exit at the end of a run, which a loaded machine can let this
        // loop see before its own end. Nothing is allocated when no child exited.
        let before = ipc_types::os::alloc::allocations();
        let exits = self.kids.reap();
        self.event_allocations += ipc_types::os::alloc::allocations() - before;
        for exit in exits {
            if exit.name == "plant" {
                bail!("{exit} while the run was going (period {}); stopping the stack safely; see {}/plant.log", self.expected, self.out.display());
            }
            let mut status = exit.status_text();
            if exit.status.success() {
                // Controllers exit 0 only after the plant's final state, which this loop
                // may not have read yet: read it first. Before the end of the run an
                // exit is a death, whatever its status.
                self.drain_states()?;
                if self.finished {
                    continue;
                }
                status = format!("{status} before the end of the run");
            }
            let seq = self.expected.saturating_sub(1);
            let roster_changed =
                self.roles
                    .on_exit(&mut self.kids, &mut self.gate, &exit.name, &status, seq)?;
            self.after_roles(roster_changed)?;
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
        if self.gate.pending() {
            if let Some(t) = self.forward_by_ns {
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
