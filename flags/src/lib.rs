//! The flags every run command shares, and the one function that turns them into a
//! validated [`RunConfig`].
#![forbid(unsafe_code)]

use anyhow::{bail, Context};
use clap::Args;
use edrm_config::config::{
    defaults, ClockMode, ConfigError, Disturbance, LawId, LawKind, RunConfig, Scenario,
    ValidConfig, WakeMode,
};
use edrm_config::presets;
use std::path::PathBuf;

mod validate;
mod zenoh;
pub use validate::{urdf_summary, validate};
pub use zenoh::{BridgeArgs, ZenohClient, ZenohRun};

/// Which disturbance to inject.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum DisturbanceArg {
    /// φ ≡ 0 (the paper's Tables 4 and 6 are compared without it: Fig. 4 is missing).
    None,
    /// Linear chirp A sin(2π (f0 t + (f1 − f0) t² / (2 T))) on every motor input.
    Chirp,
}

/// Which flags were typed on the command line: with a stack file only those override
/// it (the others hold clap's defaults, which are the paper's).
#[derive(Debug, Clone, Default)]
pub struct Given {
    /// Every flag counts as typed (no matches at hand: tests, `--paper`)
    all: bool,
    /// The ids (field names) of the typed flags
    ids: Vec<String>,
}

impl Given {
    /// Every flag counts as typed.
    pub fn all() -> Self {
        Given {
            all: true,
            ids: Vec::new(),
        }
    }

    /// The flags typed in `m`.
    pub fn from_matches(m: &clap::ArgMatches) -> Self {
        let ids = m
            .ids()
            .filter(|id| {
                m.value_source(id.as_str()) == Some(clap::parser::ValueSource::CommandLine)
            })
            .map(|id| id.as_str().to_string())
            .collect();
        Given { all: false, ids }
    }

    /// Whether flag `id` (its field name) was typed.
    pub fn has(&self, id: &str) -> bool {
        self.all || self.ids.iter().any(|i| i == id)
    }
}

