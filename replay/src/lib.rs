//! `supervisor replay FILE.mcap --joint J [--law L | --exec PATH]`: a recorded run's
//! states of joint J fed to a controller process (the candidate), one at a time in
//! lockstep, and its commands compared with the recorded ones — a hot swap tried as a
//! regression test before it is done on the live arm.
//!
//! The replay plays the plant and the supervisor to one controller, on services of a
//! run id of its own: it publishes recorded state k, waits for the candidate's answer
//! to k (bounded), and moves on. The candidate runs as it would in the stack (the same
//! binary and arguments, its key handed over the same way), so what it answers is what
//! it would have commanded, from the same states, had it been in charge from the start.
//! Compared are the periods in which the recorded joint was driven by its controller in
//! charge (fate `accepted` or `clamped`), against the command as that controller sent it.
#![forbid(unsafe_code)]

use anyhow::{bail, Context as _};
use edrm_config::config::{ClockMode, LawId, LawKind, RtConfig, RunConfig};
use edrm_os::clock::now_ns;
use ipc_types::services::{self, Wake};
use runtime::recording::Recording;
use runtime::stack::children::{self, Children};
use serde::Serialize;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};
use wire::messages::{JointCommand, JointState, STATE_FINAL};

/// How long the candidate may take to answer its first state (it starts).
pub const FIRST_ANSWER: Duration = Duration::from_secs(20);
/// How long it may take to answer any later state.
pub const ANSWER: Duration = Duration::from_secs(5);

/// `supervisor replay`'s arguments.
#[derive(Debug, Clone, clap::Args)]
pub struct ReplayArgs {
    /// The recording (`supervisor run --record FILE.mcap`)
    pub file: PathBuf,
    /// The joint whose recorded states are replayed
    #[arg(long)]
    pub joint: usize,
    /// The candidate's law: `pbvc1` = (24), `pbvc2` = (33), `torque` = (45) (only
    /// against a recording of law (45)), or an external law's name. Default: the law
    /// `--exec` reports (`EXE --describe`), else the recorded joint's law
    #[arg(long, value_parser = LawId::parse)]
    pub law: Option<LawId>,
    /// The candidate's executable (default: the recorded joint's own when it ran one,
    /// else the stack's `controller`); it is started with the controller's arguments
    #[arg(long)]
    pub exec: Option<PathBuf>,
    /// The candidate's gains, `NAME=VALUE,…` (default: the recorded run's)
    #[arg(long)]
    pub gains: Option<String>,
    /// Exit with a failure when the largest difference exceeds this [V] (law (45):
    /// [N·m]); without it the difference is reported, not judged
    #[arg(long)]
    pub tolerance: Option<f64>,
    /// Directory for replay.csv, replay.json and the figure
    #[arg(long, default_value = "out/replay")]
    pub out: PathBuf,
}

/// The candidate's answers against the recorded commands.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Comparison {
    /// Periods compared (the recorded joint driven by its controller in charge)
    pub compared: u64,
    /// Largest |replayed − recorded|
    pub max_abs_diff: f64,
    /// RMS of replayed − recorded
    pub rms_diff: f64,
    /// The first compared period whose difference is not 0: state, time [s], recorded,
    /// replayed
    pub first_divergence: Option<(u64, f64, f64, f64)>,
}

/// What a replay found besides the comparison: what was left out and why, answers
/// beyond the limit, and the laws the recorded joint ran.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Findings {
    /// States sent to the candidate
    pub states_replayed: u64,
    /// States left out of the comparison, by why: the recorded joint's fate in that
    /// period when no controller in charge drove it ("held", "late", …), "no recorded
    /// period" (the supervisor forwarded nothing for it: a lost state, the run's last),
    /// "no answer" (the candidate did not answer it)
    pub skipped: Vec<(String, u64)>,
    /// The candidate's answers beyond ±limit (the supervisor would clamp them): how
    /// many, the worst, and the limit [V; N·m for law (45)]
    pub beyond_limit: (u64, f64, f64),
    /// The recorded joint's laws in order: the first, then each swap's (law, state in
    /// charge from), from the recording's directory's `counters.json` when it is there
    pub recorded_laws: Vec<(String, Option<u64>)>,
    /// Whether the swaps could be read (a `counters.json` beside the recording)
    pub swaps_known: bool,
}

