//! The controller process: one per joint for laws (24) and (33), one for all joints for
//! law (45). It wakes on the plant's state event, runs its law on the newest state and
//! publishes the command with the answered sequence, its instance id and timestamps.
//!
//! The life cycle: [`Io::open`] (node and ports), then one [`Loop::answer`] per state
//! until the final one, then the counters. For tests of the supervisor's validation,
//! [`crate::inject`] alters its commands (feature `inject`, off in release builds).

use crate::inject::{self, Inject};
use crate::law::{build_joint_law, JointInput, JointLaw, LawState};
use crate::torque::TorqueLaw;
use anyhow::Context;
use edrm_config::config::{LawId, LawKind, ValidConfig};
use edrm_os::clock::now_ns;
use edrm_os::signals;
use ipc_types::services::{self, IpcError, Wake};
use ipc_types::wait::Waiter;
use model::JVec;
use wire::messages::*;

/// Which joints this process controls and with what.
#[derive(Debug, Clone)]
pub struct Assignment {
    /// Joint index (ignored for the torque law, which controls all joints)
    pub joint: usize,
    /// The law (its wire code goes into every command)
    pub law: LawId,
    /// Instance id assigned by the supervisor
    pub instance_id: u64,
    /// Optional fault injection
    pub inject: Option<Inject>,
    /// Start as a shadow (a swap's replacement or a hot standby): compute every period,
    /// follow the active controller's state, take over when the roster names this
    /// instance
    pub shadow: bool,
    /// Its key: every command it sends carries the tag under it ([`wire::auth`])
    pub key: wire::auth::Key,
}

/// The law a controller process runs: one joint's, or law (45) for every joint.
pub enum Laws {
    /// A per-joint voltage law: this tree's (24) or (33), or one of its own (the SDK)
    Joint(Box<dyn JointLaw>),
    /// The centralised torque law (45)
    Torque(Box<TorqueLaw>),
}

impl Laws {
    /// The built-in law of `role`: its joint's (24) or (33) with that joint's gains, or
    /// (45). An external law has no built-in implementation: its own process builds it
    /// ([`crate::sdk`]).
    pub fn builtin(cfg: &ValidConfig, role: &Assignment) -> anyhow::Result<Laws> {
        Ok(match role.law {
            LawId::Builtin(LawKind::Torque) => Laws::Torque(Box::new(TorqueLaw::from_config(cfg)?)),
            LawId::Builtin(law) => Laws::Joint(build_joint_law(cfg, role.joint, law)?),
            LawId::External(ref name) => anyhow::bail!(
                "law {name:?} is not built into this controller (an external law runs in its own executable: --exec)"
            ),
        })
    }
}

/// Commands this process sent.
#[derive(Debug, Clone, Copy, Default, serde::Serialize)]
pub struct ControllerCounters {
    /// States answered
    pub answered: u64,
    /// States skipped because a newer one was already there
    pub skipped: u64,
    /// Shadow periods that imported the active controller's exported state
    pub imported: u64,
    /// Shadow periods that back-calculated the estimate from the applied voltage
    pub back_calculated: u64,
    /// The run ended normally (the plant's final state arrived)
    pub saw_final: bool,
    /// Law (45): samples in which its torque limiter (46) was active, per joint
    pub torque_limited: [u64; edrm_config::MAX_JOINTS],
    /// Whether this shadow became the active controller
    pub took_over: bool,
    /// The first state it answered as the active controller
    pub took_over_at_seq: u64,
    /// Heap allocations of the loop's own code from the second answered state on (must be 0)
    pub loop_allocations: u64,
    /// Heap allocations inside iceoryx2's `loan_uninit` over the same span (one per
    /// command sent, see `services::send`)
    pub iceoryx2_loan_allocations: u64,
    /// The cores it ran on at its end (bit c: core c)
    pub cpu_mask: u64,
    /// This life ended by [`edrm_os::signals::RETIRE_SIGNAL`]: a warm spare whose
    /// process went back to waiting for its next assignment
    pub retired_to_spare: bool,
}

