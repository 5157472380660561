//! The plant process: owns the model, publishes the state every period and applies the
//! supervisor's commands (and only the supervisor's: the plant-command service admits
//! one publisher).
//!
//! Per period k, in both clock modes:
//! 1. (realtime) sleep until the absolute deadline t₀ + k·T;
//! 2. publish state k (with the input applied over period k − 1) and wake the
//!    controllers and the supervisor;
//! 3. wait for the command answering k: in lockstep for as long as it takes (up to a
//!    watchdog), in realtime until the next deadline t₀ + (k+1)·T. A command that has not
//!    arrived by then is a deadline miss: counted, the previous input held; after
//!    `miss_limit` consecutive misses the plant applies 0 and flags a fault until the
//!    loop answers again;
//! 4. integrate x_k → x_{k+1} with that input held (the same call as the in-process run,
//!    so lockstep numbers are identical). With `actuation.realtime = arrival` the
//!    previous input acts from the tick to the command's receipt and the new one from
//!    there; with an emulated latency (lockstep) each command acts from its emulated
//!    arrival (`plant::actuation`), as `simulate` does. State k + 1 reports the
//!    command accepted for period k in `applied` either way.
//!
//! State N (the end of the run) is published with `STATE_FINAL`; the plant then waits for
//! the supervisor's stop and exits, dropping its ports.

use anyhow::{bail, Context};
use edrm_config::config::{ActuationMode, ClockMode, ValidConfig};
use edrm_os::clock::now_ns;
use edrm_os::signals;
use iceoryx2::port::update_connections::UpdateConnections as _;
use ipc_types::services::{self, Wake};
use ipc_types::wait::Waiter;
use plant::{JVec, Plant};
use std::time::Duration;
use wire::messages::*;

/// How long a lockstep plant waits for a command before it gives up on the loop.
pub const LOCKSTEP_WATCHDOG: Duration = Duration::from_secs(10);
/// How long the plant waits for the supervisor's start and stop.
pub const HANDSHAKE_TIMEOUT: Duration = Duration::from_secs(30);

/// What the plant counted over a run.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize)]
pub struct PlantCounters {
    /// Periods integrated
    pub periods: u64,
    /// Commands that missed their deadline (realtime)
    pub deadline_misses: u64,
    /// Periods in which the watchdog applied 0
    pub fault_periods: u64,
    /// Commands that arrived for an earlier period and were dropped
    pub stale_commands: u64,
    /// Commands whose tag did not verify (not the supervisor's, or altered): refused
    pub forged_commands: u64,
    /// Commands for the current period read after its deadline: counted as misses (and
    /// in `deadline_misses`), not applied
    pub late_commands: u64,
    /// Inputs beyond the run's limit that the plant clamped itself (the supervisor
    /// should have: any count here is a fault upstream)
    pub clamped_inputs: u64,
    /// Non-finite inputs the plant refused (it kept the previous value)
    pub refused_inputs: u64,
    /// The watchdog found the supervisor gone and the plant left with the motors at 0 V
    pub supervisor_lost: bool,
    /// The period at which it found the supervisor gone
    pub supervisor_lost_at_period: Option<u64>,
    /// Times the watchdog tripped (`miss_limit` consecutive misses)
    pub watchdog_trips: u64,
    /// The period of its last trip
    pub last_watchdog_trip_period: Option<u64>,
    /// The period whose state left the physical range (`plant::divergence`): the plant
    /// published it as its last, flagged `STATE_DIVERGED`, and stopped integrating
    pub diverged_at_period: Option<u64>,
    /// Heap allocations of the loop's own code from the second period on (must be 0)
    pub loop_allocations: u64,
    /// Heap allocations inside iceoryx2's `loan_uninit` over the same span (one per
    /// state sent, see `services::send`)
    pub iceoryx2_loan_allocations: u64,
}

/// What the plant's last-stage guard did with one input.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Guard {
    /// Within the limit: applied as is
    Passed,
    /// Beyond ±limit: clamped to it
    Clamped,
    /// NaN or ±∞: refused, the previous input kept
    Refused,
}

