//! A spatial serial arm: revolute joints about any axis, link frames placed by their
//! joints' origins, full 3×3 inertia tensors — the arms of a URDF ([`crate::urdf`]), of
//! which the paper's planar arm ([`crate::arm`]) is the special case (issue 42).
//!
//! τ comes from a recursive Newton–Euler pass
//! ([`SpatialArm::inverse_dynamics`]; Craig, *Introduction to Robotics*, §6.5; Featherstone,
//! *Rigid Body Dynamics Algorithms*, §5.3), each link's quantities in its own frame:
//!
//! - outward, for i = 1 … n, with ᵖRᵢ = R_origin,i · Rot(âᵢ, qᵢ) the rotation from link
//!   i's frame to its parent's and pᵢ its origin in the parent's frame:
//!   ωᵢ = ᵖRᵢᵀ ωₚ + âᵢ q̇ᵢ,
//!   ω̇ᵢ = ᵖRᵢᵀ ω̇ₚ + (ᵖRᵢᵀ ωₚ) × âᵢ q̇ᵢ + âᵢ q̈ᵢ,
//!   v̇ᵢ = ᵖRᵢᵀ (v̇ₚ + ω̇ₚ × pᵢ + ωₚ × (ωₚ × pᵢ)), with v̇₀ = −g (gravity as an upward
//!   acceleration of the base), and at the centre of mass cᵢ:
//!   v̇cᵢ = v̇ᵢ + ω̇ᵢ × cᵢ + ωᵢ × (ωᵢ × cᵢ), Fᵢ = mᵢ v̇cᵢ, Nᵢ = Icᵢ ω̇ᵢ + ωᵢ × Icᵢ ωᵢ;
//! - inward, for i = n … 1: fᵢ = Fᵢ + ⁱRᵢ₊₁ fᵢ₊₁,
//!   nᵢ = Nᵢ + ⁱRᵢ₊₁ nᵢ₊₁ + cᵢ × Fᵢ + pᵢ₊₁ × ⁱRᵢ₊₁ fᵢ₊₁, and τᵢ = nᵢ · âᵢ.
//!
//! C(q, q̇) q̇ + G(q) is one such pass with q̈ = 0; M(q) comes from the
//! composite-rigid-body algorithm ([`SpatialArm`]'s `crba`) on the same rotations, and
//! the plant's solve is a Cholesky on the n × n block. Nothing allocates: the links are
//! a fixed array of [`MAX_JOINTS`], as in the planar arm.

use crate::arm::{Dynamics, JMat, JVec};
use edrm_config::MAX_JOINTS;
use nalgebra::{Matrix3, Vector3};

/// One joint of the chain and the link it moves.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SpatialLink {
    /// The joint frame's rotation relative to the parent link's frame at q = 0
    /// (URDF `<origin rpy>`)
    pub origin_rot: Matrix3<f64>,
    /// The joint frame's origin in the parent link's frame [m] (URDF `<origin xyz>`)
    pub origin_m: Vector3<f64>,
    /// The joint's axis in its own frame (a unit vector; URDF `<axis>`)
    pub axis: Vector3<f64>,
    /// The link's mass [kg]
    pub mass_kg: f64,
    /// The link's centre of mass in its frame [m]
    pub com_m: Vector3<f64>,
    /// The link's inertia tensor about its centre of mass, in its frame [kg·m²]
    pub inertia_kgm2: Matrix3<f64>,
}

impl SpatialLink {
    /// A link of no mass on a joint about z at the parent's origin (the filler of the
    /// unused entries).
    pub const NONE: SpatialLink = SpatialLink {
        origin_rot: Matrix3::new(1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0),
        origin_m: Vector3::new(0.0, 0.0, 0.0),
        axis: Vector3::new(0.0, 0.0, 1.0),
        mass_kg: 0.0,
        com_m: Vector3::new(0.0, 0.0, 0.0),
        inertia_kgm2: Matrix3::new(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0),
    };
}

