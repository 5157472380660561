//! `supervisor doctor`: what this Linux box will cost the stack, read before anyone
//! benchmarks on it. Per item: what was found, what it costs, and the exact command
//! that changes it; then a timer measurement, the stack's own loop (two 1-s runs of the
//! paper's default stack, at 1 and 10 kHz, in a temporary directory it removes), and
//! the highest rate the box holds at a stated miss fraction. It reads files under /proc
//! and /sys, the process's limits and `PATH`; it never changes the machine. It
//! diagnoses and does not judge: the exit status is 0 however the box is.

use serde::Serialize;
use std::fmt::Write as _;
use std::path::Path;

/// Flags of `supervisor doctor`.
#[derive(Debug, Clone, clap::Args)]
pub struct DoctorArgs {
    /// Print JSON (for scripts) instead of the table.
    #[arg(long)]
    pub json: bool,
    /// Length of the timer measurement [s] (0: skip it).
    #[arg(long, default_value_t = 5.0)]
    pub seconds: f64,
    /// The miss fraction the rate estimate is held to.
    #[arg(long, default_value_t = 0.001)]
    pub miss_fraction: f64,
    /// The loop's own time per period [µs] that a wake-up's lateness must leave room
    /// for, at every rate. Default: measured, the loop p50 of a 1-s run of the stack at
    /// 1 kHz (for the rates below 5 kHz, where the stack runs on one core) and at
    /// 10 kHz (for the others, split over two cores); [`ASSUMED_LOOP_US`] if a run
    /// fails.
    #[arg(long)]
    pub loop_us: Option<f64>,
}

/// The loop's own time per period [µs] assumed when the stack cannot be run here: about
/// its measured loop p99 at 1 kHz on a 2-vCPU VM.
pub const ASSUMED_LOOP_US: f64 = 120.0;

/// The rates the estimate is made for [Hz].
pub const RATES_HZ: [u32; 6] = [250, 500, 1000, 2000, 5000, 10000];

/// One item of the diagnosis.
#[derive(Debug, Clone, Serialize)]
pub struct Finding {
    /// What is looked at
    pub item: &'static str,
    /// What was found
    pub found: String,
    /// Whether it is what a real-time loop wants
    pub ok: bool,
    /// What it costs the stack
    pub cost: String,
    /// The command that changes it (none when nothing needs changing)
    pub fix: Option<String>,
}

/// The timer measurement: a thread sleeping to 1-ms absolute deadlines as the plant does.
#[derive(Debug, Clone, Serialize)]
pub struct TimerCheck {
    /// How long it ran [s]
    pub seconds: f64,
    /// Its wake-up lateness [µs]
    pub late_us: runtime::latency::Summary,
    /// Per rate [Hz]: the fraction of wake-ups later than the period less the loop
    pub miss_fraction_by_rate: Vec<(u32, f64)>,
    /// Per rate [Hz]: the loop's own time that was left room for [µs]
    pub loop_us_by_rate: Vec<(u32, f64)>,
    /// Where those came from: "measured: …", "--loop-us", or "assumed: …" with why
    pub loop_source: String,
    /// The highest of those rates within `--miss-fraction` (none: not even the lowest)
    pub holds_rate_hz: Option<u32>,
}

/// What `doctor` reports.
#[derive(Debug, Clone, Serialize)]
pub struct Diagnosis {
    /// The items
    pub findings: Vec<Finding>,
    /// The timer measurement (none when skipped)
    pub timer: Option<TimerCheck>,
}

fn read(path: &str) -> Option<String> {
    std::fs::read_to_string(path)
        .ok()
        .map(|s| s.trim().to_string())
}

fn finding(item: &'static str, found: String, ok: bool, cost: &str, fix: Option<&str>) -> Finding {
    Finding {
        item,
        found,
        ok,
        cost: cost.to_string(),
        fix: fix.map(str::to_string),
    }
}

