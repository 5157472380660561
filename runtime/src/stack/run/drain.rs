//! What the loop reads and sends within a period: the plant's states (records, stamps,
//! latency, the gate opened), the controllers' commands (the gate's verdicts), the
//! forward to the plant and the roster.

use super::*;

impl Loop<'_> {
    /// What state `s` says of its period's stamps and of the period before it (its
    /// outcome, and the plant's receipt of its command).
    pub(super) fn note_stamps(&mut self, s: &JointState) {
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

    pub(super) fn drain_states(&mut self) -> anyhow::Result<()> {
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
            self.complete_row(&s);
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
            self.sample_row(&s);
            let open = Input::State {
                seq: s.seq,
                deadline_ns: s.deadline_ns,
                publish_ns: s.publish_ns,
                qd_rad_s: &s.qd_rad_s,
            };
            let acts = self.sup.on(&mut self.kids, open)?;
            self.carry_out(acts)?;
        }
        Ok(())
    }

    /// State k carries the input applied over period k − 1: that row is complete, and
    /// goes to disk as it will be in the trace written at the end (nothing writes it
    /// after this; a row missing its sample half is left out of both).
    fn complete_row(&mut self, s: &JointState) {
        let (n, periods) = (self.cfg.joints(), self.cfg.periods());
        if s.seq >= 1 && s.seq - 1 < periods {
            let k = (s.seq - 1) as usize;
            self.rows[k].applied[..n].copy_from_slice(&s.applied[..n]);
            self.row_parts[k] |= ROW_APPLIED;
            self.recorded = self.recorded.max(s.seq);
            if self.row_parts[k] == ROW_SAMPLED | ROW_APPLIED {
                self.stream.push_row(&self.rows[k]);
            }
        }
    }

    /// State k's half of row k: its time, the reference, the measured q and I_a.
    fn sample_row(&mut self, s: &JointState) {
        let n = self.cfg.joints();
        self.row_parts[s.seq as usize] |= ROW_SAMPLED;
        let row = &mut self.rows[s.seq as usize];
        row.t_s = s.t_s;
        let qd = reference(self.cfg.scenario, s.t_s).q_rad;
        for j in 0..n {
            row.qd_rad[j] = qd;
            row.q_rad[j] = s.q_rad[j];
            row.ia_a[j] = s.ia_a[j];
        }
    }

    /// The hops a state closes: the plant's wake-up, and the command of the previous
    /// period (sent by us, received by the plant when it stamped `cmd_recv_ns`).
    pub(super) fn record_latency(&mut self, s: &JointState) {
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
    pub(super) fn hop(&mut self, hop: HopId, ns: u64) {
        if let Some(h) = self.latency.hop_mut(hop) {
            h.record(ns);
            self.tap.push(hop, ns);
        }
    }

    pub(super) fn drain_commands(&mut self) -> anyhow::Result<()> {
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
            let offered = Input::Command {
                command: &c,
                recv_ns,
            };
            let acts = self.sup.on(&mut self.kids, offered)?;
            if let Some(CommandVerdict::Rejected(why)) = acts.verdict {
                self.stream.record(Entry::Rejected(c, why, recv_ns));
                self.report_first(&c, publisher, why);
            }
            // The chain's stamps of the period this command answers, also when it came
            // too late for the gate (stale), so a miss can be traced to its hop.
            if matches!(
                acts.verdict,
                Some(CommandVerdict::Accepted | CommandVerdict::Rejected(Rejection::Stale))
            ) {
                if let Some(p) = self.stamps.get_mut(c.seq as usize) {
                    p.ctrl_recv_ns = p.ctrl_recv_ns.max(c.recv_ns);
                    p.ctrl_publish_ns = p.ctrl_publish_ns.max(c.publish_ns);
                    p.sup_recv_ns = p.sup_recv_ns.max(recv_ns);
                }
            }
            self.carry_out(acts)?;
        }
        Ok(())
    }

    /// The first command of each joint refused as forged (claims an instance without
    /// its key: another process, or a command altered in shared memory) or as from an
    /// unknown instance is an event naming the claimed instance, the publishing port and
    /// the foreign processes on the command service; every one is counted by the gate.
    pub(super) fn report_first(
        &mut self,
        c: &JointCommand,
        publisher: impl std::fmt::Debug,
        why: Rejection,
    ) {
        let j = (c.joint as usize).min(self.cfg.joints() - 1);
        let g = self.sup.gate().counters();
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
        self.sup.declare(severity, EventTags::default(), format!(
            "joint {j}: {what}; publisher {publisher:?}; foreign processes on the command service: [{}]; refused, as every such command is (counted in {counter})",
            self.strangers.describe()
        ));
    }

    /// Carries out what the machine asked, in order.
    pub(super) fn carry_out(&mut self, acts: Actions) -> anyhow::Result<()> {
        for a in acts.iter() {
            match a {
                Action::PublishRoster => self.publish_roster()?,
                Action::Forward {
                    command,
                    at_deadline,
                    held,
                } => self.forward(command, at_deadline, held)?,
            }
        }
        Ok(())
    }

    /// Stamps, tags and sends the plant command `pc` of the open period (`at_deadline`:
    /// at the forward deadline, `held`: a joint held there), wakes the plant, and hands
    /// the machine what follows.
    fn forward(
        &mut self,
        mut pc: PlantCommand,
        at_deadline: bool,
        held: bool,
    ) -> anyhow::Result<()> {
        if at_deadline {
            if let Some(p) = self.stamps.get_mut(pc.seq as usize) {
                p.forwarded_with_hold = true;
                p.held = held;
            }
        }
        let n = self.cfg.joints();
        let row = &mut self.rows[pc.seq as usize];
        row.cmd[..n].copy_from_slice(self.sup.gate().commands());
        pc.publish_ns = now_ns();
        pc.tag = wire::auth::tag_plant(&self.plant_key, &pc);
        self.last_forward = (pc.seq, pc.publish_ns);
        if let Some(p) = self.stamps.get_mut(pc.seq as usize) {
            p.forward_ns = pc.publish_ns;
        }
        services::send(&self.ports.to_plant, pc, &mut self.loan_allocations)
            .context("publishing the plant command")?;
        // Realtime: the plant is woken the moment its command is out; what follows
        // (liveness, the record) is the supervisor's own and off the loop's path.
        // Lockstep keeps the order that makes it deterministic: a roster that the
        // liveness judgement publishes is out before the plant's next state.
        let lockstep = self.cfg.mode == ClockMode::Lockstep;
        if self.waiter.notifies() && !lockstep {
            self.ports.bells.ring(ipc_types::bells::Wake::Plant);
        }
        // Once the command is out: declaring a controller failed (an event, a kill of its
        // process group) never delays the period it is declared in.
        let acts = self.sup.on(&mut self.kids, Input::Forwarded)?;
        self.carry_out(acts)?;
        self.record_period(&pc);
        if self.waiter.notifies() && lockstep {
            self.ports.bells.ring(ipc_types::bells::Wake::Plant);
        }
        if lockstep {
            // Lockstep: what is due starts at the very state it is due, never a state or
            // two later because the loop ran several periods inside one drain of the
            // commands; so a scripted swap falls on the same state in every run.
            let acts = self.sup.on(&mut self.kids, Input::Due { seq: pc.seq })?;
            self.carry_out(acts)?;
        }
        Ok(())
    }

    /// With `--record`: the forwarded period, each joint's command and fate.
    fn record_period(&mut self, pc: &PlantCommand) {
        if !self.stream.recording() {
            return;
        }
        let n = self.cfg.joints();
        let gate = self.sup.gate();
        let mut commanded = [f64::NAN; edrm_config::MAX_JOINTS];
        commanded[..n].copy_from_slice(gate.commands());
        let mut fates = [Fate::Accepted; edrm_config::MAX_JOINTS];
        fates[..n].copy_from_slice(gate.fates());
        self.stream.record(Entry::Period(PeriodRecord {
            seq: pc.seq,
            joints: n,
            commanded,
            sent: pc.values,
            fates,
            publish_ns: pc.publish_ns,
        }));
    }

    pub(super) fn publish_roster(&mut self) -> anyhow::Result<()> {
        let mut loans = 0;
        let sent = self.send_roster(&mut loans);
        self.loan_allocations += loans;
        sent
    }

    /// Records and sends the roster, its loan counted in `loans`.
    pub(super) fn send_roster(&mut self, loans: &mut u64) -> anyhow::Result<()> {
        self.stream.record(Entry::Roster(self.sup.roles().roster()));
        services::send(&self.ports.roster, self.sup.roles().roster(), loans)
            .context("publishing the roster")?;
        Ok(())
    }
}