/// The plant's own last check of an input `v` against ±`limit`, whatever the supervisor
/// did: no path (a bug in the gate, a rogue writer of the command segment) can put a
/// non-finite value or more than the limit on a motor. Returns the value to apply.
pub fn guard_input(v: f64, previous: f64, limit: f64) -> (f64, Guard) {
    if !v.is_finite() {
        (previous, Guard::Refused)
    } else if v.abs() > limit {
        (v.clamp(-limit, limit), Guard::Clamped)
    } else {
        (v, Guard::Passed)
    }
}

/// Realtime: whether a command this process read at `recv_ns` counts for the period
/// whose input is due at `due_ns`. What the queue held when the deadline passed does not
/// matter: a wait that overslept, or a plant that was not running, reads it late, and a
/// late command is a miss (the previous input is held; the supervisor sees
/// `STATE_MISSED`), never applied as if on time.
pub fn on_time(recv_ns: u64, due_ns: u64) -> bool {
    recv_ns <= due_ns
}

/// The plant's watchdog over consecutive deadline misses (realtime): under the limit
/// the previous input is held; at `miss_limit` misses in a row it trips and the motors
/// get 0 V until a command arrives on time again. Pure: the loop asks it, it says.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Watchdog {
    limit: u32,
    consecutive: u32,
}

/// What the watchdog says about one missed period.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Missed {
    /// Under the limit: hold the previous input
    Hold,
    /// The limit reached now: apply 0 and say so, once
    Trip,
    /// Beyond the limit: still 0
    Zero,
}

impl Watchdog {
    /// A watchdog that trips at `limit` consecutive misses.
    pub fn new(limit: u32) -> Self {
        Watchdog {
            limit,
            consecutive: 0,
        }
    }

    /// A command arrived on time: the count starts again.
    pub fn answered(&mut self) {
        self.consecutive = 0;
    }

    /// A period missed: what to apply.
    pub fn missed(&mut self) -> Missed {
        self.consecutive = self.consecutive.saturating_add(1);
        match self.consecutive.cmp(&self.limit) {
            std::cmp::Ordering::Less => Missed::Hold,
            std::cmp::Ordering::Equal => Missed::Trip,
            std::cmp::Ordering::Greater => Missed::Zero,
        }
    }

    /// Consecutive misses so far.
    pub fn consecutive(&self) -> u32 {
        self.consecutive
    }
}

/// The plant's ports and its reading of commands: it admits only those tagged under
/// the supervisor's key, and counts the rest.
struct Io {
    node: services::StackNode,
    waiter: Waiter,
    key: wire::auth::Key,
    publisher: iceoryx2::port::publisher::Publisher<services::Svc, JointState, ()>,
    commands: iceoryx2::port::subscriber::Subscriber<services::Svc, PlantCommand, ()>,
    /// The run's doorbells: the plant sleeps on its own, rings the controllers' and the
    /// supervisor's
    bells: ipc_types::bells::Bells,
    /// Lockstep: a controller that joins is waited for
    lockstep: bool,
    /// Commands for earlier periods, dropped
    stale: u64,
    /// Commands whose tag did not verify, refused
    forged: u64,
}

impl Io {
    /// Opens the plant's node and ports for the run of `cfg`.
    fn open(cfg: &ValidConfig, key: &wire::auth::Key) -> anyhow::Result<Io> {
        let run = cfg.run_id.as_str();
        let node = services::node(run, "plant")?;
        let publisher = services::state(&node, run)?
            .publisher_builder()
            .create()
            .map_err(|e| {
                services::IpcError::new(
                    "creating the state publisher (is another plant running for this run id?)",
                    e,
                )
            })?;
        let commands = services::subscriber(
            &services::plant_command(&node, run)?,
            services::PLANT_COMMAND_BUFFER,
            "plant-command",
        )?;
        let bells = ipc_types::bells::Bells::open(run)?;
        Ok(Io {
            node,
            waiter: Waiter::from_config(cfg),
            key: *key,
            publisher,
            commands,
            bells,
            lockstep: cfg.mode == edrm_config::config::ClockMode::Lockstep,
            stale: 0,
            forged: 0,
        })
    }

