//! The stack's runtime, below every command line: a run in phases and what it records.
//!
//! - [`stack`]: a multi-process run — `launch`, `run` (the loop), `service` (status and
//!   swap), `finish` (stop and records); the command `gate`, the `roles` (swap,
//!   standby, failover, liveness), the children and their cgroups.
//! - [`simulate`]: plant and laws in one process, deterministic.
//! - One word per thing: [`trace`] — the per-period trace (`trace.csv`), metrics (44)
//!   and the run's files; [`writer`] — the thread that writes a run's records while it
//!   lasts; [`recording`] — the MCAP recording; [`telemetry`] — the live snapshots for
//!   viewers. (`record` is only the verb: `supervisor record --zenoh`.)
//! - [`latency`], [`misses`], [`verdict`]: hop histograms, missed and bad periods and
//!   their causes, and what the run's ending says.
//! - [`stackfile`]: the stack file (TOML) ⇄ run configuration; [`outdir`]: the claim
//!   on a run's output directory.

pub mod latency;
pub mod misses;
pub mod outdir;
pub mod recording;
pub mod simulate;
pub mod stack;
pub mod stackfile;
pub mod telemetry;
pub mod trace;
pub mod verdict;
pub mod watch;
pub mod writer;
