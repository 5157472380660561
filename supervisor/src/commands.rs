//! The subcommands' bodies, kept out of `main.rs` so that `main` only parses and maps
//! errors to exit codes.

use crate::cli::RunArgs;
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
        print!("{table}");
        println!(
            "\nwrote {}/<case>/ and {}/paper.json",
            args.out.display(),
            args.out.display()
        );
        return Ok(());
    }
    let cfg = args.to_config()?;
    let o = simulate::simulate(&cfg)?;
    record::write_run(&args.out, &cfg, &o.trace, &o.metrics, &[])
        .with_context(|| format!("writing the run's files to {}", args.out.display()))?;
    let m = &o.metrics;
    println!(
        "{} {} ({:?}): {} periods; RMS e [rad] = {}; RMS input [{}] = {}; clamped samples = {:?}; wrote {}",
        cfg.law.name(),
        cfg.scenario.name(),
        cfg.disturbance,
        m.periods,
        fmt_list(&m.rms_error_rad),
        m.input_unit,
        fmt_list(&m.rms_voltage_v),
        m.clamped_samples,
        args.out.display()
    );
    Ok(())
}

fn fmt_list(v: &[f64]) -> String {
    v.iter()
        .map(|x| format!("{x:.4e}"))
        .collect::<Vec<_>>()
        .join(", ")
}