    /// Waits until `until_ns` (absolute) for a command accepted by `want`; drains
    /// everything received, counting commands for earlier periods as stale. The command
    /// comes back with the time this process received it [ns]: a command read after its
    /// deadline (because the wait overslept, or the process was not running) is late,
    /// whatever the queue holds.
    fn wait_for(
        &mut self,
        want: &dyn Fn(&PlantCommand) -> bool,
        until_ns: u64,
    ) -> anyhow::Result<Option<(PlantCommand, u64)>> {
        loop {
            let mut got = None;
            while let Some(sample) = self
                .commands
                .receive()
                .context("receiving plant commands")?
            {
                let c = *sample;
                if wire::auth::tag_plant(&self.key, &c) != c.tag {
                    // Not the supervisor's (or altered in the shared segment): refused.
                    self.forged += 1;
                    continue;
                }
                if want(&c) {
                    got = Some((c, now_ns()));
                } else if c.kind() == Some(PlantKind::Apply) {
                    self.stale += 1;
                }
            }
            if got.is_some() {
                return Ok(got);
            }
            let now = now_ns();
            if now >= until_ns || signals::termination_requested() {
                return Ok(None);
            }
            // Wake on the supervisor's ring (or spin, or poll); the waiter also returns
            // at the deadline and every 100 ms, to notice termination requests.
            let commands = &self.commands;
            self.waiter.wait(
                self.bells.bell(Wake::Plant),
                || commands.has_samples().unwrap_or(true),
                until_ns,
            );
            if !self.commands.has_samples().unwrap_or(true) {
                // Still waiting: connect controllers that started since the last state
                // and hand them its sample (history 1) — in lockstep a new shadow's
                // answer to it is what the loop waits for.
                let _ = self.publisher.update_connections();
                if self.lockstep {
                    // ... and wake it now, not at its next 100-ms look.
                    self.bells.ring(Wake::Controllers);
                }
            }
        }
    }

    /// The supervisor's `kind` command (start, stop), within [`HANDSHAKE_TIMEOUT`].
    fn handshake(&mut self, kind: PlantKind) -> anyhow::Result<Option<PlantCommand>> {
        let until = now_ns() + HANDSHAKE_TIMEOUT.as_nanos() as u64;
        Ok(self
            .wait_for(&|c| c.kind() == Some(kind), until)?
            .map(|(c, _)| c))
    }

    /// Publishes `state` and wakes whom it should wake (see `RunConfig::state_wakes`: an
    /// overdue state after a stall wakes nobody; the supervisor only when it is late).
    fn publish(
        &self,
        cfg: &ValidConfig,
        state: JointState,
        last: bool,
        loan_allocations: &mut u64,
    ) -> anyhow::Result<()> {
        services::send(&self.publisher, state, loan_allocations).context("publishing the state")?;
        if self.waiter.notifies() {
            let w = cfg.state_wakes(state.deadline_ns, state.publish_ns, last);
            if w.controllers {
                self.bells.ring(Wake::Controllers);
            }
            if w.supervisor {
                self.bells.ring(Wake::Supervisor);
            }
        }
        Ok(())
    }
}

/// Whether the loop goes on to the next period.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Flow {
    Next,
    Stop,
}

/// The plant's loop: the model, its state and input, and what it counts.
struct Loop<'a> {
    cfg: &'a ValidConfig,
    model: Plant,
    limits: [f64; edrm_config::MAX_JOINTS],
    start_ns: u64,
    x: plant::PlantState,
    applied: JVec,
    applied_seq: u64,
    cmd_recv_ns: u64,
    last_flags: u32,
    watchdog: Watchdog,
    counters: PlantCounters,
    parent: u32,
    allocations_at_start: u64,
    loan_allocations: u64,
    divergence: Option<plant::Divergence>,
    /// Lockstep with an emulated latency: when each command acts
    emulator: Option<plant::actuation::Emulator>,
}

impl<'a> Loop<'a> {
    /// The loop of `cfg`, its clock started at `start_ns` (the supervisor's start).
    fn new(cfg: &'a ValidConfig, start_ns: u64) -> anyhow::Result<Self> {
        let model = Plant::from_config(cfg).map_err(anyhow::Error::msg)?;
        let mut limits = [0.0; edrm_config::MAX_JOINTS];
        for (j, l) in limits.iter_mut().enumerate().take(cfg.joints()) {
            *l = cfg.input_limit(j);
        }
        let x = model.initial_state(cfg.initial_q_rad);
        let emulator = match &cfg.actuation.emulate {
            Some(e) if cfg.mode == ClockMode::Lockstep => Some(
                plant::actuation::Emulator::new(e, cfg.period_s()).map_err(anyhow::Error::msg)?,
            ),
            _ => None,
        };
        Ok(Loop {
            cfg,
            model,
            limits,
            start_ns,
            x,
            applied: JVec::zeros(),
            applied_seq: 0,
            cmd_recv_ns: 0,
            last_flags: 0,
            watchdog: Watchdog::new(cfg.miss_limit_periods()),
            counters: PlantCounters::default(),
            parent: std::os::unix::process::parent_id(),
            allocations_at_start: 0,
            loan_allocations: 0,
            divergence: None,
            emulator,
        })
    }

