//! The world the stack gives its decision machine (`supervision::host`): std's
//! monotonic clock, keys from the kernel, events said on stderr, the real-time limits
//! of this process; and the writer as the stream of its events.

use supervision::host::{EventStream, Host};
use wire::messages::{EventTags, Severity};

/// The stack's host of the roles.
pub fn stack_host() -> Host {
    Host {
        now: std::time::Instant::now,
        new_key: ipc_types::os::keys::fresh_key,
        say: |severity, msg| {
            if severity == Severity::Info {
                ipc_types::say!("supervisor: {msg}");
            } else {
                ipc_types::alarm!("supervisor: {msg}");
            }
        },
        can_leave_idle: ipc_types::os::rt::can_leave_idle,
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
