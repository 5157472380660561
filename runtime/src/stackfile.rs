//! The stack file: one TOML file describes a run — the arm (each joint's link and
//! motor), each joint's law and gains, rate, limits, disturbance, clock and wake modes,
//! real-time settings, failover and scripted swaps.
//!
//! Its schema is [`RunConfig`] itself (the configuration every process reads), so there
//! is one list of fields, and a run's `config.toml` (written by [`to_toml`]) given back
//! reproduces it. A file may leave out any field: what it leaves out is the paper's
//! experiment (`RunConfig::paper` for its scenario and law, one entry of `[[joints]]`
//! per joint, each defaulting to the paper's joint of that index). A top-level
//! `law = "pbvc2"` sets the law of every joint that does not name its own.
//!
//! Precedence: the paper's defaults, then the file, then each `--set PATH=VALUE`, then
//! the flags typed on the command line. Unknown keys are refused; every error names the
//! field's path (`joints[1].gains.pbvc1.k`).

use anyhow::{anyhow, bail, Context};
use edrm_config::config::{defaults, ConfigError, LawKind, RunConfig, Scenario};
use serde::Deserialize;
use toml::{Table, Value};

/// What the command line chose that shapes the defaults (the paper's gains depend on the
/// scenario, the joints' on their law and number).
#[derive(Debug, Clone, Copy, Default)]
pub struct Base {
    /// `--scenario`, if typed
    pub scenario: Option<Scenario>,
    /// `--law`, if typed: every joint's law
    pub law: Option<LawKind>,
    /// `--joints`, if typed
    pub joints: Option<usize>,
}

/// The configuration of the stack file at `path` (none: the defaults, called
/// `default_origin` in messages) with the `--set` edits `sets`, on the defaults `base`
/// shapes: read ([`read_file`]), its relative `arm.urdf` taken from its directory,
/// parsed ([`parse`]). Not yet validated.
pub fn load(
    path: Option<&std::path::Path>,
    default_origin: &str,
    sets: &[String],
    base: Base,
) -> anyhow::Result<RunConfig> {
    let (text, origin) = match path {
        Some(p) => (read_file(p)?, p.display().to_string()),
        None => (String::new(), default_origin.to_string()),
    };
    let dir = path.map(|p| p.parent().unwrap_or(std::path::Path::new("")));
    parse(&text, &origin, dir, sets, base)
}

/// The largest stack file read [bytes]: the paper's experiment is 3 KB, an 8-joint arm
/// with every field 10 KB.
pub const MAX_FILE_BYTES: u64 = 1 << 20;

/// Reads text file `path` for `what` (e.g. `--config`), at most `max_bytes` of it: a
/// device or a huge file (`/dev/zero`) is refused, never read without bound.
pub fn read_bounded(path: &std::path::Path, what: &str, max_bytes: u64) -> anyhow::Result<String> {
    use std::io::Read as _;
    let file = std::fs::File::open(path)
        .with_context(|| format!("{what} {}: cannot read it", path.display()))?;
    let mut bytes = Vec::new();
    file.take(max_bytes + 1)
        .read_to_end(&mut bytes)
        .with_context(|| format!("{what} {}: cannot read it", path.display()))?;
    if bytes.len() as u64 > max_bytes {
        bail!(
            "{what} {}: longer than {} KiB, which no stack file is (is it the right file?)",
            path.display(),
            max_bytes / 1024
        );
    }
    String::from_utf8(bytes).map_err(|_| anyhow!("{what} {}: not UTF-8 text", path.display()))
}

/// Reads a stack file (at most [`MAX_FILE_BYTES`]).
pub fn read_file(path: &std::path::Path) -> anyhow::Result<String> {
    read_bounded(path, "--config", MAX_FILE_BYTES)
}

/// A value of the file, read as `T`, the error naming `path`.
fn read<T: for<'de> Deserialize<'de>>(value: Value, path: &str) -> anyhow::Result<T> {
    T::deserialize(value).map_err(|e| anyhow!("{path}: {}", e.message()))
}

