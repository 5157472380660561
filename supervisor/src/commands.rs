//! The subcommands' bodies, kept out of `main.rs` so that `main` only parses and maps
//! errors to exit codes.

use crate::cli::{RunArgs, StackArgs};
use crate::{paper, record, simulate};
use anyhow::Context;

/// `supervisor simulate [--paper]`.
pub fn simulate(args: &RunArgs, paper_cases: bool) -> anyhow::Result<()> {
    if paper_cases {
        let base = RunArgs {
            disturbance: crate::cli::DisturbanceArg::None,
            chirp_amplitude: None,
            chirp_f0: None,
            chirp_f1: None,
            ..args.clone()
        }
        .to_config()?;
        let (table, _) = paper::run(&base, args.chirp(), &args.out)?;
        ipc_types::tell_raw!("{table}");
        ipc_types::tell!(
            "\nwrote {}/<case>/ and {}/paper.json",
            args.out.display(),
            args.out.display()
        );
        return Ok(());
    }
    let cfg = crate::cli::validate(args.to_config()?)?;
    let o = simulate::simulate(&cfg)?;
    record::write_run(&args.out, &cfg, &o.trace, &o.metrics, &[])
        .with_context(|| format!("writing the run's files to {}", args.out.display()))?;
    let m = &o.metrics;
    ipc_types::tell!(
        "{} {} ({:?}): {} periods; {}; wrote {}",
        cfg.law.name(),
        cfg.scenario.name(),
        cfg.disturbance,
        m.periods,
        m.summary(),
        args.out.display()
    );
    Ok(())
}

/// `supervisor run`.
pub fn run(args: &RunArgs, stack: &StackArgs) -> anyhow::Result<()> {
    let mut cfg = args.to_config()?;
    stack.apply(&mut cfg);
    let cfg = crate::cli::validate(cfg)?;
    ipc_types::os::signals::install();
    let opts = crate::stack::run::StackOptions {
        inject: stack.inject.clone(),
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
        cfg.law.name(),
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
    if v.ending != crate::verdict::Ending::Completed {
        return Err(anyhow::Error::new(Faulted(v.faults.join("; "))));
    }
    Ok(())
}

/// A run that ran every period but with faults (exit status 3); the closing line has
/// been printed.
#[derive(Debug, thiserror::Error)]
#[error("the run completed with faults: {0}")]
pub struct Faulted(pub String);