/// A serial arm of revolute joints in space.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SpatialArm {
    n: usize,
    /// The links as given (what [`SpatialArm::links`] returns)
    links: [SpatialLink; MAX_JOINTS],
    /// Gravity in the base frame [m/s²] (e.g. (0, 0, −9.81))
    gravity_m_s2: Vector3<f64>,
    /// The same links in frames whose joint axis is z ([`Frame`]): what the recursions
    /// run on
    frames: [Frame; MAX_JOINTS],
}

/// A link in a frame turned so that its joint's axis is z: link i's frame is turned by
/// Qᵢ (Qᵢ ẑ = âᵢ, [`to_z`]), so that its rotation into its parent's turned frame is
/// Qₚᵀ Oᵢ Qᵢ · Rz(qᵢ) and every quantity of the link is expressed through Qᵢᵀ. The
/// dynamics are the same (τᵢ = nᵢ · âᵢ is the z component of the turned moment); the
/// rotations cost 12 products instead of 27 and the products with the axis none.
/// For a URDF whose axes are already z (most), Qᵢ is exactly the identity.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Frame {
    /// Qₚᵀ Oᵢ Qᵢ: the rotation into the parent's frame at q = 0
    o: Matrix3<f64>,
    /// The joint's origin in the parent's frame, Qₚᵀ pᵢ [m]
    p_m: Vector3<f64>,
    /// Mass [kg]
    mass_kg: f64,
    /// Centre of mass, Qᵢᵀ cᵢ [m]
    com_m: Vector3<f64>,
    /// Inertia about the centre of mass, Qᵢᵀ Icᵢ Qᵢ [kg·m²]
    inertia_kgm2: Matrix3<f64>,
    /// First moment m cᵢ [kg·m]
    h_kgm: Vector3<f64>,
    /// Inertia about the joint's origin, Icᵢ + m (|c|² 1 − c cᵀ) [kg·m²]
    inertia_o_kgm2: Matrix3<f64>,
}

/// A rotation Q with Q ẑ = `a` (a unit vector): the identity for ẑ itself.
fn to_z(a: &Vector3<f64>) -> Matrix3<f64> {
    let helper = if a.x.abs() < 0.9 {
        Vector3::x()
    } else {
        Vector3::y()
    };
    let x = (helper - a * helper.dot(a)).normalize();
    let y = a.cross(&x);
    Matrix3::from_columns(&[x, y, *a])
}

impl Frame {
    fn of(l: &SpatialLink, q_parent: &Matrix3<f64>) -> (Frame, Matrix3<f64>) {
        let q = to_z(&l.axis);
        let com_m = q.tr_mul(&l.com_m);
        let inertia_kgm2 = q.tr_mul(&l.inertia_kgm2) * q;
        let frame = Frame {
            o: q_parent.tr_mul(&l.origin_rot) * q,
            p_m: q_parent.tr_mul(&l.origin_m),
            mass_kg: l.mass_kg,
            com_m,
            inertia_kgm2,
            h_kgm: com_m * l.mass_kg,
            inertia_o_kgm2: inertia_kgm2 + parallel_axis_kgm2(&com_m, l.mass_kg),
        };
        (frame, q)
    }
}

/// The parallel-axis (Steiner) term m (|r|² 1 − r rᵀ) [kg·m²]: what a mass `mass_kg` at
/// `r` adds to an inertia about the origin beyond its own about its centre.
pub(crate) fn parallel_axis_kgm2(r: &Vector3<f64>, mass_kg: f64) -> Matrix3<f64> {
    (Matrix3::identity() * r.dot(r) - r * r.transpose()) * mass_kg
}

/// The rotation by `angle` [rad] about the unit axis `a` (Rodrigues).
pub fn axis_angle(a: &Vector3<f64>, angle: f64) -> Matrix3<f64> {
    let k = a.cross_matrix();
    let (s, c) = angle.sin_cos();
    Matrix3::identity() + k * s + k * k * (1.0 - c)
}