impl Findings {
    /// The findings in words, for the closing line.
    pub fn words(&self) -> String {
        let laws: Vec<String> = self
            .recorded_laws
            .iter()
            .map(|(law, from)| match from {
                None => law.clone(),
                Some(seq) => format!("{law} from state {seq}"),
            })
            .collect();
        let mut s = format!(
            "recorded law{} {}{}",
            if laws.len() > 1 { "s" } else { "" },
            laws.join(", then "),
            if self.swaps_known {
                ""
            } else {
                " (its swaps unknown: no counters.json of its run beside the recording)"
            }
        );
        let skipped: u64 = self.skipped.iter().map(|(_, n)| n).sum();
        if skipped > 0 {
            let why: Vec<String> = self
                .skipped
                .iter()
                .map(|(why, n)| format!("{n} {why}"))
                .collect();
            s.push_str(&format!(
                "; {skipped} of {} states left out ({})",
                self.states_replayed,
                why.join(", ")
            ));
        }
        let (n, worst, limit) = self.beyond_limit;
        if n > 0 {
            s.push_str(&format!(
                "; the candidate commanded beyond ±{limit} in {n} periods (worst {worst:+.3}): the supervisor would clamp those"
            ));
        }
        s
    }
}

/// The recorded joint `j`'s laws: its first (from the configuration), then each
/// completed swap's, from the run's `counters.json`: beside the recording `file`, or in
/// the directory named as it is (`--out out/run --record out/run.mcap`); false when
/// neither is there.
fn recorded_laws(
    recorded: &RunConfig,
    j: usize,
    file: &Path,
) -> (Vec<(String, Option<u64>)>, bool) {
    let first = (recorded.law_of(j).name().to_string(), None);
    let dir = file.parent().unwrap_or(Path::new("."));
    let candidates = [
        dir.join("counters.json"),
        file.with_extension("").join("counters.json"),
    ];
    let Some(swaps) = candidates.iter().find_map(|p| figures::completed_swaps(p)) else {
        return (vec![first], false);
    };
    let mut laws = vec![first];
    laws.extend(
        swaps
            .into_iter()
            .filter(|s| s.0 == j)
            .map(|(_, seq, law)| (law, Some(seq))),
    );
    (laws, true)
}

/// Compares `(seq, t_s, recorded, replayed)` rows (pure).
pub fn compare(rows: &[(u64, f64, f64, f64)]) -> Comparison {
    let mut c = Comparison {
        compared: 0,
        max_abs_diff: 0.0,
        rms_diff: 0.0,
        first_divergence: None,
    };
    let mut sum_sq = 0.0;
    for &(seq, t, rec, rep) in rows {
        let d = rep - rec;
        c.compared += 1;
        // NaN (an answer that is not a number) is the largest difference there is.
        let a = if d.is_nan() { f64::INFINITY } else { d.abs() };
        c.max_abs_diff = c.max_abs_diff.max(a);
        sum_sq += a * a;
        if a != 0.0 && c.first_divergence.is_none() {
            c.first_divergence = Some((seq, t, rec, rep));
        }
    }
    if c.compared > 0 {
        c.rms_diff = (sum_sq / c.compared as f64).sqrt();
    }
    c
}

/// The replay's configuration: the recorded run's, in lockstep, with no real-time
/// settings, on services of its own.
fn replay_config(recorded: &RunConfig, joint: usize, law: &LawId) -> anyhow::Result<RunConfig> {
    if joint >= recorded.joints() {
        bail!(
            "--joint {joint} is out of range: the recorded arm has {} joints (0–{})",
            recorded.joints(),
            recorded.joints() - 1
        );
    }
    let torque = law.builtin() == Some(LawKind::Torque);
    if torque == recorded.voltage_input() {
        bail!(
            "--law {} cannot be compared with this recording: its plant takes {} (law {}), the candidate commands {}",
            law.name(),
            if recorded.voltage_input() { "voltages" } else { "torques" },
            recorded.laws_name(),
            if torque { "torques" } else { "voltages" },
        );
    }
    let mut cfg = recorded.clone();
    cfg.run_id = format!("replay-{}", std::process::id());
    cfg.mode = ClockMode::Lockstep;
    cfg.rt = RtConfig::default();
    cfg.swaps.clear();
    Ok(cfg)
}

