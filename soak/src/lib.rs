//! `supervisor soak`: the chaos run. It runs the stack in realtime (`supervisor run`
//! with a standby per joint, restarts and a recording) as a child process, injects
//! faults at seeded random moments ([`plan`]: kill -9 and SIGSTOP/SIGCONT of the
//! controllers in charge and of the standbys, swaps same-law, cross-law and hostile, a
//! rogue publisher, a CPU hog beside the chain, plant stalls), and when the run has
//! ended checks its invariants from the run's own files ([`check`]), and that nothing
//! of it is left. A table of the faults (injected, survived, declared) and of the
//! invariants; `OUT/soak.json`; exit status 1 when one broke.
#![forbid(unsafe_code)]

pub mod check;
pub mod helpers;
pub mod inject;
pub mod plan;

use anyhow::{bail, Context as _};
use check::{Checked, Injected, RunFiles};
use plan::PlanParams;
use serde_json::{json, Value};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// Flags of `supervisor soak`.
#[derive(Debug, Clone, clap::Args)]
pub struct SoakArgs {
    /// How long the stack runs [s] (10 to 86 400)
    #[arg(long, default_value_t = 60.0)]
    pub duration: f64,
    /// The seed of the faults' times, kinds, joints and lengths (one seed, one plan)
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// A stack file for the run (the paper's tracking run by default); the soak sets
    /// realtime, a standby per joint, restarts and a recording over it. Its laws must
    /// be per-joint voltage laws (pbvc1, pbvc2)
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// A setting of the run's stack file, `PATH=VALUE` (as `supervisor run --set`),
    /// over `--config`: `--set rt.fifo_priority=10` runs the chain at SCHED_FIFO
    #[arg(long = "set", value_name = "PATH=VALUE")]
    pub set: Vec<String>,
    /// Kinds of fault left out, e.g. `--without cpu-hog` on a machine shared with other
    /// real-time work (the hog spins on the chain's core, which every stack here uses)
    #[arg(long, value_enum, value_delimiter = ',')]
    pub without: Vec<plan::FaultKind>,
    /// Faults per minute, on average (0.1 to 600)
    #[arg(long, default_value_t = 40.0)]
    pub faults_per_minute: f64,
    /// Where the soak writes: OUT/run/ (the run's files and its recording),
    /// OUT/soak.json, OUT/run.log (the run's output)
    #[arg(long, default_value = "out/soak")]
    pub out: PathBuf,
    /// Check a finished soak's directory again instead of running one (its
    /// `soak.json` and `run/`): after a change to the checker, or to see it fail on a
    /// recording altered by hand
    #[arg(long, value_name = "DIR")]
    pub check: Option<PathBuf>,
}

/// A soak that found a broken invariant (exit status 1).
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct InvariantsBroken(pub String);

fn check_args(a: &SoakArgs) -> anyhow::Result<()> {
    if !(10.0..=86_400.0).contains(&a.duration) {
        bail!(
            "--duration {}: from 10 to 86400 s (the first second and the last two carry no fault)",
            a.duration
        );
    }
    if !(0.1..=600.0).contains(&a.faults_per_minute) {
        bail!(
            "--faults-per-minute {}: from 0.1 to 600",
            a.faults_per_minute
        );
    }
    if let Some(c) = &a.config {
        if !c.is_file() {
            bail!("--config {}: no such file", c.display());
        }
    }
    Ok(())
}

/// The run: `supervisor run` with the soak's settings, output to OUT/run.log.
fn start_run(a: &SoakArgs, run_id: &str, dir: &Path, out: &Path) -> anyhow::Result<Child> {
    let exe = std::env::current_exe()?;
    let mut cmd = Command::new(exe);
    cmd.arg("run");
    if let Some(c) = &a.config {
        cmd.arg("--config").arg(std::fs::canonicalize(c)?);
    }
    for kv in &a.set {
        cmd.arg("--set").arg(kv);
    }
    cmd.args([
        "--mode",
        "realtime",
        "--standby",
        "--restart",
        "--run-id",
        run_id,
    ])
    .arg("--duration")
    .arg(a.duration.to_string())
    .arg("--out")
    .arg(dir)
    .arg("--record")
    .arg(dir.join("recording.mcap"));
    let log = std::fs::File::create(out.join("run.log"))?;
    // The run ends with the soak, however the soak ends (`kill -9` of the soak left its
    // run going to its end, issue 36 #10): SIGTERM, through the run's clean path.
    edrm_os::signals::end_with_parent(&mut cmd);
    cmd.stdin(Stdio::null())
        .stdout(log.try_clone()?)
        .stderr(log)
        .spawn()
        .context("starting `supervisor run`")
}

