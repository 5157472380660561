//! The run configuration: one serde type carrying every parameter of a run, validated in
//! one place ([`RunConfig::validate`]).
//!
//! The supervisor builds it (from flags today, from a TOML file later), validates it and
//! hands the same value to every process it launches, so no process re-derives a
//! parameter on its own.

use crate::params::{JointGains, LinkParams, MotorParams};
use crate::{presets, MAX_JOINTS};
use serde::{Deserialize, Serialize};

/// τ̄'s place among the torque law's gains (the input limit of a torque run).
const TAU_MAX: usize = crate::kinds::gain_index(LawKind::Torque, "tau_max_nm");

mod checks;
pub use checks::{fifo_spinners, CHECKS, MAX_STEP_TIMES_RATE, MAX_V_MAX_V, MIN_HOLD_PERIODS};

/// The defaults of a run that are not the paper's (those are in [`presets`]): the one
/// place they are written; `RunConfig::paper`, the `Default` impls and the command-line
/// flags all read them.
pub mod defaults {
    /// Control rate [Hz]
    pub const RATE_HZ: u32 = 1000;
    /// RK4 sub-steps per period at the default rate ([`substeps_for`] of [`RATE_HZ`])
    pub const SUBSTEPS: u32 = 10;
    /// The longest RK4 sub-step a run takes unless `--substeps` says otherwise [ns]:
    /// 100 µs, 0.16 of the paper's motors' L/R (doubling the sub-steps at 1 kHz changes
    /// the RMS figures by less than 1e-6 relative).
    pub const MAX_SUBSTEP_NS: u64 = 100_000;

    /// The default sub-steps at `rate_hz`: one per [`MAX_SUBSTEP_NS`] of the period, so
    /// the plant's work per second does not grow with the rate (10 at 1 kHz, 1 at
    /// 10 kHz, 1 000 at 10 Hz). A fixed 10 made `run --rate-hz 10000` spend ≈ 40 µs of
    /// every 100 µs period in the plant's physics and miss 88–96 % of its periods.
    pub const fn substeps_for(rate_hz: u32) -> u32 {
        let period_ns = 1_000_000_000 / if rate_hz == 0 { 1 } else { rate_hz as u64 };
        // At most 10 000 (1 Hz); 0 only above 1 GHz, where one sub-step is all there is.
        let n = period_ns.div_ceil(MAX_SUBSTEP_NS) as u32;
        if n == 0 {
            1
        } else {
            n
        }
    }
    const _: () = assert!(substeps_for(RATE_HZ) == SUBSTEPS);
    /// Joints of the arm (the paper's two links)
    pub const JOINTS: usize = 2;
    /// Consecutive deadline misses before the plant's watchdog applies 0 V, and the
    /// periods a dead controller's last voltage is held before the fallback, at the
    /// paper's rate [periods]; at other rates [`watchdog_periods`] scales them to the
    /// same time
    pub const MISS_LIMIT: u32 = 20;
    /// The deadline-miss fraction above which a realtime run ends "degraded" (exit
    /// status 3) when `max_miss_fraction` is not set: about twice the worst pooled timer
    /// floor `supervisor bench` measured on the development VM at 1–10 kHz (0.29 % of
    /// periods late at 10 kHz on a noisy hour; 0.00–0.20 % at 1–2 kHz), so a run on a
    /// sound box stays under it and one beside a CPU hog (0.96 % measured) does not
    pub const MAX_MISS_FRACTION: f64 = 0.005;
    /// The time the watchdogs' defaults stand for [s]: at 1 kHz the 20 periods above.
    /// A count of periods alone shrinks with the rate: at 10 kHz 20 periods are 2 ms, and
    /// this kind of host stalls one process for that long at times (a healthy controller
    /// at 10 kHz was declared failed and killed after a 2-ms stall, measured)
    pub const WATCHDOG_S: f64 = 0.020;
    /// The default plant watchdog and hold at `rate_hz` [periods]: [`WATCHDOG_S`] of
    /// periods, and never fewer than [`MISS_LIMIT`] (20 at 1 kHz and below, 200 at 10 kHz)
    pub fn watchdog_periods(rate_hz: u32) -> u32 {
        ((WATCHDOG_S * rate_hz as f64).round() as u32).max(MISS_LIMIT)
    }
    /// Spin budget of `--wake spin` [µs]
    pub const SPIN_BUDGET_US: u32 = 50;
    /// Timer slack of every process [ns]
    pub const TIMER_SLACK_NS: u64 = 1;
    /// Nice value of the chain's processes when not under SCHED_FIFO (`rt.nice`): a
    /// process the host starts meanwhile (a shell's fork, 50 `supervisor status`
    /// clients) is placed on the idle-looking chain core and, at nice 0, delayed the
    /// plant's wake-up by up to 28 ms (issue 36 #12: 60–85 misses in a 7-s run against
    /// 6–9 at −10, alternated).
    pub const CHAIN_NICE: i32 = -10;
    /// Damping gain of the damping fallback [V·s/rad]
    pub const DAMPING_V_S_PER_RAD: f64 = 10.0;
    /// The clock of `supervisor run` and of a stack file that does not name one
    /// (`RunConfig::paper` is lockstep: the in-process numbers)
    pub const MODE: super::ClockMode = super::ClockMode::Realtime;
    /// The reference of a run that names none (the paper's Section D)
    pub const SCENARIO: super::Scenario = super::Scenario::Tracking;
    /// The law of a joint that names none: law (24)
    pub const LAW: super::LawKind = super::LawKind::Pbvc1;
    /// How the processes wait for each other
    pub const WAKE: super::WakeMode = super::WakeMode::Blocking;
    /// Where the processes run (resolved by `RunConfig::placement`)
    pub const PLACEMENT: super::Placement = super::Placement::Auto;
    /// The lowest rate at which `placement = auto` splits the chain over two cores
    /// ([`super::Placement::Split`]) [Hz]: measured better at 10 kHz (loop p50 32
    /// against 48 µs, fewer misses), p50 better and misses alike at 5 kHz, worse at 1
    /// and 2 kHz (an idle core's deeper sleep costs the cross-core wake-up).
    pub const SPLIT_FROM_HZ: u32 = 5000;
    /// The scheduling class of the chain (resolved at launch by
    /// `RunConfig::resolve_scheduler`)
    pub const SCHEDULER: super::Scheduler = super::Scheduler::Auto;
    /// The SCHED_FIFO priority of the chain when none is given (the plant runs one
    /// above): ros2_control's controller manager takes 50 where it may, and the
    /// kernel's threaded interrupt handlers also run at 50, so a device's interrupt
    /// thread is not starved by the loop.
    pub const FIFO_PRIORITY: u8 = 50;
    /// How deep the cores may sleep while a realtime run lasts (resolved at launch by
    /// `RunConfig::resolve_idle_states`)
    pub const IDLE_STATES: super::IdleStates = super::IdleStates::Auto;
    /// What a joint gets once a dead controller's hold runs out
    pub const FALLBACK: super::Fallback = super::Fallback::Zero;
}

