//! `supervisor`: runs the edrm stack. See `supervisor --help`.

#![forbid(unsafe_code)]

use clap::{CommandFactory, FromArgMatches, Parser, Subcommand};
use flags::RunArgs;
use std::process::ExitCode;

#[global_allocator]
static ALLOC: edrm_os::alloc::CountingAlloc = edrm_os::alloc::CountingAlloc;

/// The edrm stack: passivity-based voltage control of an electrically driven two-link
/// arm (Chenarani & Fateh), run in process or as a real multi-process loop.
#[derive(Debug, Parser)]
#[command(version, about)]
struct Cli {
    /// Quiet: only warnings, faults and errors on stderr (the closing line still goes to
    /// stdout; every event is still in OUT/events.log). For every process of the stack.
    #[arg(short, long, global = true, conflicts_with = "verbose")]
    quiet: bool,
    /// Verbose: also the detail (each process started, each process's own summary).
    #[arg(short, long, global = true)]
    verbose: bool,
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Run plant and laws in this one process, deterministically, faster than real time.
    /// Writes OUT/trace.csv, OUT/metrics.json and OUT/config.json.
    Simulate {
        #[command(flatten)]
        run: RunArgs,
        /// Run the paper's cases (Tables 4 and 6, and law (45) vs the PBVC laws under a
        /// chirp) and print them beside the paper's figures; writes OUT/<case>/ and
        /// OUT/paper.json. The scenario, law and disturbance flags are then set per case.
        #[arg(long)]
        paper: bool,
    },
    /// Run the full multi-process stack: the plant, one controller process per joint (one
    /// for law (45)), and this supervisor in the command path, over iceoryx2. Writes
    /// OUT/trace.csv, metrics.json, config.json, counters.json, processes.json and one
    /// log per child.
    Run {
        #[command(flatten)]
        run: RunArgs,
        #[command(flatten)]
        stack: flags::StackArgs,
    },
    /// Draw a finished run's figures from its files into DIR/figures/ (SVG and PNG): joint angles
    /// against the reference, errors, inputs with the limit, currents, the disturbance,
    /// and for realtime runs latency by hop and the deadline misses over time.
    Plot {
        /// The run's output directory (its --out)
        dir: std::path::PathBuf,
    },
    /// Show the effective configuration (the defaults, `--config FILE`, `--set` and the
    /// flags) as a stack file: `supervisor config --print --config examples/tracking.toml`.
    Config {
        #[command(flatten)]
        run: RunArgs,
        #[command(flatten)]
        stack: flags::StackArgs,
        /// Print it as TOML (the only action so far)
        #[arg(long)]
        print: bool,
    },
    /// Measure the stack's latency beside this machine's floors (raw iceoryx2 ping-pong,
    /// timer wake-up), for several rates, joint counts and wake modes; prints a table and
    /// writes OUT/bench.json and OUT/bench.svg.
    Bench(bench::BenchArgs),
    /// Each law's latency budget: RMS tracking error against an emulated delay from
    /// each state to its command's action (0 up to 1000 periods) and against jitter,
    /// for laws (24), (33) and (45) on the paper's tracking run with the chirp, in
    /// process; the delays that double the error and that break the loop down (10×, or
    /// diverged), found by bisection. Prints a table, writes OUT/budget.json and draws
    /// OUT/budget.svg.
    Budget(bench::budget::BudgetArgs),
    /// Read this box and say what it costs the stack, per item (kernel preemption,
    /// cpuidle, frequency governor, isolated CPUs, RT throttling, RTPRIO and MEMLOCK
    /// limits, the cgroup cpu controller, /dev/shm, tracing tools, CPUs and steal
    /// time), with the command that changes it; then a 5-s timer measurement and the
    /// highest rate the box holds at a stated miss fraction. `--json` for scripts.
    /// Never changes the machine; exits 0 however the box is.
    Doctor(bench::doctor::DoctorArgs),
    /// The chaos run: the stack in realtime (a standby per joint, restarts, a
    /// recording) with faults at seeded random moments — kill -9 and SIGSTOP/SIGCONT of
    /// the controllers in charge and of the standbys, swaps (same-law, cross-law, hostile
    /// gains, a non-executable), a rogue process publishing forged commands, a CPU hog
    /// beside the chain, plant stalls — then its invariants checked from the run's own
    /// recording and files: voltages within the limit, every period's input accounted
    /// for, every fault declared, swaps within their bump bound, a trace row per period,
    /// nothing left behind. Prints the table of faults and invariants, writes
    /// OUT/soak.json; exit status 1 if an invariant broke.
    Soak(soak::SoakArgs),
    /// (internal) The soak's CPU hog: spins on the chain's core for --ms.
    #[command(hide = true)]
    SoakHog {
        #[arg(long)]
        ms: u64,
    },
    /// (internal) The soak's rogue: forged commands for a joint of a run for --ms.
    #[command(hide = true)]
    SoakRogue {
        #[arg(long)]
        run_id: String,
        #[arg(long)]
        joint: u32,
        #[arg(long)]
        ms: u64,
    },
    /// Replace a joint's controller in a running stack: the new process starts in shadow,
    /// takes over bumplessly at a period boundary once warm, and the old one is retired.
    /// Returns when done, or fails leaving the old controller in charge.
    Swap(client::SwapArgs),
    /// Show a running stack as a table: who controls each joint (law, role, pid, uptime,
    /// answers, late answers), misses, rejections, clamps, the last swap.
    Status {
        /// The running stack (see `supervisor list`)
        #[arg(long, required_unless_present = "zenoh")]
        run_id: Option<String>,
        /// A stack on another host, through its zenoh bridge: HOST/RUN (see
        /// `supervisor list --zenoh`)
        #[arg(long, value_name = "HOST/RUN", conflicts_with = "run_id")]
        zenoh: Option<String>,
        #[command(flatten)]
        client: flags::ZenohClient,
        /// Print the supervisor's JSON instead, for scripts
        #[arg(long)]
        json: bool,
        /// Ask again every SECONDS from the same connection, until the run ends or
        /// Ctrl-C (`--json`: one line each): watching costs the run one client, where a
        /// `status` process a time costs a process start and a connection each
        #[arg(long, value_name = "SECONDS", conflicts_with = "zenoh", value_parser = parse_every)]
        every: Option<f64>,
        /// (for `bench --observe`) Ask over the control service even where the run's
        /// status socket answers, as every `status` did before the socket
        #[arg(long, hide = true)]
        via_service: bool,
    },
    /// List the stacks running on this machine: run id, mode, rate, joints, laws, uptime
    /// (`--zenoh`: the stacks whose zenoh bridges answer, with their hosts).
    List {
        /// Ask on zenoh instead of this machine
        #[arg(long)]
        zenoh: bool,
        #[command(flatten)]
        client: flags::ZenohClient,
    },
    /// Record a stack on another host from its zenoh bridge into FILE.mcap (the
    /// recording's format): telemetry, events, roster and the decimated states, until its
    /// telemetry stops, --duration passes or Ctrl-C.
    Record {
        /// The stack: HOST/RUN
        #[arg(long, value_name = "HOST/RUN")]
        zenoh: String,
        /// The recording to write
        out: std::path::PathBuf,
        /// Stop after this many seconds
        #[arg(long)]
        duration: Option<f64>,
        #[command(flatten)]
        client: flags::ZenohClient,
    },
    /// (internal) The zenoh bridge of a run, started by `run --zenoh`.
    #[command(hide = true)]
    Bridge(flags::BridgeArgs),
    /// Watch a running stack live in the terminal: latency per hop (the last second and
    /// since the start, p99 sparklines), misses, who drives each joint, the last swap,
    /// events as they happen. Any number of viewers may open and close it while the
    /// loop runs; `q` quits. `--once` prints one frame and leaves.
    Top {
        #[command(flatten)]
        view: top::TopArgs,
        /// A stack on another host, through its zenoh bridge: HOST/RUN
        #[arg(long, value_name = "HOST/RUN", conflicts_with = "run_id")]
        zenoh: Option<String>,
        #[command(flatten)]
        client: flags::ZenohClient,
    },
    /// Replay a recording (`run --record FILE.mcap`) against a controller: the recorded
    /// states of one joint are fed to a candidate process in lockstep and its commands
    /// compared with the recorded ones (largest and RMS difference, first divergence,
    /// OUT/replay.svg). The same law and gains give 0.
    Replay(replay::ReplayArgs),
    /// (internal) The echo side of the benchmark's IPC floor.
    #[command(hide = true)]
    BenchPong {
        #[arg(long)]
        run_id: String,
        #[arg(long, value_enum)]
        wake: edrm_config::config::WakeMode,
        #[arg(long, default_value_t = 50)]
        spin_budget_us: u32,
        #[arg(long)]
        cpu: Option<usize>,
    },
    /// (internal) The bench's timer floor alone, for scripted A/B runs: sleeps to
    /// absolute deadlines like the plant (no skipped periods) and prints one JSON line.
    #[command(hide = true)]
    BenchTimer {
        #[arg(long, default_value_t = 1000)]
        rate_hz: u32,
        #[arg(long, default_value_t = 10.0)]
        seconds: f64,
        /// Core to run on (default: the stack's chain core)
        #[arg(long)]
        cpu: Option<usize>,
        /// Count wake-ups later than this [µs] (a perfect loop of median
        /// `period − threshold` would miss them)
        #[arg(long, default_value_t = 900.0)]
        threshold_us: f64,
    },
    /// (internal) A process of the benchmark's topology floor.
    #[command(hide = true)]
    BenchTopo {
        #[arg(long)]
        config: std::path::PathBuf,
        #[arg(long, value_enum)]
        role: bench::topology::TopoRole,
        #[arg(long, default_value_t = 0)]
        joint: usize,
    },
}

