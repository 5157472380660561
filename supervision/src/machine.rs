//! The supervisor's period as one machine: the shell reads a state or a command, or
//! finds time passed, and hands it in ([`Supervisor::on`]); the machine judges it with
//! the gate and the roles and says what to do ([`Action`]): forward this plant command,
//! publish the roster. It sends nothing and reads no clock (every time is in its
//! input); what it asks of processes goes through [`Procs`], the shell's.
//!
//! One period, realtime (the shell's side in `runtime::stack::run`):
//!
//! 1. [`Input::State`]: state k opens the gate, its forward deadline is set (80 % into
//!    the period, `ValidConfig::forward_by_ns`), scheduled switches happen
//!    ([`Roles::on_open`]); a joint with nobody in charge is held or given its
//!    fallback at once.
//! 2. [`Input::Command`] for each answer: the gate's verdict; the last one completes
//!    the period: [`Action::Forward`].
//! 3. [`Input::Tick`] between reads: past the forward deadline, a standby stands in for
//!    a joint that did not answer and the rest are held: [`Action::Forward`].
//! 4. [`Input::Forwarded`] once the shell has sent the command: liveness is judged
//!    ([`Roles::judge_liveness`]), never before the command is out.
//! 5. [`Input::Due`] once the period's command is out: processes are started, told or
//!    assigned ([`Roles::start_due_swaps`]); in lockstep at the very state they are due.
//!
//! Between periods: a child's exit ([`Input::Exited`]) and the watch on silent shadows
//! ([`Input::Watch`]), each settled as a state is (the roster, the forward, the dead
//! joints' answers); a swap request, a swap given up and a prepare
//! ([`Input::SwapRequested`], [`Input::Prepare`]); the requests' answers, polled
//! between periods ([`Supervisor::answer_requests`]: a swap not ready in time is
//! abandoned there).

use crate::gate::{CommandVerdict, Gate};
use crate::limits::Limiter;
use crate::requests::{Answer, Requests, SwapOutcome};
use crate::roles::{Procs, Roles, REQUESTED};
use edrm_config::config::{ClockMode, LawId, ValidConfig};
use edrm_config::MAX_JOINTS;
use std::path::Path;
use std::time::Duration;
use wire::messages::{EventTags, JointCommand, PlantCommand, Severity};

/// What the shell hands the machine.
#[derive(Debug, Clone, Copy)]
pub enum Input<'a> {
    /// The plant's state `seq` was read: it opens its period. `deadline_ns` is its
    /// period's deadline and `publish_ns` when the plant published it (both 0 in
    /// lockstep); `qd_rad_s` its joint velocities (the damping fallback's).
    State {
        seq: u64,
        deadline_ns: u64,
        publish_ns: u64,
        qd_rad_s: &'a [f64; MAX_JOINTS],
    },
    /// A controller's command, read at `recv_ns`.
    Command {
        command: &'a JointCommand,
        recv_ns: u64,
    },
    /// Realtime, between reads: the clock reads `now_ns`.
    Tick { now_ns: u64 },
    /// The plant command of an [`Action::Forward`] is out.
    Forwarded,
    /// The period's command is out: what the processes are due at state `seq`.
    Due { seq: u64 },
    /// Child `name` exited (`status` in words) while state `seq` was the last read.
    Exited {
        name: &'a str,
        status: &'a str,
        seq: u64,
    },
    /// `supervisor swap`: joint `joint` to `law` (of executable `exe`, with `gains`)
    /// from state `seq` on; the outcome is [`Actions::swap`].
    SwapRequested {
        joint: usize,
        law: &'a LawId,
        seq: u64,
        exe: Option<&'a Path>,
        gains: Option<&'a str>,
    },
    /// `supervisor swap --exec EXE --prepare N`: keep at least `count` warm spares of
    /// `exe`, running `law` (started by a later [`Input::Due`], as every spare is).
    Prepare {
        exe: &'a Path,
        law: &'a LawId,
        count: usize,
    },
    /// Between periods, state `seq` the last read `since_state` ago: the watch on the
    /// shadows (a silent one is abandoned, so it cannot hold its joint's swap slot or,
    /// in lockstep, the loop).
    Watch { seq: u64, since_state: Duration },
}

