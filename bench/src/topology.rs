//! The topology floor: the stack's processes and wake-ups with nothing else.
//!
//! A timer process (the plant's place) wakes at absolute deadlines and publishes a
//! state; one relay per joint (the controllers' place) answers it at once; a gate (the
//! supervisor's place, this process) forwards one command when every relay answered, or
//! at the forward deadline holding the rest; the timer process reads it and counts a
//! miss when it was not read by the next deadline. The services, QoS, wake mode, wait
//! primitive, CPU placement and notification pattern are the stack's own
//! ([`ipc_types::services`], [`Waiter`], [`edrm_os::rt`]); there is no model, law,
//! validation or recording. Its misses are what the process topology costs on this
//! machine; the stack's misses beyond them are what the stack adds.

use anyhow::{bail, Context};
use edrm_config::config::{RunConfig, ValidConfig};
use edrm_os::clock::now_ns;
use edrm_os::signals;
use ipc_types::bells::{Bells, Wake};
use ipc_types::services;
use ipc_types::wait::Waiter;
use runtime::misses::MissBursts;
use runtime::stack::children::Children;
use serde::{Deserialize, Serialize};
use std::path::Path;
use std::time::{Duration, Instant};
use wire::messages::*;

/// What the timer process measured (printed by it as one JSON line).
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
pub struct TopologyResult {
    /// Periods run
    pub periods: u64,
    /// Commands not read by their deadline
    pub misses: u64,
    /// misses / periods
    pub miss_fraction: f64,
    /// Longest run of consecutive misses [periods]
    pub longest_burst: u64,
    /// Timer wake-up lateness p99 [µs]
    pub wake_late_p99_us: f64,
    /// State published → command read, median over answered periods [µs]
    pub loop_p50_us: f64,
}

/// A role of the topology floor's child processes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum TopoRole {
    /// Wakes at deadlines, publishes, reads the forwarded command
    Timer,
    /// Answers every state for one joint
    Relay,
}

/// The body of the hidden `supervisor bench-topo`.
pub fn child(cfg: &RunConfig, role: TopoRole, joint: usize) -> anyhow::Result<()> {
    match role {
        TopoRole::Timer => {
            let r = timer(cfg)?;
            edrm_os::tell!("{}", serde_json::to_string(&r)?);
            Ok(())
        }
        TopoRole::Relay => relay(cfg, joint),
    }
}

/// The topology timer's ports: the plant's services, as the plant uses them.
struct TimerIo {
    _node: services::StackNode,
    publisher: iceoryx2::port::publisher::Publisher<services::Svc, JointState, ()>,
    commands: Sub<PlantCommand>,
    bells: Bells,
    waiter: Waiter,
}

impl TimerIo {
    /// Publishes state `k` of `periods` (its deadline and wake-up, the flags of the
    /// period before) and rings whom the plant's rule wakes; returns it.
    fn publish(
        &self,
        cfg: &RunConfig,
        (k, periods): (u64, u64),
        (deadline, wake): (u64, u64),
        flags: u32,
    ) -> anyhow::Result<JointState> {
        let io = self;
        let mut s = JointState::ZERO;
        s.seq = k;
        s.flags = flags | if k == periods { STATE_FINAL } else { 0 };
        s.deadline_ns = deadline;
        s.wake_ns = wake;
        s.publish_ns = now_ns();
        services::send(&io.publisher, s, &mut 0)?;
        // The plant's wake-ups, from the same rule.
        if io.waiter.notifies() {
            let w = cfg.state_wakes(deadline, s.publish_ns, k == periods);
            if w.controllers {
                io.bells.ring(Wake::Controllers);
            }
            if w.supervisor {
                io.bells.ring(Wake::Supervisor);
            }
        }
        Ok(s)
    }

