//! The warm spares' processes: started off the loop by the starter, taken in when
//! ready, assigned a role over their pipe, recycled on retirement, released at the end.

use super::*;

impl Children {
    /// Starts a warm spare `name` (`exe args…`, see `wire::spare`); while the loop
    /// runs (`background`), from a thread of its own, off the loop's core and at the
    /// lowest priority, so that the start (a vfork and an exec, a few milliseconds)
    /// never holds up this thread. It then opens its ports, says it is ready
    /// ([`Self::spare_ready`]) and waits for [`Self::assign_spare`].
    pub fn spawn_spare(
        &mut self,
        name: &str,
        exe: &Path,
        args: &[String],
        log: &Path,
        key: &wire::auth::Key,
        background: bool,
    ) -> anyhow::Result<()> {
        let (assign_read, assign) = pipe().context("making a spare's assignment pipe")?;
        let (ready, ready_write) = pipe().context("making a spare's readiness pipe")?;
        set_nonblocking(&assign)?;
        set_nonblocking(&ready)?;
        let ends = SpareEnds { ready_write };
        let pipes = SparePipes {
            name: name.to_string(),
            assign,
            ready: Some(ready),
            is_ready: false,
            starting: background,
            failed: None,
        };
        if !background {
            self.spawn_with(name, exe, args, log, Some(key), Some((assign_read, &ends)))?;
            self.spares.push(pipes);
            return Ok(());
        }
        let p = self.prepare(name, exe, args, log, Some(key), Some((assign_read, &ends)))?;
        self.helper()?
            .to
            .send(Job::Start(Box::new(p), ends))
            .map_err(|_| anyhow::anyhow!("the stack's helper thread is gone"))?;
        self.spares.push(pipes);
        Ok(())
    }

    /// The helper thread (made at the first use).
    pub(super) fn helper(&mut self) -> anyhow::Result<&mut Starter> {
        if self.starter.is_none() {
            self.starter = Some(Starter::new().context("starting the stack's helper thread")?);
        }
        Ok(self.starter.as_mut().expect("made above"))
    }

    /// Takes in what the helper thread did (spares started, orphans ended); with
    /// `wait`, everything handed to it (up to [`GRACE`]).
    pub(super) fn collect_started_spares(&mut self, wait: bool) {
        let before = edrm_os::alloc::allocations();
        self.take_in_started_spares(wait);
        self.arrival_allocations += edrm_os::alloc::allocations() - before;
    }

    /// [`Self::collect_started_spares`]'s work.
    pub(super) fn take_in_started_spares(&mut self, wait: bool) {
        let until = Instant::now() + GRACE;
        loop {
            let Some(st) = &mut self.starter else { return };
            if st.scans == 0 && !self.spares.iter().any(|sp| sp.starting) {
                return;
            }
            let got = if wait {
                st.back
                    .recv_timeout(until.saturating_duration_since(Instant::now()))
                    .ok()
            } else {
                st.back.try_recv().ok()
            };
            let (p, child) = match got {
                None => return,
                Some(Done::Orphans(n)) => {
                    st.scans -= 1;
                    self.orphans_killed += n;
                    continue;
                }
                Some(Done::Started(p, child)) => (*p, child),
            };
            let name = p.info.name.clone();
            let result = self.started(p, child);
            if let Some(sp) = self.spares.iter_mut().find(|sp| sp.name == name) {
                sp.starting = false;
                if let Err(e) = result {
                    sp.failed = Some(format!("{e:#}"));
                }
            }
        }
    }