/// Waits for the run's supervisor to answer a status request (at most 30 s, or until
/// the run ends), and keeps that client. Until the control service exists it only
/// lists iceoryx2's services (no node of its own while the stack starts).
fn first_status(
    run_id: &str,
    run: &mut Child,
    log: &Path,
) -> anyhow::Result<(client::Session, Value)> {
    let until = Instant::now() + Duration::from_secs(30);
    let control = ipc_types::services::service_name(run_id, "control");
    loop {
        let up =
            ipc_types::services::leftovers(run_id).is_ok_and(|l| l.services.contains(&control));
        if up {
            if let Ok(s) = client::Session::open(run_id) {
                if let Ok(v) = s.status_json() {
                    return Ok((s, v));
                }
            }
        }
        if let Some(status) = run.try_wait()? {
            let text = std::fs::read_to_string(log).unwrap_or_default();
            let lines: Vec<&str> = text.lines().filter(|l| !l.trim().is_empty()).collect();
            let tail = lines[lines.len().saturating_sub(6)..].join("\n");
            bail!(
                "the run ended ({status}) before it answered; the end of {}:\n{tail}",
                log.display()
            );
        }
        if Instant::now() > until {
            bail!("the run did not answer a status request within 30 s: see its run.log");
        }
        std::thread::sleep(Duration::from_millis(100));
    }
}

/// The run's hold and plant watchdog [periods] from its `config.json`, as the run
/// resolved them (a field left out is the rate's default); 20 and 20 for a file that is
/// not a whole configuration.
pub(crate) fn watch_periods(config: &Value) -> (u32, u32) {
    match serde_json::from_value::<edrm_config::config::RunConfig>(config.clone()) {
        Ok(c) => (c.hold_periods(), c.miss_limit_periods()),
        Err(_) => (20, 20),
    }
}

/// The plan's parameters from the run's own configuration.
fn params(a: &SoakArgs, config: &Value, joints: usize) -> PlanParams {
    let rate = config["rate_hz"].as_f64().unwrap_or(1000.0);
    let (hold, miss_limit) = watch_periods(config);
    PlanParams {
        duration_s: a.duration,
        joints,
        faults_per_minute: a.faults_per_minute,
        hold_ms: hold as f64 / rate * 1e3,
        miss_limit_ms: miss_limit as f64 / rate * 1e3,
        without: a.without.clone(),
    }
}

/// Ends the run if it outlives `until` (SIGTERM, then SIGKILL 10 s later); its exit code.
fn wait_run(run: &mut Child, until: Instant) -> Option<i32> {
    let mut termed: Option<Instant> = None;
    loop {
        if let Ok(Some(s)) = run.try_wait() {
            return s.code();
        }
        let now = Instant::now();
        match termed {
            None if now > until => {
                edrm_os::alarm!("soak: the run outlived its duration by a minute: SIGTERM");
                let _ = edrm_os::signals::terminate(run.id());
                termed = Some(now);
            }
            Some(t) if now > t + Duration::from_secs(10) => {
                let _ = run.kill();
                return run.wait().ok().and_then(|s| s.code());
            }
            _ => {}
        }
        std::thread::sleep(Duration::from_millis(50));
    }
}

/// What of the run is left once it ended: iceoryx2 services and nodes of its run id,
/// and any process whose command line names its directory, its run id, or is a helper.
fn left_behind(run_id: &str, dir: &Path, helper_pids: &[i32]) -> Vec<String> {
    let mut out = Vec::new();
    // The run removes its services as it ends; give a crashed child's a moment.
    let until = Instant::now() + Duration::from_secs(5);
    loop {
        match ipc_types::services::leftovers(run_id) {
            Ok(l) if l.is_empty() => break,
            Ok(l) if Instant::now() > until => {
                out.extend(l.services.iter().map(|s| format!("iceoryx2 service {s}")));
                out.extend(l.nodes.iter().map(|n| format!("iceoryx2 node {n}")));
                break;
            }
            Err(e) => {
                out.push(format!("listing iceoryx2's services: {e}"));
                break;
            }
            _ => std::thread::sleep(Duration::from_millis(100)),
        }
    }
    let dir = dir.display().to_string();
    for (pid, raw) in edrm_os::host::command_lines() {
        let cmdline = String::from_utf8_lossy(&raw).replace('\0', " ");
        let ours = cmdline.contains(&dir) || cmdline.contains(&format!("--run-id {run_id} "));
        let helper = i32::try_from(pid).is_ok_and(|p| helper_pids.contains(&p));
        if (ours || helper) && !cmdline.is_empty() {
            out.push(format!("process {pid} still running: {}", cmdline.trim()));
        }
    }
    out
}

