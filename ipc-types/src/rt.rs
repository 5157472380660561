//! Real-time set-up of a process from [`RtConfig`]: CPU pinning, SCHED_FIFO, `mlockall`,
//! timer slack. Each step the OS refuses becomes a one-line warning that says what was
//! refused and how to grant it; the run goes on.
//!
//! Core ids are built from the configuration (`CoreId { id }`), never from
//! `core_affinity::get_core_ids()`: that lists only the cores in the caller's current
//! mask, which children inherit, so a pinned launcher would make every child see one core.

use crate::config::{Placement, RunConfig};

/// Which process is being set up.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Role {
    /// The plant
    Plant,
    /// The supervisor
    Supervisor,
    /// Controller of joint j (the centralised torque controller is joint 0)
    Controller(usize),
}

/// Cores the machine has (configured, whatever this process's mask).
pub fn configured_cores() -> usize {
    // SAFETY: sysconf has no memory effects.
    let n = unsafe { libc::sysconf(libc::_SC_NPROCESSORS_CONF) };
    if n > 0 {
        n as usize
    } else {
        1
    }
}

/// The core every process without an explicit one runs on under
/// [`Placement::OneCore`]: the machine's last.
pub fn chain_core() -> usize {
    configured_cores() - 1
}

/// The core `role` is pinned to, if any: its explicit core, else the chain core under
/// [`Placement::OneCore`].
pub fn core_of(cfg: &RunConfig, role: Role) -> Option<usize> {
    let rt = &cfg.rt;
    let explicit = match role {
        Role::Plant => rt.plant_cpu,
        Role::Supervisor => rt.supervisor_cpu,
        Role::Controller(j) => (!rt.controller_cpus.is_empty())
            .then(|| rt.controller_cpus[j % rt.controller_cpus.len()]),
    };
    explicit.or_else(|| (cfg.placement() == Placement::OneCore).then(chain_core))
}

/// The set of every core of the machine, to undo an inherited pinning with
/// [`set_affinity`].
pub fn all_cores() -> libc::cpu_set_t {
    let n = configured_cores().min(libc::CPU_SETSIZE as usize);
    // SAFETY: a zeroed cpu_set_t is a valid empty set; CPU_SET writes inside it.
    unsafe {
        let mut set: libc::cpu_set_t = std::mem::zeroed();
        for c in 0..n {
            libc::CPU_SET(c, &mut set);
        }
        set
    }
}

/// Sets the calling thread's CPU mask to `set`; false if the kernel refused.
pub fn set_affinity(set: &libc::cpu_set_t) -> bool {
    // SAFETY: a valid cpu_set_t of the size passed.
    unsafe { libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), set) == 0 }
}

/// For a process that [`apply`] will pin once its loop starts: lets it run on every core
/// until then. A child inherits the supervisor's mask, and the supervisor may be pinned
/// to the loop's core; the child's start-up (creating its node, cleaning up dead ones,
/// connecting) would then take that core from the running loop (measured: hot swaps
/// every 250 ms raised the miss fraction from 0.1 % to 1.3–1.6 %). A process that will
/// not be pinned keeps the mask it was given (a user's `taskset`, say).
pub fn start_unpinned(cfg: &RunConfig, role: Role) {
    if core_of(cfg, role).is_some() {
        set_affinity(&all_cores());
    }
}

/// Applies the set-up of `cfg.rt` to the calling process (thread); returns one warning
/// per refusal.
pub fn apply(cfg: &RunConfig, role: Role) -> Vec<String> {
    let rt = &cfg.rt;
    let mut warnings = Vec::new();
    if let Some(id) = core_of(cfg, role) {
        if !core_affinity::set_for_current(core_affinity::CoreId { id }) {
            warnings.push(format!(
                "could not pin to core {id} (sched_setaffinity refused): check that the core exists and is in this container's cpuset"
            ));
        }
    }
    if rt.timer_slack_ns > 0 && !crate::clock::set_timer_slack_ns(rt.timer_slack_ns) {
        warnings.push(format!(
            "could not set the timer slack to {} ns (prctl refused)",
            rt.timer_slack_ns
        ));
    }
    if rt.mlockall {
        // SAFETY: mlockall takes flags only.
        if unsafe { libc::mlockall(libc::MCL_CURRENT | libc::MCL_FUTURE) } != 0 {
            warnings.push(format!(
                "mlockall refused ({}): run as root, or raise the memlock limit (`ulimit -l unlimited`, or LimitMEMLOCK in a systemd unit)",
                std::io::Error::last_os_error()
            ));
        }
    }
    if let Some(p) = rt.fifo_priority {
        let param = libc::sched_param {
            sched_priority: p as libc::c_int,
        };
        // SAFETY: a valid sched_param for pid 0 (this thread).
        if unsafe { libc::sched_setscheduler(0, libc::SCHED_FIFO, &param) } != 0 {
            warnings.push(format!(
                "SCHED_FIFO priority {p} refused ({}): run as root, or grant it (`ulimit -r {p}`, CAP_SYS_NICE, or rtprio in /etc/security/limits.conf)",
                std::io::Error::last_os_error()
            ));
        }
    }
    warnings
}
