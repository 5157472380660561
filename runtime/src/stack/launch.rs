//! Phase 1 of a run, the launch: the run's directory and configuration file, the
//! supervisor's ports, the children (plant, first controllers, standbys) in process
//! groups and, with `--controller-cpu-quota`, cgroups; waiting until every process is
//! connected; the streamed records; the start command. What it returns, the loop runs.

use super::children::{self, Children, ControllerLaunch};
use super::ports::{open_ports, Ports};
use super::Interrupted;
use crate::trace;
use crate::writer::{Reserve, Stream, END_RESERVE_BYTES};
use anyhow::{bail, Context};
use edrm_config::config::{ClockMode, ValidConfig};
use edrm_os::clock::now_ns;
use iceoryx2::prelude::*;
use ipc_types::services;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};
use supervision::gate::Gate;
use supervision::roles::{Procs as _, Roles};
use wire::auth::Key;
use wire::messages::{PlantCommand, PlantKind};

/// How long the stack may take to connect before the run is abandoned.
pub const STARTUP_TIMEOUT: Duration = Duration::from_secs(20);
/// Realtime: how far in the future period 0 is placed when the run starts.
pub const START_DELAY: Duration = Duration::from_millis(20);

/// Options of a run beyond the configuration.
#[derive(Debug, Clone, Default)]
pub struct StackOptions {
    /// Testing only: passed to joint 0's controller as `--inject KIND`.
    pub inject: Option<String>,
    /// `--record FILE.mcap`: the run recorded as MCAP
    pub record: Option<std::path::PathBuf>,
    /// `--telemetry-hz`: snapshots per second for viewers (and `progress.json`);
    /// none = every [`crate::writer::PROGRESS_INTERVAL`]
    pub telemetry_hz: Option<f64>,
    /// Children of this process beside the stack (the zenoh bridge): not orphans
    pub beside: Vec<u32>,
}

/// A launched stack: everything the loop needs.
pub(super) struct Launched {
    pub(super) ports: Ports,
    pub(super) kids: Children,
    pub(super) gate: Gate,
    pub(super) roles: Roles,
    pub(super) stream: Stream,
    /// The hop samples for the telemetry
    pub(super) tap: crate::telemetry::Tap,
    /// Realtime: the absolute time of period 0 [ns]
    pub(super) start_ns: Option<u64>,
    /// The plant's key: every plant command is tagged with it
    pub(super) plant_key: Key,
    /// Space held for the files of the end
    pub(super) reserve: Reserve,
    /// What could not be recorded during the launch
    pub(super) record_faults: Vec<String>,
}

/// Every joint's own executable (`joints[j].exec`) before anything starts: it exists,
/// and an external law's describes itself as that law and takes its `exec_gains`.
/// Returns the executables it asked (`--describe`) and whether each can be a warm
/// spare, so none is asked twice.
fn check_executables(cfg: &ValidConfig) -> anyhow::Result<Vec<(PathBuf, bool)>> {
    let mut described: Vec<(PathBuf, bool)> = Vec::new();
    for (j, jc) in cfg.joints.iter().enumerate() {
        let Some(exe) = &jc.exec else { continue };
        if !edrm_os::fs::is_executable(exe) {
            anyhow::bail!(
                "joints[{j}].exec = {}: not an executable file (build it, or chmod +x a script); nothing was started",
                exe.display()
            );
        }
        if jc.law.builtin().is_some() {
            // It is started with `--law NAME` and refuses another law at its start.
            continue;
        }
        let (id, d) = controller::sdk::describe(exe)
            .with_context(|| format!("joints[{j}].exec; nothing was started"))?;
        if id != jc.law {
            anyhow::bail!(
                "joints[{j}].exec = {} runs law {id}, not joints[{j}].law = {}; nothing was started",
                exe.display(),
                jc.law
            );
        }
        d.gains_with(jc.exec_gains.as_deref().unwrap_or(""))
            .map_err(|e| anyhow::anyhow!("joints[{j}].exec_gains: {e}; nothing was started"))?;
        described.push((exe.clone(), d.spares));
    }
    Ok(described)
}