/// The kernel's preemption model: PREEMPT_RT, or the PREEMPT_DYNAMIC mode in force.
fn preemption() -> Finding {
    let version = read("/proc/sys/kernel/version").unwrap_or_default();
    let rt = read("/sys/kernel/realtime").as_deref() == Some("1") || version.contains("PREEMPT_RT");
    let dynamic = read("/sys/kernel/debug/sched/preempt");
    let found = match (&dynamic, rt) {
        (_, true) => "PREEMPT_RT".to_string(),
        (Some(d), _) => format!("PREEMPT_DYNAMIC, mode {d}"),
        (None, _) if version.contains("PREEMPT_DYNAMIC") => {
            "PREEMPT_DYNAMIC (mode unreadable: debugfs not mounted)".to_string()
        }
        (None, _) => format!("not real-time ({version})"),
    };
    let full = dynamic.as_deref().is_some_and(|d| d.contains("(full)"));
    finding(
        "kernel preemption",
        found,
        rt || full,
        "without PREEMPT_RT (or full preemption) a kernel path can hold a CPU for milliseconds: the plant wakes late and the period misses",
        (!rt && !full).then_some("boot with preempt=full (PREEMPT_DYNAMIC kernels: add it to GRUB_CMDLINE_LINUX in /etc/default/grub, then update-grub and reboot), or install a PREEMPT_RT kernel (Debian: apt-get install linux-image-rt-amd64)"),
    )
}

/// cpuidle: the driver and governor, and the guest halt-polling of a VM.
fn cpuidle() -> Finding {
    let driver = read("/sys/devices/system/cpu/cpuidle/current_driver");
    let governor = read("/sys/devices/system/cpu/cpuidle/current_governor")
        .or_else(|| read("/sys/devices/system/cpu/cpuidle/current_governor_ro"));
    let poll = read("/sys/module/haltpoll/parameters/guest_halt_poll_ns");
    let found = format!(
        "driver {}, governor {}{}",
        driver.as_deref().unwrap_or("none"),
        governor.as_deref().unwrap_or("none"),
        poll.as_deref()
            .map(|p| format!(", guest halt-poll {p} ns"))
            .unwrap_or_default()
    );
    // A realtime run holds /dev/cpu_dma_latency at 0 where it may (`rt.idle_states =
    // auto`): then no idle state costs its wake-ups anything.
    let held = edrm_os::idle::permitted();
    let deep = driver.as_deref() == Some("intel_idle") || driver.as_deref() == Some("acpi_idle");
    let halts = deep || driver.as_deref() == Some("haltpoll");
    let found = if held {
        format!(
            "{found}; a realtime run keeps the cores from halting (it may hold {} at 0)",
            edrm_os::idle::DEVICE
        )
    } else {
        format!(
            "{found}; a realtime run cannot keep the cores from halting (it may not open {})",
            edrm_os::idle::DEVICE
        )
    };
    finding(
        "cpuidle",
        found,
        held || !halts,
        "a core in a deep idle state (or a halted vCPU) takes µs to hundreds of µs to wake, and the process that wakes it waits too: each period's wake-ups across cores pay it (measured on a 2-vCPU VM: 7 µs against 1 µs per wake-up)",
        (!held && halts).then_some("run as root (the stack then holds /dev/cpu_dma_latency at 0 while a realtime run lasts), or boot with processor.max_cstate=1 intel_idle.max_cstate=1 (or idle=poll, which burns the cores)"),
    )
}

/// The CPU frequency governor of every core.
fn governor() -> Finding {
    let mut govs: Vec<String> = (0..num_cpus())
        .filter_map(|c| {
            read(&format!(
                "/sys/devices/system/cpu/cpu{c}/cpufreq/scaling_governor"
            ))
        })
        .collect();
    govs.sort();
    govs.dedup();
    let found = if govs.is_empty() {
        "no cpufreq (fixed frequency, or a VM without frequency control)".to_string()
    } else {
        govs.join(", ")
    };
    let ok = govs.is_empty() || govs.iter().all(|g| g == "performance");
    finding(
        "CPU frequency governor",
        found,
        ok,
        "a powersave or ondemand governor runs an idle-then-busy core slowly for milliseconds: the loop's compute and wake-ups stretch",
        (!ok).then_some("echo performance | tee /sys/devices/system/cpu/cpu*/cpufreq/scaling_governor (or cpupower frequency-set -g performance)"),
    )
}

