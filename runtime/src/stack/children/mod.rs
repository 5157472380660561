//! The stack's child processes: started by name, watched for unexpected exits, and
//! always stopped — SIGTERM, then SIGKILL after a grace period — when the supervisor
//! leaves, on every path (the `Drop` impl), so no child outlives a run.

use anyhow::Context;
use serde::Serialize;
use std::os::unix::process::CommandExt as _;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

mod ending;
mod spares;

/// How long a child gets to exit after SIGTERM before it is killed.
pub const GRACE: Duration = Duration::from_secs(3);

/// One child as reported in `processes.json`.
#[derive(Debug, Clone, Serialize)]
pub struct ChildInfo {
    /// Role: `plant`, `controller-J`, `controller-all`
    pub name: String,
    /// Process id
    pub pid: u32,
    /// Executable
    pub exe: PathBuf,
    /// Arguments
    pub args: Vec<String>,
    /// When it was started
    #[serde(skip)]
    pub started: Option<Instant>,
    /// The name it was started under (its cgroup's): a warm spare is renamed when it
    /// is assigned
    #[serde(skip)]
    pub spawned_as: String,
}

/// A warm spare's pipes, supervisor side (see `wire::spare`): its assignment goes
/// into `assign`, its readiness comes out of `ready`. Dropping them closes both: a
/// spare never assigned then exits 0.
#[derive(Debug)]
struct SparePipes {
    name: String,
    assign: std::os::fd::OwnedFd,
    ready: Option<std::os::fd::OwnedFd>,
    is_ready: bool,
    /// Handed to the starter thread, not yet started
    starting: bool,
    /// Why it could not start
    failed: Option<String>,
}

/// A child ready to start ([`Children::prepare`]).
#[derive(Debug)]
struct Prepared {
    cmd: Command,
    /// Descriptors it inherits (a key pipe's read end, a spare's readiness end), held
    /// until it has started
    inherit: Vec<std::os::fd::OwnedFd>,
    info: ChildInfo,
}

impl Prepared {
    /// Starts it.
    fn start(&mut self) -> std::io::Result<Child> {
        let child = spawn_inheriting(&mut self.cmd, &self.inherit);
        self.inherit.clear();
        child
    }
}

/// Where controllers are started from: the default executable, the configuration file
/// they read, and the run's directory (their logs).
#[derive(Debug, Clone)]
pub struct ControllerLaunch {
    /// The sibling `controller` executable
    pub exe: PathBuf,
    /// The run's `config.json`
    pub cfg_path: PathBuf,
    /// The run's directory
    pub out: PathBuf,
}

/// The running children.
#[derive(Debug, Default)]
pub struct Children {
    procs: Vec<(ChildInfo, Child)>,
    /// How controllers are started ([`supervision::roles::Procs::start_controller`])
    pub controllers: Option<ControllerLaunch>,
    /// The controllers' cgroups, when they are contained (`--controller-cpu-quota`)
    cgroups: Option<super::cgroup::Cgroups>,
    /// CPU accounting of every contained controller that ended
    pub cgroup_usage: Vec<super::cgroup::CgroupUsage>,
    /// Children of this process that are not the stack's but are its owner's (the zenoh
    /// bridge, started beside the stack): never taken for orphans
    pub adopted: Vec<u32>,
    /// Processes our children left behind (reparented to us, see [`become_subreaper`])
    /// that were killed
    pub orphans_killed: u64,
    /// The cores this process had at launch, handed to every child (see
    /// [`Children::keep_launch_cpus`])
    launch_cpus: Option<String>,
    /// The warm spares not yet assigned
    spares: Vec<SparePipes>,
    /// The assigned ones, by the name of the controller each runs: their pipes stay
    /// open, so that a swap can retire one back into [`Self::spares`]
    /// ([`Self::recycle_spare`])
    assigned: Vec<SparePipes>,
    /// The thread that starts spares while the loop runs (made at the first)
    starter: Option<Starter>,
    /// Heap allocations while taking in spares the helper thread started (their
    /// process entries): a spare that comes up while the loop runs, later on a loaded
    /// host, is housekeeping, counted apart from the loop's own allocations
    pub arrival_allocations: u64,
}

