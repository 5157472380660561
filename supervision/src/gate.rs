//! The command gate: the supervisor's judgement of every command, as a pure state
//! machine with no IPC, so each rule is unit-tested.
//!
//! A command reaches the plant only if it is finite, names a joint of the arm, comes
//! from the controller instance registered for that joint — proven by its tag under that
//! instance's key ([`wire::auth`]), not just claimed by its instance field — and
//! answers the state currently open. Everything else is rejected and counted by reason; nothing is
//! dropped silently. When every joint has answered (or the deadline passes) the gate
//! assembles the plant command, clamping each value and counting the clamp.

use crate::limits::Limiter;
use edrm_config::MAX_JOINTS;
use serde::Serialize;
use wire::auth::{tag_command, Key};
use wire::messages::{JointCommand, PlantCommand, PlantKind};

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
    /// Claims a registered (or shadow) instance but its tag does not verify under that
    /// instance's key: another process's command, or one altered in shared memory.
    Forged,
}

impl Rejection {
    /// The reason's name (as in the recording and `counters.json`'s `rejected_*`).
    pub const fn name(self) -> &'static str {
        match self {
            Rejection::NonFinite => "non_finite",
            Rejection::WrongJoint => "wrong_joint",
            Rejection::Stale => "stale",
            Rejection::UnknownInstance => "unknown_instance",
            Rejection::Duplicate => "duplicate",
            Rejection::Forged => "forged",
        }
    }
}

/// Where a joint's value in a forwarded plant command came from.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub enum Fate {
    /// The controller in charge's command, forwarded as it was
    #[default]
    Accepted,
    /// The controller in charge's command, clamped to ±v_max
    Clamped,
    /// No answer in time: the last value forwarded, held
    HeldLate,
    /// A standby's answer in place of the missing one (limits applied)
    Standby,
    /// No controller (dead): the last value held
    Held,
    /// No controller (dead): the fallback (limits applied)
    Fallback,
}

impl Fate {
    /// Every fate, in the recording schema's order.
    pub const ALL: [Fate; 6] = [
        Fate::Accepted,
        Fate::Clamped,
        Fate::HeldLate,
        Fate::Standby,
        Fate::Held,
        Fate::Fallback,
    ];

    /// The fate called `name` in a recording ([`Fate::name`]).
    pub fn from_name(name: &str) -> Option<Fate> {
        Fate::ALL.into_iter().find(|f| f.name() == name)
    }

    /// The fate's name (as in the recording).
    pub const fn name(self) -> &'static str {
        match self {
            Fate::Accepted => "accepted",
            Fate::Clamped => "clamped",
            Fate::HeldLate => "held_late",
            Fate::Standby => "standby",
            Fate::Held => "held",
            Fate::Fallback => "fallback",
        }
    }
}

/// What the gate did with a command.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CommandVerdict {
    /// Stored for the open state.
    Accepted,
    /// Recorded as a shadow's answer (not forwarded unless the shadow is promoted).
    Shadow,
    /// From a retired controller that has not exited yet; ignored.
    Retired,
    /// Turned away.
    Rejected(Rejection),
}

/// Judged answers a shadow's bump is taken over: the most recent ones, so that a
/// replacement still converging on the applied voltage (another law's own dynamics
/// after a start-up transient) is judged on where it arrived, not where it began.
pub const BUMP_WINDOW: usize = 8;

/// How a shadow's answers compared with the voltage applied in the same periods, over
/// its current run of consecutive answers (its warm-up): what a replacement is vetted on
/// before it may take a joint. The first answer of a run is not judged: the shadow could
/// not align with the applied voltage before it.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct ShadowVet {
    /// Answers judged
    pub judged: u64,
    /// |shadow's command − applied command| of the last [`BUMP_WINDOW`] judged answers [V]
    pub recent_bump_v: [f64; BUMP_WINDOW],
    /// Largest |shadow's command| over the whole run of answers [V]
    pub max_abs_v: f64,
}

impl ShadowVet {
    /// The largest bump among the recent answers [V].
    pub fn bump_v(&self) -> f64 {
        self.recent_bump_v.iter().copied().fold(0.0, f64::max)
    }

