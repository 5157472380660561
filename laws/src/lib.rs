//! The control laws of the paper as pure numerical cores (no process, no IPC): the
//! controller process runs one of them against the stack.
//!
//! - [`trajectory`]: the regulation and tracking references with analytic derivatives.
//! - [`law`]: the per-joint law trait ([`law::JointLaw`]) and the registry that builds a
//!   law from the run configuration.
//! - [`pbvc1`], [`pbvc2`]: the passivity-based voltage controllers (24)/(25), (33)/(34).
//! - [`lyapunov`]: the 3×3 Lyapunov equations behind (33)/(34).
//! - [`torque`]: the centralised passivity-based torque controller (45)–(47).

#![forbid(unsafe_code)]

pub mod law;
pub mod lyapunov;
pub mod pbvc1;
pub mod pbvc2;
pub mod torque;
pub mod trajectory;

pub use law::{build_joint_law, law_id, parse_gains, JointInput, JointLaw, LawError, LawState};
