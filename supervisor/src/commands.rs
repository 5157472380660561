//! The subcommands' bodies, kept out of `main.rs` so that `main` only parses and maps
//! errors to exit codes.

use crate::paper;
use anyhow::Context;
use edrm_config::config::ValidConfig;
use flags::{Given, RunArgs, StackArgs};
use runtime::{simulate, trace};

/// `supervisor simulate [--paper]`.
pub fn simulate(args: &RunArgs, paper_cases: bool, given: &Given) -> anyhow::Result<()> {
    if paper_cases {
        let _claim = runtime::outdir::claim(&args.out, "simulate --paper")?;
        let base = RunArgs {
            disturbance: flags::DisturbanceArg::None,
            chirp_amplitude: None,
            chirp_f0: None,
            chirp_f1: None,
            ..args.clone()
        }
        .to_config(given)?;
        let (table, results) = paper::run(&base, args.chirp(), &args.out)?;
        edrm_os::tell_raw!("{table}");
        let mut chirp_cases = Vec::new();
        for r in &results {
            let dir = args.out.join(&r.name);
            figures::plot_run(&dir)?;
            if !matches!(r.disturbance, edrm_config::config::Disturbance::None) {
                chirp_cases.push((format!("law {} ({})", r.law.equation(), r.law.name()), dir));
            }
        }
        let cmp = figures::plot_comparison(&args.out, &chirp_cases)?;
        edrm_os::tell!(
            "drew {}/<case>/figures/*.svg and {}",
            args.out.display(),
            cmp.display()
        );
        edrm_os::tell!(
            "\nwrote {}/<case>/ and {}/paper.json",
            args.out.display(),
            args.out.display()
        );
        return Ok(());
    }
    let mut cfg = args.to_config(given)?;
    if cfg.actuation.emulate.is_some() {
        // An emulated latency is a deterministic clock's: the in-process run is one.
        cfg.mode = edrm_config::config::ClockMode::Lockstep;
    }
    let cfg = flags::validate(cfg)?;
    let _claim = claim_keeping_profile(&args.out, "simulate", &cfg)?;
    let o = simulate::simulate(&cfg)?;
    trace::write_run(&args.out, &cfg, &o.trace, &o.metrics, &[])
        .with_context(|| format!("writing the run's files to {}", args.out.display()))?;
    let m = &o.metrics;
    edrm_os::tell!(
        "{} {} ({}): {} periods; {}; wrote {}",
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
    let files = figures::plot_run(dir)?;
    edrm_os::tell!(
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

/// Claims `out` for a run of `cfg` (its latency profile must not be in `out`, where the
/// claim would remove it) and keeps a copy of the profile there.
fn claim_keeping_profile(
    out: &std::path::Path,
    what: &str,
    cfg: &ValidConfig,
) -> anyhow::Result<runtime::outdir::Claim> {
    let profile = cfg
        .actuation
        .emulate
        .as_ref()
        .and_then(|e| e.profile.as_deref());
    let inputs: Vec<(&str, &std::path::Path)> = profile
        .map(|p| ("--latency-profile", p))
        .into_iter()
        .collect();
    let claim = runtime::outdir::claim_with_inputs(out, what, &inputs)?;
    if let Some(p) = profile {
        let copy = out.join(runtime::outdir::PROFILE_COPY);
        std::fs::copy(p, &copy).with_context(|| {
            format!(
                "keeping a copy of --latency-profile {} as {}",
                p.display(),
                copy.display()
            )
        })?;
    }
    Ok(claim)
}

/// `supervisor run`.
pub fn run(args: &RunArgs, stack: &StackArgs, given: &Given) -> anyhow::Result<()> {
    let cfg = effective(args, stack, given)?;
    // Before anything is written: /dev/shm holds the run, and a live run's directory is
    // never another's.
    ipc_types::capacity::check_shm(&cfg).context("invalid run configuration")?;
    ipc_types::capacity::check_address_space(&cfg).context("invalid run configuration")?;
    let _claim = claim_keeping_profile(&args.out, &format!("run {}", cfg.run_id), &cfg)?;
    edrm_os::signals::install();
    let opts = runtime::stack::run::StackOptions {
        inject: stack.inject.clone(),
        record: stack.record.clone(),
        telemetry_hz: match stack.telemetry_hz {
            Some(hz) if !(1.0..=100.0).contains(&hz) => anyhow::bail!(
                "--telemetry-hz {hz} is invalid: give 1 to 100 snapshots per second (the default is 10)"
            ),
            hz => hz,
        },
        beside: Vec::new(),
    };
    let mut bridge = start_bridge(stack, &cfg, &args.out)?;
    let mut opts = opts;
    opts.beside.extend(bridge.as_ref().map(|b| b.id()));
    let result = runtime::stack::run::run_stack(&cfg, &args.out, &opts);
    if let Some(b) = &mut bridge {
        stop_bridge(b, &args.out);
    }
    let o = match result {
        Ok(o) => o,
        Err(e) => {
            // A run that stopped early says so on stdout too, where a finished run's
            // closing line goes (stderr has the diagnosis).
            if e.downcast_ref::<runtime::stack::run::Interrupted>()
                .is_none()
            {
                edrm_os::tell!(
                    "failed: {} {:?} run {}: {e:#}",
                    cfg.laws_name(),
                    cfg.mode,
                    cfg.run_id
                );
            }
            return Err(e);
        }
    };
    let v = &o.counters.verdict;
    closing_line(&cfg, &o, &args.out);
    if args.plot {
        plot(&args.out)?;
    }
    if v.ending != runtime::verdict::RunEnding::Completed {
        return Err(anyhow::Error::new(Faulted(v.faults.join("; "))));
    }
    Ok(())
}

/// Stops the zenoh bridge `b` of a finished run: it leaves by itself once the stack's
/// services are gone; it is told to at once, and killed if it has not left within 3 s.
fn stop_bridge(b: &mut std::process::Child, out: &std::path::Path) {
    let _ = edrm_os::signals::terminate(b.id());
    let t0 = std::time::Instant::now();
    let done = loop {
        match b.try_wait() {
            Ok(Some(status)) => break Some(status),
            Ok(None) if t0.elapsed() < std::time::Duration::from_secs(3) => {
                std::thread::sleep(std::time::Duration::from_millis(10))
            }
            // Reaped already (the stack's end reaps every child of this process).
            Err(_) => break Some(std::process::ExitStatus::default()),
            Ok(None) => break None,
        }
    };
    match done {
        Some(s) if s.success() || s.code() == Some(130) => {}
        Some(s) => edrm_os::alarm!(
            "supervisor: warning: the zenoh bridge ended with {s}; see {}/bridge.log (the run is not affected)",
            out.display()
        ),
        None => {
            let _ = b.kill();
            let _ = b.wait();
            edrm_os::alarm!("supervisor: warning: the zenoh bridge did not leave within 3 s: killed");
        }
    }
}

/// The run's latency table (realtime) and its closing line.
fn closing_line(
    cfg: &ValidConfig,
    o: &runtime::stack::finish::StackOutcome,
    out: &std::path::Path,
) {
    let c = &o.counters;
    let m = &o.metrics;
    if cfg.mode == edrm_config::config::ClockMode::Realtime {
        edrm_os::tell_raw!("{}", runtime::latency::table(&o.latency.summaries()));
    }
    let v = &c.verdict;
    // The judgement first (issue 41), then the counts.
    let word = match v.ending {
        runtime::verdict::RunEnding::Completed => "healthy".to_string(),
        _ => format!("degraded ({})", v.faults.join("; ")),
    };
    let bound = match cfg.mode {
        edrm_config::config::ClockMode::Realtime => {
            format!(", bound {}%", 100.0 * cfg.miss_bound())
        }
        edrm_config::config::ClockMode::Lockstep => String::new(),
    };
    // After swaps that changed a law, the laws in charge at the end too.
    let ended_on = runtime::stack::finish::laws_at_end(cfg, &c.roles.swaps)
        .map(|end| format!(", ending on {end} after {} swap(s)", c.roles.swaps.len()))
        .unwrap_or_default();
    let idle = match edrm_os::idle::words(cfg) {
        "" => String::new(),
        w => format!(", {w}"),
    };
    edrm_os::tell!(
        "{word}: {} {} {:?} run {}{ended_on}: {} periods; deadline misses {} ({:.4}%{bound}); bad periods {} (held at the forward deadline {}, unknown {}, watchdog {}; {}); {}; lost states {}; {}; {}{idle}; wrote {}",
        cfg.laws_name(),
        cfg.scenario.name(),
        cfg.mode,
        cfg.run_id,
        c.periods_recorded,
        c.deadline_misses,
        100.0 * c.deadline_miss_fraction,
        c.bad_periods.total,
        c.bad_periods.held,
        c.bad_periods.lost,
        c.bad_periods.watchdog,
        runtime::stack::finish::longest_run_words(
            c.bad_periods.bursts.longest,
            cfg.miss_limit_periods()
        ),
        runtime::stack::finish::rejected_words(c.rejected_commands, &c.gate.rejected_stale),
        c.lost_states,
        m.summary(),
        edrm_os::rt::scheduler_words(cfg),
        out.display()
    );
}

/// The validated configuration of `run` (and `config --print`): the stack file, the
/// `--set` edits and the typed flags.
pub fn effective(args: &RunArgs, stack: &StackArgs, given: &Given) -> anyhow::Result<ValidConfig> {
    let mut cfg = args.to_config(given)?;
    stack.apply(&mut cfg, given);
    flags::validate(cfg)
}

/// `supervisor config --print`: the effective configuration as a stack file.
pub fn print_config(args: &RunArgs, stack: &StackArgs, given: &Given) -> anyhow::Result<()> {
    let cfg = effective(args, stack, given)?;
    edrm_os::tell_raw!("{}", runtime::stackfile::to_toml(&cfg)?);
    if let Some(arm) = flags::urdf_summary(&cfg)? {
        edrm_os::tell_raw!("{arm}");
    }
    Ok(())
}

/// A run that ran every period but with faults (exit status 3); the closing line has
/// been printed.
#[derive(Debug, thiserror::Error)]
#[error("the run completed with faults: {0}")]
pub struct Faulted(pub String);

/// `supervisor replay`: runs the replay and says what it found; a difference beyond
/// `--tolerance` is a failure (exit status 1).
pub fn replay(args: &replay::ReplayArgs) -> anyhow::Result<()> {
    let (c, findings) = replay::run(args)?;
    let first = match c.first_divergence {
        None => "no divergence".to_string(),
        Some((seq, t, a, b)) => format!(
            "first divergence at state {seq} (t = {t:.3} s): recorded {a:.6e}, replayed {b:.6e}"
        ),
    };
    let line = format!(
        "replayed joint {} of {}: {} periods compared; max |difference| {:.6e}, RMS {:.6e}; {first}; {}; wrote {}",
        args.joint,
        args.file.display(),
        c.compared,
        c.max_abs_diff,
        c.rms_diff,
        findings.words(),
        args.out.display()
    );
    if c.compared == 0 {
        anyhow::bail!("{line}: nothing to compare (no period of this joint driven by its controller in charge)");
    }
    match args.tolerance {
        // max_abs_diff is never NaN (a NaN answer counts as ∞).
        Some(tol) if c.max_abs_diff > tol => {
            edrm_os::tell!("{line}");
            Err(anyhow::Error::new(ToleranceExceeded(format!(
                "the difference {:.6e} exceeds --tolerance {tol}",
                c.max_abs_diff
            ))))
        }
        _ => {
            edrm_os::tell!("{line}");
            Ok(())
        }
    }
}

/// A replay whose difference exceeds `--tolerance` (exit status 1).
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct ToleranceExceeded(pub String);

/// What a command of the `zenoh` feature says in a build without it.
#[cfg(not(feature = "zenoh"))]
fn no_zenoh<T>() -> anyhow::Result<T> {
    anyhow::bail!("this supervisor was built without zenoh, an opt-in feature: build it with `cargo build --release --features zenoh`")
}

/// `status --zenoh HOST/RUN`: the remote stack's status JSON.
pub fn remote_status(c: &flags::ZenohClient, target: &str) -> anyhow::Result<serde_json::Value> {
    #[cfg(feature = "zenoh")]
    return remote::status_json(c, target);
    #[cfg(not(feature = "zenoh"))]
    {
        let _ = (c, target);
        no_zenoh()
    }
}

/// `list --zenoh`.
pub fn remote_list(c: &flags::ZenohClient) -> anyhow::Result<()> {
    #[cfg(feature = "zenoh")]
    return remote::list(c);
    #[cfg(not(feature = "zenoh"))]
    {
        let _ = c;
        no_zenoh()
    }
}

/// `record --zenoh HOST/RUN FILE`.
pub fn remote_record(
    c: &flags::ZenohClient,
    target: &str,
    out: &std::path::Path,
    duration_s: Option<f64>,
) -> anyhow::Result<()> {
    if let Some(d) = duration_s {
        if !(d.is_finite() && d > 0.0) {
            anyhow::bail!("--duration {d} is invalid: give a number of seconds above 0");
        }
    }
    #[cfg(feature = "zenoh")]
    return remote::record(c, target, out, duration_s);
    #[cfg(not(feature = "zenoh"))]
    {
        let _ = (c, target, out);
        no_zenoh()
    }
}

/// `supervisor top`: the view of a stack on this machine, or through its bridge.
pub fn top(args: &top::TopArgs, zenoh: Option<&str>, c: &flags::ZenohClient) -> anyhow::Result<()> {
    top::check(args)?;
    edrm_os::rt::as_viewer();
    let Some(target) = zenoh else {
        let mut feed = top::local_feed(&args.run_id, args.via_service)?;
        return top::run(args, feed.as_mut(), &args.run_id);
    };
    #[cfg(feature = "zenoh")]
    return top::run(args, &mut remote::RemoteFeed::open(c, target)?, target);
    #[cfg(not(feature = "zenoh"))]
    {
        let _ = (c, target);
        no_zenoh()
    }
}

/// `swap --zenoh HOST/RUN`.
pub fn remote_swap(a: &client::SwapArgs, target: &str) -> anyhow::Result<()> {
    #[cfg(feature = "zenoh")]
    return remote::swap(&a.client, target, a, a.credential_file.as_deref());
    #[cfg(not(feature = "zenoh"))]
    {
        let _ = (a, target);
        no_zenoh()
    }
}

/// `bridge` (started by `run --zenoh`).
pub fn bridge(a: &flags::BridgeArgs) -> anyhow::Result<()> {
    #[cfg(feature = "zenoh")]
    return remote::bridge(a);
    #[cfg(not(feature = "zenoh"))]
    {
        let _ = a;
        no_zenoh()
    }
}

/// How long `run --zenoh` waits for its bridge's session before it gives up.
#[cfg(feature = "zenoh")]
const BRIDGE_START: std::time::Duration = std::time::Duration::from_secs(15);

/// Waits until the bridge `child` is up (its `ready` file written): its session open
/// and its endpoints bound before the stack starts; else kills it and fails with its
/// log's last line.
#[cfg(feature = "zenoh")]
fn wait_bridge_up(
    mut child: std::process::Child,
    ready: &std::path::Path,
    log_path: &std::path::Path,
) -> anyhow::Result<std::process::Child> {
    // Up (its session open, its endpoints bound) before the stack starts, or the
    // run does not start: a stack announced on zenoh that nobody can reach is not
    // the run that was asked for.
    let t0 = std::time::Instant::now();
    loop {
        if ready.is_file() {
            return Ok(child);
        }
        let ended = child.try_wait()?;
        let late = t0.elapsed() > BRIDGE_START;
        if ended.is_some() || late {
            if ended.is_none() {
                let _ = child.kill();
                let _ = child.wait();
            }
            let last =
                runtime::trace::last_line(log_path).unwrap_or_else(|| "it wrote nothing".into());
            anyhow::bail!(
                "the zenoh bridge {} ({last}; see {}): nothing was started. Is another stack's bridge on the same endpoint? Give this run another --zenoh-listen tcp/127.0.0.1:PORT",
                match ended {
                    Some(s) => format!("failed to start ({s})"),
                    None => format!("was not up within {BRIDGE_START:?}"),
                },
                log_path.display()
            );
        }
        std::thread::sleep(std::time::Duration::from_millis(10));
    }
}

/// `run --zenoh`: the bridge, started beside the stack (its own process; the loop never
/// waits on it), its output in OUT/bridge.log. `None` without `--zenoh`.
fn start_bridge(
    stack: &StackArgs,
    cfg: &edrm_config::config::RunConfig,
    out: &std::path::Path,
) -> anyhow::Result<Option<std::process::Child>> {
    if !stack.zenoh.zenoh {
        return Ok(None);
    }
    #[cfg(not(feature = "zenoh"))]
    {
        let _ = (cfg, out);
        no_zenoh()
    }
    #[cfg(feature = "zenoh")]
    {
        use anyhow::Context as _;
        remote::check_run_flags(&stack.zenoh)?;
        std::fs::create_dir_all(out)?;
        // The launch writes OUT/config.json; the bridge reads it when asked.
        let cfg_json = out.join("config.json");
        let ready = remote::bridge_ready_file(&cfg_json);
        let _ = std::fs::remove_file(&ready);
        let log_path = out.join("bridge.log");
        let log = std::fs::File::create(&log_path)?;
        let exe = std::env::current_exe().context("locating the supervisor executable")?;
        let child = std::process::Command::new(exe)
            .args(remote::bridge_args(&stack.zenoh, &cfg.run_id, &cfg_json))
            .stdin(std::process::Stdio::null())
            .stdout(log.try_clone()?)
            .stderr(log)
            .spawn()
            .context("starting the zenoh bridge")?;
        wait_bridge_up(child, &ready, &log_path).map(Some)
    }
}
