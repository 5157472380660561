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

use super::children::{self, Children};
use super::gate::{Gate, GateCounters, Rejection, Verdict};
use super::roles::{RoleCounters, Roles};
use crate::latency::Latency;
use crate::misses::{self, MissBursts, MissCause, PeriodStamps};
use crate::record::{self, Metrics, Row, Trace};
use crate::simulate::limiter_for;
use crate::stream::{Progress, Stream, StreamReport};
use anyhow::{bail, Context};
use controller::trajectory::reference;
use iceoryx2::port::update_connections::UpdateConnections as _;
use iceoryx2::prelude::*;
use ipc_types::config::{ClockMode, LawKind, RunConfig, ValidConfig};
use ipc_types::messages::*;
use ipc_types::os::clock::now_ns;
use ipc_types::os::signals;
use ipc_types::services::{self, IpcError, Wake};
use ipc_types::wait::Waiter;
use serde::Serialize;
use std::path::Path;
use std::time::{Duration, Instant};

/// [`Loop::row_parts`]: the sample half of the row (from state k) arrived.
const ROW_SAMPLED: u8 = 1;
/// [`Loop::row_parts`]: the applied-input half (from state k + 1) arrived.
const ROW_APPLIED: u8 = 2;

/// How long the stack may take to connect before the run is abandoned.
pub const STARTUP_TIMEOUT: Duration = Duration::from_secs(20);
/// Lockstep: how long without any state before the loop is declared stuck.
pub const LOCKSTEP_STALL: Duration = Duration::from_secs(10);
/// Realtime: how far in the future period 0 is placed when the run starts.
pub const START_DELAY: Duration = Duration::from_millis(20);

/// The run was stopped by SIGINT or SIGTERM (exit code 130).
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct Interrupted(pub String);

/// The counters of a multi-process run (`counters.json`).
#[derive(Debug, Clone, Serialize)]
pub struct RunCounters {
    /// Clock mode
    pub mode: ClockMode,
    /// Periods the run was configured for
    pub periods_planned: u64,
    /// Periods recorded in the trace
    pub periods_recorded: u64,
    /// Commands that missed the plant's deadline (the plant held the previous input)
    pub deadline_misses: u64,
    /// deadline_misses / periods_recorded
    pub deadline_miss_fraction: f64,
    /// States published while the plant's watchdog applied 0
    pub watchdog_fault_states: u64,
    /// States the supervisor never received (gaps in the sequence)
    pub lost_states: u64,
    /// Periods left out of trace.csv and the RMS figures because a state they need was
    /// lost (their sample or their applied input is unknown)
    pub rows_left_out: u64,
    /// Samples clamped by the voltage (or torque) limit, per joint
    pub clamped_samples: Vec<u64>,
    /// Commands read by the plant after their deadline (included in `deadline_misses`)
    pub late_commands: u64,
    /// Inputs the plant's own last-stage guard clamped to the limit (0 unless something
    /// upstream let an out-of-range value through)
    pub plant_guard_clamped: u64,
    /// Non-finite inputs the plant's own guard refused
    pub plant_guard_refused: u64,
    /// Bursts of consecutive missed periods, by length
    pub miss_bursts: MissBursts,
    /// The longest burst of misses the plant's own timer does not explain (see
    /// `misses::longest_burst_not_timer`)
    pub longest_burst_not_timer: u64,
    /// Missed periods by the hop that made them late (realtime; see `misses::classify`)
    pub miss_causes: std::collections::BTreeMap<&'static str, u64>,
    /// Commands rejected, all reasons and joints together
    pub rejected_commands: u64,
    /// The gate's counters by reason and joint
    pub gate: GateCounters,
    /// Swaps, standby substitutions, failovers, holds and fallbacks, and every decision
    pub roles: RoleCounters,
    /// Heap allocations of the supervisor's loop code from the second period on (must be 0)
    pub supervisor_loop_allocations: u64,
    /// Heap allocations inside iceoryx2's `loan_uninit` over the same span (one per
    /// plant command sent, see `services::send`)
    pub supervisor_iceoryx2_loan_allocations: u64,
    /// What reached the disk while the run lasted (`trace.csv`, `events.log`)
    pub records: StreamReport,
    /// `--controller-cpu-quota`: each contained controller's CPU accounting at its end
    pub controller_cgroups: Vec<super::cgroup::CgroupUsage>,
    /// Processes the children left behind (reparented to the supervisor) and it killed
    pub orphans_killed: u64,
    /// How the run ended: `completed`, `interrupted`, or the failure
    pub ending: String,
    /// The verdict: completed, completed with faults (which), aborted, interrupted
    pub verdict: crate::verdict::Verdict,
}

/// What `run_stack` produced.
pub struct StackOutcome {
    /// The recorded periods
    pub trace: Trace,
    /// Equation (44) and the limiter's counts
    pub metrics: Metrics,
    /// Everything counted
    pub counters: RunCounters,
    /// Every hop's distribution
    pub latency: Latency,
}

/// The supervisor's ports; the node is the last field so it outlives them on drop.
struct Ports {
    state_svc: services::PubSub<JointState>,
    cmd_svc: services::PubSub<VoltageCommand>,
    plant_svc: services::PubSub<PlantCommand>,
    wake_ctrl_svc: services::Event,
    wake_plant_svc: services::Event,
    states: iceoryx2::port::subscriber::Subscriber<services::Svc, JointState, ()>,
    commands: iceoryx2::port::subscriber::Subscriber<services::Svc, VoltageCommand, ()>,
    to_plant: iceoryx2::port::publisher::Publisher<services::Svc, PlantCommand, ()>,
    roster: iceoryx2::port::publisher::Publisher<services::Svc, Roster, ()>,
    control: iceoryx2::port::server::Server<services::Svc, ControlRequest, (), ControlResponse, ()>,
    wake_plant: iceoryx2::port::notifier::Notifier<services::Svc>,
    listener: iceoryx2::port::listener::Listener<services::Svc>,
    _node: services::StackNode,
}