/// Parameters of one run of the paper's experiment.
#[derive(Debug, Clone, Args)]
pub struct RunArgs {
    /// A stack file (TOML) describing the run: arm, motors, each joint's law and gains,
    /// rate, limits, modes, failover, swaps (see examples/). Flags typed on the command
    /// line override it; `supervisor config --print` shows the result. A run writes its
    /// own as OUT/config.toml, which reproduces it.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Override one field of the stack file (or of the defaults): `PATH=VALUE`, e.g.
    /// `--set joints[1].gains.pbvc1.k=70` or `--set rate_hz=2000` (repeatable; VALUE is
    /// TOML, a bare word a string).
    #[arg(long = "set", value_name = "PATH=VALUE")]
    pub sets: Vec<String>,
    /// Reference: `regulation` (q_d = 1 − e^(−2t), gains of Table 3) or `tracking`
    /// (q_d = 1 − cos(πt/10), gains of Table 5).
    #[arg(long, value_enum, default_value_t = defaults::SCENARIO)]
    pub scenario: Scenario,
    /// Control law: `pbvc1` = law (24)/(25), `pbvc2` = law (33)/(34), one controller per
    /// joint; `torque` = law (45)–(47), centralised, on ideal torque actuators.
    #[arg(long, value_enum, default_value_t = defaults::LAW)]
    pub law: LawKind,
    /// Control rate [Hz]; 1e9 / rate must be a whole number of nanoseconds.
    #[arg(long, default_value_t = defaults::RATE_HZ)]
    pub rate_hz: u32,
    /// Run length [s]. The RMS figures (44) cover 5 s ≤ t ≤ 15 s of it.
    #[arg(long, default_value_t = presets::DURATION_S)]
    pub duration: f64,
    /// External disturbance φ(t) at every motor input (joint torque for `--law torque`).
    #[arg(long, value_enum, default_value_t = DisturbanceArg::None)]
    pub disturbance: DisturbanceArg,
    /// Chirp amplitude A [V] (or [N·m] for `--law torque`); needs `--disturbance chirp`.
    /// Default 3.
    #[arg(long)]
    pub chirp_amplitude: Option<f64>,
    /// Chirp start frequency f0 [Hz]; needs `--disturbance chirp`. Default 0.1.
    #[arg(long)]
    pub chirp_f0: Option<f64>,
    /// Chirp end frequency f1 [Hz], reached at the end of the run; needs
    /// `--disturbance chirp`. Default 0.5.
    #[arg(long)]
    pub chirp_f1: Option<f64>,
    /// Motor voltage limit [V]: the applied voltage is clamped to ±v-max and every
    /// clamped sample is counted (the paper gives no rating; ±40 V is the authors'
    /// related work).
    #[arg(long, default_value_t = presets::V_MAX_V)]
    pub v_max: f64,
    /// RK4 sub-steps per control period; default one per 100 µs of the period (10 at
    /// 1 kHz, where doubling it changes nothing measurable; 1 at 10 kHz; 1 000 at 10 Hz).
    #[arg(long, default_value_t = defaults::SUBSTEPS)]
    pub substeps: u32,
    /// Number of joints of the planar arm (2 = the paper's arm; more repeat link 2).
    #[arg(long, default_value_t = defaults::JOINTS)]
    pub joints: usize,
    /// Emulated latency (lockstep and `simulate`): each command acts this long after
    /// the state it answers [µs], may exceed a period; the previous input acts until
    /// then. Default none: the paper's zero-order hold.
    #[arg(long, value_name = "US")]
    pub delay_us: Option<f64>,
    /// Emulated jitter on top of `--delay-us`: uniform in [0, US), seeded
    /// (`--latency-seed`, default 1), so a seed gives one trace.
    #[arg(long, value_name = "US")]
    pub jitter_us: Option<f64>,
    /// The seed of `--jitter-us`.
    #[arg(long, value_name = "N")]
    pub latency_seed: Option<u64>,
    /// Emulated latency replayed from a realtime run: its `periods.csv` (or its
    /// directory), each period's tick → the plant's receipt of its command, in order.
    /// Commands that arrived after the next tick are dropped, as the realtime plant
    /// did, unless `--late apply`.
    #[arg(long, value_name = "PATH")]
    pub latency_profile: Option<PathBuf>,
    /// With an emulated latency, a command later than the next tick: `apply` (a
    /// transport delay) or `drop` (the previous input held). Default: `drop` with
    /// `--latency-profile`, else `apply`.
    #[arg(long, value_enum)]
    pub late: Option<edrm_config::config::LateCommand>,
    /// Start of the RMS window of equation (44) [s] (the paper: 5 s).
    #[arg(long, default_value_t = presets::RMS_WINDOW_S[0])]
    pub rms_from: f64,
    /// End of the RMS window of equation (44) [s], clipped to the run (the paper: 15 s).
    #[arg(long, default_value_t = presets::RMS_WINDOW_S[1])]
    pub rms_to: f64,
    /// Directory the run's files go to (created if missing; an earlier run's files there
    /// are replaced, any other files refuse the run).
    #[arg(long, default_value = "out/run")]
    pub out: PathBuf,
    /// Run id naming the run's IPC services (default: derived from the process id).
    #[arg(long)]
    pub run_id: Option<String>,
    /// Draw the run's figures into OUT/figures/ when it ends (SVG and PNG: angles against the
    /// reference, errors, inputs with the limit, currents, the disturbance; latency and
    /// misses for realtime runs). Always on for `--paper`; `supervisor plot OUT` draws
    /// them later.
    #[arg(long)]
    pub plot: bool,
}

