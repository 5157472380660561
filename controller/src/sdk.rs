//! Bring your own controller: a complete controller process around a law written
//! outside this tree, in a few lines of the law's own crate.
//!
//! ```no_run
//! use controller::sdk::{self, Description, Gain, Setup};
//! use controller::{JointInput, JointLaw, LawError, LawState};
//!
//! struct Pd { kp: f64, target: f64, last: f64 }
//! impl JointLaw for Pd {
//!     fn name(&self) -> &str { "pd" }
//!     fn step(&mut self, x: &JointInput) -> f64 { self.last = self.kp * (self.target - x.q_rad); self.last }
//!     fn export_state(&self) -> LawState { sdk::state_of(self, [self.last, 0.0, 0.0, 0.0]) }
//!     fn import_state(&mut self, s: &LawState) -> Result<(), LawError> { self.last = s.values[0]; Ok(()) }
//!     fn shift_estimate(&mut self, _dv_v: f64) {}
//! }
//!
//! fn main() -> std::process::ExitCode {
//!     let about = Description::new("pd", "u = kp (1 − q)")
//!         .gain(Gain::new("kp", "V/rad", 100.0).range(0.0, 1e4));
//!     sdk::run(about, |s: &Setup| Ok(Box::new(Pd { kp: s.gain("kp"), target: 1.0, last: 0.0 })))
//! }
//! ```
//!
//! [`run`] gives the law everything a built-in controller has: the command line the
//! supervisor starts controllers with (`--config --joint --law --instance-id --shadow
//! --gains`, and `--describe`), the key handed over through an inherited descriptor,
//! commands tagged under it, the roster, shadow following (state import for the same
//! law, back-calculation through [`JointLaw::shift_estimate`] across laws), liveness
//! (it answers every state), a clean stop on SIGTERM or when its supervisor dies, its
//! counters beside the run's configuration and a closing line.
//!
//! The protocol an executable must speak to be a controller of the stack (the Python
//! SDK speaks it too; docs/GUIDE.md, "Write your own controller"):
//! - `EXE --describe` prints one JSON object — `{"protocol": 1, "name", "equation",
//!   "gains": [{"name", "unit", "default", "min", "max"}]}` — and exits 0. The name
//!   follows [`LawId::parse`]'s rules; it is the law's identity in the roster, status,
//!   `top`, events and recordings, and its commands carry its code ([`LawId::code`]).
//! - `EXE --config FILE --joint J --law NAME --instance-id ID [--shadow] [--gains
//!   NAME=VALUE,…]` runs it: the key is 16 bytes on the descriptor named by
//!   `EDRM_KEY_FD`; it answers each `edrm::JointState.v2` with one tagged
//!   `edrm::JointCommand.v2`; it exits 0 after the final state, 3 when stopped before.
//! - `EXE --config FILE --spare --instance-id ID [--quiet-start]` (when its description
//!   says `"spares": true`) is a warm spare: [`wire::spare`]'s protocol, as the
//!   stack's own controller speaks it ([`spare`]).

use crate::law::{JointLaw, LawState};
use crate::process::{self, Assignment, ControllerCounters, Laws};
use anyhow::Context as _;
use edrm_config::config::{JointConfig, LawId, RunConfig, ValidConfig};
use serde::Serialize;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

/// The version of the protocol above that `--describe` reports.
pub const PROTOCOL: u32 = 1;

/// One gain of a law: its name (as `--gains` and the stack file spell it), unit,
/// default and the range a value must lie in.
#[derive(Debug, Clone, PartialEq, Serialize, serde::Deserialize)]
pub struct Gain {
    /// Name, e.g. `kp`
    pub name: String,
    /// Unit, e.g. `V/rad`
    pub unit: String,
    /// Value when `--gains` does not set it
    pub default: f64,
    /// Smallest value accepted
    pub min: f64,
    /// Largest value accepted
    pub max: f64,
}

impl Gain {
    /// A gain `name` [`unit`] with default `default`, any finite value accepted.
    pub fn new(name: &str, unit: &str, default: f64) -> Gain {
        Gain {
            name: name.into(),
            unit: unit.into(),
            default,
            min: f64::MIN,
            max: f64::MAX,
        }
    }

    /// Accepts values in `[min, max]` only.
    pub fn range(mut self, min: f64, max: f64) -> Gain {
        self.min = min;
        self.max = max;
        self
    }
}