fn open_ports(run: &str) -> anyhow::Result<Ports> {
    let node = services::node(run, "supervisor")?;
    let stuck = node.try_cleanup_dead_nodes().failed_cleanups;
    if stuck > 0 {
        ipc_types::say!(
            "supervisor: {stuck} dead iceoryx2 node(s) on this machine cannot be removed (another user's, or half-removed by a process killed while cleaning up); they do not affect this run. When no stack runs, `rm -rf /tmp/iceoryx2 /dev/shm/iox2_*` removes them."
        );
    }
    let state_svc = services::state(&node, run)?;
    let cmd_svc = services::commands(&node, run)?;
    let plant_svc = services::plant_command(&node, run)?;
    let wake_ctrl_svc = services::wake(&node, run, Wake::Controllers)?;
    let wake_plant_svc = services::wake(&node, run, Wake::Plant)?;
    let wake_sup_svc = services::wake(&node, run, Wake::Supervisor)?;
    // The plant-command service admits one publisher; taking it first makes the
    // supervisor the only process that can ever drive the plant.
    let to_plant = plant_svc.publisher_builder().create().map_err(|e| {
        IpcError::new(
            "creating the plant-command publisher (another supervisor holds this run id? pick another --run-id)",
            e,
        )
    })?;
    let roster = services::roster(&node, run)?
        .publisher_builder()
        .create()
        .map_err(|e| {
            IpcError::new(
                "creating the roster publisher (another supervisor holds this run id?)",
                e,
            )
        })?;
    let control = services::control(&node, run, true)?
        .server_builder()
        .create()
        .map_err(|e| {
            IpcError::new(
                "creating the control server (another supervisor holds this run id?)",
                e,
            )
        })?;
    let states = state_svc
        .subscriber_builder()
        .buffer_size(services::STATE_BUFFER)
        .create()
        .map_err(|e| IpcError::new("creating the state subscriber", e))?;
    let commands = cmd_svc
        .subscriber_builder()
        .buffer_size(services::COMMAND_BUFFER)
        .create()
        .map_err(|e| IpcError::new("creating the command subscriber", e))?;
    let wake_plant = wake_plant_svc
        .notifier_builder()
        .create()
        .map_err(|e| IpcError::new("creating the plant notifier", e))?;
    let listener = wake_sup_svc
        .listener_builder()
        .create()
        .map_err(|e| IpcError::new("creating the supervisor listener", e))?;
    Ok(Ports {
        state_svc,
        cmd_svc,
        plant_svc,
        wake_ctrl_svc,
        wake_plant_svc,
        states,
        commands,
        to_plant,
        roster,
        control,
        wake_plant,
        listener,
        _node: node,
    })
}

/// The loop's state between wake-ups.
struct Loop<'a> {
    cfg: &'a RunConfig,
    ports: &'a Ports,
    gate: Gate,
    limiter: crate::limits::Limiter,
    rows: Vec<Row>,
    /// Per row: which halves arrived (`ROW_SAMPLED` from state k, `ROW_APPLIED` from
    /// state k + 1); a row missing either (a lost state) is left out of the trace and
    /// the RMS figures, never written as zeros
    row_parts: Vec<u8>,
    /// Rows whose applied input is known (= periods completed)
    recorded: u64,
    /// The next state sequence expected
    expected: u64,
    /// Realtime: when the open state must be forwarded at the latest [ns]
    forward_by_ns: Option<u64>,
    /// Realtime: the absolute time of period 0 [ns] (the schedule every deadline is on)
    start_ns: Option<u64>,
    finished: bool,
    deadline_misses: u64,
    late_commands: u64,
    /// The plant's own guard: inputs it clamped, inputs it refused (from its states)
    plant_guard: (u64, u64),
    /// Per-period stamps along the chain (preallocated), to classify misses
    stamps: Vec<PeriodStamps>,
    bursts: MissBursts,
    fault_states: u64,
    lost_states: u64,
    last_state_at: Instant,
    waiter: Waiter,
    latency: Latency,
    /// Publish time of the previous state [ns] (for the loop hop)
    prev_state_publish_ns: u64,
    /// Plant wake-up of the previous state [ns] (for the period)
    prev_wake_ns: u64,
    /// Sequence and publish time of the last plant command forwarded
    last_forward: (u64, u64),
    /// Allocations inside iceoryx2's loans (see `services::send`)
    loan_allocations: u64,
    /// When the last accepted command arrived [ns] (sent on as `last_cmd_recv_ns`)
    last_accept_ns: u64,
    roles: Roles,
    kids: Children,
    out: std::path::PathBuf,
    /// q̇ of the open state (for the damping fallback)
    open_qd: [f64; ipc_types::MAX_JOINTS],
    /// The state whose dead joints were filled
    filled_for: Option<u64>,
    /// Live swap requests waiting for their new controller to take over
    pending_control: Vec<PendingSwap>,
    /// Rows, events and counter snapshots on their way to disk while the run lasts
    stream: Stream,
}

