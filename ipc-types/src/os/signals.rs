//! Termination requests (every signal whose default action ends a process and that a
//! user or a terminal sends: SIGINT, SIGTERM, SIGHUP, SIGQUIT, SIGUSR2; [`TERMINATING`])
//! as a flag the loops poll, so every process leaves through its normal path: ports and
//! nodes dropped, shared memory removed, logs flushed, the run's records and closing
//! line written. iceoryx2's own handler is disabled on our nodes so there is one
//! handler. SIGPIPE is ignored by Rust's runtime (a closed pipe is a write error).

use std::sync::atomic::{AtomicBool, AtomicI32, Ordering};

static REQUESTED: AtomicBool = AtomicBool::new(false);
static SIGNAL: AtomicI32 = AtomicI32::new(0);
static RETIRE: AtomicBool = AtomicBool::new(false);

/// The signal that retires a warm spare's current life ([`wire::spare`]): it leaves
/// the loop and waits for its next assignment instead of exiting.
pub const RETIRE_SIGNAL: libc::c_int = libc::SIGUSR1;

extern "C" fn on_retire(_sig: libc::c_int) {
    // Only async-signal-safe work: an atomic store.
    RETIRE.store(true, Ordering::SeqCst);
}

extern "C" fn on_signal(sig: libc::c_int) {
    // Only async-signal-safe work: two atomic stores.
    SIGNAL.store(sig, Ordering::SeqCst);
    REQUESTED.store(true, Ordering::SeqCst);
}

/// The signals that request a clean termination. A hang-up (the terminal that started
/// a run closes, `kill -HUP`) used to end a run without its records (issue 36 #2).
/// SIGUSR1 is not among them: it retires a warm spare's life ([`RETIRE_SIGNAL`]).
pub const TERMINATING: [libc::c_int; 5] = [
    libc::SIGINT,
    libc::SIGTERM,
    libc::SIGHUP,
    libc::SIGQUIT,
    libc::SIGUSR2,
];

/// The name of signal `sig` ("SIGHUP"), or its number.
pub fn name(sig: libc::c_int) -> String {
    match sig {
        libc::SIGINT => "SIGINT".into(),
        libc::SIGTERM => "SIGTERM".into(),
        libc::SIGHUP => "SIGHUP".into(),
        libc::SIGQUIT => "SIGQUIT".into(),
        libc::SIGUSR1 => "SIGUSR1".into(),
        libc::SIGUSR2 => "SIGUSR2".into(),
        libc::SIGKILL => "SIGKILL".into(),
        libc::SIGPIPE => "SIGPIPE".into(),
        libc::SIGSEGV => "SIGSEGV".into(),
        libc::SIGBUS => "SIGBUS".into(),
        libc::SIGABRT => "SIGABRT".into(),
        other => format!("signal {other}"),
    }
}

/// Installs the handler for every [`TERMINATING`] signal (without SA_RESTART, so
/// blocking calls return and the loop sees the flag), and catches SIGXFSZ with a
/// handler that does nothing: a file that reaches the size limit (`ulimit -f`, a
/// child's log cap) is then a write error (EFBIG) that the process reports and
/// survives, not a signal that kills it mid-run. Caught, not ignored: an ignored
/// signal stays ignored across exec, so every executable the stack starts would
/// inherit it, and one at its log cap would go on failing its writes instead of being
/// ended by SIGXFSZ, which its exit then names (issue 36 #5).
pub fn install() {
    handle(libc::SIGXFSZ, on_file_size);
    for sig in TERMINATING {
        handle(sig, on_signal);
    }
}

/// SIGXFSZ: nothing to do (the write that raised it fails with EFBIG).
extern "C" fn on_file_size(_: libc::c_int) {}

/// Installs `handler` for `sig` (no SA_RESTART).
fn handle(sig: libc::c_int, handler: extern "C" fn(libc::c_int)) {
    // SAFETY: a zeroed sigaction with a plain handler and an empty mask is valid.
    unsafe {
        let mut sa: libc::sigaction = std::mem::zeroed();
        sa.sa_sigaction = handler as *const () as usize;
        libc::sigemptyset(&mut sa.sa_mask);
        libc::sigaction(sig, &sa, std::ptr::null_mut());
    }
}

/// Installs the handler of [`RETIRE_SIGNAL`] (a warm spare does, before it says it is
/// ready; without it the signal would end the process).
pub fn install_retire() {
    handle(RETIRE_SIGNAL, on_retire);
}

/// True once, for each [`RETIRE_SIGNAL`] that arrived since the last call.
pub fn take_retire() -> bool {
    RETIRE.load(Ordering::Relaxed) && RETIRE.swap(false, Ordering::SeqCst)
}

/// True once a [`TERMINATING`] signal arrived.
pub fn termination_requested() -> bool {
    REQUESTED.load(Ordering::Relaxed)
}

/// The signal that requested termination (0 if none).
pub fn signal() -> i32 {
    SIGNAL.load(Ordering::Relaxed)
}

/// Whom a signal goes to.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Target {
    /// One process
    Process(u32),
    /// The process group this process leads (every child of the stack leads its own)
    Group(u32),
}

/// Sends `sig` to `target` (kill(2); signal 0 only checks that it exists). The one
/// place the stack's processes signal others.
pub fn send(target: Target, sig: i32) -> std::io::Result<()> {
    let (Target::Process(p) | Target::Group(p)) = target;
    // A positive pid only (0 or a negative one would reach other processes).
    let pid = libc::pid_t::try_from(p)
        .ok()
        .and_then(rustix::process::Pid::from_raw)
        .ok_or_else(|| std::io::Error::from(std::io::ErrorKind::InvalidInput))?;
    let group = matches!(target, Target::Group(_));
    let sent = match (rustix::process::Signal::from_raw(sig), group) {
        _ if sig == 0 && group => rustix::process::test_kill_process_group(pid),
        _ if sig == 0 => rustix::process::test_kill_process(pid),
        (Some(s), true) => rustix::process::kill_process_group(pid, s),
        (Some(s), false) => rustix::process::kill_process(pid, s),
        (None, _) => return Err(std::io::Error::from(std::io::ErrorKind::InvalidInput)),
    };
    sent.map_err(std::io::Error::from)
}

/// Sends SIGTERM to process `pid` (a child: asks it to leave through its normal path).
pub fn terminate(pid: u32) -> std::io::Result<()> {
    send(Target::Process(pid), libc::SIGTERM)
}

/// Whether process `pid` exists.
pub fn exists(pid: u32) -> bool {
    send(Target::Process(pid), 0).is_ok()
}

/// Asks the kernel to send `SIGTERM` to this process when its parent dies, so no child
/// of a killed supervisor keeps running.
pub fn terminate_with_parent() {
    let _ = rustix::process::set_parent_process_death_signal(Some(rustix::process::Signal::Term));
}

/// Makes the child `cmd` starts receive SIGTERM when this process's starting thread
/// dies, however it dies (`kill -9` too): a driver's child (the soak's run) never
/// outlives it. Adds a step between fork and exec (so the child starts by fork, not
/// posix_spawn): for processes off the loop only.
pub fn end_with_parent(cmd: &mut std::process::Command) {
    use std::os::unix::process::CommandExt as _;
    // SAFETY: prctl(2) between fork and exec is async-signal-safe and touches no memory.
    unsafe {
        cmd.pre_exec(|| {
            terminate_with_parent();
            Ok(())
        });
    }
}