/// What a controller says of its law (`--describe`).
#[derive(Debug, Clone, PartialEq, Serialize, serde::Deserialize)]
pub struct Description {
    /// The protocol version ([`PROTOCOL`])
    pub protocol: u32,
    /// The law's name ([`LawId::parse`]'s rules)
    pub name: String,
    /// Its equation or a one-line summary, for people
    pub equation: String,
    /// Its gains
    pub gains: Vec<Gain>,
    /// It can be a warm spare (`--spare`, [`wire::spare`]); absent in an older
    /// SDK's description, whose executable the stack then always starts as a process
    #[serde(default)]
    pub spares: bool,
}

impl Description {
    /// A law named `name` (`equation`: what it computes), no gains yet.
    pub fn new(name: &str, equation: &str) -> Description {
        Description {
            protocol: PROTOCOL,
            name: name.into(),
            equation: equation.into(),
            gains: Vec::new(),
            spares: true,
        }
    }

    /// Adds a gain.
    pub fn gain(mut self, g: Gain) -> Description {
        self.gains.push(g);
        self
    }

    /// The gains with `spec` (`NAME=VALUE,…`) over their defaults; an error names the
    /// gain and what is wrong with it (unknown, not a number, out of its range).
    pub fn gains_with(&self, spec: &str) -> Result<BTreeMap<String, f64>, String> {
        let mut out: BTreeMap<String, f64> = self
            .gains
            .iter()
            .map(|g| (g.name.clone(), g.default))
            .collect();
        for (name, v) in crate::law::parse_gains(spec)? {
            let Some(g) = self.gains.iter().find(|g| g.name == name) else {
                let known: Vec<&str> = self.gains.iter().map(|g| g.name.as_str()).collect();
                return Err(format!(
                    "gain {name:?} does not exist for law {} (its gains: {})",
                    self.name,
                    if known.is_empty() {
                        "none".to_string()
                    } else {
                        known.join(", ")
                    }
                ));
            };
            if !(g.min..=g.max).contains(&v) {
                return Err(format!(
                    "gain {name} = {v} of law {} is outside its range [{}, {}] {}",
                    self.name, g.min, g.max, g.unit
                ));
            }
            out.insert(name.to_string(), v);
        }
        Ok(out)
    }

    /// A law named like a built-in one (a reimplementation, e.g. law (24) in another
    /// language) takes the run configuration's gains of that law as its defaults
    /// (`joints[j].gains.<law>.<name>`), as the built-in controller would; the Python
    /// SDK does the same.
    pub fn default_from_config(&mut self, joint: &edrm_config::params::JointGains, id: &LawId) {
        let Some(law) = id.builtin() else { return };
        for g in &mut self.gains {
            if let Some(v) = joint.get(law, &g.name) {
                g.default = v;
            }
        }
    }

    /// The description's own faults: a name the stack cannot show, a gain named twice,
    /// a default outside its range.
    pub fn check(&self) -> Result<LawId, String> {
        let id = LawId::parse(&self.name)?;
        for (i, g) in self.gains.iter().enumerate() {
            if self.gains[..i].iter().any(|o| o.name == g.name) {
                return Err(format!("gain {:?} is described twice", g.name));
            }
            if !(g.min..=g.max).contains(&g.default) || !g.default.is_finite() {
                return Err(format!(
                    "gain {}: default {} is outside its range [{}, {}]",
                    g.name, g.default, g.min, g.max
                ));
            }
        }
        Ok(id)
    }
}

/// What a law is built from: the run's configuration, its joint and its gains.
pub struct Setup<'a> {
    /// The run's configuration (rate, scenario, every joint's link and motor, limits)
    pub cfg: &'a ValidConfig,
    /// The joint this controller drives
    pub joint: usize,
    /// The law's gains: the defaults with the `--gains` overrides, checked
    pub gains: BTreeMap<String, f64>,
}

impl Setup<'_> {
    /// Gain `name` (described, so always present; NaN for a name not described).
    pub fn gain(&self, name: &str) -> f64 {
        self.gains.get(name).copied().unwrap_or(f64::NAN)
    }

    /// The control period [s].
    pub fn period_s(&self) -> f64 {
        self.cfg.period_s()
    }

    /// This joint's link, motor and the paper's gains.
    pub fn joint_config(&self) -> &JointConfig {
        &self.cfg.joints[self.joint]
    }
}

