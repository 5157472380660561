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

/// How a gain's magnitude is bounded (see `config::checks`): a feedback gain may not
/// turn a small error into more than the voltage limit; every other gain lies within
/// a fixed range.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum GainBound {
    /// K, K₁, K₂, K₃: at most v_max / `GAIN_SATURATING_ERROR`
    Feedback,
    /// Γ, Ψ, the passivating K, k_p, k_d, τ̄: within `GAIN_RANGE`
    Range,
}

/// One gain of a built-in law, by name: the one place a gain's name, unit and bound
/// are written. `--gains NAME=VALUE`, the checks and the controller's messages read it.
#[derive(Clone, Copy)]
pub struct GainField {
    /// Its law
    pub law: crate::kinds::LawKind,
    /// Its name in `--gains` and in the stack file (`joints[i].gains.<law>.<name>`)
    pub name: &'static str,
    /// Its unit
    pub unit: &'static str,
    /// How its magnitude is bounded
    pub bound: GainBound,
    /// Reads it from a joint's gains
    pub get: fn(&JointGains) -> f64,
    /// Writes it into a joint's gains
    pub set: fn(&mut JointGains, f64),
}

/// Every gain of every built-in law, in the order the checks report them.
pub const GAIN_FIELDS: &[GainField] = {
    use crate::kinds::LawKind::{Pbvc1, Pbvc2, Torque};
    use GainBound::{Feedback, Range};
    &[
        GainField {
            law: Pbvc1,
            name: "k",
            unit: "V/rad",
            bound: Feedback,
            get: |g| g.pbvc1.k,
            set: |g, v| g.pbvc1.k = v,
        },
        GainField {
            law: Pbvc1,
            name: "gamma",
            unit: "rad·s/V",
            bound: Range,
            get: |g| g.pbvc1.gamma,
            set: |g, v| g.pbvc1.gamma = v,
        },
        GainField {
            law: Pbvc2,
            name: "k1",
            unit: "V/rad",
            bound: Feedback,
            get: |g| g.pbvc2.k1,
            set: |g, v| g.pbvc2.k1 = v,
        },
        GainField {
            law: Pbvc2,
            name: "k2",
            unit: "V·s/rad",
            bound: Feedback,
            get: |g| g.pbvc2.k2,
            set: |g, v| g.pbvc2.k2 = v,
        },
        GainField {
            law: Pbvc2,
            name: "k3",
            unit: "V/(rad·s)",
            bound: Feedback,
            get: |g| g.pbvc2.k3,
            set: |g, v| g.pbvc2.k3 = v,
        },
        GainField {
            law: Pbvc2,
            name: "k",
            unit: "-",
            bound: Range,
            get: |g| g.pbvc2.k,
            set: |g, v| g.pbvc2.k = v,
        },
        GainField {
            law: Pbvc2,
            name: "psi",
            unit: "-",
            bound: Range,
            get: |g| g.pbvc2.psi,
            set: |g, v| g.pbvc2.psi = v,
        },
        GainField {
            law: Torque,
            name: "kp",
            unit: "1/s²",
            bound: Range,
            get: |g| g.torque.kp,
            set: |g, v| g.torque.kp = v,
        },
        GainField {
            law: Torque,
            name: "kd",
            unit: "1/s",
            bound: Range,
            get: |g| g.torque.kd,
            set: |g, v| g.torque.kd = v,
        },
        GainField {
            law: Torque,
            name: "tau_max_nm",
            unit: "N·m",
            bound: Range,
            get: |g| g.torque.tau_max_nm,
            set: |g, v| g.torque.tau_max_nm = v,
        },
    ]
};

/// The gains of `law`, as `name, name, …` (for messages).
pub fn gain_names(law: crate::kinds::LawKind) -> String {
    let names: Vec<&str> = GAIN_FIELDS
        .iter()
        .filter(|f| f.law == law)
        .map(|f| f.name)
        .collect();
    names.join(", ")
}

