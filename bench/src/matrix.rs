//! The stack cases of a bench: rates × joints × wake modes, each a configuration built
//! and validated the one way (`cli::validate`), plus lockstep throughput and swaps.

use super::*;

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
    cfg.run_id = run_id.to_string();
    cfg.swaps.clear();
    cfg.mode = ClockMode::Realtime;
    cfg.rate_hz = rate_hz;
    cfg.duration_s = duration_s;
    cfg.rms_window_s = [0.0, duration_s];
    // Keep RK4 sub-steps at 100 µs whatever the rate, so the plant's compute time does
    // not grow with the rate.
    cfg.substeps = (10_000 / rate_hz.max(1)).max(1);
    cfg.joints = match file_joints {
        Some(file) => (0..joints)
            .map(|j| file.get(j).or(file.last()).cloned())
            .collect::<Option<_>>()
            .unwrap_or_default(),
        None => ipc_types::config::paper_joints(
            Scenario::Tracking,
            cfg.builtin_law_of(0).unwrap_or(LawKind::Pbvc1),
            joints,
        ),
    };
    cfg.wake = wake;
    cfg.spin_budget_us = args.spin_budget_us.min(1_000_000 / rate_hz / 2).max(1);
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
    let one_way_p50_us = floors
        .iter()
        .find(|f| f.name == super::floors::ipc_floor_name(WakeMode::Blocking, 1000))
        .map(|f| f.summary.p50_us)
        .unwrap_or(f64::NAN);
    Ok(Throughput {
        periods,
        stack_periods_per_s: periods as f64 / stack_s,
        simulate_periods_per_s: periods as f64 / sim_s,
        three_hop_floor_periods_per_s: 1e6 / (3.0 * one_way_p50_us),
    })
}

pub(super) fn swap_bench(
    id: &str,
    out: &Path,
    seconds: f64,
    args: &BenchArgs,
) -> anyhow::Result<SwapBench> {
    let plain = flags::validate(stack_config(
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
            exec: None,
        })
        .collect();
    let with = flags::validate(with)?;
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