    fn open(cfg: &RunConfig) -> anyhow::Result<TimerIo> {
        let run = cfg.run_id.as_str();
        let node = services::node(run, "topo-timer")?;
        let publisher = services::publisher(&services::state(&node, run)?, "topology timer")?;
        let commands = services::subscriber(
            &services::plant_command(&node, run)?,
            services::PLANT_COMMAND_BUFFER,
            "topology timer",
        )?;
        let bells = Bells::open(run)?;
        let waiter = Waiter::from_config(cfg);
        Ok(TimerIo {
            _node: node,
            publisher,
            commands,
            bells,
            waiter,
        })
    }

    /// Waits until `until` (absolute ns) for a command accepted by `want`; the command
    /// and the time it was read [ns].
    fn wait_for(
        &self,
        want: impl Fn(&PlantCommand) -> bool,
        until: u64,
    ) -> anyhow::Result<Option<(PlantCommand, u64)>> {
        let commands = &self.commands;
        loop {
            let mut got = None;
            while let Some(c) = commands.receive().context("receiving a command")? {
                if want(&c) {
                    got = Some((*c, now_ns()));
                }
            }
            if got.is_some() || now_ns() >= until || signals::termination_requested() {
                return Ok(got);
            }
            self.waiter.wait(
                self.bells.bell(Wake::Plant),
                || commands.has_samples().unwrap_or(true),
                until,
            );
        }
    }
}

/// The topology floor's timer: the plant's clock and wake-ups without its model.
fn timer(cfg: &RunConfig) -> anyhow::Result<TopologyResult> {
    for w in edrm_os::rt::apply(cfg, edrm_os::rt::Role::Plant) {
        edrm_os::alarm!("bench-topo timer: warning: {w}");
    }
    let io = TimerIo::open(cfg)?;
    // The start: the gate's start command with the time of period 0.
    let start = io.wait_for(
        |c| c.kind() == Some(PlantKind::Start),
        now_ns() + 20_000_000_000,
    )?;
    let Some((start, _)) = start else {
        bail!("no start from the topology gate within 20 s");
    };
    let r = timer_periods(cfg, &io, start.start_ns)?;
    // The gate must read the final state before this publisher goes away.
    io.wait_for(
        |c| c.kind() == Some(PlantKind::Stop),
        now_ns() + 5_000_000_000,
    )?;
    Ok(r)
}

/// The timer's periods from `start_ns`: sleep to the deadline, publish, wait for the
/// gate's command until the next deadline, count what missed.
fn timer_periods(cfg: &RunConfig, io: &TimerIo, start_ns: u64) -> anyhow::Result<TopologyResult> {
    let waiter = &io.waiter;
    let period = cfg.period_ns();
    let periods = cfg.periods();
    let mut wake_late = hdrhistogram::Histogram::<u64>::new_with_bounds(1, 60_000_000_000, 3)?;
    let mut loop_ns = wake_late.clone();
    let mut bursts = MissBursts::default();
    let mut misses = 0;
    let mut flags = 0;
    for k in 0..=periods {
        let deadline = start_ns + k * period;
        waiter.sleep_until(deadline);
        let wake = now_ns();
        if signals::termination_requested() {
            break;
        }
        wake_late.saturating_record(wake.saturating_sub(deadline).max(1));
        let s = io.publish(cfg, (k, periods), (deadline, wake), flags)?;
        if k == periods {
            break;
        }
        let until = deadline + period;
        let got = io.wait_for(|c| c.kind() == Some(PlantKind::Apply) && c.seq == k, until)?;
        let on_time = got.map(|(_, t)| t).filter(|&t| t <= until);
        if let Some(t) = on_time {
            loop_ns.saturating_record(t.saturating_sub(s.publish_ns).max(1));
        }
        bursts.record(k, on_time.is_none());
        flags = if on_time.is_none() {
            misses += 1;
            STATE_MISSED
        } else {
            0
        };
    }
    bursts.close();
    Ok(TopologyResult {
        periods,
        misses,
        miss_fraction: misses as f64 / periods.max(1) as f64,
        longest_burst: bursts.longest,
        wake_late_p99_us: wake_late.value_at_quantile(0.99) as f64 / 1000.0,
        loop_p50_us: loop_ns.value_at_quantile(0.5) as f64 / 1000.0,
    })
}