pub use crate::kinds::{
    external_code, law_code_of, LawId, LawKind, Scenario, BUILTIN_LAWS, EXTERNAL_CODE_BIT,
    MAX_LAW_NAME,
};

/// The external disturbance φ(t) injected at the motor input (at the joint torque in
/// torque mode), the same signal on every joint (Assumption 2, Fig. 4).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "lowercase", deny_unknown_fields)]
pub enum Disturbance {
    /// φ ≡ 0.
    None,
    /// Linear chirp φ(t) = A sin(2π (f0 t + (f1 − f0) t² / (2 T))), T the run's duration.
    Chirp {
        /// Amplitude A [V] (voltage laws) or [N·m] (torque law)
        amplitude: f64,
        /// Frequency at t = 0 [Hz]
        f0_hz: f64,
        /// Frequency at t = T [Hz]
        f1_hz: f64,
    },
}

impl std::fmt::Display for Disturbance {
    /// In words: "no disturbance", "chirp 3 V from 0.1 to 2 Hz".
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Disturbance::None => write!(f, "no disturbance"),
            Disturbance::Chirp {
                amplitude,
                f0_hz,
                f1_hz,
            } => write!(
                f,
                "chirp of amplitude {amplitude} from {f0_hz} to {f1_hz} Hz"
            ),
        }
    }
}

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
    fn said(words: String) -> Self {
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

/// A controller swap scripted into a run: at `at_s`, joint `joint` gets a new
/// controller process running `law` (started in shadow, switched bumplessly).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScriptedSwap {
    /// When the swap is requested [s of simulated time]
    pub at_s: f64,
    /// The joint
    pub joint: usize,
    /// The new controller's law: `pbvc1`, `pbvc2`, or an external law, whose `exec`
    /// must then be given (a stack file's `law = "pid-bemf"`)
    pub law: LawId,
    /// Its executable when not the stack's own `controller` (see [`JointConfig::exec`])
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub exec: Option<std::path::PathBuf>,
}

/// What a joint gets once its controller is gone and no standby can take over.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
#[serde(rename_all = "lowercase")]
pub enum Fallback {
    /// 0 V: the motor is shorted through its driver and the back-EMF brakes it.
    Zero,
    /// V = −b q̇ with b = `damping_v_s_per_rad`: active damping, no position control.
    Damping,
}

impl std::fmt::Display for Fallback {
    /// As an event says it: "the fallback 0 V", "the fallback V = −b q̇".
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Fallback::Zero => "the fallback 0 V",
            Fallback::Damping => "the fallback V = −b q̇",
        })
    }
}

/// When each command acts on the arm (`plant::actuation`).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ActuationConfig {
    /// Realtime: `tick` (the default and the paper's sampled loop: command k acts over
    /// the whole period it answers, however late in it it arrived) or `arrival` (from
    /// the instant the plant receives it, the previous input until then, as on
    /// hardware: the loop's latency acts on the arm).
    #[serde(default)]
    pub realtime: ActuationMode,
    /// Lockstep and `simulate`: an emulated latency from state k to its command's
    /// arrival (none: the zero-order hold of the paper)
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub emulate: Option<LatencyEmulation>,
}

impl ActuationConfig {
    /// Whether it is the default (the paper's: every command at its tick).
    pub fn is_default(&self) -> bool {
        *self == Self::default()
    }
}

/// [`ActuationConfig::realtime`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
#[serde(rename_all = "lowercase")]
pub enum ActuationMode {
    /// A command acts over the whole period it answers (zero-order hold)
    #[default]
    Tick,
    /// A command acts from its arrival at the plant
    Arrival,
}

/// What a command that arrives after the next tick does.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
#[serde(rename_all = "lowercase")]
pub enum LateCommand {
    /// It acts when it arrives (a transport delay; delays of several periods)
    Apply,
    /// It is dropped and the previous input stays, as the realtime plant does with a
    /// command past its deadline
    Drop,
}

/// An emulated latency (lockstep and `simulate`): command k arrives `delay_us` +
/// U[0, `jitter_us`) after t_k (seeded), or after the delay period k of a realtime
/// run's `periods.csv` had (`profile`, in order, cycled). The same settings give the
/// same trace, bit for bit.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LatencyEmulation {
    /// Fixed delay [µs] (may exceed a period)
    #[serde(default)]
    pub delay_us: f64,
    /// Uniform jitter on top of it [µs]
    #[serde(default)]
    pub jitter_us: f64,
    /// The jitter's seed
    #[serde(default = "LatencyEmulation::default_seed")]
    pub seed: u64,
    /// A realtime run's `periods.csv` (or its directory): each period's delay from
    /// its tick to its command's receipt by the plant, replayed in order (then again)
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub profile: Option<std::path::PathBuf>,
    /// A command later than the next tick: `apply` or `drop` (default: `drop` with a
    /// profile, what the realtime plant did; `apply` otherwise)
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub late: Option<LateCommand>,
}

impl LatencyEmulation {
    fn default_seed() -> u64 {
        1
    }

    /// A fixed delay of `delay_us`.
    pub fn fixed(delay_us: f64) -> Self {
        LatencyEmulation {
            delay_us,
            jitter_us: 0.0,
            seed: Self::default_seed(),
            profile: None,
            late: None,
        }
    }

    /// What a late command does ([`Self::late`] or its default).
    pub fn late(&self) -> LateCommand {
        self.late.unwrap_or(if self.profile.is_some() {
            LateCommand::Drop
        } else {
            LateCommand::Apply
        })
    }
}

/// The longest emulated delay [periods]: the plant's delay line holds this many
/// commands in flight.
pub const MAX_EMULATED_DELAY_PERIODS: f64 = 1000.0;

/// Failover policy for controller processes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FailoverConfig {
    /// Run a hot standby controller per joint, ready to take over within the period
    pub standby: bool,
    /// Without a standby: periods the last voltage is held before the fallback applies
    /// (and a controller silent that long is declared failed); none: 20 ms of periods,
    /// at least 20 ([`defaults::watchdog_periods`], [`RunConfig::hold_periods`])
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub hold_periods: Option<u32>,
    /// The fallback after the hold
    pub fallback: Fallback,
    /// Damping gain b of `Fallback::Damping` [V·s/rad]
    pub damping_v_s_per_rad: f64,
    /// Respawn a dead controller (as a shadow) and hand it the joint back bumplessly
    pub restart: bool,
    /// The largest |command − applied command| a replacement's last commands as a shadow
    /// may show for it to take over [V] (the supervisor's `roles` module has the rule);
    /// none: 4 × the largest period-to-period change between two own answers of the joint's
    /// controller (held and fallback periods left out), at least 1 % of the
    /// voltage limit
    #[serde(default)]
    pub swap_bump_v: Option<f64>,
    /// Warm spare controller processes, started at launch and again after each is used,
    /// that a swap, a restart or a standby takes instead of starting a process (no
    /// fork, exec or node creation in its window); none: one per joint (a swap per
    /// joint at a time). 0 starts every controller as a process. Voltage laws only.
    #[serde(default)]
    pub spares: Option<u32>,
    /// Warm spares kept of each controller executable a joint starts with
    /// (`joints[i].exec`), as `spares` keeps of the stack's own: a swap to it
    /// (`supervisor swap --exec`, on any joint), a restart or a standby of a joint that
    /// runs it takes one. The executable must be written with an SDK (Rust's
    /// `controller::sdk::run`, Python's `edrm.run`: they speak the spare protocol);
    /// none: one per joint that starts with it
    #[serde(default)]
    pub exec_spares: Option<u32>,
    /// Controller executables no joint starts with that the run keeps warm spares of
    /// from its launch (`failover.exec_spares` of each, default one), so that their
    /// first swap starts no process either; each is asked its law (`EXE --describe`)
    /// at the launch and must say `"spares": true`. In a running stack, `supervisor
    /// swap --exec EXE --prepare N` does the same.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub spares_exec: Vec<std::path::PathBuf>,
}