/// Checks the finished soak in `dir` again (its `soak.json` and `run/`); what is left
/// of the run is looked for now.
pub fn recheck(dir: &Path) -> anyhow::Result<Checked> {
    let path = dir.join("soak.json");
    let text = std::fs::read_to_string(&path).with_context(|| {
        format!(
            "reading {}: is {} a soak's --out?",
            path.display(),
            dir.display()
        )
    })?;
    let report: Value =
        serde_json::from_str(&text).with_context(|| format!("{} is not JSON", path.display()))?;
    let injected: Vec<Injected> = serde_json::from_value(report["injected"].clone())
        .with_context(|| format!("{}: its `injected` list", path.display()))?;
    let run_id = report["run_id"].as_str().unwrap_or("");
    let run = std::fs::canonicalize(dir.join("run"))
        .with_context(|| format!("{}/run: the soak's run directory", dir.display()))?;
    // The report is of the run in run/ only: a later soak into the same --out that did
    // not finish left its own run there (issue 36 #10: the earlier soak.json was checked
    // against it, and faults never injected into it were reported broken).
    let config = run.join("config.json");
    let in_dir: Value = std::fs::read_to_string(&config)
        .ok()
        .and_then(|t| serde_json::from_str(&t).ok())
        .unwrap_or(Value::Null);
    let there = in_dir["run_id"].as_str().unwrap_or("");
    if there != run_id {
        anyhow::bail!(
            "{} is the report of run {run_id:?}, but {} holds run {there:?} (a later soak into {} that did not finish?): nothing to check",
            path.display(),
            run.display(),
            dir.display()
        );
    }
    let left = left_behind(run_id, &run, &[]);
    let files = RunFiles::read(&run, &run.join("recording.mcap"))?;
    let exit = report["run_exit"].as_i64().map(|e| e as i32);
    let checked = check::check(&files, &injected, &left, exit);
    let (duration, seed) = (
        report["duration_s"].as_f64().unwrap_or(0.0),
        report["seed"].as_u64().unwrap_or(0),
    );
    let planned = report["planned"]
        .as_u64()
        .map_or(injected.len(), |p| p as usize);
    verdict(checked, duration, seed, planned, &path)
}

/// Prints the table; an error when an invariant broke.
fn verdict(
    checked: Checked,
    duration_s: f64,
    seed: u64,
    planned: usize,
    report: &Path,
) -> anyhow::Result<Checked> {
    edrm_os::tell_raw!("{}", table(&checked, duration_s, seed, planned));
    if checked.ok() {
        edrm_os::tell!("soak: every invariant held ({})", report.display());
        Ok(checked)
    } else {
        let n: u64 = checked.invariants.iter().map(|(_, n)| n).sum();
        Err(InvariantsBroken(format!(
            "the soak broke {n} invariant instance(s): see the table and {}",
            report.display()
        ))
        .into())
    }
}