/// What the helper thread does for the loop's thread.
#[derive(Debug)]
enum Job {
    /// Start a spare
    Start(Box<Prepared>, SpareEnds),
    /// End the processes our children left behind (the pids beside the stack's own are
    /// never taken for orphans)
    Orphans(Vec<u32>),
}

/// What it did.
#[derive(Debug)]
enum Done {
    Started(Box<Prepared>, std::io::Result<Child>),
    Orphans(u64),
}

/// A thread that does for the loop's thread what would hold it up for milliseconds: it
/// starts spares ([`Children::spawn_spare`]: a start suspends its caller until the
/// child's exec) and looks for orphans after a child's exit (a walk of /proc, one to
/// several milliseconds; measured, it made the misses after each swap). It lives as
/// long as the children (a child's parent-death signal follows the thread that started
/// it), at the idle priority off the loop's core.
#[derive(Debug)]
struct Starter {
    to: std::sync::mpsc::Sender<Job>,
    back: std::sync::mpsc::Receiver<Done>,
    /// Orphan scans handed over and not yet done
    scans: usize,
}

impl Starter {
    fn new() -> std::io::Result<Starter> {
        let (to, work) = std::sync::mpsc::channel::<Job>();
        let (done, back) = std::sync::mpsc::channel();
        std::thread::Builder::new()
            .name("stack-helper".into())
            .spawn(move || {
                // Off the loop, as the record writer and the desk are: what starting a
                // process allocates (its arguments, the spawn) says nothing of the
                // loop's steady state. It was counted as the supervisor loop's: 140
                // allocations a spare started while the loop ran (EDRM_ALLOC_TRAP=1).
                // Uncounted first: taking its class and cores reads sysfs, which
                // allocates.
                edrm_os::alloc::uncounted_thread();
                edrm_os::rt::as_background_thread();
                for job in work {
                    let d = match job {
                        Job::Start(mut p, ends) => {
                            let child = p.start();
                            // The readiness write end's copy here closes (the child has
                            // its own).
                            drop(ends);
                            Done::Started(p, child)
                        }
                        Job::Orphans(beside) => Done::Orphans(kill_orphans_now(&beside)),
                    };
                    if done.send(d).is_err() {
                        break;
                    }
                }
            })?;
        Ok(Starter { to, back, scans: 0 })
    }
}

/// Children contained in a cgroup of their own when cgroups are on: the controllers
/// (never the plant, which must outlive a supervisor's death to cut its motors).
fn contained(name: &str) -> bool {
    name.starts_with("controller")
}

/// A child that ended: its name and how.
#[derive(Debug, Clone)]
pub struct Exit {
    /// The child's role
    pub name: String,
    /// Its pid
    pub pid: u32,
    /// Its exit status
    pub status: ExitStatus,
}

impl Exit {
    /// Its exit status in words; a child ended by SIGXFSZ is said to have reached the
    /// log cap ([`LOG_CAP_BYTES`]).
    pub fn status_text(&self) -> String {
        use std::os::unix::process::ExitStatusExt as _;
        match self.status.signal() {
            Some(libc::SIGXFSZ) => format!(
                "{} (its output reached the {} MiB cap on a child's log)",
                self.status,
                LOG_CAP_BYTES >> 20
            ),
            _ => self.status.to_string(),
        }
    }
}

impl std::fmt::Display for Exit {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{} (pid {}) exited with {}",
            self.name,
            self.pid,
            self.status_text()
        )
    }
}

/// The most a child (and what it starts) may write to a file [bytes]: its
/// RLIMIT_FSIZE, set as it starts. Its log can never fill the disk, nor the writing of
/// it cost the loop (a candidate running `yes garbage` wrote 2.1 GB in 3 s and the
/// plant's watchdog tripped 8 times, issue 36 #5). At the cap, a write fails with EFBIG
/// in the stack's own processes (they ignore SIGXFSZ) and ends any other executable by
/// SIGXFSZ: the exit says so ([`Exit::status_text`]). A law's log is kilobytes.
pub const LOG_CAP_BYTES: u64 = 16 << 20;

