//! Every iceoryx2 service of a run: its name (carrying the run id, so two stacks on one
//! machine never meet) and its quality-of-service settings, chosen here once.
//!
//! Every process opens services through these functions (`open_or_create` with the same
//! settings), so start-up order does not matter and no process can get a setting wrong.
//!
//! | service | pattern | writers | readers |
//! |---|---|---|---|
//! | `edrm/<run>/state` | pub-sub [`JointState`] | plant only (max 1) | controllers, supervisor |
//! | `edrm/<run>/commands` | pub-sub [`JointCommand`] | controllers | supervisor |
//! | `edrm/<run>/plant_command` | pub-sub [`PlantCommand`] | supervisor only (max 1) | plant |
//! | `edrm/<run>/roster` | pub-sub [`Roster`] (history 1) | supervisor only (max 1) | controllers |
//! | `edrm/<run>/telemetry` | pub-sub [`Telemetry`] (history 1) | the supervisor's record writer (max 1) | `supervisor top`, any viewer |
//! | `edrm/<run>/events` | pub-sub [`EventMessage`] (history [`EVENT_HISTORY`]) | the supervisor's record writer (max 1) | `supervisor top`, any viewer |
//! | `edrm/<run>/control` | request-response | `supervisor swap`/`status` | supervisor (one server) |
//!
//! The writers wake their readers through the run's doorbells, a page of futexes beside
//! these services ([`crate::bells`]), not through iceoryx2 events.
//!
//! Settings, against iceoryx2's defaults (buffer 2, safe overflow, no history): safe
//! overflow stays on everywhere, so a slow reader can never block a writer in the loop;
//! buffers are sized so a reader that stalls for a while loses nothing (the supervisor
//! counts any gap in sequence numbers as lost, so a loss is never silent). History is 0
//! (a late joiner must not act on an old command), except for the roster and the state
//! (1): a controller that starts while the run goes gets the open state at once — in
//! lockstep the loop waits for a new shadow's answer to it; in realtime an answer to a
//! state already closed is stale and changes nothing.

use edrm_config::MAX_JOINTS;
use iceoryx2::prelude::*;
use iceoryx2::service::port_factory::publish_subscribe;
use wire::messages::{
    ControlRequest, ControlResponse, EventMessage, JointCommand, JointState, PlantCommand, Roster,
    Telemetry,
};

/// Shared memory a run takes with no controller process [bytes]: the plant's and the
/// supervisor's segments and the services' (measured with iceoryx2 0.10, the apparent
/// size of the run's files in /dev/shm: 7 712 254 with one controller, 2 121 761 more
/// per controller up to 8, then a little more for each; 64 893 941 with 24).
pub const SHM_BASE_BYTES: u64 = 5_600_000;
/// … and per controller process (each holds a commands publisher's segment and its
/// subscribers' queues) [bytes]
pub const SHM_PER_CONTROLLER_BYTES: u64 = 2_130_000;
/// … and per pair of controller processes (each port's queues grow with the ports it
/// connects to) [bytes]
pub const SHM_PER_CONTROLLER_PAIR_BYTES: u64 = 30_000;

/// The most shared memory run `cfg` can take in /dev/shm [bytes]: every controller
/// process it can have at once (one per joint in charge, its spares of the stack's own
/// controller and of each joint's executable, its standbys, and a
/// replacement or refill per joint during a swap) against the measured sizes above,
/// with a quarter more as a margin. Its segments are sparse files: a /dev/shm too small
/// for them lets the run start and then kills its processes with SIGBUS when they touch
/// a page past the end (issue 36 #3), so the launch checks this first
/// ([`edrm_os::rt::check_shm`]).
pub fn shm_need_bytes(cfg: &edrm_config::config::RunConfig) -> u64 {
    let joints = cfg.joints.len() as u64;
    let standbys = if cfg.failover.standby { joints } else { 0 };
    let exec_spares: u64 = cfg.exec_spare_pools().iter().map(|p| p.2 as u64).sum();
    let spares = cfg.failover.spares.map_or(joints, u64::from) + exec_spares;
    let n = joints + spares + standbys + joints;
    let bytes =
        SHM_BASE_BYTES + SHM_PER_CONTROLLER_BYTES * n + SHM_PER_CONTROLLER_PAIR_BYTES * n * n;
    bytes + bytes / 4
}

