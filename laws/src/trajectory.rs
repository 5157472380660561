//! Reference trajectories of the paper, the same for every joint, with analytic
//! derivatives (no numerical differentiation anywhere in the loop).

use edrm_config::config::Scenario;
use std::f64::consts::PI;

/// The desired position and its first two derivatives at one instant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Reference {
    /// q_d [rad]
    pub q_rad: f64,
    /// q̇_d [rad/s]
    pub qd_rad_s: f64,
    /// q̈_d [rad/s²]
    pub qdd_rad_s2: f64,
}

/// The reference of a scenario at time `t_s`:
/// regulation q_d = 1 − e^(−2t) (Section C, Fig. 5); tracking q_d = 1 − cos(πt/10)
/// (Section D, Fig. 8).
pub fn reference(scenario: Scenario, t_s: f64) -> Reference {
    match scenario {
        Scenario::Regulation => {
            let e = (-2.0 * t_s).exp();
            Reference {
                q_rad: 1.0 - e,
                qd_rad_s: 2.0 * e,
                qdd_rad_s2: -4.0 * e,
            }
        }
        Scenario::Tracking => {
            let w = PI / 10.0;
            let (s, c) = (w * t_s).sin_cos();
            Reference {
                q_rad: 1.0 - c,
                qd_rad_s: w * s,
                qdd_rad_s2: w * w * c,
            }
        }
    }
}

/// The positions the reference of `scenario` passes through, from t = 0 on
/// [rad]: regulation [0, 1), tracking [0, 2].
pub fn span_rad(scenario: Scenario) -> (f64, f64) {
    match scenario {
        Scenario::Regulation => (0.0, 1.0),
        Scenario::Tracking => (0.0, 2.0),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn derivatives_match_finite_differences() {
        let h = 1e-6;
        for scenario in [Scenario::Regulation, Scenario::Tracking] {
            for k in 0..50 {
                let t = 0.3 * k as f64 + 0.01;
                let (a, b, c) = (
                    reference(scenario, t - h),
                    reference(scenario, t),
                    reference(scenario, t + h),
                );
                let d1 = (c.q_rad - a.q_rad) / (2.0 * h);
                let d2 = (c.qd_rad_s - a.qd_rad_s) / (2.0 * h);
                assert!((d1 - b.qd_rad_s).abs() < 1e-7, "{scenario:?} q̇ at {t}");
                assert!((d2 - b.qdd_rad_s2).abs() < 1e-7, "{scenario:?} q̈ at {t}");
            }
        }
    }

    #[test]
    fn references_start_at_zero_and_reach_their_targets() {
        for s in [Scenario::Regulation, Scenario::Tracking] {
            assert_eq!(reference(s, 0.0).q_rad, 0.0);
        }
        assert!((reference(Scenario::Regulation, 15.0).q_rad - 1.0).abs() < 1e-12);
        assert!((reference(Scenario::Tracking, 10.0).q_rad - 2.0).abs() < 1e-12);
        for s in [Scenario::Regulation, Scenario::Tracking] {
            let (lo, hi) = span_rad(s);
            for k in 0..=2000 {
                let q = reference(s, 0.01 * k as f64).q_rad;
                assert!((lo..=hi).contains(&q), "{s:?} at {k}: {q}");
            }
        }
    }
}
