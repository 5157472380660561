//! Swaps: requested or scripted, started from a spare after the period's command,
//! the shadow's warm-up and vetting (its bump bound), the switch at a period boundary,
//! and the lifts of a shadow that cannot keep up.

use super::*;

impl Roles {
    /// Whether a replacement is warming up on any joint (its swap's window is open).
    pub(super) fn swap_in_progress(&self) -> bool {
        self.joints
            .iter()
            .any(|j| matches!(j.shadow, Some((_, ShadowPurpose::Replacement { .. }))))
    }

    /// A replacement supersedes a standby or an earlier replacement of `joint`: retired.
    fn supersede_shadow(&mut self, gate: &mut Gate, joint: usize) {
        if let Some((old, kind)) = self.joints[joint].shadow.take() {
            // A replacement supersedes a standby or an earlier replacement.
            let what = match kind {
                ShadowPurpose::Standby => "standby",
                ShadowPurpose::Replacement { .. } => "replacement",
            };
            self.declare(
                Severity::Info,
                EventTags::joint(joint, &[(EventKind::Retired, &old.name)]),
                format!(
                    "joint {joint}: {what} {} retired for the new request",
                    old.name
                ),
            );
            gate.retire(old.id);
            self.retire_due.push((old, None));
            self.joints[joint].switch_at = None;
        }
    }

