//! Who is in charge of each joint, from which state: supervisor → controllers.

use edrm_config::MAX_JOINTS;
#[cfg(feature = "iceoryx2")]
use iceoryx2::prelude::ZeroCopySend;

/// Who controls each joint, published by the supervisor whenever it changes (history
/// 1, so a controller that starts later still gets the current one). A controller whose
/// instance id is `active[j]` for states `seq ≥ from_seq` is in charge of joint j; any
/// other instance running for j is a shadow: it computes, is recorded, and is ignored.
/// It also names each joint's hot standby and the run's ready warm spares, for a tool
/// that watches the run (a change of those alone publishes it too, with a new version).
#[derive(Debug, Clone, Copy, bytemuck::Pod, bytemuck::Zeroable)]
#[cfg_attr(
    feature = "iceoryx2",
    derive(ZeroCopySend),
    type_name("edrm::Roster.v2")
)]
#[repr(C)]
pub struct Roster {
    /// Increments with every change
    pub version: u64,
    /// The assignment holds from this state sequence on
    pub from_seq: u64,
    /// Active instance id per joint from `from_seq` on (0 = none)
    pub active: [u64; MAX_JOINTS],
    /// Active instance id per joint before `from_seq`
    pub prev_active: [u64; MAX_JOINTS],
    /// Each joint's hot standby (`--standby`), its instance id (0 = none)
    pub standby: [u64; MAX_JOINTS],
    /// The instance ids of the run's warm spares ready to be assigned, first the
    /// earliest started (0 = none; a run keeps at most [`MAX_JOINTS`])
    pub spares: [u64; MAX_JOINTS],
}

impl Roster {
    /// The instance in charge of `joint` for state `seq`.
    pub fn active_for(&self, seq: u64, joint: usize) -> u64 {
        if seq >= self.from_seq {
            self.active[joint]
        } else {
            self.prev_active[joint]
        }
    }
}
