//! Message layouts exchanged over iceoryx2.
//!
//! Fixed-size `#[repr(C)]` structs of primitives and arrays, with pinned type names so two
//! processes agree on the layout whatever the module path; a layout change renames the
//! type (the `.vN` suffix). Timestamps are `CLOCK_MONOTONIC` nanoseconds
//! (`ipc_types::os::clock::now_ns`), 0 where not (yet) stamped.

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

/// One joint's command, from the controller that owns the joint to the supervisor.
#[derive(Debug, Clone, Copy)]
#[cfg_attr(
    feature = "iceoryx2",
    derive(ZeroCopySend),
    type_name("edrm::VoltageCommand.v2")
)]
#[repr(C)]
pub struct VoltageCommand {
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

/// Copies `s` into a fixed byte field, returning the length used (truncated at a
/// character boundary if it does not fit).
pub fn write_text(field: &mut [u8], s: &str) -> u32 {
    let mut n = s.len().min(field.len());
    while !s.is_char_boundary(n) {
        n -= 1;
    }
    field[..n].copy_from_slice(&s.as_bytes()[..n]);
    n as u32
}

/// Copies `s` into a fixed byte field whole, returning the length used; an error (never a
/// truncation) when it does not fit, naming `what` and the limit.
pub fn write_text_exact(field: &mut [u8], s: &str, what: &str) -> Result<u32, String> {
    if s.len() > field.len() {
        return Err(format!(
            "{what} is {} bytes long; at most {} fit in a control request",
            s.len(),
            field.len()
        ));
    }
    field[..s.len()].copy_from_slice(s.as_bytes());
    Ok(s.len() as u32)
}

/// The text of a fixed byte field of length `len`, if the length fits the field and the
/// bytes are UTF-8 (a request that does not is refused, not guessed at).
pub fn read_text_exact(field: &[u8], len: u32) -> Option<String> {
    let bytes = field.get(..len as usize)?;
    String::from_utf8(bytes.to_vec()).ok()
}

/// The text of a fixed byte field of length `len`.
pub fn read_text(field: &[u8], len: u32) -> String {
    String::from_utf8_lossy(&field[..(len as usize).min(field.len())]).into_owned()
}

/// Hops of a [`Telemetry`] snapshot: the plant's wake-up lateness and period, the
/// supervisor → plant hop, the loop, then per joint j (at `HOP_PER_JOINT + 3 j`): state →
/// controller, the controller's compute time, controller → supervisor.
pub const TELEMETRY_HOPS: usize = HOP_PER_JOINT + 3 * MAX_JOINTS;
/// Index of the first per-joint hop in [`Telemetry::hops`].
pub const HOP_PER_JOINT: usize = 4;

/// The name of hop `i` of a [`Telemetry`] snapshot (the names of `latency.json`).
pub fn hop_name(i: usize) -> String {
    match i {
        0 => "plant_wake_late".into(),
        1 => "plant_period".into(),
        2 => "supervisor_to_plant".into(),
        3 => "loop".into(),
        _ => {
            let j = (i - HOP_PER_JOINT) / 3;
            let what = [
                "state_to_controller",
                "controller_compute",
                "controller_to_supervisor",
            ][(i - HOP_PER_JOINT) % 3];
            format!("{what}[{j}]")
        }
    }
}

/// One hop's distribution over a window [ns] (all 0 when `count` is 0).
#[derive(Debug, Clone, Copy, Default, PartialEq, bytemuck::Pod, bytemuck::Zeroable)]
#[cfg_attr(
    feature = "iceoryx2",
    derive(ZeroCopySend),
    type_name("edrm::HopStats.v1")
)]
#[repr(C)]
pub struct HopStats {
    /// Samples in the window
    pub count: u64,
    /// Median [ns]
    pub p50_ns: u64,
    /// 99th percentile [ns]
    pub p99_ns: u64,
    /// Largest [ns]
    pub max_ns: u64,
}

