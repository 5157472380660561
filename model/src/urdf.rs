//! A serial arm from its URDF (issue 42): the chain of revolute (and continuous) joints
//! from the root link, read with `urdf-rs`, as a [`SpatialArm`].
//!
//! - Links joined by a `fixed` joint are one rigid body: their masses, centres of mass
//!   and inertias are merged into the body of the last movable joint before them (the
//!   base's are dropped: it does not move) — what Pinocchio's URDF reader does too.
//! - A `prismatic` joint on a branch with no revolute joint after it (a gripper's
//!   fingers) is locked at 0 and merged the same way, and named in
//!   [`UrdfArm::locked`]; elsewhere it is refused (this model has revolute joints only).
//! - Refused, naming the link or joint: a tree that is not one chain (a link with two
//!   branches that both hold revolute joints), floating or planar joints, more than
//!   [`MAX_JOINTS`] revolute joints or none, a non-finite mass, origin, axis or inertia,
//!   and a link of positive mass whose inertia tensor is not positive definite.

use crate::spatial::{parallel_axis_kgm2, rpy, SpatialArm, SpatialLink};
use edrm_config::MAX_JOINTS;
use nalgebra::{Matrix3, Vector3};
use std::collections::HashMap;
use std::path::Path;

/// A URDF's arm: the model and what the stack file's motors are matched against.
#[derive(Debug, Clone)]
pub struct UrdfArm {
    /// The robot's name
    pub robot: String,
    pub arm: SpatialArm,
    /// The revolute joints, base first, and their limits from the URDF
    pub joints: Vec<UrdfJoint>,
    /// Joints held at 0 and merged into their parent's body (a gripper's fingers)
    pub locked: Vec<String>,
}

/// One revolute joint of a [`UrdfArm`].
#[derive(Debug, Clone, PartialEq)]
pub struct UrdfJoint {
    pub name: String,
    /// Position limits [rad] (none for a `continuous` joint)
    pub limits_rad: Option<(f64, f64)>,
    /// Effort limit [N·m] and velocity limit [rad/s] as the URDF states them (0: none)
    pub effort_nm: f64,
    pub velocity_rad_s: f64,
}

/// Why a URDF cannot be the stack's arm.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{0}")]
pub struct UrdfError(pub String);

fn refuse<T>(why: String) -> Result<T, UrdfError> {
    Err(UrdfError(why))
}

/// A rigid transform: a rotation and a translation [m] (into the frame it is given in).
#[derive(Debug, Clone, Copy)]
struct Pose {
    rot: Matrix3<f64>,
    p: Vector3<f64>,
}

impl Pose {
    const IDENTITY: Pose = Pose {
        rot: Matrix3::new(1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0),
        p: Vector3::new(0.0, 0.0, 0.0),
    };

    fn of(o: &urdf_rs::Pose) -> Pose {
        let [r, p, y] = o.rpy.0;
        Pose {
            rot: rpy(r, p, y),
            p: Vector3::from(o.xyz.0),
        }
    }

    /// `self` then `next` (next given in self's frame).
    fn then(&self, next: &Pose) -> Pose {
        Pose {
            rot: self.rot * next.rot,
            p: self.p + self.rot * next.p,
        }
    }
}

/// A body's mass properties as they are gathered: mass, first moment and inertia about
/// the body frame's origin, in that frame.
#[derive(Debug, Clone, Copy, Default)]
struct MassSum {
    m: f64,
    mc: Vector3<f64>,
    i_origin: Matrix3<f64>,
}

impl MassSum {
    /// Adds a part of mass `m`, centre `c` and inertia `ic` about it (body frame).
    fn add(&mut self, m: f64, c: Vector3<f64>, ic: Matrix3<f64>) {
        self.m += m;
        self.mc += c * m;
        self.i_origin += ic + parallel_axis_kgm2(&c, m);
    }

    /// (mass, centre of mass, inertia about it).
    fn total(&self) -> (f64, Vector3<f64>, Matrix3<f64>) {
        if self.m <= 0.0 {
            return (0.0, Vector3::zeros(), Matrix3::zeros());
        }
        let c = self.mc / self.m;
        let ic = self.i_origin - parallel_axis_kgm2(&c, self.m);
        (self.m, c, ic)
    }
}

/// Reads the URDF at `path` under gravity `gravity_m_s2` (base frame).
pub fn load(path: &Path, gravity_m_s2: Vector3<f64>) -> Result<UrdfArm, UrdfError> {
    let robot = urdf_rs::read_file(path)
        .map_err(|e| UrdfError(format!("reading the URDF {}: {e}", path.display())))?;
    from_robot(&robot, gravity_m_s2).map_err(|e| UrdfError(format!("{}: {e}", path.display())))
}

