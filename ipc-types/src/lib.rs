//! The shared contract of the edrm stack.
//!
//! Every process of the stack (plant, per-joint controllers, supervisor) and every
//! in-process run agree on what lives here, and only here:
//!
//! - [`services`]: every IPC service of a run, carrying the layouts of the `wire`
//!   crate (the configuration and the paper's parameters are `edrm-config`'s).
//! - [`spare_pipe`]: a warm spare's ends of its pipes (the protocol: `wire::spare`).
//! - [`run_files`]: the columns of a run's text files that other crates read, and
//!   their readers.
//! - [`bells`]: the run's doorbells, a futex per reader in one shared page: how a
//!   writer wakes its reader.
//! - [`wait`]: the one wait primitive of every process (a bell with a deadline).
//! - [`os`]: what each process needs from the OS — monotonic time, termination
//!   signals, real-time set-up, the allocation counter, the processes' keys, and
//!   output that never panics ([`say!`], [`tell!`]).
//!
//! Nothing here does numerics; the crates above it do.

pub mod bells;
pub mod capacity;
pub mod run_files;
pub mod services;
pub mod spare_pipe;
pub mod status_socket;
pub mod wait;
pub mod wake_floor;
pub mod watch_socket;
