//! The controller process: one per joint for laws (24) and (33), one for all joints for
//! law (45). It wakes on the plant's state event, runs its law on the newest state and
//! publishes the command with the answered sequence, its instance id and timestamps.
//!
//! For tests of the supervisor's validation, `Inject` makes it send one deliberately bad
//! command before each good one.

use crate::law::{build_joint_law, JointInput, JointLaw, LawState};
use crate::torque::TorqueLaw;
use anyhow::Context;
use ipc_types::config::{LawKind, ValidConfig};
use ipc_types::messages::*;
use ipc_types::os::clock::now_ns;
use ipc_types::os::signals;
use ipc_types::services::{self, IpcError, Wake};
use ipc_types::wait::Waiter;
use model::JVec;

/// A deliberately bad command sent before every good one (fault injection for tests).
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Inject {
    /// value = NaN
    Nan,
    /// value = +∞
    Inf,
    /// the joint field names another joint
    WrongJoint,
    /// answers the previous state's sequence
    Stale,
    /// carries an instance id the supervisor never registered
    Impostor,
    /// no bad command: the process exits with status 0 after answering
    /// [`EXIT_EARLY_AFTER`] states, as a buggy controller that "finished" would
    ExitEarly,
    /// no bad command: the process starts a CPU hog (a busy `sh` loop) that stays in
    /// its process group, as a controller that forks a helper gone wrong would
    ForkHog,
    /// as `ForkHog`, but the hog leaves the process group (`setsid`): only a cgroup
    /// catches it
    EscapeHog,
    /// no bad command: ±[`CHATTER_V`] alternately added to every command, as a
    /// controller with a wrong sign or a noisy input would chatter (back-calculation
    /// cannot align it with the applied voltage)
    Chatter,
    /// no bad command: every command is ±(v_max + [`CHATTER_V`]), alternately
    Saturate,
}

/// The chatter amplitude of [`Inject::Chatter`] and [`Inject::Saturate`] [V].
pub const CHATTER_V: f64 = 5.0;

impl Inject {
    /// True for the kinds that alter commands (sent before each good one).
    fn bad_command(self) -> bool {
        !matches!(
            self,
            Inject::ExitEarly
                | Inject::ForkHog
                | Inject::EscapeHog
                | Inject::Chatter
                | Inject::Saturate
        )
    }
}

/// Starts the CPU hog of [`Inject::ForkHog`] / [`Inject::EscapeHog`]; says its pid.
pub fn start_hog(escape: bool) -> std::io::Result<u32> {
    use std::os::unix::process::CommandExt as _;
    let mut cmd = std::process::Command::new("/bin/sh");
    cmd.args(["-c", "while :; do :; done"])
        .stdin(std::process::Stdio::null())
        .stdout(std::process::Stdio::null());
    if escape {
        // SAFETY: setsid is async-signal-safe.
        unsafe {
            cmd.pre_exec(|| {
                libc::setsid();
                Ok(())
            });
        }
    }
    let pid = cmd.spawn()?.id();
    ipc_types::say!(
        "controller: inject: started a CPU hog (pid {pid}{})",
        if escape { ", its own session" } else { "" }
    );
    Ok(pid)
}

/// States answered before `Inject::ExitEarly` exits.
pub const EXIT_EARLY_AFTER: u64 = 1000;

/// Which joints this process controls and with what.
#[derive(Debug, Clone, Copy)]
pub struct Role {
    /// Joint index (ignored for the torque law, which controls all joints)
    pub joint: usize,
    /// The law
    pub law: LawKind,
    /// Instance id assigned by the supervisor
    pub instance_id: u64,
    /// Optional fault injection
    pub inject: Option<Inject>,
    /// Start as a shadow (a swap's replacement or a hot standby): compute every period,
    /// follow the active controller's state, take over when the roster names this
    /// instance
    pub shadow: bool,
    /// Its key: every command it sends carries the tag under it ([`ipc_types::auth`])
    pub key: ipc_types::auth::Key,
}

enum Laws {
    Joint(Box<dyn JointLaw>),
    Torque(Box<TorqueLaw>),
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
    pub torque_limited: [u64; ipc_types::MAX_JOINTS],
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
}