/// The iceoryx2 service flavour of the stack: inter-process, shared memory.
pub type Svc = ipc::Service;
/// A node of the stack.
pub type StackNode = Node<Svc>;
/// Pub-sub service of `T`.
pub type PubSub<T> = publish_subscribe::PortFactory<Svc, T, ()>;

/// States buffered per subscriber: 256 periods (256 ms at 1 kHz) of stall before a
/// reader loses one.
pub const STATE_BUFFER: usize = 256;
/// Commands buffered at the supervisor: 64 per joint slot.
pub const COMMAND_BUFFER: usize = 64 * MAX_JOINTS;
/// Plant commands buffered at the plant.
pub const PLANT_COMMAND_BUFFER: usize = 64;
/// Controller processes that may publish commands at once: per joint an active one and
/// a shadow (standby or replacement), and a warm spare (`wire::spare`).
pub const MAX_COMMAND_PUBLISHERS: usize = 3 * MAX_JOINTS;
/// Nodes a service of the loop may have: the controllers, the plant, the supervisor and
/// its record writer, and room for viewers (iceoryx2's default, 20, is too few for 8
/// joints with standbys and spares).
pub const MAX_NODES: usize = MAX_COMMAND_PUBLISHERS + 8;

/// How a service of the loop is opened: the one place for its settings, which every
/// process opening it (the Python SDK too: `edrm/controller.py` `SERVICES`, checked by
/// `sdk/python/tests/test_sdk.py` against the `layouts` binary) must ask for alike.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
pub struct ServiceSettings {
    /// Publishers at once
    pub max_publishers: usize,
    /// Subscribers at once
    pub max_subscribers: usize,
    /// Nodes at once
    pub max_nodes: usize,
    /// Samples a subscriber may buffer
    pub subscriber_max_buffer_size: usize,
    /// Samples a new subscriber gets at once
    pub history_size: usize,
}

/// The plant's state: one publisher, every controller a subscriber (and the supervisor,
/// its writer, a viewer); a controller that starts while the run goes (a shadow, a
/// standby) gets the open state at once (history 1): in lockstep the loop waits for its
/// answer to that state.
pub const STATE_SERVICE: ServiceSettings = ServiceSettings {
    max_publishers: 1,
    max_subscribers: MAX_COMMAND_PUBLISHERS + 4,
    max_nodes: MAX_NODES,
    subscriber_max_buffer_size: STATE_BUFFER,
    history_size: 1,
};

/// The controllers' commands: the supervisor and every shadow controller subscribe (a
/// shadow follows the active one's exported state for a bumpless hand-over).
pub const COMMANDS_SERVICE: ServiceSettings = ServiceSettings {
    max_publishers: MAX_COMMAND_PUBLISHERS,
    max_subscribers: MAX_COMMAND_PUBLISHERS + 2,
    max_nodes: MAX_NODES,
    subscriber_max_buffer_size: COMMAND_BUFFER,
    history_size: 0,
};

/// The roster: only the supervisor publishes; a new controller gets the latest.
pub const ROSTER_SERVICE: ServiceSettings = ServiceSettings {
    max_publishers: 1,
    max_subscribers: MAX_COMMAND_PUBLISHERS + 2,
    max_nodes: MAX_NODES,
    subscriber_max_buffer_size: 16,
    history_size: 1,
};

/// What an `IncompatibleTypes` from iceoryx2 means here, and what to do: the service's
/// message type (name, size or alignment) is not this executable's.
const INCOMPATIBLE_HINT: &str = " (the run's message type differs from this executable's: it was built against another version of the stack's messages; rebuild it against this checkout, e.g. `cargo build --release -p custom-law`, or reinstall the Python SDK)";