/// Caps what child `pid` may write ([`LOG_CAP_BYTES`], or the lower limit it
/// inherited).
fn cap_output(pid: u32) {
    use rustix::process::{Resource, Rlimit};
    let own = rustix::process::getrlimit(Resource::Fsize);
    let cap = |v: Option<u64>| Some(v.map_or(LOG_CAP_BYTES, |v| v.min(LOG_CAP_BYTES)));
    let lim = Rlimit {
        current: cap(own.current),
        maximum: cap(own.maximum),
    };
    let child = rustix::process::Pid::from_raw(pid as i32);
    if let Err(e) = rustix::process::prlimit(child, Resource::Fsize, lim) {
        edrm_os::alarm!(
            "supervisor: the log cap of pid {pid} was not set: {}",
            std::io::Error::from(e)
        );
    }
}

/// Finds a sibling executable of the running supervisor (`plant`, `controller`),
/// refusing it, or the supervisor itself, where cargo built it from older code than the
/// tree now holds (its dep-info `NAME.d` beside it lists a newer `.rs` file:
/// [`edrm_os::fs::newer_sources`]; a newer file it only embeds, a URDF the bench
/// carries, is data a user may edit for a run and does not count). A stale executable
/// would run physics, laws or a wire that are not the source's beside fresh ones —
/// `cargo build --release -p supervisor` after an edit builds the supervisor alone —
/// and nothing else would say so.
pub fn sibling(name: &str) -> anyhow::Result<PathBuf> {
    let me = std::env::current_exe().context("locating the supervisor executable")?;
    let dir = me.parent().map(Path::to_path_buf).unwrap_or_default();
    let path = dir.join(name);
    for (who, exe) in [("supervisor", &me), (name, &path)] {
        let Some(file) = exe.file_name().and_then(|f| f.to_str()) else {
            continue;
        };
        let newer = edrm_os::fs::newer_sources(exe, &dir.join(format!("{file}.d")));
        if let Some(src) = newer
            .iter()
            .find(|s| s.extension().is_some_and(|e| e == "rs"))
        {
            anyhow::bail!(
                "the {who} executable ({}) is older than {}, which it is built from: it would run code that is not this source's; build every binary of the workspace with `cargo build --release` (or `cargo build`), not one package alone",
                exe.display(),
                src.display()
            )
        }
    }
    if !path.is_file() {
        anyhow::bail!(
            "the {name} executable is missing next to the supervisor ({}): build every binary of the workspace with `cargo build --release` (or `cargo build`) first",
            path.display()
        )
    }
    Ok(path)
}

impl Children {
    /// Records the calling thread's cores as those every child gets once it runs
    /// unpinned (`EDRM_LAUNCH_CPUS`): called at launch, before the supervisor pins
    /// itself, so a controller spawned later (a swap, a restart) runs where the first ones
    /// do, not on the cores the pinned supervisor spawns from.
    pub fn keep_launch_cpus(&mut self) {
        self.launch_cpus = edrm_os::rt::current_cpus();
    }

    /// Puts every controller started from now on into a cgroup of its own (see
    /// [`super::cgroup`]).
    pub fn contain_controllers(&mut self, cgroups: super::cgroup::Cgroups) {
        self.cgroups = Some(cgroups);
    }

    /// Ends the cgroup of the child started as `name` (killing what is left in it) and
    /// keeps its accounting.
    fn uncontain(&mut self, name: &str) {
        if let Some(cg) = &self.cgroups {
            if contained(name) {
                self.cgroup_usage.push(cg.remove(name));
            }
        }
    }

    /// Starts `exe args…` as child `name`; its stdout and stderr go to `log`; `key`, if
    /// any, is handed to it through an inherited pipe (see `wire::auth`).
    pub fn spawn(
        &mut self,
        name: &str,
        exe: &Path,
        args: &[String],
        log: &Path,
        key: Option<&wire::auth::Key>,
    ) -> anyhow::Result<u32> {
        self.spawn_with(name, exe, args, log, key, None)
    }

