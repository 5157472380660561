//! The stack cases of a bench: rates × joints × wake modes, each a configuration built
//! and validated the one way (`cli::validate`), plus lockstep throughput and swaps.

use super::*;

/// `cfg` as a realtime run `run_id` at `rate_hz` for `duration_s`, its RMS over the
/// whole run and the run's default sub-steps at this rate (as `run --rate-hz` takes
/// them): what every realtime run of the bench and of `doctor` is.
pub(super) fn realtime_at(cfg: &mut RunConfig, run_id: &str, rate_hz: u32, duration_s: f64) {
    cfg.run_id = run_id.to_string();
    cfg.mode = ClockMode::Realtime;
    cfg.rate_hz = rate_hz;
    cfg.duration_s = duration_s;
    cfg.rms_window_s = [0.0, duration_s];
    cfg.substeps = edrm_config::config::defaults::substeps_for(rate_hz);
}

pub(super) fn stack_config(
    run_id: &str,
    rate_hz: u32,
    joints: usize,
    wake: WakeMode,
    duration_s: f64,
    args: &BenchArgs,
) -> RunConfig {
    let mut cfg = args
        .base
        .clone()
        .unwrap_or_else(|| RunConfig::paper(Scenario::Tracking, LawKind::Pbvc1));
    let file_joints = args.base.as_ref().map(|b| b.joints.clone());
    let joints = joints_for(args, joints);
    realtime_at(&mut cfg, run_id, rate_hz, duration_s);
    cfg.swaps.clear();
    cfg.joints = match file_joints {
        Some(file) => (0..joints)
            .map(|j| file.get(j).or(file.last()).cloned())
            .collect::<Option<_>>()
            .unwrap_or_default(),
        None => edrm_config::config::paper_joints(
            Scenario::Tracking,
            cfg.builtin_law_of(0).unwrap_or(LawKind::Pbvc1),
            joints,
        ),
    };
    cfg.wake = wake;
    cfg.spin_budget_us = args.spin_budget_us.min(1_000_000 / rate_hz / 2).max(1);
    cfg.rt.scheduler = args.scheduler;
    cfg.rt.idle_states = args.idle_states;
    cfg.rt.fifo_priority = args.rt_priority;
    cfg.rt.placement = args.placement;
    cfg
}

pub(super) fn wake_name(w: WakeMode) -> &'static str {
    match w {
        WakeMode::Blocking => "blocking",
        WakeMode::Spin => "spin",
        WakeMode::Poll => "poll",
    }
}

/// The cases a bench invocation runs (2-joint blocking ones go against the floors).
pub(super) fn cases(args: &BenchArgs) -> Vec<(u32, usize, WakeMode)> {
    let mut v = joint_counts_of_the_file(args, every_case(args));
    let mut seen = Vec::new();
    v.retain(|c| {
        let new = !seen.contains(c);
        seen.push(*c);
        new
    });
    v
}

/// The joints a case asked for `wanted` runs: a URDF's arm has the joints it has
/// (`--joints` and the quick set's counts are for the planar arm, whose joints the
/// bench can repeat).
fn joints_for(args: &BenchArgs, wanted: usize) -> usize {
    match &args.base {
        Some(b) if b.arm.urdf.is_some() => b.joints.len(),
        _ => wanted,
    }
}

/// Every case with the joints it runs ([`joints_for`]).
fn joint_counts_of_the_file(
    args: &BenchArgs,
    mut v: Vec<(u32, usize, WakeMode)>,
) -> Vec<(u32, usize, WakeMode)> {
    v.iter_mut().for_each(|c| c.1 = joints_for(args, c.1));
    v
}