/// The configuration described by stack-file text `text` (from `origin`, for messages;
/// the file in `file_dir`, if it is one) with the `--set` edits `sets`, on the
/// defaults `base` shapes. Not yet validated.
pub fn parse(
    text: &str,
    origin: &str,
    file_dir: Option<&std::path::Path>,
    sets: &[String],
    base: Base,
) -> anyhow::Result<RunConfig> {
    let mut user: Table = text
        .parse()
        .map_err(|e: toml::de::Error| anyhow!("{origin}: not a valid TOML file: {e}"))?;
    // Edits of the joints wait for the arm to be laid out (the file's, or the default
    // one): they change its joints element by element, and never add one.
    let (joint_sets, other_sets): (Vec<&String>, Vec<&String>) =
        sets.iter().partition(|s| edits_joints(s));
    urdf_beside_the_file(&mut user, file_dir);
    for set in other_sets {
        apply_set(&mut user, set, Grow::Yes).with_context(|| format!("--set {set}"))?;
    }
    let scenario = match (base.scenario, user.get("scenario")) {
        (Some(s), _) => s,
        (None, Some(v)) => read(v.clone(), "scenario")?,
        (None, None) => defaults::SCENARIO,
    };
    let all_law = match user.remove("law") {
        Some(v) => Some(read::<LawKind>(v, "law")?),
        None => None,
    };
    let n = joint_count(&user, origin, base.joints)?;
    let law = base.law.or(all_law).unwrap_or(defaults::LAW);
    // A URDF's arm holds the links: the default joints lose theirs, a file's joint may
    // not give one (which link would move it?).
    let urdf = user.get("arm").and_then(|a| a.get("urdf")).is_some();
    if urdf {
        no_link_beside_a_urdf(&user, origin)?;
    }
    let mut default = defaults(scenario, law, n);
    if urdf {
        default.joints.iter_mut().for_each(|jc| jc.link = None);
    }
    let mut merged = Value::try_from(default).context("the default configuration as TOML")?;
    merge(&mut merged, Value::Table(user));
    if let Value::Table(t) = &mut merged {
        for set in joint_sets {
            apply_set(t, set, Grow::No).with_context(|| {
                format!("--set {set}: the arm has {n} joints (0 to {}); --joints N or the file's [[joints]] entries set how many", n - 1)
            })?;
        }
    }
    let mut cfg: RunConfig = serde_path_to_error::deserialize(merged).map_err(|e| {
        let path = e.path().to_string();
        anyhow!("{origin}: {path}: {}", e.into_inner().message())
    })?;
    cfg.scenario = scenario;
    if let Some(l) = base.law {
        cfg.set_law(l);
    }
    Ok(cfg)
}

/// A URDF sits beside the stack file that names it: a relative `arm.urdf` of the file
/// is taken from `file_dir` (one of `--set arm.urdf=` from the current directory, as
/// `exec` is).
fn urdf_beside_the_file(user: &mut Table, file_dir: Option<&std::path::Path>) {
    if let (Some(dir), Some(Value::Table(arm))) = (file_dir, user.get_mut("arm")) {
        if let Some(Value::String(p)) = arm.get_mut("urdf") {
            if std::path::Path::new(p.as_str()).is_relative() {
                *p = dir.join(&*p).to_string_lossy().into_owned();
            }
        }
    }
}

/// The run's joint count: `--joints` (`given`), the file's `[[joints]]` entries (which
/// must agree with it), or the default.
fn joint_count(user: &Table, origin: &str, given: Option<usize>) -> anyhow::Result<usize> {
    let file_joints = match user.get("joints") {
        Some(Value::Array(a)) => Some(a.len()),
        Some(_) => bail!(
            "{origin}: joints: must be an array of tables ([[joints]] entries, one per joint)"
        ),
        None => None,
    };
    Ok(match (given, file_joints) {
        (Some(n), Some(f)) if n != f => bail!(
            "--joints {n} contradicts {origin}, which describes {f} joints: drop --joints or change the file's [[joints]] entries"
        ),
        (Some(n), _) | (None, Some(n)) => n,
        (None, None) => defaults::JOINTS,
    })
}