/// The rotation of roll, pitch, yaw [rad] as URDF composes them: Rz(yaw) Ry(pitch)
/// Rx(roll).
pub fn rpy(roll: f64, pitch: f64, yaw: f64) -> Matrix3<f64> {
    axis_angle(&Vector3::z(), yaw)
        * axis_angle(&Vector3::y(), pitch)
        * axis_angle(&Vector3::x(), roll)
}

impl SpatialArm {
    /// An arm of `links.len()` links (1 ..= [`MAX_JOINTS`]), base first, under
    /// `gravity_m_s2` (base frame); `None` for another link count.
    pub fn new(links: &[SpatialLink], gravity_m_s2: Vector3<f64>) -> Option<SpatialArm> {
        if !(1..=MAX_JOINTS).contains(&links.len()) {
            return None;
        }
        let mut all = [SpatialLink::NONE; MAX_JOINTS];
        all[..links.len()].copy_from_slice(links);
        let mut q_parent = Matrix3::identity();
        let frames = all.map(|l| {
            let (f, q) = Frame::of(&l, &q_parent);
            q_parent = q;
            f
        });
        Some(SpatialArm {
            n: links.len(),
            links: all,
            gravity_m_s2,
            frames,
        })
    }

    /// The links, base first.
    pub fn links(&self) -> &[SpatialLink] {
        &self.links[..self.n]
    }
}

/// Each link's rotation into its parent's frame at q, base first (turned frames).
type Rotations<const N: usize> = [Matrix3<f64>; N];

/// `$body` with `$n` (1 ..= [`MAX_JOINTS`], the arm's joint count) as the constant `$N`:
/// the recursions take the joint count as a constant, so that their loops over joints
/// unroll and their arrays are the arm's size (the operations and their order are the
/// same as with a count known only at run time).
macro_rules! by_joints {
    ($n:expr, $N:ident => $body:expr) => {
        by_joints!(@ $n, $N => $body; 1 2 3 4 5 6 7)
    };
    (@ $n:expr, $N:ident => $body:expr; $($k:literal)+) => {
        match $n {
            $($k => {
                const $N: usize = $k;
                $body
            })+
            _ => {
                const $N: usize = MAX_JOINTS;
                $body
            }
        }
    };
}
const _: () = assert!(
    MAX_JOINTS == 8,
    "by_joints! names each joint count below MAX_JOINTS"
);

/// The z axis times `c`: what a joint's rate or acceleration adds to its link's.
fn along_z(c: f64) -> Vector3<f64> {
    Vector3::new(0.0, 0.0, c)
}

impl SpatialArm {
    /// Oᵢ' Rz(qᵢ) for each joint: the first two columns turned by qᵢ, the third kept.
    /// `N` is the joint count (every recursion below takes it as a constant, so that
    /// its loops unroll: [`by_joints`]).
    fn rotations<const N: usize>(&self, q: &JVec) -> Rotations<N> {
        let mut rot = [Matrix3::identity(); N];
        for i in 0..N {
            let o = &self.frames[i].o;
            let (s, c) = q[i].sin_cos();
            let (x, y) = (o.column(0), o.column(1));
            rot[i] = Matrix3::from_columns(&[x * c + y * s, y * c - x * s, o.column(2).into()]);
        }
        rot
    }

    /// M q̈ = rhs by an LDLᵀ factorisation of the leading n × n block only (the rest of
    /// `m` is the identity padding; no square roots, one division per joint); none when
    /// `m` is not positive definite or not finite.
    fn ldlt_solve<const N: usize>(m: &JMat, rhs: &JVec) -> Option<JVec> {
        let n = N;
        // `l[i][k]` for k < i: the unit lower factor; `inv_d[j]` = 1 / D_jj.
        let mut l = [[0.0; N]; N];
        let (mut d_of, mut inv_d) = ([0.0; N], [0.0; N]);
        for j in 0..n {
            // v_k = L_jk D_kk for k < j.
            let mut v = [0.0; N];
            let mut d = m[(j, j)];
            for k in 0..j {
                v[k] = l[j][k] * d_of[k];
                d -= l[j][k] * v[k];
            }
            if d.is_nan() || d <= 0.0 {
                return None;
            }
            d_of[j] = d;
            inv_d[j] = 1.0 / d;
            for i in j + 1..n {
                let mut s = m[(i, j)];
                for k in 0..j {
                    s -= l[i][k] * v[k];
                }
                l[i][j] = s * inv_d[j];
            }
        }
        let mut x = *rhs;
        for i in 0..n {
            for k in 0..i {
                x[i] -= l[i][k] * x[k];
            }
        }
        for i in 0..n {
            x[i] *= inv_d[i];
        }
        for i in (0..n).rev() {
            for k in i + 1..n {
                x[i] -= l[k][i] * x[k];
            }
        }
        Some(x)
    }