/// Who drives one joint, in a [`Telemetry`] snapshot.
#[derive(Debug, Clone, Copy, Default, PartialEq, bytemuck::Pod, bytemuck::Zeroable)]
#[cfg_attr(
    feature = "iceoryx2",
    derive(ZeroCopySend),
    type_name("edrm::JointTelemetry.v2")
)]
#[repr(C)]
pub struct JointTelemetry {
    /// The controller in charge: instance id (0: none — the joint is held or on the
    /// fallback), law code ([`law_code`]), process id (0 if unknown)
    pub active_instance: u64,
    pub active_law: u32,
    pub active_pid: u32,
    /// Its shadow, if any: instance id (0: none), law code, process id, and kind
    /// ([`ShadowKind::code`]; 0: none)
    pub shadow_instance: u64,
    pub shadow_law: u32,
    pub shadow_pid: u32,
    pub shadow_kind: u32,
    pub _pad: u32,
    /// Commands accepted from the controller in charge
    pub accepted: u64,
    /// Periods forwarded without this joint's answer (its last value held)
    pub late_answers: u64,
    /// Commands the gate rejected, all reasons
    pub rejected: u64,
    /// Samples the supervisor clamped to ±v_max
    pub clamped: u64,
    /// Controller deaths in charge, liveness failures, standby promotions
    pub deaths: u64,
    pub liveness_failures: u64,
    pub failovers: u64,
    /// The laws' names, NUL-padded UTF-8 (an external law is known only by its name):
    /// the controller in charge's, and its shadow's ([`law_name_of`])
    pub active_law_name: [u8; edrm_config::config::MAX_LAW_NAME],
    pub shadow_law_name: [u8; edrm_config::config::MAX_LAW_NAME],
}

/// Writes law name `name` into a [`JointTelemetry`] name field, NUL-padded (no
/// allocation: the loop's snapshot uses it).
pub fn set_law_name(field: &mut [u8; edrm_config::config::MAX_LAW_NAME], name: &str) {
    let n = name.len().min(field.len());
    field[..n].copy_from_slice(&name.as_bytes()[..n]);
    field[n..].fill(0);
}

/// The law name in a [`JointTelemetry`] name field; for a field left empty, the name
/// of the built-in law of `code`, or `-`.
pub fn law_name_of(field: &[u8; edrm_config::config::MAX_LAW_NAME], code: u32) -> String {
    let n = field.iter().position(|&b| b == 0).unwrap_or(field.len());
    match std::str::from_utf8(&field[..n]) {
        Ok(s) if !s.is_empty() => s.to_string(),
        _ => law_from_code(code).map_or("-", |l| l.name()).to_string(),
    }
}

/// What a joint's shadow is ([`JointTelemetry::shadow_kind`] on the wire; 0 = none).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ShadowKind {
    /// A hot standby
    Standby,
    /// A replacement warming up for a swap
    Replacement,
}

impl ShadowKind {
    /// Its wire code.
    pub const fn code(self) -> u32 {
        match self {
            ShadowKind::Standby => 1,
            ShadowKind::Replacement => 2,
        }
    }

    /// The kind of wire code `c` (`None` for 0, no shadow, or an unknown code).
    pub const fn from_code(c: u32) -> Option<ShadowKind> {
        match c {
            1 => Some(ShadowKind::Standby),
            2 => Some(ShadowKind::Replacement),
            _ => None,
        }
    }

    /// Its name in views and recordings.
    pub const fn name(self) -> &'static str {
        match self {
            ShadowKind::Standby => "standby",
            ShadowKind::Replacement => "replacement",
        }
    }
}

/// The last swap done, in a [`Telemetry`] snapshot (`done` = 0: none yet).
#[derive(Debug, Clone, Copy, Default, PartialEq, bytemuck::Pod, bytemuck::Zeroable)]
#[cfg_attr(
    feature = "iceoryx2",
    derive(ZeroCopySend),
    type_name("edrm::SwapTelemetry.v3")
)]
#[repr(C)]
pub struct SwapTelemetry {
    pub done: u32,
    pub joint: u32,
    /// Law codes (0: unknown)
    pub from_law: u32,
    pub to_law: u32,
    /// 1 when the new controller was a warm spare (else a process started for it)
    pub from_spare: u32,
    /// (keeps the layout free of padding)
    pub reserved: u32,
    /// Requested at this state; the new controller in charge from this state
    pub requested_seq: u64,
    pub active_from_seq: u64,
    /// Wall time from the request to the new controller in charge [ms]
    pub request_to_active_ms: f64,
    /// Largest |new command − applied| over the end of its warm-up [V]
    pub warm_up_max_bump_v: f64,
    /// Request → its first answer as a shadow, → vetted [ms]
    pub first_answer_ms: f64,
    pub vetted_ms: f64,
    /// The laws' names ([`law_name_of`])
    pub from_law_name: [u8; edrm_config::config::MAX_LAW_NAME],
    pub to_law_name: [u8; edrm_config::config::MAX_LAW_NAME],
}

