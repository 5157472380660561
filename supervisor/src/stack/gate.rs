//! The command gate: the supervisor's judgement of every command, as a pure state
//! machine with no IPC, so each rule is unit-tested.
//!
//! A command reaches the plant only if it is finite, names a joint of the arm, comes
//! from the controller instance registered for that joint, and answers the state
//! currently open. Everything else is rejected and counted by reason; nothing is
//! dropped silently. When every joint has answered (or the deadline passes) the gate
//! assembles the plant command, clamping each value and counting the clamp.

use crate::limits::Limiter;
use ipc_types::messages::{PlantCommand, VoltageCommand, PLANT_APPLY};
use ipc_types::MAX_JOINTS;
use serde::Serialize;

/// Why a command was turned away.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Rejection {
    /// NaN or ±∞.
    NonFinite,
    /// The joint index is outside the arm, or not the joint the instance is registered for.
    WrongJoint,
    /// Answers another state than the one open (an old one, or one not yet published).
    Stale,
    /// No such controller instance is registered for the joint.
    UnknownInstance,
    /// The joint had already answered this state.
    Duplicate,
}

/// What the gate did with a command.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Verdict {
    /// Stored for the open state.
    Accepted,
    /// Turned away.
    Rejected(Rejection),
}

/// Per-joint counters of the gate.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize)]
pub struct GateCounters {
    /// Commands accepted, per joint
    pub accepted: Vec<u64>,
    /// Rejected as NaN/∞, per joint (by the joint field, or 0 if out of range)
    pub rejected_non_finite: Vec<u64>,
    /// Rejected for naming the wrong joint, per registered joint of the sender
    pub rejected_wrong_joint: Vec<u64>,
    /// Rejected as answering another state, per joint
    pub rejected_stale: Vec<u64>,
    /// Rejected as coming from an unregistered instance, per joint
    pub rejected_unknown_instance: Vec<u64>,
    /// Rejected as a second answer to the same state, per joint
    pub rejected_duplicate: Vec<u64>,
    /// Periods forwarded with this joint's value held because it had not answered by
    /// the supervisor's deadline, per joint
    pub held_late: Vec<u64>,
}

impl GateCounters {
    fn new(n: usize) -> Self {
        GateCounters {
            accepted: vec![0; n],
            rejected_non_finite: vec![0; n],
            rejected_wrong_joint: vec![0; n],
            rejected_stale: vec![0; n],
            rejected_unknown_instance: vec![0; n],
            rejected_duplicate: vec![0; n],
            held_late: vec![0; n],
        }
    }

    /// All rejections of all joints.
    pub fn rejected_total(&self) -> u64 {
        [
            &self.rejected_non_finite,
            &self.rejected_wrong_joint,
            &self.rejected_stale,
            &self.rejected_unknown_instance,
            &self.rejected_duplicate,
        ]
        .iter()
        .map(|v| v.iter().sum::<u64>())
        .sum()
    }
}

/// The gate for one run.
#[derive(Debug, Clone)]
pub struct Gate {
    // Configuration
    n: usize,
    // Internal state
    /// Registered instance id per joint (0 = none)
    registered: [u64; MAX_JOINTS],
    /// The open state's sequence, if any
    open: Option<u64>,
    /// Whether the open state was already forwarded
    forwarded: bool,
    /// Bit j: joint j answered the open state
    answered: u32,
    /// Commands of the open state, as sent (before limits)
    cmd: [f64; MAX_JOINTS],
    /// Last values forwarded, held for joints that do not answer in time
    last_sent: [f64; MAX_JOINTS],
    counters: GateCounters,
}

impl Gate {
    /// A gate for `n` joints with no instance registered.
    pub fn new(n: usize) -> Self {
        Gate {
            n,
            registered: [0; MAX_JOINTS],
            open: None,
            forwarded: false,
            answered: 0,
            cmd: [0.0; MAX_JOINTS],
            last_sent: [0.0; MAX_JOINTS],
            counters: GateCounters::new(n),
        }
    }