impl RunArgs {
    /// The run configuration these flags describe, not yet validated (see [`validate`];
    /// [`StackArgs::apply`] may add to it first). Flags that would have no effect are
    /// errors, not ignored.
    pub fn to_config(&self, given: &Given) -> anyhow::Result<RunConfig> {
        if self.joints == 0 || self.joints > edrm_config::MAX_JOINTS {
            bail!(
                "--joints {} is invalid: use 1 to {} joints",
                self.joints,
                edrm_config::MAX_JOINTS
            );
        }
        let base = runtime::stackfile::Base {
            scenario: given.has("scenario").then_some(self.scenario),
            law: given.has("law").then_some(self.law),
            joints: given.has("joints").then_some(self.joints),
        };
        let mut cfg =
            runtime::stackfile::load(self.config.as_deref(), "the defaults", &self.sets, base)?;
        self.numbers_over(&mut cfg, given);
        let chirp_flags: Vec<&str> = [
            ("--chirp-amplitude", self.chirp_amplitude),
            ("--chirp-f0", self.chirp_f0),
            ("--chirp-f1", self.chirp_f1),
        ]
        .iter()
        .filter(|(_, v)| v.is_some())
        .map(|(n, _)| *n)
        .collect();
        let chirp_wanted = if given.has("disturbance") {
            self.disturbance == DisturbanceArg::Chirp
        } else {
            matches!(cfg.disturbance, Disturbance::Chirp { .. })
        };
        if !chirp_wanted && !chirp_flags.is_empty() {
            bail!(
                "{} only apply to a chirp: add --disturbance chirp, or drop them",
                chirp_flags.join(", ")
            );
        }
        // A run shorter than the default RMS window (44) is measured over all of it;
        // a window typed as flags is judged as typed.
        let typed_window = given.has("rms_from") || given.has("rms_to");
        if !typed_window
            && cfg.rms_window_s == presets::RMS_WINDOW_S
            && cfg.duration_s <= cfg.rms_window_s[0]
        {
            cfg.rms_window_s = [0.0, cfg.duration_s];
        }
        self.emulation_over(&mut cfg.actuation.emulate)?;
        if given.has("disturbance") || !chirp_flags.is_empty() {
            cfg.disturbance = if chirp_wanted {
                self.chirp_over(cfg.disturbance)
            } else {
                Disturbance::None
            };
        }
        Ok(cfg)
    }

    /// The run id and the numbers typed as flags, over `cfg`.
    fn numbers_over(&self, cfg: &mut RunConfig, given: &Given) {
        if let Some(id) = &self.run_id {
            cfg.run_id = id.clone();
        }
        if given.has("rate_hz") {
            cfg.rate_hz = self.rate_hz;
        }
        if given.has("duration") {
            cfg.duration_s = self.duration;
        }
        if given.has("v_max") {
            cfg.v_max_v = self.v_max;
        }
        if given.has("substeps") {
            cfg.substeps = self.substeps;
        } else if given.has("rate_hz") {
            // A rate typed without sub-steps keeps the default sub-step length.
            cfg.substeps = defaults::substeps_for(cfg.rate_hz);
        }
        if given.has("rms_from") {
            cfg.rms_window_s[0] = self.rms_from;
        }
        if given.has("rms_to") {
            cfg.rms_window_s[1] = self.rms_to;
        }
    }

    /// The emulated latency of the flags, over the stack file's `emulate` (flags given
    /// replace its fields); `--latency-seed` or `--late` alone is an error.
    fn emulation_over(
        &self,
        emulate: &mut Option<edrm_config::config::LatencyEmulation>,
    ) -> anyhow::Result<()> {
        let latency =
            self.delay_us.is_some() || self.jitter_us.is_some() || self.latency_profile.is_some();
        if !latency && emulate.is_none() {
            if self.latency_seed.is_some() || self.late.is_some() {
                bail!("--latency-seed and --late shape an emulated latency: add --delay-us, --jitter-us or --latency-profile, or drop them");
            }
            return Ok(());
        }
        let e = emulate.get_or_insert_with(|| edrm_config::config::LatencyEmulation::fixed(0.0));
        if let Some(d) = self.delay_us {
            e.delay_us = d;
        }
        if let Some(j) = self.jitter_us {
            e.jitter_us = j;
        }
        if let Some(s) = self.latency_seed {
            e.seed = s;
        }
        if let Some(p) = &self.latency_profile {
            // Absolute: the plant process reads it too.
            e.profile = Some(std::path::absolute(p).unwrap_or_else(|_| p.clone()));
        }
        if let Some(l) = self.late {
            e.late = Some(l);
        }
        Ok(())
    }