    /// [`Self::spawn`] on this thread.
    fn spawn_with(
        &mut self,
        name: &str,
        exe: &Path,
        args: &[String],
        log: &Path,
        key: Option<&wire::auth::Key>,
        spare: Option<(std::os::fd::OwnedFd, &SpareEnds)>,
    ) -> anyhow::Result<u32> {
        let mut p = self.prepare(name, exe, args, log, key, spare)?;
        // Spawn from off the loop's core, so the child's exec and start-up never run there.
        let _away = edrm_os::rt::OffCoreGuard::new();
        let child = p.start();
        self.started(p, child)
    }

    /// The command line, log, key and (for a spare) pipes of child `name`, ready to start.
    fn prepare(
        &mut self,
        name: &str,
        exe: &Path,
        args: &[String],
        log: &Path,
        key: Option<&wire::auth::Key>,
        spare: Option<(std::os::fd::OwnedFd, &SpareEnds)>,
    ) -> anyhow::Result<Prepared> {
        let out =
            std::fs::File::create(log).with_context(|| format!("creating {}", log.display()))?;
        let err = out.try_clone()?;
        let mut cmd = Command::new(exe);
        // Its own process group: whatever it starts is ended with it (see `kill`, `reap`).
        cmd.process_group(0);
        if let Some(cpus) = &self.launch_cpus {
            cmd.env(edrm_os::rt::LAUNCH_CPUS_ENV, cpus);
        }
        // Held until the child has started.
        let mut inherit: Vec<std::os::fd::OwnedFd> = hand_key(&mut cmd, key)?.into_iter().collect();
        let stdin = match spare {
            Some((assign_read, ends)) => {
                inherit.push(ends.hand_ready(&mut cmd)?);
                Stdio::from(assign_read)
            }
            None => Stdio::null(),
        };
        self.contain(&mut cmd, name)?;
        cmd.args(args).stdin(stdin).stdout(out).stderr(err);
        Ok(Prepared {
            cmd,
            inherit,
            info: ChildInfo {
                name: name.to_string(),
                pid: 0,
                exe: exe.to_path_buf(),
                args: args.to_vec(),
                started: None,
                spawned_as: name.to_string(),
            },
        })
    }

    /// Records the child `p` started (or why it did not).
    fn started(&mut self, p: Prepared, child: std::io::Result<Child>) -> anyhow::Result<u32> {
        let mut info = p.info;
        let child = match child {
            Ok(c) => c,
            Err(e) => {
                self.uncontain(&info.name);
                return Err(e)
                    .with_context(|| format!("starting {} ({})", info.name, info.exe.display()));
            }
        };
        info.pid = child.id();
        info.started = Some(Instant::now());
        edrm_os::detail!(
            "supervisor: started {} (pid {}): {} {}",
            info.name,
            info.pid,
            info.exe.display(),
            info.args.join(" ")
        );
        let pid = info.pid;
        self.procs.push((info, child));
        Ok(pid)
    }

    /// Makes the child of `cmd` join its own cgroup (`name`'s) before it runs, when
    /// the run contains its controllers.
    fn contain(&mut self, cmd: &mut Command, name: &str) -> anyhow::Result<()> {
        if let Some(cg) = self.cgroups.as_ref().filter(|_| contained(name)) {
            let procs = cg
                .create(name)
                .map_err(|e| anyhow::anyhow!("containing {name}: {e}"))?;
            let procs = std::ffi::CString::new(procs.as_os_str().as_encoded_bytes())?;
            // SAFETY: between fork and exec only open/write/close on a path made before.
            unsafe {
                cmd.pre_exec(move || {
                    // Writing "0" moves the writer: the child joins before it runs.
                    use rustix::fs::{Mode, OFlags};
                    let fd =
                        rustix::fs::open(&procs, OFlags::WRONLY | OFlags::CLOEXEC, Mode::empty())?;
                    match rustix::io::write(&fd, b"0")? {
                        1 => Ok(()),
                        _ => Err(std::io::ErrorKind::WriteZero.into()),
                    }
                });
            }
        }
        Ok(())
    }

    /// Child `name`, if it runs.
    pub fn info(&self, name: &str) -> Option<&ChildInfo> {
        self.procs.iter().map(|(i, _)| i).find(|i| i.name == name)
    }