fn relay(cfg: &RunConfig, joint: usize) -> anyhow::Result<()> {
    let run = cfg.run_id.as_str();
    let node = services::node(run, &format!("topo-relay-{joint}"))?;
    let states = services::subscriber(
        &services::state(&node, run)?,
        services::STATE_BUFFER,
        "topology relay",
    )?;
    let publisher = services::publisher(&services::commands(&node, run)?, "topology relay")?;
    let bells = Bells::open(run)?;
    let waiter = Waiter::from_config(cfg);
    // Real-time set-up once the ports are made, as a controller does: under SCHED_FIFO
    // a controller may run 20 ms without blocking (`rt::RUNAWAY_RT_US`), and 8 relays
    // making their nodes at once on one core went past it (SIGXCPU at start-up).
    for w in edrm_os::rt::apply(cfg, edrm_os::rt::Role::Controller(joint)) {
        edrm_os::alarm!("bench-topo relay {joint}: warning: {w}");
    }
    let started = Instant::now();
    loop {
        let mut newest = None;
        while let Some(s) = states.receive().context("receiving states")? {
            newest = Some(*s);
        }
        let Some(s) = newest else {
            if signals::termination_requested() || started.elapsed() > Duration::from_secs(600) {
                return Ok(());
            }
            waiter.wait(
                bells.bell(Wake::Controllers),
                || states.has_samples().unwrap_or(true),
                u64::MAX,
            );
            continue;
        };
        if s.is_final() {
            return Ok(());
        }
        let c = JointCommand {
            seq: s.seq,
            instance_id: 1 + joint as u64,
            joint: joint as u32,
            law: 0,
            value: 0.0,
            law_state: [0.0; 4],
            state_publish_ns: s.publish_ns,
            recv_ns: now_ns(),
            compute_ns: 0,
            publish_ns: now_ns(),
            // The floor of the raw hop: no tag computed, none checked.
            tag: 0,
        };
        services::send(&publisher, c, &mut 0)?;
        if waiter.notifies() {
            bells.ring(Wake::Supervisor);
        }
    }
}

/// Starts the topology's timer (its log `timer_log`) and its `n` relays, each reading
/// `cfg_path`, their logs in `dir`.
fn start_children(
    n: usize,
    cfg_path: &Path,
    dir: &Path,
    timer_log: &Path,
) -> anyhow::Result<Children> {
    let me = std::env::current_exe()?;
    let mut kids = Children::default();
    for (role, joint) in std::iter::once(("timer", 0)).chain((0..n).map(|j| ("relay", j))) {
        let name = format!("topology-{role}-{joint}");
        let args: Vec<String> = ["bench-topo", "--config", &cfg_path.display().to_string()]
            .into_iter()
            .map(String::from)
            .chain([
                "--role".into(),
                role.into(),
                "--joint".into(),
                joint.to_string(),
            ])
            .collect();
        let log = if role == "timer" {
            timer_log.to_path_buf()
        } else {
            dir.join(format!("{name}.log"))
        };
        kids.spawn(&name, &me, &args, &log, None)?;
    }
    Ok(kids)
}