    /// Makes `instance_id` the controller of `joint`.
    pub fn register(&mut self, joint: usize, instance_id: u64) {
        self.registered[joint] = instance_id;
    }

    /// The instance registered for `joint`.
    pub fn registered(&self, joint: usize) -> u64 {
        self.registered[joint]
    }

    /// Opens state `seq`: commands now must answer it.
    pub fn open(&mut self, seq: u64) {
        self.open = Some(seq);
        self.forwarded = false;
        self.answered = 0;
        self.cmd = self.last_sent;
    }

    /// Judges one command.
    pub fn offer(&mut self, c: &VoltageCommand) -> Verdict {
        let j = c.joint as usize;
        let slot = if j < self.n { j } else { 0 };
        let reject = |counters: &mut Vec<u64>, r| {
            counters[slot] += 1;
            Verdict::Rejected(r)
        };
        if !c.value.is_finite() {
            return reject(&mut self.counters.rejected_non_finite, Rejection::NonFinite);
        }
        // The sender's registered joint, if it is registered at all.
        let owner =
            (0..self.n).find(|&k| self.registered[k] == c.instance_id && c.instance_id != 0);
        let Some(owner) = owner else {
            return reject(
                &mut self.counters.rejected_unknown_instance,
                Rejection::UnknownInstance,
            );
        };
        // A centralised controller is registered for every joint: accept any of them.
        if j >= self.n || self.registered[j] != c.instance_id {
            self.counters.rejected_wrong_joint[owner] += 1;
            return Verdict::Rejected(Rejection::WrongJoint);
        }
        if self.open != Some(c.seq) || self.forwarded {
            return reject(&mut self.counters.rejected_stale, Rejection::Stale);
        }
        if self.answered & (1 << j) != 0 {
            return reject(&mut self.counters.rejected_duplicate, Rejection::Duplicate);
        }
        self.answered |= 1 << j;
        self.cmd[j] = c.value;
        self.counters.accepted[j] += 1;
        Verdict::Accepted
    }

    /// True when every joint answered the open state and it is not forwarded yet.
    pub fn complete(&self) -> bool {
        self.open.is_some() && !self.forwarded && self.answered == (1u32 << self.n) - 1
    }

    /// True when a state is open and not yet forwarded.
    pub fn pending(&self) -> bool {
        self.open.is_some() && !self.forwarded
    }

    /// The commands of the open state as sent (held values for joints that did not answer).
    pub fn commands(&self) -> &[f64] {
        &self.cmd[..self.n]
    }

    /// Closes the open state: the plant command with every value limited (clamps
    /// counted by `limiter`); joints that did not answer keep their last value, counted
    /// as held.
    pub fn assemble(&mut self, limiter: &mut Limiter) -> PlantCommand {
        let mut pc = PlantCommand::new(PLANT_APPLY);
        pc.seq = self.open.unwrap_or(0);
        pc.answered_mask = self.answered;
        for j in 0..self.n {
            if self.answered & (1 << j) == 0 {
                self.counters.held_late[j] += 1;
                pc.values[j] = self.last_sent[j];
            } else {
                pc.values[j] = limiter.apply(j, self.cmd[j]);
            }
            self.last_sent[j] = pc.values[j];
        }
        self.forwarded = true;
        pc
    }

