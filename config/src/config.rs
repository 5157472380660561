//! The run configuration: one serde type carrying every parameter of a run, validated in
//! one place ([`RunConfig::validate`]).
//!
//! The supervisor builds it (from a stack file, `--config FILE.toml`, and the flags over
//! it), validates it and hands the same value to every process it launches, so no
//! process re-derives a parameter on its own.

use crate::params::{JointGains, LinkParams, MotorParams};
use crate::{presets, MAX_JOINTS};
use serde::{Deserialize, Serialize};

/// τ̄'s place among the torque law's gains (the input limit of a torque run).
const TAU_MAX: usize = crate::kinds::gain_index(LawKind::Torque, "tau_max_nm");

mod checks;
pub use checks::{fifo_spinners, CHECKS, MAX_STEP_TIMES_RATE, MAX_V_MAX_V, MIN_HOLD_PERIODS};

mod actuation;
pub mod defaults;
mod failover;
mod rt;
pub use actuation::*;
pub use failover::*;
pub use rt::*;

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
    /// process starts; the host's core ids by `edrm_os::rt::check_host`.
    pub fn validate(&self) -> Result<(), ConfigError> {
        for (_, check) in checks::CHECKS {
            check(self)?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests;
