//! What `supervisor status` answers, typed (issue 40): the supervisor builds a
//! [`StatusReport`] from its loop's counters, the desk sends it as compact JSON, and
//! every reader — `supervisor status` and `list`, `client::Session`, the zenoh bridge —
//! reads it back into the same type instead of indexing the JSON by hand. One place for
//! the answer's shape; its JSON is what `supervisor status --json` prints.

use edrm_config::config::{ClockMode, Fallback};
use serde::{Deserialize, Serialize};
use std::path::PathBuf;

/// A running stack's status: the loop's counters, copied in its housekeeping.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StatusReport {
    pub run_id: String,
    pub mode: ClockMode,
    pub rate_hz: u32,
    pub joints: usize,
    /// The laws in charge now (after the swaps that changed them)
    pub laws: String,
    /// Since the plant started [s]
    pub uptime_s: Option<f64>,
    /// When the plant started [s since the Unix epoch]
    pub started_unix_s: Option<f64>,
    /// The last state published
    pub state: u64,
    pub periods: u64,
    pub deadline_misses: u64,
    pub lost_states: u64,
    pub rejected_commands: u64,
    /// Per joint
    pub clamped_samples: Vec<u64>,
    /// Accepted answers, per joint
    pub answers: Vec<u64>,
    /// Answers held late, per joint
    pub late_answers: Vec<u64>,
    pub controllers: Vec<ControllerRow>,
    /// The list of controllers did not fit the answer
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub controllers_left_out: bool,
    pub without_controller: Vec<Unattended>,
    pub spares: Vec<SpareRow>,
    pub plant_pid: Option<u32>,
    pub swaps: usize,
    pub last_swap: Option<LastSwap>,
    /// Per joint
    pub failovers: Vec<u64>,
    /// Processes not of this stack seen on its command service
    pub strangers: usize,
    pub verdict_so_far: String,
}

/// What a controller process does for its joint.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ControllerRole {
    /// In charge
    Active,
    /// A hot standby, shadowing
    Standby,
    /// A swap's replacement, warming up
    Shadow,
}

impl ControllerRole {
    /// Its name (`active`, `standby`, `shadow`), as the JSON says it.
    pub const fn name(self) -> &'static str {
        match self {
            ControllerRole::Active => "active",
            ControllerRole::Standby => "standby",
            ControllerRole::Shadow => "shadow",
        }
    }
}

/// A controller of [`StatusReport`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ControllerRow {
    pub joint: usize,
    pub name: String,
    pub law: String,
    pub role: ControllerRole,
    pub pid: Option<u32>,
    /// The process's own [s]
    pub uptime_s: Option<f64>,
}

/// What drives a joint that has no controller in charge.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum DrivenBy {
    /// Its last voltage, held (within the hold)
    Held,
    /// The fallback (after the hold)
    Fallback,
}

/// A joint without a controller in charge, of [`StatusReport`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Unattended {
    pub joint: usize,
    pub driven_by: DrivenBy,
    pub fallback: Fallback,
    pub held_periods: u64,
    pub fallback_periods: u64,
}

/// A warm spare of [`StatusReport`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SpareRow {
    pub name: String,
    pub ready: bool,
    pub pid: Option<u32>,
    /// The executable it runs (none: the stack's own controller)
    pub exe: Option<PathBuf>,
}

/// The last swap of [`StatusReport`], with its timeline [ms].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LastSwap {
    pub joint: usize,
    pub to_law: String,
    pub at_state: u64,
    pub from_spare: bool,
    pub first_answer_ms: f64,
    pub vetted_ms: f64,
    pub request_to_active_ms: f64,
    pub old_gone_ms: Option<f64>,
}

impl StatusReport {
    /// The report in a status answer's JSON; an error naming what did not fit (an
    /// answer from a supervisor of another version, or not a status at all).
    pub fn from_json(v: &serde_json::Value) -> Result<StatusReport, String> {
        StatusReport::deserialize(v).map_err(|e| {
            format!("not a status answer of this version of the stack ({e}); compare `supervisor --version` of both")
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_report_reads_back_from_its_json_and_a_foreign_answer_is_refused_with_why() {
        let r = StatusReport {
            run_id: "r1".into(),
            mode: ClockMode::Realtime,
            rate_hz: 1000,
            joints: 2,
            laws: "pbvc1".into(),
            uptime_s: Some(1.5),
            started_unix_s: None,
            state: 1499,
            periods: 15000,
            deadline_misses: 1,
            lost_states: 0,
            rejected_commands: 0,
            clamped_samples: vec![0, 3],
            answers: vec![1500, 1499],
            late_answers: vec![0, 1],
            controllers: vec![ControllerRow {
                joint: 0,
                name: "controller-0".into(),
                law: "pbvc1".into(),
                role: ControllerRole::Active,
                pid: Some(42),
                uptime_s: Some(1.4),
            }],
            controllers_left_out: false,
            without_controller: vec![Unattended {
                joint: 1,
                driven_by: DrivenBy::Held,
                fallback: Fallback::Zero,
                held_periods: 3,
                fallback_periods: 0,
            }],
            spares: vec![],
            plant_pid: Some(41),
            swaps: 0,
            last_swap: None,
            failovers: vec![0, 0],
            strangers: 0,
            verdict_so_far: "clean so far".into(),
        };
        let v = serde_json::to_value(&r).unwrap();
        assert_eq!(v["controllers"][0]["role"], "active");
        assert_eq!(v["without_controller"][0]["driven_by"], "held");
        assert!(
            v.get("controllers_left_out").is_none(),
            "left out only when true"
        );
        assert_eq!(StatusReport::from_json(&v).unwrap(), r);
        let e = StatusReport::from_json(&serde_json::json!({"run_id": "r1"})).unwrap_err();
        assert!(
            e.contains("missing field") && e.contains("supervisor --version"),
            "{e}"
        );
    }
}