/// Runs the soak (or with `--check`, checks one again); its report (`OUT/soak.json`)
/// and table.
pub fn soak(a: &SoakArgs) -> anyhow::Result<Checked> {
    if let Some(dir) = &a.check {
        return recheck(dir);
    }
    check_args(a)?;
    std::fs::create_dir_all(&a.out).with_context(|| format!("creating {}", a.out.display()))?;
    let out = std::fs::canonicalize(&a.out)?;
    let _claim = runtime::outdir::claim(&out, "soak")?;
    let mut live = start(a, &out)?;
    edrm_os::tell!(
        "soak: {} faults over {} s (seed {}), run {} in {}",
        live.faults.len(),
        a.duration,
        a.seed,
        live.run_id,
        live.dir.display()
    );
    let mut inj = inject::Injector::new(&live.run_id, &out)?;
    let interrupted = inject_all(&mut live, &mut inj);
    // The run's services must be free to go when it ends.
    drop(live.session);
    if let Some(k) = interrupted {
        // The run is asked to end through its normal path; the soak waits for it and
        // leaves with what the user asked.
        let _ = edrm_os::signals::terminate(live.run.id());
        let _ = wait_run(&mut live.run, Instant::now() + Duration::from_secs(20));
        let _ = inj.finish(Duration::from_secs(SWAP_WAIT_S));
        return Err(runtime::stack::Interrupted(format!(
            "soak interrupted by signal {} after {k} of {} faults: the run was ended, nothing checked (its files are in {})",
            edrm_os::signals::signal(),
            live.faults.len(),
            live.dir.display()
        ))
        .into());
    }
    let end = live.t0 + Duration::from_secs_f64(a.duration + 60.0);
    let exit = wait_run(&mut live.run, end);
    let helper_pids = inj.helper_pids.clone();
    let injected = inj.finish(Duration::from_secs(SWAP_WAIT_S));
    let dir = &live.dir;
    let left = left_behind(&live.run_id, dir, &helper_pids);
    let files = RunFiles::read(dir, &dir.join("recording.mcap"))?;
    let checked = check::check(&files, &injected, &left, exit);
    let planned = live.faults.len();
    let report = report_json(a, &live.run_id, &checked, &injected, exit, planned);
    let path = out.join("soak.json");
    std::fs::write(&path, serde_json::to_string_pretty(&report)?)?;
    verdict(checked, a.duration, a.seed, planned, &path)
}

/// A soak's run while it lasts.
struct Live {
    run: Child,
    /// One client for every status query: a node and port made per query would cost
    /// the loop more than the query (see `client::Session`)
    session: client::Session,
    run_id: String,
    /// The run's directory
    dir: PathBuf,
    /// When the run's state 0 was
    t0: Instant,
    faults: Vec<plan::Fault>,
}

/// Starts the run, waits for its first status, and draws the plan for its
/// configuration; a run this soak cannot drive is ended and refused.
fn start(a: &SoakArgs, out: &Path) -> anyhow::Result<Live> {
    let dir = out.join("run");
    let run_id = format!("soak-{}-{}", std::process::id(), a.seed);
    let mut run = start_run(a, &run_id, &dir, out)?;
    // The run keeps its own priority and placement; this thread (status queries, and
    // every helper and swap client it starts) stays off the chain's core, at nice 10.
    edrm_os::rt::as_viewer();
    let end = |mut run: Child, e: anyhow::Error| {
        let _ = run.kill();
        let _ = run.wait();
        Err(e)
    };
    let (session, status) = match first_status(&run_id, &mut run, &out.join("run.log")) {
        Ok(s) => s,
        Err(e) => return end(run, e),
    };
    let rate = status["rate_hz"].as_f64().unwrap_or(1000.0);
    let t0 =
        Instant::now() - Duration::from_secs_f64(status["state"].as_f64().unwrap_or(0.0) / rate);
    let config: Value = std::fs::read_to_string(dir.join("config.json"))
        .ok()
        .and_then(|t| serde_json::from_str(&t).ok())
        .unwrap_or(Value::Null);
    let laws_ok = status["controllers"].as_array().is_some_and(|c| {
        c.iter()
            .all(|c| matches!(c["law"].as_str(), Some("pbvc1" | "pbvc2")))
    });
    if !laws_ok {
        drop(session);
        return end(run, anyhow::anyhow!("the soak swaps between the per-joint voltage laws (pbvc1, pbvc2); this configuration runs {}", status["laws"]));
    }
    let joints = status["joints"].as_u64().unwrap_or(2) as usize;
    let faults = plan::plan(a.seed, &params(a, &config, joints));
    Ok(Live {
        run,
        session,
        run_id,
        dir,
        t0,
        faults,
    })
}

/// Injects every fault at its time; the index of the fault it stopped at when a signal
/// asked it to end. It stops early, too, when the run ends.
fn inject_all(live: &mut Live, inj: &mut inject::Injector) -> Option<usize> {
    let mut next_note = 30.0;
    for (k, fault) in live.faults.iter().enumerate() {
        let due = live.t0 + Duration::from_secs_f64(fault.at_s);
        while Instant::now() < due && !edrm_os::signals::termination_requested() {
            std::thread::sleep((due - Instant::now()).min(Duration::from_millis(20)));
        }
        if edrm_os::signals::termination_requested() {
            return Some(k);
        }
        if !matches!(live.run.try_wait(), Ok(None)) {
            edrm_os::alarm!(
                "soak: the run ended before fault {k} of {}",
                live.faults.len()
            );
            return None;
        }
        match live.session.status_json() {
            Ok(s) => inj.inject(*fault, &s),
            Err(e) => inj.skip(*fault, format!("no status from the supervisor: {e:#}")),
        }
        if fault.at_s >= next_note {
            next_note += 30.0;
            edrm_os::tell!("soak: {:.0} s, {} faults injected", fault.at_s, k + 1);
        }
    }
    None
}