/// A `supervisor swap` request in progress.
struct PendingSwap {
    joint: usize,
    instance: u64,
    started: Instant,
    request: iceoryx2::active_request::ActiveRequest<
        services::Svc,
        ControlRequest,
        (),
        ControlResponse,
        (),
    >,
}

/// How long a live swap may take before it is abandoned.
pub const SWAP_TIMEOUT: Duration = Duration::from_secs(15);

fn respond(
    req: &iceoryx2::active_request::ActiveRequest<
        services::Svc,
        ControlRequest,
        (),
        ControlResponse,
        (),
    >,
    ok: bool,
    started: Instant,
    text: &str,
) {
    let mut r = ControlResponse {
        ok: ok as u32,
        len: 0,
        elapsed_us: started.elapsed().as_micros() as u64,
        text: [0; 3840],
    };
    r.len = write_text(&mut r.text, text);
    if let Ok(s) = req.loan_uninit() {
        let _ = s.write_payload(r).send();
    }
}

impl Loop<'_> {
    fn drain_states(&mut self) -> anyhow::Result<()> {
        let n = self.cfg.joints();
        let periods = self.cfg.periods();
        while let Some(sample) = self.ports.states.receive().context("receiving states")? {
            let s = *sample;
            drop(sample);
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
            if s.seq >= 1 {
                let missed = s.missed_previous();
                self.bursts.record(s.seq - 1, missed);
                if let Some(p) = self.stamps.get_mut(s.seq as usize - 1) {
                    p.missed = missed;
                }
            }
            if let Some(p) = self.stamps.get_mut(s.seq as usize) {
                p.deadline_ns = s.deadline_ns;
                p.wake_ns = s.wake_ns;
                p.publish_ns = s.publish_ns;
            }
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
            if self.roles.on_open(&mut self.kids, &mut self.gate, s.seq)? {
                self.publish_roster()?;
            }
            self.open_qd = s.qd_rad_s;
            self.fill_dead()?;
        }
        Ok(())
    }

    /// The hops a state closes: the plant's wake-up, and the command of the previous
    /// period (sent by us, received by the plant when it stamped `cmd_recv_ns`).
    fn record_latency(&mut self, s: &JointState) {
        if s.deadline_ns != 0 {
            self.latency
                .wake_late
                .record(s.wake_ns.saturating_sub(s.deadline_ns));
            if s.seq > 0 && self.prev_wake_ns != 0 {
                self.latency
                    .period
                    .record(s.wake_ns.saturating_sub(self.prev_wake_ns));
            }
        }
        let answered = s.seq > 0 && s.applied_seq == s.seq - 1 && !s.missed_previous();
        if answered && s.cmd_recv_ns != 0 {
            if self.last_forward.0 == s.seq - 1 && self.last_forward.1 != 0 {
                self.latency
                    .supervisor_to_plant
                    .record(s.cmd_recv_ns.saturating_sub(self.last_forward.1));
            }
            if self.prev_state_publish_ns != 0 {
                self.latency
                    .loop_
                    .record(s.cmd_recv_ns.saturating_sub(self.prev_state_publish_ns));
            }
        }
        self.prev_state_publish_ns = s.publish_ns;
        self.prev_wake_ns = s.wake_ns;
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
            drop(sample);
            let j = c.joint as usize;
            if j < self.latency.compute.len() {
                self.latency.state_to_controller[j]
                    .record(c.recv_ns.saturating_sub(c.state_publish_ns));
                self.latency.compute[j].record(c.compute_ns);
                self.latency.controller_to_supervisor[j]
                    .record(recv_ns.saturating_sub(c.publish_ns));
            }
            if c.seq >= self.expected {
                // Answers a state this loop has not read yet: read it first.
                self.drain_states()?;
            }
            let verdict = self.gate.offer(&c);
            if verdict == Verdict::Accepted {
                self.last_accept_ns = recv_ns;
            }
            // The chain's stamps of the period this command answers, also when it came
            // too late for the gate (stale), so a miss can be traced to its hop.
            if matches!(
                verdict,
                Verdict::Accepted | Verdict::Rejected(Rejection::Stale)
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
        };
        self.stream.push_progress(p);
    }

    fn forward(&mut self) -> anyhow::Result<()> {
        let mut pc = self.gate.assemble(&mut self.limiter);
        // A period is fair to the controllers when its state came out before the forward
        // deadline (lockstep: always); see `Roles::judge_liveness`.
        let fair = match self.stamps.get(pc.seq as usize) {
            Some(p) if p.deadline_ns != 0 => p.publish_ns < self.cfg.forward_by_ns(p.deadline_ns),
            _ => true,
        };
        self.roles
            .judge_liveness(&mut self.kids, &self.gate, pc.seq, fair);
        let n = self.cfg.joints();
        let row = &mut self.rows[pc.seq as usize];
        row.cmd[..n].copy_from_slice(self.gate.commands());
        pc.last_cmd_recv_ns = self.last_accept_ns;
        pc.publish_ns = now_ns();
        self.last_forward = (pc.seq, pc.publish_ns);
        if let Some(p) = self.stamps.get_mut(pc.seq as usize) {
            p.forward_ns = pc.publish_ns;
        }
        services::send(&self.ports.to_plant, pc, &mut self.loan_allocations)
            .context("publishing the plant command")?;
        if self.waiter.notifies() {
            let _ = self.ports.wake_plant.notify();
        }
        Ok(())
    }

    fn publish_roster(&mut self) -> anyhow::Result<()> {
        services::send(
            &self.ports.roster,
            self.roles.roster(),
            &mut self.loan_allocations,
        )
        .context("publishing the roster")?;
        Ok(())
    }

    /// Joints without a controller in charge answer with the hold or the fallback, once
    /// per state, so the loop never waits for a controller that is gone.
    fn fill_dead(&mut self) -> anyhow::Result<()> {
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
            if let Some(p) = self.stamps.get_mut(seq as usize) {
                p.forwarded_with_hold = true;
            }
            self.forward()?;
        }
        if !self.gate.pending() && self.expected > 0 {
            // The period's command is out: now there is time to start processes.
            self.roles
                .start_due_swaps(&mut self.kids, &mut self.gate, self.expected - 1)?;
        }
        Ok(())
    }

    /// Children that exited: the plant ends the run; controllers go to the failover
    /// policy.
    /// Requests from `supervisor swap` / `status`, and the swaps they started.
    fn control(&mut self) -> anyhow::Result<()> {
        while let Some(req) = self
            .ports
            .control
            .receive()
            .context("receiving control requests")?
        {
            let started = Instant::now();
            let c = *req;
            match ControlKind::from_code(c.kind) {
                Some(ControlKind::Status) => {
                    let status = serde_json::json!({
                        "run_id": self.cfg.run_id,
                        "mode": self.cfg.mode,
                        "rate_hz": self.cfg.rate_hz,
                        "state": self.expected.saturating_sub(1),
                        "periods": self.cfg.periods(),
                        "deadline_misses": self.deadline_misses,
                        "lost_states": self.lost_states,
                        "rejected_commands": self.gate.counters().rejected_total(),
                        "clamped_samples": self.limiter.clamped(self.cfg.joints()),
                        "joints": self.roles.describe(),
                        "processes": self.kids.infos().iter().map(|i| format!("{} (pid {})", i.name, i.pid)).collect::<Vec<_>>(),
                        "swaps": self.roles.counters.swaps.len(),
                        "failovers": self.roles.counters.failovers,
                    });
                    respond(&req, true, started, &serde_json::to_string_pretty(&status)?);
                }
                Some(ControlKind::Swap) => {
                    let j = c.joint as usize;
                    let law = law_from_code(c.law).filter(|l| l.is_voltage_law());
                    let exe = read_text(&c.exec, c.exec_len);
                    let gains = read_text(&c.gains, c.gains_len);
                    let refusal = if j >= self.cfg.joints() {
                        Some(format!(
                            "joint {j} does not exist: the arm has joints 0 to {}",
                            self.cfg.joints() - 1
                        ))
                    } else if law.is_none() || !self.cfg.law.is_voltage_law() {
                        Some(
                            "only per-joint voltage controllers (pbvc1, pbvc2) can be swapped"
                                .to_string(),
                        )
                    } else if !exe.is_empty() && !Path::new(&exe).is_file() {
                        Some(format!("--exec {exe}: no such file"))
                    } else if self.pending_control.iter().any(|p| p.joint == j) {
                        Some(format!("joint {j} already has a swap in progress"))
                    } else {
                        None
                    };
                    if let Some(why) = refusal {
                        respond(
                            &req,
                            false,
                            started,
                            &format!("refused: {why}; the current controller stays in charge"),
                        );
                        continue;
                    }
                    let law = law.expect("checked");
                    let seq = self.expected.saturating_sub(1);
                    let exe_path = (!exe.is_empty()).then(|| std::path::PathBuf::from(&exe));
                    let id = self.roles.request_swap(
                        &mut self.kids,
                        &mut self.gate,
                        j,
                        law,
                        seq,
                        "requested by `supervisor swap`".into(),
                        exe_path.as_deref(),
                        (!gains.is_empty()).then_some(gains.as_str()),
                    )?;
                    self.pending_control.push(PendingSwap {
                        joint: j,
                        instance: id,
                        started,
                        request: req,
                    });
                }
                None => respond(
                    &req,
                    false,
                    started,
                    &format!("unknown request kind {}", c.kind),
                ),
            }
        }
        // Answer the swaps that finished, failed or took too long.
        let mut k = 0;
        while k < self.pending_control.len() {
            let p = &self.pending_control[k];
            let done = self
                .roles
                .counters
                .swaps
                .iter()
                .find(|s| s.to_instance == p.instance);
            let text = if let Some(rec) = done {
                Some((true, format!(
                    "joint {}: instance {} ({}) in charge from state {}, {:.1} ms after the request; the old controller was retired",
                    p.joint, p.instance, rec.to_law.name(), rec.active_from_seq, rec.request_to_active_ms
                )))
            } else if self.roles.shadow_id(p.joint) != p.instance {
                let log = self
                    .out
                    .join(format!("controller-{}.r{}.log", p.joint, p.instance));
                let last = std::fs::read_to_string(&log)
                    .ok()
                    .and_then(|t| t.lines().last().map(str::to_string))
                    .unwrap_or_default();
                Some((false, format!(
                    "joint {}: the new controller (instance {}) exited before it was ready: {last} ({}); the old controller stays in charge",
                    p.joint, p.instance, log.display()
                )))
            } else if p.started.elapsed() > SWAP_TIMEOUT {
                let (j, id) = (p.joint, p.instance);
                self.roles
                    .abandon(&mut self.kids, &mut self.gate, j, "not ready in time");
                Some((false, format!("joint {j}: the new controller (instance {id}) was not ready within {SWAP_TIMEOUT:?}; the old controller stays in charge")))
            } else {
                None
            };
            match text {
                Some((ok, t)) => {
                    let p = self.pending_control.remove(k);
                    respond(&p.request, ok, p.started, &t);
                }
                None => k += 1,
            }
        }
        Ok(())
    }

    fn reap(&mut self) -> anyhow::Result<()> {
        // iceoryx2 hands the roster's history to subscribers that joined since the last
        // send only when the publisher updates its connections.
        if self.roles.has_shadow() {
            let _ = self.ports.roster.update_connections();
        }
        for exit in self.kids.reap() {
            if exit.name == "plant" {
                bail!("{exit} while the run was going (period {}); stopping the stack safely; see {}/plant.log", self.expected, self.out.display());
            }
            let mut status = exit.status.to_string();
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
            if self
                .roles
                .on_exit(&mut self.kids, &mut self.gate, &exit.name, &status, seq)?
            {
                self.publish_roster()?;
            }
            if self.gate.complete() {
                self.forward()?;
            }
            self.fill_dead()?;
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
            &p.listener,
            || p.states.has_samples().unwrap_or(true) || p.commands.has_samples().unwrap_or(true),
            until,
        );
    }
}