    /// What is running.
    pub fn infos(&self) -> Vec<ChildInfo> {
        self.procs.iter().map(|(i, _)| i.clone()).collect()
    }
}

/// A pipe holding a key for a child: the write end is closed once the key is in it;
/// the read end, returned, is inherited by the child and closed here when dropped.
fn key_pipe(key: &wire::auth::Key) -> std::io::Result<std::os::fd::OwnedFd> {
    let (read, write) = pipe()?;
    // 16 bytes, less than a pipe's buffer: one write; the write end closes here.
    let n = rustix::io::write(&write, key)?;
    if n != key.len() {
        return Err(std::io::Error::other(format!(
            "wrote {n} of the key's 16 bytes"
        )));
    }
    Ok(read)
}

/// Makes this process the "subreaper" of everything its children start: a process
/// whose parent dies is reparented here instead of to init, so what a controller started
/// and left behind — even in a session of its own (`setsid`), out of its process group —
/// is found by [`kill_orphans`] and ended.
pub fn become_subreaper() {
    let _ = rustix::process::set_child_subreaper(Some(rustix::process::getpid()));
}

/// What `/proc/PID/stat` says of a process that matters here.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) struct ProcStat {
    /// Its state letter (`R`, `S`, `Z`, …)
    pub state: u8,
    /// Its parent
    pub ppid: u32,
}

/// The state and parent of process `pid`, from `/proc/PID/stat` ("pid (comm) state
/// ppid …": the fields after the last ')', the command may itself hold spaces and
/// parentheses). Reads into stack buffers: no allocation, so the loop may call it.
pub(super) fn proc_stat(pid: u32) -> Option<ProcStat> {
    use std::io::Write as _;
    let mut path = [0u8; 32];
    let mut w = &mut path[..];
    write!(w, "/proc/{pid}/stat\0").ok()?;
    let mut buf = [0u8; 1024];
    let path = std::ffi::CStr::from_bytes_until_nul(&path).ok()?;
    let fd = rustix::fs::open(
        path,
        rustix::fs::OFlags::RDONLY | rustix::fs::OFlags::CLOEXEC,
        rustix::fs::Mode::empty(),
    )
    .ok()?;
    let n = rustix::io::read(&fd, &mut buf).ok()?;
    let stat = std::str::from_utf8(buf.get(..n)?).ok()?;
    let mut rest = stat[stat.rfind(')')? + 1..].split_whitespace();
    let state = *rest.next()?.as_bytes().first()?;
    let ppid = rest.next()?.parse().ok()?;
    Some(ProcStat { state, ppid })
}

/// Kills and reaps every child of this process that is not one of `known` (orphans of
/// our children, reparented here by [`become_subreaper`]); returns how many.
fn kill_orphans(known: &[u32]) -> u64 {
    let me = std::process::id();
    let Ok(dir) = std::fs::read_dir("/proc") else {
        return 0;
    };
    let mut n = 0;
    for e in dir.flatten() {
        let Some(pid) = e.file_name().to_str().and_then(|p| p.parse::<u32>().ok()) else {
            continue;
        };
        let Some(stat) = proc_stat(pid) else {
            continue;
        };
        if stat.ppid == me && !known.contains(&pid) {
            let comm = std::fs::read_to_string(format!("/proc/{pid}/comm")).unwrap_or_default();
            edrm_os::detail!(
                "supervisor: ending pid {pid} ({}), left behind",
                comm.trim()
            );
            let _ = edrm_os::signals::send(edrm_os::signals::Target::Process(pid), libc::SIGKILL);
            // A child of ours that std does not track.
            let orphan = rustix::process::Pid::from_raw(pid as i32);
            let _ = rustix::process::waitpid(orphan, rustix::process::WaitOptions::empty());
            // A zombie was killed already (its cgroup's end); it is only reaped here.
            n += (stat.state != b'Z') as u64;
        }
    }
    if n > 0 {
        edrm_os::say!("supervisor: killed {n} processes the children left behind");
    }
    n
}

