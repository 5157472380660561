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
//! It prints one table, writes `bench.json` and draws `bench.svg` and `bench.png` (latency against
//! percentile, log scale, one curve per hop and floor).
#![forbid(unsafe_code)]

pub mod budget;
pub mod compare;
pub mod doctor;
pub mod floors;
pub mod matrix;
pub mod model_step;
pub mod observe;
pub mod plot;
pub mod report;
pub mod timeouts;
pub mod topology;
pub mod wake_floor;

use floors::*;
pub use floors::{builtin_timer, pong};
use matrix::*;
use plot::*;
pub use report::{
    rates_held, table, BenchReport, Floor, RatesHeld, StackCase, SwapBench, SwapRun, SwapTiming,
    Throughput,
};

use anyhow::{bail, Context};
use edrm_config::config::{ClockMode, LawKind, Placement, RunConfig, Scenario, WakeMode};
use edrm_os::clock::{now_ns, sleep_until_ns};
use iceoryx2::prelude::PortFactory as _;
use ipc_types::services::{self, IpcError, PingPong};
use ipc_types::wait::Waiter;
use runtime::latency::{Hop, Summary};
use runtime::stack::run::{run_stack, StackOptions};
use runtime::trace::to_json;
use serde::Serialize;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};
use wire::messages::JointState;