    /// The counters so far.
    pub fn counters(&self) -> &GateCounters {
        &self.counters
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cmd(seq: u64, joint: u32, instance_id: u64, value: f64) -> VoltageCommand {
        VoltageCommand {
            seq,
            instance_id,
            joint,
            law: 1,
            value,
            law_state: [0.0; 4],
            state_publish_ns: 0,
            recv_ns: 0,
            compute_ns: 0,
            publish_ns: 0,
        }
    }

    fn gate() -> Gate {
        let mut g = Gate::new(2);
        g.register(0, 11);
        g.register(1, 12);
        g.open(5);
        g
    }

    #[test]
    fn accepts_answers_of_registered_instances_and_completes() {
        let mut g = gate();
        assert_eq!(g.offer(&cmd(5, 0, 11, 1.5)), Verdict::Accepted);
        assert!(!g.complete());
        assert_eq!(g.offer(&cmd(5, 1, 12, -2.0)), Verdict::Accepted);
        assert!(g.complete());
        let mut lim = Limiter::new(&[1.0, 10.0]);
        let pc = g.assemble(&mut lim);
        assert_eq!((pc.seq, pc.answered_mask), (5, 0b11));
        assert_eq!(&pc.values[..2], &[1.0, -2.0], "joint 0 clamped to 1 V");
        assert_eq!(lim.clamped(2), &[1, 0]);
        assert!(!g.pending());
    }

    #[test]
    fn rejects_nan_infinity_wrong_joint_stale_impostor_and_duplicates() {
        let mut g = gate();
        let rej = |r| Verdict::Rejected(r);
        assert_eq!(g.offer(&cmd(5, 0, 11, f64::NAN)), rej(Rejection::NonFinite));
        assert_eq!(
            g.offer(&cmd(5, 1, 12, f64::NEG_INFINITY)),
            rej(Rejection::NonFinite)
        );
        assert_eq!(g.offer(&cmd(5, 1, 11, 1.0)), rej(Rejection::WrongJoint));
        assert_eq!(g.offer(&cmd(5, 7, 11, 1.0)), rej(Rejection::WrongJoint));
        assert_eq!(g.offer(&cmd(4, 0, 11, 1.0)), rej(Rejection::Stale));
        assert_eq!(g.offer(&cmd(6, 0, 11, 1.0)), rej(Rejection::Stale));
        assert_eq!(
            g.offer(&cmd(5, 0, 99, 1.0)),
            rej(Rejection::UnknownInstance)
        );
        assert_eq!(g.offer(&cmd(5, 0, 11, 1.0)), Verdict::Accepted);
        assert_eq!(g.offer(&cmd(5, 0, 11, 2.0)), rej(Rejection::Duplicate));
        let c = g.counters();
        assert_eq!(c.rejected_non_finite, vec![1, 1]);
        assert_eq!(c.rejected_wrong_joint, vec![2, 0]);
        assert_eq!(c.rejected_stale, vec![2, 0]);
        assert_eq!(c.rejected_unknown_instance, vec![1, 0]);
        assert_eq!(c.rejected_duplicate, vec![1, 0]);
        assert_eq!(c.rejected_total(), 8);
        assert_eq!(g.commands()[0], 1.0, "only the accepted value is kept");
    }

    #[test]
    fn late_joint_keeps_its_last_value_and_late_answer_is_stale() {
        let mut g = gate();
        let mut lim = Limiter::new(&[40.0, 40.0]);
        g.offer(&cmd(5, 0, 11, 3.0));
        g.offer(&cmd(5, 1, 12, 4.0));
        g.assemble(&mut lim);
        g.open(6);
        g.offer(&cmd(6, 0, 11, 5.0));
        let pc = g.assemble(&mut lim);
        assert_eq!(&pc.values[..2], &[5.0, 4.0]);
        assert_eq!(pc.answered_mask, 0b01);
        assert_eq!(g.counters().held_late, vec![0, 1]);
        assert_eq!(
            g.offer(&cmd(6, 1, 12, 4.5)),
            Verdict::Rejected(Rejection::Stale)
        );
    }

    #[test]
    fn centralised_instance_may_answer_every_joint() {
        let mut g = Gate::new(2);
        g.register(0, 7);
        g.register(1, 7);
        g.open(0);
        assert_eq!(g.offer(&cmd(0, 0, 7, 1.0)), Verdict::Accepted);
        assert_eq!(g.offer(&cmd(0, 1, 7, 1.0)), Verdict::Accepted);
        assert!(g.complete());
    }
}
