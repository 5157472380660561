//! The stack's diagnostics on stderr, which must never take a process down: `eprintln!`
//! panics when stderr cannot be written (a full disk, `2>/dev/full`, a closed pipe),
//! and a panic in the supervisor's loop would abandon the arm. [`say!`] writes the line
//! and ignores a failure; the same facts are kept in the run's files.

/// Writes one line to stderr; a failure to write is ignored (never a panic).
pub fn line(args: std::fmt::Arguments<'_>) {
    use std::io::Write as _;
    let mut e = std::io::stderr().lock();
    let _ = e.write_fmt(args);
    let _ = e.write_all(b"\n");
}

/// `eprintln!` that never panics: see [`line`].
#[macro_export]
macro_rules! say {
    ($($arg:tt)*) => {
        $crate::log::line(format_args!($($arg)*))
    };
}
