//! The command the supervisor forwards, and the run's start and stop: supervisor → plant.

use edrm_config::MAX_JOINTS;
#[cfg(feature = "iceoryx2")]
use iceoryx2::prelude::ZeroCopySend;

/// What a [`PlantCommand`] asks; on the wire its `kind` field (see [`PlantKind::code`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PlantKind {
    /// Start the run; `start_ns` is period 0's deadline
    Start,
    /// Apply `values` over period `seq`
    Apply,
    /// The run is over; exit
    Stop,
}

impl PlantKind {
    /// The code on the wire.
    pub const fn code(self) -> u32 {
        match self {
            PlantKind::Start => 1,
            PlantKind::Apply => 2,
            PlantKind::Stop => 3,
        }
    }

    /// The kind a code stands for (none for an unknown code).
    pub const fn from_code(code: u32) -> Option<PlantKind> {
        match code {
            1 => Some(PlantKind::Start),
            2 => Some(PlantKind::Apply),
            3 => Some(PlantKind::Stop),
            _ => None,
        }
    }
}

/// The supervisor's command to the plant: the only input the plant accepts.
#[derive(Debug, Clone, Copy)]
#[cfg_attr(
    feature = "iceoryx2",
    derive(ZeroCopySend),
    type_name("edrm::PlantCommand.v2")
)]
#[repr(C)]
pub struct PlantCommand {
    /// [`PlantKind::code`]
    pub kind: u32,
    /// Bit j set: joint j's controller answered in time (else its last value is held)
    pub answered_mask: u32,
    /// The period this command is for
    pub seq: u64,
    /// Input per joint, after validation and limits [V] (torque mode: [N·m])
    pub values: [f64; MAX_JOINTS],
    /// [`PlantKind::Start`] in realtime mode: the absolute time of period 0 [ns]
    pub start_ns: u64,
    /// When the supervisor received the last joint's command [ns]
    pub last_cmd_recv_ns: u64,
    /// Just before the supervisor published [ns]
    pub publish_ns: u64,
    /// The supervisor's authentication tag over every other field ([`crate::auth`])
    pub tag: u64,
}

impl PlantCommand {
    /// A command of `kind` with nothing else set.
    pub const fn new(kind: PlantKind) -> Self {
        PlantCommand {
            kind: kind.code(),
            answered_mask: 0,
            seq: 0,
            values: [0.0; MAX_JOINTS],
            start_ns: 0,
            last_cmd_recv_ns: 0,
            publish_ns: 0,
            tag: 0,
        }
    }

    /// What it asks (none for an unknown code).
    pub const fn kind(&self) -> Option<PlantKind> {
        PlantKind::from_code(self.kind)
    }
}
