//! The supervisor: the command-line front end of the stack over its runtime (the
//! `runtime` crate, re-exported under the old module paths).
//!
//! - [`cli`]: the flags shared by every run command, turned into one
//!   [`ipc_types::config::RunConfig`] and validated.
//! - [`commands`]: one function per verb; [`control`]: the swap/status/list clients.
//! - [`paper`]: the reproduction of Tables 4 and 6; [`figures`]: the figures.
//! - [`bench`], [`top`], [`replay`], `remote` (the zenoh bridge, feature `zenoh`).

// The runtime (the loop and the run's records) is its own crate; its modules keep their
// paths here.
pub use runtime::{
    latency, limits, misses, outdir, record, recording, simulate, stack, stackfile, stream,
    telemetry, verdict,
};

pub mod bench;
pub mod cli;
pub mod commands;
pub mod control;
pub mod figures;
pub mod paper;
#[cfg(feature = "zenoh")]
pub mod remote;
pub mod replay;
pub mod top;
