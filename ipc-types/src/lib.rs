//! The shared contract of the edrm stack.
//!
//! Every process of the stack (plant, per-joint controllers, supervisor) and every
//! in-process run agree on what lives here, and only here:
//!
//! - [`config`]: the one run configuration ([`config::RunConfig`]), validated in one place.
//! - [`presets`]: the paper's parameters (Tables 1, 2, 3, 5), each with its unit and table.
//! - [`params`]: the parameter types those presets fill (arm links, motors, gains).
//! - [`messages`], [`services`]: the message layouts and every IPC service of a run.
//! - [`clock`], [`signals`]: monotonic time, absolute sleeps, termination requests.
//! - [`log`]: stderr diagnostics that never panic ([`say!`]).
//! - [`wait`], [`rt`], [`alloc`]: the one wait primitive, real-time set-up, the
//!   allocation counter.
//!
//! Nothing here does numerics; the crates above it do.

pub mod config;
pub mod params;
pub mod presets;

/// The largest number of joints any part of the stack handles. Message layouts and the
/// allocation-free numerical cores size their arrays with it.
pub const MAX_JOINTS: usize = 8;
pub mod alloc;
pub mod clock;
pub mod log;
pub mod messages;
pub mod rt;
pub mod services;
pub mod signals;
pub mod wait;