/// A URDF's arm holds the links: a file's joint may not give one (which link would
/// move it?).
fn no_link_beside_a_urdf(user: &Table, origin: &str) -> anyhow::Result<()> {
    if let Some(Value::Array(joints)) = user.get("joints") {
        if let Some(j) = joints.iter().position(|jt| jt.get("link").is_some()) {
            bail!("{origin}: joints[{j}].link: the arm's links come from arm.urdf; drop the link (the joint's motor, law and gains stay)");
        }
    }
    Ok(())
}

/// What a file is laid over: the paper's experiment for `scenario` with `joints` joints
/// run by `law`, the default clock, a run id of this process.
fn defaults(scenario: Scenario, law: LawKind, joints: usize) -> RunConfig {
    let mut d = RunConfig::paper(scenario, law);
    d.run_id = format!("edrm-{}", std::process::id());
    d.mode = defaults::MODE;
    d.joints = edrm_config::config::paper_joints(scenario, law, joints);
    d
}

/// The configuration as a stack file: every field, in the schema's order.
///
/// The watchdogs a file leaves to the rate (`miss_limit`, `failover.hold_periods`) are
/// written as the periods this run resolved them to, so the file says what ran.
pub fn to_toml(cfg: &RunConfig) -> anyhow::Result<String> {
    let mut cfg = cfg.clone();
    cfg.miss_limit = Some(cfg.miss_limit_periods());
    cfg.failover.hold_periods = Some(cfg.hold_periods());
    toml::to_string_pretty(&cfg).context("writing the configuration as TOML")
}

/// Merges `user` into `base`: tables key by key, arrays of tables entry by entry (the
/// `[[joints]]` of a file onto the default joints), anything else replaced.
fn merge(base: &mut Value, user: Value) {
    match (base, user) {
        (Value::Table(b), Value::Table(u)) => {
            for (k, v) in u {
                match b.get_mut(&k) {
                    Some(slot) => merge(slot, v),
                    None => {
                        b.insert(k, v);
                    }
                }
            }
        }
        (Value::Array(b), Value::Array(u))
            if b.len() == u.len() && u.iter().all(Value::is_table) =>
        {
            for (slot, v) in b.iter_mut().zip(u) {
                merge(slot, v);
            }
        }
        (slot, v) => *slot = v,
    }
}

/// One step of a field path: a key, or an index into an array.
#[derive(Debug, PartialEq)]
enum Step {
    Key(String),
    Index(usize),
}

/// `joints[1].gains.pbvc1.k` → [joints, 1, gains, pbvc1, k].
fn steps(path: &str) -> Result<Vec<Step>, String> {
    let mut out = Vec::new();
    for part in path.split('.') {
        let (key, mut rest) = match part.find('[') {
            Some(i) => (&part[..i], &part[i..]),
            None => (part, ""),
        };
        if key.is_empty() && out.is_empty() {
            return Err(format!(
                "{path:?}: a path starts with a key, e.g. joints[1].gains.pbvc1.k"
            ));
        }
        if !key.is_empty() {
            out.push(Step::Key(key.to_string()));
        }
        while let Some(r) = rest.strip_prefix('[') {
            let end = r.find(']').ok_or_else(|| format!("{path:?}: unclosed ["))?;
            let i = r[..end]
                .parse()
                .map_err(|_| format!("{path:?}: {:?} is not an index", &r[..end]))?;
            out.push(Step::Index(i));
            rest = &r[end + 1..];
        }
        if !rest.is_empty() {
            return Err(format!("{path:?}: unexpected {rest:?} after an index"));
        }
    }
    Ok(out)
}

/// Whether an index beyond an array's end adds entries to it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Grow {
    Yes,
    No,
}

/// Whether `--set PATH=VALUE` edits the joints (`joints…`).
fn edits_joints(set: &str) -> bool {
    let path = set.split_once('=').map_or(set, |(p, _)| p).trim();
    path == "joints" || path.starts_with("joints[") || path.starts_with("joints.")
}

