//! The supervisor's decisions, pure: one period as a machine ([`machine`]: inputs in,
//! actions out), what a command is worth ([`gate`]: authenticated,
//! fresh, finite, within the limit, or held), who controls each joint and how that
//! changes while the loop runs ([`roles`]: swaps, standbys, spares, liveness, failover,
//! and their records), the control requests in progress ([`requests`]), what a
//! controller process is ([`spec`]) and how a value is clamped with a count
//! ([`limits`]).
//!
//! No iceoryx2, no process, no clock, no OS: the processes are asked for through
//! [`roles::Procs`] and the world the machine runs in is its [`host::Host`], both the
//! shell's (`runtime::stack`: the ports, the children, the writer, the clock). So every
//! transition is tested with a recording fake and no process at all.

#![forbid(unsafe_code)]

pub mod gate;
pub mod host;
pub mod limits;
pub mod machine;
pub mod requests;
pub mod roles;
pub mod spec;

/// Cases per property test: `default` in the test suite, `EDRM_FUZZ_CASES` for a long
/// run (`tools/fuzz-long`). For the property tests of this crate, the runtime's and the
/// supervisor's.
#[doc(hidden)]
pub fn fuzz_cases(default: u32) -> u32 {
    std::env::var("EDRM_FUZZ_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}
