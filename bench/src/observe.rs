//! `supervisor bench --observe`: what watching a run costs its loop. The same realtime
//! run (1 kHz, 2 joints, blocking) three ways, alternated round by round (A B C A B C …,
//! so the host's drift falls on all three alike): plain; recorded (`--record`, every
//! message into MCAP); watched by 20 `supervisor top --once` viewers, one after
//! the other, each opening the telemetry, drawing a frame and closing; asked by
//! [`STATUS_CLIENTS`] `supervisor status` clients started at once, a third into the
//! run (issue 36 #12: they tripped the plant's watchdog); and (with the
//! `zenoh` feature) bridged: the zenoh bridge streaming on loopback to a subscriber in
//! this process, which measures each telemetry snapshot's end-to-end latency (record
//! writer's publish → iceoryx2 → bridge → zenoh over tcp/127.0.0.1 → here). Per round:
//! loop p50/p99/max, misses. The run-to-run spread of the plain runs is the yardstick.

use super::matrix::stack_config;
use super::{base_id, isolated, BenchArgs};
use edrm_config::config::WakeMode;
use runtime::latency::Summary;
use runtime::stack::run::{run_stack, StackOptions};
use serde::Serialize;
use std::path::Path;
use std::time::{Duration, Instant};

/// Viewers that attach and detach during a watched run.
pub const VIEWERS: usize = 20;

/// `supervisor status` clients started at once in the asked run.
pub const STATUS_CLIENTS: usize = 50;

/// The misses counted around the burst of status clients (in every variant alike):
/// from this long before it …
const WINDOW_BEFORE_S: f64 = 0.5;
/// … to this long after it.
const WINDOW_AFTER_S: f64 = 2.5;

/// The steady askers ask every this long …
const ASK_EVERY: Duration = Duration::from_millis(50);
/// … from this far into the run until this long before its end.
const ASK_FROM_S: f64 = 1.0;
const ASK_UNTIL_END_S: f64 = 0.5;

/// When the status clients start in a run of `seconds`.
fn burst_at_s(seconds: f64) -> f64 {
    (seconds / 3.0).max(1.0)
}

/// One run of one variant.
#[derive(Debug, Clone, Serialize)]
pub struct ObserveRound {
    /// Loop latency (state published → plant received the command)
    pub loop_: Summary,
    /// Deadline misses, and their fraction of the periods
    pub misses: u64,
    pub miss_fraction: f64,
    /// Deadline misses in the window around the status clients' burst
    /// ([`burst_at_s`] − 0.5 s to + 2.5 s), in every variant alike
    pub window_misses: u64,
    /// Periods the plant's watchdog applied 0 V
    pub watchdog_periods: u64,
    /// Viewers that drew a frame (watched runs), status clients answered (asked runs)
    pub viewers_ok: usize,
    /// Messages recorded (recorded runs)
    pub recorded_messages: u64,
    /// Bridged runs: telemetry snapshots received over zenoh, and their end-to-end
    /// latency (publish → received here)
    pub zenoh_snapshots: u64,
    pub zenoh_latency: Option<Summary>,
}

/// Every round of the three variants.
#[derive(Debug, Clone, Serialize)]
pub struct ObserveReport {
    /// The runs' rate [Hz]
    pub rate_hz: u32,
    /// Seconds per run
    pub duration_s: f64,
    /// Per variant (`plain`, `record`, `top x20`): its rounds in order
    pub variants: Vec<(String, Vec<ObserveRound>)>,
}

/// [`VIEWERS`] `supervisor top --once` viewers spread over the run, one after the other,
/// from the watch socket or (`via_service`) the telemetry service; how many drew.
fn viewers(run_id: String, seconds: f64, via_service: bool) -> usize {
    edrm_os::rt::as_user_shell();
    let Ok(exe) = std::env::current_exe() else {
        return 0;
    };
    // Spread over the run, after its first second.
    let gap = Duration::from_secs_f64(((seconds - 1.5) / VIEWERS as f64).max(0.05));
    std::thread::sleep(Duration::from_secs(1));
    let mut ok = 0;
    for _ in 0..VIEWERS {
        let t0 = Instant::now();
        let mut cmd = std::process::Command::new(&exe);
        cmd.args(["-q", "top", "--run-id", &run_id, "--once"]);
        if via_service {
            cmd.arg("--via-service");
        }
        let out = cmd.output();
        if out.is_ok_and(|o| o.status.success() && !o.stdout.is_empty()) {
            ok += 1;
        }
        std::thread::sleep(gap.saturating_sub(t0.elapsed()));
    }
    ok
}