/// [`load`] of URDF text (`origin` names it in errors).
pub fn parse(text: &str, origin: &str, gravity_m_s2: Vector3<f64>) -> Result<UrdfArm, UrdfError> {
    let robot = urdf_rs::read_from_string(text)
        .map_err(|e| UrdfError(format!("reading the URDF {origin}: {e}")))?;
    from_robot(&robot, gravity_m_s2).map_err(|e| UrdfError(format!("{origin}: {e}")))
}

/// The one link no joint has as its child.
fn root_of(robot: &urdf_rs::Robot) -> Result<&str, UrdfError> {
    let roots: Vec<&str> = robot
        .links
        .iter()
        .map(|l| l.name.as_str())
        .filter(|n| robot.joints.iter().all(|j| j.child.link != *n))
        .collect();
    match roots[..] {
        [root] => Ok(root),
        _ => refuse(format!(
            "a serial arm has one root link; this URDF has {} ({})",
            roots.len(),
            roots.join(", ")
        )),
    }
}

/// [`load`] of a robot already read.
pub fn from_robot(
    robot: &urdf_rs::Robot,
    gravity_m_s2: Vector3<f64>,
) -> Result<UrdfArm, UrdfError> {
    let links: HashMap<&str, &urdf_rs::Link> =
        robot.links.iter().map(|l| (l.name.as_str(), l)).collect();
    for l in &robot.links {
        check_inertial(l)?;
    }
    let mut children: HashMap<&str, Vec<&urdf_rs::Joint>> = HashMap::new();
    for j in &robot.joints {
        check_joint(j, &links)?;
        children.entry(j.parent.link.as_str()).or_default().push(j);
    }
    let root = root_of(robot)?;
    let mut w = Walk {
        links: &links,
        children: &children,
        bodies: Vec::new(),
        joints: Vec::new(),
        locked: Vec::new(),
    };
    w.visit(root, Pose::IDENTITY, None)?;
    if w.bodies.is_empty() {
        return refuse("the URDF has no revolute or continuous joint".into());
    }
    if w.bodies.len() > MAX_JOINTS {
        return refuse(format!(
            "{} revolute joints; the stack runs at most {MAX_JOINTS}",
            w.bodies.len()
        ));
    }
    let spatial: Vec<SpatialLink> = w
        .bodies
        .iter()
        .map(|(mut link, sum)| {
            (link.mass_kg, link.com_m, link.inertia_kgm2) = sum.total();
            link
        })
        .collect();
    let arm = SpatialArm::new(&spatial, gravity_m_s2)
        .ok_or_else(|| UrdfError("no joint to move".into()))?;
    Ok(UrdfArm {
        robot: robot.name.clone(),
        arm,
        joints: w.joints,
        locked: w.locked,
    })
}

/// The tree walk: the bodies found so far (each a revolute joint and the mass it
/// moves), their joints, and the joints locked.
struct Walk<'a> {
    links: &'a HashMap<&'a str, &'a urdf_rs::Link>,
    children: &'a HashMap<&'a str, Vec<&'a urdf_rs::Joint>>,
    bodies: Vec<(SpatialLink, MassSum)>,
    joints: Vec<UrdfJoint>,
    locked: Vec<String>,
}

fn is_revolute(t: &urdf_rs::JointType) -> bool {
    matches!(
        t,
        urdf_rs::JointType::Revolute | urdf_rs::JointType::Continuous
    )
}

