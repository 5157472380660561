//! Real-time set-up of a process from [`RtConfig`]: CPU pinning, SCHED_FIFO, `mlockall`,
//! timer slack. Each step the OS refuses becomes a one-line warning that says what was
//! refused and how to grant it; the run goes on.
//!
//! Core ids are built from the configuration (`CoreId { id }`), never from
//! `core_affinity::get_core_ids()`: that lists only the cores in the caller's current
//! mask, which children inherit, so a pinned launcher would make every child see one core.

use edrm_config::config::{ConfigError, Placement, RunConfig};
use rustix::process::{CpuSet, Resource, Rlimit};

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
    // What glibc's `sysconf(_SC_NPROCESSORS_CONF)` counts: the cpuN entries of sysfs.
    let counted = std::fs::read_dir("/sys/devices/system/cpu").map_or(0, |dir| {
        dir.flatten()
            .filter(|e| {
                let name = e.file_name();
                let name = name.to_string_lossy();
                name.strip_prefix("cpu")
                    .is_some_and(|n| !n.is_empty() && n.bytes().all(|b| b.is_ascii_digit()))
            })
            .count()
    });
    if counted > 0 {
        counted
    } else {
        std::thread::available_parallelism().map_or(1, |n| n.get())
    }
}

/// The scheduling policy of process `pid`'s main thread (`SCHED_*`): field 41 of
/// `/proc/PID/stat`, what `sched_getscheduler` returns.
fn policy_of(pid: libc::pid_t) -> std::io::Result<libc::c_int> {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat"))?;
    // The command name (field 2) is in parentheses and may hold spaces: count after it.
    let after = stat.rfind(')').map_or("", |i| &stat[i + 1..]);
    after
        .split_whitespace()
        .nth(41 - 3)
        .and_then(|f| f.parse().ok())
        .ok_or_else(|| {
            std::io::Error::new(
                std::io::ErrorKind::InvalidData,
                format!("/proc/{pid}/stat has no policy field"),
            )
        })
}

/// `sched_setscheduler(pid, policy, priority)` (pid 0: the calling thread); rustix has
/// no call for it. The one place this crate sets a scheduling class.
fn sched_set(pid: libc::pid_t, policy: libc::c_int, priority: libc::c_int) -> std::io::Result<()> {
    let param = libc::sched_param {
        sched_priority: priority,
    };
    // SAFETY: a valid sched_param that outlives the call; sched_setscheduler reads it
    // and touches no other memory of this process.
    if unsafe { libc::sched_setscheduler(pid, policy, &param) } != 0 {
        return Err(std::io::Error::last_os_error());
    }
    Ok(())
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
    explicit.or_else(|| match cfg.placement() {
        Placement::OneCore => Some(chain_core()),
        Placement::Split => Some(match role {
            // Every other controller beside the plant: while the controllers compute,
            // the plant and the supervisor sleep, so their core is free.
            Role::Controller(j) if j % 2 == 1 => chain_core(),
            Role::Controller(_) => chain_core().saturating_sub(1),
            Role::Plant | Role::Supervisor => chain_core(),
        }),
        Placement::Auto | Placement::Os => None,
    })
}

/// The checks of a configuration that ask this machine (the pure ones are
/// [`edrm_config::config::CHECKS`]): every explicit core id exists here, and a realtime run
/// that busy-polls has a core for each of its polling processes.
pub fn check_host(cfg: &RunConfig) -> Result<(), ConfigError> {
    check_cores(cfg)?;
    check_poll_cores(cfg, usable_cores())?;
    check_privileges(cfg)?;
    crate::idle::check(cfg)
}

/// The directory iceoryx2 keeps a run's shared-memory segments in.
pub const SHM_DIR: &str = "/dev/shm";

