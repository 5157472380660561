//! Second-order robust PBVC, Theorem 2: law (33) with adaptation (34), for the
//! electrical model (11) `V = q̈ + δ₂`.
//!
//! Per joint, with X = [∫e, e, ė] and B = [0, 0, 1]ᵀ:
//! `V = q̈_d − K₁ e − K₂ ė − K₃ ∫e + δ̂₂ − K Bᵀ P X` and `dδ̂₂/dt = −Ψ⁻¹ Bᵀ P* X`,
//! where P solves AᵀP + PA = −I for the companion matrix A of (K₁, K₂, K₃) and P* the
//! same equation for Ā of (K₁', K₂', K₃') = (K₁ + K P₅, K₂ + K P₆, K₃ + K P₃), the
//! closed loop (35). Bᵀ P X is P's last row times X: P₃ ∫e + P₅ e + P₆ ė.

use crate::law::{expect_state, windup_blocks, JointInput, JointLaw, LawError, LawState};
use crate::lyapunov;
use crate::trajectory::reference;
use edrm_config::config::{LawKind, Scenario};
use edrm_config::kinds::gain_index;
use edrm_config::params::JointGains;
use nalgebra::Matrix3;

/// Gains of law (33)/(34), as the law registry (`edrm_config::kinds::BUILTIN_LAWS`)
/// names them.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pbvc2Gains {
    /// Position error gain K₁ of (33) [V/rad]
    pub k1: f64,
    /// Velocity error gain K₂ of (33) [V·s/rad]
    pub k2: f64,
    /// Integral error gain K₃ of (33) [V/(rad·s)]
    pub k3: f64,
    /// Passivating output-feedback gain K of (18)/(33) [-]
    pub k: f64,
    /// Adaptation weight Ψ of (34); the estimate moves at rate −Ψ⁻¹ Bᵀ P* X [-]
    pub psi: f64,
}

impl Pbvc2Gains {
    /// This law's gains among a joint's.
    pub fn of(gains: &JointGains) -> Self {
        const K1: usize = gain_index(LawKind::Pbvc2, "k1");
        const K2: usize = gain_index(LawKind::Pbvc2, "k2");
        const K3: usize = gain_index(LawKind::Pbvc2, "k3");
        const K: usize = gain_index(LawKind::Pbvc2, "k");
        const PSI: usize = gain_index(LawKind::Pbvc2, "psi");
        let g = gains.law(LawKind::Pbvc2);
        Pbvc2Gains {
            k1: g[K1],
            k2: g[K2],
            k3: g[K3],
            k: g[K],
            psi: g[PSI],
        }
    }

    /// The gains in the paper's runs of `scenario` (Tables 3 and 5).
    pub fn paper(scenario: Scenario) -> Self {
        Self::of(&JointGains::paper(scenario, 0))
    }
}

/// The last rows of P and P* and the closed-loop gains, derived from the gains.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pbvc2Design {
    /// P of Lemma 4 (AᵀP + PA = −I)
    pub p: Matrix3<f64>,
    /// P* of Theorem 2 (ĀᵀP* + P*Ā = −I)
    pub p_star: Matrix3<f64>,
    /// Closed-loop gains (K₁', K₂', K₃') of (35)
    pub k_prime: [f64; 3],
}

impl Pbvc2Design {
    /// Solves both Lyapunov equations; rejects gains for which A or Ā is not Hurwitz
    /// (Remark 2), naming the gain to change.
    pub fn new(g: &Pbvc2Gains) -> Result<Self, LawError> {
        if !lyapunov::companion_is_hurwitz(g.k1, g.k2, g.k3) {
            return Err(LawError::Unstable(format!(
                "law (33): the error dynamics ë + K₁e + K₂ė + K₃∫e = 0 are unstable, since K₂·K₁ = {} ≤ K₃ = {}: raise k1 or k2, or lower k3",
                g.k2 * g.k1,
                g.k3
            )));
        }
        let p = lyapunov::solve(&lyapunov::companion(g.k1, g.k2, g.k3)).ok_or_else(|| {
            LawError::Unstable("law (33): the Lyapunov equation for P is singular".into())
        })?;
        let (p3, p5, p6) = (p[(0, 2)], p[(1, 2)], p[(2, 2)]);
        let k1p = g.k1 + g.k * p5;
        let k2p = g.k2 + g.k * p6;
        let k3p = g.k3 + g.k * p3;
        if k1p <= 0.0 {
            return Err(LawError::Unstable(format!(
                "law (33), Remark 2: K₁' = K₁ + K·P₅ = {k1p:.6} ≤ 0 (P₅ = {p5:.6}): raise k1 above {:.6} or lower k",
                -g.k * p5
            )));
        }
        if k3p <= 0.0 {
            return Err(LawError::Unstable(format!(
                "law (33), Remark 2: K₃' = K₃ + K·P₃ = {k3p:.6} ≤ 0 (P₃ = {p3:.6}): raise k3 above {:.6} or lower k",
                -g.k * p3
            )));
        }
        if !lyapunov::companion_is_hurwitz(k1p, k2p, k3p) {
            return Err(LawError::Unstable(format!(
                "law (33): the closed loop (35) is unstable, since K₂'·K₁' = {:.6} ≤ K₃' = {k3p:.6}: raise k1 or k2, or lower k3",
                k2p * k1p
            )));
        }
        let p_star = lyapunov::solve(&lyapunov::companion(k1p, k2p, k3p)).ok_or_else(|| {
            LawError::Unstable("law (33): the Lyapunov equation for P* is singular".into())
        })?;
        Ok(Pbvc2Design {
            p,
            p_star,
            k_prime: [k1p, k2p, k3p],
        })
    }
}