fn every_case(args: &BenchArgs) -> Vec<(u32, usize, WakeMode)> {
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

pub(super) fn lockstep_throughput(
    id: &str,
    out: &Path,
    floors: &[Floor],
    seconds: f64,
) -> anyhow::Result<Throughput> {
    let mut cfg = RunConfig::paper(Scenario::Tracking, LawKind::Pbvc1);
    cfg.run_id = format!("{id}-ls");
    cfg.duration_s = seconds;
    cfg.rms_window_s = [0.0, seconds];
    let cfg = flags::validate(cfg)?;
    let periods = cfg.periods();
    let t = Instant::now();
    run_stack(&cfg, &out.join("lockstep"), &StackOptions::default())?;
    let stack_s = t.elapsed().as_secs_f64();
    let t = Instant::now();
    runtime::simulate::simulate(&cfg)?;
    let sim_s = t.elapsed().as_secs_f64();
    // The blocking IPC floor at 1 kHz, else the first one measured.
    let at_1khz = super::floors::ipc_floor_name(WakeMode::Blocking, 1000);
    let any_rate = super::floors::ipc_floor_prefix(WakeMode::Blocking);
    let one_way_p50_us = floors
        .iter()
        .find(|f| f.name == at_1khz)
        .or_else(|| floors.iter().find(|f| f.name.starts_with(&any_rate)))
        .map(|f| f.summary.p50_us)
        .unwrap_or(f64::NAN);
    Ok(Throughput {
        periods,
        stack_periods_per_s: periods as f64 / stack_s,
        simulate_periods_per_s: periods as f64 / sim_s,
        three_hop_floor_periods_per_s: 1e6 / (3.0 * one_way_p50_us),
        model_steps: Vec::new(),
    })
}

/// Swap-section rounds (alternated pairs of runs with and without swaps).
pub const SWAP_ROUNDS: usize = 3;
/// Periods after a swap request in which the swap's misses are counted.
pub const SWAP_WINDOW_PERIODS: u64 = 50;
/// A swap every this many seconds.
pub const SWAP_EVERY_S: f64 = 0.5;

/// Joint `j`'s `k`-th law of the swap runs: same-law and cross-law swaps in turn, from
/// law (24): (24) → (24), → (33), (33) → (33), → (24).
fn swap_law(k: usize) -> LawKind {
    [
        LawKind::Pbvc1,
        LawKind::Pbvc2,
        LawKind::Pbvc2,
        LawKind::Pbvc1,
    ][k % 4]
}

/// The swap section's `n` swaps, one every [`SWAP_EVERY_S`]: between the built-in laws
/// on both joints, or, with your own controller `own` (its executable and law), joint 0
/// to it and back in turn.
fn scripted_swaps(
    n: usize,
    own: Option<&(PathBuf, edrm_config::kinds::LawId)>,
) -> Vec<edrm_config::config::ScriptedSwap> {
    (0..n)
        .map(|i| match own {
            Some((exe, law)) => edrm_config::config::ScriptedSwap {
                at_s: SWAP_EVERY_S * (i + 1) as f64,
                joint: 0,
                law: if i % 2 == 0 {
                    law.clone()
                } else {
                    LawKind::Pbvc1.into()
                },
                exec: (i % 2 == 0).then(|| exe.clone()),
            },
            None => edrm_config::config::ScriptedSwap {
                at_s: SWAP_EVERY_S * (i + 1) as f64,
                joint: i % 2,
                law: swap_law(i / 2).into(),
                exec: None,
            },
        })
        .collect()
}

pub(super) fn swap_bench(
    id: &str,
    out: &Path,
    seconds: f64,
    rounds: usize,
    args: &BenchArgs,
) -> anyhow::Result<SwapBench> {
    let n = ((seconds - SWAP_EVERY_S) / SWAP_EVERY_S).floor().max(1.0) as usize;
    // Your own controller: its law, asked once (`EXE --describe`).
    let own = match &args.swap_exec {
        Some(exe) => {
            let exe = std::path::absolute(exe)?;
            let (law, _) = controller::sdk::describe(&exe)?;
            Some((exe, law))
        }
        None => None,
    };
    let mut runs = Vec::new();
    for round in 0..rounds {
        // A B, B A, A B: the host drifts within minutes.
        let order = if round % 2 == 0 {
            [false, true]
        } else {
            [true, false]
        };
        for with in order {
            let tag = if with { "swaps" } else { "plain" };
            let mut cfg = stack_config(
                &format!("{id}-sw{round}{}", u8::from(with)),
                1000,
                2,
                WakeMode::Blocking,
                seconds,
                args,
            );
            if let Some((exe, law)) = &own {
                if args.swap_exec_spares_only {
                    cfg.failover.spares_exec = vec![exe.clone()];
                } else {
                    cfg.joints[1].exec = Some(exe.clone());
                    cfg.joints[1].law = law.clone();
                }
            }
            if with {
                cfg.swaps = scripted_swaps(n, own.as_ref());
            }
            let cfg = flags::validate(cfg)?;
            let dir = out.join(format!("swap-{round}-{tag}"));
            let o = run_stack(&cfg, &dir, &StackOptions::default())?;
            runs.push(swap_run(&o, &dir, with, round, cfg.joints())?);
            interrupted()?;
        }
    }
    Ok(SwapBench::of(runs))
}

/// One run of the swap section, from its counters and `misses.csv`.
fn swap_run(
    o: &runtime::stack::run::StackOutcome,
    dir: &Path,
    with: bool,
    round: usize,
    joints: usize,
) -> anyhow::Result<SwapRun> {
    let text = std::fs::read_to_string(dir.join("misses.csv"))
        .with_context(|| format!("reading {}/misses.csv", dir.display()))?;
    let missed: Vec<u64> = ipc_types::run_files::read_misses_csv(&text)
        .map_err(|e| anyhow::anyhow!("{}/misses.csv: {e}", dir.display()))?
        .into_keys()
        .collect();
    let swaps: Vec<SwapTiming> = o
        .counters
        .roles
        .swaps
        .iter()
        .map(|s| SwapTiming {
            same_law: s.from_law.as_ref() == Some(&s.to_law),
            from_spare: s.from_spare,
            first_answer_ms: s.first_answer_ms,
            vetted_ms: s.vetted_ms,
            request_to_active_ms: s.request_to_active_ms,
            old_gone_ms: s.old_gone_ms,
            misses_in_window: missed
                .iter()
                .filter(|&&m| (s.requested_seq..s.requested_seq + SWAP_WINDOW_PERIODS).contains(&m))
                .count() as u64,
        })
        .collect();
    Ok(SwapRun {
        round,
        joints,
        with_swaps: with,
        periods: o.counters.periods_recorded,
        misses: o.counters.deadline_misses,
        miss_fraction: o.counters.deadline_miss_fraction,
        refused: o.counters.roles.refused_swaps.len(),
        loop_: o.latency.loop_.summary(),
        swaps,
    })
}