/// What a running stack looks like, published by the supervisor's record writer (off
/// the loop) a few times a second on `edrm/<run>/telemetry` (history 1): a viewer that
/// opens the service gets the latest at once. Fixed size, so a bridge can republish it
/// as it is.
#[derive(Debug, Clone, Copy, bytemuck::Pod, bytemuck::Zeroable)]
#[cfg_attr(
    feature = "iceoryx2",
    derive(ZeroCopySend),
    type_name("edrm::Telemetry.v3")
)]
#[repr(C)]
pub struct Telemetry {
    /// Snapshot number (from 0, +1 each)
    pub seq: u64,
    /// Since the supervisor's start [ns]
    pub uptime_ns: u64,
    /// 1 realtime, 2 lockstep
    pub mode: u32,
    pub joints: u32,
    /// Warm spares ready, and waiting in all
    pub spares_ready: u32,
    pub spares: u32,
    pub rate_hz: f64,
    pub periods_planned: u64,
    pub periods_recorded: u64,
    /// Periods in which the plant held its input (a deadline miss)
    pub deadline_misses: u64,
    /// Runs of consecutive misses, and the longest [periods]
    pub miss_bursts: u64,
    pub longest_miss_burst: u64,
    pub late_commands: u64,
    pub lost_states: u64,
    pub rejected_commands: u64,
    pub swaps: u64,
    pub refused_swaps: u64,
    /// Events so far (the events service carries their text)
    pub events: u64,
    /// Hop samples the telemetry could not take (its ring was full); the run's own
    /// histograms (`latency.json`) have every sample
    pub samples_dropped: u64,
    /// Whole seconds closed so far: `last_second` is the window numbered so
    pub windows: u64,
    /// When the record writer published it [ns, CLOCK_MONOTONIC] (for the end-to-end
    /// latency of a viewer on the same host)
    pub publish_ns: u64,
    /// Per hop (see [`hop_name`]): over the last whole second, and since the start
    pub last_second: [HopStats; TELEMETRY_HOPS],
    pub since_start: [HopStats; TELEMETRY_HOPS],
    pub joint: [JointTelemetry; MAX_JOINTS],
    pub last_swap: SwapTelemetry,
}

/// [`Telemetry::mode`]: the clock mode's wire code.
pub const fn mode_code(m: edrm_config::config::ClockMode) -> u32 {
    match m {
        edrm_config::config::ClockMode::Realtime => 1,
        edrm_config::config::ClockMode::Lockstep => 2,
    }
}

/// The clock mode of [`Telemetry::mode`] code `c`, if it is one.
pub const fn mode_from_code(c: u32) -> Option<edrm_config::config::ClockMode> {
    match c {
        1 => Some(edrm_config::config::ClockMode::Realtime),
        2 => Some(edrm_config::config::ClockMode::Lockstep),
        _ => None,
    }
}

/// How much an event matters, said by whoever logs it (issue 40: a program reads this,
/// never the wording). On the wire, [`EventMessage::severity`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Default, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Severity {
    /// What happened, as planned: a swap done, a spare ready
    #[default]
    Info,
    /// Something refused or not done, the run unharmed: a swap refused, a late answer
    Warning,
    /// A fault: a controller died or was declared failed, the watchdog, a lost standby
    Fault,
    /// A process that is not the stack's acted on it
    Security,
}

impl Severity {
    /// Every severity, in order.
    pub const ALL: [Severity; 4] = [
        Severity::Info,
        Severity::Warning,
        Severity::Fault,
        Severity::Security,
    ];

    /// Its code on the wire.
    pub const fn code(self) -> u32 {
        self as u32
    }

    /// The severity of wire code `c` (none for an unknown code).
    pub fn from_code(c: u32) -> Option<Severity> {
        Severity::ALL.get(c as usize).copied()
    }

    /// Its name (`info`, `warning`, `fault`, `security`), as `events.log` prints it.
    pub const fn name(self) -> &'static str {
        match self {
            Severity::Info => "info",
            Severity::Warning => "warning",
            Severity::Fault => "fault",
            Severity::Security => "security",
        }
    }

    /// A fault or a security event: what makes a run degraded.
    pub const fn is_fault(self) -> bool {
        matches!(self, Severity::Fault | Severity::Security)
    }
}

