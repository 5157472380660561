//! Scripted swaps and the failover policy of controller processes.

use super::*;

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
