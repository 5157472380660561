//! Warm spares: controller processes the supervisor starts ahead of need, that open
//! their node and ports, say they are ready and wait to be told which joint, law and
//! gains to run. A swap, a restart or a standby then takes a spare instead of starting
//! a process: no fork, exec, dynamic loading or node creation in its window.
//!
//! The protocol (its data here; the pipes' ends in `ipc_types::spare_pipe`):
//! - the spare is `EXE --config FILE --spare --instance-id ID` (EXE the stack's own
//!   `controller`, or any controller executable written with an SDK: Rust's
//!   `controller::sdk::run`, Python's `edrm.run`), its key handed to it at its start like
//!   any controller's ([`crate::auth::KEY_FD_ENV`]);
//! - once its ports are open it writes one byte to the descriptor in [`READY_FD_ENV`]
//!   (kept open: one byte each time it is ready);
//! - its standard input is a pipe from the supervisor: one line, an [`Assignment`] in
//!   JSON, makes it a shadow of that joint; end of file (the supervisor closed the pipe,
//!   or died) makes it exit 0 unused;
//! - `edrm_os::signals::RETIRE_SIGNAL` ends its current life (a swap retired it):
//!   it writes that life's counters, leaves the loop's core, says it is ready again and
//!   waits for its next line, its node and ports still open. So a swap between spares
//!   starts no process and ends none, and no port of the loop ever sees another join
//!   or leave (each join or leave costs every port an update of its connections).

use edrm_config::config::LawId;
use serde::{Deserialize, Serialize};

/// The environment variable naming the descriptor a spare writes its readiness to.
pub const READY_FD_ENV: &str = "EDRM_READY_FD";

/// The longest assignment line (bytes, with its newline): less than `PIPE_BUF`, so the
/// supervisor's write is atomic and never blocks on an empty pipe.
pub const MAX_ASSIGNMENT_BYTES: usize = 1024;

/// What a spare is told to become: a shadow of `joint` running `law`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Assignment {
    /// The joint it controls
    pub joint: usize,
    /// Its law: a built-in per-joint one for the stack's own controller, the law of
    /// the spare's executable otherwise (an SDK's spare refuses any other)
    pub law: LawId,
    /// Gain overrides `NAME=VALUE,…` (as `--gains`)
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub gains: Option<String>,
    /// The first state it answers: earlier ones still queued are skipped, so a shadow
    /// taken from a spare starts where a started one would (in lockstep, the state the
    /// loop waits on next), whatever the spare's queue held.
    pub from_seq: u64,
    /// Its instance id in this life (a recycled spare gets a new one each time; absent:
    /// the one it was started with)
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub instance_id: Option<u64>,
}

impl Assignment {
    /// The line the supervisor writes (JSON and a newline); an error if it would not fit
    /// in [`MAX_ASSIGNMENT_BYTES`].
    pub fn to_line(&self) -> Result<String, String> {
        let line = serde_json::to_string(self).map_err(|e| e.to_string())? + "\n";
        if line.len() > MAX_ASSIGNMENT_BYTES {
            return Err(format!(
                "the assignment is {} bytes, more than a spare takes ({MAX_ASSIGNMENT_BYTES}): shorten the gains",
                line.len()
            ));
        }
        Ok(line)
    }

    /// The assignment in `line`; an error says what is wrong with it.
    pub fn parse(line: &str) -> Result<Assignment, String> {
        serde_json::from_str(line.trim_end())
            .map_err(|e| format!("a spare's assignment {line:?}: {e}"))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_assignment_goes_through_its_line_and_bad_ones_are_refused() {
        let a = Assignment {
            joint: 1,
            law: edrm_config::config::LawKind::Pbvc2.into(),
            gains: Some("k1=200, k=0.5".into()),
            from_seq: 4321,
            instance_id: Some(17),
        };
        let line = a.to_line().unwrap();
        assert!(line.ends_with('\n') && !line[..line.len() - 1].contains('\n'));
        assert_eq!(Assignment::parse(&line).unwrap(), a);
        for bad in [
            "",
            "{}",
            "{\"joint\":0,\"law\":\"PD!\",\"from_seq\":1}",
            "x",
        ] {
            assert!(Assignment::parse(bad).is_err(), "{bad:?}");
        }
        let long = Assignment {
            gains: Some("k=1,".repeat(300)),
            ..a
        };
        assert!(long
            .to_line()
            .unwrap_err()
            .contains("more than a spare takes"));
    }
}