    fn judge(&mut self, command_v: f64, applied_v: f64) {
        self.recent_bump_v[self.judged as usize % BUMP_WINDOW] = (command_v - applied_v).abs();
        self.judged += 1;
        self.max_abs_v = self.max_abs_v.max(command_v.abs());
    }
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
    /// Rejected as forged: claims the joint's instance without its tag, per joint
    pub rejected_forged: Vec<u64>,
    /// Periods forwarded with this joint's value held because it had not answered by
    /// the supervisor's deadline, per joint
    pub held_late: Vec<u64>,
    /// Answers of shadow controllers (replacements warming up, standbys), per joint
    pub shadow_answers: Vec<u64>,
    /// Answers of retired controllers that had not exited yet (ignored)
    pub retired_answers: u64,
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
            rejected_forged: vec![0; n],
            held_late: vec![0; n],
            shadow_answers: vec![0; n],
            retired_answers: 0,
        }
    }

    /// All rejections of all joints.
    pub fn rejected_total(&self) -> u64 {
        self.by_reason().iter().map(|v| v.iter().sum::<u64>()).sum()
    }

    /// Commands of joint `j` rejected, all reasons.
    pub fn rejected_of(&self, j: usize) -> u64 {
        self.by_reason().iter().map(|v| v[j]).sum()
    }

    /// The per-joint rejection counters, one per reason.
    fn by_reason(&self) -> [&Vec<u64>; 6] {
        [
            &self.rejected_non_finite,
            &self.rejected_wrong_joint,
            &self.rejected_stale,
            &self.rejected_unknown_instance,
            &self.rejected_duplicate,
            &self.rejected_forged,
        ]
    }
}

/// The gate for one run.
#[derive(Debug, Clone)]
pub struct Gate {
    // Configuration
    n: usize,
    /// Lockstep: a state is complete only once every shadow answered it too, so a
    /// shadow's warm-up, and with it the switch, falls on the same states in every run
    wait_for_shadows: bool,
    // Internal state
    /// Registered instance id per joint (0 = none)
    registered: [u64; MAX_JOINTS],
    /// The registered instance's key per joint
    registered_key: [Key; MAX_JOINTS],
    /// The open state's sequence, if any
    open: Option<u64>,
    /// Whether the open state was already forwarded
    forwarded: bool,
    /// Bit j: joint j answered the open state
    answered: u32,
    /// Bit j: joint j's registered controller itself answered the open state (not a
    /// standby's substitute, a hold or a fallback)
    own: u32,
    /// Shadow instance per joint (0 = none)
    shadow: [u64; MAX_JOINTS],
    /// The shadow's key per joint
    shadow_key: [Key; MAX_JOINTS],
    /// Bit j: joint j's shadow answered the open state
    shadow_answered: u32,
    /// The shadows' answers to the open state
    shadow_cmd: [f64; MAX_JOINTS],
    /// States each shadow answered since its warm-up (re)started, with at most one
    /// state missed between them ([`Gate::open`])
    shadow_streak: [u64; MAX_JOINTS],
    /// Whether each shadow's warm-up may still miss one state without restarting
    shadow_grace: [bool; MAX_JOINTS],
    /// The state each shadow last answered, or the one open when it was set
    shadow_heard_at: [u64; MAX_JOINTS],
    /// Each shadow's answers against the applied voltage, over its streak
    shadow_vet: [ShadowVet; MAX_JOINTS],
    /// Largest period-to-period change of each joint's forwarded value [V], between two
    /// periods its registered controller itself answered (see [`Gate::max_step`])
    max_step: [f64; MAX_JOINTS],
    /// The instance whose own answer was forwarded for each joint in the last period
    /// (0: that period was held, a fallback, a standby's substitute, or none yet)
    own_forwarded: [u64; MAX_JOINTS],
    /// States forwarded so far
    /// Instances retired but maybe still sending (a ring of the latest)
    retired: [u64; 4 * MAX_JOINTS],
    retired_next: usize,
    /// Commands of the open state, as sent (before limits)
    cmd: [f64; MAX_JOINTS],
    /// Last values forwarded, held for joints that do not answer in time
    last_sent: [f64; MAX_JOINTS],
    /// Where each joint's answer to the open state came from (as its fate once forwarded)
    fates: [Fate; MAX_JOINTS],
    counters: GateCounters,
}