/// The command line every controller of the stack takes (see the module's protocol).
#[derive(Debug, clap::Parser)]
#[command(
    about = "A controller process of the edrm stack (started by `supervisor run` / `swap --exec`)"
)]
struct Args {
    /// Print this law's description (JSON) and exit.
    #[arg(long)]
    describe: bool,
    /// The run configuration the supervisor wrote (JSON).
    #[arg(long, required_unless_present = "describe")]
    config: Option<PathBuf>,
    /// The joint this process controls.
    #[arg(long, default_value_t = 0)]
    joint: usize,
    /// The law the supervisor started it for; must be this controller's own.
    #[arg(long)]
    law: Option<String>,
    /// Instance id assigned by the supervisor; commands carry it.
    #[arg(long, default_value_t = 0)]
    instance_id: u64,
    /// Start as a shadow: follow the controller in charge, take over when the roster
    /// names this instance.
    #[arg(long)]
    shadow: bool,
    /// Gain overrides `NAME=VALUE,…` (see `--describe` for the names and ranges).
    #[arg(long)]
    gains: Option<String>,
    /// Start as a warm spare (`wire::spare`): open the node and ports, say so, and
    /// wait on standard input for the supervisor's assignment (joint, gains), then run
    /// as that joint's shadow; exit 0 unused at end of input. The supervisor starts
    /// spares of an executable the run names (`failover.exec_spares`).
    #[arg(long, conflicts_with_all = ["law", "gains", "shadow"])]
    spare: bool,
    /// A spare started while the loop runs: its start-up at the lowest priority.
    #[arg(long, requires = "spare")]
    quiet_start: bool,
}

/// Runs a controller process for the law `build` makes: parses the command line, reads
/// the key, runs the loop, writes the counters and says the closing line. Returns the
/// exit status (`main` returns it): 0 after the run's end, 2 on an error (said on
/// stderr), 3 when stopped before the end.
pub fn run<F>(about: Description, build: F) -> ExitCode
where
    F: Fn(&Setup) -> anyhow::Result<Box<dyn JointLaw>>,
{
    use clap::Parser as _;
    let args = Args::parse();
    let id = match about.check() {
        Ok(id) => id,
        Err(e) => {
            eprintln!(
                "{}: this controller's description is wrong: {e}",
                about.name
            );
            return ExitCode::from(2);
        }
    };
    if args.describe {
        println!("{}", serde_json::to_string(&about).unwrap_or_default());
        return ExitCode::SUCCESS;
    }
    edrm_os::log::init();
    edrm_os::signals::install();
    edrm_os::signals::terminate_with_parent();
    let config = args.config.clone().unwrap_or_default();
    if args.spare {
        return run_spare(&args, &config, &about, &id, &build);
    }
    let who = format!(
        "controller {} (joint {}, instance {})",
        about.name, args.joint, args.instance_id
    );
    match start(&args, &config, &about, id, build) {
        Ok(c) => closing(&config, args.instance_id, &who, args.shadow, c, None),
        Err(e) => {
            edrm_os::alarm!("{who}: error: {e:#}");
            ExitCode::from(2)
        }
    }
}

/// [`run`] as a warm spare: warms the law, then runs each life it is assigned.
fn run_spare<F>(args: &Args, config: &Path, about: &Description, id: &LawId, build: &F) -> ExitCode
where
    F: Fn(&Setup) -> anyhow::Result<Box<dyn JointLaw>>,
{
    let warm = |cfg: &ValidConfig| {
        if let Ok(mut law) = setup_of(cfg, 0, about, id, None).and_then(|s| build(&s)) {
            process::Spare::warm(law.as_mut());
        }
    };
    let life = |cfg: &ValidConfig,
                spare: &process::Spare,
                key: wire::auth::Key,
                a: wire::spare::Assignment,
                instance_id: u64| {
        if a.law != *id || a.joint >= cfg.joints() {
            anyhow::bail!(
                "assigned joint {} law {}: this spare runs law {id} on a joint of the arm ({} joints)",
                a.joint,
                a.law,
                cfg.joints()
            );
        }
        let setup = setup_of(cfg, a.joint, about, id, a.gains.as_deref())?;
        let law = build(&setup).context("building the law")?;
        let role = Assignment {
            joint: a.joint,
            law: id.clone(),
            instance_id,
            inject: None,
            shadow: true,
            key,
        };
        spare.run(cfg, role, Laws::Joint(law), a.from_seq)
    };
    spare(config, args.instance_id, args.quiet_start, warm, life)
}