/// [`STATUS_CLIENTS`] `supervisor status` clients at once, [`burst_at_s`] into the run;
/// how many were answered.
fn status_burst(run_id: String, seconds: f64) -> usize {
    edrm_os::rt::as_user_shell();
    let Ok(exe) = std::env::current_exe() else {
        return 0;
    };
    std::thread::sleep(Duration::from_secs_f64(burst_at_s(seconds)));
    let kids: Vec<_> = (0..STATUS_CLIENTS)
        .filter_map(|_| {
            std::process::Command::new(&exe)
                .args(["-q", "status", "--run-id", &run_id, "--json"])
                .stdout(std::process::Stdio::piped())
                .stderr(std::process::Stdio::null())
                .spawn()
                .ok()
        })
        .collect();
    kids.into_iter()
        .filter_map(|k| k.wait_with_output().ok())
        .filter(|o| o.status.success() && o.stdout.starts_with(b"{"))
        .count()
}

/// How long the steady askers ask in a run of `seconds`, after [`ASK_FROM_S`].
fn ask_span(seconds: f64) -> Duration {
    Duration::from_secs_f64((seconds - ASK_FROM_S - ASK_UNTIL_END_S).max(0.0))
}

/// What each process of [`process_every`] asks.
#[derive(Clone, Copy)]
enum Ask {
    /// `supervisor status`: the run's status socket
    Socket,
    /// `supervisor status --via-service`: the control service (an iceoryx2 node each)
    Service,
    /// `supervisor --version`: a process start that asks nothing
    Nothing,
}

/// A process every [`ASK_EVERY`] from [`ASK_FROM_S`] into the run to
/// [`ASK_UNTIL_END_S`] before its end, one after the other as a shell loop would start
/// them, asking `ask`; how many succeeded (answered, for `status`).
fn process_every(run_id: String, seconds: f64, ask: Ask) -> usize {
    edrm_os::rt::as_user_shell();
    let Ok(exe) = std::env::current_exe() else {
        return 0;
    };
    std::thread::sleep(Duration::from_secs_f64(ASK_FROM_S));
    let until = Instant::now() + ask_span(seconds);
    let mut ok = 0;
    while Instant::now() < until {
        let t0 = Instant::now();
        let mut cmd = std::process::Command::new(&exe);
        match ask {
            Ask::Socket => cmd.args(["-q", "status", "--run-id", &run_id, "--json"]),
            Ask::Service => cmd.args([
                "-q",
                "status",
                "--via-service",
                "--run-id",
                &run_id,
                "--json",
            ]),
            Ask::Nothing => cmd.arg("--version"),
        };
        let out = cmd.stderr(std::process::Stdio::null()).output();
        let asks = !matches!(ask, Ask::Nothing);
        if out.is_ok_and(|o| o.status.success() && (!asks || o.stdout.starts_with(b"{"))) {
            ok += 1;
        }
        std::thread::sleep(ASK_EVERY.saturating_sub(t0.elapsed()));
    }
    ok
}

/// One `supervisor status --every 0.05 --json` over the same span as
/// [`process_every`]; how many answers it printed.
fn status_every(run_id: String, seconds: f64) -> usize {
    edrm_os::rt::as_user_shell();
    let Ok(exe) = std::env::current_exe() else {
        return 0;
    };
    std::thread::sleep(Duration::from_secs_f64(ASK_FROM_S));
    let Ok(child) = std::process::Command::new(&exe)
        .args(["-q", "status", "--run-id", &run_id, "--json", "--every"])
        .arg(ASK_EVERY.as_secs_f64().to_string())
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::null())
        .spawn()
    else {
        return 0;
    };
    std::thread::sleep(ask_span(seconds));
    let _ = edrm_os::signals::terminate(child.id());
    child.wait_with_output().map_or(0, |o| {
        o.stdout
            .split(|&b| b == b'\n')
            .filter(|l| l.starts_with(b"{"))
            .count()
    })
}

