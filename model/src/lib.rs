//! The n-link planar arm of the paper, equation (5), as a pure numerical core with no
//! process, no IPC and no integrator: the plant integrates it (with its motors), the
//! centralised torque controller of law (45) computes with it. One crate so that the
//! controller does not link the plant.
//!
//! - [`arm`]: the arm computed generically by recursive Newton–Euler.
//! - [`spatial`]: a spatial serial arm of revolute joints about any axis (a URDF's arm,
//!   issue 42), of which the planar arm is the special case.
//! - [`urdf`]: such an arm from its URDF.
//! - [`robot`]: the arm a run drives, one or the other ([`ArmModel`]).

#![forbid(unsafe_code)]

pub mod arm;
pub mod robot;
pub mod spatial;
pub mod urdf;

pub use arm::{Arm, Dynamics, JMat, JVec};
pub use robot::ArmModel;
