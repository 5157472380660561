//! A run recorded as an MCAP file (`supervisor run --record FILE.mcap`), which Foxglove
//! and PlotJuggler open as it is: every message JSON-encoded on a channel with its JSON
//! Schema, the run's configuration as a metadata record (`config`: its stack file and
//! its JSON).
//!
//! | topic | schema | one message per |
//! |---|---|---|
//! | `/state` | `edrm.JointState` | state the supervisor received (all of it: q, q̇, i_a, the input applied over the previous period, stamps) |
//! | `/command` | `edrm.PlantCommand` | period forwarded: per joint the command as sent, as forwarded after the limit, and its fate (`accepted`, `clamped`, `held_late`, `standby`, `held`, `fallback`) |
//! | `/command/rejected` | `edrm.RejectedCommand` | command the gate turned away, with why |
//! | `/roster` | `edrm.Roster` | change of who is in charge |
//! | `/events` | `edrm.Event` | event (as in `events.log`) |
//! | `/telemetry` | `edrm.Telemetry` | telemetry snapshot (10 Hz) |
//!
//! Each channel's MCAP sequence numbers count from 0, one per message written. Nothing
//! is dropped in lockstep (the loop waits for the writer); in realtime an entry the
//! loop could not hand over (the writer starved for seconds) is counted in
//! `counters.json` (`records.record_entries_lost`) and faults the run's verdict, and
//! the states' own numbers (`seq`) show which are missing.
//!
//! The loop hands [`Entry`]s to the record writer thread (a copy into a ring reserved
//! before the loop starts); the writer encodes and writes them. Log times are wall-clock
//! nanoseconds since the Unix epoch (what viewers show), converted from the stamps in
//! the messages (`CLOCK_MONOTONIC`: states at the plant's publish, commands when
//! forwarded, rejections when received) with one offset taken when the file is made;
//! the messages keep their monotonic stamps.

use anyhow::Context as _;
use edrm_config::MAX_JOINTS;
use serde_json::{json, Value};
use std::collections::BTreeMap;
use std::io::{BufWriter, Seek, Write};
use std::path::Path;
use supervision::gate::{Fate, Rejection};
use wire::messages::{JointCommand, JointState, Roster, Telemetry};

/// What the loop hands to the recorder (fixed size, copied through a ring).
#[derive(Debug, Clone, Copy)]
pub enum Entry {
    /// A state as received
    State(JointState),
    /// A plant command as forwarded
    Period(PeriodRecord),
    /// A command the gate turned away
    Rejected(JointCommand, Rejection, u64),
    /// The roster, when it changed
    Roster(Roster),
}

/// One forwarded period.
#[derive(Debug, Clone, Copy)]
pub struct PeriodRecord {
    /// The state it answers
    pub seq: u64,
    /// Joints of the run
    pub joints: usize,
    /// Per joint: the command as sent by whoever answered (before the limit) [V] or [N·m]
    pub commanded: [f64; MAX_JOINTS],
    /// Per joint: the value forwarded to the plant [V] or [N·m]
    pub sent: [f64; MAX_JOINTS],
    /// Per joint: where the value came from
    pub fates: [Fate; MAX_JOINTS],
    /// When it was forwarded [ns, CLOCK_MONOTONIC]
    pub publish_ns: u64,
}

/// The topics, in channel order.
pub const TOPICS: [&str; 6] = [
    "/state",
    "/command",
    "/command/rejected",
    "/roster",
    "/events",
    "/telemetry",
];

const STATE: usize = 0;
const COMMAND: usize = 1;
const REJECTED: usize = 2;
const ROSTER: usize = 3;
const EVENTS: usize = 4;
const TELEMETRY: usize = 5;

fn num_array(desc: &str) -> Value {
    json!({"type": "array", "items": {"type": ["number", "null"]}, "description": desc})
}

fn int(d: &str) -> Value {
    json!({"type": "integer", "description": d})
}

fn num(d: &str) -> Value {
    json!({"type": "number", "description": d})
}

fn text(d: &str) -> Value {
    json!({"type": "string", "description": d})
}

fn object(props: Value) -> Value {
    json!({"type": "object", "properties": props})
}

