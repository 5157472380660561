//! The arm a run drives: the paper's planar arm of the joints' links, or a spatial arm
//! read from the stack file's `arm.urdf` (issue 42). The plant integrates it and law
//! (45) inverts it through [`Dynamics`], whichever it is.

use crate::arm::{Arm, Dynamics, JVec};
use crate::spatial::SpatialArm;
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

    /// Kinetic energy of the links ½ q̇ᵀ M(q) q̇ [J].
    pub fn kinetic_energy(&self, q: &JVec, qd: &JVec) -> f64 {
        0.5 * qd.dot(&(self.mass_matrix(q) * qd))
    }

    /// Potential energy of the links in gravity [J] (zero: the planar arm with every
    /// link horizontal, a URDF's arm with every centre of mass at the base's height).
    pub fn potential_energy(&self, q: &JVec) -> f64 {
        match self {
            ArmModel::Planar(a) => a.potential_energy(q),
            ArmModel::Spatial(a) => a.potential_energy(q),
        }
    }
}

/// The URDF at `path`, read under [`urdf_gravity_m_s2`], with as many moving joints
/// as `cfg` has `[[joints]]`.
pub fn load_urdf(cfg: &RunConfig, path: &std::path::Path) -> Result<UrdfArm, UrdfError> {
    let arm = urdf::load(path, urdf_gravity_m_s2())?;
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
    Ok(arm)
}

impl Dynamics for ArmModel {
    fn joints(&self) -> usize {
        match self {
            ArmModel::Planar(a) => a.joints(),
            ArmModel::Spatial(a) => a.joints(),
        }
    }

    fn inverse_dynamics(&self, q: &JVec, qd: &JVec, qdd: &JVec, with_gravity: bool) -> JVec {
        match self {
            ArmModel::Planar(a) => a.inverse_dynamics(q, qd, qdd, with_gravity),
            ArmModel::Spatial(a) => a.inverse_dynamics(q, qd, qdd, with_gravity),
        }
    }

    fn mass_matrix(&self, q: &JVec) -> crate::JMat {
        match self {
            ArmModel::Planar(a) => a.mass_matrix(q),
            ArmModel::Spatial(a) => a.mass_matrix(q),
        }
    }

    fn mass_and_bias(&self, q: &JVec, qd: &JVec) -> (crate::JMat, JVec) {
        match self {
            ArmModel::Planar(a) => a.mass_and_bias(q, qd),
            ArmModel::Spatial(a) => a.mass_and_bias(q, qd),
        }
    }

    fn coriolis(&self, q: &JVec, qd: &JVec) -> JVec {
        match self {
            ArmModel::Planar(a) => a.coriolis(q, qd),
            ArmModel::Spatial(a) => a.coriolis(q, qd),
        }
    }

    fn gravity(&self, q: &JVec) -> JVec {
        match self {
            ArmModel::Planar(a) => a.gravity(q),
            ArmModel::Spatial(a) => a.gravity(q),
        }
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
    fn a_missing_urdf_is_refused_naming_the_file() {
        let mut cfg = RunConfig::paper(Scenario::Regulation, LawKind::Pbvc1);
        cfg.arm.urdf = Some("/nonexistent/arm.urdf".into());
        let e = ArmModel::of(&cfg).unwrap_err().0;
        assert!(e.contains("/nonexistent/arm.urdf"), "{e}");
    }
}