/// Deadline misses of the run in `dir` in the window around the burst.
fn window_misses(dir: &Path, seconds: f64, rate_hz: f64) -> u64 {
    let t = burst_at_s(seconds);
    let from = ((t - WINDOW_BEFORE_S) * rate_hz) as u64;
    let to = ((t + WINDOW_AFTER_S) * rate_hz) as u64;
    std::fs::read_to_string(dir.join("misses.csv"))
        .ok()
        .and_then(|t| ipc_types::run_files::read_misses_csv(&t).ok())
        .map_or(0, |m| m.range(from..to).count() as u64)
}

/// The variants, in the order each round runs them.
fn variant_names() -> Vec<&'static str> {
    let mut names = vec![
        "plain",
        "record",
        "top x20",
        "top x20 (service)",
        "status x50",
        "status 20/s",
        "status 20/s (service)",
        "status --every",
        "start 20/s",
    ];
    if cfg!(feature = "zenoh") {
        names.push("zenoh");
    }
    names
}

/// What watches the run in variant `name` (on a thread of its own while the run lasts,
/// given the run id and its length; it returns how many of its clients were answered),
/// if anything does.
fn watcher(name: &str) -> Option<fn(String, f64) -> usize> {
    match name {
        "top x20" => Some(|id, s| viewers(id, s, false)),
        "top x20 (service)" => Some(|id, s| viewers(id, s, true)),
        "status x50" => Some(status_burst),
        "status 20/s" => Some(|id, s| process_every(id, s, Ask::Socket)),
        "status 20/s (service)" => Some(|id, s| process_every(id, s, Ask::Service)),
        "status --every" => Some(status_every),
        "start 20/s" => Some(|id, s| process_every(id, s, Ask::Nothing)),
        _ => None,
    }
}

/// Runs the comparison: `rounds` of each variant, `seconds` each.
pub fn run(
    args: &BenchArgs,
    out: &Path,
    seconds: f64,
    rounds: usize,
) -> anyhow::Result<ObserveReport> {
    let id = base_id();
    let names = variant_names();
    let mut variants: Vec<(String, Vec<ObserveRound>)> =
        names.iter().map(|n| (n.to_string(), Vec::new())).collect();
    for r in 0..rounds {
        for (v, name) in names.iter().enumerate() {
            edrm_os::say!("bench: observe round {} of {rounds}: {name}", r + 1);
            let round = observe_round(args, out, seconds, &format!("{id}-obs{r}{v}"), r, name)?;
            variants[v].1.push(round);
        }
    }
    let report = ObserveReport {
        rate_hz: args.observe_rate,
        duration_s: seconds,
        variants,
    };
    edrm_os::tell_raw!("{}", table(&report));
    std::fs::write(
        out.join("bench-observe.json"),
        runtime::trace::to_json(&report),
    )?;
    Ok(report)
}

/// Round `r` of variant `name`: the run `run_id` of `seconds`, watched as the variant
/// says.
fn observe_round(
    args: &BenchArgs,
    out: &Path,
    seconds: f64,
    run_id: &str,
    r: usize,
    name: &str,
) -> anyhow::Result<ObserveRound> {
    let cfg = flags::validate(stack_config(
        run_id,
        args.observe_rate,
        2,
        WakeMode::Blocking,
        seconds,
        args,
    ))?;
    let dir = out.join(format!("observe-{}-{r}", name.replace(' ', "")));
    std::fs::create_dir_all(&dir)?;
    #[cfg(feature = "zenoh")]
    let mut bridge = match name {
        "zenoh" => Some(zenoh_side::start(&cfg, &dir)?),
        _ => None,
    };
    let opts = StackOptions {
        record: (name == "record").then(|| dir.join("run.mcap")),
        #[cfg(feature = "zenoh")]
        beside: bridge.iter().map(|b| b.child.id()).collect(),
        ..StackOptions::default()
    };
    let (outcome, viewers_ok) = std::thread::scope(|s| {
        let watch = watcher(name).map(|w| {
            let run_id = run_id.to_string();
            s.spawn(move || w(run_id, seconds))
        });
        let o = isolated(|| run_stack(&cfg, &dir, &opts));
        let ok = watch.map_or(0, |h| h.join().unwrap_or(0));
        (o, ok)
    });
    #[cfg(feature = "zenoh")]
    let latency = bridge.as_mut().map_or((0, None), |b| b.finish());
    #[cfg(not(feature = "zenoh"))]
    let latency = (0, None);
    let o = outcome?;
    let c = &o.counters;
    Ok(ObserveRound {
        loop_: o.latency.loop_.summary(),
        misses: c.deadline_misses,
        miss_fraction: c.deadline_miss_fraction,
        window_misses: window_misses(&dir, seconds, cfg.rate_hz as f64),
        watchdog_periods: c.watchdog_fault_states,
        viewers_ok,
        recorded_messages: c.records.recorded.as_ref().map_or(0, |m| m.values().sum()),
        zenoh_snapshots: latency.0,
        zenoh_latency: latency.1,
    })
}

