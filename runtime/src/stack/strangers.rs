//! Processes that hold ports on the run's command service but are not this stack's:
//! found by the pid iceoryx2 records for every port's node, named (pid and command) in an
//! event the moment they appear, counted in `counters.json` and the verdict.
//!
//! iceoryx2 0.10 has no access control between processes of one user: such a process can
//! open ports until the service's slots are full (the run's own controllers take theirs
//! at the start; a later swap may then find none, and its answer names the holders), and
//! it can read every command. It cannot move a joint (every command is authenticated,
//! [`super::gate`]); keeping it out altogether takes another user (RELIABILITY.md).

use iceoryx2::prelude::*;
use ipc_types::services::{self, PubSub};
use serde::Serialize;
use wire::messages::JointCommand;

/// A foreign process seen on the command service.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct Stranger {
    /// Its process id
    pub pid: u32,
    /// Its command name (`/proc/PID/comm`), if it could be read
    pub command: String,
    /// `publisher`, `subscriber` or both
    pub ports: String,
    /// The state open when it was first seen
    pub first_seen_state: u64,
}

impl Stranger {
    /// `pid 1234 (rogue)`.
    pub fn describe(&self) -> String {
        format!("pid {} ({})", self.pid, self.command)
    }
}

/// The strangers of one run.
#[derive(Debug, Default)]
pub struct Strangers {
    /// Port count at the last scan (a scan runs only when it changes)
    last_ports: usize,
    /// Heap allocations inside iceoryx2's port listing (not the loop's own code)
    pub listing_allocations: u64,
    /// Every stranger seen, in order
    pub seen: Vec<Stranger>,
}

/// Ports a scan can look at: every slot of the command service.
const SLOTS: usize = 2 * services::MAX_COMMAND_PUBLISHERS + 2;

/// Pids found by a scan, in a fixed array (a scan allocates nothing unless it finds a
/// stranger: it runs in the loop's thread).
struct Pids {
    pid: [u32; SLOTS],
    len: usize,
}

impl Pids {
    fn push(&mut self, pid: Option<u32>) {
        if let Some(p) = pid {
            if self.len < SLOTS {
                self.pid[self.len] = p;
                self.len += 1;
            }
        }
    }

    fn as_slice(&self) -> &[u32] {
        &self.pid[..self.len]
    }
}

/// The pids of the live processes holding publishers and subscribers on `svc`.
fn port_pids(svc: &PubSub<JointCommand>) -> (Pids, Pids) {
    let empty = || Pids {
        pid: [0; SLOTS],
        len: 0,
    };
    let (mut pubs, mut subs) = (empty(), empty());
    let pid = |n: &iceoryx2::identifiers::UniqueNodeId| {
        n.pid::<services::Svc>()
            .ok()
            .map(|p| p.value() as u32)
            .filter(|&p| p > 0 && alive(p))
    };
    svc.dynamic_config().list_publishers(|p| {
        pubs.push(pid(&p.node_id));
        CallbackProgression::Continue
    });
    svc.dynamic_config().list_subscribers(|s| {
        subs.push(pid(&s.node_id));
        CallbackProgression::Continue
    });
    (pubs, subs)
}

/// Whether process `pid` exists (a dead node's ports stay listed until it is cleaned up).
fn alive(pid: u32) -> bool {
    edrm_os::signals::exists(pid)
}

/// Whether `pid` is `root` or one of its descendants (a controller started through a
/// wrapper that forks is still the stack's).
fn descends_from(mut pid: u32, root: u32) -> bool {
    for _ in 0..64 {
        if pid == root {
            return true;
        }
        match super::children::proc_stat(pid).map(|s| s.ppid) {
            Some(p) if p > 1 => pid = p,
            _ => return false,
        }
    }
    false
}

impl Strangers {
    /// Looks for new strangers when the number of ports on `svc` changed: processes
    /// holding ports that do not descend from this supervisor. Returns the ones seen for
    /// the first time.
    pub fn scan(&mut self, svc: &PubSub<JointCommand>, seq: u64) -> Vec<Stranger> {
        let me = std::process::id();
        let dc = svc.dynamic_config();
        let ports = dc.number_of_publishers() + dc.number_of_subscribers();
        if ports == self.last_ports {
            return Vec::new();
        }
        self.last_ports = ports;
        // iceoryx2 0.10 allocates the snapshot of each port list it walks (two `Vec`s):
        // counted apart, as its loans are (`services::send`).
        let before = edrm_os::alloc::allocations();
        let (pubs, subs) = port_pids(svc);
        self.listing_allocations += edrm_os::alloc::allocations() - before;
        let mut new: Vec<Stranger> = Vec::new(); // allocates only once one is pushed
        for (pids, kind) in [(pubs, "publisher"), (subs, "subscriber")] {
            for &pid in pids.as_slice() {
                if descends_from(pid, me) {
                    continue;
                }
                if let Some(s) = self
                    .seen
                    .iter_mut()
                    .chain(new.iter_mut())
                    .find(|s| s.pid == pid)
                {
                    if !s.ports.contains(kind) {
                        s.ports = format!("{} and {kind}", s.ports);
                    }
                    continue;
                }
                new.push(Stranger {
                    pid,
                    command: std::fs::read_to_string(format!("/proc/{pid}/comm"))
                        .map(|c| c.trim().to_string())
                        .unwrap_or_else(|_| "?".into()),
                    ports: kind.to_string(),
                    first_seen_state: seq,
                });
            }
        }
        self.seen.extend(new.iter().cloned());
        new
    }

    /// Strangers that opened publishers (could send commands, and take slots).
    pub fn publishers(&self) -> usize {
        self.seen
            .iter()
            .filter(|s| s.ports.contains("publisher"))
            .count()
    }

    /// Every stranger seen, described, for an answer or an event.
    pub fn describe(&self) -> String {
        self.seen
            .iter()
            .map(Stranger::describe)
            .collect::<Vec<_>>()
            .join(", ")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_process_tree_is_read_from_proc() {
        let me = std::process::id();
        assert!(descends_from(me, me));
        let mut child = std::process::Command::new("sleep")
            .arg("5")
            .spawn()
            .unwrap();
        assert_eq!(
            super::super::children::proc_stat(child.id()).map(|s| s.ppid),
            Some(me)
        );
        assert!(descends_from(child.id(), me));
        assert!(!descends_from(me, child.id()));
        let _ = child.kill();
        let _ = child.wait();
    }
}
