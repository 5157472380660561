//! The per-joint control-law trait and the constructor that builds a law from the run
//! configuration. A new built-in law is one file implementing [`JointLaw`] (its typed
//! gains read through `edrm_config::kinds::gain_index`) plus its registration: a
//! `LawKind` variant and its row in the law registry (`edrm_config::kinds::BUILTIN_LAWS`:
//! name, equation, wire code, gains with units, bounds and the paper's values), and its
//! arm in [`build_joint_law`].

use crate::pbvc1::{Pbvc1, Pbvc1Gains};
use crate::pbvc2::{Pbvc2, Pbvc2Gains};
use edrm_config::config::{LawId, LawKind, RunConfig, ValidConfig};

/// What a per-joint law sees each period.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointInput {
    /// Time of the sample [s]
    pub t_s: f64,
    /// Joint position q [rad]
    pub q_rad: f64,
    /// Joint velocity q̇ [rad/s]
    pub qd_rad_s: f64,
    /// The voltage the plant applied over the previous period, after the supervisor's
    /// limits [V]
    pub applied_v: f64,
}

/// A law's internal state, fixed-size so it can cross process boundaries for a
/// bumpless hand-over.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LawState {
    /// The wire code of the law that exported it ([`LawId::code`])
    pub law: u32,
    /// Law-specific values (see each law's `export_state`)
    pub values: [f64; 4],
}

