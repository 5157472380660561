//! CPU containment of the controllers (`--controller-cpu-quota`): each controller
//! process, and everything it starts, runs in a cgroup of its own with a CPU quota, so
//! a runaway controller (a busy loop, forked hogs) cannot take the CPU from the plant and
//! the supervisor; when the controller ends, every process left in its cgroup is killed
//! — also those that left its process group (`setsid`), which a process-group kill
//! misses.
//!
//! Both cgroup versions: v2 (`/sys/fs/cgroup` is cgroup2 with the `cpu` controller:
//! `cpu.max`) and v1 (`/sys/fs/cgroup/cpu`: `cpu.cfs_quota_us`; with SCHED_FIFO
//! controllers also `cpu.rt_runtime_us`, since a CFS quota does not limit real-time
//! tasks and a v1 group without real-time bandwidth refuses them). The groups live under
//! `edrm-<supervisor pid>`; a supervisor that starts removes the groups of dead ones
//! (killing what is left in them), so a crashed predecessor leaves nothing running.
//! Creating cgroups needs root or a delegated cgroup; without it the run is refused at
//! the start with what to do.

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// The cgroup file system the machine offers.
#[derive(Debug, Clone, PartialEq, Eq)]
enum Version {
    /// cgroup2 at this root
    V2(PathBuf),
    /// cgroup v1's `cpu` hierarchy at this root
    V1(PathBuf),
}

/// Where cgroups for CPU limits can be made on this machine, or why not.
fn detect() -> Result<Version, String> {
    let v2 = Path::new("/sys/fs/cgroup");
    if let Ok(c) = std::fs::read_to_string(v2.join("cgroup.controllers")) {
        return if c.split_whitespace().any(|x| x == "cpu") {
            Ok(Version::V2(v2.to_path_buf()))
        } else {
            Err(format!(
                "cgroup v2 at {} does not offer the cpu controller (cgroup.controllers: {:?})",
                v2.display(),
                c.trim()
            ))
        };
    }
    let v1 = v2.join("cpu");
    if v1.join("cpu.cfs_quota_us").is_file() {
        return Ok(Version::V1(v1));
    }
    Err("no cgroup cpu controller is mounted (neither cgroup v2 at /sys/fs/cgroup nor v1 at /sys/fs/cgroup/cpu)".into())
}

/// Where this machine offers cgroups for CPU limits (`supervisor doctor`): the
/// version and the directory a run's cgroups go under, or why none.
pub fn offered() -> Result<(&'static str, PathBuf), String> {
    detect().map(|v| match v {
        Version::V2(p) => ("cgroup v2", p),
        Version::V1(p) => ("cgroup v1 cpu", p),
    })
}

/// The controllers' cgroups of one run.
#[derive(Debug)]
pub struct Cgroups {
    version: Version,
    /// `edrm-<pid>` under the root
    base: PathBuf,
    /// CPU per controller [CPUs]
    quota_cpus: f64,
    /// Real-time bandwidth per group (v1 with SCHED_FIFO controllers) [µs per period]
    rt_runtime_us: Option<u64>,
}

/// A controller's CPU accounting when its cgroup was removed (`counters.json`).
#[derive(Debug, Clone, serde::Serialize)]
pub struct CgroupUsage {
    /// The child's name
    pub name: String,
    /// Quota [CPUs]
    pub quota_cpus: f64,
    /// Enforcement periods that had runnable tasks
    pub periods: u64,
    /// Periods in which the quota ran out (the controller was stopped until the next)
    pub throttled_periods: u64,
    /// Time stopped by the quota [µs]
    pub throttled_us: u64,
    /// Processes still in the group at its end, killed
    pub killed_leftovers: u64,
}

fn write(path: &Path, text: &str) -> Result<(), String> {
    std::fs::write(path, text).map_err(|e| format!("writing {text:?} to {}: {e}", path.display()))
}

