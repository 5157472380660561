//! The shared contract of the edrm stack.
//!
//! Every process of the stack (plant, per-joint controllers, supervisor) and every
//! in-process run agree on what lives here, and only here:
//!
//! - [`config`]: the one run configuration ([`config::RunConfig`]), validated in one place.
//! - [`presets`]: the paper's parameters (Tables 1, 2, 3, 5), each with its unit and table.
//! - [`params`]: the parameter types those presets fill (arm links, motors, gains).
//! - [`messages`], [`services`]: the message layouts and every IPC service of a run.
//! - [`auth`]: the per-process keys and the tags that authenticate every command.
//! - [`wait`]: the one wait primitive of every process (a listener with a deadline).
//! - [`os`]: what each process needs from the OS — monotonic time, termination
//!   signals, real-time set-up, the allocation counter, and output that never panics
//!   ([`say!`], [`tell!`]).
//!
//! Nothing here does numerics; the crates above it do.

pub mod config;
pub mod params;
pub mod presets;

/// The largest number of joints any part of the stack handles. Message layouts and the
/// allocation-free numerical cores size their arrays with it.
pub const MAX_JOINTS: usize = 8;
pub mod auth;
pub mod messages;
pub mod os;
pub mod services;
pub mod wait;

/// Re-exported for the logging macros ([`say!`], [`alarm!`], [`detail!`]).
pub use tracing;