/// Every missed period of the run with its cause: period k missed when state k + 1
/// carries `STATE_MISSED` (the plant held its input). Hops are judged against this
/// run's medians.
fn classify_misses(
    lp: &Loop<'_>,
    cfg: &RunConfig,
    recorded: u64,
) -> Vec<(u64, PeriodStamps, MissCause)> {
    if lp.stamps.is_empty() {
        return Vec::new();
    }
    let l = &lp.latency;
    let worst = |hops: &[crate::latency::Hop]| {
        hops.iter()
            .map(|h| h.hist.value_at_quantile(0.5))
            .max()
            .unwrap_or(0)
    };
    let typical = [
        worst(&l.state_to_controller),
        worst(&l.compute),
        worst(&l.controller_to_supervisor),
        0,
        l.supervisor_to_plant.hist.value_at_quantile(0.5),
    ];
    (0..recorded as usize)
        .filter(|&k| lp.stamps[k].missed)
        .map(|k| {
            let p = lp.stamps[k];
            (k as u64, p, misses::classify(&p, cfg.period_ns(), typical))
        })
        .collect()
}

/// Writes one of the run's files; a failure is reported and added to `faults`.
fn try_write(out: &Path, name: &str, bytes: &[u8], faults: &mut Vec<String>) {
    if let Err(e) = std::fs::write(out.join(name), bytes) {
        // No file rather than a truncated one that parses as something else.
        let _ = std::fs::remove_file(out.join(name));
        let msg = format!("{name} not written: {e}");
        ipc_types::say!("supervisor: recording degraded: {msg}");
        faults.push(msg);
    }
}

