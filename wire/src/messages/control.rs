//! Requests to a running stack and their answers: clients ↔ the supervisor's control desk.

#[cfg(feature = "iceoryx2")]
use iceoryx2::prelude::ZeroCopySend;

/// What a [`ControlRequest`] asks; on the wire its `kind` field.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ControlKind {
    /// Replace a joint's controller
    Swap,
    /// Report the running stack
    Status,
    /// Keep warm spares of an executable (`supervisor swap --exec EXE --prepare N`): the
    /// request's `joint` field holds N, its law and executable the spares'
    Prepare,
}

impl ControlKind {
    /// The code on the wire.
    pub const fn code(self) -> u32 {
        match self {
            ControlKind::Swap => 1,
            ControlKind::Status => 2,
            ControlKind::Prepare => 3,
        }
    }

    /// The kind a code stands for (none for an unknown code).
    pub const fn from_code(code: u32) -> Option<ControlKind> {
        match code {
            1 => Some(ControlKind::Swap),
            2 => Some(ControlKind::Status),
            3 => Some(ControlKind::Prepare),
            _ => None,
        }
    }
}

/// A request to a running supervisor (`supervisor swap`, `supervisor status`).
#[derive(Debug, Clone, Copy)]
#[cfg_attr(
    feature = "iceoryx2",
    derive(ZeroCopySend),
    type_name("edrm::ControlRequest.v2")
)]
#[repr(C)]
pub struct ControlRequest {
    /// [`ControlKind::code`]
    pub kind: u32,
    /// Joint (swap); how many spares (prepare)
    pub joint: u32,
    /// Law code (swap), see [`edrm_config::config::LawId::code`]
    pub law: u32,
    /// Bytes used in `law_name`
    pub law_name_len: u32,
    /// The law's name (swap), UTF-8: an external law is known by it
    pub law_name: [u8; edrm_config::config::MAX_LAW_NAME],
    /// Bytes used in `exec`
    pub exec_len: u32,
    /// Executable of the new controller, UTF-8 (empty: the supervisor's sibling)
    pub exec: [u8; 256],
    /// Bytes used in `gains`
    pub gains_len: u32,
    /// Gain overrides `name=value,…` for the new controller, UTF-8
    pub gains: [u8; 256],
}

impl ControlRequest {
    /// A request of `kind` with nothing else in it (no joint, law, texts).
    pub fn empty(kind: ControlKind) -> ControlRequest {
        ControlRequest {
            kind: kind.code(),
            joint: 0,
            law: 0,
            law_name_len: 0,
            law_name: [0; edrm_config::config::MAX_LAW_NAME],
            exec_len: 0,
            exec: [0; 256],
            gains_len: 0,
            gains: [0; 256],
        }
    }
}

/// The supervisor's answer.
#[derive(Debug, Clone, Copy)]
#[cfg_attr(
    feature = "iceoryx2",
    derive(ZeroCopySend),
    type_name("edrm::ControlResponse.v1")
)]
#[repr(C)]
pub struct ControlResponse {
    /// 1 when the request succeeded
    pub ok: u32,
    /// Bytes used in `text`
    pub len: u32,
    /// How long the request took [µs]
    pub elapsed_us: u64,
    /// What happened, UTF-8 (JSON for status)
    pub text: [u8; 3840],
}