/// Runs the topology floor of `cfg` (its rate, joints, wake mode, placement, duration):
/// this process is the gate; the timer and the relays are children.
pub fn run(cfg: &ValidConfig, dir: &Path) -> anyhow::Result<TopologyResult> {
    std::fs::create_dir_all(dir)?;
    let cfg_path = dir.join("config.json");
    std::fs::write(&cfg_path, runtime::trace::to_json(cfg))?;
    let run = cfg.run_id.as_str();
    let n = cfg.joints();
    let node = services::node(run, "topo-gate")?;
    let state_svc = services::state(&node, run)?;
    let cmd_svc = services::commands(&node, run)?;
    let plant_svc = services::plant_command(&node, run)?;
    let (bells, _) = Bells::fresh(run)?;
    let to_timer = services::publisher(&plant_svc, "topology gate")?;
    let states = services::subscriber(&state_svc, services::STATE_BUFFER, "topology gate state")?;
    let commands =
        services::subscriber(&cmd_svc, services::COMMAND_BUFFER, "topology gate command")?;

    // The stack's own child handle: every child is stopped on every path out of here.
    let timer_log = dir.join("topology-timer.log");
    let mut kids = start_children(n, &cfg_path, dir, &timer_log)?;
    gate(
        cfg,
        &mut kids,
        (&state_svc, &cmd_svc, &plant_svc),
        (&states, &commands, &to_timer, &bells),
    )?;
    // The timer prints its result and exits; the relays are stopped.
    let timer = kids.wait_for("topology-timer-0", Duration::from_secs(10));
    kids.stop_all();
    node.try_cleanup_dead_nodes();
    let text = std::fs::read_to_string(&timer_log).unwrap_or_default();
    let result = text
        .lines()
        .rev()
        .find(|l| l.starts_with('{'))
        .unwrap_or("");
    serde_json::from_str(result).with_context(|| {
        format!(
            "the topology timer printed no result ({}); see {}",
            timer.map_or("still running after 10 s".to_string(), |e| e.to_string()),
            timer_log.display()
        )
    })
}

type Sub<T> = iceoryx2::port::subscriber::Subscriber<services::Svc, T, ()>;

/// The gate's services: states, commands, plant commands.
type GateServices<'a> = (
    &'a services::PubSub<JointState>,
    &'a services::PubSub<JointCommand>,
    &'a services::PubSub<PlantCommand>,
);

/// The gate's ports: states and commands in, plant commands out, the run's bells (the
/// timer's to ring, its own to sleep on).
type GatePorts<'a> = (
    &'a Sub<JointState>,
    &'a Sub<JointCommand>,
    &'a iceoryx2::port::publisher::Publisher<services::Svc, PlantCommand, ()>,
    &'a Bells,
);

fn gate(
    cfg: &RunConfig,
    kids: &mut Children,
    svcs: GateServices<'_>,
    ports: GatePorts<'_>,
) -> anyhow::Result<()> {
    let (_, _, to_timer, bells) = ports;
    wait_connected(cfg, kids, svcs)?;
    let start_ns = now_ns() + 20_000_000;
    let mut start = PlantCommand::new(PlantKind::Start);
    start.start_ns = start_ns;
    services::send(to_timer, start, &mut 0)?;
    bells.ring(Wake::Plant);
    for w in edrm_os::rt::apply(cfg, edrm_os::rt::Role::Supervisor) {
        edrm_os::alarm!("bench-topo gate: warning: {w}");
    }
    gate_periods(cfg, kids, ports, start_ns)
}

/// Waits until every topology process has connected (20 s at most).
fn wait_connected(
    cfg: &RunConfig,
    kids: &mut Children,
    svcs: GateServices<'_>,
) -> anyhow::Result<()> {
    use iceoryx2::prelude::PortFactory as _;
    let (state_svc, cmd_svc, plant_svc) = svcs;
    let n = cfg.joints();
    let t0 = Instant::now();
    while !(state_svc.dynamic_config().number_of_publishers() == 1
        && state_svc.dynamic_config().number_of_subscribers() > n
        && cmd_svc.dynamic_config().number_of_publishers() >= n
        && plant_svc.dynamic_config().number_of_subscribers() >= 1)
    {
        if let Some(exit) = kids.exited() {
            bail!("a topology process exited during start-up: {exit}");
        }
        if t0.elapsed() > Duration::from_secs(20) {
            bail!("the topology floor did not connect within 20 s");
        }
        std::thread::sleep(Duration::from_millis(2));
    }
    Ok(())
}

/// Fails if a termination was requested or a topology process has exited.
fn still_running(kids: &mut Children) -> anyhow::Result<()> {
    if signals::termination_requested() {
        bail!("interrupted");
    }
    if let Some(exit) = kids.exited() {
        bail!("a topology process exited during the run: {exit}");
    }
    Ok(())
}