/// What an event declares about a process of the run, for a program to read (the
/// soak's checker, a tool) instead of the event's wording (issue 40). An event carries
/// a list of (kind, subject) tags: the subject is the process's name
/// (`controller-0.standby3`) or, for a stranger, `pid N`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum EventKind {
    /// A controller in charge or a shadow exited or ended (its exit seen)
    Exited,
    /// A controller that had not answered for the hold was declared failed
    DeclaredFailed,
    /// A silent controller or shadow answered again
    AnsweredAgain,
    /// A controller was taken out of the loop by a swap (or a spare put back)
    Retired,
    /// A standby was lost (it exited, or was abandoned)
    Lost,
    /// A shadow was given up on (it did not warm up, or went silent)
    Abandoned,
    /// A swap's replacement or a standby is now in charge
    InCharge,
    /// A swap request or a replacement was refused
    Refused,
    /// A process that is not the stack's acted on it
    Stranger,
}

impl EventKind {
    /// Every kind.
    pub const ALL: [EventKind; 9] = [
        EventKind::Exited,
        EventKind::DeclaredFailed,
        EventKind::AnsweredAgain,
        EventKind::Retired,
        EventKind::Lost,
        EventKind::Abandoned,
        EventKind::InCharge,
        EventKind::Refused,
        EventKind::Stranger,
    ];

    /// Its name in the recording (`exited`, `declared_failed`, …).
    pub fn name(self) -> &'static str {
        match self {
            EventKind::Exited => "exited",
            EventKind::DeclaredFailed => "declared_failed",
            EventKind::AnsweredAgain => "answered_again",
            EventKind::Retired => "retired",
            EventKind::Lost => "lost",
            EventKind::Abandoned => "abandoned",
            EventKind::InCharge => "in_charge",
            EventKind::Refused => "refused",
            EventKind::Stranger => "stranger",
        }
    }

    /// The kind named `name` (none for an unknown name).
    pub fn from_name(name: &str) -> Option<EventKind> {
        EventKind::ALL.into_iter().find(|k| k.name() == name)
    }
}

/// What an event says for a program: its severity, the joint it is about (if one) and
/// its (kind, subject) tags ([`EventKind`]); the text is for people.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct EventTags {
    /// The joint the event is about
    pub joint: Option<usize>,
    /// What it declares, and of whom
    pub tags: Vec<(EventKind, String)>,
}

impl EventTags {
    /// About joint `j`, with the tags `tags`.
    pub fn joint(j: usize, tags: &[(EventKind, &str)]) -> EventTags {
        EventTags {
            joint: Some(j),
            tags: tags.iter().map(|(k, s)| (*k, s.to_string())).collect(),
        }
    }

    /// Whether it declares one of `kinds` of `subject`.
    pub fn declares(&self, kinds: &[EventKind], subject: &str) -> bool {
        self.tags
            .iter()
            .any(|(k, s)| s == subject && kinds.contains(k))
    }

    /// Whether it declares one of `kinds` of any subject.
    pub fn has_any(&self, kinds: &[EventKind]) -> bool {
        self.tags.iter().any(|(k, _)| kinds.contains(k))
    }
}

/// One event of a run (a swap, a failover, a fault, …), as in `events.log`, on
/// `edrm/<run>/events` (history `ipc_types::services::EVENT_HISTORY`).
#[derive(Debug, Clone, Copy, bytemuck::Pod, bytemuck::Zeroable)]
#[cfg_attr(
    feature = "iceoryx2",
    derive(ZeroCopySend),
    type_name("edrm::Event.v2")
)]
#[repr(C)]
pub struct EventMessage {
    /// Event number (from 0)
    pub seq: u64,
    /// Since the supervisor's start [s]
    pub t_s: f64,
    /// Bytes of `text` used (UTF-8, cut at a character boundary)
    pub len: u32,
    /// Its [`Severity`] code
    pub severity: u32,
    pub text: [u8; 496],
}

impl EventMessage {
    /// Event `seq` at `t_s` of `severity` with `text` (cut at a character boundary if
    /// too long).
    pub fn new(seq: u64, t_s: f64, severity: Severity, text: &str) -> Self {
        let mut m = EventMessage {
            seq,
            t_s,
            len: 0,
            severity: severity.code(),
            text: [0; 496],
        };
        m.len = write_text(&mut m.text, text);
        m
    }

    /// The event's severity (an unknown code, from a newer sender, reads as a fault:
    /// never quieter than it may be).
    pub fn severity(&self) -> Severity {
        Severity::from_code(self.severity).unwrap_or(Severity::Fault)
    }

    /// The event's text.
    pub fn text(&self) -> &str {
        let n = (self.len as usize).min(self.text.len());
        std::str::from_utf8(&self.text[..n]).unwrap_or("")
    }
}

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

#[cfg(test)]
mod plain_tests;