fn main() -> ExitCode {
    // A driver that starts this process may ask it to end with the driver (the soak).
    edrm_os::signals::honour_end_with_parent();
    let matches = Cli::command().get_matches();
    let cli = Cli::from_arg_matches(&matches).unwrap_or_else(|e| e.exit());
    let level = match (cli.quiet, cli.verbose) {
        (true, _) => Some("quiet"),
        (_, true) => Some("verbose"),
        _ => None,
    };
    if let Some(level) = level {
        // Before any thread or child exists: the children inherit it.
        std::env::set_var(edrm_os::log::LEVEL_ENV, level);
    }
    edrm_os::log::init();
    let given = matches
        .subcommand()
        .map(|(_, m)| flags::Given::from_matches(m))
        .unwrap_or_default();
    match run(cli, &given) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) if e.downcast_ref::<supervisor::commands::Faulted>().is_some() => {
            edrm_os::alarm!("supervisor: {e:#}");
            ExitCode::from(runtime::verdict::RunEnding::CompletedWithFaults.exit_code())
        }
        Err(e)
            if e.downcast_ref::<supervisor::commands::ToleranceExceeded>()
                .is_some()
                || e.downcast_ref::<soak::InvariantsBroken>().is_some() =>
        {
            edrm_os::alarm!("supervisor: {e:#}");
            ExitCode::from(1)
        }
        Err(e)
            if e.downcast_ref::<runtime::stack::run::Interrupted>()
                .is_some() =>
        {
            edrm_os::alarm!("supervisor: {e:#}");
            ExitCode::from(130)
        }
        Err(e) => {
            edrm_os::alarm!("supervisor: error: {e:#}");
            ExitCode::from(2)
        }
    }
}