    /// Whether spare `name` is started and said it is ready (a non-blocking read until
    /// it has), or could not start.
    pub fn spare_ready(&mut self, name: &str) -> supervision::roles::SpareState {
        use supervision::roles::SpareState;
        self.collect_started_spares(false);
        let Some(sp) = self.spares.iter_mut().find(|s| s.name == name) else {
            return SpareState::Failed("it is gone".into());
        };
        if let Some(why) = &sp.failed {
            return SpareState::Failed(why.clone());
        }
        if sp.starting {
            return SpareState::Starting;
        }
        if let Some(fd) = &sp.ready {
            let mut b = [0u8; 1];
            // Non-blocking: nothing there yet is an error (EAGAIN), not a wait.
            let n = rustix::io::read(fd, &mut b);
            if n == Ok(1) {
                // The descriptor stays: a recycled spare says it again.
                sp.is_ready = true;
            } else if n == Ok(0) {
                // Closed without the byte: it failed before its ports were open (its exit
                // is reaped as a spare's).
                sp.ready = None;
            }
        }
        if sp.is_ready {
            SpareState::Ready
        } else {
            SpareState::Starting
        }
    }

    /// Hands spare `spare` its assignment `line` and renames it `name` (its entry and
    /// its log file `log`, which it keeps writing). An error if it is no spare or the
    /// write failed (it is then told nothing and stays unassigned).
    pub fn assign_spare(
        &mut self,
        spare: &str,
        name: &str,
        line: &str,
        log: (&Path, &Path),
    ) -> anyhow::Result<()> {
        let i = self
            .spares
            .iter()
            .position(|s| s.name == spare)
            .with_context(|| format!("{spare} is not a waiting spare"))?;
        // The line is shorter than PIPE_BUF, so the write is whole or nothing, and
        // the descriptor never blocks.
        match rustix::io::write(&self.spares[i].assign, line.as_bytes()) {
            Ok(n) if n == line.len() => {}
            Ok(n) => anyhow::bail!(
                "telling spare {spare} its assignment: {n} of {} bytes written",
                line.len()
            ),
            Err(e) => anyhow::bail!(
                "telling spare {spare} its assignment: {}",
                std::io::Error::from(e)
            ),
        }
        let mut pipes = self.spares.remove(i);
        pipes.name = name.to_string();
        pipes.is_ready = false;
        self.assigned.push(pipes);
        if let Some((info, _)) = self.procs.iter_mut().find(|(i, _)| i.name == spare) {
            info.name = name.to_string();
        }
        if let Err(e) = std::fs::rename(log.0, log.1) {
            edrm_os::alarm!("supervisor: {name}'s log stays {} ({e})", log.0.display());
        }
        Ok(())
    }

    /// Retires `name`, a controller that came from a spare, back into a spare named
    /// `spare` ([`edrm_os::signals::RETIRE_SIGNAL`]): its process, node and ports
    /// stay; it says it is ready again once it has left the loop. Its log file gets the
    /// spare's name too (`log`: the controller's, the spare's; one file holds every life
    /// of the process). An error if `name` is no assigned spare or is gone: the caller
    /// ends it as any other.
    pub fn recycle_spare(
        &mut self,
        name: &str,
        spare: &str,
        log: (&Path, &Path),
    ) -> anyhow::Result<()> {
        let i = self
            .assigned
            .iter()
            .position(|s| s.name == name)
            .with_context(|| format!("{name} did not come from a spare"))?;
        let (info, child) = self
            .procs
            .iter_mut()
            .find(|(i, _)| i.name == name)
            .with_context(|| format!("{name} is gone"))?;
        if !matches!(child.try_wait(), Ok(None)) {
            anyhow::bail!("{name} has exited");
        }
        edrm_os::signals::send(
            edrm_os::signals::Target::Process(info.pid),
            edrm_os::signals::RETIRE_SIGNAL,
        )
        .with_context(|| format!("retiring {name}"))?;
        info.name = spare.to_string();
        let mut pipes = self.assigned.remove(i);
        pipes.name = spare.to_string();
        pipes.is_ready = false;
        self.spares.push(pipes);
        if let Err(e) = std::fs::hard_link(log.0, log.1) {
            edrm_os::alarm!(
                "supervisor: spare {spare}'s log stays {} ({e})",
                log.0.display()
            );
        }
        Ok(())
    }

    /// Closes every waiting spare's pipe (once those still starting have started):
    /// they exit 0, unused.
    pub fn release_spares(&mut self) {
        self.collect_started_spares(true);
        self.spares.clear();
        self.assigned.clear();
    }
}