/// The table as printed: per variant, each round's figures.
pub fn table(r: &ObserveReport) -> String {
    let mut s = rounds_table(r);
    against_plain(&mut s, r);
    zenoh_lines(&mut s, r);
    s
}

/// The header and a row per variant: each round's loop latency, misses, watchdog
/// periods and answered clients.
fn rounds_table(r: &ObserveReport) -> String {
    use std::fmt::Write as _;
    let mut s = String::new();
    let _ = writeln!(
        s,
        "watching a run: {} Hz, 2 joints, {} s per run, rounds alternated",
        r.rate_hz, r.duration_s
    );
    let _ = writeln!(
        s,
        "{:<14} {:>18} {:>18} {:>24} {:>16} {:>16} {:>10} {:>14}",
        "variant",
        "loop p50 [µs]",
        "loop p99 [µs]",
        "loop max [µs]",
        "misses",
        "window misses",
        "watchdog",
        "viewers/asked"
    );
    let join = |v: Vec<String>| v.join(" / ");
    for (name, rounds) in &r.variants {
        let col = |f: &dyn Fn(&ObserveRound) -> String| join(rounds.iter().map(f).collect());
        let _ = writeln!(
            s,
            "{:<14} {:>18} {:>18} {:>24} {:>16} {:>16} {:>10} {:>14}",
            name,
            col(&|x| format!("{:.0}", x.loop_.p50_us)),
            col(&|x| format!("{:.0}", x.loop_.p99_us)),
            col(&|x| format!("{:.0}", x.loop_.max_us)),
            col(&|x| x.misses.to_string()),
            col(&|x| x.window_misses.to_string()),
            col(&|x| x.watchdog_periods.to_string()),
            col(&|x| x.viewers_ok.to_string()),
        );
    }
    let _ = writeln!(
        s,
        "window misses: from {WINDOW_BEFORE_S} s before to {WINDOW_AFTER_S} s after the {STATUS_CLIENTS} status clients start ({:.1} s into the run; the same window in every variant)",
        burst_at_s(r.duration_s)
    );
    s
}

/// Each variant's misses against the plain runs' (pooled), and the 50 clients' window.
fn against_plain(s: &mut String, r: &ObserveReport) {
    use std::fmt::Write as _;
    let plain = r
        .variants
        .first()
        .map(|(_, p)| p.as_slice())
        .unwrap_or_default();
    let plain_misses: u64 = plain.iter().map(|x| x.misses).sum();
    for (name, rounds) in r.variants.iter().skip(1) {
        let m: u64 = rounds.iter().map(|x| x.misses).sum();
        let _ = writeln!(
            s,
            "{name} against plain: misses {m} against {plain_misses} over {} round(s) ({:.2} ×)",
            rounds.len(),
            m as f64 / plain_misses.max(1) as f64
        );
    }
    let sum = |v: &[ObserveRound]| v.iter().map(|x| x.window_misses).sum::<u64>();
    for (_, rounds) in r.variants.iter().filter(|(name, _)| name == "status x50") {
        let _ = writeln!(
            s,
            "status x50 against plain: window misses {} against {} in {} round(s); watchdog periods {}",
            sum(rounds),
            sum(plain),
            rounds.len(),
            rounds.iter().map(|x| x.watchdog_periods).sum::<u64>()
        );
    }
}