/// A shadow's per-period alignment with the controller in charge, so that its first
/// command after taking over continues the applied voltage: with the same law it
/// imports the state the active controller exported after answering the previous state
/// (bit-identical continuation); otherwise, or if that command is missing, it shifts its
/// estimate by (applied − own output) of the previous period (back-calculation).
#[allow(clippy::too_many_arguments)]
fn follow(
    law: &mut dyn JointLaw,
    leader_sub: Option<&iceoryx2::port::subscriber::Subscriber<services::Svc, JointCommand, ()>>,
    roster: Option<&Roster>,
    state: &JointState,
    role: &Assignment,
    code: u32,
    prev_output: Option<f64>,
    recent: &mut [Option<JointCommand>; RECENT],
    counters: &mut ControllerCounters,
) -> anyhow::Result<()> {
    let (j, me) = (role.joint, role.instance_id);
    // Other instances' recent commands for this joint, by sequence: the one answering
    // the previous state is needed, and it may have been drained already (a shadow
    // that lags sees the leader's answers to later states in the same batch).
    if let Some(sub) = leader_sub {
        while let Some(c) = sub
            .receive()
            .context("receiving the active controller's commands")?
        {
            if c.joint as usize == j && c.instance_id != me {
                recent[(c.seq % RECENT as u64) as usize] = Some(*c);
            }
        }
    }
    // The controller in charge of the previous state; before the roster arrives, any
    // other instance commanding this joint.
    let prev = state.seq.saturating_sub(1);
    let leader = roster.map(|r| r.active_for(prev, j));
    let answer = recent[(prev % RECENT as u64) as usize].filter(|c| {
        c.seq + 1 == state.seq && c.law == code && leader.is_none_or(|id| c.instance_id == id)
    });
    if let Some(c) = answer {
        law.import_state(&LawState {
            law: code,
            values: c.law_state,
        })?;
        counters.imported += 1;
    } else if let Some(v) = prev_output {
        law.shift_estimate(state.applied[j] - v);
        counters.back_calculated += 1;
    }
    Ok(())
}

/// Commands of other instances a shadow remembers, by sequence.
const RECENT: usize = 16;

/// The controller's ports: the plant's states in, its commands out, the supervisor's
/// wake-up and roster, and (a shadow's) the active controller's commands.
struct Io {
    _node: services::StackNode,
    waiter: Waiter,
    states: iceoryx2::port::subscriber::Subscriber<services::Svc, JointState, ()>,
    publisher: iceoryx2::port::publisher::Publisher<services::Svc, JointCommand, ()>,
    /// The run's doorbells: the controller sleeps on the controllers' bell and rings
    /// the supervisor's
    bells: ipc_types::bells::Bells,
    roster: iceoryx2::port::subscriber::Subscriber<services::Svc, Roster, ()>,
    leader: Option<iceoryx2::port::subscriber::Subscriber<services::Svc, JointCommand, ()>>,
}

impl Io {
    /// Opens the node and ports of `role` in the run of `cfg`.
    fn open(cfg: &ValidConfig, role: &Assignment) -> anyhow::Result<Io> {
        let tag = if role.law == LawId::Builtin(LawKind::Torque) {
            "controller-all".to_string()
        } else {
            format!("controller-{}-{}", role.joint, role.instance_id)
        };
        Io::open_as(cfg, &tag, role.shadow)
    }

    /// Opens the node `tag` and its ports in the run of `cfg` (a shadow's with the
    /// subscriber to the other instances' commands).
    fn open_as(cfg: &ValidConfig, tag: &str, shadow: bool) -> anyhow::Result<Io> {
        let run = cfg.run_id.as_str();
        let node = services::node(run, tag)?;
        let states = services::subscriber(
            &services::state(&node, run)?,
            services::STATE_BUFFER,
            "state",
        )?;
        let publisher = services::publisher(&services::commands(&node, run)?, "command")?;
        let bells = ipc_types::bells::Bells::open(run)?;
        let roster = services::roster(&node, run)?
            .subscriber_builder()
            .create()
            .map_err(|e| IpcError::new("creating the roster subscriber", e))?;
        // A shadow reads the active controller's commands to import its exported state.
        let leader = if shadow {
            Some(services::subscriber(
                &services::commands(&node, run)?,
                services::COMMAND_BUFFER,
                "shadow's command",
            )?)
        } else {
            None
        };
        Ok(Io {
            _node: node,
            waiter: Waiter::from_config(cfg),
            states,
            publisher,
            bells,
            roster,
            leader,
        })
    }

