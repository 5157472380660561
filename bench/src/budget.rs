//! `supervisor budget`: how much latency each law tolerates on this arm. The paper's
//! tracking experiment with the chirp disturbance is run in process (`simulate`) with
//! an emulated delay from each state to its command's action (`plant::actuation`), from
//! 0 up, for laws (24), (33) and (45):
//!
//! - the curve of RMS e (equation (44), the worse joint) against the delay;
//! - the **doubling delay**: the smallest delay whose RMS e is twice that at zero
//!   delay, found on a doubling grid (¼ period, ½, 1, 2, 4, …) and refined by bisection
//!   to `--resolution-us`;
//! - the **breakdown delay**, found the same way: the smallest delay at which the run
//!   diverges or its RMS e is ten times that at zero delay (the loop has gone
//!   unstable, or oscillates at the voltage limit);
//! - RMS e under a seeded uniform jitter of ½, 1, 2 and 3 periods (no fixed delay).
//!
//! The search assumes the error grows with the delay between grid points, which the
//! curve shows; it reports the first crossing it finds. Every run is deterministic:
//! the same flags give the same table.

use anyhow::Context;
use edrm_config::config::{Disturbance, LatencyEmulation, LawKind, RunConfig, Scenario};
use runtime::simulate::{simulate, SimulateError};
use serde::Serialize;
use std::fmt::Write as _;
use std::path::PathBuf;

/// Flags of `supervisor budget`.
#[derive(Debug, Clone, clap::Args)]
pub struct BudgetArgs {
    /// The laws (comma-separated): pbvc1 (24), pbvc2 (33), torque (45).
    #[arg(long, value_delimiter = ',', default_value = "pbvc1,pbvc2,torque")]
    pub laws: Vec<LawKind>,
    /// Control rate [Hz].
    #[arg(long, default_value_t = 1000)]
    pub rate_hz: u32,
    /// Run length [s] (the paper's 15 s; RMS over 5 s to the end).
    #[arg(long, default_value_t = 15.0)]
    pub duration: f64,
    /// Resolution of the doubling and breakdown delays [µs].
    #[arg(long, default_value_t = 1.0)]
    pub resolution_us: f64,
    /// Longest delay searched [periods] (at most 1000).
    #[arg(long, default_value_t = 1000.0)]
    pub max_delay_periods: f64,
    /// A realtime run's directory (its `periods.csv`): its measured tick → command
    /// arrival p50 and p99 are marked on the figure and given in the table.
    #[arg(long, value_name = "DIR")]
    pub marks: Option<PathBuf>,
    /// Where `budget.json`, `budget.svg` and `budget.png` go.
    #[arg(long, default_value = "budget")]
    pub out: PathBuf,
    /// A stack file whose arm, motors and gains are swept in place of the paper's
    /// two-link arm (its URDF's, e.g. `examples/ur5-pbvc1.toml`); the sweep still sets
    /// the law, the scenario (tracking), the chirp, the rate and the duration.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// The stack file read (set by `run` from `config`).
    #[arg(skip)]
    pub file: Option<RunConfig>,
}

/// One run of the sweep.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct Point {
    /// Emulated delay [µs]
    pub delay_us: f64,
    /// Jitter span [µs]
    pub jitter_us: f64,
    /// RMS e of the worse joint over the window [rad]; none: the state diverged
    pub rms_rad: Option<f64>,
    /// The largest |e| of either joint over the RMS window [rad]; none: diverged
    pub max_abs_rad: Option<f64>,
}

impl Point {
    /// The point of a run at `delay_us` and `jitter_us` that gave `errors`.
    fn of(delay_us: f64, jitter_us: f64, errors: Option<(f64, f64)>) -> Self {
        Point {
            delay_us,
            jitter_us,
            rms_rad: errors.map(|e| e.0),
            max_abs_rad: errors.map(|e| e.1),
        }
    }
}

