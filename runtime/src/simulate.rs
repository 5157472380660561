//! The in-process run: plant, laws and limits in one thread, no IPC, deterministic and
//! faster than real time. The multi-process stack runs the same cores in the same
//! order, so its lockstep trace equals this one byte for byte.

use crate::limits::Limiter;
use crate::trace::{Metrics, Row, Trace};
use controller::law::{self, build_joint_law, JointInput, JointLaw};
use controller::torque::TorqueLaw;
use controller::trajectory::reference;
use ipc_types::config::{RunConfig, ValidConfig};
use plant::{JVec, Plant};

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
                    ipc_types::config::LawId::Builtin(law) => build_joint_law(cfg, j, law),
                    ipc_types::config::LawId::External(name) => {
                        Err(law::LawError::External(j, name))
                    }
                })
                .collect::<Result<_, _>>()?;
            Ok(Laws::PerJoint(laws))
        } else {
            Ok(Laws::Torque(Box::new(TorqueLaw::from_config(cfg))))
        }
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

/// Runs the configuration in process. The configuration must be valid.
pub fn simulate(cfg: &ValidConfig) -> Result<Outcome, SimulateError> {
    let n = cfg.joints();
    let plant = Plant::from_config(cfg);
    let mut laws = Laws::from_config(cfg)?;
    let mut limiter = limiter_for(cfg);
    let mut trace = Trace::for_run(cfg);
    let mut x = plant.initial_state(cfg.initial_q_rad);
    let mut applied = JVec::zeros();
    let dt = cfg.period_s();
    for k in 0..cfg.periods() {
        let t = cfg.time_of(k);
        if let Some(what) = plant.divergence(&x) {
            return Err(SimulateError::Diverged {
                period: k,
                t_s: t,
                what,
            });
        }
        let mut cmd = JVec::zeros();
        match &mut laws {
            Laws::PerJoint(laws) => {
                for (j, law) in laws.iter_mut().enumerate() {
                    cmd[j] = law.step(&JointInput {
                        t_s: t,
                        q_rad: x.q[j],
                        qd_rad_s: x.qd[j],
                        applied_v: applied[j],
                    });
                }
            }
            Laws::Torque(law) => cmd = law.step(t, &x.q, &x.qd),
        }
        let mut row = Row {
            t_s: t,
            ..Row::default()
        };
        let qd = reference(cfg.scenario, t).q_rad;
        for j in 0..n {
            applied[j] = limiter.apply(j, cmd[j]);
            row.qd_rad[j] = qd;
            row.q_rad[j] = x.q[j];
            row.cmd[j] = cmd[j];
            row.applied[j] = applied[j];
            row.ia_a[j] = x.ia[j];
        }
        trace.push(row);
        plant.step(&mut x, t, dt, cfg.substeps, &applied);
    }
    if let Some(what) = plant.divergence(&x) {
        return Err(SimulateError::Diverged {
            period: cfg.periods(),
            t_s: cfg.time_of(cfg.periods()),
            what,
        });
    }
    let metrics = trace.metrics(cfg, limiter.clamped(n));
    Ok(Outcome { trace, metrics })
}