/// Sends `sig` to the process group led by our child `pid` (each child is spawned as
/// the leader of its own group).
fn signal_group(pid: u32, sig: libc::c_int) {
    let _ = edrm_os::signals::send(edrm_os::signals::Target::Group(pid), sig);
}

impl Children {
    /// How this run starts its controllers; an error before the launch set it.
    fn launch(&self) -> anyhow::Result<ControllerLaunch> {
        self.controllers
            .clone()
            .context("no controller executable set for this run")
    }
}

impl supervision::roles::Procs for Children {
    fn start_controller(&mut self, spec: &supervision::spec::ControllerSpec) -> anyhow::Result<()> {
        let l = self.launch()?;
        let exe = spec.exe.clone().unwrap_or(l.exe);
        self.spawn(
            &spec.name,
            &exe,
            &spec.args(&l.cfg_path),
            &spec.log(&l.out),
            Some(&spec.key),
        )
        .map(|_| ())
    }
    fn start_spare(
        &mut self,
        spec: &supervision::spec::ControllerSpec,
        background: bool,
    ) -> anyhow::Result<()> {
        let l = self.launch()?;
        self.spawn_spare(
            &spec.name,
            spec.exe.as_deref().unwrap_or(&l.exe),
            &spec.spare_args(&l.cfg_path, background),
            &spec.log(&l.out),
            &spec.key,
            background,
        )
    }
    fn spare_ready(&mut self, name: &str) -> supervision::roles::SpareState {
        Children::spare_ready(self, name)
    }
    fn last_words(&mut self, name: &str) -> Option<String> {
        let out = self.launch().ok()?.out;
        // Cut to what an event quotes comfortably.
        crate::trace::last_line(&supervision::spec::ControllerSpec::log_of(&out, name))
            .map(|l| l.trim().chars().take(300).collect())
    }
    fn spare_stopped(&mut self, name: &str) -> bool {
        // Stopped, traced, a zombie or gone: it cannot answer a state now.
        self.info(name)
            .and_then(|i| proc_stat(i.pid))
            .is_none_or(|st| matches!(st.state, b'T' | b't' | b'Z' | b'X'))
    }
    fn assign_spare(
        &mut self,
        spare: &str,
        spec: &supervision::spec::ControllerSpec,
        line: &str,
    ) -> anyhow::Result<()> {
        let out = self.launch()?.out;
        let from = supervision::spec::ControllerSpec::log_of(&out, spare);
        Children::assign_spare(self, spare, &spec.name, line, (&from, &spec.log(&out)))
    }
    fn recycle_spare(&mut self, name: &str, spare: &str) -> anyhow::Result<()> {
        let out = self.launch()?.out;
        let from = supervision::spec::ControllerSpec::log_of(&out, name);
        let to = supervision::spec::ControllerSpec::log_of(&out, spare);
        Children::recycle_spare(self, name, spare, (&from, &to))
    }
    fn terminate(&mut self, name: &str) {
        Children::terminate(self, name);
    }
    fn kill(&mut self, name: &str) {
        Children::kill(self, name);
    }
    fn raise(&mut self, name: &str) -> Result<(), String> {
        let pid = (self.running_pids(name).next()).ok_or_else(|| format!("{name} does not run"))?;
        edrm_os::rt::raise_from_idle(pid).map_err(|e| e.to_string())
    }
    fn lift_if_quiet(&mut self, name: &str) -> Result<bool, String> {
        let pid = (self.running_pids(name).next()).ok_or_else(|| format!("{name} does not run"))?;
        edrm_os::rt::lift_if_quiet(pid).map_err(|e| e.to_string())
    }
}

impl Drop for Children {
    fn drop(&mut self) {
        self.stop_all();
    }
}
/// Hands `key`, if any, to the child of `cmd` through an inherited pipe: its read end
/// stays open across exec and its number is in [`wire::auth::KEY_FD_ENV`]. The
/// read end, returned, must live until the child has started.
fn hand_key(
    cmd: &mut Command,
    key: Option<&wire::auth::Key>,
) -> anyhow::Result<Option<std::os::fd::OwnedFd>> {
    use std::os::fd::AsRawFd as _;
    let key_fd = match key {
        Some(k) => Some(key_pipe(k).context("making the key pipe")?),
        None => None,
    };
    if let Some(fd) = &key_fd {
        cmd.env(wire::auth::KEY_FD_ENV, fd.as_raw_fd().to_string());
    }
    Ok(key_fd)
}

