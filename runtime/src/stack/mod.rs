//! `supervisor run`: the multi-process stack.
//!
//! The supervisor creates the run's services, starts the plant and the controllers as
//! child processes, and then sits in the command path: it records every state, judges
//! every command (the gate), limits and forwards one plant command per period, and
//! writes the run's files when the plant reports the end of the run. A run is four
//! phases, in [`run::run_stack`]:
//!
//! 1. [`launch`]: directory, ports ([`ports`]), children, connection, start.
//! 2. [`run`]: the loop, period by period; between periods the control service
//!    ([`service`]: `status`, `swap`, read and answered by a thread off the loop, the
//!    desk) and the children's fate (the roles).
//! 3. [`finish::stop`]: the plant stopped, every child ended.
//! 4. [`finish::collect`] and [`finish::write`]: trace, metrics, counters with the
//!    verdict, latencies.
//!
//! The decisions are the `supervision` crate's (pure): the gate (validation and
//! assembly of commands), the roles (who controls each joint — swaps, standbys, spares,
//! failover, liveness — asking for processes through `supervision::roles::Procs`) and
//! a controller process's spec. This module is their shell: it gives them the clock,
//! the keys and stderr ([`host`]) and carries out what they ask of the processes
//! ([`children`]).
//!
//! - [`children`]: child processes in process groups, always stopped on exit.
//! - [`cgroup`]: CPU containment of the controllers (`--controller-cpu-quota`).

pub mod cgroup;
pub mod children;
mod desk;
pub mod finish;
pub mod host;
pub mod launch;
pub mod ports;
pub mod run;
pub mod service;
pub mod strangers;

/// The run was stopped by SIGINT or SIGTERM (exit code 130).
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct Interrupted(pub String);
