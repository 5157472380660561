//! The n-link planar arm of the paper, equation (5), as a pure numerical core with no
//! process, no IPC and no integrator: the plant integrates it (with its motors), the
//! centralised torque controller of law (45) computes with it. One crate so that the
//! controller does not link the plant.
//!
//! - [`arm`]: the arm computed generically by recursive Newton–Euler.

#![forbid(unsafe_code)]

pub mod arm;

pub use arm::{Arm, JMat, JVec};