/// The executables of `cfg`'s spare pools that cannot be warm spares: their
/// description (from `described`, else asked now) does not say `"spares": true`.
fn without_spares(cfg: &ValidConfig, described: &[(PathBuf, bool)]) -> Vec<PathBuf> {
    cfg.exec_spare_pools()
        .into_iter()
        .map(|(exe, _, _)| exe)
        .filter(|exe| match described.iter().find(|(e, _)| e == exe) {
            Some((_, spares)) => !spares,
            None => !controller::sdk::describe(exe).is_ok_and(|(_, d)| d.spares),
        })
        .collect()
}

/// The spares of executables no joint starts with (`failover.spares_exec`): each one's
/// law asked now, refused unless its SDK keeps warm spares and it runs a per-joint
/// voltage law.
fn keep_extra_spares(cfg: &ValidConfig, roles: &mut Roles) -> anyhow::Result<()> {
    for (k, (exe, n)) in cfg.extra_spare_executables().into_iter().enumerate() {
        let (law, d) = controller::sdk::describe(&exe)
            .with_context(|| format!("failover.spares_exec[{k}]; nothing was started"))?;
        if !d.spares {
            anyhow::bail!(
                "failover.spares_exec[{k}] = {}: its description does not say `\"spares\": true` (an SDK without warm spares); nothing was started",
                exe.display()
            );
        }
        if !law.is_voltage_law() {
            anyhow::bail!(
                "failover.spares_exec[{k}] = {} runs law {law}, not a per-joint voltage law; nothing was started",
                exe.display()
            );
        }
        roles.keep_spares(&exe, &law, n, "failover.spares_exec");
    }
    Ok(())
}

/// Launches the stack of `cfg` into `out`.
pub(super) fn launch(
    cfg: &ValidConfig,
    out: &Path,
    opts: &StackOptions,
) -> anyhow::Result<Launched> {
    let described = check_executables(cfg)?;
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    let cfg_path = trace::write_config(out, cfg).context("writing config.json and config.toml")?;
    let ports = open_ports(&cfg.run_id)?;
    let mut kids = children_for(cfg, out, &cfg_path)?;
    kids.adopted.extend(&opts.beside);
    let mut gate = Gate::new(cfg.joints());
    gate.wait_for_shadows(cfg.mode == ClockMode::Lockstep);
    let mut roles = Roles::new(cfg, super::host::stack_host());
    // An executable whose SDK predates the spare protocol is started as a process at
    // each swap.
    for exe in without_spares(cfg, &described) {
        roles.drop_spares_of(&exe, "its description does not say `\"spares\": true` (an SDK without warm spares): its swaps, standbys and restarts start processes");
    }
    keep_extra_spares(cfg, &mut roles)?;
    let plant_key = edrm_os::keys::new_key().context("drawing the plant's key")?;
    let controllers = start_children(cfg, out, opts, &mut kids, &mut gate, &mut roles, &plant_key)?;
    let followers = roles.spares().count()
        + if cfg.failover.standby {
            cfg.joints()
        } else {
            0
        };
    // Every controller reads who is in charge from the roster (history 1).
    services::send(&ports.roster, roles.roster(), &mut 0).context("publishing the roster")?;
    wait_connected(&ports, &mut kids, (controllers, followers), out)?;

    let mut record_faults = Vec::new();
    write_processes(cfg, out, &kids, &mut record_faults);
    let (reserve, no_reserve) = Reserve::take(out, END_RESERVE_BYTES);
    if let Some(msg) = no_reserve {
        degraded(&mut record_faults, msg);
    }
    let (stream, tap) = start_stream(cfg, out, opts, &mut roles)?;
    let start_ns = send_start(cfg, &ports, &plant_key)?;
    Ok(Launched {
        plant_key,
        ports,
        kids,
        gate,
        roles,
        stream,
        tap,
        start_ns,
        reserve,
        record_faults,
    })
}

