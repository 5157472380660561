//! What a controller process is, in one place: its instance id, child name, log file and
//! argument list. The first controllers of a run take instance `1 + j` on joint j (the
//! centralised law (45): instance 1 on every joint, `controller-all`); every later one
//! (a standby, a replacement, a restart) takes the next free id and starts as a shadow
//! under the name `controller-J.TAGID`.

use edrm_config::config::LawId;
#[cfg(test)]
use edrm_config::config::LawKind;
use std::path::{Path, PathBuf};
use wire::auth::Key;

/// The child name of the centralised controller of law (45).
pub const CENTRAL_NAME: &str = "controller-all";

/// One controller process to start.
#[derive(Debug, Clone, PartialEq)]
pub struct ControllerSpec {
    /// Instance id, carried by every command it sends
    pub id: u64,
    /// Its joint (0 for the centralised law)
    pub joint: usize,
    /// Its law
    pub law: LawId,
    /// Child name (process list, log file, events)
    pub name: String,
    /// Starts as a shadow (answers recorded, not forwarded, until it takes over)
    pub shadow: bool,
    /// Executable; none = the supervisor's sibling `controller`
    pub exe: Option<PathBuf>,
    /// Gain overrides `name=value,…`
    pub gains: Option<String>,
    /// Testing only: `--inject KIND`
    pub inject: Option<String>,
    /// Its key: it tags every command with it ([`wire::auth`]); handed to it
    /// through an inherited pipe, never in its arguments
    pub key: wire::auth::Key,
}

impl ControllerSpec {
    /// The instance id of joint `joint`'s first controller.
    pub fn first_id(law: &LawId, joint: usize) -> u64 {
        if law.is_voltage_law() {
            1 + joint as u64
        } else {
            1
        }
    }

    /// The child name of joint `joint`'s first controller.
    pub fn first_name(law: &LawId, joint: usize) -> String {
        if law.is_voltage_law() {
            format!("controller-{joint}")
        } else {
            CENTRAL_NAME.to_string()
        }
    }

    /// The first controller of joint `joint` (of every joint for law (45)), tagging
    /// its commands with `key`.
    pub fn first(law: LawId, joint: usize, key: Key) -> Self {
        ControllerSpec {
            id: Self::first_id(&law, joint),
            joint,
            name: Self::first_name(&law, joint),
            law,
            shadow: false,
            exe: None,
            gains: None,
            inject: None,
            key,
        }
    }

    /// A later controller of `joint`, instance `id`, started as a shadow; `tag` says why
    /// (`standby`, `r` for a requested or scripted replacement, `restart`), tagging its
    /// commands with `key`.
    pub fn shadow(id: u64, joint: usize, law: LawId, tag: &str, key: Key) -> Self {
        ControllerSpec {
            id,
            joint,
            law,
            name: Self::shadow_name(id, joint, tag),
            shadow: true,
            exe: None,
            gains: None,
            inject: None,
            key,
        }
    }

    /// A warm spare, instance `id`, of `exe` (none: the stack's own controller; see
    /// `wire::spare`): no joint or law until it is assigned one; `law` is a
    /// placeholder.
    pub fn spare(id: u64, exe: Option<PathBuf>, key: Key) -> Self {
        ControllerSpec {
            name: Self::spare_name(id),
            exe,
            ..ControllerSpec::shadow(
                id,
                0,
                LawId::Builtin(edrm_config::config::LawKind::Pbvc1),
                "",
                key,
            )
        }
    }

    /// The child name of a waiting spare.
    pub fn spare_name(id: u64) -> String {
        format!("controller-spare{id}")
    }

    /// A spare's command line, reading the run's configuration from `cfg_path`; with
    /// `quiet_start` (the loop is running) it opens its ports at the lowest priority.
    pub fn spare_args(&self, cfg_path: &Path, quiet_start: bool) -> Vec<String> {
        let mut a = vec![
            "--config".into(),
            cfg_path.display().to_string(),
            "--spare".into(),
            "--instance-id".into(),
            self.id.to_string(),
        ];
        if quiet_start {
            a.push("--quiet-start".into());
        }
        a
    }

    /// The child name of a later controller (see [`ControllerSpec::shadow`]).
    pub fn shadow_name(id: u64, joint: usize, tag: &str) -> String {
        format!("controller-{joint}.{tag}{id}")
    }

    /// The log file of child `name` in the run's directory `out`.
    pub fn log_of(out: &Path, name: &str) -> PathBuf {
        out.join(format!("{name}.log"))
    }

    /// The first id free after the first controllers of an arm of `joints` joints.
    pub fn first_free_id(joints: usize) -> u64 {
        1 + joints as u64
    }

    /// Its command line, reading the run's configuration from `cfg_path`.
    pub fn args(&self, cfg_path: &Path) -> Vec<String> {
        let mut a = vec![
            "--config".into(),
            cfg_path.display().to_string(),
            "--joint".into(),
            self.joint.to_string(),
            "--law".into(),
            self.law.name().to_string(),
            "--instance-id".into(),
            self.id.to_string(),
        ];
        if self.shadow {
            a.push("--shadow".into());
        }
        if let Some(g) = &self.gains {
            a.push("--gains".into());
            a.push(g.clone());
        }
        if let Some(k) = &self.inject {
            a.push("--inject".into());
            a.push(k.clone());
        }
        a
    }

    /// Its log file in the run's directory `out`.
    pub fn log(&self, out: &Path) -> PathBuf {
        Self::log_of(out, &self.name)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_controllers_key_is_never_in_its_arguments() {
        let a = ControllerSpec::first(LawKind::Pbvc1.into(), 0, [0xa7; 16]);
        let hex: String = a.key.iter().map(|x| format!("{x:02x}")).collect();
        assert!(!a.args(Path::new("/c.json")).concat().contains(&hex));
    }

    #[test]
    fn ids_names_and_arguments_follow_one_rule() {
        let a = ControllerSpec::first(LawKind::Pbvc1.into(), 1, [1; 16]);
        assert_eq!((a.id, a.name.as_str()), (2, "controller-1"));
        let t = ControllerSpec::first(LawKind::Torque.into(), 0, [1; 16]);
        assert_eq!((t.id, t.name.as_str()), (1, CENTRAL_NAME));
        let mut s = ControllerSpec::shadow(7, 0, LawKind::Pbvc2.into(), "r", [1; 16]);
        s.gains = Some("k=3".into());
        assert_eq!(s.name, "controller-0.r7");
        let args = s.args(Path::new("/o/config.json"));
        assert_eq!(
            args,
            [
                "--config",
                "/o/config.json",
                "--joint",
                "0",
                "--law",
                "pbvc2",
                "--instance-id",
                "7",
                "--shadow",
                "--gains",
                "k=3"
            ]
        );
        assert_eq!(s.log(Path::new("/o")), Path::new("/o/controller-0.r7.log"));
        assert_eq!(ControllerSpec::first_free_id(2), 3);
    }
}
