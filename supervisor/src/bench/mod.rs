//! `supervisor bench`: the stack's latency beside the floors of the machine it runs on,
//! all measured in one invocation.
//!
//! 1. **IPC floor**: a raw iceoryx2 ping-pong between this process and a child (`supervisor
//!    bench-pong`), with the stack's message type, QoS and wake mode, paced at the
//!    stack's rate; one-way latency = round trip / 2.
//! 2. **Timer floor**: `cyclictest` (rt-tests) when installed, at the same period (and
//!    priority), else a built-in thread sleeping to absolute deadlines; the table says
//!    which ran.
//! 3. **The stack**: realtime runs for each rate, joint count and wake mode, with every
//!    hop's histogram and the deadline-miss fraction; and lockstep throughput beside the
//!    in-process run and beside the floor of a three-hop loop.
//!
//! 4. **Misses against their floors**, per rate with 2 joints and blocking wake-ups, in
//!    interleaved rounds (timer floor, topology floor, stack; repeated) so a drift of the
//!    host hits all three: the *miss floor* (the timer floor's wake-ups later than the
//!    period minus the stack's loop median: what the machine forces on a perfect loop),
//!    the [`topology`] floor's misses, the stack's misses, bursts and the miss causes,
//!    and the stack's RMS e beside a lockstep run of the same configuration.
//! 5. **Timeout overshoot** of each wait primitive ([`timeouts`]) as floor rows.
//!
//! It prints one table, writes `bench.json` and draws `bench.svg` (latency against
//! percentile, log scale, one curve per hop and floor).

pub mod compare;
pub mod timeouts;
pub mod topology;

use crate::latency::{Hop, Summary};
use crate::record::to_json;
use crate::stack::run::{run_stack, StackOptions};
use anyhow::{bail, Context};
use iceoryx2::prelude::PortFactory as _;
use ipc_types::config::{ClockMode, LawKind, Placement, RunConfig, Scenario, WakeMode};
use ipc_types::messages::JointState;
use ipc_types::os::clock::{now_ns, sleep_until_ns};
use ipc_types::services::{self, IpcError, PingPong};
use ipc_types::wait::Waiter;
use serde::Serialize;
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// Flags of `supervisor bench`.
#[derive(Debug, Clone, clap::Args)]
pub struct BenchArgs {
    /// A short preset (about 3 minutes): 1 and 10 kHz with 2 joints blocking against
    /// the floors in interleaved rounds (5 rounds of 4 s at 1 kHz, 1 round of 3 s at
    /// 10 kHz); 4 and 8 joints, spin and poll at 1 kHz once, 3 s each.
    #[arg(long)]
    pub quick: bool,
    /// Interleaved rounds (timer floor, topology floor, stack) per rate (default 5; with
    /// `--quick` 5 at 1 kHz and 1 at the other rates).
    #[arg(long)]
    pub rounds: Option<usize>,
    /// Where the stack's (and the floors') processes run: `one-core` or `os` (see
    /// `supervisor run --help`).
    #[arg(long, value_enum, default_value_t = Placement::Auto)]
    pub placement: Placement,
    /// Length of each realtime stack run [s] (default 10, `--quick` 3).
    #[arg(long)]
    pub duration: Option<f64>,
    /// Control rates of the stack runs [Hz] (comma-separated).
    #[arg(long, value_delimiter = ',', default_values_t = [1000u32, 2000, 5000, 10000])]
    pub rates: Vec<u32>,
    /// Joint counts of the stack runs (comma-separated; 1 to 8).
    #[arg(long, value_delimiter = ',', default_values_t = [2usize, 4, 8])]
    pub joints: Vec<usize>,
    /// Wake modes (comma-separated): blocking, spin, poll. Busy polling runs with 2 joints
    /// only (a spinning process per joint on a small machine measures nothing useful).
    #[arg(long, value_delimiter = ',', value_enum, default_values_t = [WakeMode::Blocking, WakeMode::Spin, WakeMode::Poll])]
    pub wakes: Vec<WakeMode>,
    /// Round trips of each IPC floor measurement (default 10000, `--quick` 3000).
    #[arg(long)]
    pub ipc_samples: Option<u64>,
    /// Spin budget of `spin` [µs].
    #[arg(long, default_value_t = 50)]
    pub spin_budget_us: u32,
    /// SCHED_FIFO priority for the stack, the floors and cyclictest (needs root).
    #[arg(long)]
    pub rt_priority: Option<u8>,
    /// Directory for bench.json, bench.svg and each run's files.
    #[arg(long, default_value = "out/bench")]
    pub out: PathBuf,
}

/// One floor measurement.
#[derive(Debug, Clone, Serialize)]
pub struct Floor {
    /// What was measured (e.g. `ipc one-way (blocking)`, `timer (cyclictest)`)
    pub name: String,
    /// Its distribution [µs]
    pub summary: Summary,
    #[serde(skip)]
    hop: Hop,
}

