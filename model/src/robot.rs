//! The arm a run drives: the paper's planar arm of the joints' links, or a spatial arm
//! read from the stack file's `arm.urdf` (issue 42). The plant integrates it and law
//! (45) inverts it through [`Dynamics`], whichever it is.

use crate::arm::{Arm, Dynamics, JVec};
use crate::spatial::{axis_angle, SpatialArm, SpatialLink};
use crate::urdf::{self, UrdfArm, UrdfError};
use edrm_config::config::RunConfig;
use edrm_config::presets::GRAVITY_M_S2;
use nalgebra::Vector3;

/// A run's rigid-body model.
///
/// Held by value (the plant and law (45) are `Copy` and step without a pointer to
/// follow or an allocation): the planar variant carries the unused room of the spatial
/// one, about 2.5 kB once per process.
#[derive(Debug, Clone, Copy, PartialEq)]
#[allow(clippy::large_enum_variant)]
pub enum ArmModel {
    /// The paper's n-link planar arm (equation (5)), in the vertical plane.
    Planar(Arm),
    /// A spatial serial arm from a URDF, gravity along its base's −z.
    Spatial(SpatialArm),
}

impl From<Arm> for ArmModel {
    fn from(a: Arm) -> Self {
        ArmModel::Planar(a)
    }
}

impl From<SpatialArm> for ArmModel {
    fn from(a: SpatialArm) -> Self {
        ArmModel::Spatial(a)
    }
}

/// Gravity in a URDF's base frame [m/s²]: along −z, as ROS's REP 103 has it.
pub fn urdf_gravity_m_s2() -> Vector3<f64> {
    Vector3::new(0.0, 0.0, -GRAVITY_M_S2)
}

impl ArmModel {
    /// The arm of `cfg`: its URDF's, read and matched against its joints, or the
    /// planar arm of its joints' links. An error names what is wrong (the file, the
    /// joint counts) and what to do.
    pub fn of(cfg: &RunConfig) -> Result<ArmModel, UrdfError> {
        match &cfg.arm.urdf {
            Some(path) => Ok(ArmModel::Spatial(load_urdf(cfg, path)?.arm)),
            None => {
                let links = cfg.planar_links().ok_or_else(|| {
                    UrdfError(
                        "a planar arm needs every joint's link (joints[j].link), or an arm.urdf"
                            .into(),
                    )
                })?;
                Ok(ArmModel::Planar(Arm::new(&links, GRAVITY_M_S2)))
            }
        }
    }

    /// The arm itself, for the [`Dynamics`] calls (one dispatch point).
    fn dynamics(&self) -> &dyn Dynamics {
        match self {
            ArmModel::Planar(a) => a,
            ArmModel::Spatial(a) => a,
        }
    }
}

/// The URDF at `path`, read under [`urdf_gravity_m_s2`], with as many moving joints
/// as `cfg` has `[[joints]]`.
///
/// The arm's q = 0 is the stack file's `arm.home_rad` (each joint frame turned by its
/// home about its axis, `SpatialLink::origin_rot`); the joints' limits stay the
/// URDF's.
pub fn load_urdf(cfg: &RunConfig, path: &std::path::Path) -> Result<UrdfArm, UrdfError> {
    let mut arm = urdf::load(path, urdf_gravity_m_s2())?;
    if arm.joints.len() != cfg.joints.len() {
        let names: Vec<&str> = arm.joints.iter().map(|j| j.name.as_str()).collect();
        return Err(UrdfError(format!(
            "{} moves {} joints ({}), the stack file has {} [[joints]]: give one [[joints]] \
             (motor, law, gains) per URDF joint, base first",
            path.display(),
            arm.joints.len(),
            names.join(", "),
            cfg.joints.len()
        )));
    }
    if !cfg.arm.home_rad.is_empty() {
        let homed: Vec<SpatialLink> = arm
            .arm
            .links()
            .iter()
            .enumerate()
            .map(|(j, l)| SpatialLink {
                origin_rot: l.origin_rot * axis_angle(&l.axis, cfg.arm.home_of(j)),
                ..*l
            })
            .collect();
        arm.arm = SpatialArm::new(&homed, urdf_gravity_m_s2())
            .ok_or_else(|| UrdfError("no joint to move".into()))?;
    }
    Ok(arm)
}

