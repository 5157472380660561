//! The stack's wire: what its processes say to each other, independent of how it is
//! carried.
//!
//! - [`messages`]: the fixed-size layouts of every message, their codes and text fields;
//! - [`auth`]: the tags that authenticate commands (SipHash-2-4 under a per-process key);
//! - [`spare`]: the assignment a warm spare is handed;
//! - [`status_report`]: the typed answer of a run's `status`.
//!
//! No IPC, no OS: the pure cores (the supervisor's decisions among them) build on it
//! without iceoryx2. The `iceoryx2` feature adds iceoryx2's `ZeroCopySend` to the
//! messages, with their pinned type names (what `ipc-types`' services carry).

#![cfg_attr(not(feature = "iceoryx2"), forbid(unsafe_code))]

pub mod auth;
pub mod messages;
pub mod spare;
pub mod status_report;