/// One realtime stack run.
#[derive(Debug, Clone, Serialize)]
pub struct StackCase {
    /// Control rate [Hz]
    pub rate_hz: u32,
    /// Joints
    pub joints: usize,
    /// Wake mode
    pub wake: WakeMode,
    /// Periods recorded
    pub periods: u64,
    /// Deadline misses / periods
    pub deadline_miss_fraction: f64,
    /// Every hop
    pub hops: Vec<Summary>,
    #[serde(skip)]
    latency: Option<crate::latency::Latency>,
}

impl StackCase {
    fn from_outcome(cfg: &RunConfig, o: crate::stack::run::StackOutcome) -> Self {
        StackCase {
            rate_hz: cfg.rate_hz,
            joints: cfg.joints(),
            wake: cfg.wake,
            periods: o.counters.periods_recorded,
            deadline_miss_fraction: o.counters.deadline_miss_fraction,
            hops: o.latency.summaries(),
            latency: Some(o.latency),
        }
    }
}

/// Lockstep throughput for 2 joints.
#[derive(Debug, Clone, Serialize)]
pub struct Throughput {
    /// Periods run
    pub periods: u64,
    /// The multi-process stack in lockstep [periods/s]
    pub stack_periods_per_s: f64,
    /// The same run in process (`simulate`) [periods/s]
    pub simulate_periods_per_s: f64,
    /// 1 / (3 × the blocking IPC one-way p50): the floor of a three-hop loop [periods/s]
    pub three_hop_floor_periods_per_s: f64,
}

/// Hot swaps under load: the same realtime run with and without swaps.
#[derive(Debug, Clone, Serialize)]
pub struct SwapBench {
    /// Swaps completed
    pub swaps: usize,
    /// Swap request → new controller in charge [ms]: min, p50, max
    pub request_to_active_ms: [f64; 3],
    /// Loop latency without swaps
    pub loop_without: Summary,
    /// Loop latency with swaps every 250 ms
    pub loop_with: Summary,
    /// Deadline-miss fraction without swaps
    pub miss_fraction_without: f64,
    /// Deadline-miss fraction with swaps
    pub miss_fraction_with: f64,
}

/// Everything `bench` measured.
#[derive(Debug, Clone, Serialize)]
pub struct BenchReport {
    /// `cyclictest` or `built-in`
    pub timer_floor_source: String,
    /// The floors
    pub floors: Vec<Floor>,
    /// Misses against the floors, per rate (2 joints, blocking), in interleaved rounds
    pub comparisons: Vec<compare::Comparison>,
    /// The stack runs
    pub cases: Vec<StackCase>,
    /// Lockstep throughput
    pub throughput: Throughput,
    /// Hot swaps
    pub swap: Option<SwapBench>,
}

fn stack_config(
    run_id: &str,
    rate_hz: u32,
    joints: usize,
    wake: WakeMode,
    duration_s: f64,
    args: &BenchArgs,
) -> RunConfig {
    let mut cfg = RunConfig::paper(Scenario::Tracking, LawKind::Pbvc1);
    cfg.run_id = run_id.to_string();
    cfg.mode = ClockMode::Realtime;
    cfg.rate_hz = rate_hz;
    cfg.duration_s = duration_s;
    cfg.rms_window_s = [0.0, duration_s];
    // Keep RK4 sub-steps at 100 µs whatever the rate, so the plant's compute time does
    // not grow with the rate.
    cfg.substeps = (10_000 / rate_hz.max(1)).max(1);
    cfg.arm = ipc_types::presets::links(joints);
    cfg.gains = ipc_types::presets::gains(Scenario::Tracking, joints);
    cfg.wake = wake;
    cfg.spin_budget_us = args.spin_budget_us.min(1_000_000 / rate_hz / 2).max(1);
    cfg.rt.fifo_priority = args.rt_priority;
    cfg.rt.placement = args.placement;
    cfg
}

/// Runs `f` on a thread of its own: the real-time set-up a stack run applies to its
/// calling thread (CPU pinning, SCHED_FIFO) ends with it, so it never leaks into the
/// next measurement or into the children spawned after it.
fn isolated<T: Send>(f: impl FnOnce() -> T + Send) -> T {
    std::thread::scope(|s| {
        s.spawn(f)
            .join()
            .expect("bench measurement thread panicked")
    })
}

/// One side of the ping-pong: receives on `rx`, sends on `tx`.
struct Endpoint {
    tx: services::PubSub<JointState>,
    tx_event: services::Event,
    sub: iceoryx2::port::subscriber::Subscriber<services::Svc, JointState, ()>,
    publisher: iceoryx2::port::publisher::Publisher<services::Svc, JointState, ()>,
    listener: iceoryx2::port::listener::Listener<services::Svc>,
    notifier: iceoryx2::port::notifier::Notifier<services::Svc>,
    _node: services::StackNode,
}

