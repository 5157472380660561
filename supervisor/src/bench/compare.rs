//! The stack's deadline misses against the two floors of the same invocation, in
//! interleaved rounds: the timer floor (what the machine forces on a perfect loop) and
//! the topology floor (what the process topology costs), then the stack.

use super::topology::{self, TopologyResult};
use crate::latency::Hop;
use crate::stack::run::{run_stack, StackOptions};
use ipc_types::config::{ClockMode, ValidConfig};
use serde::Serialize;
use std::collections::BTreeMap;
use std::path::Path;

/// The timer floor of one round.
#[derive(Debug, Clone, Serialize)]
pub struct TimerRound {
    /// `cyclictest` or `built-in`
    pub source: String,
    /// Wake-ups later than the period minus the stack's loop p50 of the same round
    /// (the miss floor: a perfect loop of that median would miss these)
    pub miss_floor_fraction: f64,
    /// The threshold used [µs]
    pub threshold_us: f64,
    /// Wake-up lateness p99 [µs]
    pub p99_us: f64,
    /// Largest wake-up lateness [µs]
    pub max_us: f64,
}

/// The stack's run of one round.
#[derive(Debug, Clone, Serialize)]
pub struct StackRound {
    /// Deadline misses / periods
    pub miss_fraction: f64,
    /// Of those, commands read after their deadline
    pub late_commands: u64,
    /// Longest burst of consecutive misses [periods]
    pub longest_burst: u64,
    /// Bursts of consecutive misses
    pub bursts: u64,
    /// Longest burst the plant's own timer does not explain [periods]
    pub longest_burst_not_timer: u64,
    /// State published → command read by the plant [µs]
    pub loop_p50_us: f64,
    /// The same, p99 [µs]
    pub loop_p99_us: f64,
    /// Plant wake-up lateness p99 [µs]
    pub wake_p99_us: f64,
    /// Missed periods by cause
    pub miss_causes: BTreeMap<&'static str, u64>,
    /// RMS e per joint over the whole run [rad]
    pub rms_error_rad: Vec<f64>,
    /// (RMS e − lockstep RMS e) / lockstep RMS e of the joint where it is largest in
    /// magnitude (signed)
    pub rms_vs_lockstep: f64,
}

/// The relative difference of `rms` from `lockstep`, joint by joint, with the largest
/// magnitude (signed).
fn worst_relative(rms: &[f64], lockstep: &[f64]) -> f64 {
    rms.iter()
        .zip(lockstep)
        .map(|(a, b)| (a - b) / b)
        .fold(0.0, |m: f64, v| if v.abs() > m.abs() { v } else { m })
}

/// One interleaved round.
#[derive(Debug, Clone, Serialize)]
pub struct Round {
    /// Timer floor
    pub timer: TimerRound,
    /// Topology floor
    pub topology: Option<TopologyResult>,
    /// The stack (none if the run failed)
    pub stack: Option<StackRound>,
}

/// Medians over the rounds, and the spread (min, max) of the ratios.
#[derive(Debug, Clone, Serialize)]
pub struct Verdict {
    /// Median stack miss fraction
    pub stack_miss: f64,
    /// Median miss floor
    pub miss_floor: f64,
    /// Median topology-floor miss fraction
    pub topology_miss: f64,
    /// Per round: stack miss / miss floor (∞ when the floor is 0 and the stack missed)
    pub stack_over_floor: Vec<f64>,
    /// Per round: topology miss / miss floor
    pub topology_over_floor: Vec<f64>,
    /// Rounds meeting "stack ≤ 2 × miss floor, or within 0.3 percentage points of it"
    pub rounds_within_bound: usize,
    /// The invocation's verdict: the median stack miss fraction meets that bound against
    /// the median miss floor
    pub meets_bound: bool,
    /// Median over rounds of the relative RMS e difference against lockstep (max over
    /// joints)
    pub median_rms_vs_lockstep: f64,
    /// Worst (over rounds) relative RMS e difference against lockstep, max over joints
    pub worst_rms_vs_lockstep: f64,
    /// Rounds whose timer floor had no wake-up later than 2 periods
    pub calm_rounds: usize,
    /// Longest burst over those calm rounds [periods]
    pub longest_burst_calm: u64,
    /// Longest burst over all rounds that the plant's own timer does not explain
    pub longest_burst_not_timer: u64,
}

