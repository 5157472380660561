//! The warm spares: started at launch or on request, taken for a swap, recycled on
//! retirement, replaced when lost (within a window), and the retirement of a process.

use super::*;

impl Roles {
    /// A new shadow for `joint`: a warm spare when one is ready and the law is a
    /// built-in one the stack's controller runs, else a process started now. The
    /// second value says which.
    #[allow(clippy::too_many_arguments)]
    pub(super) fn spawn(
        &mut self,
        procs: &mut dyn Procs,
        gate: &Gate,
        joint: usize,
        law: LawId,
        tag: &str,
        exe: Option<&std::path::Path>,
        gains: Option<&str>,
    ) -> anyhow::Result<(Instance, bool)> {
        if let Some(inst) = self.take_spare(procs, gate, joint, &law, tag, exe, gains) {
            return Ok((inst, true));
        }
        let id = self.next_id;
        self.next_id += 1;
        let mut spec = ControllerSpec::shadow(id, joint, law, tag, (self.host.new_key)());
        spec.exe = exe.map(|p| p.to_path_buf());
        spec.gains = gains.map(str::to_string);
        procs.start_controller(&spec)?;
        self.counters.started_without_spare += 1;
        Ok((
            Instance {
                id,
                law: spec.law,
                name: spec.name,
                key: spec.key,
                exe: spec.exe,
                gains: spec.gains,
                in_spare: false,
            },
            false,
        ))
    }

    /// A ready spare made the shadow `tag` of `joint` running `law` (see
    /// `wire::spare`), if there is one and it can run that: a built-in per-joint
    /// law in the stack's own controller. It answers from the state the loop waits on
    /// next, as a process started now would.
    #[allow(clippy::too_many_arguments)]
    pub(super) fn take_spare(
        &mut self,
        procs: &mut dyn Procs,
        gate: &Gate,
        joint: usize,
        law: &LawId,
        tag: &str,
        exe: Option<&std::path::Path>,
        gains: Option<&str>,
    ) -> Option<Instance> {
        // The stack's own controller runs the built-in per-joint laws; an executable's
        // spare runs that executable's law (its SDK refuses another).
        let runs = match exe {
            None => law.builtin().is_some_and(|k| k.is_voltage_law()),
            Some(e) => self
                .pool(Some(e))
                .is_some_and(|p| p.law.as_ref() == Some(law)),
        };
        if !runs {
            return None;
        }
        let slot = self.ready_spare(procs, gate, exe)?;
        let mut spec = ControllerSpec::shadow(slot.id, joint, law.clone(), tag, slot.key);
        spec.gains = gains.map(str::to_string);
        let from_seq = if gate.pending() {
            gate.open_seq()
        } else {
            gate.open_seq() + 1
        };
        let assignment = wire::spare::Assignment {
            joint,
            law: law.clone(),
            gains: spec.gains.clone(),
            from_seq,
            instance_id: Some(slot.id),
        };
        let told = assignment
            .to_line()
            .map_err(anyhow::Error::msg)
            .and_then(|line| procs.assign_spare(&slot.name, &spec, &line));
        if let Err(e) = told {
            self.unassignable(procs, &slot.name, e);
            return None;
        }
        self.counters.spares_used += 1;
        Some(Instance {
            id: slot.id,
            law: spec.law,
            name: spec.name,
            key: spec.key,
            exe: slot.exe,
            gains: spec.gains,
            in_spare: true,
        })
    }

    /// Spare `name` could not be told its assignment (`e`): retired, and said so (a
    /// process is started for the swap instead).
    fn unassignable(&mut self, procs: &mut dyn Procs, name: &str, e: anyhow::Error) {
        let tags = EventTags {
            joint: None,
            tags: vec![(EventKind::Retired, name.to_string())],
        };
        self.declare(
            Severity::Warning,
            tags,
            format!(
                "spare {name} could not be assigned ({e:#}); it is retired and a process started instead"
            ),
        );
        procs.terminate(name);
    }

    /// The first ready spare of `exe` (none: the stack's own controller) taken out of
    /// the pool; a stopped one found on the way (its readiness was a byte it wrote
    /// earlier: it cannot answer now) is killed and counted lost.
    fn ready_spare(
        &mut self,
        procs: &mut dyn Procs,
        gate: &Gate,
        exe: Option<&std::path::Path>,
    ) -> Option<SpareSlot> {
        loop {
            let i = self
                .spares
                .iter()
                .position(|s| s.ready && s.exe.as_deref() == exe)?;
            let slot = self.spares.remove(i);
            if !procs.spare_stopped(&slot.name) {
                return Some(slot);
            }
            procs.kill(&slot.name);
            self.spare_lost(
                &slot.name,
                "was stopped (SIGSTOP or a debugger) when a swap would take it: killed",
                gate.open_seq(),
            );
        }
    }