/// `--rt-priority` and `--mlockall` need their permission: without it a run is refused
/// before anything starts, naming what is missing and how to grant it (not a warning
/// per process and a run at the wrong priority). Root has both; a user needs
/// CAP_SYS_NICE or an RLIMIT_RTPRIO of at least the plant's priority, and CAP_IPC_LOCK
/// or an unlimited RLIMIT_MEMLOCK.
pub fn check_privileges(cfg: &RunConfig) -> Result<(), ConfigError> {
    use crate::host;
    if host::is_root() {
        return Ok(());
    }
    let soft = |r| host::rlimit(r).0;
    if let Some(base) = cfg.rt.fifo_priority {
        let need = priority_of(base, Role::Plant);
        let rtprio = soft(host::RLIMIT_RTPRIO);
        if !fifo_permitted(need) {
            let has = rtprio.map_or("unlimited".into(), |v| v.to_string());
            return Err(edrm_config::config::out_of_range(
                "rt.fifo_priority",
                base,
                format!("SCHED_FIFO priority {need} (the plant's: the rest run at {base}) needs CAP_SYS_NICE or an RLIMIT_RTPRIO of at least {need}, and this process has neither (RLIMIT_RTPRIO {has}). Grant one: `ulimit -r {need}` in the shell that starts the stack, `@group - rtprio {need}` in /etc/security/limits.conf, LimitRTPRIO={need} or AmbientCapabilities=CAP_SYS_NICE in a systemd unit (deploy/edrm-stack.service), or run without --rt-priority"),
            ));
        }
    }
    if cfg.rt.mlockall {
        let memlock = soft(host::RLIMIT_MEMLOCK);
        if !(host::has_cap(host::CAP_IPC_LOCK) || memlock.is_none()) {
            let has = memlock.map_or("unlimited".into(), |v| format!("{v} bytes"));
            return Err(edrm_config::config::out_of_range(
                "rt.mlockall",
                true,
                format!("locking every process's memory needs CAP_IPC_LOCK or an unlimited RLIMIT_MEMLOCK, and this process has neither (RLIMIT_MEMLOCK {has}). Grant one: `ulimit -l unlimited`, `@group - memlock unlimited` in /etc/security/limits.conf, LimitMEMLOCK=infinity or AmbientCapabilities=CAP_IPC_LOCK in a systemd unit (deploy/edrm-stack.service), or run without --mlockall"),
            ));
        }
    }
    Ok(())
}

/// Whether this process may put itself under SCHED_FIFO at `priority`: root, CAP_SYS_NICE
/// or an RLIMIT_RTPRIO of at least `priority`.
pub fn fifo_permitted(priority: u8) -> bool {
    use crate::host;
    let by_limit = host::rlimit(host::RLIMIT_RTPRIO)
        .0
        .is_none_or(|v| v >= priority as u64);
    host::is_root() || host::has_cap(host::CAP_SYS_NICE) || by_limit
}

/// Resolves the run's `rt.scheduler` on this machine ([`RunConfig::resolve_scheduler`]
/// given [`fifo_permitted`] at the plant's priority): what was chosen, and why.
pub fn resolve_scheduler(cfg: &mut RunConfig) -> edrm_config::config::LaunchChoice {
    let base = cfg
        .rt
        .fifo_priority
        .unwrap_or(edrm_config::config::defaults::FIFO_PRIORITY);
    cfg.resolve_scheduler(fifo_permitted(priority_of(base, Role::Plant)))
}

/// The chain's scheduling class in a few words, for the closing line and `status`:
/// "SCHED_FIFO 50 (plant 51)" or "SCHED_OTHER nice -10".
pub fn scheduler_words(cfg: &RunConfig) -> String {
    match cfg.rt.fifo_priority {
        Some(p) => format!("SCHED_FIFO {p} (plant {})", priority_of(p, Role::Plant)),
        None => format!("SCHED_OTHER nice {}", cfg.rt.nice),
    }
}

/// The cores this process may run on (its CPU mask; every configured core if the
/// kernel does not say).
pub fn usable_cores() -> usize {
    current_set().map_or(configured_cores(), |s| cores_in(&s).count())
}