/// Isolated CPUs and nohz_full.
fn isolation() -> Finding {
    let isolated = read("/sys/devices/system/cpu/isolated").unwrap_or_default();
    let nohz = read("/sys/devices/system/cpu/nohz_full").unwrap_or_default();
    let none = |s: &str| s.is_empty() || s == "(null)";
    let found = format!(
        "isolated {}, nohz_full {}",
        if none(&isolated) { "none" } else { &isolated },
        if none(&nohz) { "none" } else { &nohz }
    );
    let ok = !none(&isolated);
    finding(
        "isolated CPUs",
        found,
        ok,
        "without an isolated core the stack's chain shares its core with every other task and the kernel's housekeeping (timers, RCU, workqueues)",
        (!ok).then_some("boot with isolcpus=N nohz_full=N rcu_nocbs=N for a core N, then run with --cpu-plant N --cpu-controllers N --cpu-supervisor N"),
    )
}

/// RT throttling.
fn rt_throttling() -> Finding {
    let runtime = read("/proc/sys/kernel/sched_rt_runtime_us").unwrap_or_else(|| "unknown".into());
    let period = read("/proc/sys/kernel/sched_rt_period_us").unwrap_or_else(|| "unknown".into());
    let ok = runtime == "-1";
    finding(
        "RT throttling",
        format!("sched_rt_runtime_us {runtime} of sched_rt_period_us {period}"),
        ok,
        "with --rt-priority, SCHED_FIFO tasks are stopped for the rest of each period once they used the runtime (0.05 s of 1 s by default): a busy-polling stack stalls",
        (!ok).then_some("sysctl -w kernel.sched_rt_runtime_us=-1 (only with a watchdog you trust: a runaway FIFO task then owns its core)"),
    )
}

/// The scheduling class `supervisor run` takes here by default (`--scheduler auto`,
/// resolved as a run resolves it).
fn scheduler() -> Finding {
    let mut cfg = edrm_config::config::RunConfig::paper(
        edrm_config::config::Scenario::Tracking,
        edrm_config::config::defaults::LAW,
    );
    cfg.mode = edrm_config::config::defaults::MODE;
    let choice = edrm_os::rt::resolve_scheduler(&mut cfg);
    let ok = cfg.rt.fifo_priority.is_some();
    finding(
        "scheduler",
        format!("a realtime run takes {}", choice.words),
        ok,
        "in the normal class a process the host starts on the chain's core (a shell's, a burst of `status` clients) can delay the plant's wake-up by milliseconds",
        (!ok).then_some("run as root, or grant CAP_SYS_NICE or `ulimit -r 51` (deploy/edrm-stack.service)"),
    )
}

/// The limits and capabilities `--rt-priority` and `--mlockall` need.
fn limits() -> Vec<Finding> {
    use edrm_os::host;
    let root = host::is_root();
    let (rtprio, _) = host::rlimit(host::RLIMIT_RTPRIO);
    let (memlock, _) = host::rlimit(host::RLIMIT_MEMLOCK);
    let show = |v: Option<u64>| v.map_or("unlimited".to_string(), |v| v.to_string());
    let rt_ok = root || rtprio.is_none_or(|p| p >= 2);
    let mem_ok = root || memlock.is_none();
    vec![
        finding(
            "RLIMIT_RTPRIO",
            format!(
                "{}{}",
                show(rtprio),
                if root { " (running as root: not needed)" } else { "" }
            ),
            rt_ok,
            "without it --rt-priority is refused: the stack runs at normal priority, and any task on its core may delay it",
            (!rt_ok).then_some("ulimit -r 99 (or rtprio 99 in /etc/security/limits.conf, LimitRTPRIO=99 in a systemd unit, or CAP_SYS_NICE)"),
        ),
        finding(
            "RLIMIT_MEMLOCK",
            format!(
                "{}{}",
                memlock.map_or("unlimited".into(), |v| format!("{v} bytes")),
                if root { " (running as root: not needed)" } else { "" }
            ),
            mem_ok,
            "without it --mlockall is refused: a page fault in the loop (a page swapped or not yet touched) costs tens of µs",
            (!mem_ok).then_some("ulimit -l unlimited (or memlock unlimited in /etc/security/limits.conf, LimitMEMLOCK=infinity in a systemd unit, or CAP_IPC_LOCK)"),
        ),
    ]
}

