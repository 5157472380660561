//! The n-link planar serial arm moving in a vertical plane: `M(q) q̈ + C(q, q̇) q̇ + G(q) = τ`
//! (paper, equation (5)).
//!
//! Everything is computed from one recursive Newton–Euler pass ([`Arm::inverse_dynamics`]),
//! so the same code serves any number of links up to [`MAX_JOINTS`]. Joint angles are
//! relative (joint i turns link i against link i−1); the absolute angle of link i is
//! φᵢ = q₀ + … + qᵢ, measured from the horizontal; gravity points along −y.
//!
//! Vectors and matrices are fixed-size ([`JVec`], [`JMat`]) so nothing allocates; entries
//! beyond the arm's joint count are zero (and the mass matrix is padded with the
//! identity there, which keeps it positive definite).

use edrm_config::params::LinkParams;
use edrm_config::MAX_JOINTS;
use nalgebra::{SMatrix, SVector};

/// A joint-space vector, entries beyond the joint count zero.
pub type JVec = SVector<f64, MAX_JOINTS>;
/// A joint-space matrix.
pub type JMat = SMatrix<f64, MAX_JOINTS, MAX_JOINTS>;

/// The arm's rigid-body model.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Arm {
    // Configuration
    n: usize,
    links: [LinkParams; MAX_JOINTS],
    /// Gravitational acceleration [m/s²]
    gravity_m_s2: f64,
}

fn cross(a: [f64; 2], b: [f64; 2]) -> f64 {
    a[0] * b[1] - a[1] * b[0]
}

/// A serial arm's dynamics, `M(q) q̈ + C(q, q̇) q̇ + G(q) = τ` (paper, equation (5)),
/// by default all from one recursive Newton–Euler pass (an arm may compute M or the
/// solve its own way): what the planar arm ([`Arm`]) and the spatial one
/// ([`crate::spatial::SpatialArm`]) share.
pub trait Dynamics {
    /// Number of joints.
    fn joints(&self) -> usize;

    /// The joint torques τ = M(q) q̈ + C(q, q̇) q̇ + γ G(q), with γ = 1 when
    /// `with_gravity`, else 0.
    fn inverse_dynamics(&self, q: &JVec, qd: &JVec, qdd: &JVec, with_gravity: bool) -> JVec;

    /// The inertia matrix M(q), column k being the torques for q̈ = e_k with no velocity
    /// and no gravity; padded with the identity beyond the joint count, which keeps it
    /// positive definite.
    fn mass_matrix(&self, q: &JVec) -> JMat {
        let (n, zero) = (self.joints(), JVec::zeros());
        let mut m = JMat::identity();
        for k in 0..n {
            let mut e = JVec::zeros();
            e[k] = 1.0;
            let col = self.inverse_dynamics(q, &zero, &e, false);
            for i in 0..n {
                m[(i, k)] = col[i];
            }
        }
        m
    }

    /// M(q) and the bias torques C(q, q̇) q̇ + G(q) together: what one evaluation of
    /// the forward dynamics needs (an arm may share the work between the two; the
    /// planar arm computes them apart, as it always has).
    fn mass_and_bias(&self, q: &JVec, qd: &JVec) -> (JMat, JVec) {
        (self.mass_matrix(q), self.coriolis(q, qd) + self.gravity(q))
    }

    /// The accelerations q̈ solving `m` q̈ = `rhs` for a symmetric positive-definite `m`
    /// (M(q) plus the rotors, padded with the identity); none when `m` is not (a state
    /// that is no longer finite). By default nalgebra's Cholesky on the padded matrix.
    fn solve_inertia(&self, m: &JMat, rhs: &JVec) -> Option<JVec> {
        m.cholesky().map(|c| c.solve(rhs))
    }

    /// The Coriolis and centrifugal torques C(q, q̇) q̇ [N·m].
    fn coriolis(&self, q: &JVec, qd: &JVec) -> JVec {
        self.inverse_dynamics(q, qd, &JVec::zeros(), false)
    }

    /// The gravity torques G(q) [N·m].
    fn gravity(&self, q: &JVec) -> JVec {
        let zero = JVec::zeros();
        self.inverse_dynamics(q, &zero, &zero, true)
    }