/// `--wake poll` in realtime: every process of the chain (plant, supervisor, each
/// controller and standby) spins on a core of its own; with fewer cores than that they
/// take turns by the scheduler's slices (milliseconds) and nearly every period misses
/// (measured here: 2 CPUs, 4 processes, 98 % of 1 kHz periods missed).
pub fn check_poll_cores(cfg: &RunConfig, cpus: usize) -> Result<(), ConfigError> {
    if cfg.wake != edrm_config::config::WakeMode::Poll
        || cfg.mode != edrm_config::config::ClockMode::Realtime
    {
        return Ok(());
    }
    let per_joint = 1 + cfg.failover.standby as usize;
    let procs = 2 + per_joint * cfg.joints.len();
    if cpus < procs {
        return Err(edrm_config::config::out_of_range(
            "wake",
            "poll",
            format!(
                "busy polling gives each of the run's {procs} processes (plant, supervisor, {} controller(s)) a core of its own, and this stack may use {cpus}: nearly every period would miss. Use --wake blocking or spin here, or poll on a machine with {procs} or more cores",
                per_joint * cfg.joints.len()
            ),
        ));
    }
    Ok(())
}

/// Every explicit core id exists on this machine.
fn check_cores(cfg: &RunConfig) -> Result<(), ConfigError> {
    let cores = configured_cores();
    let cpus = cfg
        .rt
        .plant_cpu
        .iter()
        .chain(cfg.rt.supervisor_cpu.iter())
        .chain(cfg.rt.controller_cpus.iter());
    for &c in cpus {
        if c >= cores {
            return Err(edrm_config::config::out_of_range(
                "cpu",
                c,
                format!("core ids run from 0 to {} on this machine", cores - 1),
            ));
        }
    }
    Ok(())
}

/// The environment variable through which the supervisor hands its children the cores
/// it was given at launch (comma-separated ids).
pub const LAUNCH_CPUS_ENV: &str = "EDRM_LAUNCH_CPUS";

/// The calling thread's CPU mask, if the kernel gives it.
fn current_set() -> Option<CpuSet> {
    rustix::process::sched_getaffinity(None).ok()
}

/// The core ids in `set`, ascending.
fn cores_in(set: &CpuSet) -> impl Iterator<Item = usize> + '_ {
    let n = configured_cores().min(CpuSet::MAX_CPU);
    (0..n).filter(move |&c| set.is_set(c))
}

/// The calling thread's cores, as [`LAUNCH_CPUS_ENV`] carries them.
pub fn current_cpus() -> Option<String> {
    let set = current_set()?;
    let ids: Vec<String> = cores_in(&set).map(|c| c.to_string()).collect();
    (!ids.is_empty()).then(|| ids.join(","))
}

/// The calling thread's cores as a bit mask (bit c: core c; cores below 64).
pub fn current_cpu_mask() -> u64 {
    current_set().map_or(0, |set| {
        cores_in(&set)
            .filter(|&c| c < 64)
            .fold(0, |m, c| m | (1u64 << c))
    })
}

/// The launch cores handed down in [`LAUNCH_CPUS_ENV`], if any (and valid).
fn launch_cpus() -> Option<CpuSet> {
    let text = std::env::var(LAUNCH_CPUS_ENV).ok()?;
    let mut set = CpuSet::new();
    let n = configured_cores().min(CpuSet::MAX_CPU);
    let mut any = false;
    for id in text
        .split(',')
        .filter_map(|c| c.trim().parse::<usize>().ok())
    {
        if id < n {
            set.set(id);
            any = true;
        }
    }
    any.then_some(set)
}