/// OUT/processes.json: the supervisor's and every child's pid (a recording fault if
/// it cannot be written).
fn write_processes(
    cfg: &ValidConfig,
    out: &Path,
    kids: &Children,
    record_faults: &mut Vec<String>,
) {
    let processes = serde_json::json!({
        "run_id": cfg.run_id,
        "supervisor": { "pid": std::process::id() },
        "children": kids.infos(),
    });
    // Readers wait for this file to appear and then read it: it appears whole.
    let written = trace::write_whole(
        &out.join("processes.json"),
        trace::to_json(&processes).as_bytes(),
    );
    if let Err(e) = written {
        degraded(record_faults, format!("processes.json not written: {e}"));
    }
}

/// Starts the run's record writer (trace, events, telemetry, progress and the MCAP
/// recording if asked) off the loop's core, and hands the roles their event queue.
/// Returns the stream and the loop's telemetry tap.
fn start_stream(
    cfg: &ValidConfig,
    out: &Path,
    opts: &StackOptions,
    roles: &mut Roles,
) -> anyhow::Result<(Stream, crate::telemetry::Tap)> {
    // The records stream to disk from here on (off the loop's core: the writer starts
    // before this thread is pinned and moves itself off the core the loop will use).
    let off_core = {
        let cfg = (**cfg).clone();
        move || edrm_os::rt::off_loop_core(&cfg, edrm_os::rt::Role::Supervisor)
    };
    let recorder = match &opts.record {
        Some(path) => Some(crate::recording::Recorder::create(
            path,
            cfg.joints(),
            &crate::stackfile::to_toml(cfg)?,
            &trace::to_json(&**cfg),
        )?),
        None => None,
    };
    let (tap, samples) = crate::telemetry::tap(cfg.joints(), cfg.rate_hz as f64);
    let setup = crate::writer::Setup {
        run_id: cfg.run_id.clone(),
        progress_interval: opts
            .telemetry_hz
            .map_or(crate::writer::PROGRESS_INTERVAL, |hz| {
                Duration::from_secs_f64(1.0 / hz)
            }),
        samples,
        recorder,
        wait_for_room: cfg.mode == ClockMode::Lockstep,
    };
    let (stream, events) = Stream::start(
        out,
        cfg.joints(),
        cfg.voltage_input(),
        cfg.rate_hz as f64,
        setup,
        off_core,
    )
    .with_context(|| format!("creating the run's records in {}", out.display()))?;
    let mut stream = stream;
    // The roster the controllers started with (later changes are recorded by the loop).
    stream.record(crate::recording::Entry::Roster(roles.roster()));
    roles.stream_events(Box::new(events));
    Ok((stream, tap))
}

/// Reports a recording fault and keeps it for the verdict.
pub(super) fn degraded(faults: &mut Vec<String>, msg: String) {
    edrm_os::alarm!("supervisor: recording degraded: {msg}");
    faults.push(msg);
}

/// The run's children, before any is started: the supervisor as their subreaper, and
/// the controllers' cgroups when asked for.
fn children_for(cfg: &ValidConfig, out: &Path, cfg_path: &Path) -> anyhow::Result<Children> {
    let mut kids = Children::default();
    kids.keep_launch_cpus();
    kids.controllers = Some(ControllerLaunch {
        exe: children::sibling("controller")?,
        cfg_path: cfg_path.to_path_buf(),
        out: out.to_path_buf(),
    });
    children::become_subreaper();
    super::cgroup::clean_after_dead_supervisors();
    if let Some(quota) = cfg.rt.controller_cpu_quota {
        // At most: the active and a standby or shadow per joint, and one retiring.
        let per_joint = if !cfg.voltage_input() {
            1
        } else {
            cfg.joints()
        };
        let cgroups =
            super::cgroup::Cgroups::new(quota, cfg.rt.fifo_priority.is_some(), 2 * per_joint + 1)
                .map_err(anyhow::Error::msg)?;
        kids.contain_controllers(cgroups);
    }
    Ok(kids)
}