    /// The chirp these flags describe over `base` (its values, or the defaults, for
    /// those not given).
    fn chirp_over(&self, base: Disturbance) -> Disturbance {
        let (a, f0, f1) = match base {
            Disturbance::Chirp {
                amplitude,
                f0_hz,
                f1_hz,
            } => (amplitude, f0_hz, f1_hz),
            Disturbance::None => (
                presets::CHIRP_AMPLITUDE,
                presets::CHIRP_F0_HZ,
                presets::CHIRP_F1_HZ,
            ),
        };
        Disturbance::Chirp {
            amplitude: self.chirp_amplitude.unwrap_or(a),
            f0_hz: self.chirp_f0.unwrap_or(f0),
            f1_hz: self.chirp_f1.unwrap_or(f1),
        }
    }

    /// The chirp these flags describe (defaults for those not given).
    pub fn chirp(&self) -> Disturbance {
        self.chirp_over(Disturbance::None)
    }
}

/// The flag that sets each configuration field that has one, for messages: a field
/// path names what is wrong, the flag how to change it on the command line.
const FLAG_OF: &[(&str, &str)] = &[
    ("run_id", "--run-id"),
    ("rate_hz", "--rate-hz"),
    ("duration_s", "--duration"),
    ("substeps", "--substeps"),
    ("v_max_v", "--v-max"),
    ("disturbance.amplitude", "--chirp-amplitude"),
    ("disturbance.f0_hz", "--chirp-f0"),
    ("disturbance.f1_hz", "--chirp-f1"),
    ("rms_window_s", "--rms-from/--rms-to"),
    ("miss_limit", "--miss-limit"),
    ("max_miss_fraction", "--max-miss-fraction"),
    ("spin_budget_us", "--spin-budget-us"),
    ("rt.fifo_priority", "--rt-priority"),
    ("rt.scheduler", "--scheduler"),
    ("rt.idle_states", "--idle-states"),
    ("rt.mlockall", "--mlockall"),
    ("rt.controller_cpu_quota", "--controller-cpu-quota"),
    ("rt.placement", "--placement"),
    ("joints", "--joints"),
    ("swaps", "--swap"),
    ("failover.hold_periods", "--hold-periods"),
    ("failover.damping_v_s_per_rad", "--damping"),
    ("failover.swap_bump_v", "--swap-bump-v"),
    ("failover.spares", "--spares"),
    ("actuation.realtime", "--actuation"),
    (
        "actuation.emulate",
        "--delay-us/--jitter-us/--latency-profile",
    ),
    ("actuation.emulate.delay_us", "--delay-us/--jitter-us"),
    ("actuation.emulate.jitter_us", "--jitter-us"),
    ("actuation.emulate.profile", "--latency-profile"),
];

