//! The passivity-based torque controller (45)–(47) used for comparison (Section E).
//!
//! It needs the whole arm state and the arm's model, so it is centralised: one instance
//! computes every joint's torque. It drives the arm with joint torques directly (ideal
//! actuators), as in the paper's comparison.

use crate::trajectory::reference;
use edrm_config::config::{LawKind, RunConfig, Scenario};
use edrm_config::kinds::gain_index;
use edrm_config::MAX_JOINTS;
use model::{ArmModel, Dynamics as _, JVec};

/// The limiter (46)–(47): τ = u + ψ with ψ = (τ̄ − |u|) f(u), f = 0 inside the bound and
/// ±1 outside, which is the saturation of u at ±τ̄.
pub fn limit(u: f64, tau_max: f64) -> f64 {
    let f = if u.abs() <= tau_max { 0.0 } else { u.signum() };
    u + (tau_max - u.abs()) * f
}

/// The places of k_p, k_d and τ̄ among the law's gains (the law registry,
/// `edrm_config::kinds::BUILTIN_LAWS`, names them).
const KP: usize = gain_index(LawKind::Torque, "kp");
const KD: usize = gain_index(LawKind::Torque, "kd");
const TAU_MAX: usize = gain_index(LawKind::Torque, "tau_max_nm");

/// Law (45)–(47) for all joints.
#[derive(Debug, Clone)]
pub struct TorqueLaw {
    // Configuration
    arm: ArmModel,
    scenario: Scenario,
    /// k_p per joint [1/s²]
    kp: JVec,
    /// k_d per joint [1/s]
    kd: JVec,
    /// τ̄ per joint [N·m]
    tau_max_nm: JVec,
    // Internal state
    /// Samples in which the limiter (46) was active, per joint
    limited: [u64; MAX_JOINTS],
}

impl TorqueLaw {
    /// The law of a run, its arm model equal to the plant's (the paper's assumption):
    /// the planar arm of the joints' links or the stack file's URDF
    /// ([`ArmModel::of`], whose error this returns).
    pub fn from_config(cfg: &RunConfig) -> Result<Self, crate::law::LawError> {
        let per_joint = |i: usize| {
            let mut x = JVec::zeros();
            for (j, jc) in cfg.joints.iter().enumerate() {
                x[j] = jc.gains.law(LawKind::Torque)[i];
            }
            x
        };
        Ok(TorqueLaw {
            arm: ArmModel::of(cfg)?,
            scenario: cfg.scenario,
            kp: per_joint(KP),
            kd: per_joint(KD),
            tau_max_nm: per_joint(TAU_MAX),
            limited: [0; MAX_JOINTS],
        })
    }

    /// The joint torques for the coming period [N·m]. Allocation-free.
    pub fn step(&mut self, t_s: f64, q: &JVec, qd: &JVec) -> JVec {
        let n = self.arm.joints();
        let r = reference(self.scenario, t_s);
        let mut a = JVec::zeros();
        for j in 0..n {
            let e = q[j] - r.q_rad;
            let ed = qd[j] - r.qd_rad_s;
            a[j] = r.qdd_rad_s2 - self.kd[j] * ed - self.kp[j] * e;
        }
        // (45): u = M(q)[q̈_d − k_d ė − k_p e] + C(q, q̇) q̇ + G(q), one Newton–Euler pass.
        let u = self.arm.inverse_dynamics(q, qd, &a, true);
        let mut tau = JVec::zeros();
        for j in 0..n {
            tau[j] = limit(u[j], self.tau_max_nm[j]);
            if tau[j] != u[j] {
                self.limited[j] += 1;
            }
        }
        tau
    }

    /// Samples in which the limiter was active, per joint.
    pub fn limited_samples(&self) -> &[u64] {
        &self.limited[..self.arm.joints()]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn limiter_saturates_at_the_bound_and_passes_inside() {
        assert_eq!(limit(10.0, 45.0), 10.0);
        assert_eq!(limit(-45.0, 45.0), -45.0);
        assert_eq!(limit(50.0, 45.0), 45.0);
        assert_eq!(limit(-13.0, 12.0), -12.0);
    }

    #[test]
    fn torque_equals_computed_torque_inside_the_limits() {
        let cfg = RunConfig::paper(Scenario::Tracking, LawKind::Torque);
        let mut law = TorqueLaw::from_config(&cfg).unwrap();
        let arm = ArmModel::of(&cfg).unwrap();
        let mut q = JVec::zeros();
        let mut qd = JVec::zeros();
        q[0] = 1.2;
        q[1] = -0.4;
        qd[0] = 0.1;
        qd[1] = 0.3;
        let t = 3.0;
        let tau = law.step(t, &q, &qd);
        let r = reference(Scenario::Tracking, t);
        let mut a = JVec::zeros();
        for j in 0..2 {
            a[j] = r.qdd_rad_s2
                - cfg.joints[j].gains.law(LawKind::Torque)[KD] * (qd[j] - r.qd_rad_s)
                - cfg.joints[j].gains.law(LawKind::Torque)[KP] * (q[j] - r.q_rad);
        }
        let u = arm.mass_matrix(&q) * a + arm.coriolis(&q, &qd) + arm.gravity(&q);
        for j in 0..2 {
            let bound = cfg.joints[j].gains.law(LawKind::Torque)[TAU_MAX];
            let expect = u[j].clamp(-bound, bound);
            assert!(
                (tau[j] - expect).abs() < 1e-12,
                "joint {j}: {} vs {expect}",
                tau[j]
            );
        }
    }
}
