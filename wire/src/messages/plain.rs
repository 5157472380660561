//! Messages that may cross a network as bytes (the zenoh bridge, the MCAP recording).

use super::{EventMessage, JointState, Roster, Telemetry};

/// A message that is plain data: `#[repr(C)]` of integers, floats and arrays of them
/// with no implicit padding (checked at compile time by `bytemuck::Pod`'s derive), so
/// that its bytes are all initialised and any bytes of its size are a value. Such
/// messages cross a network as they are ([`as_bytes`], [`from_bytes`]; same byte order
/// at both ends: the stack's hosts are little-endian).
pub trait Plain: bytemuck::Pod {
    /// The type name (also its iceoryx2 type name), sent along with the bytes.
    const NAME: &'static str;
}

impl Plain for Telemetry {
    const NAME: &'static str = "edrm::Telemetry.v3";
}
impl Plain for EventMessage {
    const NAME: &'static str = "edrm::Event.v2";
}
impl Plain for Roster {
    const NAME: &'static str = "edrm::Roster.v2";
}
impl Plain for JointState {
    const NAME: &'static str = "edrm::JointState.v2";
}

/// The bytes of `v`.
pub fn as_bytes<T: Plain>(v: &T) -> &[u8] {
    bytemuck::bytes_of(v)
}

/// The value whose bytes are `b`, if `b` has the type's size (read unaligned).
pub fn from_bytes<T: Plain>(b: &[u8]) -> Option<T> {
    bytemuck::try_pod_read_unaligned(b).ok()
}