    fn realtime(&self) -> bool {
        self.cfg.mode == ClockMode::Realtime
    }

    /// Period `k`'s absolute deadline t₀ + k·T [ns] (realtime; 0 in lockstep).
    fn deadline_ns(&self, k: u64) -> u64 {
        if self.realtime() {
            self.start_ns + k * self.cfg.period_ns()
        } else {
            0
        }
    }

    /// One period (steps 1–4 of the module's list).
    fn period(&mut self, io: &mut Io, k: u64) -> anyhow::Result<Flow> {
        let periods = self.cfg.periods();
        if k == 1 {
            // Period 0 may still set things up (iceoryx2 connects lazily); from here on
            // nothing may allocate.
            self.allocations_at_start = edrm_os::alloc::allocations();
            self.loan_allocations = 0;
        }
        let deadline_ns = self.deadline_ns(k);
        if self.realtime() {
            io.waiter.sleep_until(deadline_ns);
        }
        let wake_ns = now_ns();
        if signals::termination_requested() {
            return Ok(Flow::Stop);
        }
        let diverged = self.model.divergence(&self.x);
        let state = self.state(k, deadline_ns, wake_ns, diverged.is_some());
        io.publish(self.cfg, state, k == periods, &mut self.loan_allocations)?;
        if let Some(d) = diverged {
            self.counters.diverged_at_period = Some(k);
            self.divergence = Some(d);
            return Ok(Flow::Stop);
        }
        if k == periods {
            return Ok(Flow::Stop);
        }
        // Period k's receipt stamp starts empty: a period whose command never came
        // says 0, not the previous command's (a late one's, after this tick) receipt.
        self.cmd_recv_ns = 0;
        let until = if self.realtime() {
            self.deadline_ns(k + 1)
        } else {
            now_ns() + LOCKSTEP_WATCHDOG.as_nanos() as u64
        };
        let got = io.wait_for(&|c| c.kind() == Some(PlantKind::Apply) && c.seq == k, until)?;
        self.last_flags = 0;
        let before = self.applied;
        let mut arrived_s = None;
        match self.on_time(got, until) {
            Some((c, recv_ns)) => {
                self.apply(&c, recv_ns, k);
                arrived_s = Some(recv_ns.saturating_sub(deadline_ns) as f64 * 1e-9);
            }
            None if signals::termination_requested() => return Ok(Flow::Stop),
            None if !self.realtime() => bail!(
                "lockstep: no command for period {k} within {LOCKSTEP_WATCHDOG:?}; the supervisor or a controller stopped answering"
            ),
            None => {
                if self.missed(k) == Flow::Stop {
                    return Ok(Flow::Stop);
                }
            }
        }
        self.integrate(k, &before, arrived_s);
        self.counters.periods += 1;
        Ok(Flow::Next)
    }

    /// Step 4: x_k → x_{k+1}. `before` was in force at the tick; `arrived_s` is when
    /// period k's command came (after the tick; none: it did not, the input held).
    fn integrate(&mut self, k: u64, before: &JVec, arrived_s: Option<f64>) {
        use plant::actuation::Pieces;
        let c = self.cfg;
        let (t, dt) = (c.time_of(k), c.period_s());
        let pieces = match (&mut self.emulator, arrived_s) {
            (Some(em), _) => {
                let (pieces, accepted) = em.period(k, t, &self.applied);
                if !accepted {
                    // Emulated as later than the next tick and dropped: the previous
                    // input stays, as the realtime plant keeps it past a deadline.
                    self.applied = *before;
                }
                pieces
            }
            (None, Some(at)) if c.actuation.realtime == ActuationMode::Arrival => {
                Pieces::switched(before, &self.applied, at.min(dt))
            }
            // The zero-order hold: the one step of the in-process run.
            _ => {
                return self
                    .model
                    .step(&mut self.x, t, dt, c.substeps, &self.applied)
            }
        };
        self.model
            .step_pieces(&mut self.x, t, dt, c.substeps, &pieces);
    }