/// The candidate's law and executable (none: the stack's `controller`): `--law`, else
/// what `--exec` reports, else the recorded joint's law — with the recorded joint's own
/// executable when it ran one and `--exec` names none. An external law needs one.
fn candidate(args: &ReplayArgs, recorded: &RunConfig) -> anyhow::Result<(LawId, Option<PathBuf>)> {
    let j = args.joint;
    let recorded_law = (j < recorded.joints()).then(|| recorded.law_of(j));
    let recorded_exec = recorded.joints.get(j).and_then(|jc| jc.exec.clone());
    let exe = args.exec.clone().or_else(|| {
        let same = args.law.is_none() || args.law == recorded_law;
        recorded_exec.filter(|_| same)
    });
    let law = match (&args.law, &args.exec) {
        (Some(l), _) => l.clone(),
        // A rebuilt `controller` does not describe itself: it runs the recorded law.
        (None, Some(p)) => match controller::sdk::describe(p) {
            Ok((id, _)) => id,
            Err(_) => recorded_law.clone().unwrap_or(LawKind::Pbvc1.into()),
        },
        (None, None) => recorded_law.clone().unwrap_or(LawKind::Pbvc1.into()),
    };
    if law.builtin().is_none() && exe.is_none() {
        bail!("law {law} is not built into the stack: give its controller's executable (--exec)");
    }
    Ok((law, exe))
}

/// The recorded commands of joint `j` from its controller in charge, by state, and the
/// other periods' fates (to say why they are left out).
fn recorded_commands(
    rec: &Recording,
    j: usize,
) -> (
    std::collections::BTreeMap<u64, f64>,
    std::collections::BTreeMap<u64, &str>,
) {
    let mut want = std::collections::BTreeMap::new();
    let mut fate_of = std::collections::BTreeMap::new();
    for p in &rec.periods {
        if let (Some(&v), Some(f)) = (p.commanded.get(j), p.fates.get(j)) {
            if f == "accepted" || f == "clamped" {
                want.insert(p.seq, v);
            } else {
                fate_of.insert(p.seq, f.as_str());
            }
        }
    }
    (want, fate_of)
}

/// A compared state: seq, t [s], the recorded command, the replayed one.
type Row = (u64, f64, f64, f64);

/// The rows of the states both the recording (`want`, the controller in charge's
/// command) and the candidate (`answers`) have, and the states left out, counted by
/// why: the recorded fate (`fate_of`), "no recorded period", or "no answer".
fn pair_up(
    states: &[JointState],
    want: &std::collections::BTreeMap<u64, f64>,
    fate_of: &std::collections::BTreeMap<u64, &str>,
    answers: &std::collections::BTreeMap<u64, f64>,
) -> (Vec<Row>, Vec<(String, u64)>) {
    let mut rows = Vec::new();
    let mut skipped: std::collections::BTreeMap<String, u64> = Default::default();
    for s in states {
        match (want.get(&s.seq), answers.get(&s.seq)) {
            (Some(&rec_v), Some(&rep_v)) => rows.push((s.seq, s.t_s, rec_v, rep_v)),
            (Some(_), None) => *skipped.entry("no answer".into()).or_default() += 1,
            (None, _) => {
                let why = fate_of
                    .get(&s.seq)
                    .map_or("no recorded period".to_string(), |f| {
                        format!("recorded {f}")
                    });
                *skipped.entry(why).or_default() += 1;
            }
        }
    }
    (rows, skipped.into_iter().collect())
}

/// How many `answers` are beyond ±`limit` (NaN counts), the worst of them, and the limit.
fn beyond_limit(answers: impl Iterator<Item = f64>, limit: f64) -> (u64, f64, f64) {
    let (mut n, mut worst) = (0, 0.0_f64);
    for v in answers.filter(|v| v.is_nan() || v.abs() > limit) {
        n += 1;
        if v.abs() > worst.abs() || v.is_nan() {
            worst = v;
        }
    }
    (n, worst, limit)
}