/// Law (33)/(34) for one joint.
#[derive(Debug, Clone)]
pub struct Pbvc2 {
    // Configuration
    gains: Pbvc2Gains,
    scenario: Scenario,
    /// Control period [s]
    dt_s: f64,
    /// Last row of P: (P₃, P₅, P₆)
    p_row: [f64; 3],
    /// Last row of P*: (P*₃, P*₅, P*₆)
    p_star_row: [f64; 3],
    // Internal state
    /// Estimate δ̂₂ of the lumped uncertainty [V]
    delta_hat_v: f64,
    /// ∫e up to the current sample [rad·s]
    int_e: f64,
    /// The previous output, NaN before the first [V]
    last_v: f64,
}

impl Pbvc2 {
    /// A law with δ̂₂(0) = 0 and ∫e(0) = 0; fails if the gains violate Remark 2.
    pub fn new(gains: Pbvc2Gains, scenario: Scenario, dt_s: f64) -> Result<Self, LawError> {
        let d = Pbvc2Design::new(&gains)?;
        let row = |m: &Matrix3<f64>| [m[(0, 2)], m[(1, 2)], m[(2, 2)]];
        Ok(Pbvc2 {
            gains,
            scenario,
            dt_s,
            p_row: row(&d.p),
            p_star_row: row(&d.p_star),
            delta_hat_v: 0.0,
            int_e: 0.0,
            last_v: f64::NAN,
        })
    }

    /// The current estimate δ̂₂ [V].
    pub fn delta_hat_v(&self) -> f64 {
        self.delta_hat_v
    }
}

impl JointLaw for Pbvc2 {
    fn name(&self) -> &str {
        LawKind::Pbvc2.name()
    }

    fn step(&mut self, input: &JointInput) -> f64 {
        let g = &self.gains;
        let r = reference(self.scenario, input.t_s);
        let e = input.q_rad - r.q_rad;
        let ed = input.qd_rad_s - r.qd_rad_s;
        let x = [self.int_e, e, ed];
        let dot = |row: &[f64; 3]| row[0] * x[0] + row[1] * x[1] + row[2] * x[2];
        // (33): V = q̈_d − K₁e − K₂ė − K₃∫e + δ̂₂ − K BᵀPX
        let v = r.qdd_rad_s2 - g.k1 * e - g.k2 * ed - g.k3 * self.int_e + self.delta_hat_v
            - g.k * dot(&self.p_row);
        // (34): dδ̂₂/dt = −Ψ⁻¹ BᵀP*X, and ∫e, both forward Euler over the period —
        // unless the supervisor clamped the last output and together they would move the
        // output further into the limit (∫e enters it with −(K₃ + K P₃)).
        let d_delta = -self.dt_s * dot(&self.p_star_row) / g.psi;
        let d_int = self.dt_s * e;
        if !windup_blocks(
            self.last_v,
            input.applied_v,
            d_delta - (g.k3 + g.k * self.p_row[0]) * d_int,
        ) {
            self.delta_hat_v += d_delta;
            self.int_e += d_int;
        }
        self.last_v = v;
        v
    }

    /// `values[0]` = δ̂₂ [V], `values[1]` = ∫e [rad·s], `values[2]` = the last output [V]
    /// (NaN before the first).
    fn export_state(&self) -> LawState {
        LawState {
            law: LawKind::Pbvc2.code(),
            values: [self.delta_hat_v, self.int_e, self.last_v, 0.0],
        }
    }

    fn shift_estimate(&mut self, dv_v: f64) {
        self.delta_hat_v += dv_v;
        self.last_v += dv_v;
    }