/// `doctor`: the machine's findings, as a table or JSON.
fn doctor(args: &bench::doctor::DoctorArgs) -> anyhow::Result<()> {
    bench::doctor::check(args)?;
    let d = bench::doctor::diagnose(args);
    if args.json {
        edrm_os::tell_raw!("{}", runtime::trace::to_json(&d));
    } else {
        edrm_os::tell_raw!("{}", bench::doctor::table(&d, args));
    }
    Ok(())
}

/// `bench`: the section its flags ask for (`--observe`, `--swaps`, `--model-step`),
/// else the whole benchmark.
fn bench_sections(args: &bench::BenchArgs) -> anyhow::Result<()> {
    if args.observe {
        bench::observe_only(args).map(|_| ())
    } else if args.swaps {
        bench::swaps_only(args).map(|_| ())
    } else if args.model_step {
        bench::model_step_only(args).map(|_| ())
    } else {
        bench::run(args).map(|_| ())
    }
}

fn run(cli: Cli, given: &flags::Given) -> anyhow::Result<()> {
    match cli.command {
        Command::Simulate { run, paper } => supervisor::commands::simulate(&run, paper, given),
        Command::Run { run, stack } => supervisor::commands::run(&run, &stack, given),
        Command::Plot { dir } => supervisor::commands::plot(&dir),
        Command::Config { run, stack, print } => {
            if !print {
                anyhow::bail!("say what to do: `supervisor config --print [--config FILE]`");
            }
            supervisor::commands::print_config(&run, &stack, given)
        }
        c @ (Command::Swap(_)
        | Command::Status { .. }
        | Command::List { .. }
        | Command::Record { .. }) => {
            // Clients of a running stack: off its chain's core, at a lower priority, so
            // that many of them at once never take the CPU from the loop (top does the
            // same).
            edrm_os::rt::as_viewer();
            client(c)
        }
        Command::Top {
            view,
            zenoh,
            client,
        } => {
            edrm_os::signals::install();
            supervisor::commands::top(&view, zenoh.as_deref(), &client)
        }
        Command::Replay(args) => {
            edrm_os::signals::install();
            supervisor::commands::replay(&args)
        }
        Command::Doctor(args) => doctor(&args),
        Command::Soak(args) => {
            edrm_os::signals::install();
            soak::soak(&args).map(|_| ())
        }
        Command::Budget(args) => bench::budget::budget_command(&args).map(|_| ()),
        Command::Bench(args) => {
            edrm_os::signals::install();
            bench_sections(&args)
        }
        c => internal(c),
    }
}