/// One law's budget.
#[derive(Debug, Clone, Serialize)]
pub struct LawBudget {
    /// The law's name
    pub law: String,
    /// Its equation in the paper
    pub equation: String,
    /// RMS e at zero delay [rad]
    pub rms_at_zero_rad: f64,
    /// The largest |e| at zero delay, and at the doubling delay [rad]
    pub max_abs_at_zero_and_doubling_rad: [Option<f64>; 2],
    /// The smallest delay doubling it [µs] (none within the search)
    pub doubling_delay_us: Option<f64>,
    /// The smallest delay at which the run diverges or its RMS e is 10× [µs]
    pub breakdown_delay_us: Option<f64>,
    /// The fixed-delay curve, by delay
    pub curve: Vec<Point>,
    /// Uniform jitter (seed 1), no fixed delay
    pub jitter: Vec<Point>,
}

/// What a sweep found.
#[derive(Debug, Clone, Serialize)]
pub struct Budget {
    /// Control rate [Hz]
    pub rate_hz: u32,
    /// Resolution of the searched delays [µs]
    pub resolution_us: f64,
    /// Longest delay searched [µs]
    pub max_delay_us: f64,
    /// The window RMS e is taken over [s]
    pub rms_window_s: [f64; 2],
    /// The measured tick → arrival p50 and p99 of `--marks` [µs]
    pub measured_p50_p99_us: Option<[f64; 2]>,
    /// Per law
    pub laws: Vec<LawBudget>,
}

/// The finest `--resolution-us`: the emulated delays are nanoseconds, and a bisection
/// below float spacing never ends (issue 36 #13: `1e-300` ran 85 s of CPU).
pub const MIN_RESOLUTION_US: f64 = 0.001;

/// The factor of RMS e at zero delay that defines the doubling delay.
pub const DOUBLING: f64 = 2.0;
/// The factor that defines the breakdown delay.
pub const BREAKDOWN: f64 = 10.0;

/// The paper's tracking run of `law` with the chirp, at `rate_hz` for `duration_s`,
/// on the arm, motors and gains of `file` where given.
pub fn base_config(
    law: LawKind,
    rate_hz: u32,
    duration_s: f64,
    file: Option<&RunConfig>,
) -> RunConfig {
    let mut cfg = match file {
        Some(f) => {
            let mut c = f.clone();
            c.scenario = Scenario::Tracking;
            c.set_law(law);
            c.swaps.clear();
            c.rms_window_s = RunConfig::paper(Scenario::Tracking, law).rms_window_s;
            c
        }
        None => RunConfig::paper(Scenario::Tracking, law),
    };
    cfg.mode = edrm_config::config::ClockMode::Lockstep;
    cfg.rate_hz = rate_hz;
    cfg.substeps = edrm_config::config::defaults::substeps_for(rate_hz);
    cfg.duration_s = duration_s;
    cfg.disturbance = Disturbance::Chirp {
        amplitude: edrm_config::presets::CHIRP_AMPLITUDE,
        f0_hz: edrm_config::presets::CHIRP_F0_HZ,
        f1_hz: edrm_config::presets::CHIRP_F1_HZ,
    };
    if duration_s <= cfg.rms_window_s[0] {
        cfg.rms_window_s = [0.0, duration_s];
    }
    cfg
}

/// (RMS e of the worse joint, largest |e| of either joint over the RMS window) [rad]
/// with `delay_us` + U[0, `jitter_us`) (seed 1); none when the state diverged.
pub fn errors_with(
    base: &RunConfig,
    delay_us: f64,
    jitter_us: f64,
) -> anyhow::Result<Option<(f64, f64)>> {
    let mut cfg = base.clone();
    if delay_us > 0.0 || jitter_us > 0.0 {
        let mut e = LatencyEmulation::fixed(delay_us);
        e.jitter_us = jitter_us;
        cfg.actuation.emulate = Some(e);
    }
    let valid = cfg
        .into_valid()
        .map_err(|e| anyhow::anyhow!("the sweep's configuration: {e}"))?;
    match simulate(&valid) {
        Ok(o) => {
            let [from, to] = o.metrics.rms_window_s;
            let n = o.trace.joints;
            let max = o
                .trace
                .rows
                .iter()
                .filter(|r| r.t_s >= from && r.t_s <= to)
                .flat_map(|r| (0..n).map(move |j| (r.q_rad[j] - r.qd_rad[j]).abs()))
                .fold(0.0, f64::max);
            let rms = o.metrics.rms_error_rad.iter().copied().fold(0.0, f64::max);
            Ok(Some((rms, max)))
        }
        Err(SimulateError::Diverged { .. }) => Ok(None),
        Err(e) => Err(e.into()),
    }
}

