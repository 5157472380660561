//! The continuous Lyapunov equation AᵀP + PA = −I for the 3×3 companion matrices of law
//! (33)/(34).
//!
//! With every gain diagonal, the n-joint problem of Lemma 4 splits into n independent
//! 3×3 problems, one per joint, on the state X = [∫e, e, ė].

use nalgebra::{Matrix3, SMatrix, SVector};

/// The companion matrix of Lemma 4 for one joint, state X = [∫e, e, ė]:
/// `A = [[0, 1, 0], [0, 0, 1], [−k3, −k1, −k2]]`, i.e. ë + k1 e + k2 ė + k3 ∫e = 0.
pub fn companion(k1: f64, k2: f64, k3: f64) -> Matrix3<f64> {
    Matrix3::new(0.0, 1.0, 0.0, 0.0, 0.0, 1.0, -k3, -k1, -k2)
}

/// True when the companion matrix of (k1, k2, k3) is Hurwitz. Its characteristic
/// polynomial is s³ + k2 s² + k1 s + k3; by Routh–Hurwitz every coefficient must be
/// positive and k2 k1 > k3.
pub fn companion_is_hurwitz(k1: f64, k2: f64, k3: f64) -> bool {
    k1 > 0.0 && k2 > 0.0 && k3 > 0.0 && k2 * k1 > k3
}

/// Solves AᵀP + PA = −I for P, or `None` when the equation is singular (A has two
/// eigenvalues summing to zero).
///
/// Column-major vectorisation turns it into (I ⊗ Aᵀ + Aᵀ ⊗ I) vec(P) = −vec(I), a 9×9
/// linear system solved by LU with partial pivoting; P is symmetrised to remove rounding.
pub fn solve(a: &Matrix3<f64>) -> Option<Matrix3<f64>> {
    let at = a.transpose();
    let eye = Matrix3::<f64>::identity();
    let mut big = SMatrix::<f64, 9, 9>::zeros();
    big += eye.kronecker(&at);
    big += at.kronecker(&eye);
    let rhs = SVector::<f64, 9>::from_column_slice((-eye).as_slice());
    let p = big.lu().solve(&rhs)?;
    let p = Matrix3::from_column_slice(p.as_slice());
    Some((p + p.transpose()) * 0.5)
}

/// ‖AᵀP + PA + I‖ (Frobenius), the residual of a solution.
pub fn residual(a: &Matrix3<f64>, p: &Matrix3<f64>) -> f64 {
    (a.transpose() * p + p * a + Matrix3::identity()).norm()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::pbvc2::Pbvc2Gains;
    use edrm_config::config::Scenario;

    #[test]
    fn solutions_of_paper_gains_have_tiny_residual_and_are_positive_definite() {
        for s in [Scenario::Regulation, Scenario::Tracking] {
            let g = Pbvc2Gains::paper(s);
            let a = companion(g.k1, g.k2, g.k3);
            let p = solve(&a).unwrap();
            assert!(
                residual(&a, &p) < 1e-9,
                "{s:?}: residual {}",
                residual(&a, &p)
            );
            assert!(p.cholesky().is_some(), "{s:?}: P is not positive definite");
        }
    }

    #[test]
    fn hurwitz_test_agrees_with_eigenvalues() {
        for &(k1, k2, k3) in &[
            (250.0, 40.0, 300.0),
            (1.0, 1.0, 2.0),
            (1.0, 1.0, 0.5),
            (180.0, 40.0, 550.0),
        ] {
            let eig = companion(k1, k2, k3).complex_eigenvalues();
            let stable = eig.iter().all(|z| z.re < 0.0);
            assert_eq!(
                stable,
                companion_is_hurwitz(k1, k2, k3),
                "({k1}, {k2}, {k3})"
            );
        }
    }
}
