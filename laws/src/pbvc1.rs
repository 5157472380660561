//! First-order robust PBVC, Theorem 1: law (24) with adaptation (25), for the electrical
//! model (10) `V = q̇ + δ₁`.

use crate::law::{expect_state, windup_blocks, JointInput, JointLaw, LawError, LawState};
use crate::trajectory::reference;
use edrm_config::config::{LawKind, Scenario};
use edrm_config::kinds::gain_index;
use edrm_config::params::JointGains;

/// Gains of law (24)/(25), as the law registry (`edrm_config::kinds::BUILTIN_LAWS`)
/// names them; one scalar per joint, the paper's diagonal matrices having equal entries.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pbvc1Gains {
    /// Error feedback gain K of (24) [V/rad]
    pub k: f64,
    /// Adaptation weight Γ of (25); the estimate moves at rate −Γ⁻¹ e [rad·s/V]
    pub gamma: f64,
}

impl Pbvc1Gains {
    /// This law's gains among a joint's.
    pub fn of(gains: &JointGains) -> Self {
        const K: usize = gain_index(LawKind::Pbvc1, "k");
        const GAMMA: usize = gain_index(LawKind::Pbvc1, "gamma");
        let g = gains.law(LawKind::Pbvc1);
        Pbvc1Gains {
            k: g[K],
            gamma: g[GAMMA],
        }
    }

    /// The gains in the paper's runs of `scenario` (Tables 3 and 5).
    pub fn paper(scenario: Scenario) -> Self {
        Self::of(&JointGains::paper(scenario, 0))
    }
}

/// Law (24)/(25) for one joint.
#[derive(Debug, Clone)]
pub struct Pbvc1 {
    // Configuration
    gains: Pbvc1Gains,
    scenario: Scenario,
    /// Control period [s]
    dt_s: f64,
    // Internal state
    /// Estimate δ̂₁ of the lumped uncertainty [V]
    delta_hat_v: f64,
    /// The previous output, NaN before the first [V]
    last_v: f64,
}

impl Pbvc1 {
    /// A law with δ̂₁(0) = 0.
    pub fn new(gains: Pbvc1Gains, scenario: Scenario, dt_s: f64) -> Self {
        Pbvc1 {
            gains,
            scenario,
            dt_s,
            delta_hat_v: 0.0,
            last_v: f64::NAN,
        }
    }

    /// The current estimate δ̂₁ [V].
    pub fn delta_hat_v(&self) -> f64 {
        self.delta_hat_v
    }
}

impl JointLaw for Pbvc1 {
    fn name(&self) -> &str {
        LawKind::Pbvc1.name()
    }

    fn step(&mut self, input: &JointInput) -> f64 {
        let r = reference(self.scenario, input.t_s);
        let e = input.q_rad - r.q_rad;
        // (24): V = q̇_d + δ̂₁ − K e
        let v = r.qd_rad_s + self.delta_hat_v - self.gains.k * e;
        // (25): dδ̂₁/dt = −Γ⁻¹ e, forward Euler over the period the voltage is held —
        // unless the supervisor clamped the last output and this would wind up further.
        let d = -self.dt_s * e / self.gains.gamma;
        if !windup_blocks(self.last_v, input.applied_v, d) {
            self.delta_hat_v += d;
        }
        self.last_v = v;
        v
    }

    /// `values[0]` = δ̂₁ [V], `values[1]` = the last output [V] (NaN before the first).
    fn export_state(&self) -> LawState {
        LawState {
            law: LawKind::Pbvc1.code(),
            values: [self.delta_hat_v, self.last_v, 0.0, 0.0],
        }
    }

    fn shift_estimate(&mut self, dv_v: f64) {
        self.delta_hat_v += dv_v;
        self.last_v += dv_v;
    }