/// The smallest delay in (0, `max_us`] at which `past(rms(delay))` holds (a diverged
/// run, `rms` none, counts as past), on a doubling grid from `first_us` refined by
/// bisection to `resolution_us`; the points run on the way go into `curve`.
fn search(
    errors: impl Fn(f64) -> anyhow::Result<Option<(f64, f64)>>,
    first_us: f64,
    max_us: f64,
    resolution_us: f64,
    past: impl Fn(f64) -> bool,
    curve: &mut Vec<Point>,
) -> anyhow::Result<Option<f64>> {
    let at = |d: f64, curve: &mut Vec<Point>| -> anyhow::Result<bool> {
        let r = errors(d)?;
        curve.push(Point::of(d, 0.0, r));
        Ok(r.is_none_or(|(rms, _)| past(rms)))
    };
    let (mut lo, mut hi) = (0.0, first_us.min(max_us));
    loop {
        if at(hi, curve)? {
            break;
        }
        if hi >= max_us {
            return Ok(None);
        }
        lo = hi;
        hi = (hi * 2.0).min(max_us);
    }
    while hi - lo > resolution_us {
        let mid = 0.5 * (lo + hi);
        if mid <= lo || mid >= hi {
            // Float spacing: nothing lies between.
            break;
        }
        if at(mid, curve)? {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    Ok(Some(hi))
}

/// One law's budget.
pub fn law_budget(law: LawKind, args: &BudgetArgs) -> anyhow::Result<LawBudget> {
    let base = base_config(law, args.rate_hz, args.duration, args.file.as_ref());
    let period_us = 1e6 / args.rate_hz as f64;
    let max_us = args.max_delay_periods.min(1000.0) * period_us;
    let zero = errors_with(&base, 0.0, 0.0)?
        .with_context(|| format!("law {}: diverged without delay", law.name()))?;
    let rms0 = zero.0;
    let mut curve = vec![Point::of(0.0, 0.0, Some(zero))];
    let first = 0.25 * period_us;
    let res = args.resolution_us;
    let run = |d: f64| errors_with(&base, d, 0.0);
    let doubling = search(
        run,
        first,
        max_us,
        res,
        |r| r >= DOUBLING * rms0,
        &mut curve,
    )?;
    let breakdown = search(
        run,
        first,
        max_us,
        res,
        |r| r >= BREAKDOWN * rms0,
        &mut curve,
    )?;
    curve.sort_by(|a, b| a.delay_us.total_cmp(&b.delay_us));
    curve.dedup_by(|a, b| a.delay_us == b.delay_us);
    let jitter = [0.5, 1.0, 2.0, 3.0]
        .iter()
        .map(|f| {
            let j = f * period_us;
            errors_with(&base, 0.0, j).map(|e| Point::of(0.0, j, e))
        })
        .collect::<anyhow::Result<Vec<_>>>()?;
    let max_at = |d: Option<f64>| {
        let d = d?;
        curve.iter().find(|p| p.delay_us == d)?.max_abs_rad
    };
    Ok(LawBudget {
        law: law.name().to_string(),
        equation: law.equation().to_string(),
        rms_at_zero_rad: rms0,
        max_abs_at_zero_and_doubling_rad: [Some(zero.1), max_at(doubling)],
        doubling_delay_us: doubling,
        breakdown_delay_us: breakdown,
        curve,
        jitter,
    })
}

/// The p50 and p99 of a realtime run's tick → command arrival [µs] (`periods.csv`).
pub fn measured_marks(dir: &std::path::Path) -> anyhow::Result<[f64; 2]> {
    let mut d = plant::actuation::read_profile(dir).map_err(anyhow::Error::msg)?;
    d.sort_by(f64::total_cmp);
    let at = |q: f64| d[((d.len() - 1) as f64 * q).round() as usize] * 1e6;
    Ok([at(0.5), at(0.99)])
}

/// The flags, before anything is measured or written: every number finite and in its
/// range, a rate the sweep's runs can take, and an `--out` it can write into.
pub fn check(args: &BudgetArgs) -> anyhow::Result<()> {
    let period_us = 1e6 / args.rate_hz.max(1) as f64;
    if !(args.resolution_us.is_finite()
        && (MIN_RESOLUTION_US..=period_us).contains(&args.resolution_us))
    {
        anyhow::bail!(
            "--resolution-us {} is invalid: use {MIN_RESOLUTION_US} to {period_us} µs (one period at --rate-hz {})",
            args.resolution_us,
            args.rate_hz
        );
    }
    if !(args.duration.is_finite() && args.duration > 0.0 && args.duration <= 3600.0) {
        anyhow::bail!(
            "--duration {} is invalid: use more than 0 and at most 3600 s",
            args.duration
        );
    }
    if !(args.max_delay_periods > 0.0 && args.max_delay_periods <= 1000.0) {
        anyhow::bail!(
            "--max-delay-periods {} is invalid: use more than 0 and at most 1000",
            args.max_delay_periods
        );
    }
    for &law in &args.laws {
        let cfg = base_config(law, args.rate_hz, args.duration, args.file.as_ref());
        cfg.into_valid()
            .map_err(|e| anyhow::anyhow!("--rate-hz {} cannot be swept: {e}", args.rate_hz))?;
    }
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("--out {}: cannot create it", args.out.display()))?;
    edrm_os::host::probe_writable(&args.out)
        .with_context(|| format!("--out {}: cannot write into it", args.out.display()))?;
    Ok(())
}

/// `args` with its `--config` read (and validated: its URDF made absolute).
fn with_file(args: &BudgetArgs) -> anyhow::Result<BudgetArgs> {
    let mut args = args.clone();
    if let Some(path) = &args.config {
        let cfg = runtime::stackfile::load(Some(path), "", &[], Default::default())?;
        args.file = Some(flags::validate(cfg)?.into_inner());
    }
    Ok(args)
}

/// The whole sweep (the laws in parallel, one thread each).
pub fn run(args: &BudgetArgs) -> anyhow::Result<Budget> {
    let args = &with_file(args)?;
    check(args)?;
    let marks = args.marks.as_deref().map(measured_marks).transpose()?;
    let laws = std::thread::scope(|s| {
        let handles: Vec<_> = args
            .laws
            .iter()
            .map(|&law| s.spawn(move || law_budget(law, args)))
            .collect();
        handles
            .into_iter()
            .map(|h| {
                h.join()
                    .unwrap_or_else(|_| Err(anyhow::anyhow!("a sweep thread panicked")))
            })
            .collect::<anyhow::Result<Vec<_>>>()
    })?;
    Ok(Budget {
        rate_hz: args.rate_hz,
        resolution_us: args.resolution_us,
        max_delay_us: args.max_delay_periods * 1e6 / args.rate_hz as f64,
        rms_window_s: base_config(
            args.laws.first().copied().unwrap_or(LawKind::Pbvc1),
            args.rate_hz,
            args.duration,
            args.file.as_ref(),
        )
        .rms_window_s,
        measured_p50_p99_us: marks,
        laws,
    })
}

/// The table people read.
pub fn table(b: &Budget) -> String {
    let period_us = 1e6 / b.rate_hz as f64;
    let delay = |d: Option<f64>| match d {
        Some(us) => format!("{:.0} µs ({:.2} periods)", us, us / period_us),
        None => format!("> {:.0} µs", b.max_delay_us),
    };
    let mut s = format!(
        "Latency budget ({} Hz, tracking with the chirp, RMS e of the worse joint over {}–{} s; delays to ±{} µs)\n",
        b.rate_hz, b.rms_window_s[0], b.rms_window_s[1], b.resolution_us
    );
    let _ = writeln!(
        s,
        "{:<8} {:>12}  {:<28} {:<22} {:<28} RMS e with jitter ½/1/2/3 periods",
        "law", "RMS e rad", "RMS e doubled at", "max |e| rad: 0 / doubled", "breaks down (10×) at"
    );
    for l in &b.laws {
        let jit: Vec<String> = l
            .jitter
            .iter()
            .map(|p| p.rms_rad.map_or("diverged".into(), |r| format!("{r:.4e}")))
            .collect();
        let max = |m: Option<f64>| m.map_or("-".into(), |v| format!("{v:.3e}"));
        let [m0, md] = l.max_abs_at_zero_and_doubling_rad;
        let _ = writeln!(
            s,
            "{:<8} {:>12.4e}  {:<28} {:<22} {:<28} {}",
            format!("{} {}", l.law, l.equation),
            l.rms_at_zero_rad,
            delay(l.doubling_delay_us),
            format!("{} / {}", max(m0), max(md)),
            delay(l.breakdown_delay_us),
            jit.join(" / ")
        );
    }
    if let Some([p50, p99]) = b.measured_p50_p99_us {
        let _ = writeln!(
            s,
            "this machine's measured tick → command arrival: p50 {p50:.0} µs, p99 {p99:.0} µs"
        );
    }
    s
}

/// Runs the sweep, prints the table, writes `OUT/budget.json` and draws
/// `OUT/budget.svg` (and `.png`).
pub fn budget_command(args: &BudgetArgs) -> anyhow::Result<Budget> {
    let b = run(args)?;
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("creating {}", args.out.display()))?;
    edrm_os::tell_raw!("{}", table(&b));
    let json = args.out.join("budget.json");
    std::fs::write(&json, runtime::trace::to_json(&b))
        .with_context(|| format!("writing {}", json.display()))?;
    let curves: Vec<figures::BudgetCurve> = b
        .laws
        .iter()
        .map(|l| {
            let pts = l
                .curve
                .iter()
                .filter_map(|p| p.rms_rad.map(|r| (p.delay_us, r)))
                .collect();
            (format!("law {} ({})", l.equation, l.law), pts)
        })
        .collect();
    let svg = args.out.join("budget.svg");
    figures::plot_budget(&svg, b.rate_hz, &curves, b.measured_p50_p99_us)?;
    edrm_os::tell!("wrote {} and {}", json.display(), svg.display());
    Ok(b)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_search_finds_the_first_crossing_to_its_resolution_or_says_none() {
        // An error that grows past 2 at 1234.5 µs and diverges from 5000 µs.
        let rms = |d: f64| Ok((d < 5000.0).then_some((1.0 + d / 1234.5, 0.0)));
        let mut curve = Vec::new();
        let d = search(rms, 250.0, 1e6, 1.0, |r| r >= 2.0, &mut curve)
            .unwrap()
            .unwrap();
        assert!((1234.5..=1235.5).contains(&d), "{d}");
        // The grid went 250, 500, 1000, 2000, then bisected [1000, 2000].
        assert_eq!(
            curve[..4].iter().map(|p| p.delay_us).collect::<Vec<_>>(),
            [250.0, 500.0, 1000.0, 2000.0]
        );
        // A diverged run counts as past the bound.
        let d = search(rms, 250.0, 1e6, 1.0, |r| r >= 100.0, &mut Vec::new())
            .unwrap()
            .unwrap();
        assert!((5000.0..=5001.0).contains(&d), "{d}");
        // Nothing within the search: none.
        let flat = |_: f64| Ok(Some((1.0, 1.0)));
        assert_eq!(
            search(flat, 250.0, 4000.0, 1.0, |r| r >= 2.0, &mut Vec::new()).unwrap(),
            None
        );
    }
}
