//! `supervisor bench --observe`: what watching a run costs its loop. The same realtime
//! run (1 kHz, 2 joints, blocking) three ways, alternated round by round (A B C A B C …,
//! so the host's drift falls on all three alike): plain; recorded (`--record`, every
//! message into MCAP); and watched by 20 `supervisor top --once` viewers, one after
//! the other, each opening the telemetry, drawing a frame and closing. Per round: loop
//! p50/p99/max, misses. The run-to-run spread of the plain runs is the yardstick.

use super::matrix::stack_config;
use super::{base_id, isolated, BenchArgs};
use crate::latency::Summary;
use crate::stack::run::{run_stack, StackOptions};
use ipc_types::config::WakeMode;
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
    let names = ["plain", "record", "top x20"];
    let mut variants: Vec<(String, Vec<ObserveRound>)> =
        names.iter().map(|n| (n.to_string(), Vec::new())).collect();
    for r in 0..rounds {
        for (v, name) in names.iter().enumerate() {
            ipc_types::say!("bench: observe round {} of {rounds}: {name}", r + 1);
            let run_id = format!("{id}-obs{r}{v}");
            let cfg = crate::cli::validate(stack_config(
                &run_id,
                1000,
                2,
                WakeMode::Blocking,
                seconds,
                args,
            ))?;
            let dir = out.join(format!("observe-{}-{r}", name.replace(' ', "")));
            let opts = StackOptions {
                record: (v == 1).then(|| dir.join("run.mcap")),
                ..StackOptions::default()
            };
            std::fs::create_dir_all(&dir)?;
            let (outcome, viewers_ok) = std::thread::scope(|s| {
                let watch = (v == 2).then(|| {
                    let run_id = run_id.clone();
                    s.spawn(move || viewers(run_id, seconds))
                });
                let o = isolated(|| run_stack(&cfg, &dir, &opts));
                let ok = watch.map_or(0, |h| h.join().unwrap_or(0));
                (o, ok)
            });
            let o = outcome?;
            let c = &o.counters;
            variants[v].1.push(ObserveRound {
                loop_: o.latency.loop_.summary(),
                misses: c.deadline_misses,
                miss_fraction: c.deadline_miss_fraction,
                viewers_ok,
                recorded_messages: c.records.recorded.as_ref().map_or(0, |m| m.values().sum()),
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
        crate::record::to_json(&report),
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
    s
}