/// Flags of `supervisor bench`.
#[derive(Debug, Clone, clap::Args)]
pub struct BenchArgs {
    /// A short preset (about 3 minutes): 1 and 10 kHz with 2 joints blocking against
    /// the floors in interleaved rounds (5 rounds of 4 s at 1 kHz, 1 round of 3 s at
    /// 10 kHz); 4 and 8 joints, spin and poll at 1 kHz once, 3 s each.
    #[arg(long)]
    pub quick: bool,
    /// Only measure what watching a run costs its loop: the same run (1 kHz, or
    /// `--observe-rate`) plain, recorded (`--record`), watched by 20 `top` viewers
    /// coming and going (over the run's watch socket, and over its telemetry service:
    /// `top --via-service`), asked by 50 `status` clients at once a third into the run
    /// (misses around that burst, watchdog periods), by a `status` process every 50 ms,
    /// by one `status --every 0.05`, and beside a process start every 50 ms that asks
    /// nothing (`supervisor --version`: what a process start alone costs); alternated
    /// over `--rounds` (default 3) of `--duration` s (default 10); prints a table and
    /// writes OUT/bench-observe.json.
    #[arg(long)]
    pub observe: bool,
    /// The rate of `--observe`'s runs [Hz].
    #[arg(long, value_name = "HZ", default_value_t = 1000, requires = "observe")]
    pub observe_rate: u32,
    /// Only the swap section: the 1 kHz, 2-joint run with a swap every 500 ms (same-law
    /// and cross-law in turn, from warm spares) alternated with the plain run, over
    /// `--rounds` (default 3) of `--duration` s (default 16: 31 swaps); prints a table
    /// and writes OUT/bench-swaps.json.
    #[arg(long, conflicts_with_all = ["observe", "quick"])]
    pub swaps: bool,
    /// Only the model's step in process: one 1-kHz period (10 RK4 sub-steps) of the
    /// paper's planar arm and of the example UR5 and Panda, and of `--config`'s arm and
    /// motors where given, each the median of 9 batches of 2 000 periods (`--quick`: 5
    /// of 500); prints a line each and writes OUT/bench-model-step.json.
    #[arg(long, conflicts_with_all = ["observe", "swaps"])]
    pub model_step: bool,
    /// The swap section with your own controller: joint 1 runs EXE (a controller
    /// executable written with an SDK, so the run keeps warm spares of it) in every run,
    /// and joint 0 swaps to EXE's law and back to pbvc1 every 500 ms (issue 38).
    #[arg(long, value_name = "EXE")]
    pub swap_exec: Option<PathBuf>,
    /// With `--swap-exec`: no joint runs EXE; the run keeps a warm spare of it as
    /// `failover.spares_exec` (what `supervisor swap --exec EXE --prepare` gives a
    /// running stack), so each swap to EXE takes a spare no joint's executable made.
    #[arg(long, requires = "swap_exec")]
    pub swap_exec_spares_only: bool,
    /// Interleaved rounds (timer floor, topology floor, stack) per rate (default 5; with
    /// `--quick` 5 at 1 kHz and 1 at the other rates), and of the swap section (default
    /// 3, `--quick` 1).
    #[arg(long)]
    pub rounds: Option<usize>,
    /// Rounds of the swap section alone, each a plain run and a run with swaps
    /// (default: `--rounds`, else 3; `--quick` 1).
    #[arg(long)]
    pub swap_rounds: Option<usize>,
    /// Length of each realtime stack run [s] (default 10, `--quick` 3); given, also of
    /// the swap section's runs (at least 3 s; default 16).
    #[arg(long)]
    pub duration: Option<f64>,
    /// Where the stack's (and the floors') processes run: `one-core` or `os` (see
    /// `supervisor run --help`).
    #[arg(long, value_enum, default_value_t = Placement::Auto)]
    pub placement: Placement,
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
    /// The stack's scheduling class, as `run --scheduler` takes it: `auto` (SCHED_FIFO
    /// 50 where permitted, for the cases that suit it), `fifo` or `normal` (SCHED_OTHER
    /// only: the figures of a user without root or CAP_SYS_NICE). The floors are
    /// measured in the class the blocking cases run in.
    #[arg(long, value_enum, default_value_t = edrm_config::config::defaults::SCHEDULER)]
    pub scheduler: edrm_config::config::Scheduler,
    /// How deep the cores may sleep, as `run --idle-states` takes it: `auto` (`shallow`
    /// where permitted), `shallow` or `os` (the figures of a machine left as it is).
    /// The bench holds the same request while it measures the floors.
    #[arg(long, value_enum, default_value_t = edrm_config::config::defaults::IDLE_STATES)]
    pub idle_states: edrm_config::config::IdleStates,
    /// SCHED_FIFO priority for the stack, the floors and cyclictest (asks for
    /// SCHED_FIFO: needs root or CAP_SYS_NICE).
    #[arg(long)]
    pub rt_priority: Option<u8>,
    /// Directory for bench.json, bench.svg and bench.png, and each run's files.
    #[arg(long, default_value = "out/bench")]
    pub out: PathBuf,
    /// A stack file for every stack case: its arm, motors, laws, gains, limits and
    /// failover (the bench sets rate, joint count — more joints repeat the file's last
    /// one; an arm from a URDF keeps its own joints —, wake mode, duration and sub-steps
    /// per case; its scripted swaps are left out, the bench runs its own swap case).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Override one field of the stack file (of the default run without `--config`):
    /// `PATH=VALUE` (repeatable).
    #[arg(long = "set", value_name = "PATH=VALUE")]
    pub sets: Vec<String>,
    /// The stack file's configuration, read once by [`run`].
    #[arg(skip)]
    pub base: Option<RunConfig>,
}

/// The flags every bench variant takes are within their ranges (before anything runs).
fn check_counts(args: &BenchArgs) -> anyhow::Result<()> {
    if let Some(d) = args.duration {
        if !(d.is_finite() && d > 0.0 && d <= 3600.0) {
            bail!("--duration {d} is invalid: give more than 0 and at most 3600 s per run");
        }
    }
    for (flag, rounds) in [
        ("--rounds", args.rounds),
        ("--swap-rounds", args.swap_rounds),
    ] {
        if let Some(r) = rounds {
            if !(1..=100).contains(&r) {
                bail!("{flag} {r} is invalid: give 1 to 100 rounds");
            }
        }
    }
    if let Some(n) = args.ipc_samples {
        if !(1..=10_000_000).contains(&n) {
            bail!("--ipc-samples {n} is invalid: give 1 to 10000000 round trips");
        }
    }
    if args.rates.is_empty() || args.joints.is_empty() || args.wakes.is_empty() {
        bail!("--rates, --joints and --wakes each need at least one value");
    }
    Ok(())
}