impl Gate {
    /// A gate for `n` joints with no instance registered.
    pub fn new(n: usize) -> Self {
        Gate {
            n,
            wait_for_shadows: false,
            registered: [0; MAX_JOINTS],
            registered_key: [[0; 16]; MAX_JOINTS],
            open: None,
            forwarded: false,
            answered: 0,
            own: 0,
            shadow: [0; MAX_JOINTS],
            shadow_key: [[0; 16]; MAX_JOINTS],
            shadow_answered: 0,
            shadow_cmd: [0.0; MAX_JOINTS],
            shadow_streak: [0; MAX_JOINTS],
            shadow_grace: [true; MAX_JOINTS],
            shadow_heard_at: [0; MAX_JOINTS],
            shadow_vet: [ShadowVet::default(); MAX_JOINTS],
            max_step: [0.0; MAX_JOINTS],
            own_forwarded: [0; MAX_JOINTS],
            retired: [0; 4 * MAX_JOINTS],
            retired_next: 0,
            cmd: [0.0; MAX_JOINTS],
            last_sent: [0.0; MAX_JOINTS],
            fates: [Fate::Accepted; MAX_JOINTS],
            counters: GateCounters::new(n),
        }
    }

    /// Lockstep: complete only once every shadow answered too (see the field).
    pub fn wait_for_shadows(&mut self, on: bool) {
        self.wait_for_shadows = on;
    }

    /// Joints whose shadow has not answered the open state (bit j).
    pub fn shadows_missing(&self) -> u32 {
        let mut m = 0;
        for j in 0..self.n {
            if self.shadow[j] != 0 && self.shadow_answered & (1 << j) == 0 {
                m |= 1 << j;
            }
        }
        m
    }

    /// Makes `instance_id` (with its `key`) the controller of `joint`.
    pub fn register(&mut self, joint: usize, instance_id: u64, key: Key) {
        self.registered[joint] = instance_id;
        self.registered_key[joint] = key;
    }

    /// Removes the shadow of `joint`.
    pub fn clear_shadow(&mut self, joint: usize) {
        self.set_shadow(joint, 0, [0; 16]);
    }

    /// Makes `instance_id` (with its `key`) the shadow of `joint` (0 removes it).
    pub fn set_shadow(&mut self, joint: usize, instance_id: u64, key: Key) {
        self.shadow[joint] = instance_id;
        self.shadow_key[joint] = key;
        self.shadow_streak[joint] = 0;
        self.shadow_grace[joint] = true;
        self.shadow_heard_at[joint] = self.open.unwrap_or(0);
        self.shadow_vet[joint] = ShadowVet::default();
        self.shadow_answered &= !(1 << joint);
    }

    /// The open state's sequence (0 before the first).
    pub fn open_seq(&self) -> u64 {
        self.open.unwrap_or(0)
    }

    /// States opened since the shadow of `joint` last answered one (or was set), 0 when
    /// it has none: how long a starting or stuck shadow has been silent.
    pub fn shadow_silent_states(&self, joint: usize) -> u64 {
        if self.shadow[joint] == 0 || self.shadow_answered & (1 << joint) != 0 {
            return 0;
        }
        self.open
            .unwrap_or(0)
            .saturating_sub(self.shadow_heard_at[joint])
    }

    /// The shadow of `joint` (0 = none).
    pub fn shadow(&self, joint: usize) -> u64 {
        self.shadow[joint]
    }

    /// Consecutive states the shadow of `joint` answered (its warm-up).
    pub fn shadow_streak(&self, joint: usize) -> u64 {
        self.shadow_streak[joint]
    }

    /// The shadow of `joint` against the applied voltage over its warm-up.
    pub fn shadow_vet(&self, joint: usize) -> ShadowVet {
        self.shadow_vet[joint]
    }

    /// The largest period-to-period change of `joint`'s forwarded value so far [V], the
    /// law's steady behaviour only: a change counts when both periods carried the own
    /// answer of the same registered controller. A held, fallback or substituted period
    /// (a start whose first periods were held at 0 V before the law's 30 V, a failover)
    /// and the period a new controller takes over are left out, so a start-up step can
    /// never widen the bump bound a swap is vetted against (issue 36 #1).
    pub fn max_step(&self, joint: usize) -> f64 {
        self.max_step[joint]
    }

