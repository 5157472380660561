//! The plant's state, published once per period: plant → controllers and supervisor.

use edrm_config::MAX_JOINTS;
#[cfg(feature = "iceoryx2")]
use iceoryx2::prelude::ZeroCopySend;

/// [`JointState::flags`]: the last state of the run; nobody answers it.
pub const STATE_FINAL: u32 = 1;
/// [`JointState::flags`]: the plant's watchdog tripped; it applies 0 V.
pub const STATE_FAULT: u32 = 2;
/// [`JointState::flags`]: the command for the previous period missed its deadline and
/// the plant held the one before.
pub const STATE_MISSED: u32 = 4;
/// [`JointState::flags`]: the plant's state left the physical range (not finite, or
/// beyond `plant::model::DIVERGED_*`): the plant stopped integrating, this is its last
/// state, and the run is a fault.
pub const STATE_DIVERGED: u32 = 8;

/// The plant's state at the start of period `seq`, published once per period.
#[derive(Debug, Clone, Copy, bytemuck::Pod, bytemuck::Zeroable)]
#[cfg_attr(
    feature = "iceoryx2",
    derive(ZeroCopySend),
    type_name("edrm::JointState.v2")
)]
#[repr(C)]
pub struct JointState {
    /// Period index k; the state is sampled at t = k / rate
    pub seq: u64,
    /// Simulated time t_k [s], computed as k / rate so every process has the same bits
    pub t_s: f64,
    /// Number of joints in use (entries beyond are 0)
    pub joints: u32,
    /// `STATE_*` bits
    pub flags: u32,
    /// Joint positions q [rad]
    pub q_rad: [f64; MAX_JOINTS],
    /// Joint velocities q̇ [rad/s]
    pub qd_rad_s: [f64; MAX_JOINTS],
    /// Armature currents I_a [A]
    pub ia_a: [f64; MAX_JOINTS],
    /// Input the plant actually applied over period k − 1 [V] (torque mode: [N·m])
    pub applied: [f64; MAX_JOINTS],
    /// Sequence of the command applied over period k − 1 (differs from k − 1 when held)
    pub applied_seq: u64,
    /// Deadline misses so far (commands that had not been read by their deadline)
    pub deadline_misses: u64,
    /// Of those, commands that did arrive but were read after their deadline
    pub late_commands: u64,
    /// Inputs the plant's own guard clamped to the run's limit so far (the supervisor
    /// should have: any count is a fault upstream)
    pub guard_clamped: u64,
    /// Non-finite inputs the plant's own guard refused so far
    pub guard_refused: u64,
    /// Realtime: the absolute deadline the plant woke for; lockstep: 0 [ns]
    pub deadline_ns: u64,
    /// When the plant woke for this period [ns]
    pub wake_ns: u64,
    /// When the plant received the command for period k − 1, late or not (0: none came) [ns]
    pub cmd_recv_ns: u64,
    /// Just before the plant published this state [ns]
    pub publish_ns: u64,
}

impl JointState {
    /// The last state of the run ([`STATE_FINAL`]): nobody answers it.
    pub const fn is_final(&self) -> bool {
        self.flags & STATE_FINAL != 0
    }

    /// Published while the plant's watchdog applied 0 V ([`STATE_FAULT`]).
    pub const fn is_fault(&self) -> bool {
        self.flags & STATE_FAULT != 0
    }

    /// The previous period's command missed its deadline ([`STATE_MISSED`]).
    pub const fn missed_previous(&self) -> bool {
        self.flags & STATE_MISSED != 0
    }

    /// The plant's state diverged ([`STATE_DIVERGED`]).
    pub const fn diverged(&self) -> bool {
        self.flags & STATE_DIVERGED != 0
    }

    /// An all-zero state.
    pub const ZERO: JointState = JointState {
        seq: 0,
        t_s: 0.0,
        joints: 0,
        flags: 0,
        q_rad: [0.0; MAX_JOINTS],
        qd_rad_s: [0.0; MAX_JOINTS],
        ia_a: [0.0; MAX_JOINTS],
        applied: [0.0; MAX_JOINTS],
        applied_seq: 0,
        deadline_misses: 0,
        late_commands: 0,
        guard_clamped: 0,
        guard_refused: 0,
        deadline_ns: 0,
        wake_ns: 0,
        cmd_recv_ns: 0,
        publish_ns: 0,
    };
}