    /// The newest state queued (older ones are superseded, counted in `skipped`); if
    /// none, waits for the plant's wake-up and says `None`.
    fn newest_state(&self, skipped: &mut u64) -> anyhow::Result<Option<JointState>> {
        let mut newest: Option<JointState> = None;
        while let Some(s) = self.states.receive().context("receiving states")? {
            if newest.is_some() {
                *skipped += 1;
            }
            newest = Some(*s);
        }
        if newest.is_none() && !signals::termination_requested() {
            let states = &self.states;
            self.waiter.wait(
                self.bells.bell(Wake::Controllers),
                || states.has_samples().unwrap_or(true),
                u64::MAX,
            );
        }
        Ok(newest)
    }

    /// Tags and sends `c` under `key`.
    fn send(
        &self,
        mut c: JointCommand,
        key: &wire::auth::Key,
        loan_allocations: &mut u64,
    ) -> anyhow::Result<()> {
        c.publish_ns = now_ns();
        c.tag = wire::auth::tag_command(key, &c);
        services::send(&self.publisher, c, loan_allocations).context("publishing a command")?;
        Ok(())
    }
}

/// The controller's loop: what a shadow follows and what it counts (its law is the
/// caller's, handed to each period, so the loop can lend it out while it follows).
struct Loop<'a> {
    cfg: &'a ValidConfig,
    role: Assignment,
    /// Its law's wire code (`role.law.code()`, hashed once, not every period)
    law_code: u32,
    roster: Option<Roster>,
    prev_output: Option<f64>,
    recent: [Option<JointCommand>; RECENT],
    counters: ControllerCounters,
    last_seq: Option<u64>,
    allocations_at_start: u64,
    loan_allocations: u64,
    /// A shadow at the idle priority ([`edrm_os::rt::apply_as_shadow`]), until a
    /// roster puts it in charge
    quiet: bool,
}

impl<'a> Loop<'a> {
    fn new(cfg: &'a ValidConfig, role: Assignment) -> Self {
        Loop {
            cfg,
            law_code: role.law.code(),
            role,
            roster: None,
            prev_output: None,
            recent: [None; RECENT],
            counters: ControllerCounters::default(),
            last_seq: None,
            allocations_at_start: 0,
            loan_allocations: 0,
            quiet: false,
        }
    }

    /// Real-time set-up (pinning to the loop's core among it) once the start-up work is
    /// done, so that work never ran on the loop's core; a shadow at the idle priority
    /// until the roster puts it in charge.
    fn real_time_setup(&mut self, me: edrm_os::rt::Role) {
        let warnings = if self.role.shadow {
            let (warnings, quiet) = edrm_os::rt::apply_as_shadow(self.cfg, me);
            self.quiet = quiet;
            warnings
        } else {
            edrm_os::rt::apply(self.cfg, me)
        };
        for w in warnings {
            edrm_os::alarm!("controller {}: warning: {w}", self.role.joint);
        }
    }

    /// Answers `state` (received at `recv_ns`): follows the controller in charge if
    /// this one is not (a shadow), runs the law, sends the command(s) and wakes the
    /// supervisor. `false` when the process is done (an injected early exit).
    fn answer(
        &mut self,
        io: &Io,
        laws: &mut Laws,
        state: &JointState,
        recv_ns: u64,
    ) -> anyhow::Result<bool> {
        let base = JointCommand {
            seq: state.seq,
            instance_id: self.role.instance_id,
            joint: self.role.joint as u32,
            law: self.law_code,
            value: 0.0,
            law_state: [0.0; 4],
            state_publish_ns: state.publish_ns,
            recv_ns,
            compute_ns: 0,
            publish_ns: 0,
            tag: 0,
        };
        let in_charge = self.in_charge_of(io, state.seq)?;
        let t0 = now_ns();
        let mut out = [base; edrm_config::MAX_JOINTS];
        let count = match laws {
            Laws::Joint(law) => {
                out[0] = self.joint_command(law.as_mut(), io, state, in_charge, base)?;
                1
            }
            Laws::Torque(law) => torque_commands(law, state, self.cfg.joints(), &mut out),
        };
        let compute_ns = now_ns() - t0;
        if let Some(bad) = inject::bad_command(self.role.inject, &out[0], self.cfg.joints()) {
            io.send(bad, &self.role.key, &mut self.loan_allocations)?;
        }
        for c in out.iter_mut().take(count) {
            c.compute_ns = compute_ns;
            io.send(*c, &self.role.key, &mut self.loan_allocations)?;
        }
        if io.waiter.notifies() {
            io.bells.ring(Wake::Supervisor);
        }
        self.counters.answered += 1;
        inject::spin_if_due(self.role.inject, self.counters.answered);
        if inject::exits_now(self.role.inject, self.counters.answered) {
            // Leaves as if the run had ended (exit status 0).
            self.counters.saw_final = true;
            return Ok(false);
        }
        if self.counters.answered == 1 {
            self.allocations_at_start = edrm_os::alloc::allocations();
            self.loan_allocations = 0;
        }
        Ok(true)
    }