    /// M(q) by the composite-rigid-body algorithm (Featherstone, *Rigid Body Dynamics
    /// Algorithms*, §6.2), in the links' own (turned) frames: each link's composite
    /// inertia (it and every link after it) about its joint's origin — mass m, first
    /// moment h, and rotational inertia I —, then, for joint i, the force and moment
    /// (ẑ × h, I ẑ) that a unit q̈ᵢ takes, carried towards the base: M_ji is the z
    /// component of the moment in frame j. Padded with the identity beyond the joint
    /// count.
    fn crba<const N: usize>(&self, rot: &Rotations<N>) -> JMat {
        let n = N;
        let mut m_kg = [0.0; N];
        let mut h = [Vector3::zeros(); N];
        let mut inertia = [Matrix3::zeros(); N];
        for i in (0..n).rev() {
            let f = &self.frames[i];
            m_kg[i] += f.mass_kg;
            h[i] += f.h_kgm;
            inertia[i] += f.inertia_o_kgm2;
            if i > 0 {
                // Link i's composite, moved into frame i − 1 (rotated, then shifted
                // by the joint's origin p there).
                let (r, p) = (rot[i], f.p_m);
                let hr = r * h[i];
                let moved = r * inertia[i] * r.transpose()
                    + parallel_axis_kgm2(&p, m_kg[i])
                    + Matrix3::identity() * (2.0 * p.dot(&hr))
                    - p * hr.transpose()
                    - hr * p.transpose();
                m_kg[i - 1] += m_kg[i];
                h[i - 1] += hr + p * m_kg[i];
                inertia[i - 1] += moved;
            }
        }
        let mut m = JMat::identity();
        // Column i's force and moment, ẑ × h and I ẑ, carried towards the base one
        // joint at a time: every column through joint j + 1 at once (the columns are
        // independent chains, so the processor runs them side by side; each column
        // sees the same operations in the same order as carried one by one).
        let mut f = [Vector3::zeros(); N];
        let mut nm = [Vector3::zeros(); N];
        for i in 0..n {
            f[i] = Vector3::new(-h[i].y, h[i].x, 0.0);
            nm[i] = inertia[i].column(2).into();
            m[(i, i)] = nm[i].z;
        }
        for j in (0..n.saturating_sub(1)).rev() {
            let (r, p) = (rot[j + 1], self.frames[j + 1].p_m);
            for i in j + 1..n {
                f[i] = r * f[i];
                nm[i] = r * nm[i] + p.cross(&f[i]);
                m[(i, j)] = nm[i].z;
                m[(j, i)] = nm[i].z;
            }
        }
        m
    }