impl Default for FailoverConfig {
    fn default() -> Self {
        FailoverConfig {
            standby: false,
            hold_periods: None,
            fallback: defaults::FALLBACK,
            damping_v_s_per_rad: defaults::DAMPING_V_S_PER_RAD,
            restart: false,
            swap_bump_v: None,
            spares: None,
            exec_spares: None,
            spares_exec: Vec::new(),
        }
    }
}

/// Every parameter of a run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RunConfig {
    /// Names this run's IPC services, so that two stacks on one machine never meet.
    /// ASCII letters, digits, `-` and `_`, at most 32 characters.
    pub run_id: String,
    /// Reference trajectory.
    pub scenario: Scenario,
    /// Plant clock.
    pub mode: ClockMode,
    /// Control rate [Hz]; the period 1e9 / rate_hz must be a whole number of ns.
    pub rate_hz: u32,
    /// Run length [s].
    pub duration_s: f64,
    /// RK4 sub-steps per control period. 10 at 1 kHz (100 µs sub-steps, 0.16 L/R) is
    /// the default: doubling it changes the RMS figures by less than 1e-6 relative.
    pub substeps: u32,
    /// Voltage limit: the applied voltage is clamped to ±v_max_v [V] (voltage laws).
    pub v_max_v: f64,
    /// External disturbance at the plant input.
    pub disturbance: Disturbance,
    /// Initial position of every joint [rad]; velocities and currents start at 0.
    pub initial_q_rad: f64,
    /// Window [from, to] of the RMS criterion (44) [s], clipped to the run's length.
    pub rms_window_s: [f64; 2],
    /// Consecutive realtime deadline misses after which the plant applies 0 V and
    /// reports a fault; none: 20 ms of periods, at least 20
    /// ([`defaults::watchdog_periods`], [`RunConfig::miss_limit_periods`])
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub miss_limit: Option<u32>,
    /// Realtime: a run whose deadline-miss fraction exceeds this ends "degraded" (a
    /// fault; none: [`defaults::MAX_MISS_FRACTION`], [`RunConfig::miss_bound`])
    #[serde(default)]
    pub max_miss_fraction: Option<f64>,
    /// How every process waits for messages.
    pub wake: WakeMode,
    /// Spin budget of `WakeMode::Spin` [µs].
    pub spin_budget_us: u32,
    /// CPU pinning, scheduling, memory locking and timer slack.
    pub rt: RtConfig,
    /// Controller swaps scripted into the run, in any order.
    pub swaps: Vec<ScriptedSwap>,
    /// What happens when a controller process dies or stops answering.
    pub failover: FailoverConfig,
    /// When each command acts on the arm: at the tick (default), at its arrival
    /// (realtime), or after an emulated latency (lockstep, `simulate`).
    #[serde(default, skip_serializing_if = "ActuationConfig::is_default")]
    pub actuation: ActuationConfig,
    /// Where the arm's links come from: each joint's `link` (the paper's planar arm,
    /// the default) or a URDF (`arm.urdf`, issue 42).
    #[serde(default, skip_serializing_if = "ArmConfig::is_planar")]
    pub arm: ArmConfig,
    /// The arm's joints, base first (their number is the joint count): each one's link,
    /// motor, law and gains.
    pub joints: Vec<JointConfig>,
}

/// The arm's rigid-body model.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ArmConfig {
    /// A spatial serial arm from this URDF file, in place of the planar arm of the
    /// joints' `link`s: its moving joints, base first, are the stack's `[[joints]]`
    /// (one each, with its motor, law and gains; no `link`). A relative path in a stack
    /// file is taken from the file's directory (`--set arm.urdf=` from the current
    /// directory); the supervisor makes it absolute.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub urdf: Option<std::path::PathBuf>,
    /// The URDF's joint positions that the stack's q = 0 stands for, one per joint
    /// [rad] (default: the URDF's zero): the stack's q, its reference, its trace and
    /// every law measure from here, so the paper's reference (0 to 1 or 2 rad) can run
    /// inside a joint whose limits exclude 0 (the Panda's fourth joint, in
    /// [−3.07, −0.07] rad). A joint-encoder zero, in the model only.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub home_rad: Vec<f64>,
}

impl ArmConfig {
    /// The paper's planar arm, of the joints' links.
    pub fn is_planar(&self) -> bool {
        self.urdf.is_none()
    }

    /// Joint `j`'s home [rad] (0 where none is given).
    pub fn home_of(&self, j: usize) -> f64 {
        self.home_rad.get(j).copied().unwrap_or(0.0)
    }
}

/// One joint of the arm.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct JointConfig {
    /// The law in charge at the start: `pbvc1` or `pbvc2` (joints may differ), or
    /// `torque` (law (45) is centralised: every joint or none), or the name of an
    /// external law, whose controller `exec` names.
    pub law: LawId,
    /// The link this joint moves, on a planar arm; none when the arm is a URDF's
    /// (`arm.urdf`), which holds the links.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub link: Option<LinkParams>,
    /// The DC motor driving it (voltage laws).
    pub motor: MotorParams,
    /// Its gains for every law (a swap may pick another law).
    pub gains: JointGains,
    /// The executable of its controller when not the stack's own `controller`: one that
    /// speaks the controller protocol (the Rust SDK `controller::sdk`, or the Python
    /// `edrm` package) and runs `law` (it is started with `--law`, and refuses another).
    /// It drives the joint from the start, and its standbys and restarts run it too.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub exec: Option<std::path::PathBuf>,
    /// Gain overrides `NAME=VALUE,…` passed to `exec` as its `--gains` (an external
    /// law's gains are its own: its `--describe` lists them, with their ranges)
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub exec_gains: Option<String>,
}

