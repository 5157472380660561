//! The stack's diagnostics on stderr, through `tracing`, which must never take a process
//! down: `eprintln!` panics when stderr cannot be written (a full disk, `2>/dev/full`, a
//! closed pipe), and a panic in the supervisor's loop would abandon the arm. The writer
//! [`init`] installs ignores a failure; the same facts are kept in the run's files.
//!
//! Three levels, one macro each; every line names its process (and joint):
//! [`alarm!`] (faults, warnings, errors: always shown), [`say!`] (what happens: hidden
//! by `-q`), [`detail!`] (shown with `-v`). The supervisor's `-q`/`-v` reach its
//! children through [`LEVEL_ENV`].

/// The environment variable carrying the level to every process of a stack: `quiet`,
/// `normal` (the default) or `verbose`.
pub const LEVEL_ENV: &str = "EDRM_LOG";

/// Writes one line to stderr; a failure to write is ignored (never a panic).
pub fn line(args: std::fmt::Arguments<'_>) {
    use std::io::Write as _;
    let mut e = std::io::stderr().lock();
    let _ = e.write_fmt(args);
    let _ = e.write_all(b"\n");
}

/// stderr for `tracing`, with every write error swallowed (and reported as success, so
/// the subscriber never prints one either).
struct NeverFail;

impl std::io::Write for NeverFail {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        let _ = std::io::stderr().lock().write_all(buf);
        Ok(buf.len())
    }
    fn flush(&mut self) -> std::io::Result<()> {
        let _ = std::io::stderr().flush();
        Ok(())
    }
}

/// Installs the process's subscriber: the level from [`LEVEL_ENV`], lines as they are
/// written (the message names the process), stderr never failing. Call once, first
/// thing in `main`; a second call does nothing.
pub fn init() {
    let level = match std::env::var(LEVEL_ENV).as_deref() {
        Ok("quiet") => tracing::Level::WARN,
        Ok("verbose") => tracing::Level::DEBUG,
        _ => tracing::Level::INFO,
    };
    use tracing_subscriber::layer::SubscriberExt as _;
    use tracing_subscriber::util::SubscriberInitExt as _;
    // Libraries (zenoh's sessions) say only what went wrong; the stack's own lines
    // follow `level`.
    let filter = tracing_subscriber::filter::Targets::new()
        .with_default(level)
        .with_target("zenoh", tracing::Level::WARN)
        .with_target("zenoh_", tracing::Level::WARN);
    let _ = tracing_subscriber::fmt()
        .with_max_level(tracing::Level::TRACE)
        .without_time()
        .with_level(false)
        .with_target(false)
        .with_ansi(false)
        .with_writer(|| NeverFail)
        .finish()
        .with(filter)
        .try_init();
}

/// A fault, warning or error: shown at every level.
#[macro_export]
macro_rules! alarm {
    ($($arg:tt)*) => {
        $crate::tracing::warn!("{}", format_args!($($arg)*))
    };
}

/// What happens (an event of the run): hidden by `-q`.
#[macro_export]
macro_rules! say {
    ($($arg:tt)*) => {
        $crate::tracing::info!("{}", format_args!($($arg)*))
    };
}

/// Detail: shown with `-v`.
#[macro_export]
macro_rules! detail {
    ($($arg:tt)*) => {
        $crate::tracing::debug!("{}", format_args!($($arg)*))
    };
}

/// Writes text to stdout (no newline added); a failure to write (a closed pipe: `| head`)
/// is ignored, so a run that is over never dies printing its result.
pub fn out(args: std::fmt::Arguments<'_>) {
    use std::io::Write as _;
    let mut o = std::io::stdout().lock();
    let _ = o.write_fmt(args);
    let _ = o.flush();
}

/// `println!` that never panics: see [`out`].
#[macro_export]
macro_rules! tell {
    () => {
        $crate::log::out(format_args!("\n"))
    };
    ($($arg:tt)*) => {
        $crate::log::out(format_args!("{}\n", format_args!($($arg)*)))
    };
}

/// `print!` that never panics: see [`out`].
#[macro_export]
macro_rules! tell_raw {
    ($($arg:tt)*) => {
        $crate::log::out(format_args!($($arg)*))
    };
}