    /// The recursion of [`Dynamics::inverse_dynamics`] on rotations already computed
    /// (turned frames: each axis is z).
    fn rnea<const N: usize>(
        &self,
        rot: &Rotations<N>,
        qd: &JVec,
        qdd: &JVec,
        with_gravity: bool,
    ) -> JVec {
        let n = N;
        let mut force = [Vector3::zeros(); N];
        let mut moment = [Vector3::zeros(); N];
        let (mut w, mut wd) = (Vector3::zeros(), Vector3::zeros());
        let mut vd = if with_gravity {
            -self.gravity_m_s2
        } else {
            Vector3::zeros()
        };
        for i in 0..n {
            let f = &self.frames[i];
            let r = &rot[i];
            let p = &f.p_m;
            let vd_i = r.tr_mul(&(vd + wd.cross(p) + w.cross(&w.cross(p))));
            let w_in = r.tr_mul(&w);
            let w_i = w_in + along_z(qd[i]);
            // ω̇ᵢ = Rᵀ ω̇ₚ + (Rᵀ ωₚ) × ẑ q̇ᵢ + ẑ q̈ᵢ.
            let wd_i = r.tr_mul(&wd) + Vector3::new(w_in.y * qd[i], -w_in.x * qd[i], qdd[i]);
            let c = &f.com_m;
            let vc = vd_i + wd_i.cross(c) + w_i.cross(&w_i.cross(c));
            force[i] = vc * f.mass_kg;
            moment[i] = f.inertia_kgm2 * wd_i + w_i.cross(&(f.inertia_kgm2 * w_i));
            (w, wd, vd) = (w_i, wd_i, vd_i);
        }
        let mut tau = JVec::zeros();
        let (mut f_next, mut n_next) = (Vector3::zeros(), Vector3::zeros());
        for i in (0..n).rev() {
            let f = &self.frames[i];
            // The child's force and moment in this link's frame, and where it acts.
            let (f_child, n_child, p_child) = if i + 1 < n {
                let r = rot[i + 1];
                (r * f_next, r * n_next, self.frames[i + 1].p_m)
            } else {
                (Vector3::zeros(), Vector3::zeros(), Vector3::zeros())
            };
            let f_i = force[i] + f_child;
            let n_i = moment[i] + n_child + f.com_m.cross(&force[i]) + p_child.cross(&f_child);
            tau[i] = n_i.z;
            (f_next, n_next) = (f_i, n_i);
        }
        tau
    }
}

impl Dynamics for SpatialArm {
    fn joints(&self) -> usize {
        self.n
    }

    /// τ = M(q) q̈ + C(q, q̇) q̇ + γ G(q), γ = 1 when `with_gravity` (the module's
    /// recursion).
    fn inverse_dynamics(&self, q: &JVec, qd: &JVec, qdd: &JVec, with_gravity: bool) -> JVec {
        by_joints!(self.n, N => self.rnea::<N>(&self.rotations::<N>(q), qd, qdd, with_gravity))
    }

    /// M(q) by [`SpatialArm::crba`] (one pass instead of a recursion per column).
    fn mass_matrix(&self, q: &JVec) -> JMat {
        by_joints!(self.n, N => self.crba::<N>(&self.rotations::<N>(q)))
    }

    /// [`SpatialArm::ldlt_solve`]: n × n, not the padded 8 × 8.
    fn solve_inertia(&self, m: &JMat, rhs: &JVec) -> Option<JVec> {
        by_joints!(self.n, N => Self::ldlt_solve::<N>(m, rhs))
    }

    /// Potential energy −Σ mᵢ g·p_cᵢ of the links [J], p_cᵢ their centres of mass in
    /// the base frame (zero with every centre of mass at the base's origin height).
    fn potential_energy(&self, q: &JVec) -> f64 {
        by_joints!(self.n, N => {
            let (mut rot, mut p) = (Matrix3::identity(), Vector3::zeros());
            let mut energy = 0.0;
            for (f, r) in self.frames[..N].iter().zip(&self.rotations::<N>(q)) {
                p += rot * f.p_m;
                rot *= r;
                energy -= f.mass_kg * self.gravity_m_s2.dot(&(p + rot * f.com_m));
            }
            energy
        })
    }