    fn import_state(&mut self, state: &LawState) -> Result<(), LawError> {
        expect_state(state, LawKind::Pbvc1)?;
        self.delta_hat_v = state.values[0];
        self.last_v = state.values[1];
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn input(t: f64, q: f64) -> JointInput {
        JointInput {
            t_s: t,
            q_rad: q,
            qd_rad_s: 0.0,
            applied_v: 0.0,
        }
    }

    #[test]
    fn first_voltage_is_feedforward_minus_error_feedback() {
        let g = Pbvc1Gains {
            k: 150.0,
            gamma: 0.0013,
        };
        let mut law = Pbvc1::new(g, Scenario::Tracking, 1e-3);
        // t = 5 s: q̇_d = (π/10) sin(π/2) = π/10; q = q_d + 0.01 ⇒ e = 0.01.
        let qd = 1.0 - (std::f64::consts::PI / 2.0).cos();
        let v = law.step(&input(5.0, qd + 0.01));
        assert!(
            (v - (std::f64::consts::PI / 10.0 - 1.5)).abs() < 1e-12,
            "{v}"
        );
        // δ̂₁ moved by −dt e / Γ.
        assert!((law.delta_hat_v() + 1e-3 * 0.01 / 0.0013).abs() < 1e-12);
    }

    #[test]
    fn estimate_integrates_error_with_rate_one_over_gamma() {
        let g = Pbvc1Gains {
            k: 100.0,
            gamma: 0.005,
        };
        let mut law = Pbvc1::new(g, Scenario::Regulation, 1e-3);
        // Hold a constant error of −0.1 rad for 1 s at q_d ≈ 1 (t ≥ 20 s), every output
        // applied as commanded (no clamping, so no anti-windup hold).
        let mut applied = 0.0;
        for k in 0..1000 {
            let t = 20.0 + k as f64 * 1e-3;
            let mut x = input(t, reference(Scenario::Regulation, t).q_rad - 0.1);
            x.applied_v = applied;
            applied = law.step(&x);
        }
        // δ̂₁ = ∫ Γ⁻¹ 0.1 dt = 0.1 / 0.005 = 20 V.
        assert!(
            (law.delta_hat_v() - 20.0).abs() < 1e-9,
            "{}",
            law.delta_hat_v()
        );
    }

    #[test]
    fn exported_state_continues_in_a_new_instance() {
        let g = Pbvc1Gains {
            k: 100.0,
            gamma: 0.005,
        };
        let mut a = Pbvc1::new(g, Scenario::Tracking, 1e-3);
        for k in 0..100 {
            a.step(&input(k as f64 * 1e-3, 0.2));
        }
        let mut b = Pbvc1::new(g, Scenario::Tracking, 1e-3);
        b.import_state(&a.export_state()).unwrap();
        let x = input(0.1, 0.21);
        assert_eq!(a.step(&x), b.step(&x));
        let wrong = LawState {
            law: LawKind::Pbvc2.code(),
            values: [0.0; 4],
        };
        assert!(b.import_state(&wrong).is_err());
    }

    #[test]
    fn estimate_does_not_wind_up_while_the_output_is_clamped() {
        let g = Pbvc1Gains {
            k: 100.0,
            gamma: 0.005,
        };
        let mut law = Pbvc1::new(g, Scenario::Regulation, 1e-3);
        // t = 20 s, q below q_d: e < 0 drives δ̂ (and the output) up.
        let t = 20.0;
        let q = reference(Scenario::Regulation, t).q_rad - 0.5;
        let first = law.step(&JointInput {
            t_s: t,
            q_rad: q,
            qd_rad_s: 0.0,
            applied_v: 0.0,
        });
        let after_first = law.delta_hat_v();
        // The supervisor clamped that output to 10 V: no further integration upward.
        law.step(&JointInput {
            t_s: t,
            q_rad: q,
            qd_rad_s: 0.0,
            applied_v: first.min(10.0),
        });
        assert!(first > 10.0);
        assert_eq!(law.delta_hat_v(), after_first, "δ̂ wound up while clamped");
        // Applied as commanded: integration resumes.
        let last = law.export_state().values[1];
        law.step(&JointInput {
            t_s: t,
            q_rad: q,
            qd_rad_s: 0.0,
            applied_v: last,
        });
        assert!((law.delta_hat_v() - after_first - 1e-3 * 0.5 / 0.005).abs() < 1e-9);
    }
}
