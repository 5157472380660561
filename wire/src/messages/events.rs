//! Events, typed (severity, kind, subject) with their text: supervisor → viewers and recordings.

use super::write_text;
#[cfg(feature = "iceoryx2")]
use iceoryx2::prelude::ZeroCopySend;

/// How much an event matters, said by whoever logs it (issue 40: a program reads this,
/// never the wording). On the wire, [`EventMessage::severity`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Default, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Severity {
    /// What happened, as planned: a swap done, a spare ready
    #[default]
    Info,
    /// Something refused or not done, the run unharmed: a swap refused, a late answer
    Warning,
    /// A fault: a controller died or was declared failed, the watchdog, a lost standby
    Fault,
    /// A process that is not the stack's acted on it
    Security,
}

impl Severity {
    /// Every severity, in order.
    pub const ALL: [Severity; 4] = [
        Severity::Info,
        Severity::Warning,
        Severity::Fault,
        Severity::Security,
    ];

    /// Its code on the wire.
    pub const fn code(self) -> u32 {
        self as u32
    }

    /// The severity of wire code `c` (none for an unknown code).
    pub fn from_code(c: u32) -> Option<Severity> {
        Severity::ALL.get(c as usize).copied()
    }

    /// Its name (`info`, `warning`, `fault`, `security`), as `events.log` prints it.
    pub const fn name(self) -> &'static str {
        match self {
            Severity::Info => "info",
            Severity::Warning => "warning",
            Severity::Fault => "fault",
            Severity::Security => "security",
        }
    }

    /// A fault or a security event: what makes a run degraded.
    pub const fn is_fault(self) -> bool {
        matches!(self, Severity::Fault | Severity::Security)
    }
}

/// What an event declares about a process of the run, for a program to read (the
/// soak's checker, a tool) instead of the event's wording (issue 40). An event carries
/// a list of (kind, subject) tags: the subject is the process's name
/// (`controller-0.standby3`) or, for a stranger, `pid N`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum EventKind {
    /// A controller in charge or a shadow exited or ended (its exit seen)
    Exited,
    /// A controller that had not answered for the hold was declared failed
    DeclaredFailed,
    /// A silent controller or shadow answered again
    AnsweredAgain,
    /// A controller was taken out of the loop by a swap (or a spare put back)
    Retired,
    /// A standby was lost (it exited, or was abandoned)
    Lost,
    /// A shadow was given up on (it did not warm up, or went silent)
    Abandoned,
    /// A swap's replacement or a standby is now in charge
    InCharge,
    /// A swap request or a replacement was refused
    Refused,
    /// A process that is not the stack's acted on it
    Stranger,
}

impl EventKind {
    /// Every kind.
    pub const ALL: [EventKind; 9] = [
        EventKind::Exited,
        EventKind::DeclaredFailed,
        EventKind::AnsweredAgain,
        EventKind::Retired,
        EventKind::Lost,
        EventKind::Abandoned,
        EventKind::InCharge,
        EventKind::Refused,
        EventKind::Stranger,
    ];

    /// Its name in the recording (`exited`, `declared_failed`, …).
    pub fn name(self) -> &'static str {
        match self {
            EventKind::Exited => "exited",
            EventKind::DeclaredFailed => "declared_failed",
            EventKind::AnsweredAgain => "answered_again",
            EventKind::Retired => "retired",
            EventKind::Lost => "lost",
            EventKind::Abandoned => "abandoned",
            EventKind::InCharge => "in_charge",
            EventKind::Refused => "refused",
            EventKind::Stranger => "stranger",
        }
    }

    /// The kind named `name` (none for an unknown name).
    pub fn from_name(name: &str) -> Option<EventKind> {
        EventKind::ALL.into_iter().find(|k| k.name() == name)
    }
}

/// What an event says for a program: its severity, the joint it is about (if one) and
/// its (kind, subject) tags ([`EventKind`]); the text is for people.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct EventTags {
    /// The joint the event is about
    pub joint: Option<usize>,
    /// What it declares, and of whom
    pub tags: Vec<(EventKind, String)>,
}

impl EventTags {
    /// About joint `j`, with the tags `tags`.
    pub fn joint(j: usize, tags: &[(EventKind, &str)]) -> EventTags {
        EventTags {
            joint: Some(j),
            tags: tags.iter().map(|(k, s)| (*k, s.to_string())).collect(),
        }
    }

    /// Whether it declares one of `kinds` of `subject`.
    pub fn declares(&self, kinds: &[EventKind], subject: &str) -> bool {
        self.tags
            .iter()
            .any(|(k, s)| s == subject && kinds.contains(k))
    }

    /// Whether it declares one of `kinds` of any subject.
    pub fn has_any(&self, kinds: &[EventKind]) -> bool {
        self.tags.iter().any(|(k, _)| kinds.contains(k))
    }
}

/// One event of a run (a swap, a failover, a fault, …), as in `events.log`, on
/// `edrm/<run>/events` (history `ipc_types::services::EVENT_HISTORY`).
#[derive(Debug, Clone, Copy, bytemuck::Pod, bytemuck::Zeroable)]
#[cfg_attr(
    feature = "iceoryx2",
    derive(ZeroCopySend),
    type_name("edrm::Event.v2")
)]
#[repr(C)]
pub struct EventMessage {
    /// Event number (from 0)
    pub seq: u64,
    /// Since the supervisor's start [s]
    pub t_s: f64,
    /// Bytes of `text` used (UTF-8, cut at a character boundary)
    pub len: u32,
    /// Its [`Severity`] code
    pub severity: u32,
    pub text: [u8; 496],
}

impl EventMessage {
    /// Event `seq` at `t_s` of `severity` with `text` (cut at a character boundary if
    /// too long).
    pub fn new(seq: u64, t_s: f64, severity: Severity, text: &str) -> Self {
        let mut m = EventMessage {
            seq,
            t_s,
            len: 0,
            severity: severity.code(),
            text: [0; 496],
        };
        m.len = write_text(&mut m.text, text);
        m
    }

    /// The event's severity (an unknown code, from a newer sender, reads as a fault:
    /// never quieter than it may be).
    pub fn severity(&self) -> Severity {
        Severity::from_code(self.severity).unwrap_or(Severity::Fault)
    }

    /// The event's text.
    pub fn text(&self) -> &str {
        let n = (self.len as usize).min(self.text.len());
        std::str::from_utf8(&self.text[..n]).unwrap_or("")
    }
}