impl JointConfig {
    /// Joint `j` of the paper's arm (Tables 1–3/5; joints beyond the second repeat link
    /// 2), run by `law`.
    pub fn paper(scenario: Scenario, law: LawKind, j: usize) -> JointConfig {
        JointConfig {
            law: law.into(),
            link: Some(presets::links(j + 1)[j]),
            motor: presets::MOTOR,
            gains: presets::joint_gains(scenario, j),
            exec: None,
            exec_gains: None,
        }
    }
}

/// The paper's arm with `joints` joints, every one run by `law`.
pub fn paper_joints(scenario: Scenario, law: LawKind, joints: usize) -> Vec<JointConfig> {
    (0..joints)
        .map(|j| JointConfig::paper(scenario, law, j))
        .collect()
}

/// A configuration that passed [`RunConfig::validate`] — the only way to make one
/// ([`RunConfig::into_valid`], [`RunConfig::load`]) — and what every run, process and
/// bench takes. It reads as the configuration it holds; to change it, take that out
/// ([`ValidConfig::into_inner`]) and validate again.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(transparent)]
pub struct ValidConfig(RunConfig);

impl std::ops::Deref for ValidConfig {
    type Target = RunConfig;
    fn deref(&self) -> &RunConfig {
        &self.0
    }
}

impl ValidConfig {
    /// The configuration, to change and validate again.
    pub fn into_inner(self) -> RunConfig {
        self.0
    }
}

/// A configuration a run cannot start with; the message says what to change.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum ConfigError {
    /// A number is out of its range.
    #[error("{field} = {value} is invalid: {advice}")]
    OutOfRange {
        /// The offending field, as the flag or config key names it
        field: String,
        /// Its value, printed
        value: String,
        /// What to do instead
        advice: String,
    },
    /// A configuration file could not be read or parsed.
    #[error("cannot load the run configuration {path}: {detail}")]
    File {
        /// The file
        path: String,
        /// Why
        detail: String,
    },
}

/// Whom a published state wakes ([`RunConfig::state_wakes`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct StateWakes {
    /// The controllers' event
    pub controllers: bool,
    /// The supervisor's event
    pub supervisor: bool,
}

/// The fewest periods a swap takes from its request to the new controller in charge:
/// its warm-up and the roster's lead (`supervision::roles::WARM_PERIODS` +
/// `SWITCH_LEAD`, checked against this at compile time). A scripted swap must have them
/// before the run's end, and after the joint's previous scripted swap.
pub const MIN_SWAP_PERIODS: u64 = 12;
/// The most scripted swaps a run takes.
pub const MAX_SCRIPTED_SWAPS: usize = 1000;

/// The most periods a run may have (duration × rate): 83 min at 1 kHz.
pub const MAX_PERIODS: u64 = 5_000_000;

/// The largest `--hold-periods` and `--miss-limit` accepted [periods].
pub const MAX_WATCHDOG_PERIODS: u32 = 100_000;

/// A value outside its range: the field, the value and what would do.
pub fn out_of_range(
    field: impl Into<String>,
    value: impl ToString,
    advice: impl Into<String>,
) -> ConfigError {
    ConfigError::OutOfRange {
        field: field.into(),
        value: value.to_string(),
        advice: advice.into(),
    }
}

fn positive(field: &str, v: f64) -> Result<(), ConfigError> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(out_of_range(
            field,
            v,
            "it must be a finite number greater than 0",
        ))
    }
}

/// The name of a run's laws from each joint's, in joint order: each law once, joined
/// by `+` (`pbvc1`, `pbvc1+pbvc2`).
pub fn laws_name_of<'a>(laws: impl IntoIterator<Item = &'a str>) -> String {
    let mut names: Vec<&str> = Vec::new();
    for l in laws {
        if !names.contains(&l) {
            names.push(l);
        }
    }
    names.join("+")
}

impl RunConfig {
    /// The paper's experiment for a scenario and law: Tables 1–3/5, 1 kHz, 15 s, no
    /// disturbance, ±40 V, lockstep clock.
    pub fn paper(scenario: Scenario, law: LawKind) -> Self {
        RunConfig {
            run_id: "edrm".to_string(),
            scenario,
            mode: ClockMode::Lockstep,
            rate_hz: defaults::RATE_HZ,
            duration_s: presets::DURATION_S,
            substeps: defaults::SUBSTEPS,
            v_max_v: presets::V_MAX_V,
            disturbance: Disturbance::None,
            initial_q_rad: presets::INITIAL_Q_RAD,
            rms_window_s: presets::RMS_WINDOW_S,
            miss_limit: None,
            max_miss_fraction: None,
            wake: defaults::WAKE,
            spin_budget_us: defaults::SPIN_BUDGET_US,
            rt: RtConfig::default(),
            swaps: Vec::new(),
            failover: FailoverConfig::default(),
            actuation: ActuationConfig::default(),
            arm: ArmConfig::default(),
            joints: paper_joints(scenario, law, defaults::JOINTS),
        }
    }

    /// Number of joints.
    pub fn joints(&self) -> usize {
        self.joints.len()
    }

    /// The law joint `j` starts with.
    pub fn law_of(&self, j: usize) -> LawId {
        self.joints
            .get(j)
            .map_or(defaults::LAW.into(), |jc| jc.law.clone())
    }

    /// The built-in law joint `j` starts with; none for an external law (its controller
    /// runs in its own executable, so nothing in-process can run it).
    pub fn builtin_law_of(&self, j: usize) -> Option<LawKind> {
        self.law_of(j).builtin()
    }

    /// Whether the plant takes motor voltages (laws (24)/(33)) rather than joint torques
    /// (law (45), every joint); the checks make the joints agree.
    pub fn voltage_input(&self) -> bool {
        self.law_of(0).is_voltage_law()
    }

    /// Sets every joint's law.
    pub fn set_law(&mut self, law: LawKind) {
        for jc in &mut self.joints {
            jc.law = law.into();
        }
    }

    /// The links of a planar arm, base first; none when the arm is a URDF's or a joint
    /// lacks its link (which the checks refuse).
    pub fn planar_links(&self) -> Option<Vec<LinkParams>> {
        if !self.arm.is_planar() {
            return None;
        }
        self.joints.iter().map(|jc| jc.link).collect()
    }

    /// A name for the laws of the run: `pbvc1`, or `pbvc1+pbvc2` when joints differ.
    pub fn laws_name(&self) -> String {
        laws_name_of(self.joints.iter().map(|jc| jc.law.name()))
    }

    /// Control period [s].
    pub fn period_s(&self) -> f64 {
        1.0 / self.rate_hz as f64
    }

    /// Control period [ns].
    pub fn period_ns(&self) -> u64 {
        1_000_000_000 / self.rate_hz as u64
    }

    /// Realtime: the absolute time [ns] by which the supervisor forwards the command
    /// answering the state of period k whose deadline is `deadline_ns`, holding the
    /// joints that did not answer: 80 % into the period, leaving a fifth of it for the
    /// hop to the plant, whose own deadline for that command is `deadline_ns + period`.
    pub fn forward_by_ns(&self, deadline_ns: u64) -> u64 {
        deadline_ns + self.period_ns() - self.period_ns() / 5
    }