impl MotorParams {
    /// The electrical time constant L/R [s] of (7).
    pub fn electrical_time_constant_s(&self) -> f64 {
        self.inductance_h / self.resistance_ohm
    }

    /// The effective back-EMF constant at the joint, K_b / r [V·s/rad]: the voltage a
    /// joint velocity of 1 rad/s induces (7), and the damping the shorted winding gives.
    pub fn joint_back_emf_v_s_per_rad(&self) -> f64 {
        self.back_emf_vs / self.gear_ratio
    }

    /// An upper bound on the fastest rate of the motor's own dynamics [1/s]: the
    /// spectral radius of (6)–(7) linearised about rest with the rotor alone
    /// (`(J_m/r²) q̈ = (K_b/r) I_a − (B_m/r²) q̇`, `L İ_a = −R I_a − (K_b/r) q̇`). A link
    /// only adds inertia, which slows the mechanical mode, so no arm this motor drives
    /// has a faster one. For the paper's motor: 1 348 /s (L/R alone: 1 600 /s).
    pub fn fastest_rate_per_s(&self) -> f64 {
        let r = self.gear_ratio;
        let j = self.rotor_inertia / (r * r);
        let kq = self.back_emf_vs / r;
        // A = [[−B/(r² J), K/(r J)], [−K/(r L), −R/L]] with J = J_m/r² (joint space).
        let (a11, a12) = (-self.rotor_damping / (r * r) / j, kq / j);
        let (a21, a22) = (
            -kq / self.inductance_h,
            -self.resistance_ohm / self.inductance_h,
        );
        let trace = a11 + a22;
        let det = a11 * a22 - a12 * a21;
        let disc = trace * trace - 4.0 * det;
        if disc >= 0.0 {
            (trace.abs() + disc.sqrt()) / 2.0
        } else {
            det.abs().sqrt()
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::presets::MOTOR;

    #[test]
    fn every_gain_is_named_once_and_reads_back_what_was_written() {
        let mut g = crate::presets::joint_gains(crate::kinds::Scenario::Tracking, 0);
        for (i, f) in GAIN_FIELDS.iter().enumerate() {
            assert!(
                GAIN_FIELDS[..i]
                    .iter()
                    .all(|o| (o.law, o.name) != (f.law, f.name)),
                "{} named twice",
                f.name
            );
            let v = 1000.0 + i as f64;
            (f.set)(&mut g, v);
            assert_eq!((f.get)(&g), v, "{}.{}", f.law.name(), f.name);
        }
        // Each write landed in its own field: every value is still the one written.
        for (i, f) in GAIN_FIELDS.iter().enumerate() {
            assert_eq!((f.get)(&g), 1000.0 + i as f64);
        }
        assert_eq!(
            GAIN_FIELDS.len(),
            10,
            "2 + 5 + 3 gains: the fields of JointGains"
        );
        assert_eq!(
            gain_names(crate::kinds::LawKind::Pbvc2),
            "k1, k2, k3, k, psi"
        );
    }

    #[test]
    fn the_paper_motors_fastest_mode_is_its_electrical_one() {
        // Real eigenvalues (−1348, −256 /s): the electrical mode, a little slowed by
        // the back-EMF coupling, sets the pace.
        let rate = MOTOR.fastest_rate_per_s();
        assert!((rate - 1348.0).abs() < 1.0, "{rate}");
        assert!(rate < 1.0 / MOTOR.electrical_time_constant_s());
        assert!((MOTOR.joint_back_emf_v_s_per_rad() - 26.0).abs() < 1e-12);
        // A light rotor on a stiff winding: complex modes faster than R/L.
        let mut light = MOTOR;
        light.rotor_inertia = 1e-7;
        let rate = light.fastest_rate_per_s();
        assert!(rate > 1.0 / light.electrical_time_constant_s(), "{rate}");
    }
}
