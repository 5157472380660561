//! The controller process: runs one of the paper's laws (the `laws` crate) for one
//! joint against the stack (`src/main.rs` the shell, `src/process.rs` its loop). The
//! laws' modules are re-exported here under their old paths.

pub use laws::{build_joint_law, law_id, parse_gains, JointInput, JointLaw, LawError, LawState};
pub use laws::{law, lyapunov, pbvc1, pbvc2, torque, trajectory};
pub mod inject;
pub mod process;
pub mod sdk;
/// The run configuration every controller reads (for a law of its own: [`sdk::Setup`]).
pub use edrm_config::config;
