//! `plant`: the plant process of the edrm stack. Started by `supervisor run`, not by hand.

use clap::Parser;
use ipc_types::config::RunConfig;
use std::path::PathBuf;
use std::process::ExitCode;

/// The plant process: simulates the arm and its motors, publishes the joint state every
/// period and applies the supervisor's commands. `supervisor run` starts it.
#[derive(Debug, Parser)]
#[command(version, about)]
struct Args {
    /// The run configuration the supervisor wrote (JSON).
    #[arg(long)]
    config: PathBuf,
}

fn main() -> ExitCode {
    let args = Args::parse();
    ipc_types::signals::install();
    ipc_types::signals::terminate_with_parent();
    ipc_types::clock::set_timer_slack_ns(1);
    let result = RunConfig::load(&args.config)
        .map_err(anyhow::Error::from)
        .and_then(|cfg| plant::process::run(&cfg));
    match result {
        Ok(c) => {
            eprintln!(
                "plant: {} periods, {} deadline misses, {} watchdog periods at 0, {} stale commands dropped",
                c.periods, c.deadline_misses, c.fault_periods, c.stale_commands
            );
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("plant: error: {e:#}");
            ExitCode::from(2)
        }
    }
}
