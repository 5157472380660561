//! The control requests in progress (`supervisor swap`, `supervisor swap --prepare`)
//! and when each is answered: a swap when its new controller is in charge, refused,
//! gone before it was ready, or after [`SWAP_TIMEOUT`] (then its shadow is abandoned);
//! a prepare when its spares are ready, cannot start, or after the same time. Pure: the
//! times are the shell's, in ns; the shell words each [`Answer`] (it adds what only it
//! can read, a log's last line).

use crate::roles::records::SwapRecord;
use crate::roles::Roles;
use edrm_config::config::LawId;
use std::path::{Path, PathBuf};
use std::time::Duration;

/// How long a live swap, or a prepare, may take before it is given up.
pub const SWAP_TIMEOUT: Duration = Duration::from_secs(15);

/// A `supervisor swap` in progress: `id` names the request (the desk holds it).
#[derive(Debug, Clone)]
struct PendingSwap {
    id: u64,
    joint: usize,
    instance: u64,
    asked_ns: u64,
}

/// A `supervisor swap --prepare` in progress: `count` spares of `exe` running `law`.
#[derive(Debug, Clone)]
struct PendingPrepare {
    id: u64,
    exe: PathBuf,
    law: LawId,
    count: usize,
    asked_ns: u64,
}

/// How a swap request ended.
#[derive(Debug, Clone)]
pub enum SwapOutcome {
    /// Its new controller is in charge
    InCharge(Box<SwapRecord>),
    /// Its new controller failed its vetting
    Refused(String),
    /// Its new controller exited before it was ready
    ExitedBeforeReady,
    /// Not ready within [`SWAP_TIMEOUT`]: its shadow is to be abandoned
    TimedOut,
}

/// How a prepare ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PrepareOutcome {
    /// The spares asked for are ready
    Ready,
    /// Some could not start: the run now keeps fewer
    CouldNotStart { wanted: usize },
    /// Not all ready within [`SWAP_TIMEOUT`]; the run keeps starting them
    TimedOut,
}

/// A request answered.
#[derive(Debug, Clone)]
pub enum Answer {
    /// Swap `id` of `joint` to new controller `instance`
    Swap {
        id: u64,
        joint: usize,
        instance: u64,
        outcome: SwapOutcome,
    },
    /// Prepare `id`: `ready` of `count` spares of `exe` (`law`) ready, `waited_ms`
    /// after the request
    Prepare {
        id: u64,
        exe: PathBuf,
        law: LawId,
        count: usize,
        ready: usize,
        waited_ms: f64,
        outcome: PrepareOutcome,
    },
}

/// The requests in progress.
#[derive(Debug, Default)]
pub struct Requests {
    swaps: Vec<PendingSwap>,
    prepares: Vec<PendingPrepare>,
}

impl Requests {
    /// Swap `id` started new controller `instance` on `joint` at `now_ns`.
    pub fn swap_started(&mut self, id: u64, joint: usize, instance: u64, now_ns: u64) {
        self.swaps.push(PendingSwap {
            id,
            joint,
            instance,
            asked_ns: now_ns,
        });
    }

    /// Prepare `id` asked for `count` spares of `exe` running `law` at `now_ns`.
    pub fn prepare_started(&mut self, id: u64, exe: &Path, law: &LawId, count: usize, now_ns: u64) {
        self.prepares.push(PendingPrepare {
            id,
            exe: exe.to_path_buf(),
            law: law.clone(),
            count,
            asked_ns: now_ns,
        });
    }

    /// Whether `joint` has a swap in progress.
    pub fn swap_pending(&self, joint: usize) -> bool {
        self.swaps.iter().any(|p| p.joint == joint)
    }

    /// Whether a prepare of `exe` is in progress.
    pub fn prepare_pending(&self, exe: &Path) -> bool {
        self.prepares.iter().any(|p| p.exe == exe)
    }

    /// Forgets every request (the run ends; the desk answers what is left).
    pub fn clear(&mut self) {
        self.swaps.clear();
        self.prepares.clear();
    }

    /// The requests that ended by `now_ns`, judged by the roles, in the order asked
    /// (prepares first); they are forgotten.
    pub fn answered(&mut self, roles: &Roles, now_ns: u64) -> Vec<Answer> {
        let mut out = Vec::new();
        let waited = |asked_ns: u64| Duration::from_nanos(now_ns.saturating_sub(asked_ns));
        self.prepares.retain(|p| {
            let (ready, wanted) = (roles.ready_spares_of(&p.exe), roles.wanted_of(Some(&p.exe)));
            let outcome = if ready >= p.count {
                PrepareOutcome::Ready
            } else if wanted < p.count {
                PrepareOutcome::CouldNotStart { wanted }
            } else if waited(p.asked_ns) > SWAP_TIMEOUT {
                PrepareOutcome::TimedOut
            } else {
                return true;
            };
            out.push(Answer::Prepare {
                id: p.id,
                exe: p.exe.clone(),
                law: p.law.clone(),
                count: p.count,
                ready,
                waited_ms: waited(p.asked_ns).as_secs_f64() * 1e3,
                outcome,
            });
            false
        });
        self.swaps
            .retain(|p| match swap_outcome(roles, p, waited(p.asked_ns)) {
                Some(outcome) => {
                    out.push(Answer::Swap {
                        id: p.id,
                        joint: p.joint,
                        instance: p.instance,
                        outcome,
                    });
                    false
                }
                None => true,
            });
        out
    }
}

/// How swap `p` ended, `waited` after it was asked, if it did.
fn swap_outcome(roles: &Roles, p: &PendingSwap, waited: Duration) -> Option<SwapOutcome> {
    let c = &roles.counters;
    if let Some(rec) = c.swaps.iter().find(|s| s.to_instance == p.instance) {
        Some(SwapOutcome::InCharge(Box::new(rec.clone())))
    } else if let Some(r) = c.refused_swaps.iter().find(|r| r.instance == p.instance) {
        Some(SwapOutcome::Refused(r.why.clone()))
    } else if roles.shadow_id(p.joint) != p.instance {
        Some(SwapOutcome::ExitedBeforeReady)
    } else if waited > SWAP_TIMEOUT {
        Some(SwapOutcome::TimedOut)
    } else {
        None
    }
}