/// Flags of the multi-process stack only.
#[derive(Debug, Clone, Args)]
pub struct StackArgs {
    /// Plant clock: `realtime` wakes at absolute deadlines every period and holds the last
    /// command when one is late (a deadline miss); `lockstep` waits for every command and
    /// runs as fast as the loop allows, deterministically (its trace equals `simulate`'s).
    #[arg(long, value_enum, default_value_t = defaults::MODE)]
    pub mode: ClockMode,
    /// Realtime: when a command acts on the simulated arm. `tick` (default, the
    /// paper's sampled loop) holds it over the whole period it answers however late in
    /// the period it came; `arrival` applies it from the instant the plant receives it
    /// and the previous input until then, as a motor on hardware sees it: the loop's
    /// measured latency then acts on the arm.
    #[arg(long, value_enum, default_value_t = edrm_config::config::ActuationMode::Tick)]
    pub actuation: edrm_config::config::ActuationMode,
    /// Consecutive deadline misses after which the plant applies 0 V and reports a fault.
    /// Default: 20 ms of periods, at least 20 (20 at 1 kHz, 200 at 10 kHz)
    #[arg(long)]
    pub miss_limit: Option<u32>,
    /// End the run "degraded" (a fault, exit status 3) if more than this fraction of its
    /// periods missed their deadline (e.g. 0.01 for 1 %; 1 for never). Default 0.005:
    /// about twice the worst timer floor `supervisor bench` measured on the development
    /// VM at 1–10 kHz, so a sound box stays under it and a run beside a CPU hog does not.
    #[arg(long)]
    pub max_miss_fraction: Option<f64>,
    /// How every process waits for messages: `blocking` (a futex doorbell), `spin` (spin
    /// for --spin-budget-us, then block) or `poll` (busy polling: a core per process).
    #[arg(long, value_enum, default_value_t = defaults::WAKE)]
    pub wake: WakeMode,
    /// Spin budget of `--wake spin` [µs].
    #[arg(long, default_value_t = defaults::SPIN_BUDGET_US)]
    pub spin_budget_us: u32,
    /// Pin the plant to this core.
    #[arg(long)]
    pub cpu_plant: Option<usize>,
    /// Pin the supervisor to this core.
    #[arg(long)]
    pub cpu_supervisor: Option<usize>,
    /// Pin the controllers to these cores (comma-separated; joint j takes entry j mod len).
    #[arg(long, value_delimiter = ',')]
    pub cpu_controllers: Vec<usize>,
    /// Where processes without a --cpu-* flag run: `one-core` (all on the machine's last
    /// core: each wake-up of the period's chain stays local, which measured best on a
    /// small VM, see BENCHMARKS.md), `split` (the plant and the supervisor on the last
    /// core, the even joints' controllers on the one before, the odd joints' beside the
    /// plant: better from 5 kHz), `os` (the scheduler
    /// places them), or `auto` (`one-core` below 5 kHz, `split` from it, but `os` in
    /// lockstep and with --wake poll).
    #[arg(long, value_enum, default_value_t = defaults::PLACEMENT)]
    pub placement: edrm_config::config::Placement,
    /// The chain's scheduling class: `auto` takes SCHED_FIFO (priority 50, the plant 51)
    /// where this process may (root, CAP_SYS_NICE or `ulimit -r 51`) and the run suits
    /// it (realtime, not busy polling, no spinners sharing a core), else the normal
    /// class at --nice, with a warning of what that costs; `fifo` insists (refused
    /// before anything starts where not permitted); `normal` never takes SCHED_FIFO.
    /// The closing line names the class chosen.
    #[arg(long, value_enum, default_value_t = edrm_config::config::defaults::SCHEDULER)]
    pub scheduler: edrm_config::config::Scheduler,
    /// How deep the cores may sleep while a realtime run lasts: `auto` takes `shallow`
    /// where this process may (root), else `os`, with a warning of what that costs;
    /// `shallow` holds the kernel's CPU-latency request at 0 µs (/dev/cpu_dma_latency,
    /// as cyclictest does) for the run, so an idle core polls instead of halting and a
    /// wake-up to it costs µs less (measured here: 8 joints at 5 kHz missed 3–5 × fewer
    /// periods; BENCHMARKS.md, "Idle states") while idle cores burn their cycles; the
    /// request ends with the run. `os` leaves them be. The closing line names the choice.
    #[arg(long, value_enum, default_value_t = edrm_config::config::defaults::IDLE_STATES)]
    pub idle_states: edrm_config::config::IdleStates,
    /// The SCHED_FIFO priority of the chain, the plant one above (1–98): asks for
    /// SCHED_FIFO (needs root, CAP_SYS_NICE or `ulimit -r`; refused otherwise).
    #[arg(long)]
    pub rt_priority: Option<u8>,
    /// Nice value of every process of the chain when not under SCHED_FIFO (−20 to 19):
    /// at −10 a process the host starts meanwhile (a shell's, a burst of `status`
    /// clients), which the kernel places on the idle-looking chain core, does not delay
    /// the plant's wake-up. Needs root, CAP_SYS_NICE or `ulimit -e 30`; refused: a
    /// warning, and nice 0.
    #[arg(long, default_value_t = edrm_config::config::defaults::CHAIN_NICE, allow_negative_numbers = true)]
    pub nice: i32,
    /// Lock every process's memory with mlockall (needs root or a memlock limit).
    #[arg(long)]
    pub mlockall: bool,
    /// Timer slack of every process [ns] (the kernel's default 50 000 delays every timer
    /// wake-up by up to that much).
    #[arg(long, default_value_t = defaults::TIMER_SLACK_NS)]
    pub timer_slack_ns: u64,
    /// Contain each controller (and everything it starts) in a cgroup of its own with
    /// this CPU quota [CPUs, 0.01–1], so a runaway controller cannot starve the plant
    /// and the supervisor, and all it started is killed with it. Needs a writable cgroup
    /// cpu controller (root, or a delegated cgroup); refused at the start otherwise.
    #[arg(long)]
    pub controller_cpu_quota: Option<f64>,
    /// Swap a controller during the run: `TIME:JOINT:LAW`, e.g. `8s:0:pbvc2` (repeatable).
    /// The new process starts in shadow, takes the joint bumplessly once warm, and the
    /// old one is retired.
    #[arg(long = "swap", value_parser = parse_swap)]
    pub swaps: Vec<edrm_config::config::ScriptedSwap>,
    /// Run a hot standby controller per joint that takes over within the period if the
    /// controller in charge misses a state or dies.
    #[arg(long)]
    pub standby: bool,
    /// Without a standby, periods a dead controller's last voltage is held before the
    /// fallback applies (a controller silent that long is declared failed). Default: 20 ms
    /// of periods, at least 20 (20 at 1 kHz, 200 at 10 kHz)
    #[arg(long)]
    pub hold_periods: Option<u32>,
    /// What a joint gets after the hold: `zero` (0 V) or `damping` (V = −b q̇).
    #[arg(long, value_enum, default_value_t = defaults::FALLBACK)]
    pub fallback: edrm_config::config::Fallback,
    /// Damping gain b of `--fallback damping` [V·s/rad].
    #[arg(long, default_value_t = defaults::DAMPING_V_S_PER_RAD)]
    pub damping: f64,
    /// Respawn a controller that died and hand it the joint back bumplessly.
    #[arg(long)]
    pub restart: bool,
    /// A replacement (swap or restart) takes over only once its last 8 commands as a
    /// shadow differ from the applied voltage by at most this [V]; one still beyond it
    /// after 500 periods is refused and the controller in charge stays. Default: 4 × the
    /// largest period-to-period change of the joint's controller in charge between two of
    /// its own answers (held, fallback and start-up steps left out), at least 1 % of --v-max. A
    /// replacement that commands beyond ±v-max while a shadow is always refused.
    #[arg(long)]
    pub swap_bump_v: Option<f64>,
    /// Warm spare controller processes: started ahead of need, holding their node and
    /// ports, a swap, restart or standby takes one instead of starting a process, and
    /// a new one starts after. Default: one per joint; 0: every controller is started
    /// when needed. (An `--exec` controller is always started when needed.)
    #[arg(long, value_name = "N")]
    pub spares: Option<u32>,
    /// Record the run into FILE.mcap: every state, every command with its fate
    /// (accepted, clamped, held, standby, fallback), every rejected command with why,
    /// the roster, the events and the telemetry: JSON with a JSON Schema per channel,
    /// which Foxglove opens as it is (`supervisor replay FILE.mcap` replays it against
    /// a controller).
    #[arg(long, value_name = "FILE.mcap")]
    pub record: Option<PathBuf>,
    /// Telemetry snapshots per second for live viewers (`supervisor top`) and for
    /// OUT/progress.json, 1–100. Default 10.
    #[arg(long, value_name = "HZ")]
    pub telemetry_hz: Option<f64>,
    #[command(flatten)]
    pub zenoh: ZenohRun,
    /// Testing only: make joint 0's controller send a bad command before each good one.
    #[arg(long, hide = true, value_parser = ["nan", "inf", "wrong-joint", "stale", "impostor", "exit-early", "fork-hog", "escape-hog", "spin"])]
    pub inject: Option<String>,
}