impl Endpoint {
    fn open(run_id: &str, role: &str, rx: PingPong, tx: PingPong) -> anyhow::Result<Self> {
        let node = services::node(run_id, role)?;
        let (rx_svc, rx_event) = services::ping_pong(&node, run_id, rx)?;
        let (tx_svc, tx_event) = services::ping_pong(&node, run_id, tx)?;
        Ok(Endpoint {
            sub: rx_svc
                .subscriber_builder()
                .create()
                .map_err(|e| IpcError::new("bench subscriber", e))?,
            publisher: tx_svc
                .publisher_builder()
                .create()
                .map_err(|e| IpcError::new("bench publisher", e))?,
            listener: rx_event
                .listener_builder()
                .create()
                .map_err(|e| IpcError::new("bench listener", e))?,
            notifier: tx_event
                .notifier_builder()
                .create()
                .map_err(|e| IpcError::new("bench notifier", e))?,
            tx: tx_svc,
            tx_event,
            _node: node,
        })
    }
}

/// The body of the hidden `supervisor bench-pong`: echo every ping until the stop ping.
pub fn pong(run_id: &str, wake: WakeMode, spin_budget_us: u32) -> anyhow::Result<()> {
    let e = Endpoint::open(run_id, "bench-pong", PingPong::Ping, PingPong::Pong)?;
    let (sub, publisher, listener, notifier) = (&e.sub, &e.publisher, &e.listener, &e.notifier);
    let waiter = Waiter::new(wake, spin_budget_us);
    let mut loans = 0;
    let started = Instant::now();
    loop {
        if let Some(s) = sub.receive().context("receiving a ping")? {
            let msg = *s;
            drop(s);
            if msg.seq == u64::MAX {
                return Ok(());
            }
            services::send(publisher, msg, &mut loans)?;
            if waiter.notifies() {
                let _ = notifier.notify();
            }
            continue;
        }
        if ipc_types::os::signals::termination_requested()
            || started.elapsed() > Duration::from_secs(600)
        {
            return Ok(());
        }
        waiter.wait(listener, || sub.has_samples().unwrap_or(true), u64::MAX);
    }
}

