//! The supervisor: the in-process simulation, the command limits, the run records, and
//! the command-line front end of the stack.
//!
//! - [`cli`]: the flags shared by every run command, turned into one
//!   [`ipc_types::config::RunConfig`] and validated.
//! - [`simulate`]: plant and laws in one process, deterministic.
//! - [`limits`]: clamping with counters.
//! - [`record`]: trace, metrics (44) and their files.
//! - [`stream`]: the records a run streams to disk while it lasts.
//! - [`paper`]: the reproduction of Tables 4 and 6.

pub mod bench;
pub mod cli;
pub mod commands;
pub mod control;
pub mod figures;
pub mod latency;
pub mod limits;
pub mod misses;
pub mod outdir;
pub mod paper;
pub mod record;
pub mod recording;
#[cfg(feature = "zenoh")]
pub mod remote;
pub mod replay;
pub mod simulate;
pub mod stack;
pub mod stackfile;
pub mod stream;
pub mod telemetry;
pub mod top;
pub mod verdict;

/// Cases per property test: `default` in the test suite, `EDRM_FUZZ_CASES` for a long
/// run (`tools/fuzz-long`).
#[cfg(test)]
pub(crate) fn fuzz_cases(default: u32) -> u32 {
    std::env::var("EDRM_FUZZ_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}
