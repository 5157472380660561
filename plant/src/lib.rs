//! The electrically driven robot manipulator (EDRM) of the paper, as a pure numerical
//! core; the plant process that runs it against the stack is the crate's binary
//! (`src/main.rs`, `src/process.rs`).
//!
//! - [`model`]: the arm of the `model` crate coupled with its DC motors, equations
//!   (6)–(9) and the electrical model (7), integrated by fixed-step RK4 with a
//!   zero-order-held input.
//! - [`disturbance`]: the external disturbance φ(t) of Assumption 2.
//! - [`actuation`]: when a command acts — at the tick (zero-order hold), or from its
//!   arrival, measured (realtime) or emulated with a delay line (lockstep, `simulate`).

#![forbid(unsafe_code)]

pub mod actuation;
pub mod disturbance;
pub mod model;

pub use ::model::urdf::UrdfError;
pub use ::model::{Arm, ArmModel, JMat, JVec};
pub use model::{divergence, Divergence, InputKind, Plant, PlantState};