/// IPC floor: one-way latency (round trip / 2) of `samples` pings paced at `period_ns`.
fn ipc_floor(
    run_id: &str,
    wake: WakeMode,
    args: &BenchArgs,
    samples: u64,
    period_ns: u64,
) -> anyhow::Result<Hop> {
    let e = Endpoint::open(run_id, "bench-ping", PingPong::Pong, PingPong::Ping)?;
    let (sub, publisher, listener, notifier) = (&e.sub, &e.publisher, &e.listener, &e.notifier);
    let me = std::env::current_exe()?;
    let mut child = Command::new(me)
        .args(["bench-pong", "--run-id", run_id, "--wake", wake_name(wake)])
        .args(["--spin-budget-us", &args.spin_budget_us.to_string()])
        .stdin(Stdio::null())
        .spawn()
        .context("starting the pong process")?;
    let t0 = Instant::now();
    // Connected when the pong process subscribes to pings and listens for their events.
    while e.tx.dynamic_config().number_of_subscribers() == 0
        || e.tx_event.dynamic_config().number_of_listeners() == 0
    {
        if t0.elapsed() > Duration::from_secs(10) {
            let _ = child.kill();
            bail!("the pong process did not connect within 10 s");
        }
        std::thread::sleep(Duration::from_millis(2));
    }
    let waiter = Waiter::new(wake, args.spin_budget_us);
    let mut hop = Hop::new(format!("ipc one-way ({})", wake_name(wake)));
    let mut loans = 0;
    let mut next = now_ns() + 10_000_000;
    for i in 0..samples {
        sleep_until_ns(next);
        next += period_ns;
        let mut msg = JointState::ZERO;
        msg.seq = i;
        let sent = now_ns();
        msg.publish_ns = sent;
        services::send(publisher, msg, &mut loans)?;
        if waiter.notifies() {
            let _ = notifier.notify();
        }
        let deadline = sent + 1_000_000_000;
        loop {
            if let Some(s) = sub.receive().context("receiving a pong")? {
                if s.seq == i {
                    hop.record((now_ns() - sent) / 2);
                    break;
                }
                continue;
            }
            if now_ns() > deadline {
                let _ = child.kill();
                bail!("no pong for ping {i} within 1 s");
            }
            waiter.wait(listener, || sub.has_samples().unwrap_or(true), deadline);
        }
    }
    let mut stop = JointState::ZERO;
    stop.seq = u64::MAX;
    services::send(publisher, stop, &mut loans)?;
    let _ = notifier.notify();
    let until = Instant::now() + Duration::from_secs(5);
    while Instant::now() < until {
        if child.try_wait()?.is_some() {
            break;
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    let _ = child.kill();
    let _ = child.wait();
    Ok(hop)
}

/// Timer floor: cyclictest if installed, else a thread sleeping to absolute deadlines.
fn timer_floor(
    period_ns: u64,
    seconds: f64,
    rt_priority: Option<u8>,
    core: Option<usize>,
) -> anyhow::Result<(String, Hop)> {
    let loops = ((seconds * 1e9) / period_ns as f64) as u64;
    let mut hop = Hop::new("timer wake-up lateness");
    let interval_us = (period_ns / 1000).max(1).to_string();
    let mut cmd = Command::new("cyclictest");
    cmd.args([
        "-m",
        "-q",
        "-i",
        &interval_us,
        "-l",
        &loops.to_string(),
        "-h",
        "20000",
    ]);
    if let Some(p) = rt_priority {
        cmd.args(["-p", &p.to_string()]);
    }
    if let Some(c) = core {
        // On the core the plant's timer runs on: the floor of that very wake-up.
        cmd.args(["-a", &c.to_string()]);
    }
    if let Ok(out) = cmd.output() {
        if out.status.success() {
            let text = String::from_utf8_lossy(&out.stdout);
            let mut overflow = 0u64;
            for line in text.lines() {
                if let Some(rest) = line.strip_prefix("# Histogram Overflows:") {
                    overflow = rest
                        .split_whitespace()
                        .next()
                        .and_then(|v| v.parse().ok())
                        .unwrap_or(0);
                }
                if line.starts_with('#') {
                    continue;
                }
                let mut f = line.split_whitespace();
                if let (Some(us), Some(n)) = (f.next(), f.next()) {
                    if let (Ok(us), Ok(n)) = (us.parse::<u64>(), n.parse::<u64>()) {
                        for _ in 0..n {
                            hop.record(us * 1000);
                        }
                    }
                }
            }
            for _ in 0..overflow {
                hop.record(20_000_000);
            }
            if !hop.hist.is_empty() {
                return Ok(("cyclictest".into(), hop));
            }
        }
    }
    Ok((
        "built-in".into(),
        builtin_timer(period_ns, seconds, rt_priority, core),
    ))
}

/// Sets the calling measurement thread up as the plant's timer runs: on the plant's
/// `core` (if pinned) with the stack's timer slack of 1 ns.
fn like_the_plant(core: Option<usize>) {
    if let Some(id) = core {
        core_affinity::set_for_current(core_affinity::CoreId { id });
    }
    ipc_types::os::clock::set_timer_slack_ns(1);
}

/// The timer floor the stack's misses are judged against: a thread that sleeps to
/// absolute deadlines exactly as the plant does (`clock_nanosleep`, the stack's timer
/// slack, the plant's core and priority) and, like the plant, never skips a period:
/// after a stall it wakes at once for every deadline that passed. Each period's
/// lateness is recorded, so a 30 ms stall counts 30 late periods, as it costs the
/// stack 30 misses. (`cyclictest` skips the periods a stall covered and records one
/// late wake-up: measured here, a 31 ms SIGSTOP left a single 31 310 µs sample. Its
/// tail is comparable, its count of late periods is not.)
pub fn builtin_timer(
    period_ns: u64,
    seconds: f64,
    rt_priority: Option<u8>,
    core: Option<usize>,
) -> Hop {
    let loops = ((seconds * 1e9) / period_ns as f64) as u64;
    isolated(move || {
        let mut hop = Hop::new("timer wake-up lateness (built-in, no skipped periods)");
        like_the_plant(core);
        if let Some(p) = rt_priority {
            let param = libc::sched_param {
                sched_priority: p as libc::c_int,
            };
            // SAFETY: a valid sched_param for this thread.
            unsafe { libc::sched_setscheduler(0, libc::SCHED_FIFO, &param) };
        }
        let mut next = now_ns() + period_ns;
        for _ in 0..loops {
            sleep_until_ns(next);
            hop.record(now_ns().saturating_sub(next));
            next += period_ns;
        }
        hop
    })
}

fn wake_name(w: WakeMode) -> &'static str {
    match w {
        WakeMode::Blocking => "blocking",
        WakeMode::Spin => "spin",
        WakeMode::Poll => "poll",
    }
}

/// The cases a bench invocation runs (2-joint blocking ones go against the floors).
fn cases(args: &BenchArgs) -> Vec<(u32, usize, WakeMode)> {
    let mut v = Vec::new();
    if args.quick {
        for r in [1000, 10000] {
            v.push((r, 2, WakeMode::Blocking));
        }
        v.push((1000, 4, WakeMode::Blocking));
        v.push((1000, 8, WakeMode::Blocking));
        v.push((1000, 2, WakeMode::Spin));
        v.push((1000, 2, WakeMode::Poll));
        return v;
    }
    for &w in &args.wakes {
        for &r in &args.rates {
            for &j in &args.joints {
                if w == WakeMode::Poll && j != 2 {
                    continue;
                }
                v.push((r, j, w));
            }
        }
    }
    v
}

fn base_id() -> String {
    format!("bench-{}", std::process::id())
}

/// Runs the benchmark; returns the report (also printed and written).
pub fn run(args: &BenchArgs) -> anyhow::Result<BenchReport> {
    let duration = args.duration.unwrap_or(if args.quick { 3.0 } else { 10.0 });
    let samples = args
        .ipc_samples
        .unwrap_or(if args.quick { 3000 } else { 10000 });
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("creating {}", args.out.display()))?;
    let cases = cases(args);
    let mut wakes: Vec<WakeMode> = cases.iter().map(|c| c.2).collect();
    wakes.sort_by_key(|w| wake_name(*w));
    wakes.dedup();
    if !wakes.contains(&WakeMode::Blocking) {
        wakes.push(WakeMode::Blocking);
    }
    let id = base_id();
    let mut floors = Vec::new();
    for (k, &w) in wakes.iter().enumerate() {
        ipc_types::say!(
            "bench: IPC floor, {} ({samples} round trips at 1 kHz)",
            wake_name(w)
        );
        let hop = ipc_floor(&format!("{id}-ipc{k}"), w, args, samples, 1_000_000)?;
        floors.push(Floor {
            name: hop.name.clone(),
            summary: hop.summary(),
            hop,
        });
    }
    let placement_cfg = stack_config("placement", 1000, 2, WakeMode::Blocking, 1.0, args);
    let chain_core = ipc_types::os::rt::core_of(&placement_cfg, ipc_types::os::rt::Role::Plant);
    ipc_types::say!("bench: timer floor at 1 kHz for {duration} s");
    let (source, hop) = timer_floor(1_000_000, duration, args.rt_priority, chain_core)?;
    floors.push(Floor {
        name: format!("timer wake-up lateness ({source})"),
        summary: hop.summary(),
        hop,
    });
    if source == "cyclictest" {
        let hop = builtin_timer(1_000_000, duration, args.rt_priority, chain_core);
        floors.push(Floor {
            name: hop.name.clone(),
            summary: hop.summary(),
            hop,
        });
    }
    ipc_types::say!(
        "bench: timeout overshoot of each wait primitive ({} µs timeouts)",
        timeouts::TIMEOUT_NS / 1000
    );
    let waits = if args.quick { 100 } else { 300 };
    for hop in isolated(|| {
        like_the_plant(chain_core);
        timeouts::measure(&format!("{id}-to"), waits)
    })? {
        floors.push(Floor {
            name: hop.name.clone(),
            summary: hop.summary(),
            hop,
        });
    }

    let mut results = Vec::new();
    let mut comparisons = Vec::new();
    for (k, &(rate, joints, wake)) in cases.iter().enumerate() {
        if joints == 2 && wake == WakeMode::Blocking {
            let rounds = args
                .rounds
                .unwrap_or(if args.quick && rate != 1000 { 1 } else { 5 });
            let d = if args.quick && rate == 1000 {
                args.duration.unwrap_or(4.0)
            } else {
                duration
            };
            let cfg = crate::cli::validate(stack_config(
                &format!("{id}-c{k}"),
                rate,
                joints,
                wake,
                d,
                args,
            ))?;
            let dir = args.out.join(format!("floors-{rate}hz"));
            let c = compare::run(&cfg, rounds, args.rt_priority, &dir)?;
            if let Some(sc) = c.last_stack.clone() {
                results.push(sc);
            }
            comparisons.push(c);
            continue;
        }
        ipc_types::say!(
            "bench: stack at {rate} Hz, {joints} joints, {} wake-ups, {duration} s",
            wake_name(wake)
        );
        let cfg = crate::cli::validate(stack_config(
            &format!("{id}-s{k}"),
            rate,
            joints,
            wake,
            duration,
            args,
        ))?;
        let dir = args
            .out
            .join(format!("stack-{rate}hz-{joints}j-{}", wake_name(wake)));
        match isolated(|| run_stack(&cfg, &dir, &StackOptions::default())) {
            Ok(o) => results.push(StackCase::from_outcome(&cfg, o)),
            Err(e) => {
                if ipc_types::os::signals::termination_requested() {
                    return Err(e);
                }
                ipc_types::say!("bench: that run failed ({e:#}); recorded as 100 % misses");
                results.push(StackCase {
                    rate_hz: rate,
                    joints,
                    wake,
                    periods: 0,
                    deadline_miss_fraction: 1.0,
                    hops: Vec::new(),
                    latency: None,
                });
            }
        }
    }

    ipc_types::say!("bench: lockstep throughput, 2 joints");
    let throughput = isolated(|| {
        lockstep_throughput(&id, &args.out, &floors, if args.quick { 5.0 } else { 15.0 })
    })?;
    ipc_types::say!("bench: hot swaps every 250 ms vs none, 1 kHz, {duration} s each");
    let swap = Some(isolated(|| {
        swap_bench(&id, &args.out, duration.max(3.0), args)
    })?);
    let report = BenchReport {
        timer_floor_source: source,
        floors,
        comparisons,
        cases: results,
        throughput,
        swap,
    };
    std::fs::write(args.out.join("bench.json"), to_json(&report))?;
    plot(&report, &args.out.join("bench.svg"))?;
    ipc_types::tell_raw!("{}", table(&report));
    ipc_types::tell!(
        "wrote {}/bench.json and {}/bench.svg",
        args.out.display(),
        args.out.display()
    );
    Ok(report)
}

