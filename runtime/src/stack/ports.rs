//! The supervisor's ports on the run's services: created once at launch, borrowed by
//! the loop, dropped (the node last) when the run's records are written.

use ipc_types::services::{self, IpcError};
use wire::messages::*;

/// The supervisor's ports; the node is the last field so it outlives them on drop.
pub(super) struct Ports {
    pub(super) state_svc: services::PubSub<JointState>,
    pub(super) cmd_svc: services::PubSub<JointCommand>,
    pub(super) roster_svc: services::PubSub<Roster>,
    pub(super) plant_svc: services::PubSub<PlantCommand>,
    pub(super) states: iceoryx2::port::subscriber::Subscriber<services::Svc, JointState, ()>,
    pub(super) commands: iceoryx2::port::subscriber::Subscriber<services::Svc, JointCommand, ()>,
    pub(super) to_plant: iceoryx2::port::publisher::Publisher<services::Svc, PlantCommand, ()>,
    pub(super) roster: iceoryx2::port::publisher::Publisher<services::Svc, Roster, ()>,
    /// The control service (`supervisor status`, `swap`), on a thread of its own
    pub(super) desk: super::desk::Desk,
    /// The run's doorbells, made fresh at launch: the supervisor sleeps on its own and
    /// rings the plant's
    pub(super) bells: ipc_types::bells::Bells,
    pub(super) node: services::StackNode,
}

pub(super) fn open_ports(run: &str) -> anyhow::Result<Ports> {
    let node = services::node(run, "supervisor")?;
    let stuck = node.try_cleanup_dead_nodes().failed_cleanups;
    if stuck > 0 {
        edrm_os::say!(
            "supervisor: {stuck} dead iceoryx2 node(s) on this machine cannot be removed (another user's, or half-removed by a process killed while cleaning up); they do not affect this run. When no stack runs, `rm -rf /tmp/iceoryx2 /dev/shm/iox2_*` removes them."
        );
    }
    let state_svc = services::state(&node, run)?;
    let cmd_svc = services::commands(&node, run)?;
    let plant_svc = services::plant_command(&node, run)?;
    // The plant-command service admits one publisher; taking it first makes the
    // supervisor the only process that can ever drive the plant.
    let to_plant = plant_svc.publisher_builder().create().map_err(|e| {
        IpcError::new(
            "creating the plant-command publisher (another supervisor holds this run id? pick another --run-id)",
            e,
        )
    })?;
    let roster_svc = services::roster(&node, run)?;
    let roster = roster_svc.publisher_builder().create().map_err(|e| {
        IpcError::new(
            "creating the roster publisher (another supervisor holds this run id?)",
            e,
        )
    })?;
    let desk = super::desk::Desk::open(run)?;
    let states = services::subscriber(&state_svc, services::STATE_BUFFER, "state")?;
    let commands = services::subscriber(&cmd_svc, services::COMMAND_BUFFER, "command")?;
    // After the services that admit one supervisor per run id: a second supervisor
    // of a live run never gets this far, so the page replaced here is a dead run's.
    let (bells, removed) = ipc_types::bells::Bells::fresh(run)?;
    if removed > 0 {
        edrm_os::say!("supervisor: removed {removed} page(s) of doorbells left by crashed runs");
    }
    Ok(Ports {
        state_svc,
        cmd_svc,
        roster_svc,
        plant_svc,
        states,
        commands,
        to_plant,
        roster,
        desk,
        bells,
        node,
    })
}
