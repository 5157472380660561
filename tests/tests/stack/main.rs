//! The multi-process stack, driven through the real binaries, as one test binary of
//! topical modules: numbers in lockstep, protocol, validation, limits, process
//! structure, swaps and failover, faults, records, shutdown and clean-up. Each test has
//! its own run id and scratch directory (see [`tests::StackRun`]), so they run in
//! parallel.

mod arms;
mod c_sdk;
mod external;
mod failover;
mod faults;
mod host;
mod hostile;
mod hostile3;
mod latency;
mod lifecycle;
mod lockstep;
mod observe;
mod realtime;
mod records;
#[cfg(feature = "zenoh")]
mod remote;
mod structure;
mod swaps;
mod trust;

pub(crate) use ipc_types::services;
pub(crate) use std::path::Path;
pub(crate) use std::process::{Command, Output, Stdio};
pub(crate) use std::time::{Duration, Instant};
pub(crate) use tests::*;

/// The (joint, law) of each controller in charge in a `supervisor status --json` answer.
pub(crate) fn active_laws(status: &serde_json::Value) -> Vec<(u64, &str)> {
    status["controllers"]
        .as_array()
        .expect("a controllers list")
        .iter()
        .filter(|c| c["role"] == "active")
        .map(|c| (c["joint"].as_u64().unwrap(), c["law"].as_str().unwrap()))
        .collect()
}

pub(crate) fn child_pids(dir: &Path) -> Vec<u32> {
    children(dir).into_iter().map(|(_, pid)| pid).collect()
}

pub(crate) fn simulate_trace(dir: &Path, extra: &[&str]) -> Vec<u8> {
    let mut a = vec!["simulate", "--out", dir.to_str().unwrap()];
    a.extend_from_slice(extra);
    assert_ok(&supervisor(&a));
    std::fs::read(dir.join("trace.csv")).unwrap()
}

/// Runs `supervisor ARGS` and asserts it was refused (exit 2) with `says` in its error,
/// before anything was written into `dir` (when given).
pub(crate) fn refused(args: &[&str], says: &str, dir: Option<&Path>) {
    let out = supervisor(args);
    let err = stderr(&out);
    assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
    assert!(err.contains(says), "{args:?}: {err}");
    if let Some(d) = dir {
        assert!(!d.join("config.json").exists(), "{args:?}: files written");
        assert!(
            !d.join("processes.json").exists(),
            "{args:?}: processes started"
        );
    }
}

/// Writes an executable `/bin/sh` script at `path` running `body`.
pub(crate) fn script(path: &Path, body: &str) {
    use std::os::unix::fs::PermissionsExt as _;
    std::fs::write(path, format!("#!/bin/sh\n{body}")).unwrap();
    std::fs::set_permissions(path, std::fs::Permissions::from_mode(0o755)).unwrap();
}

pub(crate) fn kill_controller_when_running(dir: &Path, id: &str, name: &str, after: Duration) {
    let pid = pid_of(dir, name);
    wait_running(id);
    std::thread::sleep(after);
    signal(pid, libc::SIGKILL);
}

/// Waits until lockstep run `run` has recorded a period (its loop runs).
pub(crate) fn wait_running_lockstep(run: &StackRun) {
    let trace = run.path("trace.csv");
    assert!(
        wait_for(Duration::from_secs(20), || {
            std::fs::read_to_string(&trace).is_ok_and(|t| t.lines().count() >= 2)
        }),
        "the run did not start"
    );
}

/// Ends a lockstep run planned longer than the test with SIGINT, once the test has done
/// what it needed the run for: a lockstep run goes as fast as the chain, so a planned
/// length loses the race with slow steps of the test on a loaded host (CI saw a 60-s
/// run end before a swap was asked). Asserts that it ended so, and returns its output.
pub(crate) fn interrupt(run: &StackRun, child: std::process::Child) -> Output {
    signal(child.id(), libc::SIGINT);
    let out = child.wait_with_output().unwrap();
    assert_eq!(out.status.code(), Some(130), "{}", stderr(&out));
    let ending = run.counters().get("ending").to_string();
    assert!(ending.contains("interrupted by SIGINT"), "{ending}");
    out
}

/// Every message of an MCAP file, per topic: (MCAP sequence, JSON payload), and the
/// schema (name, encoding) of each topic, read with the `mcap` crate.
pub(crate) struct Mcap {
    pub(crate) topics: std::collections::BTreeMap<String, Vec<(u32, serde_json::Value)>>,
    pub(crate) schemas: std::collections::BTreeMap<String, (String, String, serde_json::Value)>,
    pub(crate) metadata:
        std::collections::BTreeMap<String, std::collections::BTreeMap<String, String>>,
}

/// Reads the MCAP file at `path` whole.
pub(crate) fn read_mcap(path: &Path) -> Mcap {
    let bytes = std::fs::read(path).unwrap();
    let summary = mcap::Summary::read(&bytes)
        .expect("a whole MCAP file")
        .expect("with a summary");
    let mut metadata = std::collections::BTreeMap::new();
    for index in &summary.metadata_indexes {
        let m = mcap::read::metadata(&bytes, index).unwrap();
        metadata.insert(m.name.clone(), m.metadata.clone());
    }
    let mut topics: std::collections::BTreeMap<String, Vec<(u32, serde_json::Value)>> =
        std::collections::BTreeMap::new();
    let mut schemas = std::collections::BTreeMap::new();
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        assert_eq!(m.channel.message_encoding, "json");
        let s = m
            .channel
            .schema
            .as_ref()
            .expect("every channel has a schema");
        let schema: serde_json::Value = serde_json::from_slice(&s.data).unwrap();
        schemas.insert(
            m.channel.topic.clone(),
            (s.name.clone(), s.encoding.clone(), schema),
        );
        let v = serde_json::from_slice(&m.data).expect("a JSON message");
        topics
            .entry(m.channel.topic.clone())
            .or_default()
            .push((m.sequence, v));
    }
    Mcap {
        topics,
        schemas,
        metadata,
    }
}

/// A JSON number (NaN if it is not one).
pub(crate) fn f(v: &serde_json::Value) -> f64 {
    v.as_f64().unwrap_or(f64::NAN)
}