    /// Whom the plant wakes for the state of the period whose deadline is `deadline_ns`,
    /// published at `publish_ns` (`last`: the run's final state), in realtime:
    /// - nobody for an *overdue* state, published a period or more after its deadline
    ///   (after a stall of the plant or its CPU): its command is a miss whoever answers,
    ///   and waking the chain for each state of the backlog would take the CPU from the
    ///   plant and stretch one stall into a longer burst (the final state still wakes
    ///   them, so they see the end);
    /// - the controllers otherwise; the supervisor only if the state came out after its
    ///   forward deadline (it must hold and forward at once): it is woken by the
    ///   controllers' commands and its own deadline, and waking it for every state would
    ///   add a wake-up to every period.
    ///
    /// In lockstep (no deadlines) both are woken for every state.
    pub fn state_wakes(&self, deadline_ns: u64, publish_ns: u64, last: bool) -> StateWakes {
        if self.mode == ClockMode::Lockstep {
            return StateWakes {
                controllers: true,
                supervisor: true,
            };
        }
        let overdue = publish_ns >= deadline_ns + self.period_ns();
        let controllers = !overdue || last;
        StateWakes {
            controllers,
            supervisor: controllers && publish_ns >= self.forward_by_ns(deadline_ns),
        }
    }

    /// The placement in effect: [`Placement::Auto`] resolved for the clock and wake modes.
    pub fn placement(&self) -> Placement {
        match (self.rt.placement, self.mode, self.wake) {
            // Lockstep is about throughput and exact numbers, not latency: the loop runs
            // flat out, and on one core a shadow controller could not keep pace with it.
            (Placement::Auto, ClockMode::Lockstep, _) => Placement::Os,
            (Placement::Auto, _, WakeMode::Poll) => Placement::Os,
            (Placement::Auto, _, _) if self.rate_hz >= defaults::SPLIT_FROM_HZ => Placement::Split,
            (Placement::Auto, _, _) => Placement::OneCore,
            (p, _, _) => p,
        }
    }