/// The recording `file` and the run configuration it carries; says when its writer
/// did not finish it.
fn read_recording(file: &Path) -> anyhow::Result<(Recording, RunConfig)> {
    let rec = Recording::read(file)?;
    if rec.truncated {
        edrm_os::say!(
            "replay: {} was not finished by its writer (the run was killed): its {} states up to its last whole record are replayed",
            file.display(),
            rec.states.len()
        );
    }
    let recorded: RunConfig = serde_json::from_str(&rec.config_json).with_context(|| {
        format!(
            "{} carries no run configuration this supervisor reads (its `config` metadata)",
            file.display()
        )
    })?;
    Ok((rec, recorded))
}

/// OUT/replay.csv: each paired command, recorded and replayed.
fn write_csv(out: &Path, rows: &[(u64, f64, f64, f64)]) -> anyhow::Result<()> {
    let mut csv = String::from("seq,t_s,recorded,replayed,difference\n");
    for (seq, t, a, b) in rows {
        csv.push_str(&format!("{seq},{t},{a},{b},{}\n", b - a));
    }
    std::fs::write(out.join("replay.csv"), csv)?;
    Ok(())
}

/// Runs the replay; writes OUT/replay.csv, replay.json, replay.svg/.png.
pub fn run(args: &ReplayArgs) -> anyhow::Result<(Comparison, Findings)> {
    let (rec, recorded) = read_recording(&args.file)?;
    let j = args.joint;
    let (law, exe) = candidate(args, &recorded)?;
    let cfg = replay_config(&recorded, j, &law)?;
    let cfg = cfg.into_valid().map_err(anyhow::Error::msg)?;
    let (want, fate_of) = recorded_commands(&rec, j);
    let states: Vec<JointState> = rec
        .states
        .iter()
        .filter(|s| !s.is_final())
        .copied()
        .collect();
    if states.is_empty() {
        bail!("{} has no states to replay", args.file.display());
    }
    // Claimed once the arguments are known good, before anything is written.
    let _claim = runtime::outdir::claim(&args.out, "replay")?;
    let cfg_path =
        runtime::trace::write_config(&args.out, &cfg).context("writing the replay's config")?;
    let answers = drive(&cfg, args, &law, exe.as_deref(), &cfg_path, &states)?;
    let (rows, skipped) = pair_up(&states, &want, &fate_of, &answers);
    let c = compare(&rows);
    let limit = cfg.input_limit(j);
    let (laws, swaps_known) = recorded_laws(&recorded, j, &args.file);
    let findings = Findings {
        states_replayed: states.len() as u64,
        skipped,
        beyond_limit: beyond_limit(answers.values().copied(), limit),
        recorded_laws: laws,
        swaps_known,
    };
    write_csv(&args.out, &rows)?;
    let equation = law.builtin().map_or(law.name(), |k| k.equation());
    let what = match &exe {
        Some(p) => format!("law {equation} by {}", p.display()),
        None => format!("law {equation}"),
    };
    let summary = serde_json::json!({
        "recording": args.file,
        "joint": j,
        "recorded_law": recorded.law_of(j).name(),
        "findings": &findings,
        "candidate_law": law.name(),
        "candidate_exec": exe,
        "gains": args.gains,
        "states_replayed": states.len(),
        "comparison": &c,
    });
    std::fs::write(
        args.out.join("replay.json"),
        runtime::trace::to_json(&summary),
    )?;
    let t: Vec<f64> = rows.iter().map(|r| r.1).collect();
    let a: Vec<f64> = rows.iter().map(|r| r.2).collect();
    let b: Vec<f64> = rows.iter().map(|r| r.3).collect();
    let unit = if cfg.voltage_input() { "V" } else { "N·m" };
    figures::plot_replay(&args.out, j, &what, unit, &t, &a, &b)?;
    Ok((c, findings))
}

/// The replay's side of the stack's services: it plays the plant (states out) and the
/// supervisor (commands in) to one candidate.
struct Io {
    node: services::StackNode,
    state_pub: iceoryx2::port::publisher::Publisher<services::Svc, JointState, ()>,
    commands: iceoryx2::port::subscriber::Subscriber<services::Svc, JointCommand, ()>,
    /// The run's doorbells, fresh: the replay rings the candidate's and sleeps on the
    /// supervisor's
    bells: ipc_types::bells::Bells,
    waiter: ipc_types::wait::Waiter,
    loans: u64,
}