/// The JSON Schema of each topic.
fn schemas() -> [(&'static str, Value); 6] {
    [
        ("edrm.JointState", joint_state_schema()),
        ("edrm.PlantCommand", plant_command_schema()),
        ("edrm.RejectedCommand", rejected_command_schema()),
        ("edrm.Roster", roster_schema()),
        ("edrm.Event", event_schema()),
        ("edrm.Telemetry", telemetry_schema()),
    ]
}

/// The schema of `edrm.JointState`.
fn joint_state_schema() -> Value {
    object(json!({
        "seq": int("state number k"),
        "t_s": num("sample time [s]"),
        "flags": int("1 final, 2 watchdog fault, 4 the previous period missed its deadline"),
        "q_rad": num_array("joint positions [rad]"),
        "qd_rad_s": num_array("joint velocities [rad/s]"),
        "ia_a": num_array("armature currents [A]"),
        "applied": num_array("input applied over period k-1 [V] (law (45): [N·m])"),
        "applied_seq": int("the command that input answered"),
        "deadline_misses": int("periods the plant held its input, so far"),
        "deadline_ns": int("plant deadline [ns, CLOCK_MONOTONIC] (0 in lockstep)"),
        "wake_ns": int("plant wake-up [ns]"),
        "publish_ns": int("state published [ns]"),
    }))
}

/// The schema of `edrm.PlantCommand`.
fn plant_command_schema() -> Value {
    object(json!({
        "seq": int("the state it answers"),
        "commanded": num_array("per joint: the command as sent, before the limit (null: none)"),
        "sent": num_array("per joint: the value forwarded to the plant"),
        "fate": {"type": "array", "items": {"enum": Fate::ALL.map(Fate::name)}},
        "publish_ns": int("forwarded [ns]"),
    }))
}

/// The schema of `edrm.RejectedCommand`.
fn rejected_command_schema() -> Value {
    object(json!({
        "seq": int("the state it claims to answer"),
        "joint": int("joint it claims"),
        "instance_id": int("instance it claims"),
        "value": num("its value (null: not finite)"),
        "reason": {"enum": ["non_finite", "wrong_joint", "stale", "unknown_instance", "duplicate", "forged"]},
        "recv_ns": int("received [ns]"),
    }))
}

/// The schema of `edrm.Roster`.
fn roster_schema() -> Value {
    object(json!({
        "version": int("roster version"),
        "from_seq": int("the active instances are in charge from this state"),
        "active": {"type": "array", "items": {"type": "integer"}},
        "prev_active": {"type": "array", "items": {"type": "integer"}},
        "standby": {"type": "array", "items": {"type": "integer"}},
        "spares": {"type": "array", "items": {"type": "integer"}},
    }))
}

/// The schema of `edrm.Event`.
fn event_schema() -> Value {
    object(json!({
        "t_s": num("since the supervisor's start [s]"),
        "severity": {"enum": wire::messages::Severity::ALL.map(|s| s.name())},
        "joint": {"type": ["integer", "null"], "description": "the joint it is about"},
        "tags": {"type": "array", "description": "what it declares, and of whom: the soak's checker reads these, never the text", "items": object(json!({
            "kind": {"enum": wire::messages::EventKind::ALL.map(|k| k.name())},
            "subject": text("the process: its name, or `pid N` for a stranger"),
        }))},
        "text": text("the event"),
    }))
}

/// The schema of `edrm.Telemetry`.
fn telemetry_schema() -> Value {
    object(json!({
        "seq": int("snapshot number"),
        "uptime_s": num("since the supervisor's start [s]"),
        "periods_recorded": int("periods completed"),
        "deadline_misses": int("periods the plant held its input"),
        "hops": {"type": "object", "description": "per hop: p50/p99/max [µs] over the last whole second and since the start"},
        "joints": {"type": "array", "items": {"type": "object"}},
    }))
}

/// `v` as JSON, NaN and ±∞ as null.
fn f(v: f64) -> Value {
    serde_json::Number::from_f64(v).map_or(Value::Null, Value::Number)
}

/// The JSON of a state (the joints of the run).
pub fn state_json(s: &JointState, n: usize) -> Value {
    let a = |x: &[f64]| x[..n].iter().map(|&v| f(v)).collect::<Vec<_>>();
    json!({
        "seq": s.seq,
        "t_s": f(s.t_s),
        "flags": s.flags,
        "q_rad": a(&s.q_rad),
        "qd_rad_s": a(&s.qd_rad_s),
        "ia_a": a(&s.ia_a),
        "applied": a(&s.applied),
        "applied_seq": s.applied_seq,
        "deadline_misses": s.deadline_misses,
        "deadline_ns": s.deadline_ns,
        "wake_ns": s.wake_ns,
        "publish_ns": s.publish_ns,
    })
}

/// The JSON of a telemetry snapshot: hops by name in µs, joints of the run only.
pub fn telemetry_json(t: &Telemetry) -> Value {
    let n = (t.joints as usize).min(MAX_JOINTS);
    let us = |ns: u64| f(ns as f64 / 1000.0);
    let mut hops = serde_json::Map::new();
    let used = wire::messages::HOP_PER_JOINT + 3 * n;
    for i in 0..used {
        let (w, s) = (&t.last_second[i], &t.since_start[i]);
        hops.insert(
            wire::messages::hop_name(i),
            json!({
                "last_second": {"count": w.count, "p50_us": us(w.p50_ns), "p99_us": us(w.p99_ns), "max_us": us(w.max_ns)},
                "since_start": {"count": s.count, "p50_us": us(s.p50_ns), "p99_us": us(s.p99_ns), "max_us": us(s.max_ns)},
            }),
        );
    }
    let law = |name: &[u8; edrm_config::config::MAX_LAW_NAME], code: u32| {
        (code != 0).then(|| wire::messages::law_name_of(name, code))
    };
    let joints: Vec<Value> = t.joint[..n]
        .iter()
        .map(|j| {
            json!({
                "active_instance": j.active_instance, "active_law": law(&j.active_law_name, j.active_law), "active_pid": j.active_pid,
                "shadow_instance": j.shadow_instance, "shadow_law": law(&j.shadow_law_name, j.shadow_law), "shadow_pid": j.shadow_pid,
                "shadow_kind": wire::messages::ShadowKind::from_code(j.shadow_kind).map_or("", |k| k.name()),
                "accepted": j.accepted, "late_answers": j.late_answers, "rejected": j.rejected, "clamped": j.clamped,
                "deaths": j.deaths, "liveness_failures": j.liveness_failures, "failovers": j.failovers,
            })
        })
        .collect();
    let s = &t.last_swap;
    json!({
        "seq": t.seq,
        "uptime_s": t.uptime_ns as f64 * 1e-9,
        "mode": match wire::messages::mode_from_code(t.mode) { Some(edrm_config::config::ClockMode::Lockstep) => "lockstep", Some(edrm_config::config::ClockMode::Realtime) => "realtime", None => "" },
        "rate_hz": f(t.rate_hz),
        "periods_planned": t.periods_planned,
        "periods_recorded": t.periods_recorded,
        "deadline_misses": t.deadline_misses,
        "miss_bursts": t.miss_bursts,
        "longest_miss_burst": t.longest_miss_burst,
        "late_commands": t.late_commands,
        "lost_states": t.lost_states,
        "rejected_commands": t.rejected_commands,
        "swaps": t.swaps,
        "refused_swaps": t.refused_swaps,
        "spares_ready": t.spares_ready,
        "spares": t.spares,
        "events": t.events,
        "samples_dropped": t.samples_dropped,
        "hops": hops,
        "joints": joints,
        "last_swap": (s.done != 0).then(|| json!({
            "joint": s.joint, "from_law": law(&s.from_law_name, s.from_law), "to_law": law(&s.to_law_name, s.to_law),
            "requested_seq": s.requested_seq, "active_from_seq": s.active_from_seq,
            "request_to_active_ms": f(s.request_to_active_ms), "warm_up_max_bump_v": f(s.warm_up_max_bump_v),
            "from_spare": s.from_spare != 0, "first_answer_ms": f(s.first_answer_ms), "vetted_ms": f(s.vetted_ms),
        })),
    })
}

/// An MCAP file being written.
pub struct Recorder {
    out: mcap::Writer<BufWriter<std::fs::File>>,
    channels: [u16; 6],
    sequence: [u32; 6],
    joints: usize,
    buf: Vec<u8>,
    /// Wall clock − `CLOCK_MONOTONIC` [ns], for the log times
    epoch_offset_ns: u64,
    /// The first error; nothing is written after it
    pub failed: Option<String>,
    /// Messages written per topic
    pub written: [u64; 6],
}

impl Recorder {
    /// Creates `path` with every channel and the configuration (`config_toml`,
    /// `config_json`) as the `config` metadata record.
    pub fn create(
        path: &Path,
        joints: usize,
        config_toml: &str,
        config_json: &str,
    ) -> anyhow::Result<Recorder> {
        let file = std::fs::File::create(path)
            .with_context(|| format!("creating the recording {}", path.display()))?;
        let options = mcap::WriteOptions::new()
            .compression(None)
            .profile("")
            .library(concat!("edrm-stack ", env!("CARGO_PKG_VERSION")));
        let mut out = options
            .create(BufWriter::with_capacity(1 << 20, file))
            .context("starting the MCAP file")?;
        let mut channels = [0u16; 6];
        for (i, (name, schema)) in schemas().into_iter().enumerate() {
            let data = serde_json::to_vec(&schema)?;
            let sid = out.add_schema(name, "jsonschema", &data)?;
            channels[i] = out.add_channel(sid, TOPICS[i], "json", &BTreeMap::new())?;
        }
        out.write_metadata(&mcap::records::Metadata {
            name: "config".into(),
            metadata: BTreeMap::from([
                ("toml".to_string(), config_toml.to_string()),
                ("json".to_string(), config_json.to_string()),
            ]),
        })?;
        Ok(Recorder {
            out,
            channels,
            sequence: [0; 6],
            joints,
            buf: Vec::with_capacity(4096),
            epoch_offset_ns: std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .map_or(0, |d| d.as_nanos() as u64)
                .saturating_sub(edrm_os::clock::now_ns()),
            failed: None,
            written: [0; 6],
        })
    }

    fn put(&mut self, topic: usize, log_ns: u64, v: &Value) {
        if self.failed.is_some() {
            return;
        }
        self.buf.clear();
        if let Err(e) = serde_json::to_writer(&mut self.buf, v) {
            self.failed = Some(e.to_string());
            return;
        }
        // A message without a stamp (0) is logged at the time it is written.
        let mono = if log_ns == 0 {
            edrm_os::clock::now_ns()
        } else {
            log_ns
        };
        let at = mono + self.epoch_offset_ns;
        let header = mcap::records::MessageHeader {
            channel_id: self.channels[topic],
            sequence: self.sequence[topic],
            log_time: at,
            publish_time: at,
        };
        match self.out.write_to_known_channel(&header, &self.buf) {
            Ok(()) => self.written[topic] += 1,
            Err(e) => self.failed = Some(format!("writing {}: {e}", TOPICS[topic])),
        }
        self.sequence[topic] = self.sequence[topic].wrapping_add(1);
    }

    /// Writes one entry of the loop.
    pub fn entry(&mut self, e: &Entry) {
        let n = self.joints;
        match e {
            Entry::State(s) => {
                let v = state_json(s, n);
                self.put(STATE, s.publish_ns, &v);
            }
            Entry::Period(p) => {
                let v = json!({
                    "seq": p.seq,
                    "commanded": p.commanded[..n].iter().map(|&x| f(x)).collect::<Vec<_>>(),
                    "sent": p.sent[..n].iter().map(|&x| f(x)).collect::<Vec<_>>(),
                    "fate": p.fates[..n].iter().map(|x| x.name()).collect::<Vec<_>>(),
                    "publish_ns": p.publish_ns,
                });
                self.put(COMMAND, p.publish_ns, &v);
            }
            Entry::Rejected(c, why, recv_ns) => {
                let v = json!({
                    "seq": c.seq, "joint": c.joint, "instance_id": c.instance_id,
                    "value": f(c.value), "reason": why.name(), "recv_ns": recv_ns,
                });
                self.put(REJECTED, *recv_ns, &v);
            }
            Entry::Roster(r) => {
                let v = json!({
                    "version": r.version, "from_seq": r.from_seq,
                    "active": &r.active[..n], "prev_active": &r.prev_active[..n],
                    "standby": &r.standby[..n],
                    "spares": r.spares.iter().copied().filter(|&id| id != 0).collect::<Vec<u64>>(),
                });
                self.put(ROSTER, edrm_os::clock::now_ns(), &v);
            }
        }
    }

    /// Writes an event (`t_s` since the supervisor's start).
    pub fn event(
        &mut self,
        t_s: f64,
        severity: wire::messages::Severity,
        tags: &wire::messages::EventTags,
        text: &str,
    ) {
        let tagged: Vec<serde_json::Value> = tags
            .tags
            .iter()
            .map(|(k, subject)| json!({"kind": k.name(), "subject": subject}))
            .collect();
        let v = json!({"t_s": f(t_s), "severity": severity.name(), "joint": tags.joint, "tags": tagged, "text": text});
        self.put(EVENTS, edrm_os::clock::now_ns(), &v);
    }

    /// Writes a telemetry snapshot.
    pub fn telemetry(&mut self, t: &Telemetry) {
        let v = telemetry_json(t);
        self.put(TELEMETRY, edrm_os::clock::now_ns(), &v);
    }

    /// Writes the summary and the footer; the first error, if any.
    pub fn finish(mut self) -> Result<[u64; 6], String> {
        if let Some(e) = self.failed.take() {
            return Err(e);
        }
        self.out.finish().map_err(|e| e.to_string())?;
        let mut inner = self.out.into_inner();
        inner.flush().map_err(|e| e.to_string())?;
        let _ = inner.stream_position();
        Ok(self.written)
    }
}

/// A forwarded period read back.
#[derive(Debug, Clone, Default)]
pub struct RecordedPeriod {
    /// The state it answers
    pub seq: u64,
    /// Per joint: the command as sent (NaN: none)
    pub commanded: Vec<f64>,
    /// Per joint: the value forwarded
    pub sent: Vec<f64>,
    /// Per joint: its fate (`accepted`, `clamped`, …)
    pub fates: Vec<String>,
}

/// An event read back.
#[derive(Debug, Clone, Default)]
pub struct RecordedEvent {
    /// When the recorder wrote it [ns, CLOCK_MONOTONIC, the states' clock]: at or a
    /// little after the event
    pub mono_ns: u64,
    /// Its text (as in `events.log`)
    pub text: String,
    /// Its joint and (kind, subject) tags (none in recordings made before them)
    pub tags: wire::messages::EventTags,
}

/// A `/state` message read back.
fn state_of(v: &Value) -> JointState {
    let mut s = JointState::ZERO;
    s.seq = v["seq"].as_u64().unwrap_or(0);
    s.t_s = v["t_s"].as_f64().unwrap_or(f64::NAN);
    s.flags = v["flags"].as_u64().unwrap_or(0) as u32;
    s.joints = v["q_rad"].as_array().map_or(0, |a| a.len()) as u32;
    fill(&mut s.q_rad, &v["q_rad"]);
    fill(&mut s.qd_rad_s, &v["qd_rad_s"]);
    fill(&mut s.ia_a, &v["ia_a"]);
    fill(&mut s.applied, &v["applied"]);
    s.applied_seq = v["applied_seq"].as_u64().unwrap_or(0);
    s.deadline_misses = v["deadline_misses"].as_u64().unwrap_or(0);
    s.publish_ns = v["publish_ns"].as_u64().unwrap_or(0);
    s
}

/// A `/command` message read back.
fn period_of(v: &Value) -> RecordedPeriod {
    RecordedPeriod {
        seq: v["seq"].as_u64().unwrap_or(0),
        commanded: floats(&v["commanded"]),
        sent: floats(&v["sent"]),
        fates: v["fate"]
            .as_array()
            .map(|a| {
                a.iter()
                    .map(|x| x.as_str().unwrap_or("").to_string())
                    .collect()
            })
            .unwrap_or_default(),
    }
}

/// An `/events` message's joint and tags (unknown kinds left out).
fn event_tags(v: &serde_json::Value) -> wire::messages::EventTags {
    use wire::messages::EventKind;
    let tags = v["tags"].as_array().map_or(Vec::new(), |a| {
        a.iter()
            .filter_map(|t| {
                let kind = EventKind::from_name(t["kind"].as_str()?)?;
                Some((kind, t["subject"].as_str()?.to_string()))
            })
            .collect()
    });
    wire::messages::EventTags {
        joint: v["joint"].as_u64().map(|j| j as usize),
        tags,
    }
}

/// A recording read back: what a replay or a soak's check needs (the configuration,
/// the states, the forwarded periods, the events).
#[derive(Debug, Default)]
pub struct Recording {
    /// The run's configuration (its JSON), from the `config` metadata record
    pub config_json: String,
    /// The states, in order
    pub states: Vec<JointState>,
    /// Every forwarded period
    pub periods: Vec<RecordedPeriod>,
    /// Every event, in order
    pub events: Vec<RecordedEvent>,
    /// False when the file was not finished (its writer was killed): what it held up
    /// to its last whole record was read
    pub truncated: bool,
}

fn floats(v: &Value) -> Vec<f64> {
    v.as_array()
        .map(|a| a.iter().map(|x| x.as_f64().unwrap_or(f64::NAN)).collect())
        .unwrap_or_default()
}

fn fill(dst: &mut [f64; MAX_JOINTS], v: &Value) {
    for (i, x) in floats(v).into_iter().take(MAX_JOINTS).enumerate() {
        dst[i] = x;
    }
}

impl Recording {
    /// Reads `path` with the `mcap` crate's reader. A file its writer did not finish
    /// (a run killed with `kill -9`: no summary, no end magic) is read up to its last
    /// whole record, and is said to be `truncated` (issue 36 #22: it was refused as
    /// "Bad magic number").
    pub fn read(path: &Path) -> anyhow::Result<Recording> {
        let bytes = std::fs::read(path).with_context(|| format!("reading {}", path.display()))?;
        let mut r = Recording::default();
        r.read_config(&bytes, path)?;
        // Log times are wall-clock: the states' own stamps give the offset back to
        // CLOCK_MONOTONIC (one offset for the whole file).
        let mut offset_ns: Option<u64> = None;
        let mut event_log_ns = Vec::new();
        let options = if r.truncated {
            mcap::read::Options::IgnoreEndMagic.into()
        } else {
            Default::default()
        };
        for message in mcap::MessageStream::new_with_options(&bytes, options)? {
            let m = match message {
                Ok(m) => m,
                Err(_) if r.truncated => break,
                Err(e) => return Err(e).with_context(|| format!("reading {}", path.display())),
            };
            let topic = m.channel.topic.as_str();
            if topic != "/state" && topic != "/command" && topic != "/events" {
                continue;
            }
            let v: Value = serde_json::from_slice(&m.data)
                .with_context(|| format!("a message on {topic} is not JSON"))?;
            match topic {
                "/state" => {
                    let s = state_of(&v);
                    if offset_ns.is_none() && s.publish_ns > 0 {
                        offset_ns = Some(m.log_time.saturating_sub(s.publish_ns));
                    }
                    r.states.push(s);
                }
                "/events" => {
                    let text = v["text"].as_str().unwrap_or("").to_string();
                    event_log_ns.push(m.log_time);
                    r.events.push(RecordedEvent {
                        mono_ns: 0,
                        text,
                        tags: event_tags(&v),
                    });
                }
                "/command" => r.periods.push(period_of(&v)),
                _ => {}
            }
        }
        let offset = offset_ns.unwrap_or(0);
        for (e, log_ns) in r.events.iter_mut().zip(event_log_ns) {
            e.mono_ns = log_ns.saturating_sub(offset);
        }
        Ok(r)
    }

    /// The run's configuration from the file's metadata: through its summary, or, in a
    /// file whose writer was killed (no summary), by reading its records up to the one
    /// the writer died in (then `truncated`).
    fn read_config(&mut self, bytes: &[u8], path: &Path) -> anyhow::Result<()> {
        if let Ok(Some(summary)) = mcap::Summary::read(bytes) {
            for index in &summary.metadata_indexes {
                let m = mcap::read::metadata(bytes, index)?;
                if m.name == "config" {
                    self.config_json = m.metadata.get("json").cloned().unwrap_or_default();
                }
            }
            return Ok(());
        }
        if !bytes.starts_with(mcap::MAGIC) {
            anyhow::bail!(
                "{} is not an MCAP file (no MCAP magic at its start)",
                path.display()
            );
        }
        self.truncated = true;
        let records = mcap::read::LinearReader::new_with_options(
            bytes,
            mcap::read::Options::IgnoreEndMagic.into(),
        )?;
        for rec in records {
            match rec {
                Ok(mcap::records::Record::Metadata(m)) if m.name == "config" => {
                    self.config_json = m.metadata.get("json").cloned().unwrap_or_default();
                }
                Ok(_) => {}
                // The record the writer was killed in.
                Err(_) => break,
            }
        }
        Ok(())
    }
}