/// A law that cannot be built or cannot take a state; the message says what to change.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum LawError {
    /// The gains violate a stability condition of the paper.
    #[error("{0}")]
    Unstable(String),
    /// The configuration has no such joint.
    #[error("the arm has no joint {0}")]
    NoSuchJoint(usize),
    /// The law is external: only its own executable runs it.
    #[error("joint {0} runs the external law {1}: only its own executable runs it (in the stack; not in-process)")]
    External(usize, String),
    /// The law is not a per-joint law.
    #[error("law {0} is not a per-joint voltage law (law (45) runs centralised)")]
    NotPerJoint(&'static str),
    /// A law written outside the tree refused a state (its reason).
    #[error("{0}")]
    Refused(String),
    /// The arm's model (law (45) needs it) could not be built: its URDF.
    #[error("the arm's model: {0}")]
    Arm(#[from] model::urdf::UrdfError),
    /// A state exported by another law was offered.
    #[error("cannot import a state of law code {from:#x} into a {into} law")]
    WrongState {
        /// The state's law code
        from: u32,
        /// This law
        into: &'static str,
    },
}

/// One joint's control law: configured at construction, then stepped once per period.
pub trait JointLaw: Send {
    /// The law's name as the stack shows it: a built-in law's flag spelling (`pbvc1`),
    /// or an external law's own (1 to 32 characters of `a-z 0-9 - _`, see
    /// [`LawId::parse`]). Its wire code ([`LawId::code`]) follows from it; a controller
    /// asks once, at its start.
    fn name(&self) -> &str;
    /// The voltage to apply over the coming period [V]. Allocation-free.
    fn step(&mut self, input: &JointInput) -> f64;
    /// The internal state, for a hand-over to another instance.
    fn export_state(&self) -> LawState;
    /// Takes over the state exported by another instance of the same law.
    fn import_state(&mut self, state: &LawState) -> Result<(), LawError>;
    /// Back-calculation for a hand-over between different laws: moves the adaptive
    /// estimate δ̂ by `dv_v`, which moves the law's output at any input by exactly
    /// `dv_v` (δ̂ enters (24) and (33) with coefficient 1). A shadow controller applies
    /// `applied − own output` every period, so its first command after taking over
    /// continues the applied voltage.
    fn shift_estimate(&mut self, dv_v: f64);
}

/// The identity of `law` from its [`JointLaw::name`]; an error says why the name is not
/// one the stack can show.
pub fn law_id(law: &dyn JointLaw) -> Result<LawId, String> {
    LawId::parse(law.name())
}

/// Builds joint `joint`'s `law` with that joint's gains from the run configuration: the
/// one place a law is chosen.
pub fn build_joint_law(
    cfg: &RunConfig,
    joint: usize,
    law: LawKind,
) -> Result<Box<dyn JointLaw>, LawError> {
    let dt = cfg.period_s();
    let g = cfg
        .joints
        .get(joint)
        .map(|jc| jc.gains)
        .ok_or(LawError::NoSuchJoint(joint))?;
    match law {
        LawKind::Pbvc1 => Ok(Box::new(Pbvc1::new(Pbvc1Gains::of(&g), cfg.scenario, dt))),
        LawKind::Pbvc2 => Ok(Box::new(Pbvc2::new(Pbvc2Gains::of(&g), cfg.scenario, dt)?)),
        LawKind::Torque => Err(LawError::NotPerJoint("torque")),
    }
}

/// Checks that every joint's built-in law can be built (Remark 2 for law (33)); called
/// by the supervisor before any process starts. The error names the joint. (An
/// external law's controller checks its own gains when it starts.)
pub fn check(cfg: &RunConfig) -> Result<(), LawError> {
    for (j, jc) in cfg.joints.iter().enumerate() {
        if let Some(law) = jc.law.builtin().filter(|l| l.is_voltage_law()) {
            build_joint_law(cfg, j, law)
                .map_err(|e| LawError::Unstable(format!("joints[{j}]: {e}")))?;
        }
    }
    Ok(())
}

/// `cfg` with joint `joint` running `law` with its gains overridden by `spec`
/// (`name=value,…`, see [`override_gains`]), validated by the rules of a run's start —
/// so neither a swap nor a controller's `--gains` can bring gains a run would have
/// refused. (The stability conditions are checked when the law is built, or by
/// [`check`].)
pub fn with_gains(
    cfg: &ValidConfig,
    joint: usize,
    law: LawKind,
    spec: &str,
) -> Result<ValidConfig, String> {
    let mut changed = cfg.clone().into_inner();
    let jc = changed
        .joints
        .get_mut(joint)
        .ok_or_else(|| format!("joint {joint} does not exist"))?;
    jc.law = law.into();
    override_gains(&mut jc.gains, law, spec)?;
    changed.into_valid().map_err(|e| e.to_string())
}

/// Overrides gains of `law` from `name=value,…` (the law registry names them: pbvc1
/// `k`, `gamma`; pbvc2 `k1`, `k2`, `k3`, `k`, `psi`), the one place a gain is set by
/// name. The caller validates the result (field ranges, then Remark 2 when the law is
/// built).
pub fn override_gains(
    gains: &mut edrm_config::params::JointGains,
    law: LawKind,
    spec: &str,
) -> Result<(), String> {
    for (name, v) in parse_gains(spec)? {
        gains.set(law, name, v).map_err(|e| {
            format!(
                "{e}; pbvc1: {}; pbvc2: {}",
                LawKind::Pbvc1.gain_names(),
                LawKind::Pbvc2.gain_names()
            )
        })?;
    }
    Ok(())
}

/// The `name=value,…` pairs of a gain override, in order: names trimmed, values finite
/// numbers. The one parser of `--gains` for built-in and external laws alike.
pub fn parse_gains(spec: &str) -> Result<Vec<(&str, f64)>, String> {
    let mut out = Vec::new();
    for item in spec.split(',').map(str::trim).filter(|s| !s.is_empty()) {
        let (name, value) = item
            .split_once('=')
            .ok_or_else(|| format!("gain {item:?}: expected NAME=VALUE"))?;
        let v: f64 = value
            .trim()
            .parse()
            .map_err(|_| format!("gain {item:?}: {value:?} is not a number"))?;
        if !v.is_finite() {
            return Err(format!("gain {item:?}: the value must be a finite number"));
        }
        out.push((name.trim(), v));
    }
    Ok(out)
}

/// Anti-windup by conditional integration: true when the limiter cut the previous
/// output (`applied_v` differs from `last_output_v`) and this step's integrator update
/// would move the output by `increment_v` further into the limit; the update is then
/// skipped. Without a previous output (`NaN`) nothing is blocked. Unclamped outputs pass
/// the limiter bit for bit, so the comparison is exact.
pub(crate) fn windup_blocks(last_output_v: f64, applied_v: f64, increment_v: f64) -> bool {
    (applied_v < last_output_v && increment_v > 0.0)
        || (applied_v > last_output_v && increment_v < 0.0)
}

pub(crate) fn expect_state(state: &LawState, into: LawKind) -> Result<(), LawError> {
    if state.law == into.code() {
        Ok(())
    } else {
        Err(LawError::WrongState {
            from: state.law,
            into: into.name(),
        })
    }
}