    /// Kinetic energy of the links ½ q̇ᵀ M(q) q̇ [J].
    fn kinetic_energy(&self, q: &JVec, qd: &JVec) -> f64 {
        0.5 * qd.dot(&(self.mass_matrix(q) * qd))
    }

    /// Potential energy of the links in gravity [J] (each arm says where its zero is).
    fn potential_energy(&self, q: &JVec) -> f64;
}

impl Arm {
    /// An arm of `links.len()` links (1 ..= MAX_JOINTS), base first.
    ///
    /// # Panics
    /// If the link count is outside 1 ..= MAX_JOINTS (configurations are validated
    /// before they get here).
    pub fn new(links: &[LinkParams], gravity_m_s2: f64) -> Self {
        assert!(
            (1..=MAX_JOINTS).contains(&links.len()),
            "an arm needs 1 to {MAX_JOINTS} links"
        );
        let mut all = [LinkParams {
            length_m: 0.0,
            com_m: 0.0,
            mass_kg: 0.0,
            inertia_kgm2: 0.0,
        }; MAX_JOINTS];
        all[..links.len()].copy_from_slice(links);
        Arm {
            n: links.len(),
            links: all,
            gravity_m_s2,
        }
    }
}

impl Dynamics for Arm {
    fn joints(&self) -> usize {
        self.n
    }

    /// Potential energy Σ mᵢ g y_cᵢ, zero with every link horizontal [J].
    fn potential_energy(&self, q: &JVec) -> f64 {
        let (mut phi, mut y_joint, mut energy) = (0.0, 0.0, 0.0);
        for i in 0..self.n {
            let link = &self.links[i];
            phi += q[i];
            let s = phi.sin();
            energy += link.mass_kg * self.gravity_m_s2 * (y_joint + link.com_m * s);
            y_joint += link.length_m * s;
        }
        energy
    }

    /// Recursive Newton–Euler: the joint torques τ = M(q) q̈ + C(q, q̇) q̇ + γ G(q), with
    /// γ = 1 when `with_gravity`, else 0 ([`Arm::pass`] on [`Arm::directions`] of q).
    fn inverse_dynamics(&self, q: &JVec, qd: &JVec, qdd: &JVec, with_gravity: bool) -> JVec {
        self.pass(&self.directions(q), qd, qdd, with_gravity)
    }

    /// M(q) column by column, each a pass with q̈ = eₖ, on one set of directions.
    fn mass_matrix(&self, q: &JVec) -> JMat {
        self.columns(&self.directions(q))
    }

    /// M(q) and C(q, q̇) q̇ + G(q) on one set of directions: the same passes, in the same
    /// order, as the trait's default, with each link's sin and cos taken once instead of
    /// once a pass (n + 2 passes an evaluation).
    fn mass_and_bias(&self, q: &JVec, qd: &JVec) -> (JMat, JVec) {
        let u = self.directions(q);
        let zero = JVec::zeros();
        let bias = self.pass(&u, qd, &zero, false) + self.pass(&u, &zero, &zero, true);
        (self.columns(&u), bias)
    }

    /// [`cholesky_solve`] of the leading n × n block.
    fn solve_inertia(&self, m: &JMat, rhs: &JVec) -> Option<JVec> {
        cholesky_solve(m, rhs, self.n)
    }
}

/// Each link's direction ûᵢ = (cos φᵢ, sin φᵢ), φᵢ = q₀ + … + qᵢ (zero beyond the
/// joint count): what every pass at one q shares.
type Directions = [[f64; 2]; MAX_JOINTS];

impl Arm {
    fn directions(&self, q: &JVec) -> Directions {
        let mut u = [[0.0; 2]; MAX_JOINTS];
        let mut phi = 0.0;
        for i in 0..self.n {
            phi += q[i];
            let (s, c) = f64::sin_cos(phi);
            u[i] = [c, s];
        }
        u
    }

