//! Hot standbys: started beside a joint's controller, standing in for a missed
//! period, promoted when the controller dies, replaced when lost, and the watch on a
//! shadow's answers.

use super::*;

impl Roles {
    /// Starts a hot standby for every joint (same law as the controller in charge).
    pub fn start_standbys(&mut self, procs: &mut dyn Procs, gate: &mut Gate) -> anyhow::Result<()> {
        for j in 0..self.joints.len() {
            self.start_standby(procs, gate, j)?;
        }
        Ok(())
    }

    /// Starts a standby for joint `j`: the same law, executable and gains as the
    /// controller in charge (a failover must not change the controller).
    pub(super) fn start_standby(
        &mut self,
        procs: &mut dyn Procs,
        gate: &mut Gate,
        j: usize,
    ) -> anyhow::Result<()> {
        let (law, exe, gains) = match &self.joints[j].active {
            Some(a) => (a.law.clone(), a.exe.clone(), a.gains.clone()),
            None => (LawKind::Pbvc1.into(), None, None),
        };
        let (inst, _) = self.spawn(
            procs,
            gate,
            j,
            law,
            STANDBY_TAG,
            exe.as_deref(),
            gains.as_deref(),
        )?;
        gate.set_shadow(j, inst.id, inst.key);
        self.joints[j].shadow = Some((inst, ShadowPurpose::Standby));
        Ok(())
    }

    /// With `--standby`, marks joint `j` to get its standby back at the next
    /// [`Self::start_due_swaps`] (a swap, a refusal or an abandoned replacement took it).
    pub(super) fn standby_again(&mut self, j: usize) {
        if self.standby && self.joints[j].shadow.is_none() && self.joints[j].active.is_some() {
            self.standby_due[j] = true;
        }
    }

    /// Joint j's standby `sb` takes over from `dead` at state `seq` (the event `said`
    /// says so) and, with `restart`, a new standby is started (from a warm spare when
    /// one is ready); the failover is recorded.
    pub(super) fn promote_standby(
        &mut self,
        procs: &mut dyn Procs,
        gate: &mut Gate,
        j: usize,
        (dead, sb): (&Instance, Instance),
        seq: u64,
        said: (EventTags, String),
    ) -> anyhow::Result<()> {
        gate.promote(j);
        self.joints[j].shadow = None;
        self.joints[j].active = Some(sb.clone());
        self.counters.failovers[j] += 1;
        self.declare(Severity::Info, said.0, said.1);
        self.set_roster(j, sb.id, seq);
        let mut record = FailoverRecord {
            joint: j,
            at_seq: seq,
            died: dead.name.clone(),
            promoted: sb.name.clone(),
            new_standby: None,
            new_standby_from_spare: false,
            new_standby_ready_ms: None,
            seen_at: Some((self.host.now)()),
        };
        if self.restart {
            let (inst, from_spare) = self.spawn(
                procs,
                gate,
                j,
                sb.law.clone(),
                STANDBY_TAG,
                sb.exe.as_deref(),
                sb.gains.as_deref(),
            )?;
            gate.set_shadow(j, inst.id, inst.key);
            record.new_standby = Some(inst.name.clone());
            record.new_standby_from_spare = from_spare;
            self.joints[j].shadow = Some((inst, ShadowPurpose::Standby));
        }
        if record.new_standby.is_some() {
            self.joints[j].standby_record = Some(self.counters.failover_records.len());
        }
        self.counters.failover_records.push(record);
        Ok(())
    }

    /// Realtime housekeeping: a shadow that had answered, then went silent for
    /// [`OUTAGE_NOTICE_PERIODS`] states or more (stopped, starved) and answers again
    /// is an event, with the length of its silence. A shadow still starting is not.
    pub fn watch_shadow(&mut self, gate: &Gate, joint: usize, seq: u64) {
        let id = gate.shadow(joint);
        let silent = gate.shadow_silent_states(joint);
        let w = &mut self.joints[joint].shadow_watch;
        if w.id != id {
            *w = ShadowWatch {
                id,
                ..ShadowWatch::default()
            };
        }
        if id == 0 {
            return;
        }
        if silent > 0 {
            w.peak_silent = w.peak_silent.max(silent);
            return;
        }
        let (heard, peak) = (w.heard, w.peak_silent);
        *w = ShadowWatch {
            id,
            heard: true,
            peak_silent: 0,
        };
        if heard && peak >= OUTAGE_NOTICE_PERIODS {
            let name = self.joints[joint].shadow_name();
            let tags = EventTags::joint(joint, &[(EventKind::AnsweredAgain, &name)]);
            self.declare(Severity::Info, tags, format!(
                "joint {joint}: shadow {name} answered again by state {seq} after {peak} states without an answer"
            ));
        }
    }

    /// The shadow of `joint` (0 = none).
    pub fn shadow_id(&self, joint: usize) -> u64 {
        self.joints[joint]
            .shadow
            .as_ref()
            .map(|s| s.0.id)
            .unwrap_or(0)
    }

    /// Joint `j`'s standby `name` is gone while its controller is in charge: redundancy
    /// lost, a fault; it is replaced unless it is the fourth loss within
    /// [`RESPAWN_WINDOW_S`] (a crash loop).
    pub(super) fn standby_lost(&mut self, j: usize, name: &str, status: &str, seq: u64) {
        self.counters.standby_losses[j] += 1;
        let (lost, replaced) = self.standby_loss_windows[j].note(seq);
        let next = if replaced {
            self.standby_again(j);
            format!("starting a new one ({lost} of {MAX_STANDBY_RESPAWNS} replacements within {RESPAWN_WINDOW_S} s)")
        } else {
            format!("{lost} were lost within {RESPAWN_WINDOW_S} s, a crash loop: the joint runs without a standby")
        };
        self.declare(
            Severity::Fault,
            EventTags::joint(j, &[(EventKind::Lost, name)]),
            format!("joint {j}: FAULT: standby {name} lost ({status}) at state {seq}; {next}"),
        );
    }
}
