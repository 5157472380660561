//! When each command acts on the arm, and the emulated latency of a command.

use super::*;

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