    /// Starts warm spares up to the run's number (at launch, and after spares were
    /// used or lost; see [`Self::start_due_swaps`]). A spare that cannot start is a
    /// warning: swaps then start their processes.
    pub fn start_spares(&mut self, procs: &mut dyn Procs, background: bool) {
        for k in 0..self.pools.len() {
            let exe = self.pools[k].exe.clone();
            while self.count_of(exe.as_deref()) < self.pools[k].wanted {
                let id = self.next_id;
                self.next_id += 1;
                let spec = ControllerSpec::spare(id, exe.clone(), (self.host.new_key)());
                if let Err(e) = procs.start_spare(&spec, background) {
                    self.log(Severity::Warning, format!(
                        "warning: spare {} could not start ({e:#}); swaps start their controllers as processes",
                        spec.name
                    ));
                    self.pools[k].wanted = self.count_of(exe.as_deref());
                    break;
                }
                self.counters.spares_started += 1;
                self.spares.push(SpareSlot {
                    id,
                    name: spec.name,
                    exe: exe.clone(),
                    key: spec.key,
                    ready: false,
                    retired_by: None,
                });
            }
        }
    }

    /// Keeps no spares of `exe` (`why`, an event): before [`Self::start_spares`].
    pub fn drop_spares_of(&mut self, exe: &std::path::Path, why: &str) {
        self.pools.retain(|p| p.exe.as_deref() != Some(exe));
        self.log(
            Severity::Warning,
            format!("warning: no warm spares of {}: {why}", exe.display()),
        );
    }

    /// Why the run cannot keep `count` warm spares of `exe` running `law`, if it cannot:
    /// its spares already run another law, or the spares of every pool would exceed
    /// `MAX_JOINTS` (each holds a slot of the command service).
    pub fn spares_refusal(
        &self,
        exe: &std::path::Path,
        law: &LawId,
        count: usize,
    ) -> Option<String> {
        let max = edrm_config::MAX_JOINTS;
        let others: usize = self
            .pools
            .iter()
            .filter(|p| p.exe.as_deref() != Some(exe))
            .map(|p| p.wanted)
            .sum();
        match self.pool(Some(exe)).and_then(|p| p.law.as_ref()) {
            Some(runs) if runs != law => Some(format!(
                "the run's spares of {} run law {}, not {}",
                exe.display(),
                runs.name(),
                law.name()
            )),
            _ if count == 0 => Some("--prepare 0: ask for at least one spare".into()),
            _ if others + count > max => Some(format!(
                "{count} spares of {} and the run's {others} others exceed the {max} warm spares a run keeps (each holds a slot of the command service)",
                exe.display()
            )),
            _ => None,
        }
    }

    /// Keeps at least `count` warm spares of `exe` running `law` (after
    /// [`Self::spares_refusal`]); the next housekeeping without a swap in progress
    /// starts them.
    pub fn keep_spares(&mut self, exe: &std::path::Path, law: &LawId, count: usize, why: &str) {
        match self
            .pools
            .iter_mut()
            .find(|p| p.exe.as_deref() == Some(exe))
        {
            Some(p) => p.wanted = p.wanted.max(count),
            None => self.pools.push(SparePool {
                exe: Some(exe.to_path_buf()),
                wanted: count,
                law: Some(law.clone()),
            }),
        }
        self.log(
            Severity::Info,
            format!(
                "keeping {} warm spares of {} (law {}): {why}",
                self.wanted_of(Some(exe)),
                exe.display(),
                law.name()
            ),
        );
    }

    /// The ready spares of `exe`.
    pub fn ready_spares_of(&self, exe: &std::path::Path) -> usize {
        self.spares
            .iter()
            .filter(|s| s.ready && s.exe.as_deref() == Some(exe))
            .count()
    }

    /// The spares of `exe` (none: the stack's own controller), ready or starting.
    pub(super) fn count_of(&self, exe: Option<&std::path::Path>) -> usize {
        self.spares
            .iter()
            .filter(|s| s.exe.as_deref() == exe)
            .count()
    }