impl StackArgs {
    /// Applies the typed flags to a configuration (validated after, by [`validate`]).
    pub fn apply(&self, cfg: &mut RunConfig, given: &Given) {
        macro_rules! set {
            ($id:literal, $field:expr, $value:expr) => {
                if given.has($id) {
                    $field = $value;
                }
            };
        }
        set!("mode", cfg.mode, self.mode);
        set!("actuation", cfg.actuation.realtime, self.actuation);
        set!("miss_limit", cfg.miss_limit, self.miss_limit);
        set!(
            "max_miss_fraction",
            cfg.max_miss_fraction,
            self.max_miss_fraction
        );
        set!("wake", cfg.wake, self.wake);
        set!("spin_budget_us", cfg.spin_budget_us, self.spin_budget_us);
        set!("cpu_plant", cfg.rt.plant_cpu, self.cpu_plant);
        set!("cpu_supervisor", cfg.rt.supervisor_cpu, self.cpu_supervisor);
        set!(
            "cpu_controllers",
            cfg.rt.controller_cpus,
            self.cpu_controllers.clone()
        );
        set!("placement", cfg.rt.placement, self.placement);
        set!("scheduler", cfg.rt.scheduler, self.scheduler);
        set!("idle_states", cfg.rt.idle_states, self.idle_states);
        set!("rt_priority", cfg.rt.fifo_priority, self.rt_priority);
        set!("mlockall", cfg.rt.mlockall, self.mlockall);
        set!("nice", cfg.rt.nice, self.nice);
        set!("timer_slack_ns", cfg.rt.timer_slack_ns, self.timer_slack_ns);
        set!(
            "controller_cpu_quota",
            cfg.rt.controller_cpu_quota,
            self.controller_cpu_quota
        );
        set!("swaps", cfg.swaps, self.swaps.clone());
        set!("standby", cfg.failover.standby, self.standby);
        set!("hold_periods", cfg.failover.hold_periods, self.hold_periods);
        set!("fallback", cfg.failover.fallback, self.fallback);
        set!("damping", cfg.failover.damping_v_s_per_rad, self.damping);
        set!("restart", cfg.failover.restart, self.restart);
        set!("swap_bump_v", cfg.failover.swap_bump_v, self.swap_bump_v);
        set!("spares", cfg.failover.spares, self.spares);
    }
}