/// The setup of `about`'s law on `joint` of `cfg`: the gains its description gives,
/// the configuration's for this law over them, `gains` (`NAME=VALUE,…`) over those.
fn setup_of<'a>(
    cfg: &'a ValidConfig,
    joint: usize,
    about: &Description,
    id: &LawId,
    gains: Option<&str>,
) -> anyhow::Result<Setup<'a>> {
    let mut about = about.clone();
    about.default_from_config(&cfg.joints[joint].gains, id);
    let gains = about
        .gains_with(gains.unwrap_or(""))
        .map_err(anyhow::Error::msg)?;
    Ok(Setup { cfg, joint, gains })
}

fn start<F>(
    args: &Args,
    config: &Path,
    about: &Description,
    id: LawId,
    build: F,
) -> anyhow::Result<ControllerCounters>
where
    F: Fn(&Setup) -> anyhow::Result<Box<dyn JointLaw>>,
{
    if let Some(asked) = &args.law {
        if *asked != about.name {
            anyhow::bail!(
                "started for law {asked:?}, but this controller runs law {:?}",
                about.name
            );
        }
    }
    let cfg = RunConfig::load(config)?;
    if args.joint >= cfg.joints() {
        anyhow::bail!(
            "--joint {} is out of range: the arm has {} joints",
            args.joint,
            cfg.joints()
        );
    }
    let setup = setup_of(&cfg, args.joint, about, &id, args.gains.as_deref())?;
    let law = build(&setup).context("building the law")?;
    let key = edrm_os::keys::inherited_key().map_err(anyhow::Error::msg)?;
    process::run(
        &cfg,
        Assignment {
            joint: args.joint,
            law: id,
            instance_id: args.instance_id,
            inject: None,
            shadow: args.shadow,
            key,
        },
        Laws::Joint(law),
    )
}

/// A warm spare's lives (see [`wire::spare`]): its ports opened (at a low
/// priority with `quiet_start`), `warm` run once, then, for each life, it says it is
/// ready, waits for its assignment and runs it with `life` (given the configuration,
/// the open spare, its key, the assignment and the life's instance id); a life retired
/// ([`edrm_os::signals::RETIRE_SIGNAL`]) reports its counters and the spare is
/// ready again. The exit status of the last life, as [`closing`] says it; 0 when it was
/// not needed; 2 on an error.
#[doc(hidden)]
pub fn spare(
    config: &Path,
    instance_id: u64,
    quiet_start: bool,
    warm: impl FnOnce(&ValidConfig),
    mut life: impl FnMut(
        &ValidConfig,
        &process::Spare,
        wire::auth::Key,
        wire::spare::Assignment,
        u64,
    ) -> anyhow::Result<ControllerCounters>,
) -> ExitCode {
    let mut who = format!("controller (spare, instance {instance_id})");
    let lives = (|| -> anyhow::Result<Option<(ControllerCounters, u64)>> {
        use edrm_os::rt;
        let cfg = RunConfig::load(config)?;
        let key = edrm_os::keys::inherited_key().map_err(anyhow::Error::msg)?;
        if quiet_start {
            start_quietly();
        }
        if let Some(w) = rt::lock_memory(&cfg) {
            edrm_os::alarm!("{who}: warning: {w}");
        }
        let spare = process::Spare::open(&cfg, instance_id)?;
        warm(&cfg);
        if quiet_start && !(rt::set_policy(libc::SCHED_OTHER) && rt::set_nice(0)) {
            edrm_os::alarm!("{who}: warning: could not return to nice 0 (needs root or CAP_SYS_NICE): it runs at nice 19 once assigned");
        }
        edrm_os::signals::install_retire();
        let stop = edrm_os::signals::termination_requested;
        loop {
            if !ipc_types::spare_pipe::say_ready().map_err(anyhow::Error::msg)? {
                return Ok(None);
            }
            let Some(a) = ipc_types::spare_pipe::wait_for_assignment(100, stop)
                .map_err(anyhow::Error::msg)?
            else {
                return Ok(None);
            };
            // A retirement signalled while it waited retires no life (a stray `kill
            // -USR1` used to end the next life at its first state: the swap that took
            // it got no answer, issue 36 #7). The supervisor signals only a life it
            // handed out.
            let _ = edrm_os::signals::take_retire();
            let id = a.instance_id.unwrap_or(instance_id);
            who = format!("controller (joint {}, instance {id}, a spare)", a.joint);
            let c = life(&cfg, &spare, key, a, id)?;
            if !c.retired_to_spare {
                return Ok(Some((c, id)));
            }
            report(config, id, &who, true, c, None);
            who = format!("controller (spare, instance {id} retired)");
        }
    })();
    spare_exit(config, &who, lives)
}