    /// Whether this controller is in charge of state `seq`, by the newest roster (none
    /// yet: unless it is a shadow); a shadow's takeover is counted.
    fn in_charge_of(&mut self, io: &Io, seq: u64) -> anyhow::Result<bool> {
        while let Some(r) = io.roster.receive().context("receiving the roster")? {
            self.roster = Some(*r);
        }
        self.leave_shadow_if_named();
        let in_charge = match &self.roster {
            Some(r) => r.active_for(seq, self.role.joint) == self.role.instance_id,
            None => !self.role.shadow,
        };
        if in_charge && !self.counters.took_over && self.role.shadow {
            self.counters.took_over = true;
            self.counters.took_over_at_seq = seq;
        }
        Ok(in_charge)
    }

    /// A quiet shadow takes its role's own priority back as soon as a roster names it
    /// in charge from some state on (it comes a few states ahead of the switch).
    fn leave_shadow_if_named(&mut self) {
        let j = self.role.joint;
        let named = self
            .roster
            .is_some_and(|r| r.active[j.min(edrm_config::MAX_JOINTS - 1)] == self.role.instance_id);
        if self.quiet && named {
            self.quiet = false;
            let me = edrm_os::rt::Role::Controller(j);
            if let Some(w) = edrm_os::rt::leave_shadow(self.cfg, me) {
                edrm_os::alarm!("controller {j}: warning: {w}");
            }
        }
    }

    /// A joint law's command for `state`. A shadow follows the controller in charge
    /// every period, and once more in its first period in charge: if it skipped the
    /// previous state (it lagged), the leader's answer to it still carries the state to
    /// continue.
    fn joint_command(
        &mut self,
        law: &mut dyn JointLaw,
        io: &Io,
        state: &JointState,
        in_charge: bool,
        mut c: JointCommand,
    ) -> anyhow::Result<JointCommand> {
        let (role, counters) = (&self.role, &mut self.counters);
        let first_in_charge =
            role.shadow && counters.took_over && counters.took_over_at_seq == state.seq;
        if !in_charge || first_in_charge {
            follow(
                law,
                io.leader.as_ref(),
                self.roster.as_ref(),
                state,
                role,
                self.law_code,
                self.prev_output,
                &mut self.recent,
                counters,
            )?;
        }
        let j = role.joint;
        c.value = law.step(&JointInput {
            t_s: state.t_s,
            q_rad: state.q_rad[j],
            qd_rad_s: state.qd_rad_s[j],
            applied_v: state.applied[j],
        });
        c.value = inject::alter_value(role.inject, c.value, state.seq, self.cfg.v_max_v);
        c.law_state = law.export_state().values;
        self.prev_output = Some(c.value);
        Ok(c)
    }

    /// After the last state: the allocation counts and the torque limiter's.
    fn finish(self, laws: &Laws) -> ControllerCounters {
        let mut counters = self.counters;
        let total = edrm_os::alloc::allocations().saturating_sub(self.allocations_at_start);
        counters.loop_allocations = total - self.loan_allocations.min(total);
        if let Laws::Torque(law) = laws {
            let n = self.cfg.joints();
            counters.torque_limited[..n].copy_from_slice(law.limited_samples());
        }
        counters.iceoryx2_loan_allocations = self.loan_allocations;
        counters
    }
}

/// Law (45)'s torques for every joint of `state` into `out`; how many.
fn torque_commands(
    law: &mut TorqueLaw,
    state: &JointState,
    n: usize,
    out: &mut [JointCommand; edrm_config::MAX_JOINTS],
) -> usize {
    let mut q = JVec::zeros();
    let mut qd = JVec::zeros();
    for j in 0..n {
        q[j] = state.q_rad[j];
        qd[j] = state.qd_rad_s[j];
    }
    let tau = law.step(state.t_s, &q, &qd);
    for j in 0..n {
        out[j].joint = j as u32;
        out[j].value = tau[j];
    }
    n
}