/// For a process that watches a stack (`supervisor top`, `status`, `swap`): off the
/// core the stack's chain runs on by default ([`chain_core`]), at a lower priority (nice
/// 10), so that reading and drawing never compete with the plant's wake-up. Not the
/// idle class: a client in it starves on a busy host (a lockstep run takes every core
/// it can) and its request comes seconds late. What a burst of clients costs the loop
/// is their start-up on the chain's core, before this runs: the chain's own weight
/// (`rt.nice`) answers that (issue 36 #12).
pub fn as_viewer() {
    if let Some(set) = cores_except(chain_core()) {
        set_affinity(&set);
    }
    let _ = rustix::process::setpriority_process(None, 10);
}

/// For a thread of a benchmark that starts clients as a user's shell would (`status`,
/// `top`): every core, the normal class at nice 0, not the pinned (perhaps
/// real-time) class of the stack's process it lives in — its forks would otherwise
/// run on the chain's core and be charged to the clients.
pub fn as_user_shell() {
    // No core left out: every core.
    if let Some(set) = cores_except(usize::MAX) {
        set_affinity(&set);
    }
    set_policy(libc::SCHED_OTHER);
    set_nice(0);
}

/// Sets this process's nice value (−20 to 19); false if refused (raising the priority
/// back needs root or CAP_SYS_NICE).
pub fn set_nice(nice: i32) -> bool {
    rustix::process::setpriority_process(None, nice).is_ok()
}

/// For a helper thread of a real-time process (one that starts processes): the normal
/// scheduling class (a thread of a SCHED_FIFO process inherits FIFO, and so would the
/// children it starts), the lowest priority, and off the core the process is pinned to
/// (if pinned to one), for the rest of its life.
pub fn as_background_thread() {
    if can_leave_idle() && set_policy(libc::SCHED_IDLE) {
        std::mem::forget(OffCoreGuard::new());
    } else {
        as_helper_thread();
    }
}

/// For a helper thread of a real-time process that serves others (the supervisor's
/// control desk): the normal class at nice 19, off the core the process is pinned to.
/// Not the idle class: on a busy host (a lockstep run, a build) an idle-class thread
/// gets no CPU at all and its clients time out (measured: a `status` unanswered for
/// 2.6 s during the test suite); at nice 19 it gets a small share, and any thread of
/// the chain (FIFO, or the normal class at `rt.nice`) still runs first.
pub fn as_helper_thread() {
    set_policy(libc::SCHED_OTHER);
    set_nice(19);
    std::mem::forget(OffCoreGuard::new());
}

/// Puts the calling thread under `policy` (SCHED_OTHER, SCHED_IDLE: priority 0); false
/// if refused.
pub fn set_policy(policy: libc::c_int) -> bool {
    sched_set(0, policy, 0).is_ok()
}

/// Whether a thread put under SCHED_IDLE can come back to SCHED_OTHER at nice 0: root
/// can (an unprivileged one only within its RLIMIT_NICE, usually not at all). SCHED_IDLE
/// is what never delays the loop: any normal thread that wakes preempts an idle one at
/// once, where a nice-19 one may keep its core for a scheduler slice (milliseconds).
pub fn can_leave_idle() -> bool {
    crate::host::is_root()
}

/// For work that must never delay the loop and will not need the CPU back: a retired
/// controller's tear-down. SCHED_IDLE (always allowed: it only lowers the priority).
pub fn as_idle() {
    set_policy(libc::SCHED_IDLE);
}

/// Every core of the machine but `core`; none on a one-core machine.
fn cores_except(core: usize) -> Option<CpuSet> {
    let n = configured_cores().min(CpuSet::MAX_CPU);
    if n < 2 {
        return None;
    }
    let mut set = CpuSet::new();
    for c in (0..n).filter(|&c| c != core) {
        set.set(c);
    }
    Some(set)
}

/// Sets the calling thread's CPU mask to `set`; false if the kernel refused.
pub fn set_affinity(set: &CpuSet) -> bool {
    rustix::process::sched_setaffinity(None, set).is_ok()
}