/// Pids in a cgroup.
fn procs(group: &Path) -> Vec<i32> {
    std::fs::read_to_string(group.join("cgroup.procs"))
        .unwrap_or_default()
        .lines()
        .filter_map(|l| l.trim().parse().ok())
        .collect()
}

/// Kills every process in `group` (bounded: 1 s) and returns how many there were.
fn kill_all(group: &Path) -> u64 {
    let mut killed = std::collections::BTreeSet::new();
    let until = Instant::now() + Duration::from_secs(1);
    loop {
        let left = procs(group);
        if left.is_empty() || Instant::now() > until {
            break;
        }
        for p in left {
            killed.insert(p);
            if let Ok(pid) = u32::try_from(p) {
                let _ =
                    edrm_os::signals::send(edrm_os::signals::Target::Process(pid), libc::SIGKILL);
            }
        }
        std::thread::sleep(Duration::from_millis(2));
    }
    killed.len() as u64
}

impl Cgroups {
    /// Prepares the run's cgroups (`quota_cpus` per controller), after removing those of
    /// dead supervisors. `fifo`: the controllers run SCHED_FIFO; `max_controllers`: the
    /// most that can run at once (v1 reserves real-time bandwidth for each).
    pub fn new(quota_cpus: f64, fifo: bool, max_controllers: usize) -> Result<Cgroups, String> {
        let why = |e: String| {
            format!(
                "--controller-cpu-quota needs cgroups this process may create: {e}. Run as root, or delegate a cgroup to this user (systemd-run --user --scope -p Delegate=yes), or leave the flag out"
            )
        };
        let version = detect().map_err(why)?;
        let root = match &version {
            Version::V2(r) | Version::V1(r) => r.clone(),
        };
        clean_stale(&root);
        let base = root.join(format!("edrm-{}", std::process::id()));
        let mut rt_runtime_us = None;
        match &version {
            Version::V2(_) => {
                if fifo {
                    return Err("--controller-cpu-quota with --rt-priority on cgroup v2: a CPU quota does not limit SCHED_FIFO controllers there (only the system-wide real-time throttling does); leave one of the two out".into());
                }
                // The cpu controller must be enabled for the children of root and base.
                let _ = write(&root.join("cgroup.subtree_control"), "+cpu");
                std::fs::create_dir_all(&base)
                    .map_err(|e| why(format!("creating {}: {e}", base.display())))?;
                write(&base.join("cgroup.subtree_control"), "+cpu").map_err(why)?;
            }
            Version::V1(_) => {
                std::fs::create_dir_all(&base)
                    .map_err(|e| why(format!("creating {}: {e}", base.display())))?;
                if fifo && root.join("cpu.rt_runtime_us").is_file() {
                    let period: u64 = std::fs::read_to_string(root.join("cpu.rt_period_us"))
                        .ok()
                        .and_then(|s| s.trim().parse().ok())
                        .unwrap_or(1_000_000);
                    let per = (quota_cpus.min(1.0) * period as f64) as u64;
                    let total = per * max_controllers as u64;
                    write(&base.join("cpu.rt_runtime_us"), &total.to_string()).map_err(|e| {
                        let _ = std::fs::remove_dir(&base);
                        format!(
                            "--controller-cpu-quota {quota_cpus} with --rt-priority on cgroup v1: {max_controllers} controllers need {:.2} CPU of real-time bandwidth, more than the kernel grants ({e}; see {}/cpu.rt_runtime_us); lower the quota",
                            total as f64 / period as f64,
                            root.display()
                        )
                    })?;
                    rt_runtime_us = Some(per);
                }
            }
        }
        Ok(Cgroups {
            version,
            base,
            quota_cpus,
            rt_runtime_us,
        })
    }