impl Walk<'_> {
    /// Whether the subtree from link `name` holds a revolute joint.
    fn moves(&self, name: &str) -> bool {
        self.children.get(name).is_some_and(|js| {
            js.iter()
                .any(|j| is_revolute(&j.joint_type) || self.moves(&j.child.link))
        })
    }

    /// A body that revolute joint `j` (at `at` in its parent's frame) moves, its mass
    /// summed as the walk finds it.
    fn add_body(&mut self, j: &urdf_rs::Joint, at: &Pose) {
        let axis = Vector3::from(j.axis.xyz.0);
        self.bodies.push((
            SpatialLink {
                origin_rot: at.rot,
                origin_m: at.p,
                axis: axis / axis.norm(),
                ..SpatialLink::NONE
            },
            MassSum::default(),
        ));
        self.joints.push(UrdfJoint {
            name: j.name.clone(),
            limits_rad: (j.joint_type == urdf_rs::JointType::Revolute)
                .then_some((j.limit.lower, j.limit.upper)),
            effort_nm: j.limit.effort,
            velocity_rad_s: j.limit.velocity,
        });
    }

    /// Link `name`, at `pose` in the frame of `body` (none: the base), and its subtree.
    fn visit(&mut self, name: &str, pose: Pose, body: Option<usize>) -> Result<(), UrdfError> {
        let link = self.links[name];
        if let Some(b) = body {
            let inertial = &link.inertial;
            let at = pose.then(&Pose::of(&inertial.origin));
            self.bodies[b].1.add(
                inertial.mass.value,
                at.p,
                at.rot * tensor(&inertial.inertia) * at.rot.transpose(),
            );
        }
        let kids: Vec<&urdf_rs::Joint> = self.children.get(name).cloned().unwrap_or_default();
        let moving: Vec<&str> = kids
            .iter()
            .filter(|j| is_revolute(&j.joint_type) || self.moves(&j.child.link))
            .map(|j| j.name.as_str())
            .collect();
        if moving.len() > 1 {
            return refuse(format!(
                "not a serial chain: link {name} has {} branches that hold revolute joints ({})",
                moving.len(),
                moving.join(", ")
            ));
        }
        for j in kids {
            let at = pose.then(&Pose::of(&j.origin));
            match j.joint_type {
                urdf_rs::JointType::Revolute | urdf_rs::JointType::Continuous => {
                    self.add_body(j, &at);
                    self.visit(&j.child.link, Pose::IDENTITY, Some(self.bodies.len() - 1))?;
                }
                urdf_rs::JointType::Fixed => self.visit(&j.child.link, at, body)?,
                urdf_rs::JointType::Prismatic if !self.moves(&j.child.link) => {
                    self.locked.push(j.name.clone());
                    self.visit(&j.child.link, at, body)?;
                }
                _ => {
                    return refuse(format!(
                        "joint {} is {:?}: this model has revolute joints (a prismatic one only at the chain's end, locked at 0)",
                        j.name, j.joint_type
                    ))
                }
            }
        }
        Ok(())
    }
}

/// The inertia tensor of a URDF `<inertia>`.
fn tensor(i: &urdf_rs::Inertia) -> Matrix3<f64> {
    Matrix3::new(
        i.ixx, i.ixy, i.ixz, i.ixy, i.iyy, i.iyz, i.ixz, i.iyz, i.izz,
    )
}

fn finite3(v: &[f64; 3]) -> bool {
    v.iter().all(|x| x.is_finite())
}

fn check_inertial(l: &urdf_rs::Link) -> Result<(), UrdfError> {
    let i = &l.inertial;
    let m = i.mass.value;
    let t = tensor(&i.inertia);
    if !m.is_finite() || m < 0.0 {
        return refuse(format!(
            "link {}: mass {m} kg (finite and not negative, please)",
            l.name
        ));
    }
    if !t.iter().all(|x| x.is_finite()) || !finite3(&i.origin.xyz.0) || !finite3(&i.origin.rpy.0) {
        return refuse(format!(
            "link {}: a non-finite inertia or inertial origin",
            l.name
        ));
    }
    if m > 0.0 && t.cholesky().is_none() {
        return refuse(format!(
            "link {}: its inertia tensor (ixx {}, iyy {}, izz {}, ixy {}, ixz {}, iyz {}) is not positive definite",
            l.name, i.inertia.ixx, i.inertia.iyy, i.inertia.izz, i.inertia.ixy, i.inertia.ixz, i.inertia.iyz
        ));
    }
    Ok(())
}