/// A failed IPC set-up step; says which step and why.
#[derive(Debug, Clone, thiserror::Error)]
#[error("{what}: {detail}")]
pub struct IpcError {
    /// The step that failed
    pub what: String,
    /// iceoryx2's reason
    pub detail: String,
}

impl IpcError {
    /// An error for step `what` caused by `detail`.
    pub fn new(what: impl Into<String>, detail: impl std::fmt::Debug) -> Self {
        let mut detail = format!("{detail:?}");
        if detail.contains("IncompatibleTypes") {
            detail.push_str(INCOMPATIBLE_HINT);
        }
        IpcError {
            what: what.into(),
            detail,
        }
    }
}

#[cfg(test)]
mod error_tests {
    /// Stand-ins for iceoryx2's error enums (their `Debug` is what the error quotes).
    #[derive(Debug)]
    enum OpenError {
        IncompatibleTypes,
        DoesNotExist,
    }

    #[test]
    fn an_incompatible_type_says_to_rebuild() {
        let text =
            super::IpcError::new("opening edrm/r/roster", OpenError::IncompatibleTypes).to_string();
        assert!(
            text.starts_with(
                "opening edrm/r/roster: IncompatibleTypes (the run's message type differs"
            ),
            "{text}"
        );
        assert!(text.contains("rebuild it"), "{text}");
        let plain = super::IpcError::new("opening x", OpenError::DoesNotExist).to_string();
        assert_eq!(plain, "opening x: DoesNotExist");
    }
}

/// iceoryx2 warns that it runs without a config file (it uses its defaults, as we
/// intend); keep its log to errors so the processes' logs stay ours.
pub(crate) fn quiet() {
    set_log_level(LogLevel::Error);
}

/// The full name of service `leaf` of run `run_id`.
pub fn service_name(run_id: &str, leaf: &str) -> String {
    format!("edrm/{run_id}/{leaf}")
}

fn name(run_id: &str, leaf: &str) -> Result<ServiceName, IpcError> {
    let s = service_name(run_id, leaf);
    ServiceName::new(&s).map_err(|e| IpcError::new(format!("service name {s:?}"), e))
}

/// The node of `role` (e.g. `plant`, `controller-0`) in run `run_id`, with iceoryx2's
/// signal handler disabled (see [`edrm_os::signals`]). Creating it also removes what dead
/// nodes of crashed earlier runs left behind.
pub fn node(run_id: &str, role: &str) -> Result<StackNode, IpcError> {
    quiet();
    if let Err(why) = edrm_os::rt::ensure_open_files(MIN_OPEN_FILES) {
        return Err(IpcError {
            what: "the open-file limit".into(),
            detail: why,
        });
    }
    let full = node_name(run_id, role);
    let node_name =
        NodeName::new(&full).map_err(|e| IpcError::new(format!("node name {full:?}"), e))?;
    let node = NodeBuilder::new()
        .name(&node_name)
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<Svc>()
        .map_err(|e| match root_not_ours() {
            Some(why) => IpcError {
                what: "creating the iceoryx2 node".into(),
                detail: why,
            },
            None => IpcError::new("creating the iceoryx2 node", e),
        })?;
    let cleaned = node.try_cleanup_dead_nodes();
    if cleaned.cleanups > 0 {
        edrm_os::say!(
            "{full}: removed the resources of {} dead node(s) left by crashed processes",
            cleaned.cleanups
        );
    }
    Ok(node)
}

/// The plant's state, one sample per period.
pub fn state(node: &StackNode, run_id: &str) -> Result<PubSub<JointState>, IpcError> {
    let s = STATE_SERVICE;
    node.service_builder(&name(run_id, "state")?)
        .publish_subscribe::<JointState>()
        .max_publishers(s.max_publishers)
        .max_subscribers(s.max_subscribers)
        .max_nodes(s.max_nodes)
        .subscriber_max_buffer_size(s.subscriber_max_buffer_size)
        .history_size(s.history_size)
        .enable_safe_overflow(true)
        .open_or_create()
        .map_err(|e| IpcError::new(format!("opening {}", service_name(run_id, "state")), e))
}

