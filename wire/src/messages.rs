//! Message layouts exchanged over iceoryx2, one file per direction (as dora's
//! `daemon_to_node` / `node_to_daemon`): `state` plant → controllers, `command`
//! controller → supervisor, `plant_command` supervisor → plant, `roster` supervisor
//! → controllers, `control` clients ↔ supervisor, `telemetry` and `events`
//! supervisor → viewers; `text` the fixed text fields they share, `plain` which may
//! cross a network as bytes. Every item is used as `wire::messages::Item`.
//!
//! Fixed-size `#[repr(C)]` structs of primitives and arrays, with pinned type names so two
//! processes agree on the layout whatever the module path; a layout change renames the
//! type (the `.vN` suffix). Timestamps are `CLOCK_MONOTONIC` nanoseconds
//! (`edrm_os::clock::now_ns`), 0 where not (yet) stamped.

mod command;
mod control;
mod events;
mod plain;
mod plant_command;
mod roster;
mod state;
mod telemetry;
mod text;

pub use command::*;
pub use control::*;
pub use events::*;
pub use plain::*;
pub use plant_command::*;
pub use roster::*;
pub use state::*;
pub use telemetry::*;
pub use text::*;

#[cfg(test)]
mod plain_tests;