/// A pipe (read end, write end), both close-on-exec.
fn pipe() -> std::io::Result<(std::os::fd::OwnedFd, std::os::fd::OwnedFd)> {
    rustix::pipe::pipe_with(rustix::pipe::PipeFlags::CLOEXEC).map_err(std::io::Error::from)
}

/// Makes `fd` non-blocking.
fn set_nonblocking(fd: &std::os::fd::OwnedFd) -> anyhow::Result<()> {
    let flags = rustix::fs::fcntl_getfl(fd)?;
    rustix::fs::fcntl_setfl(fd, flags | rustix::fs::OFlags::NONBLOCK)?;
    Ok(())
}

/// The child's end of a spare's readiness pipe, held until it has started.
#[derive(Debug)]
struct SpareEnds {
    ready_write: std::os::fd::OwnedFd,
}

impl SpareEnds {
    /// Lets the child of `cmd` inherit the readiness write end (a copy, returned, held
    /// until the child has started), named in `wire::spare::READY_FD_ENV`.
    fn hand_ready(&self, cmd: &mut Command) -> std::io::Result<std::os::fd::OwnedFd> {
        use std::os::fd::AsRawFd as _;
        let fd = self.ready_write.try_clone()?;
        cmd.env(wire::spare::READY_FD_ENV, fd.as_raw_fd().to_string());
        Ok(fd)
    }
}

/// Held while a child is started: the descriptors it must inherit are inheritable only
/// meanwhile, so no other child (started from another thread) inherits them.
static SPAWN_LOCK: std::sync::Mutex<()> = std::sync::Mutex::new(());

/// Starts `cmd`'s child letting it inherit `inherit` (their close-on-exec flags are
/// cleared here, in this process, under [`SPAWN_LOCK`], and set again after): with no
/// code to run between fork and exec (a contained child's cgroup join is the one
/// exception), the standard library starts the child with `posix_spawn` (a vfork) — a
/// fork of this process would copy its page tables and make every page it writes next
/// a copy-on-write fault, on the loop's thread. The vfork suspends only the calling
/// thread, until the child's exec: a spare is started from a thread of its own
/// ([`Children::spawn_spare`]).
fn spawn_inheriting(cmd: &mut Command, inherit: &[std::os::fd::OwnedFd]) -> std::io::Result<Child> {
    let _one = SPAWN_LOCK.lock().unwrap_or_else(|p| p.into_inner());
    let set = |flags: rustix::io::FdFlags| {
        for fd in inherit {
            rustix::io::fcntl_setfd(fd, flags)?;
        }
        Ok::<(), std::io::Error>(())
    };
    set(rustix::io::FdFlags::empty())?;
    let child = cmd.spawn();
    if let Ok(c) = &child {
        cap_output(c.id());
        children_started().push(c.id());
    }
    set(rustix::io::FdFlags::CLOEXEC)?;
    child
}

/// Every child this process started and has not reaped (their pids), kept under
/// [`SPAWN_LOCK`] with each start: an orphan scan on another thread must never take a
/// child started meanwhile for an orphan.
fn children_started() -> std::sync::MutexGuard<'static, Vec<u32>> {
    static PIDS: std::sync::Mutex<Vec<u32>> = std::sync::Mutex::new(Vec::new());
    PIDS.lock().unwrap_or_else(|p| p.into_inner())
}

/// Child `pid` was reaped.
fn forget_child(pid: u32) {
    children_started().retain(|&p| p != pid);
}

/// [`kill_orphans`] with no child starting meanwhile: the known pids are this process's
/// children (as started) and `beside` (children not of the stack).
fn kill_orphans_now(beside: &[u32]) -> u64 {
    let _one = SPAWN_LOCK.lock().unwrap_or_else(|p| p.into_inner());
    let mut known = children_started().clone();
    known.extend(beside);
    kill_orphans(&known)
}