/// The controllers' commands to the supervisor.
pub fn commands(node: &StackNode, run_id: &str) -> Result<PubSub<JointCommand>, IpcError> {
    let s = COMMANDS_SERVICE;
    node.service_builder(&name(run_id, "commands")?)
        .publish_subscribe::<JointCommand>()
        .max_publishers(s.max_publishers)
        .max_subscribers(s.max_subscribers)
        .max_nodes(s.max_nodes)
        .subscriber_max_buffer_size(s.subscriber_max_buffer_size)
        .history_size(s.history_size)
        .enable_safe_overflow(true)
        .open_or_create()
        .map_err(|e| IpcError::new(format!("opening {}", service_name(run_id, "commands")), e))
}

/// The supervisor's command to the plant; one publisher only, so nothing but the
/// supervisor can drive the plant.
pub fn plant_command(node: &StackNode, run_id: &str) -> Result<PubSub<PlantCommand>, IpcError> {
    node.service_builder(&name(run_id, "plant_command")?)
        .publish_subscribe::<PlantCommand>()
        .max_publishers(1)
        .max_subscribers(2)
        .subscriber_max_buffer_size(PLANT_COMMAND_BUFFER)
        .history_size(0)
        .enable_safe_overflow(true)
        .open_or_create()
        .map_err(|e| {
            IpcError::new(
                format!("opening {}", service_name(run_id, "plant_command")),
                e,
            )
        })
}

/// Who controls each joint (see [`Roster`]); only the supervisor publishes it.
pub fn roster(node: &StackNode, run_id: &str) -> Result<PubSub<Roster>, IpcError> {
    let s = ROSTER_SERVICE;
    node.service_builder(&name(run_id, "roster")?)
        .publish_subscribe::<Roster>()
        .max_publishers(s.max_publishers)
        .max_subscribers(s.max_subscribers)
        .max_nodes(s.max_nodes)
        .subscriber_max_buffer_size(s.subscriber_max_buffer_size)
        .history_size(s.history_size)
        .enable_safe_overflow(true)
        .open_or_create()
        .map_err(|e| IpcError::new(format!("opening {}", service_name(run_id, "roster")), e))
}

/// Viewers of a run's telemetry and events at once (`supervisor top`, a bridge, …).
pub const MAX_VIEWERS: usize = 16;
/// Events a viewer that opens the events service gets at once (the latest).
pub const EVENT_HISTORY: usize = 64;

/// The telemetry service: the record writer publishes (creates it), viewers subscribe
/// (`create` false: only open it, so a missing stack is reported as such). History 1:
/// a viewer gets the latest snapshot at once; safe overflow: a viewer that stops
/// reading never holds the writer.
pub fn telemetry(
    node: &StackNode,
    run_id: &str,
    create: bool,
) -> Result<PubSub<Telemetry>, IpcError> {
    viewed(node, run_id, "telemetry", 1, 4, create)
}

/// The events service (see [`telemetry`]; history [`EVENT_HISTORY`]).
pub fn events(
    node: &StackNode,
    run_id: &str,
    create: bool,
) -> Result<PubSub<EventMessage>, IpcError> {
    viewed(node, run_id, "events", EVENT_HISTORY, EVENT_HISTORY, create)
}

/// A service the record writer publishes for up to [`MAX_VIEWERS`] viewers.
fn viewed<T: std::fmt::Debug + ZeroCopySend>(
    node: &StackNode,
    run_id: &str,
    leaf: &str,
    history: usize,
    buffer: usize,
    create: bool,
) -> Result<PubSub<T>, IpcError> {
    let b = node
        .service_builder(&name(run_id, leaf)?)
        .publish_subscribe::<T>()
        .max_publishers(1)
        .max_subscribers(MAX_VIEWERS)
        .subscriber_max_buffer_size(buffer)
        .history_size(history)
        .enable_safe_overflow(true);
    let what = format!("opening {}", service_name(run_id, leaf));
    if create {
        b.open_or_create().map_err(|e| IpcError::new(what, e))
    } else {
        b.open().map_err(|e| IpcError::new(what, e))
    }
}

