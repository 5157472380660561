//! `supervisor bench --observe`: what watching a run costs its loop. The same realtime
//! run (1 kHz, 2 joints, blocking) three ways, alternated round by round (A B C A B C …,
//! so the host's drift falls on all three alike): plain; recorded (`--record`, every
//! message into MCAP); watched by 20 `supervisor top --once` viewers, one after
//! the other, each opening the telemetry, drawing a frame and closing; and (with the
//! `zenoh` feature) bridged: the zenoh bridge streaming on loopback to a subscriber in
//! this process, which measures each telemetry snapshot's end-to-end latency (record
//! writer's publish → iceoryx2 → bridge → zenoh over tcp/127.0.0.1 → here). Per round:
//! loop p50/p99/max, misses. The run-to-run spread of the plain runs is the yardstick.

use super::matrix::stack_config;
use super::{base_id, isolated, BenchArgs};
use ipc_types::config::WakeMode;
use runtime::latency::Summary;
use runtime::stack::run::{run_stack, StackOptions};
use serde::Serialize;
use std::path::Path;
use std::time::{Duration, Instant};

/// Viewers that attach and detach during a watched run.
pub const VIEWERS: usize = 20;

/// One run of one variant.
#[derive(Debug, Clone, Serialize)]
pub struct ObserveRound {
    /// Loop latency (state published → plant received the command)
    pub loop_: Summary,
    /// Deadline misses, and their fraction of the periods
    pub misses: u64,
    pub miss_fraction: f64,
    /// Viewers that drew a frame (watched runs)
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
    /// Seconds per run
    pub duration_s: f64,
    /// Per variant (`plain`, `record`, `top x20`): its rounds in order
    pub variants: Vec<(String, Vec<ObserveRound>)>,
}

fn viewers(run_id: String, seconds: f64) -> usize {
    let Ok(exe) = std::env::current_exe() else {
        return 0;
    };
    // Spread over the run, after its first second.
    let gap = Duration::from_secs_f64(((seconds - 1.5) / VIEWERS as f64).max(0.05));
    std::thread::sleep(Duration::from_secs(1));
    let mut ok = 0;
    for _ in 0..VIEWERS {
        let t0 = Instant::now();
        let out = std::process::Command::new(&exe)
            .args(["-q", "top", "--run-id", &run_id, "--once"])
            .output();
        if out.is_ok_and(|o| o.status.success() && !o.stdout.is_empty()) {
            ok += 1;
        }
        std::thread::sleep(gap.saturating_sub(t0.elapsed()));
    }
    ok
}

/// Runs the comparison: `rounds` of each variant, `seconds` each.
pub fn run(
    args: &BenchArgs,
    out: &Path,
    seconds: f64,
    rounds: usize,
) -> anyhow::Result<ObserveReport> {
    let id = base_id();
    let mut names = vec!["plain", "record", "top x20"];
    if cfg!(feature = "zenoh") {
        names.push("zenoh");
    }
    let mut variants: Vec<(String, Vec<ObserveRound>)> =
        names.iter().map(|n| (n.to_string(), Vec::new())).collect();
    for r in 0..rounds {
        for (v, name) in names.iter().enumerate() {
            ipc_types::say!("bench: observe round {} of {rounds}: {name}", r + 1);
            let run_id = format!("{id}-obs{r}{v}");
            let cfg = flags::validate(stack_config(
                &run_id,
                1000,
                2,
                WakeMode::Blocking,
                seconds,
                args,
            ))?;
            let dir = out.join(format!("observe-{}-{r}", name.replace(' ', "")));
            std::fs::create_dir_all(&dir)?;
            #[cfg(feature = "zenoh")]
            let mut bridge = match names[v] {
                "zenoh" => Some(zenoh_side::start(&cfg, &dir)?),
                _ => None,
            };
            let opts = StackOptions {
                record: (v == 1).then(|| dir.join("run.mcap")),
                #[cfg(feature = "zenoh")]
                beside: bridge.iter().map(|b| b.child.id()).collect(),
                ..StackOptions::default()
            };
            let (outcome, viewers_ok) = std::thread::scope(|s| {
                let watch = (v == 2).then(|| {
                    let run_id = run_id.clone();
                    s.spawn(move || viewers(run_id, seconds))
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
            variants[v].1.push(ObserveRound {
                loop_: o.latency.loop_.summary(),
                misses: c.deadline_misses,
                miss_fraction: c.deadline_miss_fraction,
                viewers_ok,
                recorded_messages: c.records.recorded.as_ref().map_or(0, |m| m.values().sum()),
                zenoh_snapshots: latency.0,
                zenoh_latency: latency.1,
            });
        }
    }
    let report = ObserveReport {
        duration_s: seconds,
        variants,
    };
    ipc_types::tell_raw!("{}", table(&report));
    std::fs::write(
        out.join("bench-observe.json"),
        runtime::trace::to_json(&report),
    )?;
    Ok(report)
}

/// The table as printed: per variant, each round's figures.
pub fn table(r: &ObserveReport) -> String {
    use std::fmt::Write as _;
    let mut s = String::new();
    let _ = writeln!(
        s,
        "watching a run: 1 kHz, 2 joints, {} s per run, rounds alternated",
        r.duration_s
    );
    let _ = writeln!(
        s,
        "{:<9} {:>22} {:>22} {:>22} {:>16} {:>8}",
        "variant", "loop p50 [µs]", "loop p99 [µs]", "loop max [µs]", "misses", "viewers"
    );
    let join = |v: Vec<String>| v.join(" / ");
    for (name, rounds) in &r.variants {
        let col = |f: &dyn Fn(&ObserveRound) -> String| join(rounds.iter().map(f).collect());
        let _ = writeln!(
            s,
            "{:<9} {:>22} {:>22} {:>22} {:>16} {:>8}",
            name,
            col(&|x| format!("{:.0}", x.loop_.p50_us)),
            col(&|x| format!("{:.0}", x.loop_.p99_us)),
            col(&|x| format!("{:.0}", x.loop_.max_us)),
            col(&|x| x.misses.to_string()),
            col(&|x| x.viewers_ok.to_string()),
        );
    }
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
    s
}

/// The bridged variant: the bridge process and a subscriber measuring latency.
#[cfg(feature = "zenoh")]
mod zenoh_side {
    use ipc_types::config::ValidConfig;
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
        let listener = std::thread::spawn(move || {
            ipc_types::os::rt::as_viewer();
            let mut hop = Hop::new("telemetry end to end");
            let mut n = 0;
            // The bridge listens a moment after it starts: retry the session.
            let t0 = std::time::Instant::now();
            let session = loop {
                match remote::client_session(&client) {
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
                    if let Some(t) =
                        ipc_types::messages::from_bytes::<ipc_types::messages::Telemetry>(&bytes)
                    {
                        hop.record(ipc_types::os::clock::now_ns().saturating_sub(t.publish_ns));
                        n += 1;
                    }
                }
            }
            let _ = session.close().wait();
            (n, hop)
        });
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
            let _ = ipc_types::os::signals::terminate(self.child.id());
            let _ = self.child.wait();
            match self.listener.take().map(|h| h.join()) {
                Some(Ok((n, hop))) => (n, (n > 0).then(|| hop.summary())),
                _ => (0, None),
            }
        }
    }
}