/// For a process that [`apply`] pins to the loop's core: moves it off that core, for its
/// start-up (before [`apply`]) and its tear-down (after its loop). A child inherits the
/// supervisor's mask, and the supervisor may be pinned to the loop's core; the child's
/// start-up (creating its node, cleaning up dead ones,
/// connecting: milliseconds of CPU without a sleep) would then take that core from the
/// running loop. Measured: with swaps every 250 ms the miss fraction rose from 0.13 % to
/// 2.6 %, the plant running 1–2 ms late for a dozen periods at each swap. Widening the
/// mask is not enough (the kernel keeps a running task where it is); the mask excludes
/// the loop's core so the task moves at once. The same holds for a retired controller's
/// exit (dropping its ports and node). On a one-core machine nothing changes. A process
/// that will not be pinned keeps the mask it was given (a user's `taskset`).
pub fn off_loop_core(cfg: &RunConfig, role: Role) {
    // Split over two cores: off the plant's (the clock's), the one that must not wait.
    let role = if cfg.placement() == Placement::Split {
        Role::Plant
    } else {
        role
    };
    if let Some(set) = core_of(cfg, role).and_then(cores_except) {
        set_affinity(&set);
    }
}

/// While alive, moves the calling thread off the one core it is pinned to (if it is
/// pinned to exactly one core and the machine has others), and puts it back on drop.
/// The supervisor spawns processes under it: a child inherits the mask at `fork`/`exec`,
/// and its exec and start-up would otherwise run on the loop's core, delaying the plant
/// right after a swap request (measured: a miss at nearly every request).
pub struct OffCoreGuard {
    saved: Option<CpuSet>,
}

impl OffCoreGuard {
    /// Moves off the pinned core (no-op when not pinned to a single core).
    pub fn new() -> Self {
        let Some(cur) = current_set() else {
            return OffCoreGuard { saved: None };
        };
        if cur.count() != 1 {
            return OffCoreGuard { saved: None };
        }
        let pinned = cores_in(&cur).next();
        match pinned.and_then(cores_except) {
            Some(away) => {
                set_affinity(&away);
                OffCoreGuard { saved: Some(cur) }
            }
            None => OffCoreGuard { saved: None },
        }
    }
}

impl Default for OffCoreGuard {
    fn default() -> Self {
        Self::new()
    }
}

impl Drop for OffCoreGuard {
    fn drop(&mut self) {
        if let Some(s) = &self.saved {
            set_affinity(s);
        }
    }
}

/// The SCHED_FIFO priority of `role` when the run asks for `base`: the plant one above
/// the rest. The plant is the clock: at its deadline it must preempt whatever of the
/// chain still runs. Everything else shares `base`, so on one core a woken controller or
/// supervisor waits until the running process blocks (it is about to) instead of
/// preempting it, and the supervisor, queued behind both controllers, reads both
/// commands in one wake-up. Measured (BENCHMARKS.md, 4 alternated rounds of 10 s):
/// loop p50 / p99 median 48 / 166 µs plant-first, 51 / 179 µs all equal, 70 / 231 µs in
/// chain order (controllers > supervisor > plant), 72 / 199 µs without SCHED_FIFO.
pub fn priority_of(base: u8, role: Role) -> u8 {
    match role {
        Role::Plant => base.saturating_add(1).min(99),
        _ => base,
    }
}

/// Applies the set-up of `cfg.rt` to the calling process (thread); returns one warning
/// per refusal.
pub fn apply(cfg: &RunConfig, role: Role) -> Vec<String> {
    let mut warnings = apply_placement(cfg, role);
    if let Some(w) = apply_priority(cfg, role) {
        warnings.push(w);
    }
    warnings
}