/// Request-response service of `edrm/<run>/control`.
pub type Control = iceoryx2::service::port_factory::request_response::PortFactory<
    Svc,
    ControlRequest,
    (),
    ControlResponse,
    (),
>;

/// Clients the control service takes at once; more wait for a slot (`client::Session`).
pub const MAX_CONTROL_CLIENTS: usize = 8;

/// The running supervisor's control service (`supervisor swap`, `status`). The
/// supervisor creates it; clients only open it, so a missing stack is reported as such.
pub fn control(node: &StackNode, run_id: &str, create: bool) -> Result<Control, IpcError> {
    let b = node
        .service_builder(&name(run_id, "control")?)
        .request_response::<ControlRequest, ControlResponse>()
        .max_servers(1)
        .max_clients(MAX_CONTROL_CLIENTS);
    let what = format!("opening {}", service_name(run_id, "control"));
    if create {
        b.open_or_create().map_err(|e| IpcError::new(what, e))
    } else {
        b.open().map_err(|e| IpcError::new(what, e))
    }
}

/// Run ids of the stacks whose supervisor serves a control service on this machine.
pub fn running_stacks() -> Result<Vec<String>, IpcError> {
    use iceoryx2::config::Config;
    use iceoryx2::service::Service as _;
    quiet();
    let mut ids = Vec::new();
    Svc::list(Config::global_config(), |s| {
        let n = s.static_details.name().as_str();
        if let Some(rest) = n.strip_prefix("edrm/") {
            if let Some(id) = rest.strip_suffix("/control") {
                ids.push(id.to_string());
            }
        }
        CallbackProgression::Continue
    })
    .map_err(|e| IpcError::new("listing iceoryx2 services", e))?;
    ids.sort();
    Ok(ids)
}

/// Which process a bell wakes (the bells are not iceoryx2 services: [`crate::bells`]).
pub use crate::bells::Wake;

/// The open files a stack process may need: measured, a supervisor of 8 joints holds
/// 74 descriptors (iceoryx2 keeps one or more per port and event), a 2-joint one with
/// standbys and a recording 71, a controller 56; 256 leaves room.
pub const MIN_OPEN_FILES: u64 = 256;

/// iceoryx2's root directory, where a run's files are (and its status socket).
pub(crate) fn root_dir() -> String {
    quiet();
    iceoryx2::config::Config::global_config()
        .global
        .root_path()
        .to_string()
}

/// Why this user cannot create nodes under iceoryx2's root directory, if that is the
/// reason: it exists and belongs to another user who did not let us write into it (the
/// first user to run iceoryx2 on a machine creates `/tmp/iceoryx2/`, mode 0750). Says
/// how to give this user a root of its own.
fn root_not_ours() -> Option<String> {
    use std::os::unix::fs::MetadataExt as _;
    let root = root_dir();
    let meta = std::fs::metadata(&root).ok()?;
    let writable = rustix::fs::access(
        root.as_str(),
        rustix::fs::Access::WRITE_OK | rustix::fs::Access::EXEC_OK,
    )
    .is_ok();
    let uid = edrm_os::host::uid();
    if writable || meta.uid() == uid {
        return None;
    }
    Some(format!(
        "iceoryx2's directory {root} belongs to uid {} (mode {:o}) and this user (uid {uid}) cannot create the stack's services in it. Every process of one stack runs as one user; to run stacks as this user too, give it an iceoryx2 root of its own (iceoryx2 reads ~/.config/iceoryx2/iceoryx2.toml): mkdir -p ~/.config/iceoryx2 && printf '[global]\\nroot-path = \"/tmp/iceoryx2-{uid}/\"\\nprefix = \"iox2u{uid}_\"\\n' > ~/.config/iceoryx2/iceoryx2.toml (docs/OPERATIONS.md, \"Running as another user\")",
        meta.uid(),
        meta.mode() & 0o7777
    ))
}

