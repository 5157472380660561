//! Signals and exits: terminating and killing children, reaping them, waiting for
//! them, and the end of a run (every child stopped, orphans killed).

use super::*;

impl Children {
    /// Sends SIGTERM to child `name`'s process group (if it runs); it is reaped later by
    /// [`Self::reap`].
    pub fn terminate(&mut self, name: &str) {
        self.signal_running(name, libc::SIGTERM);
    }

    /// Sends SIGKILL to child `name`'s whole process group (a process that hangs or was
    /// stopped cannot ignore it); it is reaped later by [`Self::reap`].
    pub fn kill(&mut self, name: &str) {
        self.signal_running(name, libc::SIGKILL);
    }

    pub(super) fn signal_running(&mut self, name: &str, sig: libc::c_int) {
        for pid in self.running_pids(name) {
            signal_group(pid, sig);
        }
    }

    /// The pids of the children called `name` that have not exited.
    pub(super) fn running_pids<'a>(&'a mut self, name: &'a str) -> impl Iterator<Item = u32> + 'a {
        self.procs.iter_mut().filter_map(move |(info, child)| {
            (info.name == name && matches!(child.try_wait(), Ok(None))).then_some(info.pid)
        })
    }

    /// Every child that has exited since the last call, removed from the list
    /// (non-blocking).
    pub fn reap(&mut self) -> Vec<Exit> {
        let mut gone = Vec::new();
        let mut cgroups = Vec::new();
        self.procs
            .retain_mut(|(info, child)| match child.try_wait() {
                Ok(Some(status)) => {
                    // End what it left running in its group (forked helpers, hogs).
                    signal_group(info.pid, libc::SIGKILL);
                    gone.push(Exit {
                        name: info.name.clone(),
                        pid: info.pid,
                        status,
                    });
                    cgroups.push(info.spawned_as.clone());
                    false
                }
                _ => true,
            });
        for name in &cgroups {
            // And in its cgroup: also what left the group (setsid).
            self.uncontain(name);
        }
        // A spare gone (before its assignment or after): its pipes go too.
        self.spares
            .retain(|sp| !gone.iter().any(|e| e.name == sp.name));
        self.assigned
            .retain(|sp| !gone.iter().any(|e| e.name == sp.name));
        for e in &gone {
            forget_child(e.pid);
        }
        if !gone.is_empty() {
            // Off this (the loop's) thread; where there is no helper, here.
            let beside = self.adopted.clone();
            let handed = self.helper().ok().is_some_and(|h| {
                let ok = h.to.send(Job::Orphans(beside.clone())).is_ok();
                h.scans += usize::from(ok);
                ok
            });
            if !handed {
                self.orphans_killed += kill_orphans_now(&beside);
            }
        }
        self.collect_started_spares(false);
        gone
    }

    /// The first child that has exited, if any (non-blocking).
    pub fn exited(&mut self) -> Option<Exit> {
        for (info, child) in &mut self.procs {
            if let Ok(Some(status)) = child.try_wait() {
                return Some(Exit {
                    name: info.name.clone(),
                    pid: info.pid,
                    status,
                });
            }
        }
        None
    }

    /// Waits up to `timeout` for child `name` to exit by itself (removing it from the
    /// list); none if it still runs (or never did).
    pub fn wait_for(&mut self, name: &str, timeout: Duration) -> Option<Exit> {
        let until = Instant::now() + timeout;
        let i = self.procs.iter().position(|(info, _)| info.name == name)?;
        loop {
            if let Ok(Some(status)) = self.procs[i].1.try_wait() {
                let (info, _) = self.procs.remove(i);
                signal_group(info.pid, libc::SIGKILL);
                return Some(Exit {
                    name: info.name,
                    pid: info.pid,
                    status,
                });
            }
            if Instant::now() >= until {
                return None;
            }
            std::thread::sleep(Duration::from_millis(5));
        }
    }

    /// Waits up to `timeout` for every child to exit by itself; returns those that
    /// exited unsuccessfully, then stops (SIGTERM, SIGKILL) whatever is still running.
    pub fn finish(&mut self, timeout: Duration) -> Vec<Exit> {
        self.release_spares();
        let until = Instant::now() + timeout;
        let mut failed = Vec::new();
        for (info, child) in &mut self.procs {
            loop {
                match child.try_wait() {
                    Ok(Some(status)) => {
                        if !status.success() {
                            failed.push(Exit {
                                name: info.name.clone(),
                                pid: info.pid,
                                status,
                            });
                        }
                        break;
                    }
                    Ok(None) if Instant::now() < until => {
                        std::thread::sleep(Duration::from_millis(5))
                    }
                    _ => break,
                }
            }
        }
        self.stop_all();
        failed
    }

    /// SIGTERM to every child still running, SIGKILL to those that outlive the grace
    /// period; reaps them all.
    pub fn stop_all(&mut self) {
        self.release_spares();
        for (_, child) in &mut self.procs {
            if let Ok(None) = child.try_wait() {
                signal_group(child.id(), libc::SIGTERM);
            }
        }
        let until = Instant::now() + GRACE;
        for (info, child) in &mut self.procs {
            loop {
                match child.try_wait() {
                    Ok(Some(_)) | Err(_) => break,
                    Ok(None) if Instant::now() < until => {
                        std::thread::sleep(Duration::from_millis(5))
                    }
                    Ok(None) => {
                        edrm_os::alarm!(
                            "supervisor: {} (pid {}) ignored SIGTERM for {GRACE:?}; killing it",
                            info.name,
                            info.pid
                        );
                        let _ = child.kill();
                        let _ = child.wait();
                        break;
                    }
                }
            }
        }
        // Whatever they left running: first in their cgroups (killed and counted there,
        // `killed_leftovers`), then in their process groups (a run without cgroups).
        // In that order: a process group's SIGKILL first made the count a race with the
        // killed process's exit (a hog throttled by its quota could not exit until the
        // next quota period and was counted; one that could, was not).
        let names: Vec<String> = self
            .procs
            .iter()
            .map(|(i, _)| i.spawned_as.clone())
            .collect();
        for name in &names {
            self.uncontain(name);
        }
        for (info, _) in self.procs.drain(..) {
            signal_group(info.pid, libc::SIGKILL);
        }
        self.collect_started_spares(true);
        self.orphans_killed += kill_orphans_now(&self.adopted);
    }
}
