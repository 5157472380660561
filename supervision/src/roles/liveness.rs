//! Liveness and failover: a missing answer, the judgement of a silent controller, a
//! child's exit, the hold and the fallback of a dead joint, an abandoned replacement.

use super::*;

impl Roles {
    /// The supervisor's deadline passed and joint j's controller has not answered: a
    /// standby's answer stands in for this period (no missed tick).
    pub fn on_missing(&mut self, gate: &mut Gate, j: usize, seq: u64) {
        if let Some((sb, ShadowPurpose::Standby)) = &self.joints[j].shadow {
            self.joints[j].stood_in_of = sb.id;
        }
        if matches!(self.joints[j].shadow, Some((_, ShadowPurpose::Standby))) && gate.substitute(j)
        {
            self.counters.standby_substitutions[j] += 1;
            if self.counters.standby_substitutions[j] == 1 {
                let who = self.joints[j]
                    .active
                    .as_ref()
                    .map(|a| a.name.clone())
                    .unwrap_or_default();
                self.log(Severity::Warning, format!("joint {j}: {who} did not answer state {seq} in time; the standby's answer was used"));
            }
        }
    }

    /// Judges, once per period as its command goes out, whether each controller in
    /// charge is alive: one that has not itself answered for `hold_periods` periods in
    /// a row (at least 1) is declared failed: it is out of charge at that period (its
    /// standby takes over, or — the hold has already run — the fallback applies at
    /// once, whatever else is under way, a swap included) and its process (group) is
    /// killed, so a stopped process cannot come back and fight its replacement; its
    /// exit, when it comes, is only an event. Only *fair* periods count against a
    /// controller: its state was published in time for it to answer (not a stall of
    /// the plant or the whole machine, which would otherwise condemn every controller
    /// at once); an answer always clears the count. Nothing is allocated unless a
    /// controller fails. Returns true when the roster changed.
    pub fn judge_liveness(
        &mut self,
        procs: &mut dyn Procs,
        gate: &mut Gate,
        seq: u64,
        fair: bool,
    ) -> anyhow::Result<bool> {
        let limit = self.liveness_limit();
        let mut roster_changed = false;
        // A centralised controller is in charge of every joint: it is killed once.
        let mut killed: Option<u64> = None;
        for j in 0..self.joints.len() {
            let Some(id) = self.joints[j].active.as_ref().map(|a| a.id) else {
                continue;
            };
            let jr = &mut self.joints[j];
            if jr.silent_of != id {
                jr.silent_of = id;
                jr.silent = 0;
                jr.unanswered = 0;
            }
            if gate.own_answer(j) {
                self.answered(j, seq);
                continue;
            }
            jr.unanswered += 1;
            if !fair {
                continue;
            }
            jr.silent += 1;
            if jr.silent != limit {
                continue;
            }
            let name = jr
                .active
                .as_ref()
                .map(|a| a.name.clone())
                .unwrap_or_default();
            self.counters.liveness_failures[j] += 1;
            let first = killed != Some(id);
            let tags = EventTags::joint(j, &[(EventKind::DeclaredFailed, &name)]);
            self.declare(Severity::Fault, tags, format!(
                "joint {j}: FAULT: {name} has not answered for {limit} periods (state {seq}): declared failed{}",
                if first { "; killing its process group" } else { "" }
            ));
            if first {
                procs.kill(&name);
                killed = Some(id);
                self.condemned.push((name, j));
            }
            roster_changed |= self.active_died(procs, gate, j, DECLARED_FAILED, seq)?;
        }
        Ok(roster_changed)
    }

    /// Periods without an answer of its own after which a controller in charge is failed.
    pub(super) fn liveness_limit(&self) -> u64 {
        self.hold_periods.max(1)
    }