/// The node name of `role` in run `run_id` (e.g. `edrm/r1/plant`), so that a run's
/// nodes can be told from another run's.
pub fn node_name(run_id: &str, role: &str) -> String {
    format!("edrm/{run_id}/{role}")
}

/// What of run `run_id` is still registered with iceoryx2: service names, and node
/// names with their state (`alive` or `dead`).
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Leftovers {
    /// Services of the run that still exist
    pub services: Vec<String>,
    /// Nodes of the run that still exist, as `name (alive|dead|...)`
    pub nodes: Vec<String>,
    /// The run's page of bells, if it still exists
    pub bells: Option<std::path::PathBuf>,
    /// The run's status, control and watch sockets that still exist
    pub sockets: Vec<std::path::PathBuf>,
}

impl Leftovers {
    /// True when nothing of the run remains.
    pub fn is_empty(&self) -> bool {
        self.services.is_empty()
            && self.nodes.is_empty()
            && self.bells.is_none()
            && self.sockets.is_empty()
    }
}

/// Lists what run `run_id` left registered with iceoryx2 (services and nodes).
pub fn leftovers(run_id: &str) -> Result<Leftovers, IpcError> {
    use iceoryx2::config::Config;
    use iceoryx2::node::NodeView;
    use iceoryx2::service::Service as _;
    quiet();
    let prefix = format!("edrm/{run_id}/");
    let mut out = Leftovers::default();
    Svc::list(Config::global_config(), |s| {
        let n = s.static_details.name().as_str();
        if n.starts_with(&prefix) {
            out.services.push(n.to_string());
        }
        CallbackProgression::Continue
    })
    .map_err(|e| IpcError::new("listing iceoryx2 services", e))?;
    Node::<Svc>::list(Config::global_config(), |state| {
        let (name, what) = match &state {
            NodeState::Alive(v) => (v.details().as_ref().map(|d| d.name().to_string()), "alive"),
            NodeState::Dead(v) => (v.details().as_ref().map(|d| d.name().to_string()), "dead"),
            NodeState::Inaccessible(_) => (None, "inaccessible"),
            NodeState::Undefined(_) => (None, "undefined"),
        };
        if let Some(name) = name {
            if name.starts_with(&prefix) {
                out.nodes.push(format!("{name} ({what})"));
            }
        }
        CallbackProgression::Continue
    })
    .map_err(|e| IpcError::new("listing iceoryx2 nodes", e))?;
    out.bells = crate::bells::leftover(run_id);
    out.sockets = crate::status_socket::run_sockets(run_id)
        .filter(|p| p.exists())
        .collect();
    Ok(out)
}

/// Whether the node of `role` in run `run_id` is registered and its process alive (a
/// client asks it of the supervisor while it waits for an answer).
pub fn node_alive(run_id: &str, role: &str) -> bool {
    use iceoryx2::config::Config;
    use iceoryx2::node::NodeView;
    let want = node_name(run_id, role);
    let mut alive = false;
    let _ = Node::<Svc>::list(Config::global_config(), |state| {
        if let NodeState::Alive(v) = &state {
            if v.details()
                .as_ref()
                .is_some_and(|d| d.name().as_str() == want)
            {
                alive = true;
                return CallbackProgression::Stop;
            }
        }
        CallbackProgression::Continue
    });
    alive
}

