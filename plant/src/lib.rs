//! The electrically driven robot manipulator (EDRM) of the paper, as a pure numerical
//! core, and (in `src/bin`) the plant process that runs it against the stack.
//!
//! - [`arm`]: the n-link planar arm in a vertical plane, equation (5), computed
//!   generically by recursive Newton–Euler.
//! - [`model`]: the arm coupled with its DC motors, equations (6)–(9) and the electrical
//!   model (7), integrated by fixed-step RK4 with a zero-order-held input.
//! - [`disturbance`]: the external disturbance φ(t) of Assumption 2.

pub mod arm;
pub mod disturbance;
pub mod model;

pub use arm::{Arm, JMat, JVec};
pub use model::{InputKind, Plant, PlantState};
pub mod process;