/// A writable cgroup with the cpu controller (for `--controller-cpu-quota`), found as
/// the run finds it (`runtime::stack::cgroup::offered`).
fn cgroup() -> Finding {
    let (found, ok) = match runtime::stack::cgroup::offered() {
        Ok((version, root)) => {
            let w = edrm_os::host::writable(&root);
            (
                format!(
                    "{version} at {}, {}",
                    root.display(),
                    if w {
                        "writable"
                    } else {
                        "not writable by this user"
                    }
                ),
                w,
            )
        }
        Err(why) => (why, false),
    };
    finding(
        "cgroup cpu controller",
        found,
        ok,
        "without it --controller-cpu-quota is refused: a controller that spins cannot be capped",
        (!ok).then_some("run as root, or from a systemd unit with Delegate=cpu (deploy/edrm-stack.service), or mount the cpu controller (cgroup v2: echo +cpu > /sys/fs/cgroup/cgroup.subtree_control)"),
    )
}

/// iceoryx2's segments in `/dev/shm` (its own global management file aside): this
/// user's, and other users'.
fn shm_segments() -> (Vec<String>, usize) {
    use std::os::unix::fs::MetadataExt as _;
    let me = edrm_os::host::uid();
    let (mut mine, mut others) = (Vec::new(), 0);
    for e in std::fs::read_dir("/dev/shm")
        .into_iter()
        .flatten()
        .flatten()
    {
        let name = e.file_name().to_string_lossy().into_owned();
        if !name.starts_with("iox2") || name.ends_with(".global_mgmt") {
            continue;
        }
        match e.metadata() {
            Ok(m) if m.uid() == me => mine.push(name),
            _ => others += 1,
        }
    }
    (mine, others)
}

/// The command that removes `mine` segments of user `uid`, only when none of the user's
/// stacks runs (`running`): a live stack's segments are in use, and other users'
/// files are theirs.
fn leftover_fix(mine: usize, running: &[String], uid: u32) -> Option<String> {
    (mine > 0 && running.is_empty()).then(|| format!(
        "no stack of yours runs, so yours are left by crashed runs: find /dev/shm -maxdepth 1 -uid {uid} -name 'iox2*' ! -name '*.global_mgmt' -delete; find /tmp/iceoryx2 -uid {uid} -delete (other users' files are theirs; the next stack also removes what is its own run's)"
    ))
}

/// The shared memory the paper's run on `joints` joints needs [bytes], with a standby
/// per joint if `standby`.
fn shm_need(joints: usize, standby: bool) -> u64 {
    use edrm_config::config::{paper_joints, LawKind, RunConfig, Scenario};
    let mut c = RunConfig::paper(Scenario::Tracking, LawKind::Pbvc1);
    c.joints = paper_joints(Scenario::Tracking, LawKind::Pbvc1, joints);
    c.failover.standby = standby;
    ipc_types::services::shm_need_bytes(&c)
}