/// The comparison at one rate.
#[derive(Debug, Clone, Serialize)]
pub struct Comparison {
    /// Control rate [Hz]
    pub rate_hz: u32,
    /// Joints
    pub joints: usize,
    /// RMS e per joint of the same configuration in lockstep [rad]
    pub lockstep_rms_error_rad: Vec<f64>,
    /// The rounds, in order
    pub rounds: Vec<Round>,
    /// Summary
    pub verdict: Verdict,
    #[serde(skip)]
    pub(crate) last_stack: Option<super::StackCase>,
}

fn median(mut v: Vec<f64>) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// The fraction of `hop`'s values above `threshold_ns`.
pub fn fraction_above(hop: &Hop, threshold_ns: u64) -> f64 {
    let h = &hop.hist;
    if h.is_empty() {
        return 0.0;
    }
    let below = h.count_between(0, threshold_ns);
    (h.len() - below.min(h.len())) as f64 / h.len() as f64
}

/// Whether a stack miss fraction meets the bound against its miss floor.
pub fn within_bound(stack: f64, floor: f64) -> bool {
    stack <= 2.0 * floor || stack - floor <= 0.003
}

/// Runs `rounds` interleaved rounds of `cfg` (realtime) and one lockstep run of it.
pub fn run(
    cfg: &ValidConfig,
    rounds: usize,
    rt_priority: Option<u8>,
    out: &Path,
) -> anyhow::Result<Comparison> {
    let period = cfg.period_ns();
    let core = ipc_types::os::rt::core_of(cfg, ipc_types::os::rt::Role::Plant);
    let mut ls = cfg.clone().into_inner();
    ls.mode = ClockMode::Lockstep;
    ls.run_id = format!("{}-ls", cfg.run_id);
    let ls = crate::cli::validate(ls)?;
    let lockstep =
        super::isolated(|| run_stack(&ls, &out.join("lockstep"), &StackOptions::default()))?;
    let lockstep_rms = lockstep.metrics.rms_error_rad.clone();
    let mut out_rounds = Vec::new();
    let mut last_stack = None;
    for r in 0..rounds {
        ipc_types::say!(
            "bench: {} Hz round {}/{rounds}: timer floor, topology floor, stack ({} s each)",
            cfg.rate_hz,
            r + 1,
            cfg.duration_s
        );
        let timer_hop = super::builtin_timer(period, cfg.duration_s, rt_priority, core);
        let source = "built-in, no skipped periods".to_string();
        let mut tcfg = cfg.clone().into_inner();
        tcfg.run_id = format!("{}-topo{r}", cfg.run_id);
        let tcfg = crate::cli::validate(tcfg)?;
        let topo = super::isolated(|| topology::run(&tcfg, &out.join(format!("topology-{r}"))));
        let topo = match topo {
            Ok(t) => Some(t),
            Err(e) => {
                ipc_types::alarm!("bench: topology floor failed ({e:#})");
                None
            }
        };
        let mut scfg = cfg.clone().into_inner();
        scfg.run_id = format!("{}-r{r}", cfg.run_id);
        let scfg = crate::cli::validate(scfg)?;
        let stack = super::isolated(|| {
            run_stack(
                &scfg,
                &out.join(format!("stack-{r}")),
                &StackOptions::default(),
            )
        });
        let (stack, loop_p50_ns) = match stack {
            Ok(o) => {
                let l = &o.latency;
                let loop_p50 = l.loop_.hist.value_at_quantile(0.5);
                let c = &o.counters;
                let round = StackRound {
                    miss_fraction: c.deadline_miss_fraction,
                    late_commands: c.late_commands,
                    longest_burst: c.miss_bursts.longest,
                    bursts: c.miss_bursts.bursts,
                    longest_burst_not_timer: c.longest_burst_not_timer,
                    loop_p50_us: loop_p50 as f64 / 1000.0,
                    loop_p99_us: l.loop_.hist.value_at_quantile(0.99) as f64 / 1000.0,
                    wake_p99_us: l.wake_late.hist.value_at_quantile(0.99) as f64 / 1000.0,
                    miss_causes: c.miss_causes.clone(),
                    rms_vs_lockstep: worst_relative(&o.metrics.rms_error_rad, &lockstep_rms),
                    rms_error_rad: o.metrics.rms_error_rad.clone(),
                };
                last_stack = Some(super::StackCase::from_outcome(cfg, o));
                (Some(round), loop_p50)
            }
            Err(e) => {
                if ipc_types::os::signals::termination_requested() {
                    return Err(e);
                }
                ipc_types::alarm!("bench: stack run failed ({e:#})");
                (
                    None,
                    topo.as_ref()
                        .map(|t| (t.loop_p50_us * 1000.0) as u64)
                        .unwrap_or(0),
                )
            }
        };
        let threshold = period.saturating_sub(loop_p50_ns);
        let s = timer_hop.summary();
        out_rounds.push(Round {
            timer: TimerRound {
                source,
                miss_floor_fraction: fraction_above(&timer_hop, threshold),
                threshold_us: threshold as f64 / 1000.0,
                p99_us: s.p99_us,
                max_us: s.max_us,
            },
            topology: topo,
            stack,
        });
    }
    let verdict = verdict(&out_rounds, period);
    Ok(Comparison {
        rate_hz: cfg.rate_hz,
        joints: cfg.joints(),
        lockstep_rms_error_rad: lockstep_rms,
        rounds: out_rounds,
        verdict,
        last_stack,
    })
}

