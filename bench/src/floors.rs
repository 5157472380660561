//! The machine's floors the stack is judged against: the raw one-way latency of a hop
//! (an iceoryx2 sample and a ring of the run's bells, a ping-pong with a `bench-pong`
//! child), and the timer (cyclictest, or the built-in
//! one that, like the plant, never skips a period).

use super::*;

/// One side of the ping-pong: receives on `rx`, sends on `tx`.
pub(super) struct Endpoint {
    tx: services::PubSub<JointState>,
    sub: iceoryx2::port::subscriber::Subscriber<services::Svc, JointState, ()>,
    publisher: iceoryx2::port::publisher::Publisher<services::Svc, JointState, ()>,
    bells: ipc_types::bells::Bells,
    /// The bell this side sleeps on, and the one it rings
    rx_bell: ipc_types::bells::Wake,
    tx_bell: ipc_types::bells::Wake,
    _node: services::StackNode,
}

impl Endpoint {
    fn open(run_id: &str, role: &str, rx: PingPong, tx: PingPong) -> anyhow::Result<Self> {
        let node = services::node(run_id, role)?;
        let rx_svc = services::ping_pong(&node, run_id, rx)?;
        let tx_svc = services::ping_pong(&node, run_id, tx)?;
        Ok(Endpoint {
            sub: rx_svc
                .subscriber_builder()
                .create()
                .map_err(|e| IpcError::new("bench subscriber", e))?,
            publisher: services::publisher(&tx_svc, "bench")?,
            bells: ipc_types::bells::Bells::open(run_id)?,
            rx_bell: rx.bell(),
            tx_bell: tx.bell(),
            tx: tx_svc,
            _node: node,
        })
    }
}

/// The body of the hidden `supervisor bench-pong`: echo every ping until the stop ping.
pub fn pong(
    run_id: &str,
    wake: WakeMode,
    spin_budget_us: u32,
    cpu: Option<usize>,
) -> anyhow::Result<()> {
    let e = Endpoint::open(run_id, "bench-pong", PingPong::Ping, PingPong::Pong)?;
    like_the_plant(cpu);
    let (sub, publisher) = (&e.sub, &e.publisher);
    let (mine, theirs) = (e.bells.bell(e.rx_bell), e.bells.bell(e.tx_bell));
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
                theirs.ring();
            }
            continue;
        }
        if edrm_os::signals::termination_requested() || started.elapsed() > Duration::from_secs(600)
        {
            return Ok(());
        }
        waiter.wait(mine, || sub.has_samples().unwrap_or(true), u64::MAX);
    }
}

/// The name of the IPC floor of `wake` at `rate_hz`.
pub fn ipc_floor_name(wake: WakeMode, rate_hz: u64) -> String {
    format!("{} {rate_hz} Hz)", ipc_floor_prefix(wake))
}

/// What the names of `wake`'s IPC floors begin with, whatever their rate.
pub fn ipc_floor_prefix(wake: WakeMode) -> String {
    format!("ipc one-way ({},", wake_name(wake))
}

/// Starts the `bench-pong` process on `cpu` and waits (at most 10 s) until it
/// subscribes to `e`'s pings.
fn start_pong(
    e: &Endpoint,
    run_id: &str,
    wake: WakeMode,
    args: &BenchArgs,
    cpu: Option<usize>,
) -> anyhow::Result<runtime::stack::children::Children> {
    let me = std::env::current_exe()?;
    let mut kids = runtime::stack::children::Children::default();
    let mut pong_args: Vec<String> = [
        "bench-pong",
        "--run-id",
        run_id,
        "--wake",
        wake_name(wake),
        "--spin-budget-us",
        &args.spin_budget_us.to_string(),
    ]
    .into_iter()
    .map(String::from)
    .collect();
    if let Some(c) = cpu {
        pong_args.extend(["--cpu".to_string(), c.to_string()]);
    }
    kids.spawn("bench-pong", &me, &pong_args, Path::new("/dev/null"), None)?;
    let t0 = Instant::now();
    // Connected when the pong process subscribes to pings (it opens the bells first).
    while e.tx.dynamic_config().number_of_subscribers() == 0 {
        if t0.elapsed() > Duration::from_secs(10) {
            bail!("the pong process did not connect within 10 s");
        }
        std::thread::sleep(Duration::from_millis(2));
    }
    Ok(kids)
}

