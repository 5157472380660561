//! `supervisor run`: the multi-process stack.
//!
//! The supervisor creates the run's services, starts the plant and the controllers as
//! child processes, and then sits in the command path: it records every state, judges
//! every command ([`gate`]), limits and forwards one plant command per period, and
//! writes the run's files when the plant reports the end of the run.
//!
//! - [`gate`]: validation and assembly of commands (pure).
//! - [`children`]: child processes, always stopped on exit.
//! - [`cgroup`]: CPU containment of the controllers (`--controller-cpu-quota`).
//! - [`run`]: the loop.

pub mod cgroup;
pub mod children;
pub mod gate;
pub mod roles;
pub mod run;