/// [`apply`] but its priority: the core, timer slack and memory locking.
fn apply_placement(cfg: &RunConfig, role: Role) -> Vec<String> {
    let rt = &cfg.rt;
    let mut warnings = Vec::new();
    if let Some(id) = core_of(cfg, role) {
        if !core_affinity::set_for_current(core_affinity::CoreId { id }) {
            warnings.push(format!(
                "could not pin to core {id} (sched_setaffinity refused): check that the core exists and is in this container's cpuset"
            ));
        }
    } else if let Some(set) = launch_cpus() {
        // Not pinned: the cores the supervisor was given at launch (a user's taskset),
        // not whatever mask the supervisor had when it spawned this process later (a
        // pinned supervisor spawns from off its own core).
        set_affinity(&set);
    }
    if rt.timer_slack_ns > 0 && !crate::clock::set_timer_slack_ns(rt.timer_slack_ns) {
        warnings.push(format!(
            "could not set the timer slack to {} ns (prctl refused)",
            rt.timer_slack_ns
        ));
    }
    if let Some(w) = lock_memory(cfg) {
        warnings.push(w);
    }
    warnings
}

/// The priority part of [`apply`]: SCHED_FIFO at `role`'s priority when the run asks for
/// it, else nothing; a warning if refused.
fn apply_priority(cfg: &RunConfig, role: Role) -> Option<String> {
    let Some(base) = cfg.rt.fifo_priority else {
        // The chain's weight under the normal scheduler; refused, said once (by the
        // supervisor), and nice 0.
        if set_nice(cfg.rt.nice) || role != Role::Supervisor {
            return None;
        }
        return Some(format!(
            "nice {} refused: the chain runs at nice 0, where a process started on its core (a shell's, a burst of `status` clients) can delay the plant's wake-up by milliseconds; run as root, grant CAP_SYS_NICE or `ulimit -e {}`, or give --nice 0 to silence this",
            cfg.rt.nice,
            20 - cfg.rt.nice
        ));
    };
    let p = priority_of(base, role);
    if let Role::Controller(_) = role {
        bound_runaway();
    }
    set_fifo(p).err().map(|e| format!(
        "SCHED_FIFO priority {p} refused ({e}): run as root, or grant it (`ulimit -r {p}`, CAP_SYS_NICE, or rtprio in /etc/security/limits.conf)"
    ))
}

/// [`apply`] for a shadow (a swap's replacement warming up, a standby): placed like the
/// controller it may become, but at SCHED_IDLE, so that its answers, which no period
/// waits for, run in the loop core's idle time and never delay the chain. Measured in
/// `bench --swaps` (4 alternated runs of 31 swaps each way): misses in the period after
/// the request 1, 0, 2, 4 against 13, 16, 3, 8 with the shadow at the chain's priority.
/// Only where it can come back ([`can_leave_idle`]), and never in lockstep: there the
/// loop waits for every shadow's answer, so a shadow the idle class starves holds the
/// whole run (seen under a loaded test suite: a lockstep swap not vetted within 15 s,
/// its replacement never raised, since no state advanced). The second value says
/// whether it is quiet, and then [`leave_shadow`] must follow once the roster puts it
/// in charge.
pub fn apply_as_shadow(cfg: &RunConfig, role: Role) -> (Vec<String>, bool) {
    if !can_leave_idle() || cfg.mode == edrm_config::config::ClockMode::Lockstep {
        return (apply(cfg, role), false);
    }
    as_idle();
    (apply_placement(cfg, role), true)
}

/// Back from [`apply_as_shadow`]'s idle class to `role`'s own: SCHED_FIFO at its
/// priority when the run asks for it, else SCHED_OTHER at nice 0. A warning if refused.
pub fn leave_shadow(cfg: &RunConfig, role: Role) -> Option<String> {
    if cfg.rt.fifo_priority.is_some() {
        return apply_priority(cfg, role);
    }
    if set_policy(libc::SCHED_OTHER) && (set_nice(cfg.rt.nice) || set_nice(0)) {
        None
    } else {
        Some(
            "could not leave SCHED_IDLE for SCHED_OTHER at nice 0 (needs root or CAP_SYS_NICE)"
                .into(),
        )
    }
}