/// The exit of a spare whose `lives` ended: its last life's closing, "not needed", or
/// the error.
fn spare_exit(
    config: &Path,
    who: &str,
    lives: anyhow::Result<Option<(ControllerCounters, u64)>>,
) -> ExitCode {
    match lives {
        Ok(Some((c, id))) => closing(config, id, who, true, c, None),
        Ok(None) => {
            edrm_os::detail!("{who}: not needed (any more); exiting");
            ExitCode::SUCCESS
        }
        Err(e) => {
            edrm_os::alarm!("{who}: error: {e:#}");
            ExitCode::from(2)
        }
    }
}

/// A spare started while the loop runs: its start-up (node, ports, the law's first
/// run) at the lowest priority, so it never competes with the chain (SCHED_IDLE where it
/// can come back from it, else nice 19); it returns to the default once it only waits.
fn start_quietly() {
    use edrm_os::rt;
    let idle = rt::can_leave_idle() && rt::set_policy(libc::SCHED_IDLE);
    if !idle {
        rt::set_nice(19);
    }
}

/// Writes the counters beside the configuration (`controller.ID.json`) and says the
/// closing line; the exit status says whether the run ended (0) or the process was
/// stopped before (3). `torque_joints`: law (45)'s joint count, for its limiter's line.
#[doc(hidden)]
pub fn closing(
    config: &Path,
    instance_id: u64,
    who: &str,
    shadow: bool,
    c: ControllerCounters,
    torque_joints: Option<usize>,
) -> ExitCode {
    let c = report(config, instance_id, who, shadow, c, torque_joints);
    // 0 only when the run ended; a controller stopped before that (SIGTERM) exits with
    // 3, so the supervisor can tell a retirement from the end.
    if c.saw_final {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(3)
    }
}

/// The counters part of [`closing`]: `controller.ID.json` beside `config` and the
/// summary line. A warm spare reports each of its lives so.
#[doc(hidden)]
pub fn report(
    config: &Path,
    instance_id: u64,
    who: &str,
    shadow: bool,
    mut c: ControllerCounters,
    torque_joints: Option<usize>,
) -> ControllerCounters {
    c.cpu_mask = edrm_os::rt::current_cpu_mask();
    let path = config.with_file_name(format!("controller.{instance_id}.json"));
    let json = serde_json::to_string_pretty(&c).unwrap_or_default() + "\n";
    if let Err(e) = std::fs::write(&path, json) {
        edrm_os::alarm!("{who}: warning: {} not written: {e}", path.display());
    }
    if let Some(joints) = torque_joints {
        edrm_os::say!(
            "{who}: torque limiter (46) active in {:?} samples per joint",
            &c.torque_limited[..joints]
        );
    }
    edrm_os::say!(
        "{who}: answered {} states, skipped {} superseded, {} allocations in the loop ({} more inside iceoryx2's loans); shadow periods: {} imported, {} back-calculated; {}",
        c.answered, c.skipped, c.loop_allocations, c.iceoryx2_loan_allocations, c.imported, c.back_calculated,
        match (shadow, c.took_over) {
            (false, _) => "in charge from the start".to_string(),
            (true, true) => format!("took over at state {}", c.took_over_at_seq),
            (true, false) => "never took over".to_string(),
        }
    );
    c
}

/// How long [`describe`] waits for an executable's description.
pub const DESCRIBE_TIMEOUT: std::time::Duration = std::time::Duration::from_secs(3);
/// The most [`describe`] reads of a description (and of its error output) [bytes]; a
/// law's description is a few hundred.
pub const DESCRIBE_MAX_BYTES: usize = 64 * 1024;