/// Lockstep: how long the loop waits for a shadow's answer (the controllers in charge
/// having answered) before the shadow is abandoned.
pub const LOCKSTEP_SHADOW_WAIT: Duration = Duration::from_secs(3);

/// Realtime: how long a shadow may stay silent (no answer to any state) before it is
/// abandoned.
pub const SHADOW_SILENCE: Duration = Duration::from_secs(3);

/// What the machine asks the shell to do, in order.
#[derive(Debug, Clone, Copy)]
pub enum Action {
    /// Publish [`Roles::roster`]: it changed.
    PublishRoster,
    /// Send this plant command (limited, not yet stamped or tagged) and then hand in
    /// [`Input::Forwarded`]. `at_deadline`: forwarded at the forward deadline, `held`:
    /// a joint was held there.
    Forward {
        command: PlantCommand,
        at_deadline: bool,
        held: bool,
    },
}

/// The actions of one input (at most a few; no allocation), and the gate's verdict on
/// an [`Input::Command`].
#[derive(Debug, Clone, Default)]
pub struct Actions {
    list: [Option<Action>; 3],
    /// [`Input::Command`]: what the gate said of it
    pub verdict: Option<CommandVerdict>,
    /// [`Input::SwapRequested`]: the new controller's instance, or why it could not
    /// start
    pub swap: Option<Result<u64, String>>,
}

impl Actions {
    fn push(&mut self, a: Action) {
        // No input asks for more than two (a roster and a forward): the room is never
        // short, and a test build says so if a change ever makes it.
        let slot = self.list.iter_mut().find(|s| s.is_none());
        debug_assert!(slot.is_some(), "more actions than Actions holds: {a:?}");
        if let Some(slot) = slot {
            *slot = Some(a);
        }
    }

    /// The actions, in the order to carry them out.
    pub fn iter(&self) -> impl Iterator<Item = Action> + '_ {
        self.list.iter().flatten().copied()
    }
}

/// The gate, the limiter and the roles, and what the open period needs of them.
pub struct Supervisor {
    gate: Gate,
    limiter: Limiter,
    roles: Roles,
    /// The control requests in progress
    requests: Requests,
    joints: usize,
    lockstep: bool,
    /// The control rate [Hz] (the plant publishes every period: states count time)
    rate_hz: u32,
    /// How long after its period's deadline a state is forwarded at the latest [ns]
    /// (`ValidConfig::forward_by_ns`)
    forward_lead_ns: u64,
    /// Realtime: when the open state must be forwarded at the latest [ns]
    forward_by_ns: Option<u64>,
    /// Whether the open state came out before its forward deadline (lockstep: always):
    /// only such periods count against a silent controller
    open_fair: bool,
    /// q̇ of the open state (the damping fallback's)
    open_qd: [f64; MAX_JOINTS],
    /// The state whose dead joints were filled
    filled_for: Option<u64>,
    /// When the last accepted command arrived [ns] (sent on as `last_cmd_recv_ns`)
    last_accept_ns: u64,
}

impl Supervisor {
    /// The machine of a run whose gate knows its first controllers.
    pub fn new(cfg: &ValidConfig, gate: Gate, limiter: Limiter, roles: Roles) -> Self {
        Supervisor {
            gate,
            limiter,
            roles,
            requests: Requests::default(),
            joints: cfg.joints(),
            rate_hz: cfg.rate_hz,
            lockstep: cfg.mode == ClockMode::Lockstep,
            forward_lead_ns: cfg.forward_by_ns(0),
            forward_by_ns: None,
            open_fair: true,
            open_qd: [0.0; MAX_JOINTS],
            filled_for: None,
            last_accept_ns: 0,
        }
    }