fn ratio(a: f64, b: f64) -> f64 {
    if b > 0.0 {
        a / b
    } else if a > 0.0 {
        f64::INFINITY
    } else {
        1.0
    }
}

fn verdict(rounds: &[Round], period_ns: u64) -> Verdict {
    let floor = |r: &Round| r.timer.miss_floor_fraction;
    let stack = |r: &Round| r.stack.as_ref().map(|s| s.miss_fraction).unwrap_or(1.0);
    let topo = |r: &Round| r.topology.as_ref().map(|t| t.miss_fraction).unwrap_or(1.0);
    let calm: Vec<&Round> = rounds
        .iter()
        .filter(|r| r.timer.max_us * 1000.0 <= 2.0 * period_ns as f64)
        .collect();
    let rms_delta: Vec<f64> = rounds
        .iter()
        .filter_map(|r| r.stack.as_ref())
        .map(|s| s.rms_vs_lockstep.abs())
        .collect();
    let worst_rms = rms_delta.iter().copied().fold(0.0, f64::max);
    let stack_miss = median(rounds.iter().map(stack).collect());
    let miss_floor = median(rounds.iter().map(floor).collect());
    Verdict {
        stack_miss,
        miss_floor,
        meets_bound: within_bound(stack_miss, miss_floor),
        median_rms_vs_lockstep: median(rms_delta),
        topology_miss: median(rounds.iter().map(topo).collect()),
        stack_over_floor: rounds.iter().map(|r| ratio(stack(r), floor(r))).collect(),
        topology_over_floor: rounds.iter().map(|r| ratio(topo(r), floor(r))).collect(),
        rounds_within_bound: rounds
            .iter()
            .filter(|r| within_bound(stack(r), floor(r)))
            .count(),
        worst_rms_vs_lockstep: worst_rms,
        calm_rounds: calm.len(),
        longest_burst_not_timer: rounds
            .iter()
            .filter_map(|r| r.stack.as_ref())
            .map(|s| s.longest_burst_not_timer)
            .max()
            .unwrap_or(0),
        longest_burst_calm: calm
            .iter()
            .filter_map(|r| r.stack.as_ref())
            .map(|s| s.longest_burst)
            .max()
            .unwrap_or(0),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_bound_is_twice_the_floor_or_three_tenths_of_a_point() {
        assert!(within_bound(0.002, 0.001));
        assert!(!within_bound(0.0045, 0.001));
        // Near zero floors: 0.3 percentage points of slack.
        assert!(within_bound(0.003, 0.0));
        assert!(!within_bound(0.0031, 0.0));
    }

    #[test]
    fn fraction_above_counts_the_tail() {
        let mut h = Hop::new("t");
        for v in [100, 200, 300, 900_000, 2_000_000] {
            h.record(v);
        }
        assert!((fraction_above(&h, 800_000) - 0.4).abs() < 1e-12);
        assert_eq!(fraction_above(&Hop::new("empty"), 1), 0.0);
    }
}