/// Raises process `pid` (its main thread: a controller's loop) from the idle class a
/// quiet shadow waits in ([`apply_as_shadow`]) to SCHED_OTHER at nice 0, from outside:
/// the supervisor does it for a replacement that a busy box leaves no idle time to warm
/// up in. Needs what [`can_leave_idle`] needs.
pub fn raise_from_idle(pid: u32) -> std::io::Result<()> {
    let pid = libc::pid_t::try_from(pid)
        .ok()
        .filter(|&p| p > 0)
        .ok_or_else(|| std::io::Error::from(std::io::ErrorKind::InvalidInput))?;
    sched_set(pid, libc::SCHED_OTHER, 0)?;
    let pid = rustix::process::Pid::from_raw(pid);
    rustix::process::setpriority_process(pid, 0).map_err(std::io::Error::from)
}

/// Lifts process `pid` (its main thread) to SCHED_OTHER at nice 0 if it runs quieter
/// than that (SCHED_IDLE, or the normal class at a positive nice); a thread in the
/// real-time class, or already at nice 0 or below, is left as it is. Whether it was
/// lifted. The supervisor does it for a controller in charge whose SDK does not set
/// its own class (Python's, C's): a spare started while the loop runs inherits the
/// starter thread's idle class (nice 19 without root) (measured: a Python law from such a spare, in charge beside
/// the next spare's interpreter start, missed 20 periods and was declared failed).
pub fn lift_if_quiet(pid: u32) -> std::io::Result<bool> {
    let pid = libc::pid_t::try_from(pid)
        .ok()
        .filter(|&p| p > 0)
        .ok_or_else(|| std::io::Error::from(std::io::ErrorKind::InvalidInput))?;
    let policy = policy_of(pid)? & !libc::SCHED_RESET_ON_FORK;
    if policy == libc::SCHED_FIFO || policy == libc::SCHED_RR {
        return Ok(false);
    }
    let nice = rustix::process::getpriority_process(rustix::process::Pid::from_raw(pid))?;
    if policy != libc::SCHED_IDLE && nice <= 0 {
        return Ok(false);
    }
    raise_from_idle(pid as u32).map(|()| true)
}

/// Whether this process locked its memory already ([`lock_memory`]).
static LOCKED: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);

/// Locks the process's memory (`mlockall`, current and future pages) when the run asks
/// for it, once: a warm spare does it at its start, off the loop's core, so that
/// [`apply`] at its adoption does not fault its pages in on that core. A warning if
/// refused.
pub fn lock_memory(cfg: &RunConfig) -> Option<String> {
    use std::sync::atomic::Ordering;
    if !cfg.rt.mlockall || LOCKED.load(Ordering::Relaxed) {
        return None;
    }
    use rustix::mm::MlockAllFlags;
    if let Err(e) = rustix::mm::mlockall(MlockAllFlags::CURRENT | MlockAllFlags::FUTURE) {
        return Some(format!(
            "mlockall refused ({}): run as root, or raise the memlock limit (`ulimit -l unlimited`, or LimitMEMLOCK in a systemd unit)",
            std::io::Error::from(e)
        ));
    }
    LOCKED.store(true, Ordering::Relaxed);
    None
}

/// Puts this thread under SCHED_FIFO at `priority` (1–99).
pub fn set_fifo(priority: u8) -> std::io::Result<()> {
    // With SCHED_RESET_ON_FORK: a process this one starts (a controller's helper, a
    // runaway `sh` loop) begins in the normal class, not at the chain's priority on the
    // chain's core, where it would hold the core from the supervisor.
    sched_set(
        0,
        libc::SCHED_FIFO | libc::SCHED_RESET_ON_FORK,
        priority as libc::c_int,
    )
}

/// CPU time a controller under SCHED_FIFO may run without blocking before the kernel
/// ends it [µs] (RLIMIT_RTTIME; SIGXCPU at this, SIGKILL at twice it). A controller
/// blocks every period after microseconds of work; one that spins (a law stuck in a
/// loop) would hold the chain's core from the supervisor, which runs at the same
/// priority, and from every other controller there. The plant, one above, keeps its
/// clock and its watchdog meanwhile; the supervisor sees the exit and fails over.
pub const RUNAWAY_RT_US: u64 = 20_000;