/// /dev/shm: its size and what iceoryx2 left in it.
fn shm() -> Finding {
    let size = edrm_os::host::fs_size_bytes(Path::new("/dev/shm"));
    let (mine, others) = shm_segments();
    // A live stack's segments are in use: no advice removes them (issue 41: doctor
    // offered `rm -f /dev/shm/iox2_*` beside another user's running stack).
    let running = ipc_types::services::running_stacks().unwrap_or_default();
    let dir = Path::new(edrm_os::rt::SHM_DIR);
    let free = edrm_os::host::fs_free_bytes(dir);
    let writable = edrm_os::host::probe_writable(dir);
    // What the paper's default run needs (two joints, a spare each), and the largest
    // arm with a spare and a standby per joint.
    let (need_default, need_max) = (shm_need(2, false), shm_need(edrm_config::MAX_JOINTS, true));
    let mib = |b: u64| format!("{:.0} MiB", b as f64 / (1 << 20) as f64);
    let fits = writable.is_ok() && free.is_some_and(|f| f >= need_max);
    let leftover = leftover_fix(mine.len(), &running, edrm_os::host::uid());
    let mut fixes = Vec::new();
    if !fits {
        fixes.push("mount -o remount,rw,size=512M /dev/shm".to_string());
    }
    let leftovers = leftover.is_some();
    fixes.extend(leftover);
    let segments = match (mine.len(), others, running.len()) {
        (0, 0, _) => "no iceoryx2 segment in it".to_string(),
        (m, o, 0) => format!("{m} iceoryx2 segment(s) of yours and {o} of other users in it, and no stack of yours runs"),
        (m, o, r) => format!(
            "{m} iceoryx2 segment(s) of yours and {o} of other users in it, while {r} stack(s) run ({}): theirs, left alone",
            running.join(", ")
        ),
    };
    finding(
        "/dev/shm",
        format!(
            "{} in all, {} free, {}; a default run needs {}, {} joints with spares and standbys {}; {segments}",
            size.map_or("unknown".into(), mib),
            free.map_or("unknown".into(), mib),
            match &writable {
                Ok(()) => "writable".to_string(),
                Err(e) => format!("NOT writable ({e})"),
            },
            mib(need_default),
            edrm_config::MAX_JOINTS,
            mib(need_max),
        ),
        fits && !leftovers,
        "iceoryx2's segments live there: a run that does not fit is refused before it starts (ipc_types::services::shm_need_bytes); files left by a crashed stack are removed at the next start (only its own run's)",
        (!fixes.is_empty()).then(|| fixes.join("; ")).as_deref(),
    )
}

/// The tools the miss breakdown uses.
fn tools() -> Finding {
    let have = |name: &str| {
        std::env::var_os("PATH")
            .is_some_and(|p| std::env::split_paths(&p).any(|d| d.join(name).is_file()))
    };
    let found: Vec<String> = ["perf", "trace-cmd", "cyclictest"]
        .iter()
        .map(|t| format!("{t} {}", if have(t) { "yes" } else { "no" }))
        .collect();
    let ok = have("perf") && have("trace-cmd");
    finding(
        "tracing tools",
        found.join(", "),
        ok,
        "without them a miss can be classified by hop but not traced to the task or interrupt that caused it",
        (!ok).then_some("apt-get install linux-perf trace-cmd rt-tests, then mount -t tracefs nodev /sys/kernel/tracing"),
    )
}

fn num_cpus() -> usize {
    std::thread::available_parallelism().map_or(1, |n| n.get())
}

/// The aggregate steal time over `sample` [fraction of CPU time].
fn steal_over(sample: std::time::Duration) -> Option<f64> {
    let line = || {
        let stat = std::fs::read_to_string("/proc/stat").ok()?;
        let f: Vec<u64> = stat
            .lines()
            .next()?
            .split_whitespace()
            .skip(1)
            .filter_map(|v| v.parse().ok())
            .collect();
        Some((f.iter().take(8).sum::<u64>(), *f.get(7)?))
    };
    let (t0, s0) = line()?;
    std::thread::sleep(sample);
    let (t1, s1) = line()?;
    (t1 > t0).then(|| (s1 - s0) as f64 / (t1 - t0) as f64)
}

/// CPU count and steal time.
fn cpus() -> Finding {
    let n = num_cpus();
    let steal = steal_over(std::time::Duration::from_millis(500));
    let found = format!(
        "{n} CPU(s); steal {}",
        steal.map_or("unknown".into(), |s| format!(
            "{:.2} % over 0.5 s",
            100.0 * s
        ))
    );
    let ok = n >= 2 && steal.is_none_or(|s| s < 0.01);
    finding(
        "CPUs and steal time",
        found,
        ok,
        "with one CPU every process of the chain and the kernel share it; steal time is the hypervisor running another guest on this one's CPU: the loop waits, whatever its priority",
        (!ok).then_some("give the VM dedicated vCPUs (pinned, not overcommitted), or run on bare metal"),
    )
}