    /// M(q) from the directions `u` of q, padded with the identity.
    fn columns(&self, u: &Directions) -> JMat {
        let zero = JVec::zeros();
        let mut m = JMat::identity();
        for k in 0..self.n {
            let mut e = zero;
            e[k] = 1.0;
            let col = self.pass(u, &zero, &e, false);
            for i in 0..self.n {
                m[(i, k)] = col[i];
            }
        }
        m
    }

    /// One Newton–Euler pass at the directions `u` of q.
    ///
    /// Forward pass: link i's angular velocity ωᵢ = Σ q̇ⱼ and acceleration αᵢ = Σ q̈ⱼ
    /// (planar, j ≤ i); the acceleration of a point at distance d along the link from its
    /// joint is a_joint + d (αᵢ n̂ᵢ − ωᵢ² ûᵢ), with ûᵢ the link direction and n̂ᵢ its
    /// normal. Gravity enters as an upward acceleration of the base. Backward pass: the
    /// moment about joint i balances link i's rate of angular momentum,
    /// τᵢ = τᵢ₊₁ + (lᵢ ûᵢ) × fᵢ₊₁ + (l_cᵢ ûᵢ) × (mᵢ a_cᵢ) + Iᵢ αᵢ, with fᵢ = mᵢ a_cᵢ + fᵢ₊₁.
    fn pass(&self, u: &Directions, qd: &JVec, qdd: &JVec, with_gravity: bool) -> JVec {
        let n = self.n;
        let mut alpha = [0.0; MAX_JOINTS];
        let mut acc_com = [[0.0; 2]; MAX_JOINTS];
        let mut a = [0.0, if with_gravity { self.gravity_m_s2 } else { 0.0 }];
        let (mut w, mut al) = (0.0, 0.0);
        for i in 0..n {
            w += qd[i];
            al += qdd[i];
            let [c, s] = u[i];
            alpha[i] = al;
            // d (α n̂ − ω² û), with n̂ = (−s, c), per unit distance d:
            let per_m = [-al * s - w * w * c, al * c - w * w * s];
            let link = &self.links[i];
            acc_com[i] = [a[0] + link.com_m * per_m[0], a[1] + link.com_m * per_m[1]];
            a = [
                a[0] + link.length_m * per_m[0],
                a[1] + link.length_m * per_m[1],
            ];
        }
        let mut tau = JVec::zeros();
        let mut f_next = [0.0; 2];
        let mut n_next = 0.0;
        for i in (0..n).rev() {
            let link = &self.links[i];
            let inertial = [link.mass_kg * acc_com[i][0], link.mass_kg * acc_com[i][1]];
            let r = [link.length_m * u[i][0], link.length_m * u[i][1]];
            let rc = [link.com_m * u[i][0], link.com_m * u[i][1]];
            let moment =
                n_next + cross(r, f_next) + cross(rc, inertial) + link.inertia_kgm2 * alpha[i];
            tau[i] = moment;
            f_next = [inertial[0] + f_next[0], inertial[1] + f_next[1]];
            n_next = moment;
        }
        tau
    }
}

/// M x = rhs for the leading n × n block of `m` (the rest is the identity padding and
/// `rhs` zero there): nalgebra's `Cholesky::new(m).solve(rhs)` on the 8 × 8 matrix, operation
/// for operation on the block (its right-looking factorisation `col_j += −L_jk col_k`, the
/// square root of each pivot, the column divided by it; then L y = rhs by columns and
/// Lᵀ x = y by dot products summed from the diagonal outwards), without the padding's
/// rows, which only ever add zeros to the block's: the block's entries are nalgebra's bit
/// for bit, the padding's zero (its sign may differ). None where nalgebra's is: a pivot
/// that is zero, negative or NaN.
pub(crate) fn cholesky_solve(m: &JMat, rhs: &JVec, n: usize) -> Option<JVec> {
    let n = n.min(MAX_JOINTS);
    // `l[k][i]`: column k, row i (nalgebra's column-major order).
    let mut l = [[0.0; MAX_JOINTS]; MAX_JOINTS];
    for (k, col) in l.iter_mut().enumerate().take(n) {
        for (i, e) in col.iter_mut().enumerate().take(n) {
            *e = m[(i, k)];
        }
    }
    for j in 0..n {
        for k in 0..j {
            let factor = -l[k][j];
            for i in j..n {
                l[j][i] += factor * l[k][i];
            }
        }
        let diag = l[j][j];
        if diag.is_nan() || diag <= 0.0 {
            return None;
        }
        let denom = diag.sqrt();
        l[j][j] = denom;
        for i in j + 1..n {
            l[j][i] /= denom;
        }
    }
    let mut x = *rhs;
    for i in 0..n {
        let coeff = x[i] / l[i][i];
        x[i] = coeff;
        for k in i + 1..n {
            x[k] += -coeff * l[i][k];
        }
    }
    for i in (0..n).rev() {
        let mut dot = 0.0;
        for k in i + 1..n {
            dot += l[i][k] * x[k];
        }
        x[i] = (x[i] - dot) / l[i][i];
    }
    Some(x)
}

