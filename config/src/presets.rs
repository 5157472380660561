//! The paper's numbers, in one place.
//!
//! Each value carries its unit and the table or section of the paper it comes from.
//! Values the paper leaves open (see `shared/paper/NOTES.md`) are marked as our choice.

use crate::kinds::Scenario;
use crate::params::{JointGains, LinkParams, MotorParams};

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

/// Every law's gains of joint `j` for a scenario: Tables 3 and 5, Section E (the law
/// registry, [`crate::kinds::BUILTIN_LAWS`], holds the values).
pub fn joint_gains(scenario: Scenario, j: usize) -> JointGains {
    JointGains::paper(scenario, j)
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