fn check_joint(j: &urdf_rs::Joint, links: &HashMap<&str, &urdf_rs::Link>) -> Result<(), UrdfError> {
    for end in [&j.parent.link, &j.child.link] {
        if !links.contains_key(end.as_str()) {
            return refuse(format!("joint {}: link {end} is not in the URDF", j.name));
        }
    }
    if !finite3(&j.origin.xyz.0) || !finite3(&j.origin.rpy.0) {
        return refuse(format!("joint {}: a non-finite origin", j.name));
    }
    let axis = Vector3::from(j.axis.xyz.0);
    if is_revolute(&j.joint_type) && !(axis.norm().is_finite() && axis.norm() > 1e-9) {
        return refuse(format!(
            "joint {}: its axis {:?} is not a direction",
            j.name, j.axis.xyz.0
        ));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::arm::Dynamics as _;

    const G: Vector3<f64> = Vector3::new(0.0, 0.0, -9.81);

    /// A two-joint arm: base → (revolute z) upper → (fixed) sensor → (revolute y)
    /// fore → (prismatic) finger, with `extra` spliced into the robot element.
    fn urdf(extra: &str, upper_ixx: &str) -> String {
        format!(
            r#"<robot name="two">
  <link name="base"/>
  <link name="upper"><inertial><origin xyz="0 0 0.2"/><mass value="2"/>
    <inertia ixx="{upper_ixx}" iyy="0.03" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <link name="sensor"><inertial><origin xyz="0 0 0.05"/><mass value="0.5"/>
    <inertia ixx="0.001" iyy="0.001" izz="0.001" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <link name="fore"><inertial><origin xyz="0.15 0 0" rpy="0 0.3 0"/><mass value="1"/>
    <inertia ixx="0.002" iyy="0.01" izz="0.01" ixy="0.0005" ixz="0" iyz="0"/></inertial></link>
  <link name="finger"><inertial><mass value="0.1"/>
    <inertia ixx="0.0001" iyy="0.0001" izz="0.0001" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <joint name="j1" type="revolute"><parent link="base"/><child link="upper"/>
    <origin xyz="0 0 0.1"/><axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="50" velocity="2"/></joint>
  <joint name="mount" type="fixed"><parent link="upper"/><child link="sensor"/><origin xyz="0 0 0.4"/></joint>
  <joint name="j2" type="continuous"><parent link="sensor"/><child link="fore"/>
    <origin xyz="0 0 0.1" rpy="0.2 0 0"/><axis xyz="0 1 0"/></joint>
  <joint name="grip" type="prismatic"><parent link="fore"/><child link="finger"/>
    <origin xyz="0.3 0 0"/><axis xyz="1 0 0"/><limit lower="0" upper="0.04" effort="10" velocity="0.1"/></joint>
  {extra}
</robot>"#
        )
    }

    fn read(text: &str) -> Result<UrdfArm, UrdfError> {
        from_robot(&urdf_rs::read_from_string(text).unwrap(), G)
    }

    #[test]
    fn a_chain_with_a_fixed_link_and_a_finger_merges_them_into_their_bodies() {
        let a = read(&urdf("", "0.03")).unwrap();
        assert_eq!(a.arm.joints(), 2);
        let names: Vec<&str> = a.joints.iter().map(|j| j.name.as_str()).collect();
        assert_eq!(names, ["j1", "j2"]);
        assert_eq!(a.joints[0].limits_rad, Some((-3.0, 3.0)));
        assert_eq!(a.joints[1].limits_rad, None, "continuous");
        assert_eq!(a.locked, ["grip"]);
        let [upper, fore] = [a.arm.links()[0], a.arm.links()[1]];
        // Body 1: upper (2 kg at z 0.2) and the sensor (0.5 kg at z 0.45).
        assert!((upper.mass_kg - 2.5).abs() < 1e-15);
        assert!(
            (upper.com_m - Vector3::new(0.0, 0.0, (2.0 * 0.2 + 0.5 * 0.45) / 2.5)).norm() < 1e-15
        );
        // j2 sits 0.5 above upper's frame (the fixed mount's 0.4, then its own 0.1).
        assert!((fore.origin_m - Vector3::new(0.0, 0.0, 0.5)).norm() < 1e-15);
        // Body 2: fore (1 kg) and the locked finger (0.1 kg at x 0.3).
        assert!((fore.mass_kg - 1.1).abs() < 1e-15);
        // The merged inertia is the parts' about the common centre (parallel axes).
        let c = fore.com_m;
        let m = fore.inertia_kgm2;
        assert!((m - m.transpose()).abs().max() < 1e-15 && m.cholesky().is_some());
        assert!((c.x - (0.15 + 0.1 * 0.3) / 1.1).abs() < 1e-15, "{c}");
    }

    #[test]
    fn what_is_not_a_stack_arm_is_refused_naming_the_link_or_joint() {
        let branch = r#"<link name="other"/><joint name="j3" type="revolute"><parent link="upper"/><child link="other"/><axis xyz="1 0 0"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>"#;
        let e = read(&urdf(branch, "0.03")).unwrap_err().0;
        assert!(
            e.contains("not a serial chain: link upper has 2 branches")
                && e.contains("j3")
                && e.contains("mount"),
            "{e}"
        );
        let e = read(&urdf("", "-0.03")).unwrap_err().0;
        assert!(
            e.contains("link upper: its inertia tensor") && e.contains("not positive definite"),
            "{e}"
        );
        let e = read(&urdf("", "NaN")).unwrap_err().0;
        assert!(e.contains("link upper: a non-finite inertia"), "{e}");
        let floating = r#"<link name="free"/><joint name="fly" type="floating"><parent link="base"/><child link="free"/></joint>"#;
        let e = read(&urdf(floating, "0.03")).unwrap_err().0;
        assert!(e.contains("joint fly is Floating"), "{e}");
        let e = load(Path::new("/nonexistent/arm.urdf"), G).unwrap_err().0;
        assert!(
            e.starts_with("reading the URDF /nonexistent/arm.urdf"),
            "{e}"
        );
    }
}