fn lockstep_throughput(
    id: &str,
    out: &Path,
    floors: &[Floor],
    seconds: f64,
) -> anyhow::Result<Throughput> {
    let mut cfg = RunConfig::paper(Scenario::Tracking, LawKind::Pbvc1);
    cfg.run_id = format!("{id}-ls");
    cfg.duration_s = seconds;
    cfg.rms_window_s = [0.0, seconds];
    let cfg = crate::cli::validate(cfg)?;
    let periods = cfg.periods();
    let t = Instant::now();
    run_stack(&cfg, &out.join("lockstep"), &StackOptions::default())?;
    let stack_s = t.elapsed().as_secs_f64();
    let t = Instant::now();
    crate::simulate::simulate(&cfg)?;
    let sim_s = t.elapsed().as_secs_f64();
    let one_way_p50_us = floors
        .iter()
        .find(|f| f.name == "ipc one-way (blocking)")
        .map(|f| f.summary.p50_us)
        .unwrap_or(f64::NAN);
    Ok(Throughput {
        periods,
        stack_periods_per_s: periods as f64 / stack_s,
        simulate_periods_per_s: periods as f64 / sim_s,
        three_hop_floor_periods_per_s: 1e6 / (3.0 * one_way_p50_us),
    })
}

fn swap_bench(id: &str, out: &Path, seconds: f64, args: &BenchArgs) -> anyhow::Result<SwapBench> {
    let plain = crate::cli::validate(stack_config(
        &format!("{id}-sw0"),
        1000,
        2,
        WakeMode::Blocking,
        seconds,
        args,
    ))?;
    let a = run_stack(&plain, &out.join("swap-none"), &StackOptions::default())?;
    let mut with = stack_config(
        &format!("{id}-sw1"),
        1000,
        2,
        WakeMode::Blocking,
        seconds,
        args,
    );
    let n = ((seconds - 0.5) / 0.25) as usize;
    with.swaps = (0..n)
        .map(|i| ipc_types::config::ScriptedSwap {
            at_s: 0.25 + 0.25 * i as f64,
            joint: i % 2,
            law: LawKind::Pbvc1,
        })
        .collect();
    let with = crate::cli::validate(with)?;
    let b = run_stack(
        &with,
        &out.join("swap-every-250ms"),
        &StackOptions::default(),
    )?;
    let mut ms: Vec<f64> = b
        .counters
        .roles
        .swaps
        .iter()
        .map(|s| s.request_to_active_ms)
        .collect();
    ms.sort_by(f64::total_cmp);
    let pick = |q: f64| {
        ms.get(((ms.len() as f64 - 1.0) * q).round() as usize)
            .copied()
            .unwrap_or(f64::NAN)
    };
    Ok(SwapBench {
        swaps: ms.len(),
        request_to_active_ms: [pick(0.0), pick(0.5), pick(1.0)],
        loop_without: a.latency.loop_.summary(),
        loop_with: b.latency.loop_.summary(),
        miss_fraction_without: a.counters.deadline_miss_fraction,
        miss_fraction_with: b.counters.deadline_miss_fraction,
    })
}