#[cfg(test)]
mod tests {
    use super::*;
    use edrm_config::presets::{GRAVITY_M_S2, LINK_1, LINK_2};

    fn jv(v: &[f64]) -> JVec {
        let mut x = JVec::zeros();
        x.as_mut_slice()[..v.len()].copy_from_slice(v);
        x
    }

    /// The textbook closed form of the two-link planar arm (Spong, Hutchinson and
    /// Vidyasagar), with link inertias about the centres of mass.
    fn closed_form(q: [f64; 2], qd: [f64; 2]) -> ([[f64; 2]; 2], [f64; 2], [f64; 2]) {
        let (l1, lc1, m1, i1) = (
            LINK_1.length_m,
            LINK_1.com_m,
            LINK_1.mass_kg,
            LINK_1.inertia_kgm2,
        );
        let (lc2, m2, i2) = (LINK_2.com_m, LINK_2.mass_kg, LINK_2.inertia_kgm2);
        let g = GRAVITY_M_S2;
        let c2 = q[1].cos();
        let m11 = m1 * lc1 * lc1 + m2 * (l1 * l1 + lc2 * lc2 + 2.0 * l1 * lc2 * c2) + i1 + i2;
        let m12 = m2 * (lc2 * lc2 + l1 * lc2 * c2) + i2;
        let m22 = m2 * lc2 * lc2 + i2;
        let h = m2 * l1 * lc2 * q[1].sin();
        let cqd = [
            -h * (2.0 * qd[0] * qd[1] + qd[1] * qd[1]),
            h * qd[0] * qd[0],
        ];
        let g12 = m2 * lc2 * g * (q[0] + q[1]).cos();
        let grav = [(m1 * lc1 + m2 * l1) * g * q[0].cos() + g12, g12];
        ([[m11, m12], [m12, m22]], cqd, grav)
    }

    #[test]
    fn generic_dynamics_equal_two_link_closed_form() {
        let arm = Arm::new(&[LINK_1, LINK_2], GRAVITY_M_S2);
        let cases = [
            ([0.2, 0.2], [0.0, 0.0]),
            ([0.7, -1.3], [1.5, -2.0]),
            ([-2.5, 3.0], [-0.3, 4.0]),
            ([1.0, 0.0], [10.0, 10.0]),
        ];
        for (q, qd) in cases {
            let (m, cqd, grav) = closed_form(q, qd);
            let (qv, qdv) = (jv(&q), jv(&qd));
            let mm = arm.mass_matrix(&qv);
            let c = arm.coriolis(&qv, &qdv);
            let g = arm.gravity(&qv);
            for i in 0..2 {
                for k in 0..2 {
                    assert!((mm[(i, k)] - m[i][k]).abs() < 1e-12, "M[{i}{k}] at {q:?}");
                }
                assert!(
                    (c[i] - cqd[i]).abs() < 1e-12,
                    "Cq̇[{i}] at {q:?} {qd:?}: {} vs {}",
                    c[i],
                    cqd[i]
                );
                assert!((g[i] - grav[i]).abs() < 1e-12, "G[{i}] at {q:?}");
            }
        }
    }