/// The bridged variant's telemetry latency, per round.
fn zenoh_lines(s: &mut String, r: &ObserveReport) {
    use std::fmt::Write as _;
    for (name, rounds) in &r.variants {
        for (i, x) in rounds.iter().enumerate() {
            if let Some(l) = &x.zenoh_latency {
                let _ = writeln!(
                    s,
                    "{name} round {}: telemetry end to end over tcp/127.0.0.1: {} snapshots, p50 {:.0} µs, p99 {:.0} µs, max {:.0} µs",
                    i + 1,
                    x.zenoh_snapshots,
                    l.p50_us,
                    l.p99_us,
                    l.max_us
                );
            }
        }
    }
}

/// The bridged variant: the bridge process and a subscriber measuring latency.
#[cfg(feature = "zenoh")]
mod zenoh_side {
    use edrm_config::config::ValidConfig;
    use runtime::latency::{Hop, Summary};
    use std::path::Path;
    use std::sync::atomic::{AtomicBool, Ordering};
    use std::sync::Arc;
    use zenoh::Wait as _;

    pub struct Bridged {
        pub child: std::process::Child,
        stop: Arc<AtomicBool>,
        listener: Option<std::thread::JoinHandle<(u64, Hop)>>,
    }

    /// The subscriber to the bridge's telemetry, until `flag`: the snapshots received
    /// and their latency, end to end.
    fn listen(client: &flags::ZenohClient, key: String, flag: &AtomicBool) -> (u64, Hop) {
        edrm_os::rt::as_viewer();
        let mut hop = Hop::new("telemetry end to end");
        let mut n = 0;
        // The bridge listens a moment after it starts: retry the session.
        let t0 = std::time::Instant::now();
        let session = loop {
            match remote::client_session(client) {
                Ok(s) => break Some(s),
                Err(_) if t0.elapsed() < std::time::Duration::from_secs(10) => {
                    std::thread::sleep(std::time::Duration::from_millis(50))
                }
                Err(_) => break None,
            }
        };
        let Some(session) = session else {
            return (0, hop);
        };
        let Ok(sub) = session.declare_subscriber(key).wait() else {
            return (0, hop);
        };
        while !flag.load(Ordering::Relaxed) {
            if let Ok(Some(s)) = sub.recv_timeout(std::time::Duration::from_millis(100)) {
                let bytes = s.payload().to_bytes();
                if let Some(t) = wire::messages::from_bytes::<wire::messages::Telemetry>(&bytes) {
                    hop.record(edrm_os::clock::now_ns().saturating_sub(t.publish_ns));
                    n += 1;
                }
            }
        }
        let _ = session.close().wait();
        (n, hop)
    }

    /// Starts the bridge on a free loopback port and a subscriber to its telemetry.
    pub fn start(cfg: &ValidConfig, dir: &Path) -> anyhow::Result<Bridged> {
        let port = std::net::TcpListener::bind("127.0.0.1:0")?
            .local_addr()?
            .port();
        let ep = format!("tcp/127.0.0.1:{port}");
        let cfg_json = dir.join("config.json");
        let z = flags::ZenohRun {
            zenoh: true,
            zenoh_listen: vec![ep.clone()],
            zenoh_host: Some("bench".into()),
            ..Default::default()
        };
        let log = std::fs::File::create(dir.join("bridge.log"))?;
        let child = std::process::Command::new(std::env::current_exe()?)
            .args(remote::bridge_args(&z, &cfg.run_id, &cfg_json))
            .stdout(log.try_clone()?)
            .stderr(log)
            .spawn()?;
        let stop = Arc::new(AtomicBool::new(false));
        let client = flags::ZenohClient {
            zenoh_config: None,
            zenoh_connect: vec![ep],
        };
        let key = remote::key("bench", &cfg.run_id, "telemetry");
        let flag = stop.clone();
        let listener = std::thread::spawn(move || listen(&client, key, &flag));
        Ok(Bridged {
            child,
            stop,
            listener: Some(listener),
        })
    }

    impl Bridged {
        /// Stops the subscriber and the bridge; the snapshots received and their latency.
        pub fn finish(&mut self) -> (u64, Option<Summary>) {
            self.stop.store(true, Ordering::Relaxed);
            let _ = edrm_os::signals::terminate(self.child.id());
            let _ = self.child.wait();
            match self.listener.take().map(|h| h.join()) {
                Some(Ok((n, hop))) => (n, (n > 0).then(|| hop.summary())),
                _ => (0, None),
            }
        }
    }
}
