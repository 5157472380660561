//! The paper's numbers, in one place.
//!
//! Each value carries its unit and the table or section of the paper it comes from.
//! Values the paper leaves open (see `shared/paper/NOTES.md`) are marked as our choice.

use crate::kinds::Scenario;
use crate::params::{
    JointGains, LinkParams, MotorParams, Pbvc1Gains, Pbvc2Gains, TorqueJointGains,
};

/// Gravitational acceleration [m/s²] (paper, Section "Results": g = 9.81).
pub const GRAVITY_M_S2: f64 = 9.81;

/// Initial position of every joint [rad] (paper: q₁(0) = q₂(0) = 0.2 rad).
pub const INITIAL_Q_RAD: f64 = 0.2;

/// Window of the RMS criterion (44) [s]: 5 s ≤ t ≤ 15 s.
pub const RMS_WINDOW_S: [f64; 2] = [5.0, 15.0];

/// Duration of the paper's runs [s] (the RMS window ends at 15 s).
pub const DURATION_S: f64 = 15.0;

/// Motor voltage limit [V]. Not in the paper; the authors' related work uses ±40 V.
pub const V_MAX_V: f64 = 40.0;

/// Link 1 of Table 1: l = 1 m, l_c = 0.5 m, m = 1 kg, I = 0.12 kg·m².
pub const LINK_1: LinkParams = LinkParams {
    length_m: 1.0,
    com_m: 0.5,
    mass_kg: 1.0,
    inertia_kgm2: 0.12,
};

/// Link 2 of Table 1: l = 1 m, l_c = 0.5 m, m = 2 kg, I = 0.25 kg·m².
pub const LINK_2: LinkParams = LinkParams {
    length_m: 1.0,
    com_m: 0.5,
    mass_kg: 2.0,
    inertia_kgm2: 0.25,
};

/// The DC motors of Table 2 (both joints): R = 1.6 Ω, L = 1 mH, J_m = 2e-4 N·m·s²/rad,
/// B_m = 1e-3 N·m·s/rad, K_b = 0.26 V·s/rad, r = 0.01.
pub const MOTOR: MotorParams = MotorParams {
    resistance_ohm: 1.6,
    inductance_h: 0.001,
    rotor_inertia: 0.0002,
    rotor_damping: 0.001,
    back_emf_vs: 0.26,
    gear_ratio: 0.01,
};

/// Law (24)/(25) gains. Table 3 (regulation): K = 100, Γ = 0.005;
/// Table 5 (tracking): K = 150, Γ = 0.0013.
pub fn pbvc1_gains(scenario: Scenario) -> Pbvc1Gains {
    match scenario {
        Scenario::Regulation => Pbvc1Gains {
            k: 100.0,
            gamma: 0.005,
        },
        Scenario::Tracking => Pbvc1Gains {
            k: 150.0,
            gamma: 0.0013,
        },
    }
}

/// Law (33)/(34) gains. Table 3 (regulation): K₁ = 250, K₂ = 40, K₃ = 300, K = 250,
/// Ψ = 1000; Table 5 (tracking): K₁ = 180, K₂ = 40, K₃ = 550, K = 0.5, Ψ = 0.001.
pub fn pbvc2_gains(scenario: Scenario) -> Pbvc2Gains {
    match scenario {
        Scenario::Regulation => Pbvc2Gains {
            k1: 250.0,
            k2: 40.0,
            k3: 300.0,
            k: 250.0,
            psi: 1000.0,
        },
        Scenario::Tracking => Pbvc2Gains {
            k1: 180.0,
            k2: 40.0,
            k3: 550.0,
            k: 0.5,
            psi: 0.001,
        },
    }
}

/// Law (45)–(47) gains of joint `j` (Section E): k_d = diag(6, 10), k_p = diag(13.2,
/// 20), τ̄ = [45, 12] N·m. Joints beyond the second (not in the paper) take joint 2's.
pub fn torque_gains(j: usize) -> TorqueJointGains {
    if j == 0 {
        TorqueJointGains {
            kp: 13.2,
            kd: 6.0,
            tau_max_nm: 45.0,
        }
    } else {
        TorqueJointGains {
            kp: 20.0,
            kd: 10.0,
            tau_max_nm: 12.0,
        }
    }
}

/// Every law's gains of joint `j` for a scenario.
pub fn joint_gains(scenario: Scenario, j: usize) -> JointGains {
    JointGains {
        pbvc1: pbvc1_gains(scenario),
        pbvc2: pbvc2_gains(scenario),
        torque: torque_gains(j),
    }
}

/// The links of the paper's arm with `joints` joints (beyond the second, link 2 again).
pub fn links(joints: usize) -> Vec<LinkParams> {
    (0..joints)
        .map(|j| if j == 0 { LINK_1 } else { LINK_2 })
        .collect()
}

/// Default chirp of our runs (Fig. 4 is missing from the paper, so these are our
/// choice): amplitude 3 V (3 N·m in torque mode).
pub const CHIRP_AMPLITUDE: f64 = 3.0;
/// Default chirp start frequency [Hz] (our choice).
pub const CHIRP_F0_HZ: f64 = 0.1;
/// Default chirp end frequency [Hz] (our choice).
pub const CHIRP_F1_HZ: f64 = 0.5;

/// The paper's published figures (Tables 4 and 6), for side-by-side comparison.
pub mod published {
    /// Table 4, RMS{e} [rad] per joint: law (24), law (33).
    pub const REGULATION_RMS_E: [[f64; 2]; 2] = [[5.3233e-6, 5.0776e-6], [8.4294e-6, 7.83e-6]];
    /// Table 4, RMS{V} [V] per joint: law (24), law (33).
    pub const REGULATION_RMS_V: [[f64; 2]; 2] = [[6.9136, 6.4347], [5.1406, 4.7388]];
    /// Table 6, RMS{e} [rad] per joint: law (24), law (33).
    pub const TRACKING_RMS_E: [[f64; 2]; 2] = [[0.0023, 0.0023], [0.0035, 0.0034]];
    /// Table 6, RMS{V} [V] per joint: law (24), law (33).
    pub const TRACKING_RMS_V: [[f64; 2]; 2] = [[7.3705, 6.9135], [6.8373, 6.4466]];
}