/// The likely fix for a `--describe` that failed with `last` as its last line of
/// stderr (issue 41: a Python law without the `edrm` package on the interpreter's path
/// was told only "is it a controller of this stack?").
pub fn describe_fix(last: &str) -> &'static str {
    if last.contains("No module named 'edrm'") || last.contains("No module named 'iceoryx2'") {
        "the Python SDK is not installed for the interpreter that ran it: python3 -m venv .venv && .venv/bin/pip install ./sdk/python, then run the stack with PATH=$PWD/.venv/bin:$PATH (or point the script's #! line at .venv/bin/python)"
    } else if last.contains("No such file or directory") || last.contains("not found") {
        "its interpreter or a file it needs is missing: check the #! line and that the interpreter is on PATH"
    } else if last.contains("Permission denied") {
        "it cannot be executed: chmod +x it, and check the #! line's interpreter"
    } else {
        "is it a controller of this stack (controller::sdk, the C SDK or the Python edrm package)? Run it with --describe yourself to see all it says"
    }
}

/// Asks the controller executable `exe` for its law (`EXE --describe`): the law's
/// identity (its description checked) and the description, waiting at most
/// [`DESCRIBE_TIMEOUT`] and reading at most [`DESCRIBE_MAX_BYTES`], from a process
/// group of its own that is killed once it exits or overruns (nothing it started stays
/// behind or holds the answer up); an error says what the executable did instead (not
/// started, exited with a status, printed no description or not UTF-8, printed too
/// much, took too long). Never called in a period's path: by `supervisor swap` before it
/// asks, and by the launch before the loop.
pub fn describe(exe: &Path) -> anyhow::Result<(LawId, Description)> {
    use edrm_os::capture;
    let got = capture::run_bounded(
        std::process::Command::new(exe).arg("--describe"),
        DESCRIBE_TIMEOUT,
        DESCRIBE_MAX_BYTES,
    )
    .with_context(|| format!("{}: could not be started", exe.display()))?;
    if let Some(o) = got.overrun {
        anyhow::bail!(
            "{} --describe {} (killed with every process it started)",
            exe.display(),
            o.describe(DESCRIBE_TIMEOUT, DESCRIBE_MAX_BYTES)
        );
    }
    describe_succeeded(exe, &got)?;
    let shown = || shown_output(&got.stdout);
    let out = std::str::from_utf8(&got.stdout).map_err(|_| {
        anyhow::anyhow!(
            "{} --describe printed no description of a law (docs/GUIDE.md, \"Write your own controller\"): {}",
            exe.display(),
            shown()
        )
    })?;
    let d: Description = serde_json::from_str(out.trim()).with_context(|| {
        format!(
            "{} --describe printed no description of a law (docs/GUIDE.md, \"Write your own controller\"): {}",
            exe.display(),
            shown()
        )
    })?;
    if d.protocol != PROTOCOL {
        anyhow::bail!(
            "{} speaks protocol {}, this stack protocol {PROTOCOL}",
            exe.display(),
            d.protocol
        );
    }
    let id = d
        .check()
        .map_err(|e| anyhow::anyhow!("{}'s description: {e}", exe.display()))?;
    Ok((id, d))
}

/// A `--describe` that did not exit 0 fails, naming its last line of stderr and what
/// to do about it.
fn describe_succeeded(exe: &Path, got: &edrm_os::capture::Captured) -> anyhow::Result<()> {
    let err = String::from_utf8_lossy(&got.stderr);
    match got.status {
        Some(s) if s.success() => {}
        status => {
            // The last line that says something: a Python traceback's first line is
            // "Traceback (most recent call last):", its last the error itself.
            let last = err
                .lines()
                .rev()
                .find(|l| !l.trim().is_empty())
                .unwrap_or("no message");
            anyhow::bail!(
                "{} --describe failed ({}): {last} — {}",
                exe.display(),
                status.map_or("no status".into(), |s| s.to_string()),
                describe_fix(last)
            )
        }
    }
    Ok(())
}

/// What a `--describe` printed, shortened for an error: its length, whether it is
/// UTF-8, its first 200 characters.
fn shown_output(stdout: &[u8]) -> String {
    let text = String::from_utf8_lossy(stdout);
    format!(
        "{} bytes{}: {:?}",
        stdout.len(),
        if std::str::from_utf8(stdout).is_err() {
            ", not UTF-8"
        } else {
            ""
        },
        text.chars().take(200).collect::<String>()
    )
}

/// A state of law `law` with `values` (what [`JointLaw::export_state`] returns): the
/// law's wire code filled in from its name.
pub fn state_of(law: &dyn JointLaw, values: [f64; 4]) -> LawState {
    LawState {
        law: edrm_config::config::law_code_of(law.name()),
        values,
    }
}