    /// State `k` as published: the model's state, the input applied over period k − 1,
    /// the counters and the period's stamps.
    fn state(&self, k: u64, deadline_ns: u64, wake_ns: u64, diverged: bool) -> JointState {
        let n = self.cfg.joints();
        let mut state = JointState::ZERO;
        state.seq = k;
        state.t_s = self.cfg.time_of(k);
        state.joints = n as u32;
        state.flags = self.last_flags
            | if k == self.cfg.periods() || diverged {
                STATE_FINAL
            } else {
                0
            }
            | if diverged { STATE_DIVERGED } else { 0 };
        for j in 0..n {
            state.q_rad[j] = self.x.q[j];
            state.qd_rad_s[j] = self.x.qd[j];
            state.ia_a[j] = self.x.ia[j];
            state.applied[j] = self.applied[j];
        }
        let c = &self.counters;
        state.applied_seq = self.applied_seq;
        state.deadline_misses = c.deadline_misses;
        state.late_commands = c.late_commands;
        state.guard_clamped = c.clamped_inputs;
        state.guard_refused = c.refused_inputs;
        state.deadline_ns = deadline_ns;
        state.wake_ns = wake_ns;
        state.cmd_recv_ns = self.cmd_recv_ns;
        state.publish_ns = now_ns();
        state
    }

    /// The command if it counts: on time only if read before the deadline (realtime); a
    /// late one is a miss and is not applied — the input of the period it answered has
    /// already been held.
    fn on_time(
        &mut self,
        got: Option<(PlantCommand, u64)>,
        until_ns: u64,
    ) -> Option<(PlantCommand, u64)> {
        match got {
            Some((_, recv_ns)) if self.realtime() && !on_time(recv_ns, until_ns) => {
                self.counters.late_commands += 1;
                // Stamped all the same: the loop's latency of a missed period is its
                // command's real (late) receipt.
                self.cmd_recv_ns = recv_ns;
                None
            }
            other => other,
        }
    }

    /// Period `k`'s command, through the plant's own guard.
    fn apply(&mut self, c: &PlantCommand, recv_ns: u64, k: u64) {
        self.cmd_recv_ns = recv_ns;
        self.watchdog.answered();
        for j in 0..self.cfg.joints() {
            let (v, g) = guard_input(c.values[j], self.applied[j], self.limits[j]);
            self.applied[j] = v;
            match g {
                Guard::Passed => {}
                Guard::Clamped => self.counters.clamped_inputs += 1,
                Guard::Refused => self.counters.refused_inputs += 1,
            }
        }
        self.applied_seq = k;
    }

    /// Period `k` missed its deadline: counted, the input held or, once the watchdog has
    /// tripped, 0 V — and then, if the supervisor is gone, the end.
    fn missed(&mut self, k: u64) -> Flow {
        self.counters.deadline_misses += 1;
        self.last_flags |= STATE_MISSED;
        match self.watchdog.missed() {
            Missed::Hold => return Flow::Next,
            Missed::Trip => {
                self.counters.watchdog_trips += 1;
                self.counters.last_watchdog_trip_period = Some(k);
                edrm_os::alarm!(
                    "plant: watchdog: {} consecutive deadline misses at period {k}; applying 0 until commands return",
                    self.watchdog.consecutive()
                );
            }
            Missed::Zero => {}
        }
        self.applied = JVec::zeros();
        self.counters.fault_periods += 1;
        self.last_flags |= STATE_FAULT;
        // With the motors at 0 V, check (one syscall, fault path only) whether the
        // supervisor is gone; if so there is no one to answer.
        if std::os::unix::process::parent_id() != self.parent {
            edrm_os::alarm!(
                "plant: the supervisor is gone (period {k}); the motors are at 0 V; exiting"
            );
            self.counters.supervisor_lost = true;
            self.counters.supervisor_lost_at_period = Some(k);
            return Flow::Stop;
        }
        Flow::Next
    }