    /// Judges `input`; what to do about it.
    pub fn on(&mut self, procs: &mut dyn Procs, input: Input) -> anyhow::Result<Actions> {
        let mut out = Actions::default();
        match input {
            Input::State {
                seq,
                deadline_ns,
                publish_ns,
                qd_rad_s,
            } => self.open(seq, (deadline_ns, publish_ns), qd_rad_s, &mut out)?,
            Input::Command { command, recv_ns } => self.offer(command, recv_ns, &mut out),
            Input::Tick { now_ns } => self.tick(now_ns, &mut out),
            Input::Forwarded => {
                let seq = self.gate.open_seq();
                let fair = self.open_fair;
                if self
                    .roles
                    .judge_liveness(procs, &mut self.gate, seq, fair)?
                {
                    out.push(Action::PublishRoster);
                }
            }
            Input::Due { seq } => {
                if !self.gate.pending() {
                    self.roles.start_due_swaps(procs, &mut self.gate, seq)?;
                }
            }
            Input::Exited { name, status, seq } => {
                let gate = &mut self.gate;
                let roster_changed = self.roles.on_exit(procs, gate, name, status, seq)?;
                self.settle(roster_changed, &mut out);
            }
            Input::SwapRequested {
                joint,
                law,
                seq,
                exe,
                gains,
            } => {
                let (gate, why) = (&mut self.gate, REQUESTED.to_string());
                let started =
                    self.roles
                        .request_swap(procs, gate, joint, law.clone(), seq, why, exe, gains);
                out.swap = Some(started.map_err(|e| format!("{e:#}")));
            }
            Input::Prepare { exe, law, count } => {
                let why = "asked by `supervisor swap --prepare`";
                self.roles.keep_spares(exe, law, count, why);
            }
            Input::Watch { seq, since_state } => {
                if self.watch_shadows(procs, seq, since_state) {
                    self.settle(false, &mut out);
                }
            }
        }
        Ok(out)
    }

    /// State `seq` opens the gate; its forward deadline and fairness from its
    /// (deadline, publish) times [ns]; scheduled switches happen ([`Roles::on_open`]).
    fn open(
        &mut self,
        seq: u64,
        (deadline_ns, publish_ns): (u64, u64),
        qd_rad_s: &[f64; MAX_JOINTS],
        out: &mut Actions,
    ) -> anyhow::Result<()> {
        self.gate.open(seq);
        self.forward_by_ns = (!self.lockstep).then(|| self.forward_by(deadline_ns));
        self.open_fair = deadline_ns == 0 || publish_ns < self.forward_by(deadline_ns);
        self.open_qd = *qd_rad_s;
        let roster_changed = self.roles.on_open(&mut self.gate, seq)?;
        self.settle(roster_changed, out);
        Ok(())
    }

    /// The gate's verdict on `command`, read at `recv_ns`; the last answer forwards.
    fn offer(&mut self, command: &JointCommand, recv_ns: u64, out: &mut Actions) {
        let verdict = self.gate.offer(command);
        if verdict == CommandVerdict::Accepted {
            self.last_accept_ns = recv_ns;
        }
        out.verdict = Some(verdict);
        if self.gate.complete() {
            out.push(self.forward(false, false));
        }
    }

    /// Past the forward deadline: a standby's answer stands in for a joint that did
    /// not answer ([`Roles::on_missing`]), the rest are held, and the period goes out.
    fn tick(&mut self, now_ns: u64, out: &mut Actions) {
        if !(self.gate.pending() && self.forward_by_ns.is_some_and(|t| now_ns >= t)) {
            return;
        }
        let seq = self.gate.open_seq();
        for j in 0..self.joints {
            if !self.gate.answered(j) {
                self.roles.on_missing(&mut self.gate, j, seq);
            }
        }
        let held = (0..self.joints).any(|j| !self.gate.answered(j));
        out.push(self.forward(true, held));
    }

    /// Abandons the shadows that are silent: in lockstep one that has not answered the
    /// open state for [`LOCKSTEP_SHADOW_WAIT`] while every controller in charge has
    /// (hung, or never came up: the only case where a lockstep run's swap timing
    /// depends on the clock, and it is a fault); in realtime one that has answered none
    /// of the last [`SHADOW_SILENCE`] of states (a wrong executable, a hung start).
    /// Whether any was.
    fn watch_shadows(&mut self, procs: &mut dyn Procs, seq: u64, since_state: Duration) -> bool {
        let mut abandoned = false;
        if self.lockstep {
            let stuck = self.gate.pending()
                && since_state > LOCKSTEP_SHADOW_WAIT
                && (0..self.joints).all(|j| self.gate.answered(j));
            if !stuck {
                return false;
            }
            let missing = self.gate.shadows_missing();
            for j in (0..self.joints).filter(|j| missing & (1 << j) != 0) {
                let why = format!(
                    "FAULT: no answer to state {seq} within {LOCKSTEP_SHADOW_WAIT:?} in lockstep"
                );
                self.roles.abandon(procs, &mut self.gate, j, &why);
                abandoned = true;
            }
            return abandoned;
        }
        let limit = (SHADOW_SILENCE.as_secs_f64() * self.rate_hz as f64) as u64;
        for j in 0..self.joints {
            self.roles.watch_shadow(&self.gate, j, seq);
            let silent = self.gate.shadow_silent_states(j);
            if silent < limit {
                continue;
            }
            let why = format!(
                "FAULT: no answer to any of {silent} states ({:.1} s) in realtime",
                silent as f64 / self.rate_hz as f64
            );
            self.roles.abandon(procs, &mut self.gate, j, &why);
            abandoned = true;
        }
        abandoned
    }