/// Applies `PATH=VALUE` to a table. VALUE is TOML (`70`, `"regulation"`, `[5, 15]`,
/// `true`); a bare word is taken as a string.
fn apply_set(user: &mut Table, set: &str, grow: Grow) -> anyhow::Result<()> {
    let (path, text) = set
        .split_once('=')
        .ok_or_else(|| anyhow!("expected PATH=VALUE, e.g. joints[1].gains.pbvc1.k=70"))?;
    let value = match format!("v = {text}").parse::<Table>() {
        Ok(mut t) => t.remove("v").unwrap_or(Value::String(text.to_string())),
        Err(_) => Value::String(text.trim().to_string()),
    };
    let steps = steps(path.trim()).map_err(anyhow::Error::msg)?;
    let mut root = Value::Table(std::mem::take(user));
    let result = set_at(&mut root, &steps, value, grow);
    if let Value::Table(t) = root {
        *user = t;
    }
    result.map_err(|e| anyhow!("{}: {e}", path.trim()))
}

/// Sets the value at `steps` below `slot`, creating the tables on the way (and the
/// array entries, with `Grow::Yes`).
fn set_at(slot: &mut Value, steps: &[Step], value: Value, grow: Grow) -> Result<(), String> {
    let Some((step, rest)) = steps.split_first() else {
        *slot = value;
        return Ok(());
    };
    let fresh = || match rest.first() {
        Some(Step::Index(_)) => Value::Array(Vec::new()),
        _ => Value::Table(Table::new()),
    };
    match (step, slot) {
        (Step::Key(key), Value::Table(t)) => {
            let next = t.entry(key.clone()).or_insert_with(fresh);
            set_at(next, rest, value, grow)
        }
        (Step::Index(i), Value::Array(a)) if *i >= a.len() && grow == Grow::No => Err(format!(
            "[{i}] is beyond the end: there are {} entries",
            a.len()
        )),
        (Step::Index(i), Value::Array(a)) => {
            while a.len() <= *i {
                a.push(fresh());
            }
            set_at(&mut a[*i], rest, value, grow)
        }
        (Step::Key(key), _) => Err(format!("{key:?}: the value there is not a table")),
        (Step::Index(i), _) => Err(format!("[{i}]: the value there is not an array")),
    }
}