/// The stack's loop p50 [µs] in a 1-s realtime run of the paper's default stack at
/// `rate_hz` (its default placement and class), in a temporary directory removed after.
fn measured_loop_us(rate_hz: u32) -> anyhow::Result<f64> {
    use edrm_config::config::{LawKind, RunConfig, Scenario};
    let mut cfg = RunConfig::paper(Scenario::Tracking, LawKind::Pbvc1);
    let id = format!("doctor-{}-{rate_hz}", std::process::id());
    crate::matrix::realtime_at(&mut cfg, &id, rate_hz, 1.0);
    // 100 ms of silence before the run is given up, not the default 20 ms: a busy box
    // must still give a loop time, not an aborted run.
    cfg.miss_limit = Some(rate_hz / 10);
    let cfg = flags::validate(cfg)?;
    let dir = std::env::temp_dir().join(format!("edrm-{}", cfg.run_id));
    let o = crate::isolated(|| {
        runtime::stack::run::run_stack(&cfg, &dir, &runtime::stack::run::StackOptions::default())
    });
    let _ = std::fs::remove_dir_all(&dir);
    let o = o?;
    Ok(o.latency.loop_.hist.value_at_quantile(0.5) as f64 / 1000.0)
}

/// The loop time per rate: `given` for all, or measured at 1 and 10 kHz (the rates
/// below [`defaults::SPLIT_FROM_HZ`] take the 1 kHz loop, the others the 10 kHz one),
/// or [`ASSUMED_LOOP_US`] when a run fails; with where it came from.
///
/// [`defaults::SPLIT_FROM_HZ`]: edrm_config::config::defaults::SPLIT_FROM_HZ
fn loop_by_rate(given: Option<f64>) -> (Vec<(u32, f64)>, String) {
    let split = edrm_config::config::defaults::SPLIT_FROM_HZ;
    let (slow, fast, source) = match given {
        Some(l) => (l, l, "--loop-us".to_string()),
        None => match (measured_loop_us(1000), measured_loop_us(10_000)) {
            (Ok(a), Ok(b)) => (
                a,
                b,
                format!("measured: the stack's loop p50 in a 1-s run at 1 kHz ({a:.1} µs, for the rates below {split} Hz) and at 10 kHz ({b:.1} µs)"),
            ),
            (Err(e), _) | (_, Err(e)) => (
                ASSUMED_LOOP_US,
                ASSUMED_LOOP_US,
                format!("assumed {ASSUMED_LOOP_US:.0} µs: the stack could not run here ({e:#})"),
            ),
        },
    };
    let by_rate = RATES_HZ
        .iter()
        .map(|&r| (r, if r < split { slow } else { fast }))
        .collect();
    (by_rate, source)
}

/// Sleeps to 1-ms absolute deadlines for `seconds` as the plant does; the rate
/// estimate applies the lateness measured to each rate's period less its loop time
/// (`loop_us`, or the stack's own loop measured: [`loop_by_rate`]).
pub fn timer_check(seconds: f64, miss_fraction: f64, loop_us: Option<f64>) -> TimerCheck {
    let hop = crate::builtin_timer(1_000_000, seconds, None, None);
    let (loops, loop_source) = loop_by_rate(loop_us);
    let by_rate: Vec<(u32, f64)> = loops
        .iter()
        .map(|&(r, loop_us)| {
            let budget_ns = (1e9 / r as f64 - loop_us * 1e3).max(0.0) as u64;
            let below = if hop.hist.is_empty() {
                1.0
            } else {
                hop.hist.quantile_below(budget_ns)
            };
            (r, 1.0 - below)
        })
        .collect();
    let holds = by_rate
        .iter()
        .filter(|(_, f)| *f <= miss_fraction)
        .map(|(r, _)| *r)
        .max();
    TimerCheck {
        seconds,
        late_us: hop.summary(),
        miss_fraction_by_rate: by_rate,
        loop_us_by_rate: loops,
        loop_source,
        holds_rate_hz: holds,
    }
}