/// IPC floor: one-way latency (round trip / 2) of `samples` pings paced at `period_ns`,
/// the pong process on `cpu` (the caller pins itself).
pub(super) fn ipc_floor(
    run_id: &str,
    wake: WakeMode,
    args: &BenchArgs,
    samples: u64,
    period_ns: u64,
    cpu: Option<usize>,
) -> anyhow::Result<Hop> {
    let e = Endpoint::open(run_id, "bench-ping", PingPong::Pong, PingPong::Ping)?;
    let (sub, publisher) = (&e.sub, &e.publisher);
    let (mine, theirs) = (e.bells.bell(e.rx_bell), e.bells.bell(e.tx_bell));
    // The stack's own child handle: the pong process is stopped on every path out.
    let mut kids = start_pong(&e, run_id, wake, args, cpu)?;
    let waiter = Waiter::new(wake, args.spin_budget_us);
    let mut hop = Hop::new(ipc_floor_name(wake, 1_000_000_000 / period_ns));
    let mut loans = 0;
    let mut next = now_ns() + 10_000_000;
    for i in 0..samples {
        interrupted()?;
        sleep_until_ns(next);
        next += period_ns;
        let mut msg = JointState::ZERO;
        msg.seq = i;
        let sent = now_ns();
        msg.publish_ns = sent;
        services::send(publisher, msg, &mut loans)?;
        if waiter.notifies() {
            theirs.ring();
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
                bail!("no pong for ping {i} within 1 s");
            }
            waiter.wait(mine, || sub.has_samples().unwrap_or(true), deadline);
        }
    }
    let mut stop = JointState::ZERO;
    stop.seq = u64::MAX;
    services::send(publisher, stop, &mut loans)?;
    theirs.ring();
    kids.finish(Duration::from_secs(5));
    Ok(hop)
}

/// Records each wake-up of cyclictest's histogram output (`-h`: "µs count" lines, its
/// overflows as 20 ms each) into `hop`.
fn record_histogram(text: &str, hop: &mut Hop) {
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
}

/// Timer floor: cyclictest if installed, else a thread sleeping to absolute deadlines.
pub(super) fn timer_floor(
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
    if let Some(out) = bounded_output(cmd, Duration::from_secs_f64(seconds + 10.0))? {
        if out.status.success() {
            record_histogram(&String::from_utf8_lossy(&out.stdout), &mut hop);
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

/// Runs `cmd` (its stdout captured, stdin and stderr null) for at most `limit`: killed
/// on SIGINT/SIGTERM (then [`interrupted`] fails) or past the limit (`None`, with a
/// warning). `None` too when it cannot start (not installed).
pub(super) fn bounded_output(
    mut cmd: Command,
    limit: Duration,
) -> anyhow::Result<Option<std::process::Output>> {
    use std::io::Read as _;
    let Ok(mut child) = cmd
        .stdin(std::process::Stdio::null())
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::null())
        .spawn()
    else {
        return Ok(None);
    };
    let mut stdout = child.stdout.take();
    let reader = std::thread::spawn(move || {
        let mut text = Vec::new();
        if let Some(s) = stdout.as_mut() {
            let _ = s.read_to_end(&mut text);
        }
        text
    });
    let until = Instant::now() + limit;
    let status = loop {
        if let Some(status) = child.try_wait()? {
            break Some(status);
        }
        if edrm_os::signals::termination_requested() || Instant::now() > until {
            let _ = child.kill();
            let _ = child.wait();
            break None;
        }
        std::thread::sleep(Duration::from_millis(10));
    };
    let stdout = reader.join().unwrap_or_default();
    interrupted()?;
    match status {
        Some(status) => Ok(Some(std::process::Output {
            status,
            stdout,
            stderr: Vec::new(),
        })),
        None => {
            edrm_os::alarm!(
                "bench: warning: {:?} ran past {limit:?}: killed",
                cmd.get_program()
            );
            Ok(None)
        }
    }
}

/// Sets the calling measurement thread up as the plant's timer runs: on the plant's
/// `core` (if pinned) with the stack's timer slack of 1 ns.
pub(super) fn like_the_plant(core: Option<usize>) {
    if let Some(id) = core {
        core_affinity::set_for_current(core_affinity::CoreId { id });
    }
    edrm_os::clock::set_timer_slack_ns(1);
}

/// [`like_the_plant`], and at SCHED_FIFO priority `rt_priority` if given (the stack's
/// `--rt-priority`).
pub(super) fn like_the_plant_at(core: Option<usize>, rt_priority: Option<u8>) {
    like_the_plant(core);
    if let Some(p) = rt_priority {
        // As the stack's own set-up: a refusal leaves the floor at normal priority (the
        // stack's processes, refused the same, warn about it).
        let _ = edrm_os::rt::set_fifo(p);
    }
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
        like_the_plant_at(core, rt_priority);
        let mut next = now_ns() + period_ns;
        for _ in 0..loops {
            if edrm_os::signals::termination_requested() {
                break;
            }
            sleep_until_ns(next);
            hop.record(now_ns().saturating_sub(next));
            next += period_ns;
        }
        hop
    })
}