/// How long the swaps' and helpers' ends are waited for after the run [s].
const SWAP_WAIT_S: u64 = 25;

fn report_json(
    a: &SoakArgs,
    run_id: &str,
    c: &Checked,
    injected: &[Injected],
    exit: Option<i32>,
    planned: usize,
) -> Value {
    json!({
        "seed": a.seed,
        "planned": planned,
        "duration_s": a.duration,
        "faults_per_minute": a.faults_per_minute,
        "run_id": run_id,
        "run_exit": exit,
        "periods": c.periods,
        "ok": c.ok(),
        "kinds": c.kinds.iter().map(|(k, r)| json!({"kind": k, "name": k.name(), "row": r})).collect::<Vec<_>>(),
        "invariants": c.invariants.iter().map(|(i, n)| json!({"invariant": i, "broken": n})).collect::<Vec<_>>(),
        "broken": c.broken,
        "injected": injected,
    })
}

/// The soak's table: faults by kind, then the invariants.
pub fn table(c: &Checked, duration_s: f64, seed: u64, planned: usize) -> String {
    use std::fmt::Write as _;
    let mut s = String::new();
    let injected: u64 = c.kinds.iter().map(|(_, r)| r.injected).sum();
    let _ = writeln!(
        s,
        "soak: {} s, seed {}, {planned} faults planned, {injected} injected, {} periods",
        duration_s, seed, c.periods
    );
    let row = |s: &mut String, cols: [&str; 6]| {
        let _ = writeln!(
            s,
            "{:<22} {:>9} {:>8} {:>9} {:>9} {:>8}",
            cols[0], cols[1], cols[2], cols[3], cols[4], cols[5]
        );
    };
    row(
        &mut s,
        [
            "fault", "injected", "skipped", "survived", "declared", "misses",
        ],
    );
    for (k, r) in &c.kinds {
        let n = |x: u64| x.to_string();
        let declared = r.declared.map_or("—".to_string(), n);
        row(
            &mut s,
            [
                k.name(),
                &n(r.injected),
                &n(r.skipped),
                &n(r.survived),
                &declared,
                &n(r.misses),
            ],
        );
    }
    let _ = writeln!(
        s,
        "(survived: each joint it touched back under its controller within {} s of its end; declared: its event, or for a plant stall a plant-caused miss in misses.csv; a CPU hog is not the stack's to declare; misses: missed periods from its start to {} ms after its end)",
        check::RECOVER_WITHIN_NS / 1_000_000_000,
        check::MISSES_AFTER_NS / 1_000_000
    );
    let _ = writeln!(s, "\n{:<40} {:>7}", "invariant", "broken");
    for (i, n) in &c.invariants {
        let _ = writeln!(s, "{i:<40} {n:>7}");
    }
    for b in &c.broken {
        let at = b
            .period
            .map_or(String::new(), |p| format!(" at period {p}"));
        let _ = writeln!(s, "BROKEN {}{at}: {}", b.invariant, b.detail);
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_report_is_checked_only_against_its_own_run() {
        // Issue 36 #10: a later soak into the same --out that did not finish left its
        // run in run/, and the earlier soak.json was checked against it.
        let dir = std::env::temp_dir().join(format!("edrm-soak-recheck-{}", std::process::id()));
        std::fs::create_dir_all(dir.join("run")).unwrap();
        std::fs::write(
            dir.join("soak.json"),
            r#"{"run_id": "soak-seed7", "injected": []}"#,
        )
        .unwrap();
        std::fs::write(dir.join("run/config.json"), r#"{"run_id": "soak-seed8"}"#).unwrap();
        let e = match recheck(&dir) {
            Ok(_) => panic!("checked against another run"),
            Err(e) => e.to_string(),
        };
        assert!(
            e.contains("the report of run \"soak-seed7\"")
                && e.contains("holds run \"soak-seed8\""),
            "{e}"
        );
        let _ = std::fs::remove_dir_all(&dir);
    }
}
