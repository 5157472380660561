//! Real-time set-up of a process from [`RtConfig`]: CPU pinning, SCHED_FIFO, `mlockall`,
//! timer slack. Each step the OS refuses becomes a one-line warning that says what was
//! refused and how to grant it; the run goes on.
//!
//! Core ids are built from the configuration (`CoreId { id }`), never from
//! `core_affinity::get_core_ids()`: that lists only the cores in the caller's current
//! mask, which children inherit, so a pinned launcher would make every child see one core.

use crate::config::RtConfig;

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

/// The core `role` is pinned to, if any.
pub fn core_of(rt: &RtConfig, role: Role) -> Option<usize> {
    match role {
        Role::Plant => rt.plant_cpu,
        Role::Supervisor => rt.supervisor_cpu,
        Role::Controller(j) => (!rt.controller_cpus.is_empty())
            .then(|| rt.controller_cpus[j % rt.controller_cpus.len()]),
    }
}

/// Applies the set-up to the calling process (thread); returns one warning per refusal.
pub fn apply(rt: &RtConfig, role: Role) -> Vec<String> {
    let mut warnings = Vec::new();
    if let Some(id) = core_of(rt, role) {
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