/// Parses `TIME:JOINT:LAW` (`8s:0:pbvc2`, `8:0:pbvc2`, `250ms:1:pbvc1`).
pub fn parse_swap(s: &str) -> Result<edrm_config::config::ScriptedSwap, String> {
    let parts: Vec<&str> = s.split(':').collect();
    let [t, j, l] = parts.as_slice() else {
        return Err(format!("{s:?}: expected TIME:JOINT:LAW, e.g. 8s:0:pbvc2"));
    };
    let at_s = if let Some(ms) = t.strip_suffix("ms") {
        ms.parse::<f64>().map(|v| v / 1000.0)
    } else {
        t.trim_end_matches('s').parse::<f64>()
    }
    .map_err(|_| format!("{s:?}: {t:?} is not a time (e.g. 8s, 8, 250ms)"))?;
    let joint = j
        .parse::<usize>()
        .map_err(|_| format!("{s:?}: {j:?} is not a joint index"))?;
    let per_joint = || {
        let names: Vec<&str> = edrm_config::config::BUILTIN_LAWS
            .iter()
            .filter(|b| b.per_joint_voltage)
            .map(|b| b.name)
            .collect();
        names.join(", ")
    };
    let law = match LawId::parse(l) {
        Ok(LawId::Builtin(k)) if k.is_voltage_law() => k,
        _ => {
            return Err(format!(
                "{s:?}: {l:?} is not a built-in per-joint law ({}; an external law swaps in with `swap --exec` or a stack file's swaps)",
                per_joint()
            ))
        }
    };
    Ok(edrm_config::config::ScriptedSwap {
        at_s,
        joint,
        law: law.into(),
        exec: None,
    })
}

#[cfg(test)]
mod tests;