    /// Creates child `name`'s cgroup with the quota; returns its `cgroup.procs` path,
    /// which the child writes "0" into before it runs (see `Children::spawn`).
    pub fn create(&self, name: &str) -> Result<PathBuf, String> {
        let g = self.base.join(name);
        std::fs::create_dir_all(&g).map_err(|e| format!("creating {}: {e}", g.display()))?;
        match &self.version {
            Version::V2(_) => {
                let period = 100_000u64;
                let quota = ((self.quota_cpus * period as f64) as u64).max(1000);
                write(&g.join("cpu.max"), &format!("{quota} {period}"))?;
            }
            Version::V1(_) => {
                let period: u64 = std::fs::read_to_string(g.join("cpu.cfs_period_us"))
                    .ok()
                    .and_then(|s| s.trim().parse().ok())
                    .unwrap_or(100_000);
                let quota = ((self.quota_cpus * period as f64) as u64).max(1000);
                write(&g.join("cpu.cfs_quota_us"), &quota.to_string())?;
                if let Some(rt) = self.rt_runtime_us {
                    write(&g.join("cpu.rt_runtime_us"), &rt.to_string())?;
                }
            }
        }
        Ok(g.join("cgroup.procs"))
    }

    /// Kills whatever is left in child `name`'s cgroup, removes the group, and returns
    /// its CPU accounting.
    pub fn remove(&self, name: &str) -> CgroupUsage {
        let g = self.base.join(name);
        let killed = kill_all(&g);
        let stat = std::fs::read_to_string(g.join("cpu.stat")).unwrap_or_default();
        let field = |k: &str| {
            stat.lines()
                .find_map(|l| l.strip_prefix(k)?.trim().parse::<u64>().ok())
                .unwrap_or(0)
        };
        let throttled_us = match self.version {
            Version::V2(_) => field("throttled_usec "),
            Version::V1(_) => field("throttled_time ") / 1000,
        };
        let usage = CgroupUsage {
            name: name.to_string(),
            quota_cpus: self.quota_cpus,
            periods: field("nr_periods "),
            throttled_periods: field("nr_throttled "),
            throttled_us,
            killed_leftovers: killed,
        };
        let _ = std::fs::remove_dir(&g);
        usage
    }
}

impl Drop for Cgroups {
    fn drop(&mut self) {
        if let Ok(dir) = std::fs::read_dir(&self.base) {
            for e in dir.flatten() {
                if e.path().is_dir() {
                    kill_all(&e.path());
                    let _ = std::fs::remove_dir(e.path());
                }
            }
        }
        let _ = std::fs::remove_dir(&self.base);
    }
}

/// Removes the cgroups that dead supervisors left (see [`clean_stale`]), wherever this
/// machine keeps them; nothing when it has none.
pub fn clean_after_dead_supervisors() {
    if let Ok(Version::V2(root) | Version::V1(root)) = detect() {
        clean_stale(&root);
    }
}

/// Removes the `edrm-<pid>` groups of supervisors that are gone, killing what is left
/// in them (a controller's hogs that outlived a SIGKILLed supervisor).
fn clean_stale(root: &Path) {
    let Ok(dir) = std::fs::read_dir(root) else {
        return;
    };
    for e in dir.flatten() {
        let name = e.file_name().to_string_lossy().into_owned();
        let Some(pid) = name
            .strip_prefix("edrm-")
            .and_then(|p| p.parse::<i32>().ok())
        else {
            continue;
        };
        if Path::new(&format!("/proc/{pid}")).exists() {
            continue;
        }
        let mut killed = 0;
        if let Ok(sub) = std::fs::read_dir(e.path()) {
            for s in sub.flatten().filter(|s| s.path().is_dir()) {
                killed += kill_all(&s.path());
                let _ = std::fs::remove_dir(s.path());
            }
        }
        if std::fs::remove_dir(e.path()).is_ok() {
            edrm_os::say!(
                "supervisor: removed the cgroups of a dead supervisor (pid {pid}), killing {killed} processes left in them"
            );
        }
    }
}