/// Missed periods by cause, every cause listed.
fn count_causes(
    missed: &[(u64, PeriodStamps, MissCause)],
) -> std::collections::BTreeMap<&'static str, u64> {
    let mut out: std::collections::BTreeMap<&'static str, u64> =
        MissCause::ALL.iter().map(|c| (c.name(), 0)).collect();
    for (_, _, c) in missed {
        *out.entry(c.name()).or_default() += 1;
    }
    out
}

fn controller_args(cfg_path: &Path, joint: usize, law: LawKind, instance: u64) -> Vec<String> {
    vec![
        "--config".into(),
        cfg_path.display().to_string(),
        "--joint".into(),
        joint.to_string(),
        "--law".into(),
        law.name().into(),
        "--instance-id".into(),
        instance.to_string(),
    ]
}

/// Options of `run_stack` beyond the configuration.
#[derive(Debug, Clone, Default)]
pub struct StackOptions {
    /// Testing only: passed to joint 0's controller as `--inject KIND`.
    pub inject: Option<String>,
}

/// Runs the configuration as a multi-process stack, writing everything into `out`.
pub fn run_stack(
    cfg: &ValidConfig,
    out: &Path,
    opts: &StackOptions,
) -> anyhow::Result<StackOutcome> {
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    let cfg_path = out.join("config.json");
    std::fs::write(&cfg_path, record::to_json(cfg)).context("writing config.json")?;
    let plant_exe = children::sibling("plant")?;
    let controller_exe = children::sibling("controller")?;

    let run = cfg.run_id.as_str();
    let ports = open_ports(run)?;
    let n = cfg.joints();
    let mut gate = Gate::new(n);
    let mut kids = Children::default();
    children::become_subreaper();
    super::cgroup::clean_after_dead_supervisors();
    if let Some(quota) = cfg.rt.controller_cpu_quota {
        // At most: the active and a standby or shadow per joint, and one retiring.
        let per_joint = if cfg.law == LawKind::Torque { 1 } else { n };
        let most = 2 * per_joint + 1;
        let cgroups = super::cgroup::Cgroups::new(quota, cfg.rt.fifo_priority.is_some(), most)
            .map_err(anyhow::Error::msg)?;
        kids.contain_controllers(cgroups);
    }
    kids.spawn(
        "plant",
        &plant_exe,
        &["--config".into(), cfg_path.display().to_string()],
        &out.join("plant.log"),
    )?;
    // Instance ids: 1 for the centralised law, 1 + j for joint j's first controller.
    let controllers = if cfg.law == LawKind::Torque {
        let id = 1;
        for j in 0..n {
            gate.register(j, id);
        }
        kids.spawn(
            "controller-all",
            &controller_exe,
            &controller_args(&cfg_path, 0, cfg.law, id),
            &out.join("controller-all.log"),
        )?;
        1
    } else {
        for j in 0..n {
            let id = 1 + j as u64;
            gate.register(j, id);
            let mut args = controller_args(&cfg_path, j, cfg.law, id);
            if j == 0 {
                if let Some(kind) = &opts.inject {
                    args.push("--inject".into());
                    args.push(kind.clone());
                }
            }
            kids.spawn(
                &format!("controller-{j}"),
                &controller_exe,
                &args,
                &out.join(format!("controller-{j}.log")),
            )?;
        }
        n
    };
    let mut roles = Roles::new(
        cfg,
        controller_exe.clone(),
        cfg_path.clone(),
        out.to_path_buf(),
    );
    let controllers = if cfg.failover.standby {
        roles.start_standbys(&mut kids, &mut gate)?;
        2 * controllers
    } else {
        controllers
    };
    // Every controller reads who is in charge from the roster (history 1).
    services::send(&ports.roster, roles.roster(), &mut 0).context("publishing the roster")?;
    // Wait until every process is connected, so no state or event is lost at the start.
    let t0 = Instant::now();
    loop {
        let ready = ports.state_svc.dynamic_config().number_of_publishers() == 1
            && ports.state_svc.dynamic_config().number_of_subscribers() > controllers // the controllers and this supervisor
            && ports.cmd_svc.dynamic_config().number_of_publishers() >= controllers
            && ports.plant_svc.dynamic_config().number_of_subscribers() >= 1
            && ports.wake_ctrl_svc.dynamic_config().number_of_listeners() >= controllers
            && ports.wake_plant_svc.dynamic_config().number_of_listeners() >= 1;
        if ready {
            break;
        }
        if let Some(exit) = kids.exited() {
            bail!(
                "{exit} during start-up; see {}/{}.log",
                out.display(),
                exit.name
            );
        }
        if signals::termination_requested() {
            return Err(anyhow::Error::new(Interrupted(
                "interrupted during start-up".into(),
            )));
        }
        if t0.elapsed() > STARTUP_TIMEOUT {
            bail!(
                "the stack did not connect within {STARTUP_TIMEOUT:?}; see the logs in {}",
                out.display()
            );
        }
        std::thread::sleep(Duration::from_millis(2));
    }

    // Written once every process is connected (each has created its node and ports).
    let processes = serde_json::json!({
        "run_id": run,
        "supervisor": { "pid": std::process::id() },
        "children": kids.infos(),
    });
    let mut record_faults: Vec<String> = Vec::new();
    if let Err(e) = std::fs::write(out.join("processes.json"), record::to_json(&processes)) {
        let msg = format!("processes.json not written: {e}");
        ipc_types::say!("supervisor: recording degraded: {msg}");
        record_faults.push(msg);
    }
    let (mut reserve, no_reserve) =
        crate::stream::Reserve::take(out, crate::stream::END_RESERVE_BYTES);
    if let Some(msg) = no_reserve {
        ipc_types::say!("supervisor: recording degraded: {msg}");
        record_faults.push(msg);
    }
    // The records stream to disk from here on (off the loop's core: the writer starts
    // before this thread is pinned and moves itself off the core the loop will use).
    let off_core = {
        let cfg = cfg.clone();
        move || ipc_types::os::rt::off_loop_core(&cfg, ipc_types::os::rt::Role::Supervisor)
    };
    let (stream, events) = Stream::start(
        out,
        n,
        cfg.law.is_voltage_law(),
        cfg.rate_hz as f64,
        off_core,
    )
    .with_context(|| format!("creating the run's records in {}", out.display()))?;
    roles.stream_events(events);

    let mut start = PlantCommand::new(PlantKind::Start);
    if cfg.mode == ClockMode::Realtime {
        start.start_ns = now_ns() + START_DELAY.as_nanos() as u64;
    }
    start.publish_ns = now_ns();
    ports
        .to_plant
        .loan_uninit()
        .context("loaning the start command")?
        .write_payload(start)
        .send()
        .context("sending the start command")?;
    let _ = ports.wake_plant.notify();

    let periods = cfg.periods();
    for w in ipc_types::os::rt::apply(cfg, ipc_types::os::rt::Role::Supervisor) {
        ipc_types::say!("supervisor: warning: {w}");
    }
    let mut lp = Loop {
        cfg,
        ports: &ports,
        gate,
        limiter: limiter_for(cfg),
        rows: vec![Row::default(); periods as usize],
        row_parts: vec![0; periods as usize],
        recorded: 0,
        expected: 0,
        forward_by_ns: None,
        start_ns: (cfg.mode == ClockMode::Realtime).then_some(start.start_ns),
        finished: false,
        deadline_misses: 0,
        late_commands: 0,
        plant_guard: (0, 0),
        stamps: if cfg.mode == ClockMode::Realtime {
            vec![PeriodStamps::default(); periods as usize + 1]
        } else {
            Vec::new()
        },
        bursts: MissBursts::default(),
        fault_states: 0,
        lost_states: 0,
        last_state_at: Instant::now(),
        waiter: Waiter::from_config(cfg),
        latency: Latency::new(n),
        prev_state_publish_ns: 0,
        prev_wake_ns: 0,
        last_forward: (u64::MAX, 0),
        loan_allocations: 0,
        last_accept_ns: 0,
        roles,
        kids,
        out: out.to_path_buf(),
        open_qd: [0.0; ipc_types::MAX_JOINTS],
        filled_for: None,
        pending_control: Vec::new(),
        stream,
    };
    let mut allocations_at_start = None;
    let mut ending = String::from("completed");
    let mut failure: Option<anyhow::Error> = None;
    let mut last_check = Instant::now();
    let mut plant_silent_at: Option<u64> = None;
    while !lp.finished {
        if allocations_at_start.is_none() && lp.expected >= 2 {
            // From the second period on, the loop must not allocate.
            allocations_at_start = Some(ipc_types::os::alloc::allocations());
            lp.loan_allocations = 0;
        }
        if let Err(e) = lp.step() {
            failure = Some(e);
            break;
        }
        if lp.finished {
            break;
        }
        lp.wait();
        // Housekeeping at most every 20 ms: children, signals, a stuck lockstep loop. In
        // realtime never while a period's commands are being gathered (it may start a
        // process for a live swap, or reap one): once the command is out.
        let quiet = cfg.mode == ClockMode::Lockstep || !lp.gate.pending();
        if quiet && last_check.elapsed() >= Duration::from_millis(20) {
            last_check = Instant::now();
            lp.send_progress();
            if signals::termination_requested() {
                ending = format!("interrupted by signal {}", signals::signal());
                break;
            }
            if let Err(e) = lp.reap().and_then(|_| lp.control()) {
                failure = Some(e);
                break;
            }
            if cfg.mode == ClockMode::Lockstep && lp.last_state_at.elapsed() > LOCKSTEP_STALL {
                failure = Some(anyhow::anyhow!(
                    "lockstep loop stalled: no state for {LOCKSTEP_STALL:?}"
                ));
                break;
            }
            // Realtime: the plant is watched too. Silent for `miss_limit` periods, and
            // still silent at the next check (so a stall of the whole machine, after
            // which the plant catches up at once, is not mistaken for it): the run ends
            // with a fault, which stops the controllers.
            let silence = lp.last_state_at.elapsed();
            let limit = Duration::from_nanos(cfg.miss_limit as u64 * cfg.period_ns())
                .max(Duration::from_millis(20));
            if cfg.mode == ClockMode::Realtime && silence > limit {
                if plant_silent_at == Some(lp.expected) {
                    failure = Some(anyhow::anyhow!(
                        "the plant published no state for {:.0} ms ({} periods; --miss-limit {}) after state {}: it is stopped or hung; stopping the controllers; see {}/plant.log",
                        silence.as_secs_f64() * 1e3,
                        silence.as_nanos() as u64 / cfg.period_ns(),
                        cfg.miss_limit,
                        lp.expected.saturating_sub(1),
                        out.display()
                    ));
                    break;
                }
                plant_silent_at = Some(lp.expected);
            } else {
                plant_silent_at = None;
            }
        }
    }
    let total = allocations_at_start
        .map(|a| ipc_types::os::alloc::allocations() - a)
        .unwrap_or(0);
    let loop_allocations = total - lp.loan_allocations.min(total);
    if let Some(e) = &failure {
        ending = format!("failed: {e:#}");
    }

    // Stop the plant, let everybody exit, stop whoever does not.
    let mut stop = PlantCommand::new(PlantKind::Stop);
    stop.publish_ns = now_ns();
    if let Ok(s) = ports.to_plant.loan_uninit() {
        let _ = s.write_payload(stop).send();
    }
    let _ = ports.wake_plant.notify();
    // After a completed run every child exits by itself (the controllers on the final
    // state, the plant on the stop); otherwise they are told to (SIGTERM) at once.
    let grace = if failure.is_none() && ending == "completed" {
        Duration::from_secs(10)
    } else {
        Duration::ZERO
    };
    for p in lp.pending_control.drain(..) {
        respond(
            &p.request,
            false,
            p.started,
            "the run ended before the swap completed",
        );
    }
    let mut kids = std::mem::take(&mut lp.kids);
    let failed_children = kids.finish(grace);
    let controller_cgroups = std::mem::take(&mut kids.cgroup_usage);
    let orphans_killed = kids.orphans_killed;
    if failure.is_none() && ending == "completed" {
        // Exit code 3: a controller stopped on request (a retired one) before the end.
        if let Some(exit) = failed_children.iter().find(|e| e.status.code() != Some(3)) {
            ending = format!("failed: {exit}");
            failure = Some(anyhow::anyhow!(
                "{exit}; see {}/{}.log",
                out.display(),
                exit.name
            ));
        }
    }

    // Everything the loop handed over reaches the disk (or is counted as lost).
    let stream_report = lp.stream.finish(Duration::from_secs(5));
    let recorded = lp.recorded.min(periods);
    let mut trace = Trace::for_run(cfg);
    let mut rows_left_out = 0u64;
    for k in 0..recorded as usize {
        if lp.row_parts[k] == ROW_SAMPLED | ROW_APPLIED {
            trace.rows.push(lp.rows[k]);
        } else {
            rows_left_out += 1;
        }
    }
    let clamped = lp.limiter.clamped(n).to_vec();
    let metrics = trace.metrics(cfg, &clamped);
    let gate_counters = lp.gate.counters().clone();
    lp.bursts.close();
    let missed = classify_misses(&lp, cfg, recorded);
    let miss_causes = count_causes(&missed);
    let rc = &lp.roles.counters;
    let verdict = if failure.is_some() {
        crate::verdict::Verdict {
            ending: crate::verdict::Ending::Aborted,
            faults: vec![ending.clone()],
        }
    } else if ending != "completed" {
        crate::verdict::Verdict {
            ending: crate::verdict::Ending::Interrupted,
            faults: vec![ending.clone()],
        }
    } else {
        crate::verdict::judge(&crate::verdict::Facts {
            watchdog_fault_states: lp.fault_states,
            lost_states: lp.lost_states,
            plant_guard: lp.plant_guard,
            miss_fraction: lp.deadline_misses as f64 / recorded.max(1) as f64,
            max_miss_fraction: cfg.max_miss_fraction,
            controller_deaths: &rc.controller_deaths,
            liveness_failures: &rc.liveness_failures,
            failovers: &rc.failovers,
            held_periods: &rc.held_periods,
            fallback_periods: &rc.fallback_periods,
        })
    };
    let events_not_streamed = lp.roles.events_not_streamed();
    let mut counters = RunCounters {
        mode: cfg.mode,
        periods_planned: periods,
        periods_recorded: recorded,
        deadline_misses: lp.deadline_misses,
        deadline_miss_fraction: lp.deadline_misses as f64 / recorded.max(1) as f64,
        late_commands: lp.late_commands,
        plant_guard_clamped: lp.plant_guard.0,
        plant_guard_refused: lp.plant_guard.1,
        miss_bursts: lp.bursts.clone(),
        longest_burst_not_timer: misses::longest_burst_not_timer(&missed),
        miss_causes,
        watchdog_fault_states: lp.fault_states,
        lost_states: lp.lost_states,
        rows_left_out,
        clamped_samples: clamped,
        rejected_commands: gate_counters.rejected_total(),
        gate: gate_counters,
        roles: lp.roles.counters.clone(),
        supervisor_loop_allocations: loop_allocations,
        supervisor_iceoryx2_loan_allocations: lp.loan_allocations,
        records: stream_report.clone(),
        controller_cgroups,
        orphans_killed,
        ending,
        verdict: crate::verdict::Verdict {
            ending: crate::verdict::Ending::Completed,
            faults: Vec::new(),
        },
    };
    counters.records.events_lost += events_not_streamed;
    let latency = lp.latency.clone();
    drop(lp);
    // Children that died hard (SIGKILL) leave their nodes behind: remove them now that
    // every child is gone, so the run leaves nothing in shared memory.
    ports._node.try_cleanup_dead_nodes();
    drop(ports);

    // The files of the end. Each is tried on its own; one that cannot be written is a
    // fault of the run's records (the verdict says so), never a reason to lose the others.
    reserve.release();
    record_faults.extend(stream_report.errors.iter().cloned());
    if stream_report.rows_not_streamed > 0 {
        record_faults.push(format!(
            "{} rows did not reach the stream in time (gaps in the trace until the end)",
            stream_report.rows_not_streamed
        ));
    }
    // counters.json first (the space reserved at the start takes it), then the rest;
    // if one of those fails, counters.json is written again with that fault in its
    // verdict.
    let base_verdict = verdict;
    let write_counters = |counters: &mut RunCounters, faults: &[String]| {
        let mut v = base_verdict.clone();
        if !faults.is_empty() {
            if v.ending == crate::verdict::Ending::Completed {
                v.ending = crate::verdict::Ending::CompletedWithFaults;
            }
            v.faults.push(format!(
                "the run's records are incomplete: {}",
                faults.join("; ")
            ));
        }
        counters.verdict = v;
        let path = out.join("counters.json");
        std::fs::write(&path, record::to_json(counters)).inspect_err(|_| {
            let _ = std::fs::remove_file(&path);
        })
    };
    let mut counters_written = write_counters(&mut counters, &record_faults);
    let before = record_faults.len();
    try_write(
        out,
        "metrics.json",
        record::to_json(&metrics).as_bytes(),
        &mut record_faults,
    );
    let summaries = latency.summaries();
    try_write(
        out,
        "latency.json",
        record::to_json(&summaries).as_bytes(),
        &mut record_faults,
    );
    if let Err(e) = latency.write_log(&out.join("latency.hlog"), recorded as f64 * cfg.period_s()) {
        let _ = std::fs::remove_file(out.join("latency.hlog"));
        let msg = format!("latency.hlog not written: {e:#}");
        ipc_types::say!("supervisor: recording degraded: {msg}");
        record_faults.push(msg);
    }
    if cfg.mode == ClockMode::Realtime {
        try_write(
            out,
            "misses.csv",
            misses::misses_csv(&missed).as_bytes(),
            &mut record_faults,
        );
    }
    // The streamed trace is the trace, unless rows could not be streamed (rewritten from
    // memory) or the disk refused them (what fitted stays: writing again would not fit).
    if stream_report.finished
        && !stream_report.trace_failed
        && stream_report.rows_written != trace.rows.len() as u64
    {
        try_write(
            out,
            "trace.csv",
            trace.to_csv().as_bytes(),
            &mut record_faults,
        );
    }
    if record_faults.len() > before || counters_written.is_err() {
        counters_written = write_counters(&mut counters, &record_faults);
    }
    match counters_written {
        // The final counters supersede the snapshots of the run.
        Ok(()) => {
            let _ = std::fs::remove_file(out.join("progress.json"));
        }
        Err(e) => {
            let msg =
                format!("counters.json not written: {e} (progress.json keeps the last snapshot)");
            ipc_types::say!("supervisor: recording degraded: {msg}");
            record_faults.push(msg);
            // The verdict returned (closing line, exit status) names every fault.
            let _ = write_counters(&mut counters, &record_faults);
        }
    }
    if let Some(e) = failure {
        return Err(e);
    }
    if counters.ending != "completed" {
        return Err(anyhow::Error::new(Interrupted(format!(
            "{}; partial results written to {}",
            counters.ending,
            out.display()
        ))));
    }
    Ok(StackOutcome {
        trace,
        metrics,
        counters,
        latency,
    })
}
