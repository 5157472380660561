//! The in-process run: plant, laws and limits in one thread, no IPC, deterministic and
//! faster than real time. The multi-process stack runs the same cores in the same
//! order, so its lockstep trace equals this one byte for byte.

use crate::trace::{Metrics, Row, Trace};
use controller::law::{self, build_joint_law, JointInput, JointLaw};
use controller::torque::TorqueLaw;
use controller::trajectory::reference;
use edrm_config::config::{RunConfig, ValidConfig};
use plant::{JVec, Plant};
use supervision::limits::Limiter;

/// What a finished run produced.
#[derive(Debug, Clone)]
pub struct Outcome {
    /// Every period
    pub trace: Trace,
    /// Equation (44) and counters
    pub metrics: Metrics,
}

/// The laws of a run: one per joint, or the centralised torque law.
pub enum Laws {
    /// Laws (24) or (33), one instance per joint.
    PerJoint(Vec<Box<dyn JointLaw>>),
    /// Law (45).
    Torque(Box<TorqueLaw>),
}

impl Laws {
    /// Builds the configured law for every joint.
    pub fn from_config(cfg: &RunConfig) -> Result<Self, law::LawError> {
        if cfg.voltage_input() {
            let laws = (0..cfg.joints())
                .map(|j| match cfg.law_of(j) {
                    edrm_config::config::LawId::Builtin(law) => build_joint_law(cfg, j, law),
                    edrm_config::config::LawId::External(name) => {
                        Err(law::LawError::External(j, name))
                    }
                })
                .collect::<Result<_, _>>()?;
            Ok(Laws::PerJoint(laws))
        } else {
            Ok(Laws::Torque(Box::new(TorqueLaw::from_config(cfg)?)))
        }
    }
}

impl Laws {
    /// Every joint's command for the state `x` at `t_s`, `applied` being the inputs
    /// accepted for the previous period.
    fn commands(&mut self, t_s: f64, x: &plant::PlantState, applied: &JVec) -> JVec {
        let mut cmd = JVec::zeros();
        match self {
            Laws::PerJoint(laws) => {
                for (j, law) in laws.iter_mut().enumerate() {
                    cmd[j] = law.step(&JointInput {
                        t_s,
                        q_rad: x.q[j],
                        qd_rad_s: x.qd[j],
                        applied_v: applied[j],
                    });
                }
            }
            Laws::Torque(law) => cmd = law.step(t_s, &x.q, &x.qd),
        }
        cmd
    }
}

/// The supervisor's limits of a run: ±v_max on every motor voltage, or the torque law's
/// own bounds τ̄ in torque mode.
pub fn limiter_for(cfg: &RunConfig) -> Limiter {
    Limiter::new(
        &(0..cfg.joints())
            .map(|j| cfg.input_limit(j))
            .collect::<Vec<_>>(),
    )
}

/// Why an in-process run could not finish.
#[derive(Debug, thiserror::Error)]
pub enum SimulateError {
    /// A law could not be built from the configuration.
    #[error(transparent)]
    Law(#[from] law::LawError),
    /// The arm's model could not be built (its URDF).
    #[error("the arm's model: {0}")]
    Arm(#[from] plant::UrdfError),
    /// The emulated latency's profile could not be read.
    #[error("{0}")]
    Latency(String),
    /// The plant's state left the physical range.
    #[error("the plant's state diverged at period {period} (t = {t_s:.3} s): {what}; the loop or the integration is unstable, or an input (the disturbance) is beyond the motors: check the gains, --rate-hz, --substeps and the disturbance")]
    Diverged {
        /// The period whose state diverged
        period: u64,
        /// Its time [s]
        t_s: f64,
        /// What diverged
        what: plant::Divergence,
    },
}

/// Whether the emulated latency of `cfg`, if any, can run: its profile is readable and
/// has delays (what the plant process would find at its start, said before anything
/// starts).
pub fn check_emulation(cfg: &RunConfig) -> Result<(), String> {
    match &cfg.actuation.emulate {
        Some(e) => plant::actuation::DelaySource::new(e)?.check_covers(
            cfg.periods(),
            edrm_config::config::MAX_EMULATED_DELAY_PERIODS * cfg.period_s(),
        ),
        None => Ok(()),
    }
}

/// The trace's row of period `t`: the reference `qd`, the state, the laws' commands and
/// the input the plant accepts, of `n` joints.
fn row_of(n: usize, t: f64, qd: f64, x: &plant::PlantState, cmd: &JVec, applied: &JVec) -> Row {
    let mut row = Row {
        t_s: t,
        ..Row::default()
    };
    for j in 0..n {
        row.qd_rad[j] = qd;
        row.q_rad[j] = x.q[j];
        row.cmd[j] = cmd[j];
        row.applied[j] = applied[j];
        row.ia_a[j] = x.ia[j];
    }
    row
}

/// An error naming period `k` at `t_s` if the state `x` has diverged.
fn not_diverged(
    plant: &Plant,
    x: &plant::PlantState,
    k: u64,
    t_s: f64,
) -> Result<(), SimulateError> {
    match plant.divergence(x) {
        Some(what) => Err(SimulateError::Diverged {
            period: k,
            t_s,
            what,
        }),
        None => Ok(()),
    }
}

/// Runs the configuration in process. The configuration must be valid.
pub fn simulate(cfg: &ValidConfig) -> Result<Outcome, SimulateError> {
    let n = cfg.joints();
    let plant = Plant::from_config(cfg)?;
    let mut laws = Laws::from_config(cfg)?;
    let mut limiter = limiter_for(cfg);
    let mut trace = Trace::for_run(cfg);
    let mut x = plant.initial_state(cfg.initial_q_rad);
    let mut applied = JVec::zeros();
    let dt = cfg.period_s();
    // An emulated latency: each command acts from its emulated arrival (the plant
    // process does the same in lockstep).
    let mut emulator = match &cfg.actuation.emulate {
        Some(e) => Some(plant::actuation::Emulator::new(e, dt).map_err(SimulateError::Latency)?),
        None => None,
    };
    for k in 0..cfg.periods() {
        let t = cfg.time_of(k);
        not_diverged(&plant, &x, k, t)?;
        let cmd = laws.commands(t, &x, &applied);
        let mut limited = JVec::zeros();
        for j in 0..n {
            limited[j] = limiter.apply(j, cmd[j]);
        }
        // The command the plant accepts for this period (what the laws see as applied
        // next): with an emulated latency, one dropped as late leaves the previous.
        let pieces = match &mut emulator {
            None => {
                applied = limited;
                None
            }
            Some(em) => {
                let (pieces, accepted) = em.period(k, t, &limited);
                if accepted {
                    applied = limited;
                }
                Some(pieces)
            }
        };
        trace.push(row_of(
            n,
            t,
            reference(cfg.scenario, t).q_rad,
            &x,
            &cmd,
            &applied,
        ));
        match &pieces {
            None => plant.step(&mut x, t, dt, cfg.substeps, &applied),
            Some(p) => plant.step_pieces(&mut x, t, dt, cfg.substeps, p),
        }
    }
    not_diverged(&plant, &x, cfg.periods(), cfg.time_of(cfg.periods()))?;
    let metrics = trace.metrics(cfg, limiter.clamped(n));
    Ok(Outcome { trace, metrics })
}