impl Dynamics for ArmModel {
    fn joints(&self) -> usize {
        self.dynamics().joints()
    }

    fn inverse_dynamics(&self, q: &JVec, qd: &JVec, qdd: &JVec, with_gravity: bool) -> JVec {
        self.dynamics().inverse_dynamics(q, qd, qdd, with_gravity)
    }

    fn mass_matrix(&self, q: &JVec) -> crate::JMat {
        self.dynamics().mass_matrix(q)
    }

    fn mass_and_bias(&self, q: &JVec, qd: &JVec) -> (crate::JMat, JVec) {
        self.dynamics().mass_and_bias(q, qd)
    }

    fn solve_inertia(&self, m: &crate::JMat, rhs: &JVec) -> Option<JVec> {
        self.dynamics().solve_inertia(m, rhs)
    }

    fn coriolis(&self, q: &JVec, qd: &JVec) -> JVec {
        self.dynamics().coriolis(q, qd)
    }

    fn gravity(&self, q: &JVec) -> JVec {
        self.dynamics().gravity(q)
    }

    fn potential_energy(&self, q: &JVec) -> f64 {
        self.dynamics().potential_energy(q)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use edrm_config::config::{LawKind, Scenario};

    #[test]
    fn the_paper_config_is_the_planar_arm_of_its_links() {
        let cfg = RunConfig::paper(Scenario::Regulation, LawKind::Pbvc1);
        let links = cfg.planar_links().unwrap();
        assert_eq!(
            ArmModel::of(&cfg).unwrap(),
            ArmModel::Planar(Arm::new(&links, GRAVITY_M_S2))
        );
    }

    #[test]
    fn a_homed_arm_at_q_is_the_urdfs_arm_at_home_plus_q() {
        let urdf = concat!(env!("CARGO_MANIFEST_DIR"), "/../examples/robots/ur5.urdf");
        let mut cfg = RunConfig::paper(Scenario::Tracking, LawKind::Pbvc1);
        cfg.joints = edrm_config::config::paper_joints(Scenario::Tracking, LawKind::Pbvc1, 6);
        cfg.joints.iter_mut().for_each(|j| j.link = None);
        cfg.arm.urdf = Some(urdf.into());
        let plain = load_urdf(&cfg, urdf.as_ref()).unwrap().arm;
        cfg.arm.home_rad = vec![0.3, -1.2, 2.0, -0.4, 0.9, -2.5];
        let homed = load_urdf(&cfg, urdf.as_ref()).unwrap().arm;
        let (mut q, mut at, mut qd) = (JVec::zeros(), JVec::zeros(), JVec::zeros());
        for j in 0..6 {
            q[j] = 0.2 * j as f64 - 0.5;
            at[j] = q[j] + cfg.arm.home_rad[j];
            qd[j] = 0.4 - 0.1 * j as f64;
        }
        let (m0, b0) = plain.mass_and_bias(&at, &qd);
        let (m1, b1) = homed.mass_and_bias(&q, &qd);
        assert!((m0 - m1).abs().max() <= 1e-12 * m0.abs().max(), "{m0} {m1}");
        assert!((b0 - b1).abs().max() <= 1e-12 * b0.abs().max(), "{b0} {b1}");
    }

    #[test]
    fn a_missing_urdf_is_refused_naming_the_file() {
        let mut cfg = RunConfig::paper(Scenario::Regulation, LawKind::Pbvc1);
        cfg.arm.urdf = Some("/nonexistent/arm.urdf".into());
        let e = ArmModel::of(&cfg).unwrap_err().0;
        assert!(e.contains("/nonexistent/arm.urdf"), "{e}");
    }
}
