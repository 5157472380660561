//! How a run's processes are clocked, woken, placed and scheduled (`rt`).

use super::*;

/// How the plant's clock runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
#[serde(rename_all = "lowercase")]
pub enum ClockMode {
    /// Publish state k, wait for the command answering k, integrate one period: as fast
    /// as the loop allows, deterministic.
    Lockstep,
    /// Wake at absolute deadlines every period and apply the newest valid command.
    Realtime,
}

/// How a process waits for the next message.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
#[serde(rename_all = "lowercase")]
pub enum WakeMode {
    /// Sleep on the run's bell (a futex in shared memory) until the writer rings it
    /// (no CPU while idle; one wake-up costs about 4–8 µs here).
    Blocking,
    /// Spin for `spin_budget_us` first, then block; the realtime plant also sleeps only
    /// until `spin_budget_us` before its deadline and spins the rest.
    Spin,
    /// Busy-poll, never sleep (one core per process while the run lasts; writers do not
    /// ring the bells). The realtime plant spins on the clock to its deadlines.
    Poll,
}

/// Where the stack's processes run when no core is given for them.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
#[serde(rename_all = "kebab-case")]
pub enum Placement {
    /// `one-core` for realtime runs that block or spin below 5 kHz
    /// (`defaults::SPLIT_FROM_HZ`), `split` from it; `os` for busy polling (spinning
    /// processes on one core would take it from each other) and for lockstep (a loop
    /// that runs flat out wants every core).
    #[default]
    Auto,
    /// Every process on one core (the machine's last): a period is a chain of wake-ups
    /// (plant → controllers → supervisor → plant), and on one core each is a local
    /// wake-up instead of an inter-processor interrupt to a vCPU that may be halted.
    /// Measured on this VM: loop p50 ≈ 70 µs against ≈ 90–120 µs spread (BENCHMARKS.md).
    OneCore,
    /// The plant and the supervisor on the machine's last core, the controllers of the
    /// even joints on the one before it and those of the odd joints beside the plant
    /// (one core: all on it): at high rates the chain's work no longer fits one core's
    /// period, and while the controllers compute, the plant and the supervisor sleep.
    /// Measured on this VM at 10 kHz under SCHED_FIFO with the bells (6 alternated 3-s
    /// runs): loop p50 24.6–30.9 µs against 26.5–37.2 µs with both controllers on the
    /// other core and 32.8–36.4 µs on one core; at 1 kHz one core is better.
    Split,
    /// Let the OS scheduler place and move the processes.
    Os,
}

/// The scheduling class of the chain's processes (`rt.scheduler`, `--scheduler`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
#[serde(rename_all = "lowercase")]
pub enum Scheduler {
    /// SCHED_FIFO where this process may use it and the run suits it (realtime, not
    /// busy-polling, no spinners sharing a core), else the normal class at `rt.nice`:
    /// chosen at launch and named in the closing line (`RunConfig::resolve_scheduler`).
    /// A `rt.fifo_priority` given asks for SCHED_FIFO.
    #[default]
    Auto,
    /// SCHED_FIFO at `rt.fifo_priority` (default 50), the plant one above; refused
    /// before anything starts where the process may not.
    Fifo,
    /// The normal class (SCHED_OTHER) at `rt.nice`.
    Normal,
}