/// Puts [`RUNAWAY_RT_US`] on this process (best effort: lowering a limit is always
/// allowed).
fn bound_runaway() {
    let lim = Rlimit {
        current: Some(RUNAWAY_RT_US),
        maximum: Some(2 * RUNAWAY_RT_US),
    };
    let _ = rustix::process::setrlimit(Resource::Rttime, lim);
}

/// Makes sure this process may open at least `min` files: a soft `RLIMIT_NOFILE` below
/// it is raised (up to the hard limit, never above 4096; children inherit it); a hard
/// limit below it is an error that says the limit and the fix. Returns the soft limit
/// in force.
pub fn ensure_open_files(min: u64) -> Result<u64, String> {
    let lim = rustix::process::getrlimit(Resource::Nofile);
    let (soft, hard) = (
        lim.current.unwrap_or(u64::MAX),
        lim.maximum.unwrap_or(u64::MAX),
    );
    if soft >= min {
        return Ok(soft);
    }
    let want = hard.min(4096.max(min));
    if want >= min {
        let raised = Rlimit {
            current: Some(want),
            maximum: lim.maximum,
        };
        if rustix::process::setrlimit(Resource::Nofile, raised).is_ok() {
            return Ok(want);
        }
    }
    Err(format!(
        "this process may open only {} files (ulimit -n {}, hard limit {}) and a stack process needs up to about 80 (iceoryx2 holds descriptors for every port and event): raise it to at least {min}, e.g. `ulimit -n 1024` in the shell that starts it, or LimitNOFILE=1024 in its service unit",
        soft, soft, hard
    ))
}

#[cfg(test)]
mod tests {
    use super::*;
    use edrm_config::config::{ClockMode, LawKind, Scenario};

    #[test]
    fn a_process_put_in_the_idle_class_reads_back_as_idle_and_the_cores_are_counted() {
        let mut child = std::process::Command::new("sleep")
            .arg("10")
            .spawn()
            .expect("sleep");
        let pid = child.id() as libc::pid_t;
        assert_eq!(policy_of(pid).expect("policy"), libc::SCHED_OTHER);
        // Lowering a process of one's own is allowed without privileges.
        sched_set(pid, libc::SCHED_IDLE, 0).expect("to the idle class");
        assert_eq!(policy_of(pid).expect("policy"), libc::SCHED_IDLE);
        let _ = child.kill();
        let _ = child.wait();
        assert!(policy_of(-5).is_err() || policy_of(i32::MAX).is_err());
        let cores = configured_cores();
        assert!(cores >= usable_cores() && cores >= 1, "{cores}");
    }

    #[test]
    fn split_spreads_the_controllers_over_the_plant_and_supervisor_core_and_the_other() {
        let mut c = RunConfig::paper(Scenario::Tracking, LawKind::Pbvc1);
        c.mode = ClockMode::Realtime;
        c.rate_hz = 10_000;
        let last = chain_core();
        assert_eq!(core_of(&c, Role::Plant), Some(last));
        assert_eq!(core_of(&c, Role::Supervisor), Some(last));
        // Even joints on the other core, odd ones beside the plant (on one core
        // everything shares it).
        let before = last.saturating_sub(1);
        assert_eq!(core_of(&c, Role::Controller(0)), Some(before));
        assert_eq!(core_of(&c, Role::Controller(1)), Some(last));
        assert_eq!(core_of(&c, Role::Controller(2)), Some(before));
        // An explicit core wins; one core below 5 kHz.
        c.rt.controller_cpus = vec![before];
        assert_eq!(core_of(&c, Role::Controller(1)), Some(before));
        c.rt.controller_cpus.clear();
        c.rate_hz = 1000;
        assert_eq!(core_of(&c, Role::Controller(0)), Some(last));
    }
}