    /// The pool of `exe` (none: the stack's own controller), if the run keeps one.
    pub(super) fn pool(&self, exe: Option<&std::path::Path>) -> Option<&SparePool> {
        self.pools.iter().find(|p| p.exe.as_deref() == exe)
    }

    /// How many spares of `exe` (none: the stack's own controller) the run keeps now
    /// (fewer than asked once they could not start).
    pub fn wanted_of(&self, exe: Option<&std::path::Path>) -> usize {
        self.pool(exe).map_or(0, |p| p.wanted)
    }

    /// Whether a pool lacks spares.
    pub(super) fn spares_missing(&self) -> bool {
        self.pools
            .iter()
            .any(|p| self.count_of(p.exe.as_deref()) < p.wanted)
    }

    /// Takes `inst` (retired in the gate already) out of the run: back into a spare when
    /// it runs in one and the run wants one more (no process ends, none starts, and the
    /// loop's ports see no port leave or join); else SIGTERM, and it is `retiring` until
    /// it exits. The recycled spare's index in `spares`, if it was.
    pub(super) fn retire_process(
        &mut self,
        procs: &mut dyn Procs,
        inst: Instance,
    ) -> Option<usize> {
        if inst.in_spare && self.count_of(inst.exe.as_deref()) < self.wanted_of(inst.exe.as_deref())
        {
            let id = self.next_id;
            let name = ControllerSpec::spare_name(id);
            match procs.recycle_spare(&inst.name, &name) {
                Ok(()) => {
                    self.next_id += 1;
                    self.counters.spares_recycled += 1;
                    self.log(
                        Severity::Info,
                        format!("{} goes back to being a spare, {name}", inst.name),
                    );
                    self.spares.push(SpareSlot {
                        id,
                        name,
                        exe: inst.exe.clone(),
                        key: inst.key,
                        ready: false,
                        retired_by: None,
                    });
                    return Some(self.spares.len() - 1);
                }
                Err(e) => self.log(
                    Severity::Warning,
                    format!(
                        "{} could not go back to being a spare ({e:#}); it ends",
                        inst.name
                    ),
                ),
            }
        }
        procs.terminate(&inst.name);
        self.retiring.push(inst);
        None
    }

    /// Tells the processes of the controllers retired since the last housekeeping
    /// ([`Self::retire_process`] each), and links each to its swap's record.
    pub(super) fn tell_retired(&mut self, procs: &mut dyn Procs) {
        for (inst, swap) in std::mem::take(&mut self.retire_due) {
            let name = inst.name.clone();
            match (self.retire_process(procs, inst), swap) {
                (Some(k), Some(link)) => self.spares[k].retired_by = Some(link),
                (None, Some((i, at))) => self.retiring_of_swap.push((name, i, at)),
                _ => {}
            }
        }
    }

    /// Spare `name` is gone before it was used (`what` happened): a fault; replaced
    /// unless it is the fourth loss within [`RESPAWN_WINDOW_S`], then the run keeps none.
    pub(super) fn spare_lost(&mut self, name: &str, what: &str, seq: u64) {
        self.counters.spare_losses += 1;
        let (n, replaced) = self.spare_loss_window.note(seq);
        let next = if replaced {
            format!("starting a new one ({n} of {MAX_SPARE_RESPAWNS} replacements within {RESPAWN_WINDOW_S} s)")
        } else {
            let windows = self.spares_paused.1;
            let states = windows * self.spare_loss_window.window;
            self.spares_paused = (seq + states, (windows * 2).min(MAX_SPARE_PAUSE_WINDOWS));
            format!("{n} were lost within {RESPAWN_WINDOW_S} s, a crash loop: the run keeps no spares until state {} ({} s; then it starts them again), swaps start their processes", seq + states, windows * RESPAWN_WINDOW_S)
        };
        self.log(
            Severity::Fault,
            format!("FAULT: spare {name} {what} at state {seq}; {next}"),
        );
    }

    /// The warm spares: name and whether it is ready.
    pub fn spares(&self) -> impl Iterator<Item = (&str, bool)> {
        self.spares.iter().map(|s| (s.name.as_str(), s.ready))
    }

    /// The executable each warm spare runs (none: the stack's own controller), in the
    /// order of [`Self::spares`].
    pub fn spare_executables(&self) -> impl Iterator<Item = Option<&std::path::Path>> {
        self.spares.iter().map(|s| s.exe.as_deref())
    }
}
