//! The shared contract of the edrm stack.
//!
//! Every process of the stack (plant, per-joint controllers, supervisor) and every
//! in-process run agree on what lives here, and only here:
//!
//! - [`config`], [`presets`], [`params`]: the run configuration and the paper's
//!   parameters, re-exported from `edrm-config`.
//! - [`messages`], [`services`]: the message layouts and every IPC service of a run.
//! - [`auth`]: the per-process keys and the tags that authenticate every command.
//! - [`run_files`]: the columns of a run's text files that other crates read, and
//!   their readers.
//! - [`bells`]: the run's doorbells, a futex per reader in one shared page: how a
//!   writer wakes its reader.
//! - [`wait`]: the one wait primitive of every process (a bell with a deadline).
//! - [`os`]: what each process needs from the OS — monotonic time, termination
//!   signals, real-time set-up, the allocation counter, and output that never panics
//!   ([`say!`], [`tell!`]).
//!
//! Nothing here does numerics; the crates above it do.

// The configuration and the paper's parameters live in `edrm-config` (serde only, so
// the model and the laws build without IPC); re-exported under their old paths.
pub use edrm_config::{config, params, presets, MAX_JOINTS};
pub mod auth;
pub mod bells;
pub mod messages;
pub mod os;
pub mod run_files;
pub mod services;
pub mod spare;
pub mod status_report;
pub mod status_socket;
pub mod wait;

/// Re-exported for the logging macros ([`say!`], [`alarm!`], [`detail!`]).
pub use tracing;