/// A shadow's per-period alignment with the controller in charge, so that its first
/// command after taking over continues the applied voltage: with the same law it
/// imports the state the active controller exported after answering the previous state
/// (bit-identical continuation); otherwise, or if that command is missing, it shifts its
/// estimate by (applied − own output) of the previous period (back-calculation).
#[allow(clippy::too_many_arguments)]
fn follow(
    law: &mut dyn JointLaw,
    leader_sub: Option<&iceoryx2::port::subscriber::Subscriber<services::Svc, VoltageCommand, ()>>,
    roster: Option<&Roster>,
    state: &JointState,
    role: &Role,
    prev_output: Option<f64>,
    recent: &mut [Option<VoltageCommand>; RECENT],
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
    let code = law_code(law.kind());
    let answer = recent[(prev % RECENT as u64) as usize].filter(|c| {
        c.seq + 1 == state.seq && c.law == code && leader.is_none_or(|id| c.instance_id == id)
    });
    if let Some(c) = answer {
        law.import_state(&LawState {
            law: law.kind(),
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

/// Runs the controller until the plant's final state or a termination request.
pub fn run(cfg: &ValidConfig, role: Role) -> anyhow::Result<ControllerCounters> {
    ipc_types::os::rt::off_loop_core(cfg, ipc_types::os::rt::Role::Controller(role.joint));
    let waiter = Waiter::from_config(cfg);
    let run = cfg.run_id.as_str();
    let tag = if role.law == LawKind::Torque {
        "controller-all".to_string()
    } else {
        format!("controller-{}-{}", role.joint, role.instance_id)
    };
    let node = services::node(run, &tag)?;
    let states = services::subscriber(
        &services::state(&node, run)?,
        services::STATE_BUFFER,
        "state",
    )?;
    let publisher = services::publisher(&services::commands(&node, run)?, "command")?;
    let wake_supervisor =
        services::notifier(&services::wake(&node, run, Wake::Supervisor)?, "supervisor")?;
    let listener = services::listener(
        &services::wake(&node, run, Wake::Controllers)?,
        "controller",
    )?;
    let roster_sub = services::roster(&node, run)?
        .subscriber_builder()
        .create()
        .map_err(|e| IpcError::new("creating the roster subscriber", e))?;
    // A shadow reads the active controller's commands to import its exported state.
    let leader_sub = if role.shadow {
        Some(services::subscriber(
            &services::commands(&node, run)?,
            services::COMMAND_BUFFER,
            "shadow's command",
        )?)
    } else {
        None
    };
    let mut roster: Option<Roster> = None;
    let mut prev_output: Option<f64> = None;
    let mut recent: [Option<VoltageCommand>; RECENT] = [None; RECENT];

    let mut laws = if role.law == LawKind::Torque {
        Laws::Torque(Box::new(TorqueLaw::from_config(cfg)))
    } else {
        Laws::Joint(build_joint_law(cfg, role.joint, role.law)?)
    };
    // Real-time set-up (pinning to the loop's core among it) once the start-up work is
    // done, so that work never ran on the loop's core.
    for w in ipc_types::os::rt::apply(cfg, ipc_types::os::rt::Role::Controller(role.joint)) {
        ipc_types::alarm!("controller {}: warning: {w}", role.joint);
    }
    let n = cfg.joints();
    let code = law_code(role.law);
    let mut counters = ControllerCounters::default();
    let mut last_seq: Option<u64> = None;
    let mut allocations_at_start = 0u64;
    let mut loan_allocations = 0u64;

    loop {
        // Take the newest state; older ones still queued are superseded.
        let mut newest: Option<JointState> = None;
        while let Some(s) = states.receive().context("receiving states")? {
            if newest.is_some() {
                counters.skipped += 1;
            }
            newest = Some(*s);
        }
        let Some(state) = newest else {
            if signals::termination_requested() {
                break;
            }
            waiter.wait(&listener, || states.has_samples().unwrap_or(true), u64::MAX);
            continue;
        };
        let recv_ns = now_ns();
        if state.is_final() {
            counters.saw_final = true;
            break;
        }
        if last_seq.is_some_and(|s| state.seq <= s) {
            continue;
        }
        last_seq = Some(state.seq);
        let base = VoltageCommand {
            seq: state.seq,
            instance_id: role.instance_id,
            joint: role.joint as u32,
            law: code,
            value: 0.0,
            law_state: [0.0; 4],
            state_publish_ns: state.publish_ns,
            recv_ns,
            compute_ns: 0,
            publish_ns: 0,
            tag: 0,
        };
        while let Some(r) = roster_sub.receive().context("receiving the roster")? {
            roster = Some(*r);
        }
        let j = role.joint;
        let in_charge = match &roster {
            Some(r) => r.active_for(state.seq, j) == role.instance_id,
            None => !role.shadow,
        };
        if in_charge && !counters.took_over && role.shadow {
            counters.took_over = true;
            counters.took_over_at_seq = state.seq;
        }
        let t0 = now_ns();
        let mut out = [base; ipc_types::MAX_JOINTS];
        let count = match &mut laws {
            Laws::Joint(law) => {
                // A shadow follows the controller in charge every period, and once more
                // in its first period in charge: if it skipped the previous state (it
                // lagged), the leader's answer to it still carries the state to continue.
                let first_in_charge =
                    role.shadow && counters.took_over && counters.took_over_at_seq == state.seq;
                if !in_charge || first_in_charge {
                    follow(
                        law.as_mut(),
                        leader_sub.as_ref(),
                        roster.as_ref(),
                        &state,
                        &role,
                        prev_output,
                        &mut recent,
                        &mut counters,
                    )?;
                }
                out[0].value = law.step(&JointInput {
                    t_s: state.t_s,
                    q_rad: state.q_rad[j],
                    qd_rad_s: state.qd_rad_s[j],
                    applied_v: state.applied[j],
                });
                let sign = if state.seq.is_multiple_of(2) {
                    1.0
                } else {
                    -1.0
                };
                match role.inject {
                    Some(Inject::Chatter) => out[0].value += sign * CHATTER_V,
                    Some(Inject::Saturate) => out[0].value = sign * (cfg.v_max_v + CHATTER_V),
                    _ => {}
                }
                out[0].law_state = law.export_state().values;
                prev_output = Some(out[0].value);
                1
            }
            Laws::Torque(law) => {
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
        };
        let compute_ns = now_ns() - t0;
        if let Some(bad) = role.inject.filter(|i| i.bad_command()) {
            let mut b = out[0];
            match bad {
                Inject::Nan => b.value = f64::NAN,
                Inject::Inf => b.value = f64::INFINITY,
                Inject::WrongJoint => b.joint = ((b.joint as usize + 1) % n) as u32,
                Inject::Stale => b.seq = b.seq.wrapping_sub(1),
                Inject::Impostor => b.instance_id = u64::MAX,
                Inject::ExitEarly
                | Inject::ForkHog
                | Inject::EscapeHog
                | Inject::Chatter
                | Inject::Saturate => {}
            }
            b.publish_ns = now_ns();
            b.tag = ipc_types::auth::tag_command(&role.key, &b);
            services::send(&publisher, b, &mut loan_allocations).context("publishing a command")?;
        }
        for c in out.iter_mut().take(count) {
            c.compute_ns = compute_ns;
            c.publish_ns = now_ns();
            c.tag = ipc_types::auth::tag_command(&role.key, c);
            services::send(&publisher, *c, &mut loan_allocations)
                .context("publishing a command")?;
        }
        if waiter.notifies() {
            let _ = wake_supervisor.notify();
        }
        counters.answered += 1;
        if role.inject == Some(Inject::ExitEarly) && counters.answered == EXIT_EARLY_AFTER {
            // Leaves as if the run had ended (exit status 0).
            counters.saw_final = true;
            break;
        }
        if counters.answered == 1 {
            allocations_at_start = ipc_types::os::alloc::allocations();
            loan_allocations = 0;
        }
    }
    // Tear down (ports, node) off the loop's core: a retired controller exits while the
    // loop runs.
    ipc_types::os::rt::off_loop_core(cfg, ipc_types::os::rt::Role::Controller(role.joint));
    let total = ipc_types::os::alloc::allocations().saturating_sub(allocations_at_start);
    counters.loop_allocations = total - loan_allocations.min(total);
    if let Laws::Torque(law) = &laws {
        counters.torque_limited[..n].copy_from_slice(law.limited_samples());
    }
    counters.iceoryx2_loan_allocations = loan_allocations;
    Ok(counters)
}