    /// After the last period: the allocation counts, the divergence said, the
    /// supervisor's stop awaited (or, the supervisor gone, what it left removed).
    fn finish(mut self, io: &mut Io) -> anyhow::Result<PlantCounters> {
        let total = edrm_os::alloc::allocations().saturating_sub(self.allocations_at_start);
        let c = &mut self.counters;
        c.loop_allocations = total - self.loan_allocations.min(total);
        c.iceoryx2_loan_allocations = self.loan_allocations;
        if let (Some(d), Some(k)) = (self.divergence, c.diverged_at_period) {
            edrm_os::alarm!("plant: FAULT: the state diverged at period {k}: {d}; stopped integrating (an unstable loop, or a step too long for the motors)");
        }
        if c.supervisor_lost {
            // The supervisor died without removing its node: once the controllers
            // (which leave on its death too) are gone, remove what it left, so the run
            // leaves nothing in shared memory when this process drops its own ports.
            services::clean_up_after_the_dead(
                &io.node,
                self.cfg.run_id.as_str(),
                Duration::from_secs(2),
            );
        } else {
            // The supervisor must read the final state before this publisher goes away.
            let _ = io.handshake(PlantKind::Stop)?;
        }
        c.stale_commands = io.stale;
        c.forged_commands = io.forged;
        Ok(self.counters)
    }
}

/// Runs the plant of `cfg` until the run ends or a termination request arrives; only
/// commands tagged under `key` (the supervisor's, see `wire::auth`) are read. The
/// life cycle: open the ports, wait for the supervisor's start, run the periods, finish.
pub fn run(cfg: &ValidConfig, key: &wire::auth::Key) -> anyhow::Result<PlantCounters> {
    edrm_os::rt::off_loop_core(cfg, edrm_os::rt::Role::Plant);
    let mut io = Io::open(cfg, key)?;
    // Real-time set-up (pinning to the loop's core among it) once the start-up work is
    // done, so that work never ran on the loop's core.
    for w in edrm_os::rt::apply(cfg, edrm_os::rt::Role::Plant) {
        edrm_os::alarm!("plant: warning: {w}");
    }
    let Some(start) = io.handshake(PlantKind::Start)? else {
        if signals::termination_requested() {
            return Ok(PlantCounters::default());
        }
        bail!("no start command from the supervisor within {HANDSHAKE_TIMEOUT:?}");
    };
    let mut plant = Loop::new(cfg, start.start_ns)?;
    for k in 0..=cfg.periods() {
        if plant.period(&mut io, k)? == Flow::Stop {
            break;
        }
    }
    plant.finish(&mut io)
}

#[cfg(test)]
mod tests {
    use super::{on_time, Missed, Watchdog};

    #[test]
    fn the_watchdog_holds_under_its_limit_trips_once_at_it_and_starts_again_on_an_answer() {
        let mut w = Watchdog::new(3);
        assert_eq!(w.missed(), Missed::Hold);
        assert_eq!(w.missed(), Missed::Hold);
        assert_eq!(w.missed(), Missed::Trip);
        assert_eq!(w.missed(), Missed::Zero);
        assert_eq!(w.missed(), Missed::Zero);
        assert_eq!(w.consecutive(), 5);
        w.answered();
        assert_eq!(w.consecutive(), 0);
        assert_eq!(w.missed(), Missed::Hold);
        assert_eq!(w.missed(), Missed::Hold);
        assert_eq!(w.missed(), Missed::Trip, "a new streak trips again");
        let mut one = Watchdog::new(1);
        assert_eq!(
            one.missed(),
            Missed::Trip,
            "a limit of 1 trips at the first miss"
        );
    }

    #[test]
    fn the_last_stage_clamps_and_refuses_what_the_gate_should_have() {
        use super::{guard_input, Guard};
        assert_eq!(guard_input(3.0, 1.0, 40.0), (3.0, Guard::Passed));
        assert_eq!(guard_input(-40.0, 1.0, 40.0), (-40.0, Guard::Passed));
        assert_eq!(guard_input(1e300, 1.0, 40.0), (40.0, Guard::Clamped));
        assert_eq!(guard_input(-41.0, 1.0, 40.0), (-40.0, Guard::Clamped));
        assert_eq!(guard_input(f64::NAN, 1.5, 40.0), (1.5, Guard::Refused));
        assert_eq!(
            guard_input(f64::INFINITY, -2.0, 40.0),
            (-2.0, Guard::Refused)
        );
    }

    #[test]
    fn a_command_read_after_its_deadline_is_late_whatever_the_queue_held() {
        let due = 5_000_000;
        assert!(on_time(due - 1, due));
        assert!(on_time(due, due));
        assert!(!on_time(due + 1, due));
    }
}