/// The allocation counter a controller's `controller.ID.json` reads
/// (`loop_allocations`): install it in the controller's `main.rs` with
/// `#[global_allocator] static ALLOC: controller::sdk::CountingAlloc = controller::sdk::CountingAlloc;`
/// — without it the count reads 0 whatever the loop does.
pub use edrm_os::alloc::CountingAlloc;

#[cfg(test)]
mod tests {
    #[test]
    fn a_failed_description_shows_the_last_line_its_executable_said() {
        use std::os::unix::fs::PermissionsExt as _;
        let dir = std::env::temp_dir().join(format!("edrm-describe-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let exe = dir.join("law.py");
        std::fs::write(
            &exe,
            "#!/bin/sh\necho 'Traceback (most recent call last):' >&2\necho '  File \"law.py\", line 3' >&2\necho 'IndentationError: unexpected indent' >&2\necho >&2\nexit 1\n",
        )
        .unwrap();
        std::fs::set_permissions(&exe, std::fs::Permissions::from_mode(0o755)).unwrap();
        let e = format!("{:#}", describe(&exe).unwrap_err());
        assert!(
            e.contains("--describe failed (exit status: 1): IndentationError: unexpected indent"),
            "{e}"
        );
        // A Python law whose interpreter has no `edrm`: the fix is named (issue 41).
        std::fs::write(
            &exe,
            "#!/bin/sh\necho 'Traceback (most recent call last):' >&2\necho \"ModuleNotFoundError: No module named 'edrm'\" >&2\nexit 1\n",
        )
        .unwrap();
        let e = format!("{:#}", describe(&exe).unwrap_err());
        std::fs::remove_dir_all(&dir).unwrap();
        assert!(
            e.contains("No module named 'edrm' — the Python SDK is not installed")
                && e.contains("pip install ./sdk/python"),
            "{e}"
        );
    }

    use super::*;

    #[test]
    fn gains_are_checked_against_the_description() {
        let d = Description::new("pd-ff", "u = kp e + kd ė")
            .gain(Gain::new("kp", "V/rad", 100.0).range(0.0, 1e4))
            .gain(Gain::new("kd", "V·s/rad", 5.0));
        assert_eq!(d.check().unwrap().name(), "pd-ff");
        let g = d.gains_with("kp=250").unwrap();
        assert_eq!((g["kp"], g["kd"]), (250.0, 5.0));
        let e = d.gains_with("kp=-1").unwrap_err();
        assert!(e.contains("outside its range [0, 10000]"), "{e}");
        let e = d.gains_with("ki=1").unwrap_err();
        assert!(
            e.contains("\"ki\" does not exist") && e.contains("kp, kd"),
            "{e}"
        );
        assert!(d.gains_with("kp=inf").is_err());
        assert!(d.gains_with("kp").is_err());
        let twice = d.clone().gain(Gain::new("kp", "V/rad", 1.0));
        assert!(twice.check().unwrap_err().contains("twice"));
        let bad_default = Description::new("x", "").gain(Gain::new("a", "", 5.0).range(0.0, 1.0));
        assert!(bad_default.check().is_err());
        assert!(Description::new("Bad Name", "").check().is_err());
        // The description round-trips through its JSON (what `--describe` prints).
        let json = serde_json::to_string(&d).unwrap();
        assert_eq!(serde_json::from_str::<Description>(&json).unwrap(), d);
        assert!(
            json.starts_with("{\"protocol\":1,\"name\":\"pd-ff\""),
            "{json}"
        );
    }

    #[test]
    fn a_reimplemented_built_in_law_takes_the_runs_gains_as_its_defaults() {
        use edrm_config::config::{LawKind, Scenario};
        let joint = edrm_config::presets::joint_gains(Scenario::Tracking, 0);
        let d = Description::new("pbvc1", "(24)")
            .gain(Gain::new("k", "V/rad", 1.0))
            .gain(Gain::new("gamma", "rad·s/V", 2.0))
            .gain(Gain::new("extra", "-", 3.0));
        let mut mine = d.clone();
        mine.default_from_config(&joint, &LawKind::Pbvc1.into());
        let g = mine.gains_with("").unwrap();
        assert_eq!((g["k"], g["gamma"], g["extra"]), (150.0, 0.0013, 3.0));
        // An external law's defaults are its own.
        let mut ext = d.clone();
        ext.default_from_config(&joint, &LawId::parse("pd").unwrap());
        assert_eq!(ext, d);
    }
}