    /// Marks `instance_id` as retired: its commands are ignored from now on.
    pub fn retire(&mut self, instance_id: u64) {
        self.retired[self.retired_next % self.retired.len()] = instance_id;
        self.retired_next += 1;
    }

    /// Uses the shadow's answer for `joint` in this period only (its controller did
    /// not answer in time). Returns false if there is none to use.
    pub fn substitute(&mut self, joint: usize) -> bool {
        let bit = 1 << joint;
        if self.forwarded || self.answered & bit != 0 || self.shadow_answered & bit == 0 {
            return false;
        }
        self.answered |= bit;
        self.cmd[joint] = self.shadow_cmd[joint];
        self.fates[joint] = Fate::Standby;
        true
    }

    /// Answers `joint` for the open state with its last forwarded value (no controller).
    pub fn hold(&mut self, joint: usize) {
        self.answered |= 1 << joint;
        self.cmd[joint] = self.last_sent[joint];
        self.fates[joint] = Fate::Held;
    }

    /// Answers `joint` for the open state with `value` (the fallback).
    pub fn fill(&mut self, joint: usize, value: f64) {
        self.answered |= 1 << joint;
        self.cmd[joint] = value;
        self.fates[joint] = Fate::Fallback;
    }

    /// Whether `joint`'s active controller answered the open state.
    pub fn answered(&self, joint: usize) -> bool {
        self.answered & (1 << joint) != 0
    }

    /// Whether `joint`'s registered controller itself answered the open state with a
    /// command the gate accepted (the liveness test: a substitute, hold or fallback, or
    /// a rejected command, does not count).
    pub fn own_answer(&self, joint: usize) -> bool {
        self.own & (1 << joint) != 0
    }

    /// Failover: the shadow of `joint` becomes its controller at once; if it answered
    /// the open state and the old controller did not, its answer is used for this very
    /// period. Returns the promoted instance (0 if there was no shadow).
    pub fn promote(&mut self, joint: usize) -> u64 {
        let id = self.shadow[joint];
        if id == 0 {
            return 0;
        }
        self.registered[joint] = id;
        self.registered_key[joint] = self.shadow_key[joint];
        let bit = 1 << joint;
        if self.shadow_answered & bit != 0 && self.answered & bit == 0 && !self.forwarded {
            self.answered |= bit;
            self.cmd[joint] = self.shadow_cmd[joint];
            self.fates[joint] = Fate::Standby;
        }
        self.clear_shadow(joint);
        id
    }

    /// Opens state `seq`: commands now must answer it.
    pub fn open(&mut self, seq: u64) {
        for j in 0..self.n {
            if self.shadow[j] == 0 {
                continue;
            }
            if self.shadow_answered & (1 << j) == 0 {
                if self.shadow_streak[j] > 0 && self.shadow_grace[j] {
                    // One missed state in a warm-up (a host stall, a shadow at the
                    // idle class woken late) holds the streak instead of restarting it
                    // (issue 38: a 25-ms cross-law swap was one miss restarting a
                    // 10-answer warm-up); a second one restarts it.
                    self.shadow_grace[j] = false;
                } else {
                    self.shadow_streak[j] = 0;
                    self.shadow_grace[j] = true;
                    self.shadow_vet[j] = ShadowVet::default();
                }
            } else if self.forwarded && self.shadow_streak[j] >= 2 {
                // The closing state's answer against what was applied for it (also
                // when the shadow answered after the state was forwarded).
                self.shadow_vet[j].judge(self.shadow_cmd[j], self.last_sent[j]);
            }
        }
        self.open = Some(seq);
        self.forwarded = false;
        self.answered = 0;
        self.own = 0;
        self.shadow_answered = 0;
        self.cmd = self.last_sent;
    }

