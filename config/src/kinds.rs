//! The run's vocabulary that both the configuration and the paper's parameters use:
//! which reference ([`Scenario`]) and which law ([`LawKind`]). Re-exported by
//! [`crate::config`].

use serde::{Deserialize, Serialize};

/// Which reference the joints follow (paper, Sections C and D).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
#[serde(rename_all = "lowercase")]
pub enum Scenario {
    /// q_d = 1 − e^(−2t): settle at 1 rad (Table 3 gains, Table 4 results).
    Regulation,
    /// q_d = 1 − cos(πt/10) (Table 5 gains, Table 6 results).
    Tracking,
}

/// Which control law drives the arm.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
#[serde(rename_all = "lowercase")]
pub enum LawKind {
    /// First-order PBVC, laws (24)/(25): one voltage controller per joint.
    Pbvc1,
    /// Second-order PBVC, laws (33)/(34): one voltage controller per joint.
    Pbvc2,
    /// Passivity-based torque controller (45)–(47): one centralised controller, the
    /// plant driven by joint torques (ideal actuators).
    Torque,
}

impl Scenario {
    /// The flag spelling (`regulation`, `tracking`).
    pub fn name(self) -> &'static str {
        match self {
            Scenario::Regulation => "regulation",
            Scenario::Tracking => "tracking",
        }
    }
}

impl LawKind {
    /// True for the voltage laws, whose plant input is the motor voltage.
    pub fn is_voltage_law(self) -> bool {
        !matches!(self, LawKind::Torque)
    }

    /// The flag spelling (`pbvc1`, `pbvc2`, `torque`).
    pub fn name(self) -> &'static str {
        match self {
            LawKind::Pbvc1 => "pbvc1",
            LawKind::Pbvc2 => "pbvc2",
            LawKind::Torque => "torque",
        }
    }

    /// The paper's equation number of the law: `(24)`, `(33)`, `(45)`.
    pub fn equation(self) -> &'static str {
        match self {
            LawKind::Pbvc1 => "(24)",
            LawKind::Pbvc2 => "(33)",
            LawKind::Torque => "(45)",
        }
    }
}