    fn import_state(&mut self, state: &LawState) -> Result<(), LawError> {
        expect_state(state, LawKind::Pbvc2)?;
        self.delta_hat_v = state.values[0];
        self.int_e = state.values[1];
        self.last_v = state.values[2];
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    fn pbvc2_gains(s: Scenario) -> Pbvc2Gains {
        Pbvc2Gains::paper(s)
    }

    #[test]
    fn paper_designs_solve_both_lyapunov_equations() {
        for s in [Scenario::Regulation, Scenario::Tracking] {
            let g = pbvc2_gains(s);
            let d = Pbvc2Design::new(&g).unwrap();
            let a = lyapunov::companion(g.k1, g.k2, g.k3);
            let [k1p, k2p, k3p] = d.k_prime;
            let abar = lyapunov::companion(k1p, k2p, k3p);
            assert!(lyapunov::residual(&a, &d.p) < 1e-9);
            assert!(lyapunov::residual(&abar, &d.p_star) < 1e-9);
            assert!((k1p - (g.k1 + g.k * d.p[(1, 2)])).abs() < 1e-12);
        }
    }

    /// Remark 2 says P₁, P₄, P₆ > 0 and P₂, P₃, P₅ < 0. The first half holds (P is
    /// positive definite). The second does not for the companion form of Lemma 4 with
    /// X = [∫e, e, ė]: entry (1,1) of AᵀP + PA = −I reads −2 K₃ P₃ = −1, so P₃ = 1/(2K₃) > 0,
    /// and P₂, P₅ come out positive too for the paper's gains. Hence K₁' ≥ K₁ and
    /// K₃' ≥ K₃: the conditions of Remark 2 hold for any positive gains.
    #[test]
    fn sign_pattern_of_remark_2() {
        for s in [Scenario::Regulation, Scenario::Tracking] {
            let g = pbvc2_gains(s);
            let d = Pbvc2Design::new(&g).unwrap();
            for (p, k3) in [(d.p, g.k3), (d.p_star, d.k_prime[2])] {
                let (p1, p2, p3, p4, p5, p6) = (
                    p[(0, 0)],
                    p[(0, 1)],
                    p[(0, 2)],
                    p[(1, 1)],
                    p[(1, 2)],
                    p[(2, 2)],
                );
                assert!(
                    p1 > 0.0 && p4 > 0.0 && p6 > 0.0,
                    "{s:?}: diagonal {p1} {p4} {p6}"
                );
                assert!((p3 - 1.0 / (2.0 * k3)).abs() < 1e-12, "{s:?}: P3 = {p3}");
                assert!(p2 > 0.0 && p5 > 0.0, "{s:?}: P2 = {p2}, P5 = {p5}");
            }
            assert!(d.k_prime[0] > g.k1 && d.k_prime[2] > g.k3);
        }
    }

    #[test]
    fn rejects_gains_whose_error_dynamics_are_unstable() {
        // s³ + K₂s² + K₁s + K₃ with K₂K₁ = 1 < K₃ = 2 has roots in the right half-plane.
        let g = Pbvc2Gains {
            k1: 1.0,
            k2: 1.0,
            k3: 2.0,
            k: 1.0,
            psi: 1.0,
        };
        let err = Pbvc2::new(g, Scenario::Tracking, 1e-3)
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("unstable") && err.contains("lower k3"),
            "{err}"
        );
    }

    #[test]
    fn voltage_is_law_33_and_estimate_follows_34() {
        let g = pbvc2_gains(Scenario::Tracking);
        let d = Pbvc2Design::new(&g).unwrap();
        let mut law = Pbvc2::new(g, Scenario::Tracking, 1e-3).unwrap();
        let t = 2.0;
        let r = reference(Scenario::Tracking, t);
        let (e, ed) = (0.01, -0.02);
        let inp = JointInput {
            t_s: t,
            q_rad: r.q_rad + e,
            qd_rad_s: r.qd_rad_s + ed,
            applied_v: 0.0,
        };
        let v = law.step(&inp);
        // ∫e = 0 at the first sample.
        let expected =
            r.qdd_rad_s2 - g.k1 * e - g.k2 * ed - g.k * (d.p[(1, 2)] * e + d.p[(2, 2)] * ed);
        assert!((v - expected).abs() < 1e-12, "{v} vs {expected}");
        let dhat = -1e-3 * (d.p_star[(1, 2)] * e + d.p_star[(2, 2)] * ed) / g.psi;
        assert!((law.delta_hat_v() - dhat).abs() < 1e-12);
        let st = law.export_state();
        assert!(
            (st.values[1] - 1e-3 * e).abs() < 1e-15,
            "∫e after one period"
        );
    }

    #[test]
    fn shifting_the_estimate_shifts_the_output_by_the_same_amount() {
        let g = pbvc2_gains(Scenario::Tracking);
        let mut a = Pbvc2::new(g, Scenario::Tracking, 1e-3).unwrap();
        let mut b = a.clone();
        let inp = JointInput {
            t_s: 1.0,
            q_rad: 0.1,
            qd_rad_s: 0.2,
            applied_v: 0.0,
        };
        b.shift_estimate(2.5);
        let (va, vb) = (a.step(&inp), b.step(&inp));
        assert!((vb - va - 2.5).abs() < 1e-12, "{va} {vb}");
    }
}
