//! `controller`: a controller process of the edrm stack. Started by `supervisor run`.

use anyhow::Context as _;
use clap::Parser;
use controller::inject::{self, Inject};
use controller::process::{self, Assignment};
use edrm_config::config::{LawKind, RunConfig};
use std::path::PathBuf;
use std::process::ExitCode;

#[global_allocator]
static ALLOC: edrm_os::alloc::CountingAlloc = edrm_os::alloc::CountingAlloc;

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
    /// Start as a warm spare: open the node and ports, say so, and wait on standard
    /// input for the supervisor's assignment (joint, law, gains), then run as that
    /// joint's shadow; exit 0 unused at end of input. The supervisor starts spares
    /// (`failover.spares`); the joint, law and gains come with the assignment.
    #[arg(long, conflicts_with_all = ["law", "gains", "shadow", "inject"])]
    spare: bool,
    /// A spare started while the loop runs: its start-up (node, ports, the laws' first
    /// run) at the lowest priority, so that it never competes with the running chain.
    /// At launch nothing runs yet, and the launch waits for every spare to connect: a
    /// spare at the lowest priority then held the whole start for as long as anything
    /// else kept the CPUs busy (5 s under two CPU hogs).
    #[arg(long, requires = "spare")]
    quiet_start: bool,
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
    edrm_os::log::init();
    edrm_os::signals::install();
    edrm_os::signals::terminate_with_parent();
    // Whether the law is (45), and the joint count: for the closing line.
    let mut shape = (false, 0);
    if args.spare {
        return spare(&args);
    }
    let result = load_and_run(&args, &mut shape);
    let who = format!(
        "controller (joint {}, instance {})",
        args.joint, args.instance_id
    );
    match result {
        Ok(c) => controller::sdk::closing(
            &args.config,
            args.instance_id,
            &who,
            args.shadow,
            c,
            shape.0.then_some(shape.1),
        ),
        Err(e) => {
            edrm_os::alarm!("{who}: error: {e:#}");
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
            let law = match args.law {
                Some(l) => l,
                None => cfg.builtin_law_of(args.joint).with_context(|| {
                    format!(
                        "joint {} runs the external law {}: its own executable runs it, not this controller",
                        args.joint,
                        cfg.law_of(args.joint)
                    )
                })?,
            };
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
            let key = edrm_os::keys::inherited_key().map_err(anyhow::Error::msg)?;
            let role = Assignment {
                joint: args.joint,
                law: law.into(),
                instance_id: args.instance_id,
                inject: args.inject,
                shadow: args.shadow,
                key,
            };
            let laws = process::Laws::builtin(&cfg, &role)?;
            process::run(&cfg, role, laws)
        })
}

/// A warm spare's lives ([`controller::sdk::spare`]), each a built-in per-joint law.
fn spare(args: &Args) -> ExitCode {
    controller::sdk::spare(
        &args.config,
        args.instance_id,
        args.quiet_start,
        process::Spare::warm_builtin_laws,
        spare_life,
    )
}

/// One life of a spare: assignment `a` under instance id `id`, run until it ends.
fn spare_life(
    cfg: &edrm_config::config::ValidConfig,
    spare: &process::Spare,
    key: wire::auth::Key,
    a: wire::spare::Assignment,
    id: u64,
) -> anyhow::Result<process::ControllerCounters> {
    let kind = a.law.builtin().filter(|k| k.is_voltage_law());
    let Some(kind) = kind.filter(|_| a.joint < cfg.joints()) else {
        anyhow::bail!(
            "assigned joint {} law {}: the stack's spare runs a built-in per-joint law on a joint of the arm ({} joints)",
            a.joint,
            a.law,
            cfg.joints()
        );
    };
    let cfg = match &a.gains {
        Some(spec) => {
            controller::law::with_gains(cfg, a.joint, kind, spec).map_err(anyhow::Error::msg)?
        }
        None => cfg.clone(),
    };
    let role = Assignment {
        joint: a.joint,
        law: kind.into(),
        instance_id: id,
        inject: None,
        shadow: true,
        key,
    };
    let laws = process::Laws::builtin(&cfg, &role)?;
    spare.run(&cfg, role, laws, a.from_seq)
}