/// For a process that outlives its supervisor's death (the plant): waits, at most
/// `timeout`, until no other process of run `run_id` is alive, then removes the dead
/// nodes (the supervisor's, SIGKILLed, and any other) and the run's status socket if
/// nobody listens on it, so the run leaves nothing in shared memory once this process
/// drops its own ports and node. Returns how many dead nodes it removed.
pub fn clean_up_after_the_dead(
    node: &StackNode,
    run_id: &str,
    timeout: std::time::Duration,
) -> u64 {
    use iceoryx2::config::Config;
    use iceoryx2::node::NodeView;
    let prefix = format!("edrm/{run_id}/");
    let me = node.name().as_str().to_string();
    let until = std::time::Instant::now() + timeout;
    loop {
        let mut others_alive = 0;
        let _ = Node::<Svc>::list(Config::global_config(), |state| {
            if let NodeState::Alive(v) = &state {
                if let Some(d) = v.details() {
                    let n = d.name().as_str();
                    if n.starts_with(&prefix) && n != me {
                        others_alive += 1;
                    }
                }
            }
            CallbackProgression::Continue
        });
        if others_alive == 0 || std::time::Instant::now() >= until {
            break;
        }
        std::thread::sleep(std::time::Duration::from_millis(5));
    }
    crate::status_socket::remove_if_dead(run_id);
    node.try_cleanup_dead_nodes().cleanups
}

/// A subscriber on `svc` holding `buffer` samples; an error names `what` it is for.
pub fn subscriber<T: std::fmt::Debug + ZeroCopySend>(
    svc: &PubSub<T>,
    buffer: usize,
    what: &str,
) -> Result<iceoryx2::port::subscriber::Subscriber<Svc, T, ()>, IpcError> {
    svc.subscriber_builder()
        .buffer_size(buffer)
        .create()
        .map_err(|e| IpcError::new(format!("creating the {what} subscriber"), e))
}

/// A publisher on `svc`; an error names `what` it is for.
pub fn publisher<T: std::fmt::Debug + ZeroCopySend>(
    svc: &PubSub<T>,
    what: &str,
) -> Result<iceoryx2::port::publisher::Publisher<Svc, T, ()>, IpcError> {
    svc.publisher_builder()
        .create()
        .map_err(|e| IpcError::new(format!("creating the {what} publisher"), e))
}

/// Sends `value` on `publisher` (loan, write, send) and adds to `loan_allocations` the
/// heap allocations the loan made: iceoryx2 0.10 allocates one `Rc` per loaned sample
/// (`ChunkMutSharedState::new`), the only allocation left in the stack's loops. Counting
/// it here lets every process report its own loop code's allocations (zero) apart from
/// iceoryx2's (one per message sent).
pub fn send<T: std::fmt::Debug + ZeroCopySend + Copy>(
    publisher: &iceoryx2::port::publisher::Publisher<Svc, T, ()>,
    value: T,
    loan_allocations: &mut u64,
) -> Result<(), IpcError> {
    let before = edrm_os::alloc::allocations();
    let sample = publisher
        .loan_uninit()
        .map_err(|e| IpcError::new("loaning a sample", e))?;
    *loan_allocations += edrm_os::alloc::allocations() - before;
    sample
        .write_payload(value)
        .send()
        .map_err(|e| IpcError::new("sending a sample", e))?;
    Ok(())
}

/// Direction of the benchmark's raw ping-pong.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PingPong {
    /// bench → pong process
    Ping,
    /// pong process → bench
    Pong,
}

impl PingPong {
    /// The bell that wakes this direction's reader (the run's bells, borrowed).
    pub fn bell(self) -> Wake {
        match self {
            PingPong::Ping => Wake::Controllers,
            PingPong::Pong => Wake::Supervisor,
        }
    }
}

/// The benchmark's raw iceoryx2 ping-pong channel: the stack's own state layout and QoS,
/// and its reader woken by [`PingPong::bell`], so the floor it measures is the floor of
/// one stack hop.
pub fn ping_pong(
    node: &StackNode,
    run_id: &str,
    dir: PingPong,
) -> Result<PubSub<JointState>, IpcError> {
    let leaf = match dir {
        PingPong::Ping => "bench/ping",
        PingPong::Pong => "bench/pong",
    };
    node.service_builder(&name(run_id, leaf)?)
        .publish_subscribe::<JointState>()
        .max_publishers(1)
        .max_subscribers(1)
        .subscriber_max_buffer_size(STATE_BUFFER)
        .history_size(0)
        .enable_safe_overflow(true)
        .open_or_create()
        .map_err(|e| IpcError::new(format!("opening {}", service_name(run_id, leaf)), e))
}