    /// Joint `j`'s controller in charge answered state `seq`: its silence ends (said if
    /// it lasted [`OUTAGE_NOTICE_PERIODS`] or more).
    fn answered(&mut self, j: usize, seq: u64) {
        let jr = &self.joints[j];
        if jr.unanswered >= OUTAGE_NOTICE_PERIODS {
            let (name, silent) = (jr.active.as_ref().map(|a| a.name.clone()), jr.unanswered);
            let name = name.unwrap_or_default();
            let tags = EventTags::joint(j, &[(EventKind::AnsweredAgain, &name)]);
            self.declare(Severity::Info, tags, format!(
                "joint {j}: {name} answered again at state {seq} after {silent} periods without an answer of its own"
            ));
        }
        self.joints[j].silent = 0;
        self.joints[j].unanswered = 0;
    }

    /// The exit of a child that was no joint's controller or shadow any more (declared
    /// failed, retiring) or a warm spare (lost); true if `name` was one.
    fn exited_off_duty(
        &mut self,
        procs: &mut dyn Procs,
        name: &str,
        status: &str,
        seq: u64,
    ) -> bool {
        if let Some(i) = self.condemned.iter().position(|c| c.0 == name) {
            let (_, j) = self.condemned.remove(i);
            self.declare(
                Severity::Info,
                EventTags::joint(j, &[(EventKind::Exited, name)]),
                format!(
                "joint {j}: {name} exited ({status}) at state {seq}, after it was declared failed"
            ),
            );
            return true;
        }
        if let Some(i) = self.retiring.iter().position(|r| r.name == name) {
            self.retiring.remove(i);
            if let Some(k) = self.retiring_of_swap.iter().position(|r| r.0 == name) {
                let (_, swap, at) = self.retiring_of_swap.remove(k);
                self.counters.swaps[swap].old_gone_ms = Some(ms_between(at, (self.host.now)()));
            }
            return true;
        }
        if let Some(i) = self.spares.iter().position(|s| s.name == name) {
            let lost = self.spares.remove(i);
            let words = procs
                .last_words(&lost.name)
                .map_or(String::new(), |w| format!(" (its log ends: {w:?})"));
            self.spare_lost(&lost.name, &format!("exited unused: {status}{words}"), seq);
            return true;
        }
        false
    }

    /// Joint `j`'s shadow exited: a replacement's place goes back to a standby; a
    /// standby is lost.
    fn shadow_exited(&mut self, gate: &mut Gate, j: usize, status: &str, seq: u64) {
        let Some((dead, kind)) = self.joints[j].shadow.take() else {
            return;
        };
        self.joints[j].switch_at = None;
        gate.clear_shadow(j);
        match kind {
            // A replacement that gave up took the standby's place: it comes back.
            ShadowPurpose::Replacement { .. } => {
                let tags = EventTags::joint(j, &[(EventKind::Exited, &dead.name)]);
                self.declare(Severity::Info, tags, format!("joint {j}: shadow {} exited ({status}) at state {seq}; the joint stays with its controller", dead.name));
                self.standby_again(j);
            }
            ShadowPurpose::Standby => self.standby_lost(j, &dead.name, status, seq),
        }
    }

    /// A child exited. Returns true when the roster changed.
    pub fn on_exit(
        &mut self,
        procs: &mut dyn Procs,
        gate: &mut Gate,
        name: &str,
        status: &str,
        seq: u64,
    ) -> anyhow::Result<bool> {
        if self.exited_off_duty(procs, name, status, seq) {
            return Ok(false);
        }
        for j in 0..self.joints.len() {
            if self.joints[j]
                .active
                .as_ref()
                .is_some_and(|a| a.name == name)
            {
                return self.active_died(procs, gate, j, status, seq);
            }
            if self.joints[j]
                .shadow
                .as_ref()
                .is_some_and(|(s, _)| s.name == name)
            {
                self.shadow_exited(gate, j, status, seq);
                return Ok(false);
            }
        }
        Ok(false)
    }