/// The gate's period in progress: the state it answers, by when it must be forwarded,
/// which joints answered, and the next state expected.
#[derive(Default)]
struct Pending {
    /// (seq, forward by [ns])
    open: Option<(u64, u64)>,
    answered: [bool; edrm_config::MAX_JOINTS],
    expected: u64,
}

impl Pending {
    /// The states queued: the newest opens a period. Whether the final one came.
    fn drain_states(&mut self, states: &Sub<JointState>, cfg: &RunConfig) -> anyhow::Result<bool> {
        while let Some(s) = states.receive()? {
            self.expected = s.seq + 1;
            if s.is_final() {
                return Ok(true);
            }
            self.open = Some((s.seq, cfg.forward_by_ns(s.deadline_ns)));
            self.answered = [false; edrm_config::MAX_JOINTS];
        }
        Ok(false)
    }

    /// A joint's answer `c`: the period's sequence once all `n` joints have answered.
    fn answer(&mut self, c: &JointCommand, n: usize) -> Option<u64> {
        let (seq, _) = self.open?;
        if c.seq == seq && (c.joint as usize) < n {
            self.answered[c.joint as usize] = true;
            if self.answered[..n].iter().all(|a| *a) {
                self.open = None;
                return Some(seq);
            }
        }
        None
    }
}

impl Pending {
    /// When the gate must wake next: the open state's forward deadline, else the next
    /// state's (its tick at `next_tick_ns`), else in 50 ms.
    fn wake_by(&self, cfg: &RunConfig, next_tick_ns: u64, now: u64) -> u64 {
        match self.open {
            Some((_, by)) => by,
            None => {
                let next = cfg.forward_by_ns(next_tick_ns);
                if next > now {
                    next
                } else {
                    now + 50_000_000
                }
            }
        }
    }
}

/// The gate's periods: forward each state's answers (all joints, or at its forward
/// deadline) to the timer, until the final state.
fn gate_periods(
    cfg: &RunConfig,
    kids: &mut Children,
    ports: GatePorts<'_>,
    start_ns: u64,
) -> anyhow::Result<()> {
    let (states, commands, to_timer, bells) = ports;
    let n = cfg.joints();
    let waiter = Waiter::from_config(cfg);
    let period = cfg.period_ns();
    let mut p = Pending::default();
    let mut last_check = Instant::now();
    let forward = |seq: u64| -> anyhow::Result<()> {
        let mut pc = PlantCommand::new(PlantKind::Apply);
        pc.seq = seq;
        pc.publish_ns = now_ns();
        services::send(to_timer, pc, &mut 0)?;
        if waiter.notifies() {
            bells.ring(Wake::Plant);
        }
        Ok(())
    };
    loop {
        let mut finished = p.drain_states(states, cfg)?;
        while let Some(c) = commands.receive()? {
            if c.seq >= p.expected {
                finished |= p.drain_states(states, cfg)?;
            }
            if let Some(seq) = p.answer(&c, n) {
                forward(seq)?;
            }
        }
        if finished {
            // The timer waits for this before it drops its publisher.
            services::send(to_timer, PlantCommand::new(PlantKind::Stop), &mut 0)?;
            bells.ring(Wake::Plant);
            return Ok(());
        }
        if let Some((seq, by)) = p.open {
            if now_ns() >= by {
                forward(seq)?;
                p.open = None;
            }
        }
        let now = now_ns();
        let until = p.wake_by(cfg, start_ns + p.expected * period, now);
        waiter.wait(
            bells.bell(Wake::Supervisor),
            || states.has_samples().unwrap_or(true) || commands.has_samples().unwrap_or(true),
            until.min(now + 50_000_000),
        );
        if last_check.elapsed() > Duration::from_millis(20) {
            last_check = Instant::now();
            still_running(kids)?;
        }
    }
}