fn hop<'a>(c: &'a StackCase, prefix: &str) -> Option<&'a Summary> {
    // The worst joint of per-joint hops, by p50.
    c.hops
        .iter()
        .filter(|h| h.hop == prefix || h.hop.starts_with(&format!("{prefix}[")))
        .max_by(|a, b| a.p50_us.total_cmp(&b.p50_us))
}

/// The printed table.
pub fn table(r: &BenchReport) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "\nFloors of this machine, measured in this run [µs]");
    s.push_str(&crate::latency::table(
        &r.floors
            .iter()
            .map(|f| f.summary.clone())
            .collect::<Vec<_>>(),
    ));
    let floor = |w: WakeMode| {
        r.floors
            .iter()
            .find(|f| f.name == format!("ipc one-way ({})", wake_name(w)))
    };
    let timer = r.floors.iter().find(|f| f.name.starts_with("timer"));
    let _ = writeln!(
        s,
        "\nStack (realtime) vs floors: hop p50 / IPC one-way p50 of the same wake mode; wake-up p99 / timer p99"
    );
    let _ = writeln!(
        s,
        "{:>6} {:>3} {:>8} {:>8} | {:>9} {:>9} {:>9} {:>9} | {:>8} {:>8} | {:>7} {:>7} {:>7} {:>7}",
        "Hz",
        "j",
        "wake",
        "miss %",
        "s→c p50",
        "c→s p50",
        "s→p p50",
        "loop p50",
        "loop p99",
        "wake p99",
        "s→c ×",
        "c→s ×",
        "s→p ×",
        "wake ×"
    );
    for c in &r.cases {
        let g = |p: &str| hop(c, p).cloned();
        let (sc, cs, sp, lp, wk) = (
            g("state_to_controller"),
            g("controller_to_supervisor"),
            g("supervisor_to_plant"),
            g("loop"),
            g("plant_wake_late"),
        );
        let f50 = floor(c.wake).map(|f| f.summary.p50_us).unwrap_or(f64::NAN);
        let t99 = timer.map(|f| f.summary.p99_us).unwrap_or(f64::NAN);
        let v = |h: &Option<Summary>, f: fn(&Summary) -> f64| h.as_ref().map(f).unwrap_or(f64::NAN);
        let _ = writeln!(
            s,
            "{:>6} {:>3} {:>8} {:>8.3} | {:>9.1} {:>9.1} {:>9.1} {:>9.1} | {:>8.1} {:>8.1} | {:>7.2} {:>7.2} {:>7.2} {:>7.2}",
            c.rate_hz,
            c.joints,
            wake_name(c.wake),
            100.0 * c.deadline_miss_fraction,
            v(&sc, |h| h.p50_us),
            v(&cs, |h| h.p50_us),
            v(&sp, |h| h.p50_us),
            v(&lp, |h| h.p50_us),
            v(&lp, |h| h.p99_us),
            v(&wk, |h| h.p99_us),
            v(&sc, |h| h.p50_us) / f50,
            v(&cs, |h| h.p50_us) / f50,
            v(&sp, |h| h.p50_us) / f50,
            v(&wk, |h| h.p99_us) / t99,
        );
    }
    for c in &r.comparisons {
        let _ = writeln!(
            s,
            "\nMisses vs floors at {} Hz, {} joints, blocking, {} interleaved rounds (miss floor = timer wake-ups later than period − the stack's loop p50 of the round)",
            c.rate_hz,
            c.joints,
            c.rounds.len()
        );
        let _ = writeln!(
            s,
            "{:>5} | {:>9} {:>9} {:>9} | {:>9} {:>7} | {:>9} {:>7} {:>6} {:>8} {:>8} | {:>10}",
            "round",
            "floor %",
            "timer p99",
            "timer max",
            "topo %",
            "topo ×",
            "stack %",
            "stack ×",
            "burst",
            "loop p50",
            "loop p99",
            "RMS e Δ %"
        );
        for (i, rd) in c.rounds.iter().enumerate() {
            let f = rd.timer.miss_floor_fraction;
            let (tm, tx) = rd
                .topology
                .as_ref()
                .map(|t| (100.0 * t.miss_fraction, c.verdict.topology_over_floor[i]))
                .unwrap_or((f64::NAN, f64::NAN));
            let (sm, sx, b, l50, l99, de) = rd
                .stack
                .as_ref()
                .map(|st| {
                    (
                        100.0 * st.miss_fraction,
                        c.verdict.stack_over_floor[i],
                        st.longest_burst,
                        st.loop_p50_us,
                        st.loop_p99_us,
                        100.0 * st.rms_vs_lockstep,
                    )
                })
                .unwrap_or((f64::NAN, f64::NAN, 0, f64::NAN, f64::NAN, f64::NAN));
            let _ = writeln!(
                s,
                "{:>5} | {:>9.3} {:>9.1} {:>9.1} | {:>9.3} {:>7.2} | {:>9.3} {:>7.2} {:>6} {:>8.1} {:>8.1} | {:>+10.2}",
                i + 1,
                100.0 * f,
                rd.timer.p99_us,
                rd.timer.max_us,
                tm,
                tx,
                sm,
                sx,
                b,
                l50,
                l99,
                de
            );
        }
        let v = &c.verdict;
        let _ = writeln!(
            s,
            "  medians: miss floor {:.3} %, topology {:.3} %, stack {:.3} % → {} (stack ≤ 2 × floor, or ≤ floor + 0.3 pt); rounds meeting it: {}/{}\n  longest burst in rounds whose timer stayed under 2 periods: {} ({} such rounds); longest burst the plant's own timer does not explain: {}; RMS e vs lockstep: median {:.2} %, worst {:.2} %",
            100.0 * v.miss_floor,
            100.0 * v.topology_miss,
            100.0 * v.stack_miss,
            if v.meets_bound { "meets the bound" } else { "MISSES the bound" },
            v.rounds_within_bound,
            c.rounds.len(),
            v.longest_burst_calm,
            v.calm_rounds,
            v.longest_burst_not_timer,
            100.0 * v.median_rms_vs_lockstep,
            100.0 * v.worst_rms_vs_lockstep
        );
        let mut causes: BTreeMap<&str, u64> = BTreeMap::new();
        for st in c.rounds.iter().filter_map(|r| r.stack.as_ref()) {
            for (k, n) in &st.miss_causes {
                *causes.entry(k).or_default() += n;
            }
        }
        let list: Vec<String> = causes
            .iter()
            .filter(|(_, n)| **n > 0)
            .map(|(k, n)| format!("{k} {n}"))
            .collect();
        let _ = writeln!(
            s,
            "  the stack's missed periods by cause (all rounds): {}",
            if list.is_empty() {
                "none".into()
            } else {
                list.join(", ")
            }
        );
    }
    let t = &r.throughput;
    let _ = writeln!(
        s,
        "\nLockstep, 2 joints, {} periods: stack {:.0} periods/s, in process {:.0} periods/s, three-hop IPC floor {:.0} periods/s",
        t.periods, t.stack_periods_per_s, t.simulate_periods_per_s, t.three_hop_floor_periods_per_s
    );
    if let Some(w) = &r.swap {
        let _ = writeln!(
            s,
            "\nHot swaps (1 kHz, 2 joints, blocking): {} swaps, request → new controller in charge min {:.1} / p50 {:.1} / max {:.1} ms",
            w.swaps, w.request_to_active_ms[0], w.request_to_active_ms[1], w.request_to_active_ms[2]
        );
        let _ = writeln!(
            s,
            "  loop p50 / p99 / p99.9 [µs]: without swaps {:.1} / {:.1} / {:.1}, with swaps {:.1} / {:.1} / {:.1}; misses {:.3} % vs {:.3} %",
            w.loop_without.p50_us,
            w.loop_without.p99_us,
            w.loop_without.p999_us,
            w.loop_with.p50_us,
            w.loop_with.p99_us,
            w.loop_with.p999_us,
            100.0 * w.miss_fraction_without,
            100.0 * w.miss_fraction_with
        );
    }
    s
}

