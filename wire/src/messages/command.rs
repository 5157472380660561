//! A controller's command for one state: controller → supervisor.

#[cfg(feature = "iceoryx2")]
use iceoryx2::prelude::ZeroCopySend;

/// One joint's command, from the controller that owns the joint to the supervisor: its
/// plant input (a motor voltage, or law (45)'s joint torque) and what the hand-over and
/// the latency records need.
#[derive(Debug, Clone, Copy)]
#[cfg_attr(
    feature = "iceoryx2",
    derive(ZeroCopySend),
    type_name("edrm::JointCommand.v2")
)]
#[repr(C)]
pub struct JointCommand {
    /// The state sequence this command answers
    pub seq: u64,
    /// The controller instance that computed it (assigned by the supervisor)
    pub instance_id: u64,
    /// Joint index
    pub joint: u32,
    /// Law code ([`edrm_config::config::LawKind`] as [`law_code`])
    pub law: u32,
    /// Motor voltage [V] (torque law: joint torque [N·m])
    pub value: f64,
    /// The law's exported internal state after this step, for a bumpless hand-over
    pub law_state: [f64; 4],
    /// Echo of the answered state's `publish_ns` [ns]
    pub state_publish_ns: u64,
    /// When the controller received the state [ns]
    pub recv_ns: u64,
    /// Time the law's step took [ns]
    pub compute_ns: u64,
    /// Just before the controller published [ns]
    pub publish_ns: u64,
    /// The sender's authentication tag over every other field ([`crate::auth`])
    pub tag: u64,
}

/// The code of a built-in law on the wire ([`edrm_config::config::LawKind::code`]; an
/// external law's is [`edrm_config::config::LawId::code`]).
pub const fn law_code(law: edrm_config::config::LawKind) -> u32 {
    law.code()
}

/// The built-in law a code stands for (none for an external or unknown code): the
/// inverse of [`law_code`].
pub const fn law_from_code(code: u32) -> Option<edrm_config::config::LawKind> {
    edrm_config::config::LawKind::from_code(code)
}