    /// How a replacement started, for its event: from a warm spare, or why not.
    fn started_as(&self, from_spare: bool, exe: Option<&std::path::Path>) -> &'static str {
        if from_spare {
            " (a warm spare)"
        } else if exe.is_some_and(|e| self.wanted_of(Some(e)) == 0) {
            " (a new process: no warm spare runs its executable)"
        } else if self.wanted_of(exe) == 0 {
            ""
        } else {
            " (a new process: no warm spare was ready)"
        }
    }

    /// Asks for a new controller on `joint` running `law`; it starts as a shadow.
    #[allow(clippy::too_many_arguments)]
    pub fn request_swap(
        &mut self,
        procs: &mut dyn Procs,
        gate: &mut Gate,
        joint: usize,
        law: LawId,
        seq: u64,
        reason: String,
        exe: Option<&std::path::Path>,
        gains: Option<&str>,
    ) -> anyhow::Result<u64> {
        self.supersede_shadow(gate, joint);
        let requested_at = (self.host.now)();
        let (inst, from_spare) =
            self.spawn(procs, gate, joint, law, REPLACEMENT_TAG, exe, gains)?;
        let id = inst.id;
        self.log(
            Severity::Info,
            format!(
                "joint {joint}: {reason}: started {} ({}) as a shadow at state {seq}{}",
                inst.name,
                inst.law.name(),
                self.started_as(from_spare, exe)
            ),
        );
        gate.set_shadow(joint, inst.id, inst.key);
        self.joints[joint].shadow = Some((
            inst,
            ShadowPurpose::Replacement {
                requested_seq: seq,
                requested_at,
                reason,
                from_spare,
                first_answer_ms: None,
                vetted_ms: None,
                raised: None,
            },
        ));
        Ok(id)
    }

    /// The swaps the run asked for itself that had not taken charge by state `end_seq`
    /// (the run's end): a replacement still warming up (not a `supervisor swap`'s: its
    /// client is told), and scripted swaps not started (their joint's previous
    /// replacement was still warming up, or their state never came).
    pub fn unfinished_swaps(&self, end_seq: u64) -> Vec<String> {
        let mut out = Vec::new();
        for (j, jr) in self.joints.iter().enumerate() {
            if let Some((
                inst,
                ShadowPurpose::Replacement {
                    reason,
                    requested_seq,
                    ..
                },
            )) = &jr.shadow
            {
                if reason != REQUESTED {
                    out.push(format!(
                        "joint {j}: {reason} (to {}): {} was still warming up since state {requested_seq}",
                        inst.law.name(),
                        inst.name
                    ));
                }
            }
        }
        for (at, j, law, _) in self.swaps_due.iter().rev() {
            let why = if *at > end_seq {
                format!("its state never came (the run ended at state {end_seq})")
            } else {
                "its joint's previous replacement was still warming up".to_string()
            };
            out.push(format!(
                "joint {j}: scripted swap at state {at} (to {}): not started, {why}",
                law.name()
            ));
        }
        out
    }

    /// Sees once to each controller in charge that runs an executable in a warm spare:
    /// lifted to the normal class at nice 0 if it runs quieter (a spare started while
    /// the loop runs inherits the starter thread's idle class, and an SDK that does not set
    /// its own class keeps it in charge). An event either way it changed.
    pub(super) fn lift_quiet_in_charge(&mut self, procs: &mut dyn Procs) {
        for j in 0..self.joints.len() {
            let Some(inst) = &self.joints[j].active else {
                continue;
            };
            if self.joints[j].lifted_of == inst.id || !inst.in_spare || inst.exe.is_none() {
                continue;
            }
            let (id, name) = (inst.id, inst.name.clone());
            self.joints[j].lifted_of = id;
            match procs.lift_if_quiet(&name) {
                Ok(false) => {}
                Ok(true) => self.log(Severity::Info, format!(
                    "joint {j}: {name} ran quieter than nice 0 in charge (a spare started while the loop ran): lifted to nice 0"
                )),
                Err(why) => self.log(Severity::Warning, format!(
                    "joint {j}: warning: {name} runs quieter than nice 0 in charge and could not be lifted ({why}; needs root or CAP_SYS_NICE)"
                )),
            }
        }
    }

    /// Lifts, once, each standby that had to stand in for its controller in charge (that
    /// one missed a period: stopped, starved, dying) out of the idle class it shadows in
    /// (`edrm_os::rt::lift_if_quiet`: to nice 0, and only if it runs quieter), so
    /// that on a busy box its answers keep standing in until the controller answers
    /// again or is declared failed. Measured: under the test suite's parallel load, an
    /// idle-class standby standing in for a SIGSTOPped controller was itself late in 40
    /// of 200 periods, and those were held. An event either way it changed.
    pub(super) fn lift_standing_in(&mut self, procs: &mut dyn Procs) {
        for j in 0..self.joints.len() {
            let jr = &mut self.joints[j];
            let Some((sb, ShadowPurpose::Standby)) = &jr.shadow else {
                continue;
            };
            if jr.stood_in_of != sb.id || jr.standby_lifted_of == sb.id {
                continue;
            }
            jr.standby_lifted_of = sb.id;
            let name = sb.name.clone();
            match procs.lift_if_quiet(&name) {
                Ok(false) => {}
                Ok(true) => self.log(Severity::Info, format!(
                    "joint {j}: standby {name} stands in for its controller: lifted from the idle class to nice 0"
                )),
                Err(why) => self.log(Severity::Warning, format!(
                    "joint {j}: warning: standby {name} stands in for its controller and could not be lifted from the idle class ({why})"
                )),
            }
        }
    }

    /// Raises each replacement that has not warmed up [`RAISE_UNWARMED_AFTER_PERIODS`]
    /// states after its request out of the idle class (once; an event either way).
    pub(super) fn raise_unwarmed(&mut self, procs: &mut dyn Procs, gate: &Gate, seq: u64) {
        for j in 0..self.joints.len() {
            let Some((
                inst,
                ShadowPurpose::Replacement {
                    requested_seq,
                    raised,
                    ..
                },
            )) = &mut self.joints[j].shadow
            else {
                continue;
            };
            let due = seq >= *requested_seq + RAISE_UNWARMED_AFTER_PERIODS;
            if raised.is_some() || !due || gate.shadow_streak(j) >= WARM_PERIODS {
                continue;
            }
            if !(self.host.can_leave_idle)() {
                *raised = Some(false);
                continue; // its shadows never wait in the idle class
            }
            let name = inst.name.clone();
            let result = procs.raise(&name);
            *raised = Some(result.is_ok());
            let (severity, msg) = match result {
                Ok(()) => (Severity::Info, format!(
                    "joint {j}: replacement {name} had not answered {WARM_PERIODS} states in a row by state {seq} ({RAISE_UNWARMED_AFTER_PERIODS} after its request): raised from the idle class to the normal one (this box leaves a shadow no idle time)"
                )),
                Err(e) => (Severity::Warning, format!(
                    "joint {j}: replacement {name} had not answered {WARM_PERIODS} states in a row by state {seq}; raising it from the idle class failed: {e}"
                )),
            };
            self.log(severity, msg);
        }
    }

    /// The processes' side of the roles at state `seq`: the retired told, shadows that
    /// cannot keep up lifted, standbys due again started, the scripted swaps due
    /// started in order (one for a joint whose previous replacement is still warming up
    /// waits for it: a scripted swap is never dropped), starting spares taken in, and
    /// missing spares started. The loop calls this once the period's command is out:
    /// starting a process costs the calling thread (spawn, log file) up to a
    /// millisecond, which must not delay the commands of the open period.
    pub fn start_due_swaps(
        &mut self,
        procs: &mut dyn Procs,
        gate: &mut Gate,
        seq: u64,
    ) -> anyhow::Result<()> {
        self.tell_retired(procs);
        self.raise_unwarmed(procs, gate, seq);
        self.lift_quiet_in_charge(procs);
        self.lift_standing_in(procs);
        self.restart_standbys(procs, gate, seq)?;
        self.start_scripted_swaps(procs, gate, seq)?;
        self.take_in_ready_spares(procs, seq);
        if self.spares_missing()
            && seq >= self.spares_paused.0
            && !self.swap_in_progress()
            && self.retiring.is_empty()
        {
            self.start_spares(procs, true);
        }
        Ok(())
    }

    /// The standbys due again (a lost one, after its window) started at state `seq`.
    fn restart_standbys(
        &mut self,
        procs: &mut dyn Procs,
        gate: &mut Gate,
        seq: u64,
    ) -> anyhow::Result<()> {
        for j in 0..self.joints.len() {
            if std::mem::take(&mut self.standby_due[j]) && self.joints[j].shadow.is_none() {
                self.start_standby(procs, gate, j)?;
                let name = self.joints[j].shadow_name();
                self.log(
                    Severity::Info,
                    format!("joint {j}: standby {name} started again at state {seq}"),
                );
            }
        }
        Ok(())
    }

    /// The scripted swaps due by state `seq` requested, each once its joint has no
    /// replacement warming up (the soonest are at the end of `swaps_due`).
    fn start_scripted_swaps(
        &mut self,
        procs: &mut dyn Procs,
        gate: &mut Gate,
        seq: u64,
    ) -> anyhow::Result<()> {
        let mut k = self.swaps_due.len();
        while k > 0 {
            k -= 1;
            let (at, j, law) = (
                self.swaps_due[k].0,
                self.swaps_due[k].1,
                self.swaps_due[k].2.clone(),
            );
            if at > seq {
                break;
            }
            let busy = matches!(
                self.joints[j].shadow,
                Some((_, ShadowPurpose::Replacement { .. }))
            );
            if !busy {
                let exe = self.swaps_due.remove(k).3;
                self.request_swap(
                    procs,
                    gate,
                    j,
                    law,
                    seq,
                    format!("scripted swap at state {at}"),
                    exe.as_deref(),
                    None,
                )?;
            }
        }
        Ok(())
    }

    /// Whether the starting spares are ready yet (a read each, until they are); one
    /// that failed is counted lost.
    fn take_in_ready_spares(&mut self, procs: &mut dyn Procs, seq: u64) {
        let mut k = 0;
        while k < self.spares.len() {
            if !self.spares[k].ready {
                match procs.spare_ready(&self.spares[k].name) {
                    SpareState::Ready => {
                        self.spares[k].ready = true;
                        if let Some((swap, at)) = self.spares[k].retired_by.take() {
                            self.counters.swaps[swap].old_gone_ms =
                                Some(ms_between(at, (self.host.now)()));
                        }
                    }
                    SpareState::Starting => {}
                    SpareState::Failed(why) => {
                        let lost = self.spares.remove(k);
                        self.spare_lost(&lost.name, &why, seq);
                        continue;
                    }
                }
            }
            k += 1;
        }
    }

    /// Called when state `seq` opens: warm shadows are scheduled, and scheduled switches
    /// happen (the processes retired are told at the next [`Self::start_due_swaps`]: no
    /// process is signalled while the chain works). Returns true when the roster
    /// changed (publish it).
    pub fn on_open(&mut self, gate: &mut Gate, seq: u64) -> anyhow::Result<bool> {
        let mut changed = false;
        for j in 0..self.joints.len() {
            if gate.shadow_streak(j) > 0 {
                self.note_first_answer(j);
            }
            let jr = &self.joints[j];
            let warm = matches!(jr.shadow, Some((_, ShadowPurpose::Replacement { .. })))
                && gate.shadow_streak(j) >= WARM_PERIODS;
            if jr.switch_at.is_none() && warm {
                match self.vet(gate, j) {
                    Vetting::Passed => {}
                    Vetting::Refused(why) => {
                        self.refuse(gate, j, why);
                        continue;
                    }
                    Vetting::NotYet(why) => {
                        if gate.shadow_streak(j) >= MAX_WARM_PERIODS {
                            let why = format!("{why}, still after {MAX_WARM_PERIODS} periods");
                            self.refuse(gate, j, why);
                        }
                        continue;
                    }
                }
                let from = seq + SWITCH_LEAD;
                self.joints[j].switch_at = Some(from);
                if let Some((
                    _,
                    ShadowPurpose::Replacement {
                        requested_at,
                        vetted_ms,
                        ..
                    },
                )) = &mut self.joints[j].shadow
                {
                    *vetted_ms = Some(ms_between(*requested_at, (self.host.now)()));
                }
                let new = self.joints[j].shadow.as_ref().map(|s| s.0.id).unwrap_or(0);
                self.set_roster(j, new, from);
                changed = true;
            }
            if self.joints[j].switch_at == Some(seq) {
                self.switch(gate, j, seq);
            }
        }
        Ok(changed)
    }

    /// Joint `j`'s shadow has answered: the first answer of a replacement
    /// (`first_answer_ms`), or of the new standby a failover waits for
    /// (`new_standby_ready_ms`). Each is noted once; nothing is searched per period.
    pub(super) fn note_first_answer(&mut self, j: usize) {
        let jr = &mut self.joints[j];
        match &mut jr.shadow {
            Some((
                _,
                ShadowPurpose::Replacement {
                    requested_at,
                    first_answer_ms: first_answer_ms @ None,
                    ..
                },
            )) => *first_answer_ms = Some(ms_between(*requested_at, (self.host.now)())),
            Some((s, ShadowPurpose::Standby)) => {
                if let Some(i) = jr.standby_record.take() {
                    let r = &mut self.counters.failover_records[i];
                    if r.new_standby.as_deref() == Some(s.name.as_str()) {
                        r.new_standby_ready_ms =
                            r.seen_at.map(|t| ms_between(t, (self.host.now)()));
                    }
                }
            }
            _ => {}
        }
    }

    /// The bound a replacement on `joint` is vetted against [V].
    pub(super) fn bump_bound_v(&self, gate: &Gate, joint: usize) -> f64 {
        self.bump_v.unwrap_or_else(|| {
            (BUMP_FACTOR * gate.max_step(joint)).max(BUMP_FLOOR_OF_V_MAX * self.v_max_v)
        })
    }

    /// Whether the warm replacement of `joint` may take over: over its warm-up its
    /// commands stayed within the voltage limit, and its recent ones continue the
    /// applied voltage within the bump bound.
    pub(super) fn vet(&self, gate: &Gate, joint: usize) -> Vetting {
        let vet = gate.shadow_vet(joint);
        let bound = self.bump_bound_v(gate, joint);
        if vet.max_abs_v > self.v_max_v {
            Vetting::Refused(format!(
                "over its warm-up it commanded up to {:.4e} V, beyond the ±{} V limit",
                vet.max_abs_v, self.v_max_v
            ))
        } else if vet.bump_v() > bound {
            Vetting::NotYet(format!(
                "its commands differed from the applied voltage by up to {:.4} V over its last {BUMP_WINDOW} answers, more than the bump bound {bound:.4} V ({})",
                vet.bump_v(),
                if self.bump_v.is_some() { "--swap-bump-v".to_string() } else { format!("{BUMP_FACTOR} × the largest period-to-period change of the joint's controller so far") }
            ))
        } else {
            Vetting::Passed
        }
    }

    /// Refuses the warm replacement of `joint`: it is retired without ever touching the
    /// joint, and the controller in charge stays.
    pub(super) fn refuse(&mut self, gate: &mut Gate, joint: usize, why: String) {
        let Some((inst, ShadowPurpose::Replacement { reason, .. })) =
            self.joints[joint].shadow.take()
        else {
            return;
        };
        gate.clear_shadow(joint);
        gate.retire(inst.id);
        self.declare(
            Severity::Warning,
            EventTags::joint(joint, &[(EventKind::Refused, &inst.name)]),
            format!(
                "joint {joint}: replacement {} ({}) refused: {why}; the controller in charge stays",
                inst.name,
                inst.law.name()
            ),
        );
        self.counters.refused_swaps.push(RefusedSwap {
            joint,
            instance: inst.id,
            reason,
            why,
        });
        self.retire_due.push((inst, None));
        self.standby_again(joint);
    }

    /// Declares `new` in charge of joint `j` from state `seq`, `ms` after the request
    /// made for `reason`, and the `old` controller retired.
    fn announce_in_charge(
        &mut self,
        j: usize,
        (new, old): (&Instance, Option<&Instance>),
        seq: u64,
        ms: f64,
        reason: &str,
    ) {
        let mut tags = EventTags::joint(j, &[(EventKind::InCharge, &new.name)]);
        if let Some(o) = old {
            tags.tags.push((EventKind::Retired, o.name.clone()));
        }
        self.declare(Severity::Info, tags, format!(
            "joint {j}: {} ({}) in charge from state {seq}, {ms:.1} ms after the request ({reason}); {} retired",
            new.name,
            new.law.name(),
            old.map(|o| o.name.as_str()).unwrap_or("no controller")
        ));
    }

    pub(super) fn switch(&mut self, gate: &mut Gate, j: usize, seq: u64) {
        let Some((new, kind)) = self.joints[j].shadow.take() else {
            return;
        };
        self.joints[j].switch_at = None;
        let vet = gate.shadow_vet(j);
        let bound = self.bump_bound_v(gate, j);
        gate.clear_shadow(j);
        gate.register(j, new.id, new.key);
        let old = self.joints[j].active.replace(new.clone());
        if let Some(old) = &old {
            gate.retire(old.id);
            self.retire_due.push((old.clone(), None));
        }
        self.joints[j].held = 0;
        if let ShadowPurpose::Replacement {
            requested_seq,
            requested_at,
            reason,
            from_spare,
            first_answer_ms,
            vetted_ms,
            raised,
        } = kind
        {
            let ms = ms_between(requested_at, (self.host.now)());
            self.announce_in_charge(j, (&new, old.as_ref()), seq, ms, &reason);
            self.counters.swaps.push(SwapRecord {
                joint: j,
                reason,
                from_law: old.as_ref().map(|o| o.law.clone()),
                to_law: new.law.clone(),
                from_instance: old.as_ref().map(|o| o.id),
                to_instance: new.id,
                requested_seq,
                active_from_seq: seq,
                request_to_active_ms: ms,
                warm_up_max_bump_v: vet.bump_v(),
                bump_bound_v: bound,
                from_spare,
                raised_from_idle: raised == Some(true),
                first_answer_ms: first_answer_ms.unwrap_or(ms),
                vetted_ms: vetted_ms.unwrap_or(ms),
                old_gone_ms: None,
            });
            if old.is_some() {
                let i = self.counters.swaps.len() - 1;
                if let Some(due) = self.retire_due.last_mut() {
                    due.1 = Some((i, requested_at));
                }
            }
        }
        self.standby_again(j);
    }
}