    /// What follows a decision of the roles: the roster published if it changed, the
    /// period forwarded if it is complete, and joints without a controller in charge
    /// answered with the hold or the fallback (once per state, so the loop never waits
    /// for a controller that is gone).
    fn settle(&mut self, roster_changed: bool, out: &mut Actions) {
        if roster_changed {
            out.push(Action::PublishRoster);
        }
        if self.gate.complete() {
            out.push(self.forward(false, false));
            return;
        }
        let open = self.gate.open_seq();
        if self.gate.pending() && self.roles.any_dead() && self.filled_for != Some(open) {
            self.filled_for = Some(open);
            self.roles.fill_dead(&mut self.gate, &self.open_qd);
            if self.gate.complete() {
                out.push(self.forward(false, false));
            }
        }
    }

    /// The open period's plant command, assembled and limited.
    fn forward(&mut self, at_deadline: bool, held: bool) -> Action {
        let mut command = self.gate.assemble(&mut self.limiter);
        command.last_cmd_recv_ns = self.last_accept_ns;
        Action::Forward {
            command,
            at_deadline,
            held,
        }
    }

    /// The forward deadline of a state whose period's deadline is `deadline_ns`
    /// (`ValidConfig::forward_by_ns`: 80 % into the period).
    fn forward_by(&self, deadline_ns: u64) -> u64 {
        deadline_ns + self.forward_lead_ns
    }

    /// Realtime: when the open state must be forwarded at the latest [ns].
    pub fn forward_by_ns(&self) -> Option<u64> {
        self.forward_by_ns
    }

    /// The gate.
    pub fn gate(&self) -> &Gate {
        &self.gate
    }

    /// The roles.
    pub fn roles(&self) -> &Roles {
        &self.roles
    }

    /// The control requests in progress.
    pub fn requests(&self) -> &Requests {
        &self.requests
    }

    /// The control requests in progress, to add one ([`Requests::swap_started`],
    /// [`Requests::prepare_started`]) or forget them all.
    pub fn requests_mut(&mut self) -> &mut Requests {
        &mut self.requests
    }

    /// The requests that ended by `now_ns` (between periods): a swap whose new
    /// controller was not ready within [`crate::requests::SWAP_TIMEOUT`] has its shadow
    /// abandoned here.
    pub fn answer_requests(&mut self, procs: &mut dyn Procs, now_ns: u64) -> Vec<Answer> {
        let answers = self.requests.answered(&self.roles, now_ns);
        for a in &answers {
            if let Answer::Swap {
                joint,
                outcome: SwapOutcome::TimedOut,
                ..
            } = a
            {
                self.roles
                    .abandon(procs, &mut self.gate, *joint, "not ready in time");
            }
        }
        answers
    }

    /// The limiter (its clamp counts).
    pub fn limiter(&self) -> &Limiter {
        &self.limiter
    }

    /// Records an event the shell noticed (a stranger on the command service, a
    /// refused request): said, streamed and counted as the roles' own are.
    pub fn declare(&mut self, severity: Severity, tags: EventTags, msg: String) {
        self.roles.declare(severity, tags, msg);
    }

    /// Brings the roster's standbys and ready spares up to date; whether it changed
    /// (publish it).
    pub fn refresh_roster(&mut self) -> bool {
        self.roles.refresh_roster()
    }

    /// The roles and the gate, for the tests' set-up (standbys, swaps).
    #[cfg(test)]
    pub(crate) fn parts(&mut self) -> (&mut Roles, &mut Gate) {
        (&mut self.roles, &mut self.gate)
    }

    /// The machine's parts, at the end of the run.
    pub fn into_parts(self) -> (Gate, Limiter, Roles) {
        (self.gate, self.limiter, self.roles)
    }
}