impl Io {
    fn open(cfg: &edrm_config::config::ValidConfig) -> anyhow::Result<Io> {
        let run = cfg.run_id.as_str();
        let node = services::node(run, "replay")?;
        let state_pub = services::publisher(&services::state(&node, run)?, "state")?;
        let commands = services::subscriber(
            &services::commands(&node, run)?,
            services::COMMAND_BUFFER,
            "command",
        )?;
        let (bells, _) = ipc_types::bells::Bells::fresh(run)?;
        Ok(Io {
            node,
            state_pub,
            commands,
            bells,
            waiter: ipc_types::wait::Waiter::from_config(cfg),
            loans: 0,
        })
    }

    /// Drops the ports; the node stays, to clean up after the candidate.
    fn close(self) -> services::StackNode {
        let Io { node, .. } = self;
        node
    }

    /// Publishes `s` and wakes the candidate.
    fn play(&mut self, s: JointState) -> anyhow::Result<()> {
        services::send(&self.state_pub, s, &mut self.loans).context("publishing a state")?;
        self.bells.ring(Wake::Controllers);
        Ok(())
    }

    /// The candidate's answer to state `seq` for `joint`, within `bound`; fails if the
    /// candidate ends or stays silent (its log named).
    fn answer(
        &self,
        seq: u64,
        joint: usize,
        bound: Duration,
        kids: &mut Children,
        log: &Path,
    ) -> anyhow::Result<f64> {
        let t0 = Instant::now();
        loop {
            while let Some(c) = self.commands.receive().context("receiving commands")? {
                if c.seq == seq && c.joint as usize == joint {
                    return Ok(c.value);
                }
            }
            if let Some(exit) = kids.reap().into_iter().next() {
                bail!(
                    "the candidate ended ({exit}) before answering state {seq}; see {}",
                    log.display()
                );
            }
            if t0.elapsed() > bound {
                bail!(
                    "the candidate did not answer state {seq} within {bound:?}; see {}",
                    log.display()
                );
            }
            // A candidate still starting gets the open state from the history when the
            // publisher updates its connections.
            use iceoryx2::port::update_connections::UpdateConnections as _;
            let _ = self.state_pub.update_connections();
            let commands = &self.commands;
            self.waiter.wait(
                self.bells.bell(Wake::Supervisor),
                || commands.has_samples().unwrap_or(true),
                now_ns() + 5_000_000,
            );
        }
    }
}

/// The candidate's command line: the replay's configuration, the joint, the law, the
/// gains given.
fn candidate_argv(args: &ReplayArgs, law: &LawId, cfg_path: &Path) -> Vec<String> {
    let mut argv = vec![
        "--config".to_string(),
        cfg_path.display().to_string(),
        "--joint".into(),
        args.joint.to_string(),
        "--law".into(),
        law.name().to_string(),
        "--instance-id".into(),
        "1".into(),
    ];
    if let Some(g) = &args.gains {
        argv.extend(["--gains".into(), g.clone()]);
    }
    argv
}

/// Plays the states to the candidate; its answer for joint `cfg`'s joint per state.
fn drive(
    cfg: &edrm_config::config::ValidConfig,
    args: &ReplayArgs,
    law: &LawId,
    exe: Option<&Path>,
    cfg_path: &Path,
    states: &[JointState],
) -> anyhow::Result<std::collections::BTreeMap<u64, f64>> {
    let mut io = Io::open(cfg)?;
    let exe = match exe {
        Some(p) => p.to_path_buf(),
        None => children::sibling("controller")?,
    };
    let argv = candidate_argv(args, law, cfg_path);
    let key = edrm_os::keys::new_key().context("drawing the candidate's key")?;
    let mut kids = Children::default();
    let log = args.out.join("controller.log");
    kids.spawn("controller", &exe, &argv, &log, Some(&key))?;
    let mut answers = std::collections::BTreeMap::new();
    let mut result = Ok(());
    for (i, s) in states.iter().enumerate() {
        let mut out = *s;
        out.publish_ns = now_ns();
        out.deadline_ns = 0;
        let bound = if i == 0 { FIRST_ANSWER } else { ANSWER };
        let answered = io
            .play(out)
            .and_then(|()| io.answer(s.seq, args.joint, bound, &mut kids, &log));
        match answered {
            Ok(v) => answers.insert(s.seq, v),
            Err(e) => {
                result = Err(e);
                break;
            }
        };
        if signals_stop() {
            result = Err(anyhow::anyhow!("interrupted"));
            break;
        }
    }
    // The end: a final state tells the candidate to leave; it is stopped if it does not.
    let mut fin = JointState::ZERO;
    fin.seq = states.last().map_or(0, |s| s.seq + 1);
    fin.flags = STATE_FINAL;
    let _ = io.play(fin);
    let ended = kids.finish(Duration::from_secs(5));
    io.close().try_cleanup_dead_nodes();
    result?;
    if let Some(e) = ended.iter().find(|e| !e.status.success()) {
        edrm_os::alarm!(
            "supervisor: the candidate ended with {e}; see {}",
            log.display()
        );
    }
    Ok(answers)
}

