//! Parameter types of the arm, the motors and the control laws.
//!
//! Plain `Copy`/serde structs with units in their docs; the values of the paper are in
//! [`crate::presets`].

use serde::{Deserialize, Serialize};

/// One link of a planar serial arm moving in a vertical plane (paper, Table 1).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LinkParams {
    /// Link length, joint axis to next joint axis [m]
    pub length_m: f64,
    /// Distance from the link's joint axis to its centre of mass [m]
    pub com_m: f64,
    /// Link mass [kg]
    pub mass_kg: f64,
    /// Link inertia about its centre of mass, normal to the plane [kg·m²]
    pub inertia_kgm2: f64,
}

/// A permanent-magnet DC motor with its gear (paper, Table 2, equations (6)–(9)).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MotorParams {
    /// Armature resistance R [Ω]
    pub resistance_ohm: f64,
    /// Armature inductance L [H]
    pub inductance_h: f64,
    /// Rotor inertia J_m [N·m·s²/rad]
    pub rotor_inertia: f64,
    /// Rotor viscous damping B_m [N·m·s/rad]
    pub rotor_damping: f64,
    /// Back-EMF constant K_b, equal to the torque constant K_m (8) [V·s/rad]
    pub back_emf_vs: f64,
    /// Gear ratio r, q = r θ_m (9) [-]
    pub gear_ratio: f64,
}

/// Gains of the first-order PBVC, laws (24)/(25); one scalar per joint, the paper's
/// diagonal matrices having equal entries.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Pbvc1Gains {
    /// Error feedback gain K of (24) [V/rad]
    pub k: f64,
    /// Adaptation weight Γ of (25); the estimate moves at rate −Γ⁻¹ e [rad·s/V]
    pub gamma: f64,
}

/// Gains of the second-order PBVC, laws (33)/(34).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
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

/// One joint's gains of the torque controller (45)–(47).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TorqueJointGains {
    /// Proportional gain k_p of (45) [1/s²]
    pub kp: f64,
    /// Derivative gain k_d of (45) [1/s]
    pub kd: f64,
    /// Torque bound τ̄ of the limiter (46)–(47) [N·m]
    pub tau_max_nm: f64,
}

/// One joint's gains of every law, so that a run (or a later hot swap) can pick any of
/// them for that joint.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct JointGains {
    /// Law (24)/(25)
    pub pbvc1: Pbvc1Gains,
    /// Law (33)/(34)
    pub pbvc2: Pbvc2Gains,
    /// Law (45)–(47)
    pub torque: TorqueJointGains,
}
