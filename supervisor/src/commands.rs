//! The subcommands' bodies, kept out of `main.rs` so that `main` only parses and maps
//! errors to exit codes.

use crate::cli::{Given, RunArgs, StackArgs};
use crate::{paper, record, simulate};
use anyhow::Context;
use ipc_types::config::ValidConfig;

/// `supervisor simulate [--paper]`.
pub fn simulate(args: &RunArgs, paper_cases: bool, given: &Given) -> anyhow::Result<()> {
    if paper_cases {
        let base = RunArgs {
            disturbance: crate::cli::DisturbanceArg::None,
            chirp_amplitude: None,
            chirp_f0: None,
            chirp_f1: None,
            ..args.clone()
        }
        .to_config(given)?;
        let (table, results) = paper::run(&base, args.chirp(), &args.out)?;
        ipc_types::tell_raw!("{table}");
        let mut chirp_cases = Vec::new();
        for r in &results {
            let dir = args.out.join(&r.name);
            crate::figures::plot_run(&dir)?;
            if !matches!(r.disturbance, ipc_types::config::Disturbance::None) {
                chirp_cases.push((format!("law {} ({})", r.law.equation(), r.law.name()), dir));
            }
        }
        let cmp = crate::figures::plot_comparison(&args.out, &chirp_cases)?;
        ipc_types::tell!(
            "drew {}/<case>/figures/*.svg and {}",
            args.out.display(),
            cmp.display()
        );
        ipc_types::tell!(
            "\nwrote {}/<case>/ and {}/paper.json",
            args.out.display(),
            args.out.display()
        );
        return Ok(());
    }
    let cfg = crate::cli::validate(args.to_config(given)?)?;
    let o = simulate::simulate(&cfg)?;
    record::write_run(&args.out, &cfg, &o.trace, &o.metrics, &[])
        .with_context(|| format!("writing the run's files to {}", args.out.display()))?;
    let m = &o.metrics;
    ipc_types::tell!(
        "{} {} ({:?}): {} periods; {}; wrote {}",
        cfg.laws_name(),
        cfg.scenario.name(),
        cfg.disturbance,
        m.periods,
        m.summary(),
        args.out.display()
    );
    if args.plot {
        plot(&args.out)?;
    }
    Ok(())
}

/// `supervisor plot DIR`, and `--plot`: draws the run's figures, says where.
pub fn plot(dir: &std::path::Path) -> anyhow::Result<()> {
    let files = crate::figures::plot_run(dir)?;
    ipc_types::tell!(
        "drew {} figures into {}: {}",
        files.len(),
        dir.join("figures").display(),
        files
            .iter()
            .filter_map(|f| f.file_name().map(|n| n.to_string_lossy().into_owned()))
            .collect::<Vec<_>>()
            .join(", ")
    );
    Ok(())
}

/// `supervisor run`.
pub fn run(args: &RunArgs, stack: &StackArgs, given: &Given) -> anyhow::Result<()> {
    let cfg = effective(args, stack, given)?;
    ipc_types::os::signals::install();
    let opts = crate::stack::run::StackOptions {
        inject: stack.inject.clone(),
        record: stack.record.clone(),
        telemetry_hz: match stack.telemetry_hz {
            Some(hz) if !(1.0..=100.0).contains(&hz) => anyhow::bail!(
                "--telemetry-hz {hz} is invalid: give 1 to 100 snapshots per second (the default is 10)"
            ),
            hz => hz,
        },
    };
    let o = crate::stack::run::run_stack(&cfg, &args.out, &opts)?;
    let c = &o.counters;
    let m = &o.metrics;
    if cfg.mode == ipc_types::config::ClockMode::Realtime {
        ipc_types::tell_raw!("{}", crate::latency::table(&o.latency.summaries()));
    }
    let v = &c.verdict;
    let word = match v.ending {
        crate::verdict::Ending::Completed => "completed".to_string(),
        _ => format!("COMPLETED WITH FAULTS ({})", v.faults.join("; ")),
    };
    ipc_types::tell!(
        "{word}: {} {} {:?} run {}: {} periods; deadline misses {} ({:.4}%); rejected commands {}; lost states {}; {}; wrote {}",
        cfg.laws_name(),
        cfg.scenario.name(),
        cfg.mode,
        cfg.run_id,
        c.periods_recorded,
        c.deadline_misses,
        100.0 * c.deadline_miss_fraction,
        c.rejected_commands,
        c.lost_states,
        m.summary(),
        args.out.display()
    );
    if args.plot {
        plot(&args.out)?;
    }
    if v.ending != crate::verdict::Ending::Completed {
        return Err(anyhow::Error::new(Faulted(v.faults.join("; "))));
    }
    Ok(())
}

/// The validated configuration of `run` (and `config --print`): the stack file, the
/// `--set` edits and the typed flags.
pub fn effective(args: &RunArgs, stack: &StackArgs, given: &Given) -> anyhow::Result<ValidConfig> {
    let mut cfg = args.to_config(given)?;
    stack.apply(&mut cfg, given);
    crate::cli::validate(cfg)
}

/// `supervisor config --print`: the effective configuration as a stack file.
pub fn print_config(args: &RunArgs, stack: &StackArgs, given: &Given) -> anyhow::Result<()> {
    let cfg = effective(args, stack, given)?;
    ipc_types::tell_raw!("{}", crate::stackfile::to_toml(&cfg)?);
    Ok(())
}

/// A run that ran every period but with faults (exit status 3); the closing line has
/// been printed.
#[derive(Debug, thiserror::Error)]
#[error("the run completed with faults: {0}")]
pub struct Faulted(pub String);

/// `supervisor replay`: runs the replay and says what it found; a difference beyond
/// `--tolerance` is a failure (exit status 1).
pub fn replay(args: &crate::replay::ReplayArgs) -> anyhow::Result<()> {
    let c = crate::replay::run(args)?;
    let first = match c.first_divergence {
        None => "no divergence".to_string(),
        Some((seq, t, a, b)) => format!(
            "first divergence at state {seq} (t = {t:.3} s): recorded {a:.6e}, replayed {b:.6e}"
        ),
    };
    let line = format!(
        "replayed joint {} of {}: {} periods compared; max |difference| {:.6e}, RMS {:.6e}; {first}; wrote {}",
        args.joint,
        args.file.display(),
        c.compared,
        c.max_abs_diff,
        c.rms_diff,
        args.out.display()
    );
    if c.compared == 0 {
        anyhow::bail!("{line}: nothing to compare (no period of this joint driven by its controller in charge)");
    }
    match args.tolerance {
        // max_abs_diff is never NaN (a NaN answer counts as ∞).
        Some(tol) if c.max_abs_diff > tol => {
            ipc_types::tell!("{line}");
            Err(anyhow::Error::new(ToleranceExceeded(format!(
                "the difference {:.6e} exceeds --tolerance {tol}",
                c.max_abs_diff
            ))))
        }
        _ => {
            ipc_types::tell!("{line}");
            Ok(())
        }
    }
}

/// A replay whose difference exceeds `--tolerance` (exit status 1).
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct ToleranceExceeded(pub String);