/// Runs the controller with `laws` until the plant's final state or a termination
/// request. A joint law's [`JointLaw::name`] must be `role`'s law (its commands carry
/// that law's code).
pub fn run(cfg: &ValidConfig, role: Assignment, laws: Laws) -> anyhow::Result<ControllerCounters> {
    let me = edrm_os::rt::Role::Controller(role.joint);
    edrm_os::rt::off_loop_core(cfg, me);
    let io = Io::open(cfg, &role)?;
    run_open(cfg, role, laws, &io, 0)
}

/// The loop of [`run`] on ports already open, answering states from `from_seq` on.
fn run_open(
    cfg: &ValidConfig,
    role: Assignment,
    mut laws: Laws,
    io: &Io,
    from_seq: u64,
) -> anyhow::Result<ControllerCounters> {
    if let Laws::Joint(law) = &laws {
        if law.name() != role.law.name() {
            anyhow::bail!(
                "this controller runs law {:?}, but was started for law {:?}",
                law.name(),
                role.law.name()
            );
        }
    }
    let me = edrm_os::rt::Role::Controller(role.joint);
    let mut lp = Loop::new(cfg, role);
    lp.real_time_setup(me);
    loop {
        // An atomic load; only a spare installs the handler that sets it.
        if signals::take_retire() {
            lp.counters.retired_to_spare = true;
            break;
        }
        let Some(state) = io.newest_state(&mut lp.counters.skipped)? else {
            if signals::termination_requested() {
                break;
            }
            continue;
        };
        let recv_ns = now_ns();
        if state.is_final() {
            lp.counters.saw_final = true;
            break;
        }
        if lp.last_seq.is_some_and(|s| state.seq <= s) || state.seq < from_seq {
            continue;
        }
        lp.last_seq = Some(state.seq);
        if !lp.answer(io, &mut laws, &state, recv_ns)? {
            break;
        }
    }
    // Tear down (ports, node) off the loop's core and at the idle priority: a retired
    // controller exits while the loop runs, and must not take a core from it. A spare
    // retired to wait again does so too where it can come back from the idle class.
    edrm_os::rt::off_loop_core(cfg, me);
    if !lp.counters.retired_to_spare || edrm_os::rt::can_leave_idle() {
        edrm_os::rt::as_idle();
    }
    Ok(lp.finish(&laws))
}

/// A warm spare (see [`wire::spare`]): a controller process whose node and ports
/// are open before it knows its joint and law, so that becoming a shadow costs a swap
/// no process start.
pub struct Spare {
    io: Io,
    instance_id: u64,
}

impl Spare {
    /// Opens the spare's node and ports in the run of `cfg` (off the loop's core, as
    /// every start-up is).
    pub fn open(cfg: &ValidConfig, instance_id: u64) -> anyhow::Result<Spare> {
        edrm_os::rt::off_loop_core(cfg, edrm_os::rt::Role::Controller(0));
        let io = Io::open_as(cfg, &format!("controller-spare-{instance_id}"), true)?;
        Ok(Spare { io, instance_id })
    }

    /// Runs `law` once on a made-up state, so that its code and data are in memory
    /// before a swap needs them.
    pub fn warm(law: &mut dyn JointLaw) {
        let input = JointInput {
            t_s: 0.0,
            q_rad: 0.0,
            qd_rad_s: 0.0,
            applied_v: 0.0,
        };
        let _ = law.step(&input);
        let _ = law.export_state();
    }

    /// [`Spare::warm`] for every built-in per-joint law.
    pub fn warm_builtin_laws(cfg: &ValidConfig) {
        for law in edrm_config::config::BUILTIN_LAWS
            .iter()
            .filter(|b| b.per_joint_voltage)
        {
            if let Ok(mut l) = build_joint_law(cfg, 0, law.kind) {
                Spare::warm(l.as_mut());
            }
        }
    }

    /// Its instance id (fixed when it was started).
    pub fn instance_id(&self) -> u64 {
        self.instance_id
    }

    /// Runs as the shadow `role` with `laws` from state `from_seq` on, as [`run`] does
    /// (the real-time set-up of `role`'s joint comes first), until the run ends, it is
    /// stopped, or it is retired (`retired_to_spare`: it may then run again, on the same
    /// ports).
    pub fn run(
        &self,
        cfg: &ValidConfig,
        role: Assignment,
        laws: Laws,
        from_seq: u64,
    ) -> anyhow::Result<ControllerCounters> {
        run_open(cfg, role, laws, &self.io, from_seq)
    }
}