    /// Judges one command.
    pub fn offer(&mut self, c: &JointCommand) -> CommandVerdict {
        let j = c.joint as usize;
        let slot = if j < self.n { j } else { 0 };
        let reject = |counters: &mut Vec<u64>, r| {
            counters[slot] += 1;
            CommandVerdict::Rejected(r)
        };
        if !c.value.is_finite() {
            return reject(&mut self.counters.rejected_non_finite, Rejection::NonFinite);
        }
        if c.instance_id != 0 && self.retired.contains(&c.instance_id) {
            self.counters.retired_answers += 1;
            return CommandVerdict::Retired;
        }
        if j < self.n && c.instance_id != 0 && self.shadow[j] == c.instance_id {
            if tag_command(&self.shadow_key[j], c) != c.tag {
                return reject(&mut self.counters.rejected_forged, Rejection::Forged);
            }
            if self.open == Some(c.seq) && self.shadow_answered & (1 << j) == 0 {
                self.shadow_answered |= 1 << j;
                self.shadow_cmd[j] = c.value;
                self.shadow_streak[j] += 1;
                self.shadow_heard_at[j] = c.seq;
                self.counters.shadow_answers[j] += 1;
            }
            return CommandVerdict::Shadow;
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
        if tag_command(&self.registered_key[owner], c) != c.tag {
            self.counters.rejected_forged[owner] += 1;
            return CommandVerdict::Rejected(Rejection::Forged);
        }
        // A centralised controller is registered for every joint: accept any of them.
        if j >= self.n || self.registered[j] != c.instance_id {
            self.counters.rejected_wrong_joint[owner] += 1;
            return CommandVerdict::Rejected(Rejection::WrongJoint);
        }
        if self.open != Some(c.seq) || self.forwarded {
            return reject(&mut self.counters.rejected_stale, Rejection::Stale);
        }
        if self.answered & (1 << j) != 0 {
            return reject(&mut self.counters.rejected_duplicate, Rejection::Duplicate);
        }
        self.answered |= 1 << j;
        self.own |= 1 << j;
        self.cmd[j] = c.value;
        self.fates[j] = Fate::Accepted;
        self.counters.accepted[j] += 1;
        CommandVerdict::Accepted
    }

    /// True when every joint answered the open state and it is not forwarded yet.
    pub fn complete(&self) -> bool {
        self.open.is_some()
            && !self.forwarded
            && self.answered == (1u32 << self.n) - 1
            && (!self.wait_for_shadows || self.shadows_missing() == 0)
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
        let mut pc = PlantCommand::new(PlantKind::Apply);
        pc.seq = self.open.unwrap_or(0);
        pc.answered_mask = self.answered;
        for j in 0..self.n {
            if self.answered & (1 << j) == 0 {
                self.counters.held_late[j] += 1;
                pc.values[j] = self.last_sent[j];
                self.fates[j] = Fate::HeldLate;
            } else {
                pc.values[j] = limiter.apply(j, self.cmd[j]);
                if self.fates[j] == Fate::Accepted && pc.values[j] != self.cmd[j] {
                    self.fates[j] = Fate::Clamped;
                }
            }
            let own =
                matches!(self.fates[j], Fate::Accepted | Fate::Clamped) && self.own & (1 << j) != 0;
            let by = if own { self.registered[j] } else { 0 };
            if by != 0 && self.own_forwarded[j] == by {
                let step = (pc.values[j] - self.last_sent[j]).abs();
                self.max_step[j] = self.max_step[j].max(step);
            }
            self.own_forwarded[j] = by;
            self.last_sent[j] = pc.values[j];
        }
        self.forwarded = true;
        pc
    }

    /// Where each joint's value of the last forwarded command came from.
    pub fn fates(&self) -> &[Fate] {
        &self.fates[..self.n]
    }

    /// The counters so far.
    pub fn counters(&self) -> &GateCounters {
        &self.counters
    }
}

/// The key of every instance in the unit tests.
#[cfg(test)]
pub(crate) const TEST_KEY: Key = [7; 16];

/// A command with nothing but its routing and value, tagged under [`TEST_KEY`] (unit
/// tests of the gate and roles).
#[cfg(test)]
pub(crate) fn cmd(seq: u64, joint: u32, instance_id: u64, value: f64) -> JointCommand {
    let mut c = JointCommand {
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
        tag: 0,
    };
    c.tag = tag_command(&TEST_KEY, &c);
    c
}

#[cfg(test)]
mod tests;