/// Fails with [`runtime::stack::Interrupted`] once SIGINT or SIGTERM arrived: the bench
/// stops between (and inside) its measurements, its children ended.
pub(crate) fn interrupted() -> anyhow::Result<()> {
    if edrm_os::signals::termination_requested() {
        return Err(runtime::stack::Interrupted(format!(
            "bench interrupted by signal {}",
            edrm_os::signals::signal()
        ))
        .into());
    }
    Ok(())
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

fn base_id() -> String {
    format!("bench-{}", std::process::id())
}

/// `bench --observe`: only the cost of watching a run (see [`observe`]).
pub fn observe_only(args: &BenchArgs) -> anyhow::Result<observe::ObserveReport> {
    check_counts(args)?;
    let duration = args.duration.unwrap_or(10.0);
    let _claim = runtime::outdir::claim(&args.out, "bench --observe")?;
    observe::run(args, &args.out, duration, args.rounds.unwrap_or(3))
}

impl BenchArgs {
    /// Rounds of the swap section: `--swap-rounds`, else `--rounds`, else 1 with
    /// `--quick` (which `--swaps` excludes) and [`matrix::SWAP_ROUNDS`] without.
    fn swap_section_rounds(&self) -> usize {
        self.swap_rounds
            .or(self.rounds)
            .unwrap_or(if self.quick { 1 } else { matrix::SWAP_ROUNDS })
    }
}

/// `bench --model-step`: only the model's step in process ([`model_step::measure`]).
pub fn model_step_only(args: &BenchArgs) -> anyhow::Result<Vec<model_step::ModelStep>> {
    let args = &with_base(args)?;
    let _claim = runtime::outdir::claim(&args.out, "bench --model-step")?;
    let steps = model_step::measure(args.quick, args.config.as_deref().zip(args.base.as_ref()))?;
    std::fs::write(args.out.join("bench-model-step.json"), to_json(&steps))?;
    edrm_os::tell_raw!("{}", model_step::lines(&steps));
    edrm_os::tell!("wrote {}/bench-model-step.json", args.out.display());
    Ok(steps)
}

/// `bench --swaps`: only the swap section (see [`matrix::swap_bench`]).
pub fn swaps_only(args: &BenchArgs) -> anyhow::Result<SwapBench> {
    let args = &with_base(args)?;
    let duration = args.duration.unwrap_or(16.0);
    let _claim = runtime::outdir::claim(&args.out, "bench --swaps")?;
    let rounds = args.swap_section_rounds();
    let w = isolated(|| swap_bench(&base_id(), &args.out, duration, rounds, args))?;
    std::fs::write(args.out.join("bench-swaps.json"), to_json(&w))?;
    let mut s = String::new();
    report::swap_table(&mut s, &w);
    edrm_os::tell_raw!("{s}");
    edrm_os::tell!("wrote {}/bench-swaps.json", args.out.display());
    Ok(w)
}

/// Runs the benchmark; returns the report (also printed and written).
pub fn run(args: &BenchArgs) -> anyhow::Result<BenchReport> {
    let args = &with_base(args)?;
    let duration = args.duration.unwrap_or(if args.quick { 3.0 } else { 10.0 });
    if args.observe {
        anyhow::bail!("--observe runs through `observe_only`");
    }
    let cases = runnable_cases(args, duration)?;
    let _claim = runtime::outdir::claim(&args.out, "bench")?;
    let id = base_id();
    let (chain, _idle) = chain_as_run(args)?;
    let (source, floors) = measure_floors(args, &cases, &id, duration, chain)?;
    let (results, comparisons) = measure_stacks(args, &cases, &id, duration)?;
    interrupted()?;
    edrm_os::say!("bench: lockstep throughput, 2 joints; the model's step in process");
    let mut throughput = isolated(|| {
        lockstep_throughput(&id, &args.out, &floors, if args.quick { 5.0 } else { 15.0 })
    })?;
    throughput.model_steps =
        model_step::measure(args.quick, args.config.as_deref().zip(args.base.as_ref()))?;
    interrupted()?;
    // A swap every 500 ms wants a few seconds: 16 s (31 swaps) by default, `--quick`'s
    // or an explicit `--duration` (at least 3 s) otherwise; `--rounds` if given.
    let swap_s = match (args.quick, args.duration) {
        (false, None) => 16.0,
        _ => duration.max(3.0),
    };
    edrm_os::say!("bench: hot swaps every 500 ms vs none, 1 kHz, {swap_s} s each, alternated");
    let rounds = args.swap_section_rounds();
    let swap = Some(isolated(|| {
        swap_bench(&id, &args.out, swap_s, rounds, args)
    })?);
    interrupted()?;
    let report = BenchReport {
        timer_floor_source: source,
        floors,
        rates_held: rates_held(&comparisons),
        comparisons,
        cases: results,
        throughput,
        swap,
    };
    write_report(&report, &args.out)?;
    Ok(report)
}

/// Where and how the floors are measured: where and in the class the blocking cases
/// run (as `run` resolves them here: a floor in the normal class beside a stack under
/// SCHED_FIFO would flatter the stack's ratios), and with the cores held from halting
/// as the stack's runs hold them (each run holds its own request too; a floor measured
/// on halting cores would flatter them). The request is held while the value lives.
fn chain_as_run(args: &BenchArgs) -> anyhow::Result<(Chain, Option<edrm_os::idle::ShallowIdle>)> {
    let mut chain_cfg = stack_config("chain", 1000, 2, WakeMode::Blocking, 1.0, args);
    edrm_os::rt::resolve_scheduler(&mut chain_cfg);
    edrm_os::idle::resolve(&mut chain_cfg);
    let idle = edrm_os::idle::hold_for(&chain_cfg)?;
    // A realtime configuration (`stack_config`): the words are never empty.
    edrm_os::detail!("bench: {}", edrm_os::idle::words(&chain_cfg));
    let chain = Chain {
        core: edrm_os::rt::core_of(&chain_cfg, edrm_os::rt::Role::Plant),
        fifo: chain_cfg.rt.fifo_priority,
    };
    Ok((chain, idle))
}

/// `bench.json`, `bench.svg` and, with two rates or more, `bench-rates.svg` written
/// into `out`; the table printed.
fn write_report(report: &BenchReport, out: &std::path::Path) -> anyhow::Result<()> {
    std::fs::write(out.join("bench.json"), to_json(report))?;
    plot(report, &out.join("bench.svg"))?;
    let rates_drawn = plot_rates(report, &out.join("bench-rates.svg"))?;
    edrm_os::tell_raw!("{}", table(report));
    edrm_os::tell!(
        "wrote {0}/bench.json and {0}/bench.svg (and .png){1}",
        out.display(),
        if rates_drawn {
            format!(
                " and {}/bench-rates.svg and .png (misses against rate)",
                out.display()
            )
        } else {
            String::new()
        }
    );
    Ok(())
}

/// The arguments with `--config FILE` (and its `--set`s) read and validated as the
/// base configuration of every case.
fn with_base(args: &BenchArgs) -> anyhow::Result<BenchArgs> {
    let mut args = args.clone();
    check_counts(&args)?;
    // `--set` without a stack file sets the default run's fields (it was ignored).
    if args.config.is_none() && args.sets.is_empty() {
        return Ok(args);
    }
    let mut base = runtime::stackfile::load(
        args.config.as_deref(),
        "the default run",
        &args.sets,
        runtime::stackfile::Base::default(),
    )?;
    // The URDF as validation found it (absolute: the cases run from anywhere).
    base.arm.urdf = flags::validate(base.clone())?.arm.urdf.clone();
    if base.arm.urdf.is_some()
        && !args.model_step
        && args.joints.iter().any(|&j| j != base.joints.len())
    {
        let origin = args
            .config
            .as_deref()
            .map_or("the default run".into(), |p| p.display().to_string());
        edrm_os::tell!(
            "bench: the arm of {origin} (arm.urdf) has {} joints: every stack case runs {0}, whatever --joints says",
            base.joints.len()
        );
    }
    args.base = Some(base);
    Ok(args)
}

/// The cases to measure, each validated before anything is measured; a busy-polling
/// case needs a core per process — on a machine without them it measures only the
/// scheduler's turns (the run refuses it) —, so it is left out, and said.
fn runnable_cases(args: &BenchArgs, duration: f64) -> anyhow::Result<Vec<(u32, usize, WakeMode)>> {
    let mut cases = cases(args);
    let cpus = edrm_os::rt::usable_cores();
    cases.retain(|&(rate, joints, wake)| {
        let cfg = stack_config("bench-check", rate, joints, wake, duration, args);
        let runs = edrm_os::rt::check_poll_cores(&cfg, cpus)
            .map_err(|e| e.to_string())
            .and_then(|()| edrm_config::config::fifo_spinners(&cfg).map_err(|e| e.to_string()));
        match runs {
            Ok(()) => true,
            Err(e) => {
                eprintln!(
                    "bench: the case {rate} Hz, {joints} joints, {} is left out: {e}",
                    format!("{wake:?}").to_lowercase()
                );
                false
            }
        }
    });
    // Every case's configuration is checked before anything is measured.
    for &(rate, joints, wake) in &cases {
        flags::validate(stack_config(
            "bench-check",
            rate,
            joints,
            wake,
            duration,
            args,
        ))
        .with_context(|| {
            format!(
                "bench case {rate} Hz, {joints} joints, {} wake-ups",
                wake_name(wake)
            )
        })?;
    }
    Ok(cases)
}

/// Where the blocking stack cases' chain runs: its core (if pinned) and its SCHED_FIFO
/// priority (if under it).
#[derive(Debug, Clone, Copy)]
struct Chain {
    core: Option<usize>,
    fifo: Option<u8>,
}

/// The machine's floors: the IPC round trip at each case's rate and wake mode (both
/// ends on the chain's core, at its priority), the timer's wake-up lateness, and each
/// wait primitive's timeout overshoot. Returns the timer floor's source and the floors.
fn measure_floors(
    args: &BenchArgs,
    cases: &[(u32, usize, WakeMode)],
    id: &str,
    duration: f64,
    chain: Chain,
) -> anyhow::Result<(String, Vec<Floor>)> {
    let samples = args
        .ipc_samples
        .unwrap_or(if args.quick { 3000 } else { 10000 });
    let mut floors = ipc_floors(args, cases, id, samples, chain)?;
    edrm_os::say!("bench: wake floor ({samples} futex round trips between two processes)");
    interrupted()?;
    floors.extend(wake_floor::measure(samples, chain.core, chain.fifo).map(Floor::of));
    edrm_os::say!("bench: timer floor at 1 kHz for {duration} s");
    interrupted()?;
    let (source, hop) = timer_floor(1_000_000, duration, chain.fifo, chain.core)?;
    interrupted()?;
    floors.push(Floor {
        name: format!("timer wake-up lateness ({source})"),
        summary: hop.summary(),
        hop,
    });
    if source == "cyclictest" {
        floors.push(Floor::of(builtin_timer(
            1_000_000, duration, chain.fifo, chain.core,
        )));
    }
    edrm_os::say!(
        "bench: timeout overshoot of each wait primitive ({} µs timeouts)",
        timeouts::TIMEOUT_NS / 1000
    );
    let waits = if args.quick { 100 } else { 300 };
    let overshoots = isolated(|| {
        like_the_plant(chain.core);
        timeouts::measure(&format!("{id}-to"), waits)
    })?;
    floors.extend(overshoots.into_iter().map(Floor::of));
    Ok((source, floors))
}

/// The IPC floor as the stack runs: for each wake mode of `cases` (blocking always)
/// and each rate a stack case runs at, `samples` round trips with both ends on the core
/// the stack's chain runs on (when placed on one) and at its priority.
fn ipc_floors(
    args: &BenchArgs,
    cases: &[(u32, usize, WakeMode)],
    id: &str,
    samples: u64,
    chain: Chain,
) -> anyhow::Result<Vec<Floor>> {
    let mut wakes: Vec<WakeMode> = cases.iter().map(|c| c.2).collect();
    wakes.sort_by_key(|w| wake_name(*w));
    wakes.dedup();
    if !wakes.contains(&WakeMode::Blocking) {
        wakes.push(WakeMode::Blocking);
    }
    let mut rates: Vec<u32> = cases.iter().map(|c| c.0).collect();
    rates.sort_unstable();
    rates.dedup();
    let mut floors = Vec::new();
    for (k, &w) in wakes.iter().enumerate() {
        for &rate in &rates {
            edrm_os::say!(
                "bench: IPC floor, {} ({samples} round trips at {rate} Hz)",
                wake_name(w)
            );
            interrupted()?;
            let period = 1_000_000_000 / rate as u64;
            let run = format!("{id}-ipc{k}-{rate}");
            let hop = isolated(|| {
                like_the_plant_at(chain.core, chain.fifo);
                ipc_floor(&run, w, args, samples, period, chain.core)
            })?;
            floors.push(Floor::of(hop));
        }
    }
    Ok(floors)
}

/// One blocking case (`rate` Hz, `joints`) against its floors in alternated rounds.
fn compare_case(
    args: &BenchArgs,
    (rate, joints): (u32, usize),
    run_id: &str,
    duration: f64,
) -> anyhow::Result<compare::Comparison> {
    let rounds = args
        .rounds
        .unwrap_or(if args.quick && rate != 1000 { 1 } else { 5 });
    let d = if args.quick && rate == 1000 {
        args.duration.unwrap_or(4.0)
    } else {
        duration
    };
    let cfg = flags::validate(stack_config(
        run_id,
        rate,
        joints,
        WakeMode::Blocking,
        d,
        args,
    ))?;
    let dir = args.out.join(format!("floors-{rate}hz"));
    compare::run(&cfg, rounds, cfg.rt.fifo_priority, &dir)
}

/// Every stack case: the blocking cases (any number of joints: 8 at 5 kHz is one of
/// issue 37's bounds) against their floors in alternated rounds (`compare`), the others
/// once; a run that fails counts as all periods missed.
fn measure_stacks(
    args: &BenchArgs,
    cases: &[(u32, usize, WakeMode)],
    id: &str,
    duration: f64,
) -> anyhow::Result<(Vec<StackCase>, Vec<compare::Comparison>)> {
    interrupted()?;
    let mut results = Vec::new();
    let mut comparisons = Vec::new();
    for (k, &(rate, joints, wake)) in cases.iter().enumerate() {
        interrupted()?;
        if wake == WakeMode::Blocking {
            let c = compare_case(args, (rate, joints), &format!("{id}-c{k}"), duration)?;
            if let Some(mut sc) = c.last_stack.clone() {
                sc.deadline_miss_fraction = c.verdict.stack_miss;
                results.push(sc);
            }
            comparisons.push(c);
            continue;
        }
        edrm_os::say!(
            "bench: stack at {rate} Hz, {joints} joints, {} wake-ups, {duration} s",
            wake_name(wake)
        );
        let cfg = flags::validate(stack_config(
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
                if edrm_os::signals::termination_requested() {
                    return Err(e);
                }
                edrm_os::alarm!("bench: that run failed ({e:#}); recorded as 100 % misses");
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

    Ok((results, comparisons))
}
