//! What a diagnosis of the machine reads that needs a system call (`supervisor
//! doctor`): this process's limits, its user, a file system's size. Reads only.

pub use rustix::process::Resource;

/// A resource limit of this process: (soft, hard), `None` for unlimited.
pub fn rlimit(resource: Resource) -> (Option<u64>, Option<u64>) {
    let r = rustix::process::getrlimit(resource);
    (r.current, r.maximum)
}
/// RLIMIT_RTPRIO.
pub const RLIMIT_RTPRIO: Resource = Resource::Rtprio;
/// RLIMIT_MEMLOCK.
pub const RLIMIT_MEMLOCK: Resource = Resource::Memlock;
/// RLIMIT_AS (`ulimit -v`).
pub const RLIMIT_AS: Resource = Resource::As;

/// This process's real user id.
pub fn uid() -> u32 {
    rustix::process::getuid().as_raw()
}

/// Whether this process runs as root (effective uid 0).
pub fn is_root() -> bool {
    rustix::process::geteuid().is_root()
}

/// statvfs(3) of the file system holding `path`, if it can be asked.
fn statvfs(path: &std::path::Path) -> Option<rustix::fs::StatVfs> {
    rustix::fs::statvfs(path).ok()
}

/// The size of the file system holding `path` [bytes], if it can be read.
pub fn fs_size_bytes(path: &std::path::Path) -> Option<u64> {
    statvfs(path).map(|st| st.f_blocks * st.f_frsize)
}

/// The bytes an unprivileged process can still write on the filesystem of `path`
/// (statvfs f_bavail), if it can be asked.
pub fn fs_free_bytes(path: &std::path::Path) -> Option<u64> {
    statvfs(path).map(|st| st.f_bavail * st.f_frsize)
}

/// Whether a file can be created and written in directory `dir` (one is made, written
/// a page and removed).
pub fn probe_writable(dir: &std::path::Path) -> std::io::Result<()> {
    use std::io::Write as _;
    let path = dir.join(format!(".edrm-probe-{}", std::process::id()));
    let r = std::fs::OpenOptions::new()
        .write(true)
        .create_new(true)
        .open(&path)
        .and_then(|mut f| f.write_all(&[0u8; 4096]));
    let _ = std::fs::remove_file(&path);
    r
}

/// CAP_IPC_LOCK's bit in a capability set.
pub const CAP_IPC_LOCK: u32 = 14;
/// CAP_SYS_NICE's bit in a capability set.
pub const CAP_SYS_NICE: u32 = 23;

/// This process's effective capabilities (`CapEff` of /proc/self/status; 0 if
/// unreadable).
pub fn effective_caps() -> u64 {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            s.lines()
                .find_map(|l| l.strip_prefix("CapEff:"))
                .and_then(|v| u64::from_str_radix(v.trim(), 16).ok())
        })
        .unwrap_or(0)
}

/// Whether this process has capability `cap` (a `CAP_*` bit) in effect.
pub fn has_cap(cap: u32) -> bool {
    effective_caps() & (1u64 << cap) != 0
}

/// Whether this process may write into `path` (access(2) with W_OK: its real ids).
pub fn writable(path: &std::path::Path) -> bool {
    rustix::fs::access(path, rustix::fs::Access::WRITE_OK).is_ok()
}

/// Every process but this one, with its command line as the kernel keeps it (each
/// argument ended by a NUL; empty for a kernel thread or a zombie). A process that ends
/// while it is read is left out.
pub fn command_lines() -> Vec<(u32, Vec<u8>)> {
    let me = std::process::id();
    let Ok(procs) = std::fs::read_dir("/proc") else {
        return Vec::new();
    };
    procs
        .flatten()
        .filter_map(|e| {
            let pid: u32 = e.file_name().to_str()?.parse().ok()?;
            let cmdline = std::fs::read(e.path().join("cmdline")).ok()?;
            (pid != me).then_some((pid, cmdline))
        })
        .collect()
}