    /// Why this run would not take SCHED_FIFO under `scheduler = auto`, whatever the
    /// permissions: None if it would.
    pub fn fifo_unsuited(&self) -> Option<&'static str> {
        if self.mode == ClockMode::Lockstep {
            return Some("a lockstep run is CPU-bound and would hold its cores under SCHED_FIFO");
        }
        match self.wake {
            WakeMode::Poll => {
                Some("busy polling under SCHED_FIFO trips the kernel's RT throttling")
            }
            WakeMode::Spin if self.spinners_share_a_core() => {
                Some("spinners at one SCHED_FIFO priority on one core starve each other")
            }
            _ => None,
        }
    }

    /// Whether processes of this run spin (`--wake spin`, realtime) on a core they share
    /// with others of the chain: every placement but `os` shares one.
    pub fn spinners_share_a_core(&self) -> bool {
        self.wake == WakeMode::Spin
            && self.mode == ClockMode::Realtime
            && self.placement() != Placement::Os
    }

    /// Resolves `rt.scheduler` at launch, given whether this process may run SCHED_FIFO
    /// at the plant's priority (`fifo_permitted`): `auto` becomes `fifo` (at
    /// `rt.fifo_priority`, default [`defaults::FIFO_PRIORITY`]) where permitted and
    /// suited ([`RunConfig::fifo_unsuited`]), else `normal`; `fifo` gets its default
    /// priority. Returns what was chosen and why (the launch log, `doctor`).
    /// A `rt.fifo_priority` given asks for SCHED_FIFO (what `--rt-priority` always
    /// did); `normal` with one is refused by the checks.
    pub fn resolve_scheduler(&mut self, fifo_permitted: bool) -> LaunchChoice {
        let unsuited = self.fifo_unsuited();
        // Ok(why SCHED_FIFO) or Err(why not).
        let fifo = match self.rt.scheduler {
            Scheduler::Normal => {
                return LaunchChoice::said(format!(
                    "SCHED_OTHER at nice {} (asked for)",
                    self.rt.nice
                ))
            }
            Scheduler::Fifo => Ok("asked for"),
            Scheduler::Auto if self.rt.fifo_priority.is_some() => Ok("asked for"),
            Scheduler::Auto => match unsuited {
                Some(why) => Err(why),
                None if !fifo_permitted => Err("this process may not use it (needs root, CAP_SYS_NICE or `ulimit -r 51`); under SCHED_FIFO a process the host starts on the chain's core waits instead of delaying the plant (BENCHMARKS.md, \"Rates above 1 kHz\")"),
                None => Ok("auto: permitted"),
            },
        };
        let rt = &mut self.rt;
        match fifo {
            Ok(why) => {
                rt.scheduler = Scheduler::Fifo;
                let p = *rt.fifo_priority.get_or_insert(defaults::FIFO_PRIORITY);
                LaunchChoice::said(format!(
                    "SCHED_FIFO {p}, the plant {} ({why})",
                    p.saturating_add(1)
                ))
            }
            Err(why_not) => {
                rt.scheduler = Scheduler::Normal;
                // A lockstep run is CPU-bound: at the chain's nice −10 it takes its cores
                // from everything else, its own records' writer and control desk
                // included (measured: beside a second lockstep run, a run's events.log
                // stayed empty for over 60 s). Its numbers do not depend on timing, so it
                // runs at nice 0 unless asked otherwise (`--scheduler normal --nice N`).
                if self.mode == ClockMode::Lockstep {
                    rt.nice = rt.nice.max(0);
                }
                LaunchChoice {
                    words: format!(
                        "SCHED_OTHER at nice {} (auto: not SCHED_FIFO: {why_not})",
                        rt.nice
                    ),
                    // Suited, so only the permission was missing.
                    not_permitted: unsuited.is_none(),
                }
            }
        }
    }

    /// Resolves `rt.idle_states` at launch, given whether this process may hold the
    /// kernel's CPU-latency request (`permitted`): `auto` becomes `shallow` for a
    /// realtime run where permitted, else `os` (a lockstep run is CPU-bound: its cores do
    /// not idle). `shallow` asked for stays (the host check refuses it where it cannot
    /// be held). Returns what was chosen and why.
    pub fn resolve_idle_states(&mut self, permitted: bool) -> LaunchChoice {
        let chosen = |words: &str| LaunchChoice::said(words.to_string());
        match self.rt.idle_states {
            IdleStates::Shallow => chosen("shallow (asked for)"),
            IdleStates::Os => chosen("the OS's (asked for)"),
            IdleStates::Auto if self.mode == ClockMode::Lockstep => {
                self.rt.idle_states = IdleStates::Os;
                chosen("the OS's (auto: a lockstep run does not idle)")
            }
            IdleStates::Auto if permitted => {
                self.rt.idle_states = IdleStates::Shallow;
                chosen("shallow (auto: permitted)")
            }
            IdleStates::Auto => {
                self.rt.idle_states = IdleStates::Os;
                LaunchChoice {
                    words: "the OS's (auto: not shallow: this process may not open /dev/cpu_dma_latency, which needs root; a halted core costs each wake-up to it several µs, BENCHMARKS.md \"Idle states\")".to_string(),
                    not_permitted: true,
                }
            }
        }
    }

    /// The bound on joint j's plant input: ±`v_max_v` [V] for the voltage laws, the
    /// torque law's τ̄_j [N·m] in torque mode. The supervisor clamps to it, and the plant
    /// clamps again (defence in depth).
    pub fn input_limit(&self, j: usize) -> f64 {
        if self.voltage_input() {
            self.v_max_v
        } else {
            self.joints
                .get(j)
                .map_or(0.0, |jc| jc.gains.law(LawKind::Torque)[TAU_MAX])
        }
    }

    /// The warm spares the run keeps ([`FailoverConfig::spares`], default one per
    /// joint; none for the centralised torque law, which is never swapped).
    pub fn spares(&self) -> usize {
        if !self.voltage_input() {
            return 0;
        }
        self.failover.spares.map_or(self.joints(), |n| n as usize)
    }

    /// The warm spares kept of each controller executable a joint starts with
    /// (`failover.exec_spares`): the executable, the law it runs (the joint's), how
    /// many; each executable once, in the order of the joints.
    pub fn exec_spare_pools(&self) -> Vec<(std::path::PathBuf, LawId, usize)> {
        if !self.voltage_input() {
            return Vec::new();
        }
        let mut pools: Vec<(std::path::PathBuf, LawId, usize)> = Vec::new();
        for j in &self.joints {
            let Some(exe) = &j.exec else { continue };
            match pools.iter_mut().find(|p| &p.0 == exe) {
                Some(p) => p.2 += 1,
                None => pools.push((exe.clone(), j.law.clone(), 1)),
            }
        }
        if let Some(n) = self.failover.exec_spares {
            for p in &mut pools {
                p.2 = n as usize;
            }
        }
        pools.retain(|p| p.2 > 0);
        pools
    }

    /// The executables of `failover.spares_exec` that no joint starts with (a joint's
    /// executable has its pool already, [`Self::exec_spare_pools`]), each once, with how
    /// many spares each keeps (`failover.exec_spares`, default one); their laws are
    /// asked at the launch. None for the centralised torque law.
    pub fn extra_spare_executables(&self) -> Vec<(std::path::PathBuf, usize)> {
        if !self.voltage_input() {
            return Vec::new();
        }
        let n = self.failover.exec_spares.map_or(1, |n| n as usize);
        let mut out: Vec<(std::path::PathBuf, usize)> = Vec::new();
        for exe in &self.failover.spares_exec {
            let started = self.joints.iter().any(|j| j.exec.as_ref() == Some(exe));
            if !started && !out.iter().any(|(e, _)| e == exe) && n > 0 {
                out.push((exe.clone(), n));
            }
        }
        out
    }

    /// The deadline-miss fraction above which the run is degraded: `max_miss_fraction`,
    /// else [`defaults::MAX_MISS_FRACTION`].
    pub fn miss_bound(&self) -> f64 {
        self.max_miss_fraction
            .unwrap_or(defaults::MAX_MISS_FRACTION)
    }

    /// The plant's watchdog [periods]: `miss_limit`, else 20 ms of this run's periods
    /// (at least 20).
    pub fn miss_limit_periods(&self) -> u32 {
        self.miss_limit
            .unwrap_or_else(|| defaults::watchdog_periods(self.rate_hz))
    }

    /// The hold of a joint whose controller went silent, and the silence that declares
    /// it failed [periods]: `failover.hold_periods`, else 20 ms of this run's periods
    /// (at least 20).
    pub fn hold_periods(&self) -> u32 {
        self.failover
            .hold_periods
            .unwrap_or_else(|| defaults::watchdog_periods(self.rate_hz))
    }

    /// Number of control periods in the run.
    pub fn periods(&self) -> u64 {
        (self.duration_s * self.rate_hz as f64).round() as u64
    }

    /// Time of period k [s], computed from k (not accumulated) so it is exact and the
    /// same in every process.
    pub fn time_of(&self, k: u64) -> f64 {
        k as f64 / self.rate_hz as f64
    }

    /// This configuration, validated.
    pub fn into_valid(self) -> Result<ValidConfig, ConfigError> {
        self.validate()?;
        Ok(ValidConfig(self))
    }

    /// Reads a configuration the supervisor wrote (JSON) and validates it.
    pub fn load(path: &std::path::Path) -> Result<ValidConfig, ConfigError> {
        let err = |detail: String| ConfigError::File {
            path: path.display().to_string(),
            detail,
        };
        let text = std::fs::read_to_string(path).map_err(|e| err(e.to_string()))?;
        let cfg: RunConfig = serde_json::from_str(&text).map_err(|e| err(e.to_string()))?;
        cfg.into_valid()
    }

    /// Checks every field: the checks of [`checks::CHECKS`], in order, the first failure
    /// returned. Law-specific conditions that need the law's own numerics (Remark 2 for
    /// law (33)) are checked when the law is built, from this configuration, before any
    /// process starts; the host's core ids by `ipc_types::os::rt::check_host`.
    pub fn validate(&self) -> Result<(), ConfigError> {
        for (_, check) in checks::CHECKS {
            check(self)?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_state_wakes_the_controllers_and_the_supervisor_only_when_it_must() {
        let mut c = RunConfig::paper(Scenario::Tracking, LawKind::Pbvc1);
        c.mode = ClockMode::Realtime;
        let (d, t) = (1_000_000_000u64, c.period_ns());
        let w = |publish, last| c.state_wakes(d, publish, last);
        let both = StateWakes {
            controllers: true,
            supervisor: true,
        };
        let controllers = StateWakes {
            controllers: true,
            supervisor: false,
        };
        let nobody = StateWakes {
            controllers: false,
            supervisor: false,
        };
        assert_eq!(w(d + 50_000, false), controllers);
        assert_eq!(w(c.forward_by_ns(d), false), both);
        assert_eq!(w(d + t, false), nobody);
        assert_eq!(w(d + 5 * t, true), both);
        c.mode = ClockMode::Lockstep;
        assert_eq!(c.state_wakes(0, 123, false), both);
    }

    #[test]
    fn paper_config_is_valid() {
        for s in [Scenario::Regulation, Scenario::Tracking] {
            for l in [LawKind::Pbvc1, LawKind::Pbvc2, LawKind::Torque] {
                RunConfig::paper(s, l).validate().unwrap();
            }
        }
    }

    #[test]
    fn rejects_rate_whose_period_is_not_whole_ns() {
        let mut c = RunConfig::paper(Scenario::Tracking, LawKind::Pbvc1);
        c.rate_hz = 3000;
        let e = c.validate().unwrap_err().to_string();
        assert!(e.contains("rate_hz = 3000"), "{e}");
        c.rate_hz = 10_000;
        c.validate().unwrap();
    }

    #[test]
    fn each_executable_a_joint_starts_with_gets_warm_spares_within_the_slots() {
        let mut c = RunConfig::paper(Scenario::Tracking, LawKind::Pbvc1);
        assert!(c.exec_spare_pools().is_empty());
        let pd = LawId::parse("pd").unwrap();
        let exe = std::path::PathBuf::from("/opt/pd");
        for j in 0..2 {
            c.joints[j].exec = Some(exe.clone());
            c.joints[j].law = pd.clone();
        }
        // One per joint that starts with it, each executable once.
        assert_eq!(c.exec_spare_pools(), [(exe.clone(), pd.clone(), 2)]);
        c.failover.exec_spares = Some(1);
        assert_eq!(c.exec_spare_pools(), [(exe.clone(), pd.clone(), 1)]);
        c.failover.exec_spares = Some(0);
        assert!(c.exec_spare_pools().is_empty());
        // With the stack's own spares, at most MAX_JOINTS in all.
        c.failover.exec_spares = Some(MAX_JOINTS as u32);
        let e = c.validate().unwrap_err().to_string();
        assert!(
            e.contains("failover.exec_spares") && e.contains("at most"),
            "{e}"
        );
        c.failover.spares = Some(0);
        assert!(c.validate().is_ok());
    }

    #[test]
    fn executables_no_joint_starts_with_keep_spares_within_the_same_slots() {
        let mut c = RunConfig::paper(Scenario::Tracking, LawKind::Pbvc1);
        let (a, b) = (
            std::path::PathBuf::from("/opt/a"),
            std::path::PathBuf::from("/opt/b"),
        );
        c.failover.spares_exec = vec![a.clone(), b.clone(), a.clone()];
        // Each once, one spare each by default.
        assert_eq!(
            c.extra_spare_executables(),
            [(a.clone(), 1), (b.clone(), 1)]
        );
        // One a joint starts with has its joint's pool already.
        c.joints[0].exec = Some(b.clone());
        c.joints[0].law = LawId::parse("pd").unwrap();
        assert_eq!(c.extra_spare_executables(), [(a.clone(), 1)]);
        // Counted with every other spare: 2 of the stack's + 4 + 4 > 8.
        c.failover.exec_spares = Some(4);
        let e = c.validate().unwrap_err().to_string();
        assert!(
            e.contains("failover.spares_exec") && e.contains("at most 8"),
            "{e}"
        );
        c.failover.exec_spares = Some(3);
        assert!(c.validate().is_ok());
    }

    #[test]
    fn a_scripted_swap_to_an_external_law_needs_its_executable_and_never_brings_45() {
        let mut c = RunConfig::paper(Scenario::Tracking, LawKind::Pbvc1);
        let swap = |law: LawId, exec: Option<&str>| ScriptedSwap {
            at_s: 5.0,
            joint: 0,
            law,
            exec: exec.map(std::path::PathBuf::from),
        };
        c.swaps = vec![swap(LawId::parse("pd").unwrap(), None)];
        let e = c.validate().unwrap_err().to_string();
        assert!(e.contains("name the executable of its controller"), "{e}");
        c.swaps = vec![swap(LawKind::Torque.into(), None)];
        let e = c.validate().unwrap_err().to_string();
        assert!(e.contains("law (45) runs centralised"), "{e}");
        c.swaps = vec![swap(LawId::parse("pd").unwrap(), Some("/opt/pd"))];
        assert!(c.validate().is_ok());
    }

    #[test]
    fn rejects_bad_run_id_and_nonfinite_numbers() {
        let mut c = RunConfig::paper(Scenario::Tracking, LawKind::Pbvc1);
        c.run_id = "a/b".into();
        assert!(c.validate().is_err());
        let mut c = RunConfig::paper(Scenario::Tracking, LawKind::Pbvc1);
        c.v_max_v = f64::NAN;
        assert!(c
            .validate()
            .unwrap_err()
            .to_string()
            .starts_with("v_max_v = NaN"));
        let mut c = RunConfig::paper(Scenario::Tracking, LawKind::Torque);
        c.joints[1].law = LawKind::Pbvc1.into();
        let e = c.validate().unwrap_err().to_string();
        assert!(e.starts_with("joints[1].law = pbvc1"), "{e}");
        let mut c = RunConfig::paper(Scenario::Tracking, LawKind::Pbvc1);
        c.joints[1].gains.set(LawKind::Pbvc1, "k", -3.0).unwrap();
        let e = c.validate().unwrap_err().to_string();
        assert!(e.starts_with("joints[1].gains.pbvc1.k = -3"), "{e}");
    }

    #[test]
    fn external_laws_need_their_executable_and_a_code_of_their_own() {
        let mut c = RunConfig::paper(Scenario::Tracking, LawKind::Pbvc1);
        c.joints[0].law = LawId::parse("pid-bemf").unwrap();
        let e = c.validate().unwrap_err().to_string();
        assert!(
            e.contains("name the executable of its controller in joints[0].exec"),
            "{e}"
        );
        c.joints[0].exec = Some("/bin/true".into());
        c.validate().unwrap();
        c.joints[1].exec_gains = Some("k=1".into());
        let e = c.validate().unwrap_err().to_string();
        assert!(e.starts_with("joints[1].exec_gains = k=1"), "{e}");
        // Two names whose FNV-1a-32 hashes (top bit set) collide: one run cannot have both.
        assert_eq!(external_code("xkpfo"), external_code("x3rja"));
        c.joints[0].law = LawId::parse("xkpfo").unwrap();
        c.joints[1] = c.joints[0].clone();
        c.joints[1].law = LawId::parse("x3rja").unwrap();
        let e = c.validate().unwrap_err().to_string();
        assert!(e.contains("its wire code is that of xkpfo"), "{e}");
        c.joints[1].law = LawId::parse("xkpfo").unwrap();
        c.validate().unwrap();
    }

    #[test]
    fn round_trips_through_json() {
        let mut c = RunConfig::paper(Scenario::Regulation, LawKind::Pbvc2);
        c.disturbance = Disturbance::Chirp {
            amplitude: 2.0,
            f0_hz: 0.1,
            f1_hz: 3.0,
        };
        let s = serde_json::to_string(&c).unwrap();
        let back: RunConfig = serde_json::from_str(&s).unwrap();
        assert_eq!(c, back);
    }

    #[test]
    fn spinners_at_one_fifo_priority_on_one_core_are_refused_and_spread_they_run() {
        let mut c = RunConfig::paper(Scenario::Tracking, LawKind::Pbvc1);
        c.mode = ClockMode::Realtime;
        c.wake = WakeMode::Spin;
        c.rt.fifo_priority = Some(50);
        let e = fifo_spinners(&c).unwrap_err().to_string();
        assert!(
            e.contains("starve each other") && e.contains("--placement os"),
            "{e}"
        );
        assert!(c.clone().validate().is_err());
        c.rt.placement = Placement::Os;
        assert!(fifo_spinners(&c).is_ok());
        c.rt.placement = Placement::Auto;
        c.wake = WakeMode::Blocking;
        assert!(fifo_spinners(&c).is_ok());
        c.wake = WakeMode::Spin;
        c.rt.fifo_priority = None;
        assert!(fifo_spinners(&c).is_ok());
    }

    #[test]
    fn auto_placement_splits_the_chain_from_5_khz_and_keeps_one_core_below() {
        let mut c = RunConfig::paper(Scenario::Tracking, LawKind::Pbvc1);
        assert_eq!(c.placement(), Placement::Os, "lockstep");
        c.mode = ClockMode::Realtime;
        for (rate, p) in [
            (1000, Placement::OneCore),
            (4999, Placement::OneCore),
            (defaults::SPLIT_FROM_HZ, Placement::Split),
            (10_000, Placement::Split),
        ] {
            c.rate_hz = rate;
            assert_eq!(c.placement(), p, "{rate} Hz");
        }
        c.wake = WakeMode::Poll;
        assert_eq!(c.placement(), Placement::Os, "busy polling");
        // Spinners under SCHED_FIFO share a core in both placements: refused in both.
        c.wake = WakeMode::Spin;
        c.rt.fifo_priority = Some(50);
        assert!(fifo_spinners(&c).is_err(), "split");
        c.rt.placement = Placement::OneCore;
        assert!(fifo_spinners(&c).is_err(), "one core");
    }

    #[test]
    fn auto_idle_states_are_shallow_only_for_a_permitted_realtime_run() {
        let run = |mode, idle| {
            let mut c = RunConfig::paper(Scenario::Tracking, LawKind::Pbvc1);
            c.mode = mode;
            c.rt.idle_states = idle;
            c
        };
        let mut c = run(ClockMode::Realtime, IdleStates::Auto);
        let choice = c.resolve_idle_states(true);
        assert_eq!(c.rt.idle_states, IdleStates::Shallow);
        assert!(!choice.not_permitted, "{}", choice.words);
        // Not permitted: the OS's, and the choice says what is missing.
        let mut c = run(ClockMode::Realtime, IdleStates::Auto);
        let choice = c.resolve_idle_states(false);
        assert_eq!(c.rt.idle_states, IdleStates::Os);
        assert!(choice.not_permitted && choice.words.contains("/dev/cpu_dma_latency"));
        // Lockstep: the OS's, permitted or not, and not for want of a permission.
        let mut c = run(ClockMode::Lockstep, IdleStates::Auto);
        let choice = c.resolve_idle_states(true);
        assert_eq!(c.rt.idle_states, IdleStates::Os);
        assert!(!choice.not_permitted);
        // Asked for: kept as asked (a refused `shallow` is the host check's).
        for idle in [IdleStates::Shallow, IdleStates::Os] {
            let mut c = run(ClockMode::Realtime, idle);
            assert!(!c.resolve_idle_states(false).not_permitted);
            assert_eq!(c.rt.idle_states, idle);
        }
    }

    #[test]
    fn the_auto_scheduler_takes_fifo_only_where_permitted_and_suited() {
        let realtime = |wake| {
            let mut c = RunConfig::paper(Scenario::Tracking, LawKind::Pbvc1);
            c.mode = ClockMode::Realtime;
            c.wake = wake;
            c
        };
        // Permitted and suited: FIFO 50 (the plant 51), and the result validates.
        let mut c = realtime(WakeMode::Blocking);
        let choice = c.resolve_scheduler(true);
        assert_eq!(
            (c.rt.scheduler, c.rt.fifo_priority),
            (Scheduler::Fifo, Some(50))
        );
        assert!(!choice.not_permitted && choice.words.contains("SCHED_FIFO 50, the plant 51"));
        assert!(c.validate().is_ok());
        // Not permitted: the normal class, and the choice says what it would gain.
        let mut c = realtime(WakeMode::Blocking);
        let choice = c.resolve_scheduler(false);
        assert_eq!(
            (c.rt.scheduler, c.rt.fifo_priority),
            (Scheduler::Normal, None)
        );
        assert!(choice.not_permitted && choice.words.contains("CAP_SYS_NICE"));
        // Lockstep under auto: the normal class at nice 0, not the chain's −10.
        let mut c = RunConfig::paper(Scenario::Tracking, LawKind::Pbvc1);
        assert_eq!(c.rt.nice, defaults::CHAIN_NICE);
        let choice = c.resolve_scheduler(true);
        assert_eq!((c.rt.scheduler, c.rt.nice), (Scheduler::Normal, 0));
        assert!(
            choice.words.contains("SCHED_OTHER at nice 0"),
            "{}",
            choice.words
        );
        // ... and as asked under `normal`.
        let mut c = RunConfig::paper(Scenario::Tracking, LawKind::Pbvc1);
        c.rt.scheduler = Scheduler::Normal;
        c.resolve_scheduler(true);
        assert_eq!(c.rt.nice, defaults::CHAIN_NICE);
        // Unsuited, permitted or not: lockstep, busy polling, spinners on one core.
        for (mut c, why) in [
            (
                RunConfig::paper(Scenario::Tracking, LawKind::Pbvc1),
                "lockstep",
            ),
            (realtime(WakeMode::Poll), "busy polling"),
            (realtime(WakeMode::Spin), "starve each other"),
        ] {
            let choice = c.resolve_scheduler(true);
            assert_eq!(c.rt.fifo_priority, None, "{why}");
            assert!(
                !choice.not_permitted && choice.words.contains(why),
                "{}",
                choice.words
            );
            assert!(c.validate().is_ok(), "{why}");
        }
        // Spinners spread over the cores suit it.
        let mut c = realtime(WakeMode::Spin);
        c.rt.placement = Placement::Os;
        c.resolve_scheduler(true);
        assert_eq!(c.rt.fifo_priority, Some(50));
        // A priority given asks for FIFO (what --rt-priority always did), whatever the
        // permission (the host check refuses it there, naming the fix) ...
        let mut c = realtime(WakeMode::Blocking);
        c.rt.fifo_priority = Some(10);
        c.resolve_scheduler(false);
        assert_eq!(
            (c.rt.scheduler, c.rt.fifo_priority),
            (Scheduler::Fifo, Some(10))
        );
        // ... `normal` never takes it, and `normal` with a priority is refused.
        let mut c = realtime(WakeMode::Blocking);
        c.rt.scheduler = Scheduler::Normal;
        c.resolve_scheduler(true);
        assert_eq!(c.rt.fifo_priority, None);
        c.rt.fifo_priority = Some(10);
        c.resolve_scheduler(true);
        let e = c.validate().unwrap_err().to_string();
        assert!(e.contains("give one of the two"), "{e}");
    }

    #[test]
    fn the_default_sub_steps_keep_a_100_us_step_at_every_rate() {
        for (rate, n) in [
            (1000, 10),
            (10_000, 1),
            (2000, 5),
            (10, 1000),
            (3000, 4),
            (20_000, 1),
        ] {
            assert_eq!(defaults::substeps_for(rate), n, "{rate} Hz");
        }
    }
}