fn signals_stop() -> bool {
    edrm_os::signals::termination_requested()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn answers_beyond_the_limit_are_counted_with_the_worst_and_nan_counts() {
        let v = [1.0, -80.0, 45.0, 39.9];
        assert_eq!(beyond_limit(v.into_iter(), 40.0), (2, -80.0, 40.0));
        let (n, worst, _) = beyond_limit([f64::NAN, 50.0].into_iter(), 40.0);
        assert!(n == 2 && worst.is_nan());
        assert_eq!(beyond_limit([0.0].into_iter(), 40.0), (0, 0.0, 40.0));
    }

    #[test]
    fn the_findings_name_the_recorded_laws_the_states_left_out_and_answers_beyond_the_limit() {
        let f = Findings {
            states_replayed: 20_000,
            skipped: vec![
                ("recorded held".into(), 120),
                ("no recorded period".into(), 9),
            ],
            beyond_limit: (3, -80.0, 40.0),
            recorded_laws: vec![("pbvc1".into(), None), ("pbvc2".into(), Some(1515))],
            swaps_known: true,
        };
        assert_eq!(
            f.words(),
            "recorded laws pbvc1, then pbvc2 from state 1515; 129 of 20000 states left out (120 recorded held, 9 no recorded period); the candidate commanded beyond ±40 in 3 periods (worst -80.000): the supervisor would clamp those"
        );
        let plain = Findings {
            skipped: vec![],
            beyond_limit: (0, 0.0, 40.0),
            recorded_laws: vec![("pbvc1".into(), None)],
            swaps_known: false,
            ..f
        };
        assert_eq!(
            plain.words(),
            "recorded law pbvc1 (its swaps unknown: no counters.json of its run beside the recording)"
        );
    }

    #[test]
    fn the_comparison_reports_the_largest_the_rms_and_the_first_divergence() {
        let same = compare(&[(0, 0.0, 1.0, 1.0), (1, 0.001, -2.0, -2.0)]);
        assert_eq!(same.compared, 2);
        assert_eq!((same.max_abs_diff, same.rms_diff), (0.0, 0.0));
        assert_eq!(same.first_divergence, None);
        let c = compare(&[
            (0, 0.0, 1.0, 1.0),
            (1, 0.001, 2.0, 2.5),
            (2, 0.002, 0.0, -1.0),
        ]);
        assert_eq!(c.max_abs_diff, 1.0);
        assert!((c.rms_diff - ((0.25 + 1.0) / 3.0f64).sqrt()).abs() < 1e-15);
        assert_eq!(c.first_divergence, Some((1, 0.001, 2.0, 2.5)));
        let nan = compare(&[(0, 0.0, 1.0, f64::NAN)]);
        assert_eq!(nan.max_abs_diff, f64::INFINITY);
    }

    #[test]
    fn a_candidate_that_cannot_drive_the_recorded_plant_is_refused_with_why() {
        let cfg = RunConfig::paper(edrm_config::config::Scenario::Tracking, LawKind::Pbvc1);
        let e = replay_config(&cfg, 5, &LawKind::Pbvc1.into())
            .unwrap_err()
            .to_string();
        assert!(e.contains("--joint 5 is out of range"), "{e}");
        let e = replay_config(&cfg, 0, &LawKind::Torque.into())
            .unwrap_err()
            .to_string();
        assert!(e.contains("takes voltages"), "{e}");
        let r = replay_config(&cfg, 1, &LawKind::Pbvc2.into()).unwrap();
        assert_eq!(r.mode, ClockMode::Lockstep);
        assert!(r.run_id.starts_with("replay-"));
    }
}