/// How deep the machine's cores may sleep while a realtime run lasts (`rt.idle_states`,
/// `--idle-states`): a halted core (a halted vCPU, under a hypervisor) costs the process
/// that wakes it and the process woken. Measured on this 2-vCPU VM (haltpoll cpuidle,
/// no guest halt-polling; BENCHMARKS.md, "Idle states"): a futex wake-up of a process
/// on the other, halted core costs the waker 7 µs against 1.0–1.4 µs with the core kept
/// polling, and 8 joints at 5 kHz missed 67–154 periods of 20 000 against 17–38.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
#[serde(rename_all = "lowercase")]
pub enum IdleStates {
    /// `shallow` for a realtime run where this process may ask it (root: the device is
    /// the kernel's, mode 0600), else `os`: chosen at launch and named in the closing
    /// line (`RunConfig::resolve_idle_states`).
    #[default]
    Auto,
    /// Hold the kernel's CPU-latency request at 0 µs (`/dev/cpu_dma_latency`, as
    /// cyclictest does) while the run lasts: the cores poll instead of halting, so a
    /// wake-up finds its core awake. The request goes with the supervisor's file
    /// descriptor, so it ends with the run, however the run ends. An idle core then
    /// burns its cycles: the price of the shorter wake-ups. Refused before anything
    /// starts where this process may not open the device.
    Shallow,
    /// Leave the idle states to the OS.
    Os,
}

/// What a launch-time choice ([`RunConfig::resolve_scheduler`],
/// [`RunConfig::resolve_idle_states`]) took, in words, and whether `auto` left the
/// faster setting (SCHED_FIFO, shallow idle states) out only for want of the
/// permission (then the launch warns of what it costs).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct LaunchChoice {
    /// What was chosen (the class, priority or nice value; the idle states), and why
    pub words: String,
    /// `auto` would have taken the faster setting with the permission
    pub not_permitted: bool,
}

impl LaunchChoice {
    pub(super) fn said(words: String) -> Self {
        LaunchChoice {
            words,
            not_permitted: false,
        }
    }
}

/// Real-time set-up of the processes; what the OS refuses is reported, not fatal.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RtConfig {
    /// Core the plant is pinned to
    pub plant_cpu: Option<usize>,
    /// Core the supervisor is pinned to
    pub supervisor_cpu: Option<usize>,
    /// Cores of the controllers: controller j is pinned to `controller_cpus[j % len]`
    pub controller_cpus: Vec<usize>,
    /// Where processes without an explicit core run
    #[serde(default)]
    pub placement: Placement,
    /// The scheduling class of the chain: `auto` (SCHED_FIFO where permitted and
    /// suited, else normal), `fifo` or `normal`; after launch `fifo` or `normal`
    #[serde(default)]
    pub scheduler: Scheduler,
    /// SCHED_FIFO priority (1–98) of every process, the plant one above; none = not
    /// under SCHED_FIFO (once resolved: set exactly when `scheduler` is `fifo`)
    pub fifo_priority: Option<u8>,
    /// Lock every process's memory (`mlockall`) so no page fault hits the loop
    pub mlockall: bool,
    /// Timer slack of every process [ns] (the kernel default is 50 000)
    pub timer_slack_ns: u64,
    /// CPU quota of each controller process and everything it starts, in a cgroup of its
    /// own [CPUs, 0.01–1]; none = not contained by a cgroup (still by a process group)
    #[serde(default)]
    pub controller_cpu_quota: Option<f64>,
    /// Nice value (−20 to 19) of every process of the chain when not under SCHED_FIFO;
    /// refused (needs root, CAP_SYS_NICE or `ulimit -e`): a warning and nice 0
    #[serde(default = "chain_nice")]
    pub nice: i32,
    /// How deep the cores may sleep while a realtime run lasts: `auto` (`shallow` where
    /// permitted, else `os`), `shallow` (hold `/dev/cpu_dma_latency` at 0) or `os`; after
    /// launch `shallow` or `os`
    #[serde(default)]
    pub idle_states: IdleStates,
}

fn chain_nice() -> i32 {
    defaults::CHAIN_NICE
}

impl Default for RtConfig {
    fn default() -> Self {
        RtConfig {
            plant_cpu: None,
            supervisor_cpu: None,
            controller_cpus: Vec::new(),
            placement: defaults::PLACEMENT,
            scheduler: defaults::SCHEDULER,
            fifo_priority: None,
            mlockall: false,
            timer_slack_ns: defaults::TIMER_SLACK_NS,
            controller_cpu_quota: None,
            nice: defaults::CHAIN_NICE,
            idle_states: defaults::IDLE_STATES,
        }
    }
}
