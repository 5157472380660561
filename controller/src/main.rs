//! `controller`: a controller process of the edrm stack. Started by `supervisor run`.

#[cfg(feature = "inject")]
use anyhow::Context as _;
use clap::Parser;
use controller::inject::{self, Inject};
use controller::process::{self, Assignment};
use ipc_types::config::{LawKind, RunConfig};
use std::path::PathBuf;
use std::process::ExitCode;

#[global_allocator]
static ALLOC: ipc_types::os::alloc::CountingAlloc = ipc_types::os::alloc::CountingAlloc;

/// A controller process: runs one joint's voltage law (24) or (33), or the centralised
/// torque law (45) for all joints, against the plant's published state. `supervisor run`
/// starts one per joint.
#[derive(Debug, Parser)]
#[command(version, about)]
struct Args {
    /// The run configuration the supervisor wrote (JSON).
    #[arg(long)]
    config: PathBuf,
    /// The joint this process controls (ignored by `--law torque`, which controls all).
    #[arg(long, default_value_t = 0)]
    joint: usize,
    /// The law; defaults to the configuration's.
    #[arg(long, value_enum)]
    law: Option<LawKind>,
    /// Instance id assigned by the supervisor; commands carry it.
    #[arg(long)]
    instance_id: u64,
    /// Start as a shadow (replacement or hot standby): follow the active controller and
    /// take over when the supervisor's roster names this instance.
    #[arg(long)]
    shadow: bool,
    /// Gain overrides for this controller's law, `NAME=VALUE,…` (pbvc1: k, gamma; pbvc2:
    /// k1, k2, k3, k, psi); checked like the configuration's own.
    #[arg(long)]
    gains: Option<String>,
    /// Testing only: send one deliberately bad command before each good one.
    #[arg(long, value_enum, hide = true)]
    inject: Option<Inject>,
}

/// What `--inject KIND` starts before the loop; refused in a build without the
/// feature `inject` (release builds: the test suite builds it).
fn start_injection(kind: Inject) -> anyhow::Result<()> {
    if !inject::BUILT {
        use clap::ValueEnum as _;
        let name = kind
            .to_possible_value()
            .map_or(String::new(), |v| v.get_name().to_string());
        anyhow::bail!("--inject {name}: this controller was built without fault injection (the `inject` feature, for the test suite: `cargo build --workspace` builds it)");
    }
    #[cfg(feature = "inject")]
    if matches!(kind, Inject::ForkHog | Inject::EscapeHog) {
        inject::start_hog(kind == Inject::EscapeHog).context("starting the hog")?;
    }
    Ok(())
}

fn main() -> ExitCode {
    let args = Args::parse();
    ipc_types::os::log::init();
    ipc_types::os::signals::install();
    ipc_types::os::signals::terminate_with_parent();
    // Whether the law is (45), and the joint count: for the closing line.
    let mut shape = (false, 0);
    let result = load_and_run(&args, &mut shape);
    let who = format!(
        "controller (joint {}, instance {})",
        args.joint, args.instance_id
    );
    match result {
        Ok(c) => closing(&args, &who, c, shape),
        Err(e) => {
            ipc_types::alarm!("{who}: error: {e:#}");
            ExitCode::from(2)
        }
    }
}

/// Loads the run's configuration, applies `--gains`, starts any injection and runs the
/// controller; `shape` gets whether the law is (45) and the joint count.
fn load_and_run(
    args: &Args,
    shape: &mut (bool, usize),
) -> anyhow::Result<process::ControllerCounters> {
    RunConfig::load(&args.config)
        .map_err(anyhow::Error::from)
        .and_then(|cfg| {
            let law = args.law.unwrap_or(cfg.law_of(args.joint));
            *shape = (law == LawKind::Torque, cfg.joints());
            let cfg = match &args.gains {
                Some(_) if args.joint >= cfg.joints() => {
                    anyhow::bail!("--joint {} is out of range", args.joint)
                }
                Some(spec) => controller::law::with_gains(&cfg, args.joint, law, spec)
                    .map_err(anyhow::Error::msg)?,
                None => cfg,
            };
            if law != LawKind::Torque && args.joint >= cfg.joints() {
                anyhow::bail!(
                    "--joint {} is out of range: the arm has {} joints",
                    args.joint,
                    cfg.joints()
                );
            }
            if let Some(kind) = args.inject {
                start_injection(kind)?;
            }
            let key = ipc_types::auth::inherited_key().map_err(anyhow::Error::msg)?;
            process::run(
                &cfg,
                Assignment {
                    joint: args.joint,
                    law,
                    instance_id: args.instance_id,
                    inject: args.inject,
                    shadow: args.shadow,
                    key,
                },
            )
        })
}

/// Writes the counters beside the configuration and says the closing line; the exit
/// status says whether the run ended (0) or the process was stopped before (3).
fn closing(
    args: &Args,
    who: &str,
    mut c: process::ControllerCounters,
    (law_is_torque, joints): (bool, usize),
) -> ExitCode {
    c.cpu_mask = ipc_types::os::rt::current_cpu_mask();
    // The counters for whoever reads the run: next to the configuration, one
    // file per instance.
    let path = args
        .config
        .with_file_name(format!("controller.{}.json", args.instance_id));
    let json = serde_json::to_string_pretty(&c).unwrap_or_default() + "\n";
    if let Err(e) = std::fs::write(&path, json) {
        ipc_types::alarm!("{who}: warning: {} not written: {e}", path.display());
    }
    if law_is_torque {
        ipc_types::say!(
            "{who}: torque limiter (46) active in {:?} samples per joint",
            &c.torque_limited[..joints]
        );
    }
    ipc_types::say!(
        "{who}: answered {} states, skipped {} superseded, {} allocations in the loop ({} more inside iceoryx2's loans); shadow periods: {} imported, {} back-calculated; {}",
        c.answered, c.skipped, c.loop_allocations, c.iceoryx2_loan_allocations, c.imported, c.back_calculated,
        match (args.shadow, c.took_over) {
            (false, _) => "in charge from the start".to_string(),
            (true, true) => format!("took over at state {}", c.took_over_at_seq),
            (true, false) => "never took over".to_string(),
        }
    );
    // 0 only when the run ended; a controller stopped before that (SIGTERM)
    // exits with 3, so the supervisor can tell a retirement from the end.
    if c.saw_final {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(3)
    }
}
