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
    handle(libc::SIGXFSZ, on_nothing);
    for sig in TERMINATING {
        handle(sig, on_signal);
    }
}

/// SIGXFSZ, SIGPIPE: nothing to do (the write that raised it fails, with EFBIG or EPIPE).
extern "C" fn on_nothing(_: libc::c_int) {}

/// Catches SIGPIPE with a handler that does nothing, for a process whose `main` is not
/// Rust's (a C controller: Rust's runtime ignores SIGPIPE before `main`, C's does not):
/// a write to a pipe whose reader is gone (a spare saying it is ready after the run
/// ended) is then an EPIPE error, not a signal that kills the process (seen: a spare
/// "exited with signal 13" failed a completed run). Caught, not ignored, so what the
/// process starts does not inherit it.
pub fn catch_broken_pipe() {
    handle(libc::SIGPIPE, on_nothing);
}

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

/// The variable through which [`end_with_parent`] asks a child to end with it: the
/// parent's pid.
pub const END_WITH_PARENT_ENV: &str = "EDRM_END_WITH_PARENT";

/// Makes the child `cmd` starts receive SIGTERM when this process's starting thread
/// dies, however it dies (`kill -9` too): a driver's child (the soak's run) never
/// outlives it. The child does it itself ([`honour_end_with_parent`], first thing in
/// its `main`), asked through [`END_WITH_PARENT_ENV`]: no code runs between fork and
/// exec, so the standard library still starts it with `posix_spawn`.
pub fn end_with_parent(cmd: &mut std::process::Command) {
    cmd.env(END_WITH_PARENT_ENV, std::process::id().to_string());
}

/// If the parent asked for it ([`end_with_parent`]), makes this process receive SIGTERM
/// when that parent dies; if it died already (between its spawn and this call), sends
/// SIGTERM now. Removes the variable, so nothing this process starts inherits the
/// request. Call first thing in `main`, before any thread starts.
pub fn honour_end_with_parent() {
    let Some(parent) = std::env::var(END_WITH_PARENT_ENV).ok() else {
        return;
    };
    std::env::remove_var(END_WITH_PARENT_ENV);
    terminate_with_parent();
    let now = rustix::process::getppid().map(|p| p.as_raw_nonzero().get().to_string());
    if now.as_deref() != Some(parent.as_str()) {
        let _ = terminate(std::process::id());
    }
}