/// `status --every`: a positive number of seconds, at least 1 ms.
fn parse_every(s: &str) -> Result<f64, String> {
    let v: f64 = s
        .parse()
        .map_err(|_| format!("{s:?} is not a number of seconds"))?;
    if v.is_finite() && v >= 0.001 {
        Ok(v)
    } else {
        Err(format!("{s}: give a number of seconds of at least 0.001"))
    }
}

/// The clients of a running stack: swap, status, list, record.
fn client(command: Command) -> anyhow::Result<()> {
    match command {
        Command::Swap(args) => match &args.zenoh {
            Some(target) => supervisor::commands::remote_swap(&args, target),
            None => client::swap(&args),
        },
        Command::Status {
            run_id: Some(id),
            every: Some(every),
            json,
            ..
        } => {
            edrm_os::signals::install();
            client::watch_status(&id, std::time::Duration::from_secs_f64(every), json)
        }
        Command::Status {
            run_id,
            zenoh,
            client,
            json,
            via_service,
            ..
        } => {
            let v = match (zenoh, run_id) {
                (Some(target), _) => supervisor::commands::remote_status(&client, &target)?,
                (None, Some(id)) if via_service => client::Session::open(&id)?.status_json()?,
                (None, Some(id)) => client::status_json(&id)?,
                (None, None) => anyhow::bail!("give --run-id ID (or --zenoh HOST/RUN)"),
            };
            client::status(&v, json)
        }
        Command::List { zenoh: false, .. } => client::list(),
        Command::List {
            zenoh: true,
            client,
        } => supervisor::commands::remote_list(&client),
        Command::Record {
            zenoh,
            out,
            duration,
            client,
        } => {
            edrm_os::signals::install();
            supervisor::commands::remote_record(&client, &zenoh, &out, duration)
        }
        _ => unreachable!("client() is called with a client command"),
    }
}

/// The hidden verbs: the processes other verbs start (the zenoh bridge, the bench's
/// echo, timer and topology processes).
fn internal(command: Command) -> anyhow::Result<()> {
    match command {
        Command::Bridge(args) => {
            edrm_os::signals::install();
            edrm_os::signals::terminate_with_parent();
            supervisor::commands::bridge(&args)
        }
        Command::BenchPong {
            run_id,
            wake,
            spin_budget_us,
            cpu,
        } => {
            edrm_os::signals::install();
            edrm_os::signals::terminate_with_parent();
            bench::pong(&run_id, wake, spin_budget_us, cpu)
        }
        Command::BenchTimer {
            rate_hz,
            seconds,
            cpu,
            threshold_us,
        } => {
            let period = 1_000_000_000 / rate_hz.max(1) as u64;
            let core = cpu.or(Some(edrm_os::rt::chain_core()));
            let hop = bench::builtin_timer(period, seconds, None, core);
            let s = hop.summary();
            let late = bench::compare::fraction_above(&hop, (threshold_us * 1000.0) as u64);
            edrm_os::tell!(
                "{}",
                serde_json::json!({"late_fraction": late, "threshold_us": threshold_us, "p50_us": s.p50_us, "p99_us": s.p99_us, "max_us": s.max_us, "count": s.count})
            );
            Ok(())
        }
        Command::SoakHog { ms } => {
            edrm_os::signals::terminate_with_parent();
            soak::helpers::hog(ms);
            Ok(())
        }
        Command::SoakRogue { run_id, joint, ms } => {
            edrm_os::signals::terminate_with_parent();
            let sent = soak::helpers::rogue(&run_id, joint, ms)?;
            edrm_os::tell!("rogue: sent {sent} forged commands");
            Ok(())
        }
        Command::BenchTopo {
            config,
            role,
            joint,
        } => {
            edrm_os::signals::install();
            edrm_os::signals::terminate_with_parent();
            let cfg = edrm_config::config::RunConfig::load(&config)?;
            bench::topology::child(&cfg, role, joint)
        }
        _ => unreachable!("internal() is called with an internal command"),
    }
}