    /// M(q) and C(q, q̇) q̇ + G(q) on one set of rotations: one recursion for the bias.
    fn mass_and_bias(&self, q: &JVec, qd: &JVec) -> (JMat, JVec) {
        by_joints!(self.n, N => {
            let rot = self.rotations::<N>(q);
            (self.crba::<N>(&rot), self.rnea::<N>(&rot, qd, &JVec::zeros(), true))
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::arm::Arm;
    use edrm_config::params::LinkParams;

    /// The planar arm as a spatial one: joints about z, each link along its x axis,
    /// gravity along −y (the planar arm's vertical plane is x–y).
    fn planar_as_spatial(links: &[LinkParams], g: f64) -> SpatialArm {
        let mut out = Vec::new();
        let mut prev_len = 0.0;
        for l in links {
            out.push(SpatialLink {
                origin_rot: Matrix3::identity(),
                origin_m: Vector3::new(prev_len, 0.0, 0.0),
                axis: Vector3::z(),
                mass_kg: l.mass_kg,
                com_m: Vector3::new(l.com_m, 0.0, 0.0),
                inertia_kgm2: Matrix3::from_diagonal(&Vector3::new(0.0, 0.0, l.inertia_kgm2)),
            });
            prev_len = l.length_m;
        }
        SpatialArm::new(&out, Vector3::new(0.0, -g, 0.0)).unwrap()
    }

    #[test]
    fn the_planar_arm_is_the_special_case_within_1e_12() {
        let links = [
            LinkParams {
                length_m: 0.5,
                com_m: 0.25,
                mass_kg: 3.0,
                inertia_kgm2: 0.07,
            },
            LinkParams {
                length_m: 0.4,
                com_m: 0.18,
                mass_kg: 2.0,
                inertia_kgm2: 0.03,
            },
            LinkParams {
                length_m: 0.3,
                com_m: 0.1,
                mass_kg: 1.0,
                inertia_kgm2: 0.01,
            },
        ];
        let planar = Arm::new(&links, 9.81);
        let spatial = planar_as_spatial(&links, 9.81);
        let mut seed = 7u64;
        let mut rnd = || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((seed >> 11) as f64 / (1u64 << 53) as f64) * 4.0 - 2.0
        };
        for _ in 0..200 {
            let (mut q, mut qd, mut qdd) = (JVec::zeros(), JVec::zeros(), JVec::zeros());
            for j in 0..3 {
                (q[j], qd[j], qdd[j]) = (rnd(), rnd(), rnd());
            }
            let a = planar.inverse_dynamics(&q, &qd, &qdd, true);
            let b = spatial.inverse_dynamics(&q, &qd, &qdd, true);
            for j in 0..3 {
                assert!((a[j] - b[j]).abs() <= 1e-12 * (1.0 + a[j].abs()), "{a} {b}");
            }
            let (ma, mb) = (planar.mass_matrix(&q), spatial.mass_matrix(&q));
            assert!((ma - mb).abs().max() <= 1e-12, "{ma} {mb}");
        }
    }

    #[test]
    fn the_mass_matrix_is_symmetric_positive_definite_for_a_twisted_chain() {
        // Axes about x, y, z in turn, offsets in every direction, full inertias.
        let inertia = Matrix3::new(
            0.02, 0.001, -0.002, 0.001, 0.03, 0.0015, -0.002, 0.0015, 0.025,
        );
        let links: Vec<SpatialLink> = (0..6)
            .map(|k| SpatialLink {
                origin_rot: rpy(0.1 * k as f64, -0.2, 0.3),
                origin_m: Vector3::new(0.1, -0.05 * k as f64, 0.2),
                axis: [Vector3::x(), Vector3::y(), Vector3::z()][k % 3],
                mass_kg: 1.0 + k as f64,
                com_m: Vector3::new(0.02, 0.03, -0.01),
                inertia_kgm2: inertia,
            })
            .collect();
        let arm = SpatialArm::new(&links, Vector3::new(0.0, 0.0, -9.81)).unwrap();
        let mut q = JVec::zeros();
        for j in 0..6 {
            q[j] = 0.3 * j as f64 - 0.7;
        }
        let m = arm.mass_matrix(&q);
        assert!((m - m.transpose()).abs().max() < 1e-12, "{m}");
        assert!(m.cholesky().is_some(), "{m}");
        // The kinetic energy ½ q̇ᵀ M q̇ equals the power balance's: q̇ · τ(q̈ = 0 part
        // removed) is 0 for a Coriolis term (q̇ᵀ C q̇ is not zero in general, but
        // q̇ᵀ (Ṁ − 2C) q̇ = 0): checked through a finite difference of M along q̇.
        let mut qd = JVec::zeros();
        for j in 0..6 {
            qd[j] = 0.5 - 0.2 * j as f64;
        }
        let h = 1e-6;
        let m_dot = (arm.mass_matrix(&(q + qd * h)) - arm.mass_matrix(&(q - qd * h))) / (2.0 * h);
        let c_qd = arm.coriolis(&q, &qd);
        let skew = (qd.transpose() * m_dot * qd)[0] - 2.0 * qd.dot(&c_qd);
        assert!(skew.abs() < 1e-6, "q̇ᵀ(Ṁ − 2C)q̇ = {skew}");
    }

    #[test]
    fn the_composite_rigid_body_mass_matrix_and_the_fused_bias_equal_the_recursion_per_column() {
        let inertia = Matrix3::new(
            0.02, 0.001, -0.002, 0.001, 0.03, 0.0015, -0.002, 0.0015, 0.025,
        );
        let links: Vec<SpatialLink> = (0..7)
            .map(|k| SpatialLink {
                origin_rot: rpy(0.4 * k as f64, -0.3, 0.2 * k as f64),
                origin_m: Vector3::new(0.05 * k as f64, 0.1, -0.15),
                axis: Vector3::new(0.3, -0.5 + 0.1 * k as f64, 0.8).normalize(),
                mass_kg: 0.5 + k as f64,
                com_m: Vector3::new(0.03, -0.02, 0.05 * k as f64),
                inertia_kgm2: inertia * (1.0 + 0.3 * k as f64),
            })
            .collect();
        let arm = SpatialArm::new(&links, Vector3::new(0.0, 0.0, -9.81)).unwrap();
        let zero = JVec::zeros();
        for s in 0..50 {
            let (mut q, mut qd) = (JVec::zeros(), JVec::zeros());
            for j in 0..7 {
                q[j] = (0.7 * (s * 7 + j) as f64).sin() * 3.0;
                qd[j] = (1.3 * (s + j) as f64).cos() * 2.0;
            }
            let mut by_columns = JMat::identity();
            for k in 0..7 {
                let mut e = JVec::zeros();
                e[k] = 1.0;
                let col = arm.inverse_dynamics(&q, &zero, &e, false);
                for i in 0..7 {
                    by_columns[(i, k)] = col[i];
                }
            }
            let (m, bias) = arm.mass_and_bias(&q, &qd);
            let scale = by_columns.abs().max();
            assert!(
                (m - by_columns).abs().max() <= 1e-12 * scale,
                "{m} {by_columns}"
            );
            assert_eq!(m, arm.mass_matrix(&q));
            let want = arm.inverse_dynamics(&q, &qd, &zero, true);
            assert!(
                (bias - want).abs().max() <= 1e-12 * want.abs().max(),
                "{bias} {want}"
            );
            // The n × n solve is nalgebra's on the padded matrix.
            let x = arm.solve_inertia(&m, &bias).unwrap();
            let y = m.cholesky().unwrap().solve(&bias);
            assert!((x - y).abs().max() <= 1e-12 * y.abs().max(), "{x} {y}");
        }
    }

    #[test]
    fn a_matrix_that_is_not_positive_definite_or_not_finite_has_no_solve() {
        let arm = SpatialArm::new(&[SpatialLink::NONE; 2], Vector3::zeros()).unwrap();
        let mut m = JMat::identity();
        m[(1, 1)] = -1.0;
        assert!(arm.solve_inertia(&m, &JVec::zeros()).is_none());
        m[(1, 1)] = f64::NAN;
        assert!(arm.solve_inertia(&m, &JVec::zeros()).is_none());
    }

    #[test]
    fn a_link_count_outside_1_to_max_joints_is_refused() {
        assert!(SpatialArm::new(&[], Vector3::zeros()).is_none());
        assert!(SpatialArm::new(&[SpatialLink::NONE; MAX_JOINTS + 1], Vector3::zeros()).is_none());
    }
}