    #[test]
    fn mass_matrix_is_symmetric_positive_definite_for_eight_links() {
        let links = edrm_config::presets::links(8);
        let arm = Arm::new(&links, GRAVITY_M_S2);
        let q = jv(&[0.3, -0.2, 1.1, 0.5, -0.9, 2.0, 0.1, -1.5]);
        let m = arm.mass_matrix(&q);
        assert!((m - m.transpose()).amax() < 1e-12);
        assert!(m.cholesky().is_some());
    }

    /// A deterministic sequence in [−1, 1) (no crate for it in this one).
    fn lcg(seed: &mut u64) -> f64 {
        *seed = seed
            .wrapping_mul(6_364_136_223_846_793_005)
            .wrapping_add(1_442_695_040_888_963_407);
        (*seed >> 11) as f64 / (1u64 << 52) as f64 - 1.0
    }

    #[test]
    fn the_block_cholesky_is_nalgebras_on_the_padded_matrix_bit_for_bit() {
        let mut seed = 7;
        for n in 1..=MAX_JOINTS {
            let arm = Arm::new(&edrm_config::presets::links(n), GRAVITY_M_S2);
            for _ in 0..200 {
                let (mut q, mut qd) = (JVec::zeros(), JVec::zeros());
                for j in 0..n {
                    q[j] = 3.0 * lcg(&mut seed);
                    qd[j] = 5.0 * lcg(&mut seed);
                }
                let (mut m, bias) = arm.mass_and_bias(&q, &qd);
                // As the plant does: the rotors' inertia on the diagonal, −bias (so −0
                // in the padding) plus a term per joint.
                let mut rhs = -bias;
                for j in 0..n {
                    m[(j, j)] += 0.05 * (1.5 + lcg(&mut seed));
                    rhs[j] += lcg(&mut seed);
                }
                let ours = cholesky_solve(&m, &rhs, n).unwrap();
                let theirs = m.cholesky().unwrap().solve(&rhs);
                // The block's entries bit for bit; the padding's zero (of either sign).
                for j in 0..MAX_JOINTS {
                    if j < n {
                        assert_eq!(ours[j].to_bits(), theirs[j].to_bits(), "n = {n}, q̈[{j}]");
                    } else {
                        assert!(ours[j] == 0.0 && theirs[j] == 0.0, "n = {n}, q̈[{j}]");
                    }
                }
            }
        }
        // Not positive definite, or not finite: no solve, as nalgebra's.
        let mut m = JMat::identity();
        m[(0, 1)] = 2.0;
        m[(1, 0)] = 2.0;
        assert!(cholesky_solve(&m, &JVec::zeros(), 2).is_none() && m.cholesky().is_none());
        m[(0, 1)] = f64::NAN;
        m[(1, 0)] = f64::NAN;
        assert!(cholesky_solve(&m, &JVec::zeros(), 2).is_none() && m.cholesky().is_none());
    }

    #[test]
    fn mass_and_bias_on_one_set_of_directions_equal_the_separate_passes_bit_for_bit() {
        let mut seed = 11;
        let arm = Arm::new(&edrm_config::presets::links(5), GRAVITY_M_S2);
        for _ in 0..100 {
            let (mut q, mut qd) = (JVec::zeros(), JVec::zeros());
            for j in 0..5 {
                q[j] = 3.0 * lcg(&mut seed);
                qd[j] = 5.0 * lcg(&mut seed);
            }
            let (m, bias) = arm.mass_and_bias(&q, &qd);
            let zero = JVec::zeros();
            let sum = arm.inverse_dynamics(&q, &qd, &zero, false)
                + arm.inverse_dynamics(&q, &zero, &zero, true);
            for i in 0..MAX_JOINTS {
                assert_eq!(bias[i].to_bits(), sum[i].to_bits());
                for k in 0..MAX_JOINTS {
                    let want = if i < 5 && k < 5 {
                        let mut e = JVec::zeros();
                        e[k] = 1.0;
                        arm.inverse_dynamics(&q, &zero, &e, false)[i]
                    } else if i == k {
                        1.0
                    } else {
                        0.0
                    };
                    assert_eq!(m[(i, k)].to_bits(), want.to_bits(), "M[{i}{k}]");
                }
            }
        }
    }
}