    /// Joint j's controller in charge is gone: its standby takes over, or the joint
    /// holds (or, declared failed after the hold, gets the fallback at once) and, with
    /// `restart`, a replacement starts. The roster always changes.
    pub(super) fn active_died(
        &mut self,
        procs: &mut dyn Procs,
        gate: &mut Gate,
        j: usize,
        status: &str,
        seq: u64,
    ) -> anyhow::Result<bool> {
        let dead = self.joints[j].active.take().expect("checked by on_exit");
        // How it left: "exited (signal: 9)", or declared failed by the liveness check.
        let (how, left) = if status == DECLARED_FAILED {
            (status.to_string(), EventKind::DeclaredFailed)
        } else {
            (format!("exited ({status})"), EventKind::Exited)
        };
        self.counters.controller_deaths[j] += 1;
        gate.retire(dead.id);
        if let Some((sb, ShadowPurpose::Standby)) = self.joints[j].shadow.clone() {
            let tags = EventTags::joint(j, &[(left, &dead.name), (EventKind::InCharge, &sb.name)]);
            let text = format!(
                "joint {j}: {} {how} at state {seq}; standby {} is in charge",
                dead.name, sb.name
            );
            self.promote_standby(procs, gate, j, (&dead, sb), seq, (tags, text))?;
            return Ok(true);
        }
        if self.joints[j].silent >= self.liveness_limit() {
            // Declared failed after the hold: the fallback applies at once.
            self.joints[j].held = self.hold_periods;
            self.declare(
                Severity::Info,
                EventTags::joint(j, &[(left, &dead.name)]),
                format!(
                    "joint {j}: {} {how} at state {seq} with no standby; {} from now on",
                    dead.name, self.fallback
                ),
            );
        } else {
            let tags = EventTags::joint(j, &[(left, &dead.name)]);
            self.declare(Severity::Fault, tags, format!(
                "joint {j}: FAULT: {} {how} at state {seq} with no standby; holding its last voltage for {} periods, then {}",
                dead.name, self.hold_periods, self.fallback
            ));
        }
        self.set_roster(j, 0, seq);
        if self.restart && self.joints[j].shadow.is_none() {
            self.request_swap(
                procs,
                gate,
                j,
                dead.law.clone(),
                seq,
                format!("restart after {} exited", dead.name),
                dead.exe.as_deref(),
                dead.gains.as_deref(),
            )?;
        }
        Ok(true)
    }

    /// Gives up a shadow that did not become ready (a replacement), or went silent (a
    /// replacement or a standby): it is retired and the joint stays with its
    /// controller; a lost standby counts as one ([`Self::standby_lost`]).
    pub fn abandon(&mut self, procs: &mut dyn Procs, gate: &mut Gate, joint: usize, why: &str) {
        if let Some((s, kind)) = self.joints[joint].shadow.take() {
            procs.terminate(&s.name);
            gate.clear_shadow(joint);
            gate.retire(s.id);
            self.joints[joint].switch_at = None;
            match kind {
                ShadowPurpose::Replacement { reason, .. } => {
                    self.counters.refused_swaps.push(RefusedSwap {
                        joint,
                        instance: s.id,
                        reason,
                        why: format!("abandoned: {why}"),
                    });
                    self.declare(
                        Severity::Info,
                        EventTags::joint(joint, &[(EventKind::Abandoned, &s.name)]),
                        format!(
                        "joint {joint}: {} abandoned ({why}); the joint stays with its controller",
                        s.name
                    ),
                    );
                    self.standby_again(joint);
                }
                ShadowPurpose::Standby => {
                    let seq = gate.open_seq();
                    self.standby_lost(joint, &s.name, &format!("abandoned: {why}"), seq);
                }
            }
            self.retiring.push(s);
        }
    }

    /// Whether any joint has no controller in charge.
    pub fn any_dead(&self) -> bool {
        self.joints.iter().any(|j| j.active.is_none())
    }

    /// For every joint without a controller in charge, fills the open state's answer:
    /// the last voltage for `hold_periods`, then the fallback (0 V, or −b q̇).
    pub fn fill_dead(&mut self, gate: &mut Gate, qd_rad_s: &[f64]) {
        for j in 0..self.joints.len() {
            if self.joints[j].active.is_some() {
                continue;
            }
            self.joints[j].held += 1;
            if self.joints[j].held <= self.hold_periods {
                gate.hold(j);
                self.counters.held_periods[j] += 1;
            } else {
                let v = match self.fallback {
                    Fallback::Zero => 0.0,
                    Fallback::Damping => -self.damping * qd_rad_s[j],
                };
                gate.fill(j, v);
                self.counters.fallback_periods[j] += 1;
            }
        }
    }
}
