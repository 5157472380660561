//! The world the stack gives its decision machine (`supervision::host`): std's
//! monotonic clock, keys from the kernel, events said on stderr, the real-time limits
//! of this process; and the writer as the stream of its events.

use supervision::host::{EventStream, Host};
use wire::messages::{EventTags, Severity};

/// The stack's host of the roles.
pub fn stack_host() -> Host {
    Host {
        now: std::time::Instant::now,
        new_key: edrm_os::keys::fresh_key,
        say: |severity, msg| {
            if severity == Severity::Info {
                edrm_os::say!("supervisor: {msg}");
            } else {
                edrm_os::alarm!("supervisor: {msg}");
            }
        },
        can_leave_idle: edrm_os::rt::can_leave_idle,
    }
}

impl EventStream for crate::writer::EventSink {
    fn push(&mut self, severity: Severity, tags: EventTags, msg: &str) {
        crate::writer::EventSink::push(self, severity, tags, msg);
    }

    fn not_streamed(&self) -> u64 {
        self.not_streamed
    }
}