/// Percentile-distribution plot: latency [µs, log] against percentile (as "nines").
fn plot(r: &BenchReport, path: &Path) -> anyhow::Result<()> {
    use plotters::prelude::*;
    let quantiles = [
        0.0, 0.5, 0.75, 0.9, 0.95, 0.99, 0.995, 0.999, 0.9995, 0.9999,
    ];
    let nines = |q: f64| -(1.0 - q).log10();
    let curve = |h: &Hop| -> Vec<(f64, f64)> {
        if h.hist.is_empty() {
            return Vec::new();
        }
        quantiles
            .iter()
            .map(|&q| {
                (
                    nines(q),
                    (h.hist.value_at_quantile(q) as f64 / 1000.0).max(0.1),
                )
            })
            .collect()
    };
    let mut series: Vec<(String, Vec<(f64, f64)>)> = r
        .floors
        .iter()
        .map(|f| (format!("floor: {}", f.name), curve(&f.hop)))
        .collect();
    if let Some(c) = r
        .cases
        .iter()
        .find(|c| c.rate_hz == 1000 && c.joints == 2 && c.wake == WakeMode::Blocking)
    {
        if let Some(l) = &c.latency {
            for h in [
                &l.wake_late,
                &l.state_to_controller[0],
                &l.controller_to_supervisor[0],
                &l.supervisor_to_plant,
                &l.loop_,
            ] {
                series.push((format!("stack 1 kHz blocking: {}", h.name), curve(h)));
            }
        }
    }
    let ymax = series
        .iter()
        .flat_map(|(_, v)| v.iter().map(|p| p.1))
        .fold(10.0, f64::max)
        * 2.0;
    let root = SVGBackend::new(path, (1100, 700)).into_drawing_area();
    root.fill(&WHITE)?;
    let mut chart = ChartBuilder::on(&root)
        .caption(
            "Latency by percentile (log scale) — stack hops and this machine's floors",
            ("sans-serif", 20),
        )
        .margin(15)
        .x_label_area_size(45)
        .y_label_area_size(60)
        .build_cartesian_2d(0.0f64..4.2, (0.1f64..ymax).log_scale())?;
    chart
        .configure_mesh()
        .x_desc("percentile")
        .y_desc("latency [µs]")
        .x_labels(5)
        .x_label_formatter(&|x| {
            let p = format!("{:.4}", 100.0 * (1.0 - 10f64.powf(-*x)));
            format!("{}%", p.trim_end_matches('0').trim_end_matches('.'))
        })
        .draw()?;
    for (i, (name, pts)) in series.iter().enumerate() {
        if pts.is_empty() {
            continue;
        }
        let color = Palette99::pick(i).to_rgba();
        chart
            .draw_series(LineSeries::new(pts.iter().copied(), color.stroke_width(2)))?
            .label(name.clone())
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2))
            });
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperLeft)
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .draw()?;
    root.present()?;
    Ok(())
}