/// Starts the plant, the first controllers (registered with the gate), the standbys
/// and the warm spares; returns how many controller processes run.
fn start_children(
    cfg: &ValidConfig,
    out: &Path,
    opts: &StackOptions,
    kids: &mut Children,
    gate: &mut Gate,
    roles: &mut Roles,
    plant_key: &Key,
) -> anyhow::Result<usize> {
    let cfg_path = out.join("config.json");
    kids.spawn(
        "plant",
        &children::sibling("plant")?,
        &["--config".into(), cfg_path.display().to_string()],
        &out.join("plant.log"),
        Some(plant_key),
    )?;
    for j in 0..cfg.joints() {
        if let Some((id, key)) = roles.key_of_active(j) {
            gate.register(j, id, key);
        }
    }
    let specs = roles.first_specs();
    let mut processes = specs.len();
    for (k, mut spec) in specs.into_iter().enumerate() {
        if k == 0 {
            spec.inject = opts.inject.clone();
        }
        kids.start_controller(&spec)?;
    }
    if cfg.failover.standby {
        roles.start_standbys(kids, gate)?;
        processes *= 2;
    }
    // The warm spares (at low priority): connected before the loop starts like every
    // controller, so that no process's loop meets their ports as late joiners.
    roles.start_spares(kids, false);
    Ok(processes + roles.spares().count())
}

/// Waits until every process is connected, so no state or event is lost at the start
/// and no process's loop meets a port joining late (iceoryx2 allocates as it connects
/// one): `controllers` processes, `followers` of them (standbys, spares) also reading
/// the others' commands. Meanwhile the control desk answers requests: "starting".
fn wait_connected(
    ports: &Ports,
    kids: &mut Children,
    (controllers, followers): (usize, usize),
    out: &Path,
) -> anyhow::Result<()> {
    let t0 = Instant::now();
    loop {
        let ready = ports.state_svc.dynamic_config().number_of_publishers() == 1
            && ports.cmd_svc.dynamic_config().number_of_subscribers() > followers // and this supervisor
            && ports.roster_svc.dynamic_config().number_of_subscribers() >= controllers
            && ports.state_svc.dynamic_config().number_of_subscribers() > controllers // the controllers and this supervisor
            && ports.cmd_svc.dynamic_config().number_of_publishers() >= controllers
            && ports.plant_svc.dynamic_config().number_of_subscribers() >= 1;
        if ready {
            return Ok(());
        }
        if let Some(exit) = kids.exited() {
            bail!(
                "{exit} during start-up; see {}/{}.log",
                out.display(),
                exit.name
            );
        }
        if edrm_os::signals::termination_requested() {
            return Err(anyhow::Error::new(Interrupted(
                "interrupted during start-up".into(),
            )));
        }
        if t0.elapsed() > STARTUP_TIMEOUT {
            bail!(
                "the stack did not connect within {STARTUP_TIMEOUT:?}; see the logs in {}",
                out.display()
            );
        }
        std::thread::sleep(Duration::from_millis(2));
    }
}

/// Tells the plant to start; realtime: period 0 a little in the future, returned.
fn send_start(cfg: &ValidConfig, ports: &Ports, key: &Key) -> anyhow::Result<Option<u64>> {
    let mut start = PlantCommand::new(PlantKind::Start);
    if cfg.mode == ClockMode::Realtime {
        start.start_ns = now_ns() + START_DELAY.as_nanos() as u64;
    }
    start.publish_ns = now_ns();
    start.tag = wire::auth::tag_plant(key, &start);
    ports
        .to_plant
        .loan_uninit()
        .context("loaning the start command")?
        .write_payload(start)
        .send()
        .context("sending the start command")?;
    ports.bells.ring(ipc_types::bells::Wake::Plant);
    Ok((cfg.mode == ClockMode::Realtime).then_some(start.start_ns))
}
