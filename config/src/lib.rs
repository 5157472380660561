//! The run configuration of the edrm stack and the paper's parameters: what every
//! process and every in-process run agree on before anything starts. Pure data and
//! pure checks (serde only): no IPC, no numerics, no OS.
//!
//! - [`config`]: the one run configuration ([`config::RunConfig`]), validated in one place.
//! - [`presets`]: the paper's parameters (Tables 1, 2, 3, 5), each with its unit and table.
//! - [`params`]: the parameter types those presets fill (arm links, motors, gains).

#![forbid(unsafe_code)]

pub mod config;
pub mod kinds;
pub mod params;
pub mod presets;

/// The largest number of joints any part of the stack handles. Message layouts and the
/// allocation-free numerical cores size their arrays with it.
pub const MAX_JOINTS: usize = 8;
