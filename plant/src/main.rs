//! `plant`: the plant process of the edrm stack. Started by `supervisor run`, not by hand.

#![forbid(unsafe_code)]

mod process;

use clap::Parser;
use edrm_config::config::RunConfig;
use std::path::PathBuf;
use std::process::ExitCode;

#[global_allocator]
static ALLOC: edrm_os::alloc::CountingAlloc = edrm_os::alloc::CountingAlloc;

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
    edrm_os::log::init();
    edrm_os::signals::install();
    // No PR_SET_PDEATHSIG here: if the supervisor dies, the plant's watchdog must still
    // bring the motors to 0 V and say so (see `process::run`), then the plant leaves.
    let result = RunConfig::load(&args.config)
        .map_err(anyhow::Error::from)
        .and_then(|cfg| {
            let key = edrm_os::keys::inherited_key().map_err(anyhow::Error::msg)?;
            process::run(&cfg, &key)
        });
    match result {
        Ok(c) => {
            // The counters for whoever reads the run: next to the configuration.
            let path = args.config.with_file_name("plant.json");
            let json = serde_json::to_string_pretty(&c).unwrap_or_default() + "\n";
            if let Err(e) = std::fs::write(&path, json) {
                edrm_os::alarm!("plant: warning: {} not written: {e}", path.display());
            }
            edrm_os::say!(
                "plant: {} periods, {} deadline misses ({} of them commands read after the deadline), {} watchdog periods at 0, {} stale commands dropped, {} inputs clamped and {} refused by the plant's own guard, {} allocations in the loop ({} more inside iceoryx2's loans)",
                c.periods, c.deadline_misses, c.late_commands, c.fault_periods, c.stale_commands, c.clamped_inputs, c.refused_inputs, c.loop_allocations, c.iceoryx2_loan_allocations
            );
            ExitCode::SUCCESS
        }
        Err(e) => {
            edrm_os::alarm!("plant: error: {e:#}");
            ExitCode::from(2)
        }
    }
}