/// The flags, before anything is measured: finite and in range (issue 36 #16:
/// `--miss-fraction 2` said "holds 10000 Hz at ≤ 200 % misses", `nan` was taken, and
/// `--seconds nan` skipped the timer without a word).
pub fn check(args: &DoctorArgs) -> anyhow::Result<()> {
    if !(args.seconds.is_finite()
        && (args.seconds == 0.0 || (0.1..=3600.0).contains(&args.seconds)))
    {
        anyhow::bail!(
            "--seconds {} is invalid: use 0 (no timer measurement) or 0.1 to 3600 s",
            args.seconds
        );
    }
    if !(args.miss_fraction.is_finite() && args.miss_fraction > 0.0 && args.miss_fraction < 1.0) {
        anyhow::bail!("--miss-fraction {} is invalid: a fraction of the periods, more than 0 and less than 1 (0.001 is 0.1 %)", args.miss_fraction);
    }
    if let Some(l) = args.loop_us {
        if !(l.is_finite() && (0.0..1e6).contains(&l)) {
            anyhow::bail!("--loop-us {l} is invalid: use 0 to less than 1 000 000 µs (the loop's own time in a period)");
        }
    }
    Ok(())
}

/// Every item, and the timer measurement unless `seconds` is 0.
pub fn diagnose(args: &DoctorArgs) -> Diagnosis {
    let mut findings = vec![
        preemption(),
        cpuidle(),
        governor(),
        isolation(),
        rt_throttling(),
        scheduler(),
    ];
    findings.extend(limits());
    findings.extend([cgroup(), shm(), tools(), cpus()]);
    let timer =
        (args.seconds > 0.0).then(|| timer_check(args.seconds, args.miss_fraction, args.loop_us));
    Diagnosis { findings, timer }
}

/// The table people read.
pub fn table(d: &Diagnosis, args: &DoctorArgs) -> String {
    let mut s =
        String::from("supervisor doctor: what this box costs the stack (nothing was changed)\n\n");
    for f in &d.findings {
        let _ = writeln!(
            s,
            "{} {}: {}",
            if f.ok { "ok  " } else { "note" },
            f.item,
            f.found
        );
        if !f.ok {
            let _ = writeln!(s, "       costs: {}", f.cost);
            if let Some(fix) = &f.fix {
                let _ = writeln!(s, "       change: {fix}");
            }
        }
    }
    if let Some(t) = &d.timer {
        let l = &t.late_us;
        let _ = writeln!(
            s,
            "\ntimer: {:.0} s sleeping to 1-ms deadlines: late p50 {:.1} µs, p99 {:.1} µs, p99.9 {:.1} µs, max {:.1} µs",
            t.seconds, l.p50_us, l.p99_us, l.p999_us, l.max_us
        );
        let rates: Vec<String> = t
            .miss_fraction_by_rate
            .iter()
            .zip(&t.loop_us_by_rate)
            .map(|((r, f), (_, l))| {
                let period_us = 1e6 / *r as f64;
                if *l >= period_us {
                    format!(
                        "{r} Hz: the loop ({l:.0} µs) does not fit the {period_us:.0}-µs period"
                    )
                } else {
                    format!(
                        "{r} Hz {:.3} % (of {:.0} µs less {l:.0})",
                        100.0 * f,
                        period_us
                    )
                }
            })
            .collect();
        let _ = writeln!(s, "loop time: {}", t.loop_source);
        let _ = writeln!(
            s,
            "wake-ups too late for the period less the loop: {}",
            rates.join(", ")
        );
        let _ = writeln!(
            s,
            "this box holds {} at ≤ {:.3} % misses (the timer's lateness against each period less the loop time; `supervisor bench` measures the whole stack against its floors)",
            t.holds_rate_hz.map_or("no rate tried".into(), |r| format!("{r} Hz")),
            100.0 * args.miss_fraction
        );
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_given_loop_time_is_taken_at_every_rate() {
        let (loops, source) = loop_by_rate(Some(42.0));
        assert_eq!(source, "--loop-us");
        assert_eq!(
            loops,
            RATES_HZ.iter().map(|&r| (r, 42.0)).collect::<Vec<_>>()
        );
    }

    #[test]
    fn leftover_segments_are_offered_for_removal_only_when_no_stack_of_the_user_runs() {
        let fix = leftover_fix(3, &[], 1000).expect("a fix");
        assert!(
            fix.contains("-uid 1000") && fix.contains("! -name '*.global_mgmt'"),
            "{fix}"
        );
        assert_eq!(leftover_fix(3, &["edrm-7".to_string()], 1000), None);
        assert_eq!(leftover_fix(0, &[], 1000), None);
    }
}