/// A validation error, with the value the default run uses for that field when there
/// is one (`joints[1].gains.pbvc1.k = -3 is invalid: …; the default run uses 150.0`).
pub fn explain(e: &ConfigError, cfg: &RunConfig) -> String {
    let ConfigError::OutOfRange { field, .. } = e else {
        return e.to_string();
    };
    let default = Value::try_from(defaults(
        cfg.scenario,
        cfg.builtin_law_of(0).unwrap_or(defaults::LAW),
        cfg.joints().max(1),
    ))
    .ok();
    let found = default.and_then(|root| {
        let steps = steps(field).ok()?;
        let mut v = &root;
        for s in &steps {
            v = match (s, v) {
                (Step::Key(k), Value::Table(t)) => t.get(k)?,
                (Step::Index(i), Value::Array(a)) => a.get(*i)?,
                _ => return None,
            };
        }
        // A number, word or flag says something; an empty list or a table does not.
        (!v.is_array() && !v.is_table()).then(|| v.to_string())
    });
    match found {
        Some(v) => format!("{e}; the default run uses {v}"),
        None => e.to_string(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parsed(text: &str, sets: &[&str]) -> anyhow::Result<RunConfig> {
        let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
        parse(text, "test.toml", None, &sets, Base::default())
    }

    #[test]
    fn an_empty_file_is_the_paper_and_a_written_file_reads_back_equal() {
        let mut paper = RunConfig::paper(Scenario::Tracking, LawKind::Pbvc1);
        let cfg = parsed("", &[]).unwrap();
        paper.run_id = cfg.run_id.clone();
        paper.mode = defaults::MODE;
        assert_eq!(cfg, paper);
        let mut c = RunConfig::paper(Scenario::Regulation, LawKind::Pbvc2);
        c.joints[1].law = LawKind::Pbvc1.into();
        c.joints[0].gains.set(LawKind::Pbvc2, "k1", 123.0).unwrap();
        c.failover.swap_bump_v = Some(0.5);
        c.max_miss_fraction = Some(0.01);
        c.miss_limit = Some(35);
        c.failover.hold_periods = Some(25);
        let text = to_toml(&c).unwrap();
        assert_eq!(parsed(&text, &[]).unwrap(), c, "{text}");
    }

    #[test]
    fn the_watchdogs_a_file_leaves_out_are_20_ms_of_its_periods_and_are_written_out() {
        for (rate, want) in [(500, 20), (1000, 20), (2000, 40), (10_000, 200)] {
            let cfg = parsed(&format!("rate_hz = {rate}"), &[]).unwrap();
            assert_eq!((cfg.miss_limit_periods(), cfg.hold_periods()), (want, want));
            let back = parsed(&to_toml(&cfg).unwrap(), &[]).unwrap();
            assert_eq!(back.miss_limit, Some(want), "rate {rate}");
            assert_eq!(back.failover.hold_periods, Some(want), "rate {rate}");
        }
        // Named, they are what the file says at any rate.
        let cfg = parsed(
            "rate_hz = 10000\nmiss_limit = 30\n[failover]\nhold_periods = 15",
            &[],
        )
        .unwrap();
        assert_eq!((cfg.miss_limit_periods(), cfg.hold_periods()), (30, 15));
    }

    #[test]
    fn a_partial_file_fills_in_the_paper_per_joint_and_per_scenario() {
        let cfg = parsed(
            "scenario = \"regulation\"\nlaw = \"pbvc2\"\nrate_hz = 2000\n[[joints]]\n[[joints]]\nlaw = \"pbvc1\"\ngains.pbvc1.k = 70\n[[joints]]\n",
            &[],
        )
        .unwrap();
        assert_eq!(cfg.rate_hz, 2000);
        assert_eq!(cfg.joints(), 3);
        assert_eq!(cfg.builtin_law_of(0), Some(LawKind::Pbvc2));
        assert_eq!(cfg.builtin_law_of(1), Some(LawKind::Pbvc1));
        assert_eq!(cfg.builtin_law_of(2), Some(LawKind::Pbvc2));
        assert_eq!(cfg.joints[1].gains.get(LawKind::Pbvc1, "k").unwrap(), 70.0);
        // Table 3's gains (regulation) where the file is silent.
        assert_eq!(
            cfg.joints[0].gains.get(LawKind::Pbvc2, "k1").unwrap(),
            250.0
        );
        assert_eq!(cfg.joints[2].link, Some(edrm_config::presets::LINK_2));
    }

    #[test]
    fn errors_name_the_field_path() {
        let e = |text: &str| parsed(text, &[]).unwrap_err().to_string();
        let t = e("[[joints]]\ngains.pbvc1.k = \"high\"\n");
        assert!(
            t.contains("joints[0].gains.pbvc1.k") && t.contains("string"),
            "{t}"
        );
        let t = e("[[joints]]\n[[joints]]\nmotor.resistance = 2\n");
        assert!(
            t.contains("joints[1].motor") && t.contains("unknown field `resistance`"),
            "{t}"
        );
        let t = e("rate = 1000\n");
        assert!(t.contains("unknown field `rate`"), "{t}");
        let t = e("scenario = \"hover\"\n");
        assert!(t.starts_with("scenario:") && t.contains("hover"), "{t}");
        let t = e("rate_hz = [1\n");
        assert!(
            t.contains("not a valid TOML file") && t.contains("line 1"),
            "{t}"
        );
    }

    #[test]
    fn set_edits_one_field_by_path() {
        let cfg = parsed(
            "",
            &[
                "joints[1].gains.pbvc1.k=70",
                "rate_hz=2000",
                "scenario=regulation",
                "rms_window_s=[1, 2]",
            ],
        )
        .unwrap();
        assert_eq!(cfg.joints[1].gains.get(LawKind::Pbvc1, "k").unwrap(), 70.0);
        assert_eq!(
            cfg.joints[0].gains.get(LawKind::Pbvc1, "k").unwrap(),
            100.0,
            "Table 3 elsewhere"
        );
        assert_eq!(cfg.rate_hz, 2000);
        assert_eq!(cfg.rms_window_s, [1.0, 2.0]);
        assert_eq!(cfg.joints(), 2, "an edit of joint 1 keeps the default arm");
        assert!(parsed("", &["rate_hz"]).is_err());
        assert!(parsed("", &["joints[x].law=pbvc1"]).is_err());
        assert_eq!(
            steps("joints[1].gains.k").unwrap(),
            vec![
                Step::Key("joints".into()),
                Step::Index(1),
                Step::Key("gains".into()),
                Step::Key("k".into())
            ]
        );
    }

    #[test]
    fn set_edits_the_arm_joint_by_joint_and_never_grows_it() {
        // The guide's stack file on the default arm: two joints, joint 0 edited.
        let cfg = parsed("", &["joints[0].gains.pbvc1.k=70"]).unwrap();
        assert_eq!(cfg.joints(), 2);
        assert_eq!(cfg.joints[0].gains.get(LawKind::Pbvc1, "k").unwrap(), 70.0);
        assert_eq!(
            cfg.joints[1].gains.get(LawKind::Pbvc1, "k").unwrap(),
            150.0,
            "Table 5 on joint 1"
        );
        assert_eq!(cfg.joints[1].link, Some(edrm_config::presets::LINK_2));
        // An index beyond the arm is an error that says how to grow it.
        let e = format!("{:#}", parsed("", &["joints[3].law=pbvc2"]).unwrap_err());
        assert!(
            e.contains("joints[3]") && e.contains("2 joints") && e.contains("--joints"),
            "{e}"
        );
        // Over a file's arm: its joints, edited.
        let three = "[[joints]]\n[[joints]]\n[[joints]]\nlaw = \"pbvc2\"\n";
        let cfg = parsed(
            three,
            &["joints[2].gains.pbvc2.k1=300", "joints[0].law=pbvc2"],
        )
        .unwrap();
        assert_eq!(cfg.joints(), 3);
        assert_eq!(cfg.builtin_law_of(0), Some(LawKind::Pbvc2));
        assert_eq!(cfg.builtin_law_of(1), Some(LawKind::Pbvc1));
        assert_eq!(
            cfg.joints[2].gains.get(LawKind::Pbvc2, "k1").unwrap(),
            300.0
        );
        assert!(parsed(three, &["joints[3].law=pbvc1"]).is_err());
        // With --joints the arm is that long first.
        let sets = vec!["joints[3].law=pbvc2".to_string()];
        let base = Base {
            joints: Some(4),
            ..Base::default()
        };
        let cfg = parse("", "test.toml", None, &sets, base).unwrap();
        assert_eq!(
            (cfg.joints(), cfg.law_of(3), cfg.law_of(2)),
            (4, LawKind::Pbvc2.into(), LawKind::Pbvc1.into())
        );
        // A top-level law reaches every joint an edit does not name.
        let cfg = parsed("", &["law=pbvc2", "joints[1].law=pbvc1"]).unwrap();
        assert_eq!(
            (cfg.law_of(0), cfg.law_of(1)),
            (LawKind::Pbvc2.into(), LawKind::Pbvc1.into())
        );
    }

    #[test]
    fn a_validation_error_says_what_the_paper_uses() {
        let mut c = RunConfig::paper(Scenario::Tracking, LawKind::Pbvc1);
        c.joints[1].gains.set(LawKind::Pbvc1, "k", -3.0).unwrap();
        let e = c.validate().unwrap_err();
        let t = explain(&e, &c);
        assert!(
            t.starts_with("joints[1].gains.pbvc1.k = -3 is invalid"),
            "{t}"
        );
        assert!(t.ends_with("the default run uses 150.0"), "{t}");
    }
}
